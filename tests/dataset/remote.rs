//! Recordings read straight from a real S3-compatible server (SeaweedFS on loopback): `info`
//! reads the summary alone, `process s3://…` makes the same sweeps and depth maps as on the
//! local file, a window of a tenth of the recording fetches well under half of it (counted
//! by the source's own request path) and `filter` cuts it as from the file, `calibrate …
//! --mcap s3://…` fits what it fits on the local files, a prefix ending in `/` is the rotated
//! parts under it processed as one recording, a calibration file may be an object too, and a
//! missing object (recording or calibration) or wrong credentials give one clear error and
//! exit 1.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use scanrig_core::rig::{Calibration, Section};
use scanrig_log::msg::sensor_msgs::{Image, PointCloud2};
use scanrig_log::{
    AttachmentTimes, ChannelId, ChunkCompression, Filter, LogReader, LogWriter, MessageTimes,
    Rotation, WriterOptions,
};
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

/// The `inputs` of a processed file's `scanrig.provenance` record.
fn provenance_inputs(processed: &Path) -> Value {
    serde_json::from_str(&provenance_field(processed, "inputs")).unwrap()
}

/// A field of a processed file's `scanrig.provenance` record.
fn provenance_field(processed: &Path, key: &str) -> String {
    let provenance = LogReader::open(&[processed])
        .unwrap()
        .metadata()
        .unwrap()
        .into_iter()
        .find(|m| m.name == "scanrig.provenance")
        .unwrap();
    provenance.metadata[key].clone()
}

/// `scanrig process` with the demo's calibration file.
fn process(server: &SeaweedFs, input: &str, out: &Path, window: &[&str]) -> Value {
    let calibration = demo().dir.join("calibration.toml");
    process_with(server, input, path(&calibration), out, window)
}

