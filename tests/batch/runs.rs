//! The local runner: idempotent, a second calibration beside the first, isolation of a
//! damaged recording, resumption after SIGKILL, `batch plan`, and a calibration in object
//! storage refused.

use std::time::{Duration, Instant};

use super::archive::{GOOD, archive, expected_statuses};
use super::{batch, path, result_dirs, results, statuses};
use crate::common::{assert_keys, scanrig};

const SUMMARY_KEYS: [&str; 11] = [
    "tool_version",
    "runner",
    "calibration",
    "calibration_sha256",
    "out_root",
    "done",
    "skipped",
    "failed",
    "points",
    "elapsed_s",
    "recordings",
];

#[test]
fn a_second_run_skips_everything_and_a_second_calibration_makes_a_second_set() {
    let a = archive();
    let out = a.scratch.join("twice");
    let (first, summary) = batch(&a.dir, &a.calibration, &out, &[]);
    assert_eq!(first.status.code(), Some(3), "the damaged recording fails");
    assert_keys(&summary, &SUMMARY_KEYS);
    let expected = expected_statuses("done");
    assert_eq!(statuses(&summary), expected);
    let row = |name: &str| {
        summary["recordings"]
            .as_array()
            .unwrap()
            .iter()
            .find(|r| r["recording"] == name)
            .unwrap()
            .clone()
    };
    let damaged = row("damaged");
    let reason = damaged["reason"].as_str().unwrap();
    assert!(
        reason.contains("damaged.mcap") && reason.contains("cut short"),
        "{reason}"
    );
    assert_eq!(
        summary,
        serde_json::from_slice::<serde_json::Value>(
            &std::fs::read(out.join("batch.json")).unwrap()
        )
        .unwrap()
    );
    let rotated = row("site/r");
    assert!(
        rotated["inputs"].as_array().unwrap().len() >= 2,
        "{rotated}"
    );
    assert!(rotated["sweeps"].as_u64().unwrap() >= 2, "{rotated}");
    let made = results(&out);

    let (second, again) = batch(&a.dir, &a.calibration, &out, &[]);
    assert_eq!(second.status.code(), Some(3));
    let mut skipped = expected.clone();
    for r in GOOD {
        skipped.insert(r.into(), "skipped".into());
    }
    assert_eq!(statuses(&again), skipped);
    assert_eq!(
        (again["done"].as_u64(), again["points"].as_u64()),
        (Some(0), Some(0))
    );
    assert_eq!(results(&out), made, "nothing was touched");

    let (_, other) = batch(&a.dir, &a.second_calibration, &out, &[]);
    assert_eq!(statuses(&other), expected);
    let dirs = result_dirs(&out);
    assert_eq!(dirs.len(), 2 * GOOD.len(), "{dirs:?}");
    assert_eq!(results(&out).len(), 2 * made.len());
    for (file, bytes) in &made {
        assert_eq!(
            results(&out).get(file),
            Some(bytes),
            "{file} kept as it was"
        );
    }
}

#[test]
fn plan_lists_process_invocations_and_leaves_out_finished_results() {
    let a = archive();
    let out = a.scratch.join("plan");
    let plan_json = || {
        let printed = super::plan(&a.dir, &a.calibration, &out, &["--pcd"]);
        serde_json::from_slice::<serde_json::Value>(&printed).unwrap()
    };
    let plan = plan_json();
    assert_keys(
        &plan,
        &[
            "tool_version",
            "calibration",
            "calibration_sha256",
            "out_root",
            "tasks",
            "skipped",
            "failed",
        ],
    );
    assert_eq!(plan["tasks"].as_array().unwrap().len(), GOOD.len() + 1);
    let task = &plan["tasks"][0];
    assert_keys(
        task,
        &[
            "recording",
            "inputs",
            "input_sha256",
            "calibration",
            "calibration_sha256",
            "output",
            "partial",
            "expected_sweeps",
            "command",
        ],
    );
    assert_eq!(task["recording"], "a");
    // The task's own invocation, run by hand the way the plan says.
    let command: Vec<&str> = task["command"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_str().unwrap())
        .collect();
    assert_eq!(&command[..2], ["scanrig", "process"]);
    assert!(command.contains(&"--pcd"));
    let run = scanrig(&command[1..]);
    assert!(run.status.success(), "{run:?}");
    std::fs::rename(
        task["partial"].as_str().unwrap(),
        task["output"].as_str().unwrap(),
    )
    .unwrap();
    let after = plan_json();
    assert_eq!(after["tasks"].as_array().unwrap().len(), GOOD.len());
    assert_eq!(after["skipped"][0]["recording"], "a");
    // Other parameters (no --pcd) than the result's: never overwritten, failed with why.
    let (_, summary) = batch(&a.dir, &a.calibration, &out, &[]);
    let a_row = &summary["recordings"][0];
    assert_eq!(a_row["status"], "failed");
    assert!(
        a_row["reason"]
            .as_str()
            .unwrap()
            .contains("other parameters"),
        "{a_row}"
    );
}

#[test]
fn a_batch_killed_mid_way_finishes_the_rest_and_equals_a_clean_run() {
    let a = archive();
    let clean = a.scratch.join("clean");
    let killed = a.scratch.join("killed");
    batch(&a.dir, &a.calibration, &clean, &["--jobs", "1"]);

    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_scanrig"))
        .args([
            "batch",
            "process",
            path(&a.dir),
            "-c",
            path(&a.calibration),
            "-o",
            path(&killed),
            "--jobs",
            "1",
            "--json",
        ])
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    // Killed once the first result is complete and the next is being written.
    let deadline = Instant::now() + Duration::from_secs(300);
    let partial_exists = || {
        super::walk_dirs(&killed).iter().any(|d| {
            d.file_name()
                .is_some_and(|n| n.to_string_lossy().ends_with(".partial"))
                && d.join("processed.mcap").exists()
        })
    };
    while !(result_dirs(&killed).len() == 1 && partial_exists()) {
        assert!(
            Instant::now() < deadline,
            "the batch never got to its second recording"
        );
        assert!(
            child.try_wait().unwrap().is_none(),
            "the batch ended before it was killed"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    child.kill().unwrap(); // SIGKILL
    child.wait().unwrap();
    assert_eq!(result_dirs(&killed).len(), 1);

    let (_, resumed) = batch(&a.dir, &a.calibration, &killed, &["--jobs", "1"]);
    let statuses = statuses(&resumed);
    assert_eq!(
        statuses.values().filter(|s| *s == "skipped").count(),
        1,
        "{statuses:?}"
    );
    assert_eq!(
        statuses.values().filter(|s| *s == "done").count(),
        GOOD.len() - 1
    );
    assert!(!partial_exists(), "no temporary folder is left");
    // Every result equals a clean run's.
    super::assert_same_results(&killed, &clean);
}

#[test]
fn a_calibration_in_object_storage_is_refused_in_one_line_naming_it() {
    let a = archive();
    let url = "s3://team-scans/calibration/calibration.toml";
    let out = a.scratch.join("remote-calibration");
    let refused = scanrig(&["batch", "plan", path(&a.dir), "-c", url, "-o", path(&out)]);
    let stderr = String::from_utf8_lossy(&refused.stderr);
    assert_eq!(refused.status.code(), Some(1), "{stderr}");
    assert!(
        stderr.contains(url) && stderr.contains("must be a local file"),
        "{stderr}"
    );
    assert_eq!(stderr.trim().lines().count(), 1, "{stderr}");
    assert!(!out.exists(), "nothing is made for a refused batch");
}
