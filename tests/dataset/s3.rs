//! `scanrig dataset push` / `pull` and `scanrig catalog` against a real S3-compatible server
//! (SeaweedFS on loopback, credentials enforced) and a folder: round trips byte for byte,
//! resume after a push killed half-way, catch an object changed on the server, refuse
//! manifest entries that leave the folder, and fail with one clear error (exit 1) for wrong
//! credentials, a missing bucket and an unreachable endpoint. No credential ever reaches a
//! file or the output.

use std::path::Path;
use std::process::Stdio;
use std::time::{Duration, Instant};

use serde_json::Value;

use crate::common::{assert_keys, python};
use crate::s3_support::{ACCESS_KEY, SECRET_KEY, SeaweedFs, run, scanrig_without_aws};
use crate::{TITLE, assert_success, demo, path, tree_bytes};

const BUCKET: &str = "team-scans";

fn json(out: &std::process::Output) -> Value {
    assert_success(out);
    serde_json::from_slice(&out.stdout).expect("JSON on stdout")
}

/// No file of `dir` and nothing printed holds a credential.
fn assert_no_secret(dir: &Path, printed: &[&std::process::Output]) {
    for (name, bytes) in tree_bytes(dir) {
        let text = String::from_utf8_lossy(&bytes);
        assert!(
            !text.contains(SECRET_KEY) && !text.contains(ACCESS_KEY),
            "{name}"
        );
    }
    for out in printed {
        for stream in [&out.stdout, &out.stderr] {
            let text = String::from_utf8_lossy(stream);
            assert!(
                !text.contains(SECRET_KEY) && !text.contains(ACCESS_KEY),
                "{text}"
            );
        }
    }
}

#[test]
fn push_catalog_pull_verify_round_trips_the_demo_dataset_byte_for_byte() {
    let Some(python) = python() else { return };
    let server = SeaweedFs::start(&python, BUCKET);
    let url = format!("s3://{BUCKET}/field/checkerboard");
    let pushed =
        run(server
            .scanrig()
            .args(["dataset", "push", path(&demo().dataset), &url, "--json"]));
    let report = json(&pushed);
    let files = report["files"].as_u64().unwrap();
    assert_eq!(report["uploaded"].as_array().unwrap().len() as u64, files);
    // The objects on the server, read by boto3: every file and the manifest.
    let objects = server.objects(BUCKET, "field/checkerboard/");
    assert_eq!(objects.len() as u64, files + 1);

    let catalogued = run(server
        .scanrig()
        .args(["catalog", &format!("s3://{BUCKET}"), "--json"]));
    let rows = json(&catalogued);
    let rows = rows.as_array().unwrap();
    assert_eq!(rows.len(), 1, "{rows:?}");
    assert_eq!(rows[0]["kind"], "dataset");
    assert_eq!(rows[0]["name"], TITLE);
    assert_eq!(
        rows[0]["location"],
        format!("s3://{BUCKET}/field/checkerboard")
    );
    assert_eq!(rows[0]["processed"], 1);

    let tmp = tempfile::tempdir().unwrap();
    let pulled_dir = tmp.path().join("pulled");
    let pulled = run(server
        .scanrig()
        .args(["dataset", "pull", &url, path(&pulled_dir), "--json"]));
    let report = json(&pulled);
    assert_eq!(report["complete"], true);
    assert_eq!(
        tree_bytes(&pulled_dir),
        tree_bytes(&demo().dataset),
        "byte for byte"
    );
    let verified = run(scanrig_without_aws().args(["dataset", "verify", path(&pulled_dir)]));
    assert_success(&verified);
    assert_no_secret(&pulled_dir, &[&pushed, &catalogued, &pulled, &verified]);

    // A second pull finds everything in place and downloads nothing.
    let again = json(&run(server.scanrig().args([
        "dataset",
        "pull",
        &url,
        path(&pulled_dir),
        "--json",
    ])));
    assert_eq!(again["downloaded"].as_array().unwrap().len(), 0);
}

