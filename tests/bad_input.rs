//! Bad input gives a clear error naming the file and what is wrong, a non-zero exit, and
//! never a panic.

mod common;

use std::collections::BTreeMap;

use common::*;
use scanrig_log::msg::sensor_msgs::LaserScan;
use scanrig_log::msg::std_msgs::Header;
use scanrig_log::{Filter, LogError, LogReader, LogWriter, MessageTimes, WriterOptions};

fn stderr_of(args: &[&str]) -> (Option<i32>, String) {
    let out = scanrig(args);
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(!stderr.contains("panicked"), "{stderr}");
    (out.status.code(), stderr)
}

#[test]
fn a_file_that_is_not_mcap_is_named_and_refused() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("notes.txt");
    std::fs::write(&path, "these are not the bytes you are looking for").unwrap();
    let (code, err) = stderr_of(&["info", path.to_str().unwrap()]);
    assert_eq!(code, Some(1));
    assert!(
        err.contains("notes.txt") && err.contains("not an MCAP file"),
        "{err}"
    );
    let Err(e) = LogReader::open(&[&path]) else {
        panic!("opened a text file")
    };
    assert!(matches!(e, LogError::NotMcap { .. }), "{e}");
    let (code, err) = stderr_of(&[
        "recover",
        path.to_str().unwrap(),
        "-o",
        dir.path().join("o.mcap").to_str().unwrap(),
    ]);
    assert_eq!(code, Some(1));
    assert!(err.contains("not an MCAP file"), "{err}");
}

#[test]
fn an_empty_or_missing_file_is_named() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("empty.mcap");
    std::fs::write(&path, b"").unwrap();
    let (code, err) = stderr_of(&["info", path.to_str().unwrap()]);
    assert_eq!(code, Some(1));
    assert!(err.contains("empty.mcap") && err.contains("empty"), "{err}");
    let missing = dir.path().join("missing.mcap");
    let (code, err) = stderr_of(&["info", missing.to_str().unwrap()]);
    assert_eq!(code, Some(1));
    assert!(
        err.contains("missing.mcap") && err.matches("No such file").count() == 1,
        "said once: {err}"
    );
}

#[test]
fn a_corrupted_chunk_crc_is_an_error_naming_file_and_offset() {
    let dir = tempfile::tempdir().unwrap();
    let rec = write_every_type(&dir.path().join("every.mcap"));
    let mut bytes = std::fs::read(&rec.path).unwrap();
    // The messages' chunk is the largest run of data; flip a byte in its middle. zstd frames
    // carry no checksum by default, so only the chunk CRC can catch this.
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    let chunk = summary
        .chunk_indexes
        .iter()
        .max_by_key(|c| c.compressed_size)
        .unwrap();
    let at = (chunk.chunk_start_offset + chunk.chunk_length / 2) as usize;
    bytes[at] ^= 0x01;
    let bad = dir.path().join("bad_crc.mcap");
    std::fs::write(&bad, &bytes).unwrap();

    let reader = LogReader::open(&[&bad]).unwrap();
    let results: Vec<_> = reader.messages(&Filter::default()).collect();
    let err = results
        .iter()
        .find_map(|r| r.as_ref().err())
        .expect("an error");
    assert!(err.to_string().contains("bad_crc.mcap"), "{err}");

    let out = scanrig(&["info", bad.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(3), "{out:?}");
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        text.contains("INCOMPLETE") && text.contains("DAMAGE: chunk at byte"),
        "{text}"
    );
}

#[test]
fn a_schema_that_does_not_match_its_messages_is_an_error() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("lying.mcap");
    let writer = LogWriter::create(&path, WriterOptions::default()).unwrap();
    let schema = scanrig_log::msg::definition("sensor_msgs/msg/LaserScan").unwrap();
    let channel = writer
        .add_raw_channel(
            "/urg/scan",
            Some(("sensor_msgs/msg/LaserScan", "ros2msg", schema.as_bytes())),
            "cdr",
            BTreeMap::new(),
        )
        .unwrap();
    // A Header's bytes on a LaserScan channel.
    let bytes = scanrig_log::msg::encode(&Header::new(5, "laser")).unwrap();
    let times = MessageTimes {
        log_time_ns: T0_NS,
        publish_time_ns: T0_NS,
    };
    writer.write_raw(channel, None, times, &bytes).unwrap();
    writer.finish().unwrap();

    let reader = LogReader::open(&[&path]).unwrap();
    let err = reader.read_topic::<LaserScan>("/urg/scan").unwrap_err();
    let text = err.to_string();
    assert!(
        text.contains("lying.mcap") && text.contains("/urg/scan") && text.contains("LaserScan"),
        "{text}"
    );
    // Asking for the wrong type is refused before decoding.
    let err = reader.read_topic::<Header>("/urg/scan").unwrap_err();
    assert!(matches!(err, LogError::SchemaMismatch { .. }), "{err}");
}

