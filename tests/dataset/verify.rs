//! `scanrig dataset verify` finds every kind of damage a copy can suffer — a flipped byte in
//! a raw recording, in a PLY, in the calibration; a missing and an unexpected file — and
//! never reports an intact dataset as damaged.

use std::path::Path;

use serde_json::Value;

use crate::common::{assert_keys, scanrig};
use crate::{copy_tree, demo, path};

/// `scanrig dataset verify DIR --json`: (exit status, report).
fn verify(dir: &Path) -> (i32, Value) {
    let out = scanrig(&["dataset", "verify", path(dir), "--json"]);
    let report = serde_json::from_slice(&out.stdout).unwrap_or_else(|e| {
        panic!(
            "{e}: {}\n{}",
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        )
    });
    (out.status.code().expect("an exit status"), report)
}

fn flip_byte(file: &Path) {
    let mut bytes = std::fs::read(file).unwrap();
    let middle = bytes.len() / 2;
    bytes[middle] ^= 0x10;
    std::fs::write(file, bytes).unwrap();
}

fn list(report: &Value, key: &str) -> Vec<String> {
    report[key]
        .as_array()
        .unwrap_or_else(|| panic!("{key} in {report}"))
        .iter()
        .map(|v| {
            v.as_str()
                .map_or_else(|| v["path"].as_str().unwrap().to_owned(), str::to_owned)
        })
        .collect()
}

#[test]
fn an_intact_dataset_verifies_as_intact_with_exit_0() {
    let (status, report) = verify(&demo().dataset);
    assert_eq!(status, 0, "{report}");
    assert_eq!(report["intact"], true);
    for key in ["missing", "changed", "damaged", "unexpected"] {
        assert!(list(&report, key).is_empty(), "{key}: {report}");
    }
    assert_keys(
        &report,
        &[
            "dir",
            "intact",
            "files",
            "bytes",
            "missing",
            "changed",
            "damaged",
            "unexpected",
            "elapsed_s",
        ],
    );
}

#[test]
fn verify_reports_flipped_bytes_missing_and_unexpected_files_with_exit_3() {
    let tmp = tempfile::tempdir().unwrap();
    let copy = tmp.path().join("copy");
    copy_tree(&demo().dataset, &copy);
    let ply = std::fs::read_dir(copy.join("processed/demo/ply"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .min()
        .expect("a PLY");
    let ply_entry = ply.strip_prefix(&copy).unwrap().display().to_string();
    flip_byte(&copy.join("raw/raw.mcap"));
    flip_byte(&ply);
    flip_byte(&copy.join("calibration/calibration.toml"));
    std::fs::remove_file(copy.join("processed/demo/processed.mcap")).unwrap();
    std::fs::write(copy.join("raw/notes.txt"), b"not in the manifest").unwrap();

    let (status, report) = verify(&copy);
    assert_eq!(status, 3, "{report}");
    assert_eq!(report["intact"], false);
    let mut changed = list(&report, "changed");
    changed.sort();
    let mut expected = vec![
        "calibration/calibration.toml".to_owned(),
        ply_entry,
        "raw/raw.mcap".to_owned(),
    ];
    expected.sort();
    assert_eq!(changed, expected);
    assert_eq!(list(&report, "missing"), ["processed/demo/processed.mcap"]);
    assert_eq!(list(&report, "unexpected"), ["raw/notes.txt"]);
    // The flipped byte in the recording lands in a chunk: its CRC or compression fails.
    assert_eq!(list(&report, "damaged"), ["raw/raw.mcap"]);

    let text = scanrig(&["dataset", "verify", path(&copy)]);
    let printed = String::from_utf8_lossy(&text.stdout);
    for line in [
        "NOT intact",
        "missing: processed/demo/processed.mcap",
        "changed: raw/raw.mcap",
        "damaged: raw/raw.mcap",
        "unexpected: raw/notes.txt",
    ] {
        assert!(printed.contains(line), "{line:?} missing from:\n{printed}");
    }
}

#[test]
fn verify_of_a_folder_without_a_manifest_fails_naming_it() {
    let tmp = tempfile::tempdir().unwrap();
    let out = scanrig(&["dataset", "verify", path(tmp.path())]);
    assert_eq!(out.status.code(), Some(1));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("dataset.json"), "{stderr}");
    std::fs::write(tmp.path().join("dataset.json"), b"{\"format\": \"other\"}").unwrap();
    let out = scanrig(&["dataset", "verify", path(tmp.path())]);
    assert_eq!(out.status.code(), Some(1));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("not a dataset manifest"), "{stderr}");
}
