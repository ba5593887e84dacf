//! Dataset folders end to end on the demo's outputs: `scanrig filter` on the demo recording,
//! `scanrig dataset create` (manifest, card, previews), `verify`, `push` / `pull` through a
//! real S3-compatible server on loopback and through a folder, and `scanrig catalog`.
//! One demo run is shared by every test of this binary.

#[path = "../common/mod.rs"]
mod common;
#[path = "../s3_support/mod.rs"]
mod s3_support;

mod create;
mod remote;
mod s3;
mod verify;
mod window;

use std::path::{Path, PathBuf};
use std::process::Output;
use std::sync::OnceLock;

/// The demo's folder and a dataset made of its raw recording, calibration and processed
/// outputs.
pub struct Demo {
    _tmp: tempfile::TempDir,
    pub dir: PathBuf,
    pub dataset: PathBuf,
}

pub const TITLE: &str = "Checkerboard on the virtual rig";

/// The shared demo; a failure to make it is reported by every test, and made only once.
pub fn demo() -> &'static Demo {
    static DEMO: OnceLock<Result<Demo, String>> = OnceLock::new();
    DEMO.get_or_init(make_demo)
        .as_ref()
        .unwrap_or_else(|e| panic!("{e}"))
}

/// Runs the demo, or, when `SCANRIG_DEMO_DIR` names the folder of a finished `scanrig demo`
/// run of this build, uses that (to iterate on these tests without recording again); the
/// tests only read it.
fn make_demo() -> Result<Demo, String> {
    let tmp = common::shared_fixture_dir();
    let dir = match std::env::var_os("SCANRIG_DEMO_DIR") {
        Some(existing) => PathBuf::from(existing),
        None => {
            let dir = tmp.path().join("demo");
            scanrig_cli::demo::run(&dir).map_err(|e| format!("the demo: {e:#}"))?;
            dir
        }
    };
    let dataset = tmp.path().join("datasets/checkerboard");
    let out = common::scanrig(&[
        "dataset",
        "create",
        path(&dataset),
        "--recording",
        path(&dir.join("raw.mcap")),
        "--calibration",
        path(&dir.join("calibration.toml")),
        "--processed",
        path(&dir),
        "--title",
        TITLE,
        "--author",
        "scanrig tests",
        "--license",
        "CC-BY-4.0",
        "--description",
        "A checkerboard in eight poses, then carried to and fro.",
    ]);
    if !out.status.success() {
        return Err(format!(
            "dataset create: {}",
            String::from_utf8_lossy(&out.stderr)
        ));
    }
    Ok(Demo {
        _tmp: tmp,
        dir,
        dataset,
    })
}

pub fn path(p: &Path) -> &str {
    p.to_str().expect("UTF-8 path")
}

pub fn assert_success(out: &Output) {
    assert!(
        out.status.success(),
        "exit {:?}\nstdout: {}\nstderr: {}",
        out.status,
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
}

/// Copies a folder file by file (real copies, not links: the tests damage them).
pub fn copy_tree(from: &Path, to: &Path) {
    for entry in std::fs::read_dir(from).expect("readable") {
        let entry = entry.expect("an entry");
        let target = to.join(entry.file_name());
        if entry.file_type().expect("a type").is_dir() {
            std::fs::create_dir_all(&target).expect("folder");
            copy_tree(&entry.path(), &target);
        } else {
            std::fs::create_dir_all(to).expect("folder");
            std::fs::copy(entry.path(), &target).expect("copied");
        }
    }
}

/// Every file under `dir` with its bytes, by path relative to `dir`.
pub fn tree_bytes(dir: &Path) -> std::collections::BTreeMap<String, Vec<u8>> {
    let mut found = std::collections::BTreeMap::new();
    let mut pending = vec![dir.to_path_buf()];
    while let Some(folder) = pending.pop() {
        for entry in std::fs::read_dir(&folder).expect("readable") {
            let entry = entry.expect("an entry");
            if entry.file_type().expect("a type").is_dir() {
                pending.push(entry.path());
            } else {
                let relative = entry
                    .path()
                    .strip_prefix(dir)
                    .unwrap()
                    .display()
                    .to_string();
                found.insert(relative, std::fs::read(entry.path()).expect("read"));
            }
        }
    }
    found
}
