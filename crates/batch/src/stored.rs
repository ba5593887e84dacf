//! `process` into object storage: the result is written into a temporary folder here, then
//! published to its `s3://` place with `processed.mcap` — the file whose provenance says
//! what the result was made from — uploaded last ([`Publisher`]). A result there is
//! complete once its `processed.mcap` is; one cut short has none, and is cleared and sent
//! again by the next run. Both `scanrig process -o s3://…` and the batch's tasks with an
//! `s3://` OUT_ROOT go this way, so a worker needs nothing of the archive on its disk.
//!
//! The temporary folder is named after the process that made it
//! (`scanrig-process-<pid>-…`) and removed when the job ends, however it ends — unless the
//! process is killed outright (SIGKILL, a lost node): then the next job on the machine
//! removes every such folder whose process is gone ([`clear_abandoned`]), so killed jobs
//! never pile results up in the temporary directory.

use std::path::{Path, PathBuf};

use scanrig::jobs::Progress;
use scanrig::jobs::process::{OutputPaths, PROCESSED_FILE, ProcessOptions, ProcessReport, process};
use scanrig_dataset::{Location, Publisher, StoreOptions};

use crate::error::{BatchError, io};

/// Processes `options`' inputs (its `output_dir` is ignored) into the result folder at the
/// URL `target`; the report names the published objects.
pub fn process_to_store(
    options: &ProcessOptions,
    target: &Path,
    store: &StoreOptions,
    progress: &dyn Progress,
) -> Result<ProcessReport, BatchError> {
    let location = Location::parse(&target.display().to_string())?;
    let publisher = Publisher::open(&location, store)?;
    if publisher.has(PROCESSED_FILE)? {
        return Err(BatchError::Published {
            target: target.join(PROCESSED_FILE),
        });
    }
    let temporary = std::env::temp_dir();
    clear_abandoned(&temporary);
    let scratch = tempfile::Builder::new()
        .prefix(&format!("{SCRATCH_PREFIX}{}-", std::process::id()))
        .tempdir_in(&temporary)
        .map_err(io(&temporary))?;
    let made = scratch.path().join("result");
    let mut options = options.clone();
    options.output_dir = made.clone();
    let mut report = process(&options, progress)?;
    publisher.publish(&made, "", PROCESSED_FILE)?;
    report.outputs = relocated(&report.outputs, &made, target);
    Ok(report)
}

/// How the temporary folders of [`process_to_store`] begin, before their process id.
const SCRATCH_PREFIX: &str = "scanrig-process-";

/// Removes the folders under `temporary` that [`process_to_store`] made in processes that
/// no longer run. Best effort: a folder that cannot be read or removed is left, and a
/// process id the system has given to another process since keeps its folder until that
/// one ends. Only where running processes can be looked up (`/proc`).
fn clear_abandoned(temporary: &Path) {
    let Ok(entries) = std::fs::read_dir(temporary) else {
        return;
    };
    for entry in entries.flatten() {
        let name = entry.file_name();
        let Some(pid) = name
            .to_str()
            .and_then(|n| n.strip_prefix(SCRATCH_PREFIX))
            .and_then(|rest| rest.split_once('-'))
            .and_then(|(pid, _)| pid.parse::<u32>().ok())
        else {
            continue;
        };
        if process_is_gone(pid) {
            match std::fs::remove_dir_all(entry.path()) {
                Ok(()) => {
                    tracing::info!(folder = %entry.path().display(), pid, "removed the temporary result of a process that is gone")
                }
                Err(e) => tracing::debug!(folder = %entry.path().display(), "left: {e}"),
            }
        }
    }
}

/// Whether no process `pid` runs; false where that cannot be told.
fn process_is_gone(pid: u32) -> bool {
    let proc = Path::new("/proc");
    proc.join("self").exists() && !proc.join(pid.to_string()).exists()
}

/// `paths` under `from` as they are under `to`.
fn relocated(paths: &OutputPaths, from: &Path, to: &Path) -> OutputPaths {
    let moved = |path: &PathBuf| {
        path.strip_prefix(from)
            .map_or_else(|_| path.clone(), |p| to.join(p))
    };
    OutputPaths {
        processed: moved(&paths.processed),
        rrd: paths.rrd.as_ref().map(moved),
        ply: moved(&paths.ply),
        pcd: paths.pcd.as_ref().map(moved),
        depth: paths.depth.as_ref().map(moved),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    #[cfg(target_os = "linux")]
    fn the_folders_of_processes_that_are_gone_are_cleared_and_no_other() {
        let temporary = tempfile::tempdir().expect("tempdir");
        let mut child = std::process::Command::new("true")
            .spawn()
            .expect("true runs");
        let gone = child.id();
        child.wait().expect("true ends");
        let folder = |name: String| {
            let dir = temporary.path().join(name);
            std::fs::create_dir_all(dir.join("result/ply")).expect("folder");
            std::fs::write(dir.join("result/processed.mcap"), b"partial").expect("file");
            dir
        };
        let abandoned = folder(format!("{SCRATCH_PREFIX}{gone}-a1B2c3"));
        let running = folder(format!("{SCRATCH_PREFIX}{}-d4E5f6", std::process::id()));
        let unrelated = folder(format!("{SCRATCH_PREFIX}notapid-x"));
        let other = folder(format!("other-{gone}-x"));
        clear_abandoned(temporary.path());
        assert!(!abandoned.exists(), "its process is gone");
        assert!(running.exists() && unrelated.exists() && other.exists());
    }

    #[test]
    fn outputs_are_named_where_they_were_published() {
        let made = Path::new("/tmp/scanrig-process-x/result");
        let paths = OutputPaths::new(made, true, false);
        let url = Path::new("s3://bk/out/a/9d8ba29d52ff");
        let moved = relocated(&paths, made, url);
        assert_eq!(
            moved.processed,
            Path::new("s3://bk/out/a/9d8ba29d52ff/processed.mcap")
        );
        assert_eq!(
            moved.pcd.as_deref(),
            Some(Path::new("s3://bk/out/a/9d8ba29d52ff/pcd"))
        );
        assert_eq!(moved.depth, None);
    }
}
