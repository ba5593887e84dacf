//! `scanrig batch` end to end on an archive of short virtual-rig recordings — one plain, one
//! rotated into parts, one filtered, one copied, one damaged: run twice (the second does
//! nothing), with a second calibration (a second set beside the first), killed with SIGKILL
//! mid-way and restarted (the rest is finished and every result equals a clean run's), and
//! the same plan on a local two-node Ray cluster (`ray_cluster`); from and into a real
//! S3-compatible server (`object_storage`).

#[path = "../common/mod.rs"]
mod common;
#[path = "../s3_support/mod.rs"]
mod s3_support;

mod archive;
mod object_storage;
mod ray_cluster;
mod runs;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Output;

use serde_json::Value;

pub fn path(p: &Path) -> &str {
    p.to_str().expect("UTF-8 path")
}

/// `scanrig batch process ARCHIVE -c CALIBRATION -o OUT --json`: its exit status and
/// summary.
pub fn batch(archive: &Path, calibration: &Path, out: &Path, extra: &[&str]) -> (Output, Value) {
    let mut args = vec![
        "batch",
        "process",
        path(archive),
        "-c",
        path(calibration),
        "-o",
        path(out),
        "--json",
    ];
    args.extend(extra);
    let out = common::scanrig(&args);
    let json = json_of(&out);
    (out, json)
}

/// A command's standard output as JSON (or a panic showing what it printed).
pub fn json_of(out: &Output) -> Value {
    serde_json::from_slice(&out.stdout).unwrap_or_else(|e| {
        panic!(
            "{e}: {}\n{}",
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        )
    })
}

/// `scanrig batch plan ARCHIVE -c CALIBRATION -o OUT EXTRA… --json`, which must succeed: its
/// plan as printed.
pub fn plan(archive: &Path, calibration: &Path, out: &Path, extra: &[&str]) -> Vec<u8> {
    let mut args = vec![
        "batch",
        "plan",
        path(archive),
        "-c",
        path(calibration),
        "-o",
        path(out),
    ];
    args.extend(extra);
    args.push("--json");
    let run = common::scanrig(&args);
    assert!(run.status.success(), "{run:?}");
    run.stdout
}

/// Each recording's status in a summary.
pub fn statuses(summary: &Value) -> BTreeMap<String, String> {
    summary["recordings"]
        .as_array()
        .expect("recordings")
        .iter()
        .map(|r| {
            (
                r["recording"].as_str().unwrap().to_owned(),
                r["status"].as_str().unwrap().to_owned(),
            )
        })
        .collect()
}

/// Every result under `out_root` (`<recording>/<12 hex>/`), each as its files' content with
/// the provenance's `processed_at` left out: the same work gives the same map.
/// `processed.mcap` as its records (metadata without `processed_at`) and its messages one by
/// one, byte for byte; every other file byte for byte except `scan.rrd`, where rerun writes
/// a random recording id.
pub fn results(out_root: &Path) -> BTreeMap<String, Vec<u8>> {
    results_read_from(out_root, "")
}

/// [`results`], the provenance's input names taken relative to `source` (the folder or
/// `s3://` prefix they were read from): the same work on copies of one archive gives the
/// same map.
pub fn results_read_from(out_root: &Path, source: &str) -> BTreeMap<String, Vec<u8>> {
    let mut found = BTreeMap::new();
    let mut pending = vec![out_root.to_path_buf()];
    while let Some(folder) = pending.pop() {
        for entry in std::fs::read_dir(&folder).expect("readable") {
            let entry = entry.expect("an entry");
            let file = entry.path();
            let relative = file.strip_prefix(out_root).unwrap().display().to_string();
            if entry.file_type().unwrap().is_dir() {
                pending.push(file);
            } else if relative == scanrig_batch::SUMMARY || relative.ends_with("scan.rrd") {
                continue;
            } else if relative.ends_with("processed.mcap") {
                found.insert(relative, mcap_without_time(&file, source));
            } else {
                found.insert(relative, std::fs::read(&file).unwrap());
            }
        }
    }
    found
}

fn mcap_without_time(file: &Path, source: &str) -> Vec<u8> {
    use mcap::records::Record;
    let bytes = std::fs::read(file).unwrap();
    let mut canonical = Vec::new();
    for record in mcap::read::LinearReader::new(&bytes).expect("an MCAP file") {
        match record.expect("a record") {
            Record::Metadata(mut m) => {
                if m.name == "scanrig.provenance" {
                    assert!(m.metadata.remove("processed_at").is_some());
                    let inputs = m.metadata.get_mut("inputs").expect("inputs");
                    let mut named: Vec<Value> = serde_json::from_str(inputs).expect("a list");
                    for input in &mut named {
                        let file = input["file"].as_str().expect("a name");
                        let relative = file.strip_prefix(source).expect("read from the source");
                        input["file"] = relative.into();
                    }
                    *inputs = serde_json::to_string(&named).expect("JSON");
                }
                canonical.extend(format!("{m:?}").into_bytes());
            }
            record @ (Record::Header(_)
            | Record::Schema { .. }
            | Record::Channel(_)
            | Record::Attachment { .. }) => canonical.extend(format!("{record:?}").into_bytes()),
            // Where chunks end follows the writer's flush timer: the messages are compared
            // below, one by one; indexes, statistics and CRCs follow from the chunks.
            _ => {}
        }
    }
    for message in mcap::MessageStream::new(&bytes).expect("an MCAP file") {
        let message = message.expect("a message");
        canonical.extend(message.channel.topic.as_bytes());
        canonical.extend(message.sequence.to_le_bytes());
        canonical.extend(message.log_time.to_le_bytes());
        canonical.extend(message.publish_time.to_le_bytes());
        canonical.extend(message.data.iter());
    }
    canonical
}

/// Asserts that two `results` maps are equal, naming the files that differ and where.
pub fn assert_same_results(left: &Path, right: &Path) {
    let (a, b) = (results(left), results(right));
    let names = |m: &BTreeMap<String, Vec<u8>>| m.keys().cloned().collect::<Vec<_>>();
    assert_eq!(names(&a), names(&b), "the same files");
    let differing: Vec<String> = a
        .iter()
        .filter(|(name, bytes)| b.get(*name) != Some(bytes))
        .map(|(name, bytes)| {
            let other = &b[name];
            let at = bytes.iter().zip(other).position(|(x, y)| x != y);
            format!(
                "{name} ({} / {} bytes, first difference at {at:?})",
                bytes.len(),
                other.len()
            )
        })
        .collect();
    assert!(
        differing.is_empty(),
        "{} and {} differ: {differing:#?}",
        left.display(),
        right.display()
    );
}

/// The result folders (`<recording>/<12 hex>`) under `out_root`.
pub fn result_dirs(out_root: &Path) -> Vec<PathBuf> {
    let mut dirs = Vec::new();
    for recording in walk_dirs(out_root) {
        let partial = recording
            .file_name()
            .is_some_and(|n| n.to_string_lossy().ends_with(".partial"));
        if !partial && recording.join("processed.mcap").is_file() {
            dirs.push(recording);
        }
    }
    dirs.sort();
    dirs
}

fn walk_dirs(dir: &Path) -> Vec<PathBuf> {
    let mut all = Vec::new();
    for entry in std::fs::read_dir(dir).into_iter().flatten().flatten() {
        if entry.file_type().unwrap().is_dir() {
            all.push(entry.path());
            all.extend(walk_dirs(&entry.path()));
        }
    }
    all
}
