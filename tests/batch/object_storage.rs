//! A batch from and into a real S3-compatible server (SeaweedFS on loopback, credentials
//! enforced): the archive pushed under one prefix, its results published under another. They
//! equal a local batch of the same recordings; a second run (endpoint as a flag this time)
//! skips everything and touches nothing; a result cut short in its upload (no
//! `processed.mcap`, a stray object) is made again; and the plan's tasks name only `s3://`
//! inputs and outputs, so a worker needs no copy of the archive.

use std::path::Path;
use std::process::{Command, Output};

use serde_json::Value;

use super::archive::{GOOD, archive, expected_statuses as expected};
use super::{batch, json_of, path, results, results_read_from, statuses};
use crate::common::python;
use crate::s3_support::{SeaweedFs, run};

pub const BUCKET: &str = "scans";
pub const SOURCE: &str = "s3://scans/season";

/// The archive under `s3://scans/season/`, uploaded by an independent client.
pub fn serve_archive(python: &Path) -> SeaweedFs {
    let server = SeaweedFs::start(python, BUCKET);
    server.boto3(&["upload", BUCKET, "season", path(&archive().dir)]);
    server
}

/// How the server is named to scanrig.
#[derive(Clone, Copy)]
pub enum Endpoint {
    /// `AWS_ENDPOINT_URL`.
    Environment,
    /// `--endpoint`.
    Flag,
}

/// `scanrig batch SUBCOMMAND SOURCE -c CALIBRATION -o OUT --json` against `server`.
pub fn batch_command(
    server: &SeaweedFs,
    subcommand: &str,
    out: &str,
    endpoint: Endpoint,
) -> Command {
    let mut command = server.scanrig();
    command.args([
        "batch",
        subcommand,
        SOURCE,
        "-c",
        path(&archive().calibration),
        "-o",
        out,
        "--json",
    ]);
    if let Endpoint::Flag = endpoint {
        command
            .env_remove("AWS_ENDPOINT_URL")
            .args(["--endpoint", &server.endpoint]);
    }
    command
}

/// `scanrig batch process` into `out`: its exit status and summary.
fn batch_s3(server: &SeaweedFs, out: &str, endpoint: Endpoint) -> (Output, Value) {
    let out = run(&mut batch_command(server, "process", out, endpoint));
    let json = json_of(&out);
    (out, json)
}

/// `scanrig batch plan` into `out`, which must succeed: the plan.
fn plan_s3(server: &SeaweedFs, out: &str) -> Value {
    let printed = run(&mut batch_command(
        server,
        "plan",
        out,
        Endpoint::Environment,
    ));
    assert!(printed.status.success(), "{printed:?}");
    json_of(&printed)
}

/// The objects under `prefix`, downloaded into `dir` by the independent client.
fn download(server: &SeaweedFs, prefix: &str, dir: &Path) {
    server.boto3(&["download", BUCKET, prefix, path(dir)]);
}

#[test]
fn a_batch_from_s3_into_s3_equals_a_local_one_and_a_second_run_skips_everything() {
    let Some(python) = python() else { return };
    let a = archive();
    let server = serve_archive(&python);
    let scratch = a.scratch.join("s3");
    let out = "s3://scans/processed";

    let (first, summary) = batch_s3(&server, out, Endpoint::Environment);
    assert_eq!(first.status.code(), Some(3), "the damaged recording fails");
    assert_eq!(statuses(&summary), expected("done"));
    assert_eq!(summary["out_root"], out);
    for row in summary["recordings"].as_array().unwrap() {
        for input in row["inputs"].as_array().unwrap() {
            assert!(input.as_str().unwrap().starts_with(SOURCE), "{row}");
        }
    }
    let published = server.objects(BUCKET, "processed/");
    let marker = |name: &str| published.iter().any(|(key, _)| key == name);
    assert!(marker("processed/batch.json"), "{published:?}");
    let done = summary["recordings"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|r| r["status"] == "done");
    for row in done {
        let output = row["output"].as_str().unwrap();
        let key = format!("{}/processed.mcap", &output["s3://scans/".len()..]);
        assert!(marker(&key), "{key} in {published:?}");
    }

    // The same recordings processed from the local archive into a local folder.
    let local = scratch.join("local");
    let (_, local_summary) = batch(&a.dir, &a.calibration, &local, &[]);
    assert_eq!(statuses(&local_summary), expected("done"));
    assert_eq!(summary["points"], local_summary["points"]);
    let fetched = scratch.join("fetched");
    download(&server, "processed", &fetched);
    let from_store = results_read_from(&fetched, &format!("{SOURCE}/"));
    let made_here = results_read_from(&local, &format!("{}/", a.dir.display()));
    assert_eq!(
        from_store.keys().collect::<Vec<_>>(),
        made_here.keys().collect::<Vec<_>>()
    );
    assert!(from_store == made_here, "the same results, file by file");
    let summary_there: Value =
        serde_json::from_slice(&std::fs::read(fetched.join("batch.json")).unwrap()).unwrap();
    assert_eq!(summary_there, summary);

    // Again, the endpoint as a flag instead of AWS_ENDPOINT_URL: nothing to do.
    let (second, again) = batch_s3(&server, out, Endpoint::Flag);
    assert_eq!(second.status.code(), Some(3));
    assert_eq!(statuses(&again), expected("skipped"));
    assert_eq!(
        (again["done"].as_u64(), again["points"].as_u64()),
        (Some(0), Some(0))
    );
    let without_summary = |objects: Vec<(String, u64)>| {
        objects
            .into_iter()
            .filter(|(key, _)| key != "processed/batch.json")
            .collect::<Vec<_>>()
    };
    assert_eq!(
        without_summary(server.objects(BUCKET, "processed/")),
        without_summary(published.clone()),
        "nothing was touched"
    );

    // A result cut short in its upload: its processed.mcap (the last object sent) missing and
    // a stray object beside its files. Never taken as done: cleared and made again.
    let row = again["recordings"]
        .as_array()
        .unwrap()
        .iter()
        .find(|r| r["recording"] == "filtered")
        .unwrap()
        .clone();
    let prefix = &row["output"].as_str().unwrap()["s3://scans/".len()..];
    server.boto3(&["delete", BUCKET, &format!("{prefix}/processed.mcap")]);
    let stray = scratch.join("stray.ply");
    std::fs::write(&stray, b"half a cloud").unwrap();
    server.boto3(&[
        "put",
        BUCKET,
        &format!("{prefix}/ply/sweep_9999.ply"),
        path(&stray),
    ]);
    let (_, resumed) = batch_s3(&server, out, Endpoint::Environment);
    let mut redone = expected("skipped");
    redone.insert("filtered".into(), "done".into());
    assert_eq!(statuses(&resumed), redone);
    let refetched = scratch.join("refetched");
    download(&server, "processed", &refetched);
    assert!(
        results_read_from(&refetched, &format!("{SOURCE}/")) == from_store,
        "the stray object is gone and the result is whole again"
    );
    assert_eq!(results(&refetched).len(), results(&fetched).len());
}

