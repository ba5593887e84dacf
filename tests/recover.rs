//! `scanrig recover` on recordings cut at many byte offsets: inside chunks, inside records,
//! at record boundaries, inside the summary. The output always opens in `rosbags`, holds every
//! message of the chunks closed before the cut, and the exit status says whether data was lost.

mod common;

use std::path::{Path, PathBuf};

use common::*;
use scanrig_log::msg::scanrig_msgs::ScipFrame;
use scanrig_log::msg::std_msgs::Header;
use scanrig_log::walk::{Walked, Walker};
use scanrig_log::{Filter, LogReader, LogWriter, MessageTimes, WriterOptions};

/// Where each message's chunk ends, and where the data section ends, in a finished file.
struct Layout {
    file_len: u64,
    chunk_ends: Vec<u64>,
    /// End of the DataEnd record: cutting at or after it loses nothing.
    data_end: u64,
    /// End of the first metadata record.
    metadata_end: u64,
}

fn layout(bytes: &[u8]) -> Layout {
    let record_end = |offset: u64| {
        let at = offset as usize + 1;
        offset + 9 + u64::from_le_bytes(bytes[at..at + 8].try_into().unwrap())
    };
    let mut chunk_ends = Vec::new();
    let mut data_end = 0;
    let mut metadata_end = u64::MAX;
    for walked in Walker::new(bytes).unwrap() {
        match walked {
            Walked::Record {
                offset,
                in_chunk: true,
                record: mcap::records::Record::Message { .. },
            } => chunk_ends.push(record_end(offset)),
            Walked::Record {
                offset,
                record: mcap::records::Record::DataEnd(_),
                ..
            } => data_end = record_end(offset),
            Walked::Record {
                offset,
                in_chunk: false,
                record: mcap::records::Record::Metadata(_),
            } => metadata_end = metadata_end.min(record_end(offset)),
            Walked::Record { .. } => {}
            Walked::Damage(d) => panic!("{d}"),
        }
    }
    Layout {
        file_len: bytes.len() as u64,
        chunk_ends,
        data_end,
        metadata_end,
    }
}

fn recording(dir: &Path) -> PathBuf {
    let path = dir.join("full.mcap");
    let options = WriterOptions {
        chunk_size: 8 << 10,
        ..WriterOptions::default()
    };
    let writer = LogWriter::create(&path, options).unwrap();
    let channel = writer.add_channel::<ScipFrame>("/urg/scip").unwrap();
    writer
        .write_metadata(
            "scanrig.recording",
            [("note".to_string(), "cut me".to_string())].into(),
        )
        .unwrap();
    for i in 0..300u64 {
        let t = T0_NS + i * 25_000_000;
        let frame = ScipFrame {
            header: Header::new(t as i64, "laser"),
            sequence: i,
            data: (0..200).map(|b| (b * 7 + i) as u8).collect(),
            ..ScipFrame::default()
        };
        writer
            .write(
                channel,
                MessageTimes {
                    log_time_ns: t,
                    publish_time_ns: t,
                },
                &frame,
            )
            .unwrap();
    }
    writer
        .attach("rig.toml", "application/toml", T0_NS, b"[urg]\n")
        .unwrap();
    writer.finish().unwrap();
    path
}

