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
//! removes every such folder whose process is gone (`scanrig_core::scratch`), so killed
//! jobs never pile results up in the temporary directory.

use std::path::{Path, PathBuf};

use scanrig::jobs::Progress;
use scanrig::jobs::process::{OutputPaths, PROCESSED_FILE, ProcessOptions, ProcessReport, process};
use scanrig_core::scratch::scratch_dir;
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
    let scratch = scratch_dir(&temporary, "scanrig-process-").map_err(io(&temporary))?;
    let made = scratch.path().join("result");
    let mut options = options.clone();
    options.output_dir = made.clone();
    let mut report = process(&options, progress)?;
    publisher.publish(&made, "", PROCESSED_FILE)?;
    report.outputs = relocated(&report.outputs, &made, target);
    Ok(report)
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