#[test]
fn a_push_killed_half_way_resumes_uploading_only_what_is_missing() {
    let Some(python) = python() else { return };
    let server = SeaweedFs::start(&python, BUCKET);
    let url = format!("s3://{BUCKET}/resume");
    let mut child = server
        .scanrig()
        .args(["dataset", "push", path(&demo().dataset), &url])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    // Kill it (SIGKILL, by its pid) once some objects are up.
    let deadline = Instant::now() + Duration::from_secs(120);
    while Instant::now() < deadline && child.try_wait().unwrap().is_none() {
        if !server.objects(BUCKET, "resume/").is_empty() {
            child.kill().unwrap();
            break;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let status = child.wait().unwrap();
    let after_kill = server.objects(BUCKET, "resume/");
    assert!(
        !status.success(),
        "the push finished before it could be killed"
    );
    assert!(
        !after_kill.iter().any(|(k, _)| k == "resume/dataset.json"),
        "a half-pushed dataset has no manifest"
    );
    let report = json(&run(server.scanrig().args([
        "dataset",
        "push",
        path(&demo().dataset),
        &url,
        "--json",
    ])));
    let skipped: Vec<&str> = report["skipped"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_str().unwrap())
        .collect();
    let uploaded = report["uploaded"].as_array().unwrap();
    assert!(!skipped.is_empty() && !uploaded.is_empty(), "{report}");
    // Only objects that were on the server before the kill were skipped. (Not every one of
    // them: the server lists an object whose upload the kill cut short, and the resumed push
    // rightly sends that one again, its size or SHA-256 not matching.)
    let on_server: Vec<String> = after_kill
        .iter()
        .map(|(k, _)| k.trim_start_matches("resume/").to_owned())
        .collect();
    for skipped in &skipped {
        assert!(
            on_server.iter().any(|k| k.as_str() == *skipped),
            "{skipped} skipped but not on the server after the kill: {on_server:?}"
        );
    }
    assert_eq!(
        (skipped.len() + uploaded.len()) as u64,
        report["files"].as_u64().unwrap()
    );
}

#[test]
fn an_object_changed_on_the_server_is_caught_by_pull() {
    let Some(python) = python() else { return };
    let server = SeaweedFs::start(&python, BUCKET);
    let url = format!("s3://{BUCKET}/changed");
    json(&run(server.scanrig().args([
        "dataset",
        "push",
        path(&demo().dataset),
        &url,
        "--json",
    ])));
    // Someone replaces the calibration on the server with another file.
    let tmp = tempfile::tempdir().unwrap();
    let other = tmp.path().join("other.toml");
    let mut bytes = std::fs::read(demo().dataset.join("calibration/calibration.toml")).unwrap();
    bytes.extend_from_slice(b"\n# edited on the server\n");
    std::fs::write(&other, bytes).unwrap();
    server.boto3(&[
        "put",
        BUCKET,
        "changed/calibration/calibration.toml",
        path(&other),
    ]);

    let target = tmp.path().join("pulled");
    let out = run(server
        .scanrig()
        .args(["dataset", "pull", &url, path(&target), "--json"]));
    assert_eq!(out.status.code(), Some(3));
    let report: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(report["complete"], false);
    assert_eq!(report["changed"][0]["path"], "calibration/calibration.toml");
    assert!(
        !target.join("calibration/calibration.toml").exists(),
        "not renamed into place"
    );
    assert!(
        !target.join("dataset.json").exists(),
        "never looks complete"
    );
    let leftovers: Vec<String> = tree_bytes(&target)
        .into_keys()
        .filter(|k| k.contains(".partial"))
        .collect();
    assert!(leftovers.is_empty(), "{leftovers:?}");
}

#[test]
fn wrong_credentials_a_missing_bucket_and_no_server_each_fail_with_one_clear_error() {
    let Some(python) = python() else { return };
    let server = SeaweedFs::start(&python, BUCKET);
    let dataset = path(&demo().dataset);
    let wrong_key = run(server
        .scanrig()
        .env("AWS_SECRET_ACCESS_KEY", "not-the-secret")
        .args(["dataset", "push", dataset, &format!("s3://{BUCKET}/x")]));
    let missing_bucket =
        run(server
            .scanrig()
            .args(["dataset", "push", dataset, "s3://no-such-bucket/x"]));
    // A port nothing listens on.
    let closed = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let closed_port = closed.local_addr().unwrap().port();
    drop(closed);
    let unreachable = run(server.scanrig().args([
        "catalog",
        "s3://team-scans",
        "--endpoint",
        &format!("http://127.0.0.1:{closed_port}"),
    ]));
    for (out, expected) in [
        (&wrong_key, "refused the credentials"),
        (&missing_bucket, "the bucket does not exist"),
        (&unreachable, "cannot reach http://127.0.0.1"),
    ] {
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{stderr}");
        assert!(
            stderr.contains(expected),
            "{expected:?} missing from: {stderr}"
        );
        assert_eq!(stderr.lines().count(), 1, "one error line: {stderr}");
        assert!(!stderr.contains("not-the-secret") && !stderr.contains(SECRET_KEY));
    }
}

#[test]
fn push_and_pull_through_a_folder_round_trip_and_refuse_entries_leaving_it() {
    let tmp = tempfile::tempdir().unwrap();
    let share = tmp.path().join("share/checkerboard");
    json(&run(scanrig_without_aws().args([
        "dataset",
        "push",
        path(&demo().dataset),
        path(&share),
        "--json",
    ])));
    let again = json(&run(scanrig_without_aws().args([
        "dataset",
        "push",
        path(&demo().dataset),
        path(&share),
        "--json",
    ])));
    assert_eq!(again["uploaded"].as_array().unwrap().len(), 0, "{again}");
    assert_keys(
        &again,
        &[
            "dir",
            "target",
            "files",
            "uploaded",
            "skipped",
            "bytes_uploaded",
            "bytes_total",
            "elapsed_s",
        ],
    );
    let pulled = tmp.path().join("pulled");
    let report = json(&run(scanrig_without_aws().args([
        "dataset",
        "pull",
        path(&share),
        path(&pulled),
        "--json",
    ])));
    assert_keys(
        &report,
        &[
            "source",
            "dir",
            "files",
            "complete",
            "downloaded",
            "skipped",
            "changed",
            "bytes_downloaded",
            "elapsed_s",
        ],
    );
    assert_eq!(tree_bytes(&pulled), tree_bytes(&demo().dataset));

    // A manifest whose entry climbs out of the target folder is refused before any download.
    let evil = tmp.path().join("evil");
    std::fs::create_dir_all(&evil).unwrap();
    let mut manifest: Value =
        serde_json::from_slice(&std::fs::read(demo().dataset.join("dataset.json")).unwrap())
            .unwrap();
    manifest["files"][0]["path"] = Value::from("../../escaped.txt");
    std::fs::write(
        evil.join("dataset.json"),
        serde_json::to_vec(&manifest).unwrap(),
    )
    .unwrap();
    let target = tmp.path().join("victim/inside");
    let out = run(scanrig_without_aws().args(["dataset", "pull", path(&evil), path(&target)]));
    assert_eq!(out.status.code(), Some(1));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("`..` is not allowed"), "{stderr}");
    assert!(!tmp.path().join("escaped.txt").exists());
}

#[test]
fn catalog_lists_datasets_and_loose_recordings_with_their_processed_versions() {
    let tmp = tempfile::tempdir().unwrap();
    let root = tmp.path().join("scans");
    crate::copy_tree(&demo().dataset, &root.join("checkerboard"));
    std::fs::create_dir_all(root.join("loose")).unwrap();
    std::fs::copy(demo().dir.join("raw.mcap"), root.join("loose/field.mcap")).unwrap();
    // The same size as the dataset's raw recording, one byte of its data changed: a
    // candidate by size that its hash rules out.
    let mut altered = std::fs::read(demo().dir.join("raw.mcap")).unwrap();
    let middle = altered.len() / 2;
    altered[middle] ^= 0x01;
    std::fs::write(root.join("loose/altered.mcap"), &altered).unwrap();
    // A recording cut short (no summary to describe it) and a file that is not MCAP at all:
    // each still gets its row, the second with the reason.
    std::fs::write(root.join("loose/torn.mcap"), &altered[..middle]).unwrap();
    std::fs::write(
        root.join("loose/notes.mcap"),
        "field notes, not a recording\n",
    )
    .unwrap();
    let html = tmp.path().join("catalog.html");
    let out =
        run(scanrig_without_aws().args(["catalog", path(&root), "--csv", "--html", path(&html)]));
    assert_success(&out);
    let csv = String::from_utf8_lossy(&out.stdout);
    let lines: Vec<&str> = csv.lines().collect();
    assert_eq!(
        lines[0],
        "kind,location,name,start,duration_s,sweeps,bytes,devices,note,calibrations,processed"
    );
    assert_eq!(lines.len(), 6, "{csv}");
    assert!(
        lines[1].starts_with("dataset,") && lines[1].contains(TITLE),
        "{csv}"
    );
    assert!(
        lines[2].starts_with("recording,") && lines[2].contains("altered.mcap"),
        "{csv}"
    );
    assert!(
        lines[3].starts_with("recording,") && lines[3].contains("field.mcap"),
        "{csv}"
    );
    // Processed versions: the dataset's result was made from the recording `field.mcap` is
    // a copy of; none was made from the altered one.
    assert!(lines[3].ends_with(",1"), "{csv}");
    assert!(lines[2].ends_with(",0"), "{csv}");
    assert!(
        lines[4].starts_with("recording,")
            && lines[4].contains("notes.mcap")
            && lines[4].contains("no readable MCAP summary")
            && lines[4].contains("not an MCAP file"),
        "{csv}"
    );
    let torn: Vec<&str> = lines[5].split(',').collect();
    assert_eq!(
        (torn[2], torn[3], torn[5], torn[8]),
        ("torn.mcap", "", "0", ""),
        "a file cut short: nothing known but its size: {csv}"
    );
    let field = lines[3];
    // The loose recording's row, from its summary alone, agrees with the manifest's
    // description of the same file.
    let manifest: Value =
        serde_json::from_slice(&std::fs::read(demo().dataset.join("dataset.json")).unwrap())
            .unwrap();
    let recording = &manifest["recordings"][0];
    assert!(
        field.contains(recording["start"].as_str().unwrap()),
        "{csv}"
    );
    assert!(
        field.contains(&format!(",{},", recording["sweeps"])),
        "{csv}"
    );
    let device = &recording["devices"][0];
    assert!(field.contains(&format!(
        "{} {}",
        device["model"].as_str().unwrap(),
        device["serial"].as_str().unwrap()
    )));
    let page = std::fs::read_to_string(&html).unwrap();
    assert!(page.contains(TITLE) && page.contains("field.mcap"));
    assert_eq!(
        page.matches("<img src=\"data:").count(),
        2,
        "both previews embedded"
    );
}

#[test]
fn catalog_counts_the_processed_versions_of_loose_recordings_in_a_bucket() {
    let Some(python) = python() else { return };
    let server = SeaweedFs::start(&python, BUCKET);
    assert_success(&run(server.scanrig().args([
        "dataset",
        "push",
        path(&demo().dataset),
        &format!("s3://{BUCKET}/datasets/checkerboard"),
    ])));
    // Loose objects put by boto3, without the SHA-256 metadata push stores: the raw
    // recording (hashed by reading it, since results name an input of its size), the demo's
    // processed file made from it, and a recording nothing was made from.
    let loose = [
        ("loose/field.mcap", "raw.mcap"),
        ("loose/out/processed.mcap", "processed.mcap"),
        ("loose/corner.mcap", "scanner_30dps.mcap"),
    ];
    for (key, file) in loose {
        server.boto3(&["put", BUCKET, key, path(&demo().dir.join(file))]);
    }
    let rows = json(&run(server.scanrig().args([
        "catalog",
        &format!("s3://{BUCKET}"),
        "--json",
    ])));
    let rows: Vec<(String, String, u64)> = rows
        .as_array()
        .unwrap()
        .iter()
        .map(|r| {
            (
                r["location"].as_str().unwrap().to_owned(),
                r["kind"].as_str().unwrap().to_owned(),
                r["processed"].as_u64().unwrap(),
            )
        })
        .collect();
    let row = |key: &str, kind: &str, processed: u64| {
        (format!("s3://{BUCKET}/{key}"), kind.to_owned(), processed)
    };
    assert_eq!(
        rows,
        [
            row("datasets/checkerboard", "dataset", 1),
            row("loose/corner.mcap", "recording", 0),
            // The dataset's result and the loose one both name the raw recording.
            row("loose/field.mcap", "recording", 2),
            row("loose/out/processed.mcap", "processed", 0),
        ]
    );
}

#[test]
fn credentials_come_from_the_named_profile_of_the_aws_files() {
    let Some(python) = python() else { return };
    let server = SeaweedFs::start(&python, BUCKET);
    let home = tempfile::tempdir().unwrap();
    let aws = home.path().join(".aws");
    std::fs::create_dir_all(&aws).unwrap();
    std::fs::write(
        aws.join("credentials"),
        format!(
            "[default]\naws_access_key_id = someone-else\naws_secret_access_key = not-the-secret\n\n\
             [field-team]\naws_access_key_id = {ACCESS_KEY}\naws_secret_access_key = {SECRET_KEY}\n"
        ),
    )
    .unwrap();
    std::fs::write(
        aws.join("config"),
        "[profile field-team]\nregion = eu-north-1\n",
    )
    .unwrap();
    let with_profile = |profile: &str| {
        let mut command = scanrig_without_aws();
        command
            .env("HOME", home.path())
            .env("AWS_PROFILE", profile)
            .env("AWS_ENDPOINT_URL", &server.endpoint);
        command
    };
    let url = format!("s3://{BUCKET}/profile/checkerboard");
    let pushed = run(with_profile("field-team").args([
        "dataset",
        "push",
        path(&demo().dataset),
        &url,
        "--json",
    ]));
    let report = json(&pushed);
    assert_eq!(
        server.objects(BUCKET, "profile/checkerboard/").len() as u64,
        report["files"].as_u64().unwrap() + 1
    );
    // The default profile's key is refused: the profile named is the one used.
    let refused = run(with_profile("default").args(["catalog", &url]));
    let stderr = String::from_utf8_lossy(&refused.stderr);
    assert_eq!(refused.status.code(), Some(1), "{stderr}");
    assert!(stderr.contains("refused the credentials"), "{stderr}");
    for out in [&pushed, &refused] {
        for stream in [&out.stdout, &out.stderr] {
            let text = String::from_utf8_lossy(stream);
            assert!(
                !text.contains(SECRET_KEY) && !text.contains("not-the-secret"),
                "{text}"
            );
        }
    }
}