#[test]
fn recover_salvages_every_closed_chunk_at_any_cut() {
    let dir = tempfile::tempdir().unwrap();
    let full = std::fs::read(recording(dir.path())).unwrap();
    let layout = layout(&full);
    assert!(
        layout
            .chunk_ends
            .iter()
            .collect::<std::collections::BTreeSet<_>>()
            .len()
            >= 5
    );

    // Cuts: a stride through the whole file, each chunk end and its neighbours, the data end,
    // and points inside the summary.
    let mut cuts: Vec<u64> = (8..layout.file_len).step_by(613).collect();
    for &end in layout.chunk_ends.iter().chain([&layout.data_end]) {
        cuts.extend([end - 1, end, end + 1]);
    }
    cuts.extend([
        layout.data_end + 20,
        layout.file_len - 30,
        layout.file_len - 1,
        layout.file_len,
    ]);
    cuts.sort_unstable();
    cuts.dedup();

    let mut outputs = Vec::new();
    for &cut in &cuts {
        let input = dir.path().join(format!("cut_{cut}.mcap"));
        std::fs::write(&input, &full[..cut as usize]).unwrap();
        let output = dir.path().join(format!("recovered_{cut}.mcap"));
        let out = scanrig(&[
            "recover",
            input.to_str().unwrap(),
            "-o",
            output.to_str().unwrap(),
        ]);
        let expected = layout.chunk_ends.iter().filter(|&&end| end <= cut).count();
        let status = out.status.code();
        if cut >= layout.data_end {
            assert_eq!(status, Some(0), "cut {cut}: nothing was lost\n{out:?}");
        } else if expected == 0 && cut < layout.metadata_end {
            assert_eq!(status, Some(1), "cut {cut}: nothing readable\n{out:?}");
            assert!(!output.exists());
            continue;
        } else {
            assert_eq!(status, Some(3), "cut {cut}: data was lost\n{out:?}");
        }
        let reader = LogReader::open(&[&output]).unwrap();
        assert!(reader.all_indexed(), "cut {cut}: output has a summary");
        let got = reader.messages(&Filter::default()).count();
        assert_eq!(got, expected, "cut {cut}: messages of closed chunks");
        outputs.push((output, expected));
    }

    let Some(python) = python() else { return };
    let paths: Vec<&Path> = outputs
        .iter()
        .filter(|(_, n)| *n > 0)
        .map(|(p, _)| p.as_path())
        .collect();
    let listing = run_python_tool(&python, "count_rosbags.py", &paths);
    for ((path, expected), line) in outputs.iter().filter(|(_, n)| *n > 0).zip(listing.lines()) {
        assert_eq!(line, format!("{} {expected}", path.display()));
    }
}

#[test]
fn recover_keeps_metadata_and_attachments_that_survived() {
    let dir = tempfile::tempdir().unwrap();
    let path = recording(dir.path());
    let output = dir.path().join("out.mcap");
    let out = scanrig(&[
        "recover",
        path.to_str().unwrap(),
        "-o",
        output.to_str().unwrap(),
        "--json",
    ]);
    assert_eq!(out.status.code(), Some(0), "{out:?}");
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(report["messages"], 300);
    assert_eq!(report["metadata"], 1);
    assert_eq!(report["attachments"], 1);
    let info = scanrig_log::info(&output).unwrap();
    assert_eq!(info.metadata[0].entries["note"], "cut me");
    assert_eq!(info.attachments[0].name, "rig.toml");
    assert_eq!(info.profile, "ros2");
}

#[test]
fn a_corrupt_chunk_is_skipped_and_reported() {
    let dir = tempfile::tempdir().unwrap();
    let path = recording(dir.path());
    let mut bytes = std::fs::read(&path).unwrap();
    let layout = layout(&bytes);
    // Flip a byte in the middle of the second chunk's compressed data.
    let first_end = layout.chunk_ends[0];
    let second_end = *layout.chunk_ends.iter().find(|&&e| e > first_end).unwrap();
    let inside = ((first_end + second_end) / 2) as usize;
    bytes[inside] ^= 0x55;
    let damaged = dir.path().join("damaged.mcap");
    std::fs::write(&damaged, &bytes).unwrap();

    let output = dir.path().join("out.mcap");
    let out = scanrig(&[
        "recover",
        damaged.to_str().unwrap(),
        "-o",
        output.to_str().unwrap(),
    ]);
    assert_eq!(out.status.code(), Some(3), "{out:?}");
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("lost: chunk at byte"), "{text}");
    let in_second = layout
        .chunk_ends
        .iter()
        .filter(|&&e| e == second_end)
        .count();
    let reader = LogReader::open(&[&output]).unwrap();
    assert_eq!(reader.messages(&Filter::default()).count(), 300 - in_second);
}
