//! Scratch folders named after the process that made them (`<prefix><pid>-<random>`), so that
//! what a process killed outright leaves behind (SIGKILL, a lost node, an aborted run) is
//! cleared by the next process that makes one beside it. A folder is removed when its
//! [`tempfile::TempDir`] is dropped; a process that never drops it (killed, or holding it in a
//! `static`) leaves it to the next.

use std::io;
use std::path::Path;

use nix::errno::Errno;
use nix::sys::signal::kill;
use nix::unistd::Pid;

/// A new folder `<prefix><pid>-<random>` under `parent`, made after removing every
/// `<prefix><pid>-…` there whose process no longer runs.
pub fn scratch_dir(parent: &Path, prefix: &str) -> io::Result<tempfile::TempDir> {
    clear_abandoned(parent, prefix);
    tempfile::Builder::new()
        .prefix(&format!("{prefix}{}-", std::process::id()))
        .tempdir_in(parent)
}

/// Removes the folders `<prefix><pid>-…` under `parent` whose process is gone. Best effort:
/// one that cannot be read or removed is left, and a process id the system has since given
/// to another process keeps its folder until that one ends too.
pub fn clear_abandoned(parent: &Path, prefix: &str) {
    let Ok(entries) = std::fs::read_dir(parent) else {
        return;
    };
    for entry in entries.flatten() {
        let name = entry.file_name();
        let pid = name
            .to_str()
            .and_then(|n| n.strip_prefix(prefix))
            .and_then(|rest| rest.split_once('-'))
            .and_then(|(pid, _)| pid.parse::<i32>().ok());
        if pid.is_some_and(process_is_gone) {
            // Left when it cannot be removed (another user's, or in use): best effort.
            let _ = std::fs::remove_dir_all(entry.path());
        }
    }
}

/// Whether no process `pid` runs (signal 0 is refused with ESRCH); false where that cannot
/// be told.
fn process_is_gone(pid: i32) -> bool {
    pid > 0 && kill(Pid::from_raw(pid), None) == Err(Errno::ESRCH)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_folders_of_processes_that_are_gone_are_cleared_and_no_other() {
        let parent = tempfile::tempdir().expect("tempdir");
        let mut child = std::process::Command::new("true")
            .spawn()
            .expect("true runs");
        let gone = child.id();
        child.wait().expect("true ends");
        let folder = |name: String| {
            let dir = parent.path().join(name);
            std::fs::create_dir_all(dir.join("result/ply")).expect("folder");
            std::fs::write(dir.join("result/processed.mcap"), b"partial").expect("file");
            dir
        };
        let abandoned = folder(format!("job-{gone}-a1B2c3"));
        let running = folder(format!("job-{}-d4E5f6", std::process::id()));
        let unrelated = folder("job-notapid-x".into());
        let other = folder(format!("other-{gone}-x"));
        let made = scratch_dir(parent.path(), "job-").expect("made");
        assert!(!abandoned.exists(), "its process is gone");
        assert!(running.exists() && unrelated.exists() && other.exists());
        let name = made
            .path()
            .file_name()
            .and_then(|n| n.to_str())
            .expect("name");
        assert!(
            name.starts_with(&format!("job-{}-", std::process::id())),
            "{name}"
        );
        let path = made.path().to_path_buf();
        drop(made);
        assert!(!path.exists(), "removed when dropped");
    }
}