#[test]
fn an_s3_plan_names_only_s3_inputs_and_outputs_and_its_tasks_run_from_anywhere() {
    let Some(python) = python() else { return };
    let server = serve_archive(&python);
    let out = "s3://scans/planned";
    let plan = plan_s3(&server, out);
    assert_eq!(plan["out_root"], out);
    let tasks = plan["tasks"].as_array().unwrap();
    assert_eq!(tasks.len(), GOOD.len() + 1);
    for task in tasks {
        assert!(task["partial"].is_null(), "{task}");
        assert!(task["output"].as_str().unwrap().starts_with(out), "{task}");
        for input in task["inputs"].as_array().unwrap() {
            assert!(input.as_str().unwrap().starts_with(SOURCE), "{task}");
        }
    }
    // A task's command run as is, in a folder of its own: it publishes the result.
    let task = tasks.iter().find(|t| t["recording"] == "a").unwrap();
    let words: Vec<&str> = task["command"]
        .as_array()
        .unwrap()
        .iter()
        .map(|w| w.as_str().unwrap())
        .collect();
    let elsewhere = tempfile::tempdir().unwrap();
    // The temporary result of a run that was killed outright, left in the temporary
    // directory: the next run clears it.
    let temporary = tempfile::tempdir().unwrap();
    let mut killed = std::process::Command::new("true").spawn().unwrap();
    let gone = killed.id();
    killed.wait().unwrap();
    let abandoned = temporary
        .path()
        .join(format!("scanrig-process-{gone}-Xy12z/result"));
    std::fs::create_dir_all(&abandoned).unwrap();
    std::fs::write(abandoned.join("processed.mcap"), b"cut short").unwrap();
    let mut command = server.scanrig();
    command
        .args(&words[1..])
        .current_dir(elsewhere.path())
        .env("TMPDIR", temporary.path());
    let ran = run(&mut command);
    assert!(ran.status.success(), "{ran:?}");
    let left: Vec<_> = std::fs::read_dir(temporary.path())
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert!(
        left.is_empty(),
        "neither the killed run's temporary result nor this one's is left: {left:?}"
    );
    let report = json_of(&ran);
    let output = task["output"].as_str().unwrap();
    assert_eq!(
        report["outputs"]["processed"],
        format!("{output}/processed.mcap")
    );
    assert!(
        std::fs::read_dir(elsewhere.path())
            .unwrap()
            .next()
            .is_none(),
        "nothing written where it ran"
    );
    // Done: planned again, it is left out; run again by hand, it is refused.
    let again = plan_s3(&server, out);
    assert_eq!(again["tasks"].as_array().unwrap().len(), GOOD.len());
    assert_eq!(again["skipped"][0]["recording"], "a");
    let mut command = server.scanrig();
    command.args(&words[1..]);
    let refused = run(&mut command);
    assert_eq!(refused.status.code(), Some(1));
    let stderr = String::from_utf8_lossy(&refused.stderr);
    assert!(
        stderr.contains("processed.mcap") && stderr.contains("never overwritten"),
        "{stderr}"
    );
}
