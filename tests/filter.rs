//! `scanrig filter` end to end on recordings written for the test: what it writes opens in
//! independent readers (rosbags, Python `mcap` with `mcap-ros2-support`) with every value
//! intact, the parts of a rotated recording merge into one file losing and repeating
//! nothing, time windows and topic choices keep exactly the messages they name, and bad
//! requests fail with a message naming what was wrong.

mod common;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use common::{
    assert_keys, json_of, python, run_python_tool, scanrig, write_every_type, write_expected,
};
use scanrig_log::msg::scanrig_msgs::{ClockSample, ScipFrame, ServoState};
use scanrig_log::msg::sensor_msgs::CompressedImage;
use scanrig_log::{Filter, LogReader, LogWriter, MessageTimes, Rotation, WriterOptions};

const T0_NS: u64 = common::T0_NS;
const MS: u64 = 1_000_000;

/// One message as read back: (topic, log time, publish time, sequence, bytes).
type Row = (String, u64, u64, u32, Vec<u8>);

fn rows(paths: &[PathBuf], filter: &Filter) -> Vec<Row> {
    LogReader::open(paths)
        .expect("opens")
        .messages(filter)
        .map(|m| {
            let m = m.expect("reads");
            (
                m.topic().to_owned(),
                m.log_time_ns,
                m.publish_time_ns,
                m.sequence,
                m.data,
            )
        })
        .collect()
}

/// A 6 s recording rotated every 2 s into parts: servo polls at 50 Hz from T0, SCIP frames at
/// 10 Hz from T0 + 0.5 s (the first scan), compressed camera frames at 5 Hz, a clock sample
/// every second; metadata and an attachment in every part. Returns the parts.
fn rotated_recording(dir: &Path) -> Vec<PathBuf> {
    let writer = LogWriter::create(
        dir.join("rotated.mcap"),
        WriterOptions {
            rotation: Some(Rotation {
                max_bytes: None,
                max_duration_ns: Some(2_000 * MS),
            }),
            ..WriterOptions::default()
        },
    )
    .expect("created");
    writer
        .write_metadata(
            "scanrig.recording",
            BTreeMap::from([("note".to_owned(), "rotated".to_owned())]),
        )
        .expect("metadata");
    writer
        .attach("rig.toml", "application/toml", T0_NS, b"[urg]\n")
        .expect("attached");
    let servo = writer
        .add_channel::<ServoState>("/servo/state")
        .expect("channel");
    let scip = writer
        .add_channel::<ScipFrame>("/urg/scip")
        .expect("channel");
    let camera = writer
        .add_channel::<CompressedImage>("/camera/image_raw/compressed")
        .expect("channel");
    let clock = writer
        .add_channel::<ClockSample>("/urg/clock")
        .expect("channel");
    let samples = common::samples();
    let times = |t: u64| MessageTimes {
        log_time_ns: t,
        publish_time_ns: t + 7,
    };
    for tick in 0..300u64 {
        let t = T0_NS + tick * 20 * MS;
        let mut state = samples.servo_state.clone();
        state.position_quarter_us = 6000 + tick as u16;
        writer.write(servo, times(t), &state).expect("servo");
        if tick >= 25 && tick % 5 == 0 {
            let mut frame = samples.scip.clone();
            frame.sequence = tick;
            writer.write(scip, times(t + MS), &frame).expect("scip");
        }
        if tick % 10 == 3 {
            writer
                .write(camera, times(t + 2 * MS), &samples.compressed)
                .expect("camera");
        }
        if tick % 50 == 7 {
            writer
                .write(clock, times(t + 3 * MS), &samples.clock)
                .expect("clock");
        }
    }
    let parts = writer.finish().expect("finished");
    assert!(parts.len() >= 3, "{parts:?}");
    parts
}

fn filter_json(args: &[&str]) -> serde_json::Value {
    let mut all = vec!["filter", "--json"];
    all.extend_from_slice(args);
    json_of(&scanrig(&all))
}

fn text(path: &Path) -> &str {
    path.to_str().expect("UTF-8 path")
}