fn process_with(
    server: &SeaweedFs,
    input: &str,
    calibration: &str,
    out: &Path,
    window: &[&str],
) -> Value {
    let mut command = server.scanrig();
    command.args([
        "process",
        input,
        "-c",
        calibration,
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
    println!("info s3://…: fetched {info_fetched} of {size} bytes");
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
    println!("process s3://…: fetched {fetched} of {size} bytes");
    assert!(
        fetched <= size + (1 << 20),
        "{fetched} bytes fetched of {size}: a chunk twice"
    );
    let inputs = provenance_inputs(&tmp.path().join("whole/processed.mcap"));
    assert_eq!(inputs[0]["file"], raw_url.as_str());
    assert_eq!(
        inputs[0]["sha256"],
        scanrig_core::digest::sha256_file(&raw).unwrap().0
    );

    // A tenth of the recording, from its middle: well under half of the bytes (31 % on the
    // demo recording: its stretch, 5 s before to 0.5 s after its sweeps, is about a quarter),
    // and the same sweeps as that window of the local file.
    let duration_s = local["duration_s"].as_f64().unwrap();
    let (start, end) = (0.45 * duration_s, 0.55 * duration_s);
    let window = [
        "--start".to_owned(),
        format!("{start:.3}"),
        "--end".to_owned(),
        format!("{end:.3}"),
    ];
    let window: Vec<&str> = window.iter().map(String::as_str).collect();
    // The calibration from the pushed dataset too.
    let calibration_url = format!("{url}/calibration/calibration.toml");
    let from_s3 = process_with(
        &server,
        &raw_url,
        &calibration_url,
        &tmp.path().join("window-s3"),
        &window,
    );
    let fetched = from_s3["fetched_bytes"].as_u64().unwrap();
    println!(
        "process s3://… --start {start:.3} --end {end:.3}: fetched {fetched} of {size} bytes ({:.1} %)",
        fetched as f64 * 100.0 / size as f64
    );
    assert!(
        fetched * 100 < size * 40,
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
    let processed = tmp.path().join("window-s3/processed.mcap");
    assert_eq!(provenance_field(&processed, "calibration"), calibration_url);
    assert_eq!(
        provenance_field(&processed, "calibration_sha256"),
        scanrig_core::digest::sha256_file(&demo().dir.join("calibration.toml"))
            .unwrap()
            .0
    );

    // `filter` cuts the same window out of the object as out of the local file.
    let cut = |input: &str, name: &str| {
        let out = tmp.path().join(name);
        let mut command = server.scanrig();
        command.args(["filter", input, "-o", path(&out), "--json"]);
        command.args(&window);
        json(&run(&mut command));
        LogReader::open(&[&out])
            .unwrap()
            .messages(&Filter::default())
            .map(|m| {
                let m = m.unwrap();
                (m.topic().to_owned(), m.log_time_ns, m.data)
            })
            .collect::<Vec<_>>()
    };
    let cut_from_s3 = cut(&raw_url, "cut-s3.mcap");
    assert!(cut_from_s3.len() > 1000, "{} messages", cut_from_s3.len());
    assert!(
        cut_from_s3 == cut(path(&raw), "cut-file.mcap"),
        "the cuts of the object and of the file differ"
    );

    // A missing object and wrong credentials: one clear error each, exit 1.
    let missing = format!("s3://{BUCKET}/site-a/absent.mcap");
    let no_object = run(server.scanrig().args(["info", &missing]));
    let wrong_key = run(server
        .scanrig()
        .env("AWS_SECRET_ACCESS_KEY", "not-the-secret")
        .args(["info", &raw_url]));
    let missing_calibration = format!("s3://{BUCKET}/site-a/absent.toml");
    let no_calibration = run(server.scanrig().args([
        "process",
        path(&raw),
        "-c",
        &missing_calibration,
        "-o",
        path(&tmp.path().join("no-calibration")),
    ]));
    for (out, says, names) in [
        (&no_object, "no such object", &missing),
        (&wrong_key, "refused the credentials", &raw_url),
        (&no_calibration, "no such object", &missing_calibration),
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

#[test]
fn calibrate_scanner_on_recordings_in_object_storage_gives_the_local_files_result() {
    let Some(python) = python() else { return };
    let server = SeaweedFs::start(&python, BUCKET);
    let sessions = ["scanner_30dps.mcap", "scanner_60dps.mcap"];
    for session in sessions {
        let key = format!("corner/{session}");
        server.boto3(&["put", BUCKET, &key, path(&demo().dir.join(session))]);
    }
    let tmp = tempfile::tempdir().unwrap();
    let calibrate = |inputs: [String; 2], output: &Path| {
        let mut report = json(&run(server.scanrig().args([
            "calibrate",
            "scanner",
            "--floor-level",
            "--walls-plumb",
            "--mcap",
            &inputs[0],
            &inputs[1],
            "-o",
            path(output),
            "--json",
        ])));
        report.as_object_mut().unwrap().remove("output");
        (report, Calibration::load(output).unwrap())
    };
    let (local, local_file) = calibrate(
        sessions.map(|s| path(&demo().dir.join(s)).to_owned()),
        &tmp.path().join("local.toml"),
    );
    let (remote, remote_file) = calibrate(
        sessions.map(|s| format!("s3://{BUCKET}/corner/{s}")),
        &tmp.path().join("remote.toml"),
    );
    assert_eq!(remote, local, "the fit, its residuals and its warnings");
    assert_eq!(remote_file.scanner, local_file.scanner);
    // The inputs are named and identified by SHA-256 alike.
    let inputs = |c: &Calibration| -> Vec<(String, String)> {
        c.estimation[&Section::Scanner]
            .inputs
            .iter()
            .map(|i| (i.file.clone(), i.sha256.clone()))
            .collect()
    };
    assert_eq!(inputs(&remote_file), inputs(&local_file));
    assert_eq!(inputs(&local_file).len(), sessions.len());
}

/// The demo's recording rewritten into `parts` files by rotation (every message, metadata
/// record and attachment in each, as the recorder rotates), in `dir`.
fn rotated_copy(recording: &Path, dir: &Path, parts: u64) -> Vec<PathBuf> {
    let reader = LogReader::open(&[recording]).unwrap();
    let info = scanrig_log::info(recording).unwrap();
    let (start_ns, end_ns) = (info.start_ns.unwrap(), info.end_ns.unwrap());
    let writer = LogWriter::create(
        dir.join("field.mcap"),
        WriterOptions {
            rotation: Some(Rotation {
                max_bytes: None,
                max_duration_ns: Some((end_ns - start_ns) / parts + 1),
            }),
            compression: ChunkCompression::Lz4,
            ..WriterOptions::default()
        },
    )
    .unwrap();
    for m in reader.metadata().unwrap() {
        writer.write_metadata(&m.name, m.metadata).unwrap();
    }
    for a in reader.attachments().unwrap() {
        let times = AttachmentTimes {
            log_time_ns: a.log_time,
            create_time_ns: a.create_time,
        };
        writer
            .attach_with_times(&a.name, &a.media_type, times, &a.data)
            .unwrap();
    }
    let mut channels: BTreeMap<String, ChannelId> = BTreeMap::new();
    let mut cursor = reader.cursor(&Filter::default());
    while let Some(message) = cursor.next() {
        let message = message.unwrap();
        let channel = message.channel();
        let id = match channels.get(&channel.topic) {
            Some(&id) => id,
            None => {
                let schema = channel
                    .schema
                    .as_ref()
                    .map(|s| (s.name.as_str(), s.encoding.as_str(), &s.data[..]));
                let id = writer
                    .add_raw_channel(
                        &channel.topic,
                        schema,
                        &channel.message_encoding,
                        channel.metadata.clone(),
                    )
                    .unwrap();
                channels.insert(channel.topic.clone(), id);
                id
            }
        };
        let times = MessageTimes {
            log_time_ns: message.log_time_ns,
            publish_time_ns: message.publish_time_ns,
        };
        writer
            .write_raw(id, Some(message.sequence), times, message.data)
            .unwrap();
    }
    let written = writer.finish().unwrap();
    assert_eq!(written.len() as u64, parts, "{written:?}");
    written
}

#[test]
fn a_prefix_ending_in_a_slash_is_the_parts_under_it_processed_as_one_recording() {
    let Some(python) = python() else { return };
    let server = SeaweedFs::start(&python, BUCKET);
    let tmp = tempfile::tempdir().unwrap();
    let raw = demo().dir.join("raw.mcap");
    // Four parts: a window from 0.45 to 0.55 of the recording spans the second and third.
    let parts = rotated_copy(&raw, tmp.path(), 4);
    let mut urls = Vec::new();
    for part in &parts {
        let name = part.file_name().unwrap().to_str().unwrap();
        server.boto3(&["put", BUCKET, &format!("rotated/{name}"), path(part)]);
        urls.push(format!("s3://{BUCKET}/rotated/{name}"));
        std::fs::remove_file(part).unwrap();
    }
    // Neither an object of another kind nor one in a deeper folder is a part.
    let other = demo().dir.join("scanner_30dps.mcap");
    server.boto3(&["put", BUCKET, "rotated/older/field_0001.mcap", path(&other)]);
    server.boto3(&[
        "put",
        BUCKET,
        "rotated/notes.txt",
        path(&demo().dir.join("calibration.toml")),
    ]);

    let info = json(&run(server.scanrig().args(["info", path(&raw), "--json"])));
    let duration_s = info[0]["duration_s"].as_f64().unwrap();
    let window = [
        "--start".to_owned(),
        format!("{:.3}", 0.45 * duration_s),
        "--end".to_owned(),
        format!("{:.3}", 0.55 * duration_s),
    ];
    let window: Vec<&str> = window.iter().map(String::as_str).collect();
    let prefix = format!("s3://{BUCKET}/rotated/");
    let from_parts = process(&server, &prefix, &tmp.path().join("parts"), &window);
    let from_file = process(&server, path(&raw), &tmp.path().join("file"), &window);
    assert!(from_parts["sweeps"].as_u64().unwrap() >= 1, "{from_parts}");
    assert_eq!(from_parts["sweeps"], from_file["sweeps"]);
    assert_eq!(from_parts["first_scan_ns"], from_file["first_scan_ns"]);
    assert_eq!(
        sweeps_and_depth(&tmp.path().join("parts/processed.mcap")),
        sweeps_and_depth(&tmp.path().join("file/processed.mcap")),
        "the parts processed as the recording they were cut from"
    );
    // The provenance names the parts, in name order.
    let inputs = provenance_inputs(&tmp.path().join("parts/processed.mcap"));
    let named: Vec<&str> = inputs
        .as_array()
        .unwrap()
        .iter()
        .map(|i| i["file"].as_str().unwrap())
        .collect();
    assert_eq!(named, urls);
}
