//! The log writer's promises: rotation loses and duplicates nothing, the flush timer makes
//! data durable without new messages arriving, and writing stops cleanly after an error.

mod common;

use std::time::Duration;

use common::*;
use scanrig_log::msg::scanrig_msgs::ScipFrame;
use scanrig_log::msg::std_msgs::Header;
use scanrig_log::{
    Filter, LogError, LogReader, LogWriter, MessageTimes, Rotation, WriterOptions, walk,
};

fn frame(sequence: u64, bytes: usize) -> ScipFrame {
    ScipFrame {
        header: Header::new(T0_NS as i64, "laser"),
        sequence,
        data: (0..bytes)
            .map(|i| (i as u64 * 31 + sequence) as u8)
            .collect(),
        ..ScipFrame::default()
    }
}

fn times(i: u64) -> MessageTimes {
    let t = T0_NS + i * 25_000_000;
    MessageTimes {
        log_time_ns: t,
        publish_time_ns: t,
    }
}

fn sequences(reader: &LogReader) -> Vec<u64> {
    reader
        .read_topic::<ScipFrame>("/urg/scip")
        .unwrap()
        .into_iter()
        .map(|(_, f)| f.sequence)
        .collect()
}

#[test]
fn rotation_by_size_splits_without_loss_or_duplicates() {
    let dir = tempfile::tempdir().unwrap();
    let options = WriterOptions {
        chunk_size: 64 << 10,
        rotation: Some(Rotation {
            max_bytes: Some(256 << 10),
            max_duration_ns: None,
        }),
        ..WriterOptions::default()
    };
    let writer = LogWriter::create(dir.path().join("rec.mcap"), options).unwrap();
    let channel = writer.add_channel::<ScipFrame>("/urg/scip").unwrap();
    writer
        .write_metadata(
            "scanrig.recording",
            [("note".to_string(), "x".to_string())].into(),
        )
        .unwrap();
    for i in 0..2000 {
        writer.write(channel, times(i), &frame(i, 3000)).unwrap();
    }
    let parts = writer.finish().unwrap();
    assert!(parts.len() >= 4, "{parts:?}");
    assert_eq!(parts[0].file_name().unwrap(), "rec_0001.mcap");
    assert_eq!(parts[1].file_name().unwrap(), "rec_0002.mcap");
    for part in &parts {
        let info = scanrig_log::info(part).unwrap();
        assert!(info.complete, "{part:?}");
        assert_eq!(info.metadata.len(), 1, "every part carries the metadata");
    }
    // Parts given in any order are merged back by log time.
    let mut shuffled = parts.clone();
    shuffled.reverse();
    let reader = LogReader::open(&shuffled).unwrap();
    assert_eq!(sequences(&reader), (0..2000).collect::<Vec<_>>());
}

#[test]
fn rotation_by_duration_puts_each_message_in_one_part() {
    let dir = tempfile::tempdir().unwrap();
    let options = WriterOptions {
        rotation: Some(Rotation {
            max_bytes: None,
            max_duration_ns: Some(1_000_000_000),
        }),
        ..WriterOptions::default()
    };
    let writer = LogWriter::create(dir.path().join("rec"), options).unwrap();
    let channel = writer.add_channel::<ScipFrame>("/urg/scip").unwrap();
    for i in 0..400 {
        writer.write(channel, times(i), &frame(i, 10)).unwrap();
    }
    let parts = writer.finish().unwrap();
    // 400 messages 25 ms apart = 10 s: 40 per part.
    assert_eq!(parts.len(), 10);
    for (n, part) in parts.iter().enumerate() {
        let reader = LogReader::open(&[part]).unwrap();
        assert_eq!(
            sequences(&reader),
            (n as u64 * 40..(n as u64 + 1) * 40).collect::<Vec<_>>()
        );
    }
}

#[test]
fn the_flush_timer_makes_data_durable_while_no_messages_arrive() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("live.mcap");
    let writer = LogWriter::create(&path, WriterOptions::default()).unwrap();
    let channel = writer.add_channel::<ScipFrame>("/urg/scip").unwrap();
    for i in 0..10 {
        writer.write(channel, times(i), &frame(i, 100)).unwrap();
    }
    // No more writes: only the timer can close the chunk. A snapshot of the file as a crash
    // would leave it must then hold all ten messages.
    std::thread::sleep(Duration::from_millis(1200));
    let snapshot = std::fs::read(&path).unwrap();
    let copy = dir.path().join("crashed.mcap");
    std::fs::write(&copy, &snapshot).unwrap();
    let reader = LogReader::open(&[&copy]).unwrap();
    assert!(!reader.all_indexed());
    assert_eq!(sequences(&reader), (0..10).collect::<Vec<_>>());
    drop(writer);
}

#[test]
fn an_existing_recording_is_never_overwritten() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("taken.mcap");
    std::fs::write(&path, b"precious").unwrap();
    let err = LogWriter::create(&path, WriterOptions::default())
        .err()
        .unwrap();
    assert!(matches!(err, LogError::Exists { .. }), "{err}");
    assert!(err.to_string().contains("taken.mcap"));
    assert_eq!(std::fs::read(&path).unwrap(), b"precious");
}

#[test]
fn a_dropped_writer_still_writes_its_summary() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("dropped.mcap");
    {
        let writer = LogWriter::create(&path, WriterOptions::default()).unwrap();
        let channel = writer.add_channel::<ScipFrame>("/urg/scip").unwrap();
        writer.write(channel, times(0), &frame(0, 10)).unwrap();
    }
    let bytes = std::fs::read(&path).unwrap();
    assert!(bytes.ends_with(walk::MAGIC));
    let reader = LogReader::open(&[&path]).unwrap();
    assert!(reader.all_indexed());
    assert_eq!(reader.messages(&Filter::default()).count(), 1);
}

#[test]
fn messages_written_out_of_order_are_read_in_log_time_order() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("shuffled.mcap");
    let options = WriterOptions {
        chunk_size: 4 << 10,
        ..WriterOptions::default()
    };
    let writer = LogWriter::create(&path, options).unwrap();
    let channel = writer.add_channel::<ScipFrame>("/urg/scip").unwrap();
    // A deterministic shuffle: chunks overlap in time and are unsorted inside.
    let order: Vec<u64> = (0..1000u64).map(|i| (i * 7919) % 1000).collect();
    for &i in &order {
        writer.write(channel, times(i), &frame(i, 100)).unwrap();
    }
    // Then an in-order tail, read through the fast path after the heap drains.
    for i in 1000..1500 {
        writer.write(channel, times(i), &frame(i, 100)).unwrap();
    }
    writer.finish().unwrap();
    let reader = LogReader::open(&[&path]).unwrap();
    assert!(reader.all_indexed());
    assert_eq!(sequences(&reader), (0..1500).collect::<Vec<_>>());
}