#[test]
fn merging_rotated_parts_loses_and_repeats_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let parts = rotated_recording(dir.path());
    let out = dir.path().join("merged.mcap");
    let mut args: Vec<&str> = parts.iter().map(|p| text(p)).collect();
    args.extend(["-o", text(&out)]);
    let report = filter_json(&args);

    let original = rows(&parts, &Filter::default());
    let merged = rows(std::slice::from_ref(&out), &Filter::default());
    assert_eq!(merged.len(), 300 + 55 + 30 + 6);
    assert_eq!(
        merged, original,
        "the same messages, times, sequences and bytes"
    );
    assert!(
        merged.windows(2).all(|w| w[0].1 <= w[1].1),
        "log-time order"
    );
    assert_eq!(report["messages"], 391);
    assert_keys(
        &report,
        &[
            "output",
            "inputs",
            "topics",
            "messages",
            "time_zero_ns",
            "kept_until_ns",
            "metadata_records",
            "attachments",
            "output_bytes",
        ],
    );
    assert_eq!(report["topics"]["/urg/scip"], 55);

    // One channel per topic although every part declared its own.
    let info = scanrig_log::info(&out).unwrap();
    assert!(info.complete && info.has_summary);
    assert_eq!(info.topics.len(), 4);
    // Metadata and the attachment once each (every part repeats them), plus scanrig.filter
    // and the merged file's own image stamps (the parts' records are not copied).
    let merged_file = LogReader::open(std::slice::from_ref(&out)).unwrap();
    let attachments = merged_file.attachments().unwrap();
    assert_eq!(attachments.len(), 1);
    assert_eq!(&attachments[0].data[..], b"[urg]\n");
    let metadata = merged_file.metadata().unwrap();
    let names: Vec<&str> = metadata.iter().map(|m| m.name.as_str()).collect();
    assert_eq!(
        names,
        [
            "scanrig.recording",
            "scanrig.filter",
            "scanrig.image_stamps"
        ]
    );
    let camera = ["/camera/image_raw/compressed".to_owned()];
    let stamps = merged_file
        .image_stamps(&camera, &Filter::default())
        .unwrap()
        .expect("a record that agrees with the merged file");
    assert_eq!(stamps.len(), report["topics"][&camera[0]]);
    let record = &metadata[1].metadata;
    let inputs: Vec<serde_json::Value> = serde_json::from_str(&record["inputs"]).unwrap();
    assert_eq!(inputs.len(), parts.len());
    for (input, part) in inputs.iter().zip(&parts) {
        let (sha256, bytes) = scanrig_core::digest::sha256_file(part).unwrap();
        assert_eq!(input["sha256"], sha256.as_str());
        assert_eq!(input["bytes"], bytes);
    }
}

#[test]
fn a_time_window_keeps_exactly_the_messages_logged_inside_it_and_every_clock_sample() {
    let dir = tempfile::tempdir().unwrap();
    let parts = rotated_recording(dir.path());
    let out = dir.path().join("window.mcap");
    let mut args: Vec<&str> = parts.iter().map(|p| text(p)).collect();
    args.extend(["-o", text(&out), "--start", "1.25", "--end", "3.5"]);
    let report = filter_json(&args);

    // Time zero is the first scan: the first /urg/scip message, at T0 + 0.5 s + 1 ms.
    let zero = T0_NS + 501 * MS;
    assert_eq!(report["time_zero_ns"], zero);
    let expected = rows(
        &parts,
        &Filter {
            start_ns: Some(zero + 1_250 * MS),
            end_ns: Some(zero + 3_500 * MS),
            ..Filter::default()
        },
    );
    assert!(!expected.is_empty());
    let clock = |start_ns, end_ns| {
        rows(
            &parts,
            &Filter {
                start_ns,
                end_ns,
                ..Filter::topics(["/urg/clock"])
            },
        )
    };
    let (before, after) = (
        clock(None, Some(zero + 1_250 * MS)),
        clock(Some(zero + 3_500 * MS), None),
    );
    assert!(!before.is_empty() && !after.is_empty());
    let kept = [before, expected, after].concat();
    assert_eq!(rows(std::slice::from_ref(&out), &Filter::default()), kept);
    let record = LogReader::open(std::slice::from_ref(&out))
        .unwrap()
        .metadata()
        .unwrap();
    let filter = &record
        .iter()
        .find(|m| m.name == "scanrig.filter")
        .unwrap()
        .metadata;
    assert_eq!(filter["start_s"], "1.25");
    assert_eq!(filter["end_s"], "3.5");
}

