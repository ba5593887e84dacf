//! The data contract in MCAP: every message type written by scanrig is decoded back to the
//! same values by scanrig's reader and by two independent readers (Python `rosbags`, and
//! `mcap` + `mcap-ros2-support`); a file written by another program with the schemas/ texts
//! is read by `scanrig info` and the reader API.

mod common;

use common::*;
use scanrig_log::msg::scanrig_msgs::{ClockSample, ScipFrame, ServoState, SweepEvent};
use scanrig_log::msg::sensor_msgs::{CameraInfo, LaserScan, PointCloud2};
use scanrig_log::msg::tf2_msgs::TfMessage;
use scanrig_log::{self as log, Filter, LogReader};

#[test]
fn every_type_reads_back_through_the_reader_api() {
    let dir = tempfile::tempdir().unwrap();
    let rec = write_every_type(&dir.path().join("every.mcap"));
    let reader = LogReader::open(&[&rec.path]).unwrap();
    assert!(reader.all_indexed());
    let messages: Vec<_> = reader
        .messages(&Filter::default())
        .collect::<Result<_, _>>()
        .unwrap();
    assert_eq!(messages.len(), rec.expected.len());
    let s = samples();
    for (m, (topic, ty, _)) in messages.iter().zip(&rec.expected) {
        assert_eq!(m.topic(), topic);
        assert_eq!(m.schema_name(), Some(ty.as_str()));
    }
    assert_eq!(
        reader.read_topic::<LaserScan>("/urg/scan").unwrap()[0].1,
        s.scan
    );
    assert_eq!(
        reader.read_topic::<ScipFrame>("/urg/scip").unwrap()[0].1,
        s.scip
    );
    assert_eq!(
        reader
            .read_topic::<CameraInfo>("/camera/camera_info")
            .unwrap()[0]
            .1,
        s.camera_info
    );
    assert_eq!(
        reader.read_topic::<PointCloud2>("/sweep/points").unwrap()[0].1,
        s.cloud
    );
    assert_eq!(reader.read_topic::<TfMessage>("/tf").unwrap()[0].1, s.tf);
    assert_eq!(
        reader.read_topic::<SweepEvent>("/rig/sweep").unwrap()[0].1,
        s.sweep
    );
    assert_eq!(
        reader.read_topic::<ServoState>("/servo/state").unwrap()[0].1,
        s.servo_state
    );
    assert_eq!(
        reader.read_topic::<ClockSample>("/urg/clock").unwrap()[0].1,
        s.clock
    );
}

#[test]
fn reader_filters_by_topic_and_time_range() {
    let dir = tempfile::tempdir().unwrap();
    let rec = write_every_type(&dir.path().join("every.mcap"));
    let reader = LogReader::open(&[&rec.path]).unwrap();
    // Messages are 1 ms apart from T0 + 1 ms; [T0 + 3 ms, T0 + 6 ms) holds three of them.
    let filter = Filter {
        start_ns: Some(T0_NS + 3_000_000),
        end_ns: Some(T0_NS + 6_000_000),
        ..Filter::default()
    };
    let topics: Vec<String> = reader
        .messages(&filter)
        .map(|m| m.unwrap().topic().to_owned())
        .collect();
    assert_eq!(
        topics,
        ["/test/vector3", "/test/quaternion", "/test/transform"]
    );
    let filter = Filter::topics(["/urg/scan", "/tf"]);
    let topics: Vec<String> = reader
        .messages(&filter)
        .map(|m| m.unwrap().topic().to_owned())
        .collect();
    assert_eq!(topics, ["/tf", "/urg/scan"]);
}

#[test]
fn rosbags_decodes_every_type_to_the_same_values() {
    let Some(python) = python() else { return };
    let dir = tempfile::tempdir().unwrap();
    let rec = write_every_type(&dir.path().join("every.mcap"));
    let expected = write_expected(&rec);
    let out = run_python_tool(&python, "check_rosbags.py", &[&rec.path, &expected]);
    assert!(
        out.contains(&format!("{} messages match", rec.expected.len())),
        "{out}"
    );
}

#[test]
fn mcap_ros2_support_decodes_every_type_to_the_same_values() {
    let Some(python) = python() else { return };
    let dir = tempfile::tempdir().unwrap();
    let rec = write_every_type(&dir.path().join("every.mcap"));
    let expected = write_expected(&rec);
    let out = run_python_tool(&python, "check_mcap_ros2.py", &[&rec.path, &expected]);
    assert!(
        out.contains(&format!("{} messages match", rec.expected.len())),
        "{out}"
    );
}

#[test]
fn a_file_written_by_another_program_is_read() {
    let Some(python) = python() else { return };
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("foreign.mcap");
    let schemas = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("crates/log/schemas");
    run_python_tool(&python, "write_with_mcap_ros2.py", &[&path, &schemas]);

    let info = log::info(&path).unwrap();
    assert!(info.complete && info.has_summary, "{info:?}");
    let scan_topic = info.topics.iter().find(|t| t.topic == "/urg/scan").unwrap();
    assert_eq!(
        (scan_topic.count, scan_topic.schema.as_str()),
        (10, "sensor_msgs/msg/LaserScan")
    );
    assert!(
        (scan_topic.rate_hz - 40.0).abs() < 1e-6,
        "{}",
        scan_topic.rate_hz
    );

    let reader = LogReader::open(&[&path]).unwrap();
    let scans = reader.read_topic::<LaserScan>("/urg/scan").unwrap();
    assert_eq!(scans.len(), 10);
    for (i, (_, scan)) in scans.iter().enumerate() {
        assert_eq!(scan.header.frame_id, "laser");
        assert_eq!(scan.ranges, [1.0, 2.0, i as f32]);
        assert_eq!(scan.header.stamp.nanosec, 25_000_000 * i as u32);
    }
    let frames = reader.read_topic::<ScipFrame>("/urg/scip").unwrap();
    assert_eq!(frames[0].1.data, b"QT\n00P\n\n");

    let out = scanrig(&["info", path.to_str().unwrap()]);
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        text.contains("/urg/scan") && text.contains("sensor_msgs/msg/LaserScan"),
        "{text}"
    );
}

#[test]
fn info_json_reports_topics_metadata_and_attachments() {
    let dir = tempfile::tempdir().unwrap();
    let rec = write_every_type(&dir.path().join("every.mcap"));
    let out = scanrig(&["info", "--json", rec.path.to_str().unwrap()]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let json: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let file = &json[0];
    assert_eq!(file["profile"], "ros2");
    assert_eq!(file["complete"], true);
    assert_eq!(file["messages"], rec.expected.len());
    assert_eq!(file["topics"].as_array().unwrap().len(), rec.expected.len());
    assert_eq!(file["metadata"][0]["name"], "scanrig.recording");
    assert_eq!(file["attachments"][0]["name"], "rig.toml");
    let text = String::from_utf8_lossy(&scanrig(&["info", rec.path.to_str().unwrap()]).stdout)
        .into_owned();
    assert!(
        text.contains("complete") && text.contains("attachment rig.toml"),
        "{text}"
    );
}