#[test]
fn a_torn_file_without_summary_is_read_up_to_the_tear() {
    let dir = tempfile::tempdir().unwrap();
    let rec = write_every_type(&dir.path().join("every.mcap"));
    let bytes = std::fs::read(&rec.path).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    // Torn 5 bytes past the last chunk: every message is before the tear.
    let chunk = summary
        .chunk_indexes
        .iter()
        .max_by_key(|c| c.chunk_start_offset)
        .unwrap();
    let end = (chunk.chunk_start_offset + chunk.chunk_length) as usize;
    let torn = dir.path().join("torn.mcap");
    std::fs::write(&torn, &bytes[..end + 5]).unwrap();
    let reader = LogReader::open(&[&torn]).unwrap();
    assert!(!reader.all_indexed());
    let results: Vec<_> = reader.messages(&Filter::default()).collect();
    let (ok, err): (Vec<_>, Vec<_>) = results.into_iter().partition(Result::is_ok);
    assert_eq!(ok.len(), rec.expected.len());
    assert_eq!(err.len(), 1);
    let out = scanrig(&["info", torn.to_str().unwrap()]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("no summary"), "{text}");
    assert_eq!(out.status.code(), Some(3));
}

#[test]
fn a_broken_calibration_file_is_named_with_its_field() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("calibration.toml");
    let good = scanrig_core::rig::Calibration::nominal()
        .to_toml_string()
        .unwrap();
    let cases = [
        (good.replace("fx = 585.0", "fx = -585.0"), "camera.fx"),
        (good.replace("version = 1", "version = 99"), "version"),
        (
            good.lines()
                .filter(|l| !l.starts_with("dz_m"))
                .collect::<Vec<_>>()
                .join("\n"),
            "scanner.dz_m",
        ),
        ("this is [not toml".to_string(), "line"),
    ];
    for (text, field) in cases {
        assert_ne!(text, good, "the edit for {field} must change the file");
        std::fs::write(&path, &text).unwrap();
        let err = scanrig_core::rig::Calibration::load(&path)
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("calibration.toml") && err.contains(field),
            "{field}: {err}"
        );
    }
}

#[test]
fn output_into_a_closed_pipe_is_not_a_panic() {
    let dir = tempfile::tempdir().unwrap();
    let rec = write_every_type(&dir.path().join("every.mcap"));
    // Thirty copies of the report overflow the pipe's buffer, so writes fail once head exits.
    let files = vec![rec.path.display().to_string(); 30].join(" ");
    let bin = env!("CARGO_BIN_EXE_scanrig");
    let script = format!("{bin} info --json {files} | head -c 1 > /dev/null");
    let out = std::process::Command::new("sh")
        .args(["-c", &script])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        !stderr.contains("panicked") && !stderr.contains("Broken pipe"),
        "{stderr}"
    );
}

#[test]
fn an_overlay_where_no_overlay_is_drawn_is_a_usage_error() {
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("rig.toml");
    let out = out.to_str().expect("utf-8");
    for (command_line, named) in [
        ("calibrate scanner --mcap x.mcap --overlay o", "--overlay"),
        (
            "calibrate extrinsics --mcap x.mcap --board 8x6 --square 0.06 --overlay o",
            "--board",
        ),
        ("calibrate extrinsics --pairs p.csv --overlay o", "--image"),
    ] {
        let args: Vec<&str> = command_line.split(' ').chain(["-o", out]).collect();
        let (code, stderr) = stderr_of(&args);
        assert_eq!(code, Some(2), "{command_line}: {stderr}");
        assert!(stderr.contains(named), "{command_line}: {stderr}");
    }
    assert!(
        !std::path::Path::new(out).exists(),
        "a refused command line writes nothing"
    );
}
