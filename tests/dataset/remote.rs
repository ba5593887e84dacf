//! Recordings read straight from a real S3-compatible server (SeaweedFS on loopback): `info`
//! reads the summary alone, `process s3://…` makes the same sweeps and depth maps as on the
//! local file, a window of a tenth of the recording fetches well under half of it (counted
//! by the source's own request path), and a missing object or wrong credentials give one
//! clear error and exit 1.

use std::path::Path;

use scanrig_log::LogReader;
use scanrig_log::msg::sensor_msgs::{Image, PointCloud2};
use serde_json::Value;

use crate::common::python;
use crate::s3_support::{SeaweedFs, run};
use crate::{assert_success, demo, path};

const BUCKET: &str = "field-runs";

fn json(out: &std::process::Output) -> Value {
    assert_success(out);
    serde_json::from_slice(&out.stdout).expect("JSON on stdout")
}

/// The point clouds and depth maps of a processed file, as bytes.
fn sweeps_and_depth(processed: &Path) -> (Vec<Vec<u8>>, Vec<Vec<u8>>) {
    let reader = LogReader::open(&[processed]).unwrap();
    let clouds = reader
        .read_topic::<PointCloud2>("/sweep/points")
        .unwrap()
        .into_iter()
        .map(|(_, c)| c.data)
        .collect();
    let depth = reader
        .read_topic::<Image>("/camera/depth")
        .unwrap()
        .into_iter()
        .map(|(_, d)| d.data)
        .collect();
    (clouds, depth)
}

fn process(server: &SeaweedFs, input: &str, out: &Path, window: &[&str]) -> Value {
    let calibration = demo().dir.join("calibration.toml");
    let mut command = server.scanrig();
    command.args([
        "process",
        input,
        "-c",
        path(&calibration),
        "-o",
        path(out),
        "--json",
    ]);
    command.args(window);
    json(&run(&mut command))
}

#[test]
fn info_and_process_read_a_recording_in_object_storage_fetching_only_what_they_need() {
    let Some(python) = python() else { return };
    let server = SeaweedFs::start(&python, BUCKET);
    let url = format!("s3://{BUCKET}/site-a/checkerboard");
    assert_success(&run(server.scanrig().args([
        "dataset",
        "push",
        path(&demo().dataset),
        &url,
    ])));
    let raw_url = format!("{url}/raw/raw.mcap");
    let raw = demo().dir.join("raw.mcap");
    let size = std::fs::metadata(&raw).unwrap().len();

    // info: the summary's counts, a few kilobytes fetched.
    let remote = json(&run(server.scanrig().args(["info", &raw_url, "--json"])));
    let local = json(&run(server.scanrig().args(["info", path(&raw), "--json"])));
    let (remote, local) = (&remote[0], &local[0]);
    assert_eq!(remote["from_summary"], true);
    assert_eq!(remote["path"], raw_url.as_str());
    for key in [
        "messages",
        "start_ns",
        "end_ns",
        "file_bytes",
        "metadata",
        "complete",
    ] {
        assert_eq!(remote[key], local[key], "{key}");
    }
    let counts = |info: &Value| -> Vec<(String, u64)> {
        let topics = info["topics"].as_array().unwrap();
        topics
            .iter()
            .map(|t| {
                (
                    t["topic"].as_str().unwrap().to_owned(),
                    t["count"].as_u64().unwrap(),
                )
            })
            .collect()
    };
    assert_eq!(counts(remote), counts(local));
    let info_fetched = remote["fetched_bytes"].as_u64().unwrap();
    assert!(
        info_fetched < 256 << 10 && info_fetched * 100 < size,
        "info fetched {info_fetched} of {size} bytes"
    );

    // process: the same sweeps and depth maps as the local file's.
    let tmp = tempfile::tempdir().unwrap();
    let whole = process(&server, &raw_url, &tmp.path().join("whole"), &[]);
    assert_eq!(
        sweeps_and_depth(&tmp.path().join("whole/processed.mcap")),
        sweeps_and_depth(&demo().dir.join("processed.mcap")),
        "the sweeps and depth maps of s3:// and of the local file"
    );
    let fetched = whole["fetched_bytes"].as_u64().unwrap();
    assert!(
        fetched <= size + (1 << 20),
        "{fetched} bytes fetched of {size}: a chunk twice"
    );
    let provenance = LogReader::open(&[tmp.path().join("whole/processed.mcap")])
        .unwrap()
        .metadata()
        .unwrap()
        .into_iter()
        .find(|m| m.name == "scanrig.provenance")
        .unwrap();
    let inputs: Value = serde_json::from_str(&provenance.metadata["inputs"]).unwrap();
    assert_eq!(inputs[0]["file"], raw_url.as_str());
    assert_eq!(
        inputs[0]["sha256"],
        scanrig_core::rig::sha256_file(&raw).unwrap().0
    );

    // A tenth of the recording, from its middle: well under half of the bytes, and the same
    // sweeps as that window of the local file.
    let duration_s = local["duration_s"].as_f64().unwrap();
    let (start, end) = (0.45 * duration_s, 0.55 * duration_s);
    let window = [
        "--start".to_owned(),
        format!("{start:.3}"),
        "--end".to_owned(),
        format!("{end:.3}"),
    ];
    let window: Vec<&str> = window.iter().map(String::as_str).collect();
    let from_s3 = process(&server, &raw_url, &tmp.path().join("window-s3"), &window);
    let fetched = from_s3["fetched_bytes"].as_u64().unwrap();
    assert!(
        fetched * 10 < size * 4,
        "a tenth of the recording fetched {fetched} of {size} bytes"
    );
    assert!(from_s3["sweeps"].as_u64().unwrap() >= 1, "{from_s3}");
    let from_file = process(
        &server,
        path(&raw),
        &tmp.path().join("window-file"),
        &window,
    );
    assert_eq!(from_s3["sweeps"], from_file["sweeps"]);
    assert_eq!(from_s3["first_scan_ns"], from_file["first_scan_ns"]);
    assert_eq!(
        sweeps_and_depth(&tmp.path().join("window-s3/processed.mcap")),
        sweeps_and_depth(&tmp.path().join("window-file/processed.mcap")),
    );

    // A missing object and wrong credentials: one clear error each, exit 1.
    let missing = format!("s3://{BUCKET}/site-a/absent.mcap");
    let no_object = run(server.scanrig().args(["info", &missing]));
    let wrong_key = run(server
        .scanrig()
        .env("AWS_SECRET_ACCESS_KEY", "not-the-secret")
        .args(["info", &raw_url]));
    for (out, says, names) in [
        (&no_object, "no such object", &missing),
        (&wrong_key, "refused the credentials", &raw_url),
    ] {
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{stderr}");
        assert!(
            stderr.contains(says) && stderr.contains(names.as_str()),
            "{stderr}"
        );
        assert_eq!(stderr.trim().lines().count(), 1, "{stderr}");
        assert!(!stderr.contains("not-the-secret"), "{stderr}");
    }
}