#[test]
fn topic_choices_keep_and_drop_exactly_the_topics_named() {
    let dir = tempfile::tempdir().unwrap();
    let parts = rotated_recording(dir.path());
    let inputs: Vec<&str> = parts.iter().map(|p| text(p)).collect();
    let topics_of = |out: &Path| -> Vec<String> {
        scanrig_log::info(out)
            .unwrap()
            .topics
            .into_iter()
            .map(|t| t.topic)
            .collect()
    };
    let only = dir.path().join("only.mcap");
    let mut args = inputs.clone();
    args.extend([
        "-o",
        text(&only),
        "--topic",
        "/urg/scip",
        "--compression",
        "none",
    ]);
    filter_json(&args);
    assert_eq!(topics_of(&only), ["/urg/scip"]);

    let without = dir.path().join("without.mcap");
    let mut args = inputs.clone();
    args.extend([
        "-o",
        text(&without),
        "--exclude-topic",
        "/urg/scip",
        "--no-camera",
    ]);
    filter_json(&args);
    assert_eq!(topics_of(&without), ["/servo/state", "/urg/clock"]);
}

#[test]
fn filter_outputs_in_zstd_and_lz4_open_in_rosbags_and_python_mcap_with_every_value() {
    let dir = tempfile::tempdir().unwrap();
    let recording = write_every_type(&dir.path().join("every.mcap"));
    let expected = write_expected(&recording);
    for compression in ["zstd", "lz4"] {
        let out = dir.path().join(format!("filtered-{compression}.mcap"));
        filter_json(&[
            text(&recording.path),
            "-o",
            text(&out),
            "--compression",
            compression,
        ]);
        let Some(python) = python() else { return };
        for tool in ["check_rosbags.py", "check_mcap_ros2.py"] {
            let printed = run_python_tool(&python, tool, &[&out, &expected]);
            assert!(
                printed.contains(&format!("{} messages match", recording.expected.len())),
                "{compression}, {tool}: {printed}"
            );
        }
    }
}

#[test]
fn bad_requests_fail_with_a_message_naming_what_was_wrong() {
    let dir = tempfile::tempdir().unwrap();
    let recording = write_every_type(&dir.path().join("every.mcap"));
    let input = text(&recording.path);
    let out = dir.path().join("out.mcap");
    let input_before = scanrig_core::digest::sha256_file(&recording.path).unwrap();
    let not_mcap = dir.path().join("notes.txt");
    std::fs::write(&not_mcap, b"not a recording").unwrap();
    let cases: [(Vec<&str>, &str); 4] = [
        (
            vec![input, "-o", text(&out), "--start", "5", "--end", "2"],
            "--start 5 s is not before --end 2 s",
        ),
        (
            vec![text(&not_mcap), "-o", text(&out)],
            "notes.txt: not an MCAP file",
        ),
        (vec![input, "-o", input], "the output is one of the inputs"),
        (vec![input, "-o", text(&out), "--start=-1"], "--start -1 s"),
    ];
    for (args, message) in cases {
        let mut all = vec!["filter"];
        all.extend(args);
        let run = scanrig(&all);
        let stderr = String::from_utf8_lossy(&run.stderr);
        assert_eq!(run.status.code(), Some(1), "{all:?}: {stderr}");
        assert!(stderr.contains(message), "{all:?}: {stderr}");
        assert!(!stderr.contains("panicked"), "{stderr}");
    }
    assert!(!out.exists(), "nothing written by a refused request");
    assert_eq!(
        scanrig_core::digest::sha256_file(&recording.path).unwrap(),
        input_before,
        "the input is untouched"
    );
}
