//! The log writer's promises: rotation loses and duplicates nothing, the flush timer makes
//! data durable without new messages arriving, writing stops cleanly after an error, and
//! camera images get chunks of their own, which a reader picking a few of them skips.

mod common;

use std::collections::BTreeSet;
use std::time::Duration;

use common::*;
use scanrig_log::msg::scanrig_msgs::ScipFrame;
use scanrig_log::msg::sensor_msgs::CompressedImage;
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

/// Bytes that do not compress, as a PNG's: a linear congruential sequence from `seed`.
fn noise(seed: u64, len: usize) -> Vec<u8> {
    let mut state = seed.wrapping_mul(0x9e37_79b9_7f4a_7c15) | 1;
    (0..len)
        .map(|_| {
            state = state
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            (state >> 56) as u8
        })
        .collect()
}

/// A recording of `frames` camera images at 10 Hz among `/urg/scip` frames at 40 Hz; the
/// images' log times.
fn record_with_images(path: &std::path::Path, frames: u64) -> Vec<u64> {
    let writer = LogWriter::create(path, WriterOptions::default()).unwrap();
    let scip = writer.add_channel::<ScipFrame>("/urg/scip").unwrap();
    let camera = writer
        .add_channel::<CompressedImage>("/camera/image_raw/compressed")
        .unwrap();
    let mut image_times = Vec::new();
    for i in 0..frames * 4 {
        writer.write(scip, times(i), &frame(i, 300)).unwrap();
        if i % 4 == 1 {
            let image = CompressedImage {
                // Captured 5 ms before it was logged.
                header: Header::new(times(i).log_time_ns as i64 - 5_000_000, "camera"),
                format: "png".into(),
                data: noise(i, 50_000),
            };
            writer.write(camera, times(i), &image).unwrap();
            image_times.push(times(i).log_time_ns);
        }
    }
    writer.finish().unwrap();
    image_times
}

fn camera_channel(summary: &mcap::Summary) -> u16 {
    summary
        .channels
        .values()
        .find(|c| c.topic == "/camera/image_raw/compressed")
        .unwrap()
        .id
}

#[test]
fn camera_images_are_written_in_chunks_of_their_own() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("rec.mcap");
    record_with_images(&path, 12);
    let bytes = std::fs::read(&path).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    let camera = camera_channel(&summary);
    let mut image_chunks = 0;
    for chunk in &summary.chunk_indexes {
        let channels: Vec<u16> = chunk.message_index_offsets.keys().copied().collect();
        assert!(
            !channels.contains(&camera) || channels == [camera],
            "a chunk at {} holds images and other channels: {channels:?}",
            chunk.chunk_start_offset
        );
        image_chunks += usize::from(channels == [camera]);
    }
    assert_eq!(image_chunks, 12, "one chunk per image between scans");
    let reader = LogReader::open(&[&path]).unwrap();
    assert_eq!(sequences(&reader), (0..48).collect::<Vec<_>>());
}

#[test]
fn picked_images_are_read_without_the_chunks_of_the_others() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("rec.mcap");
    let image_times = record_with_images(&path, 12);
    // Damage the middle of every image chunk but those of the 3rd and 9th image: only a
    // reader that decompresses the others meets a bad chunk.
    let mut bytes = std::fs::read(&path).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    let camera = camera_channel(&summary);
    let picked = BTreeSet::from([image_times[2], image_times[8]]);
    let damaged: Vec<_> = summary
        .chunk_indexes
        .iter()
        .filter(|c| c.message_index_offsets.contains_key(&camera))
        .filter(|c| !picked.contains(&c.message_start_time))
        .map(|c| c.chunk_start_offset + c.chunk_length / 2)
        .collect();
    assert_eq!(damaged.len(), 10);
    for at in damaged {
        for b in &mut bytes[at as usize..at as usize + 64] {
            *b ^= 0x5a;
        }
    }
    let damaged_path = dir.path().join("damaged.mcap");
    std::fs::write(&damaged_path, &bytes).unwrap();
    let reader = LogReader::open(&[&damaged_path]).unwrap();

    let picks = Filter {
        picks: [("/camera/image_raw/compressed".to_owned(), picked.clone())].into(),
        ..Filter::default()
    };
    let read: Vec<(String, u64)> = reader
        .messages(&picks)
        .map(|m| m.map(|m| (m.topic().to_owned(), m.log_time_ns)))
        .collect::<Result<_, _>>()
        .expect("the picked images' chunks and the scans' are intact");
    let images: Vec<u64> = read
        .iter()
        .filter(|(topic, _)| topic.starts_with("/camera"))
        .map(|(_, t)| *t)
        .collect();
    assert_eq!(images, picked.iter().copied().collect::<Vec<_>>());
    assert_eq!(read.len() - images.len(), 48, "every scan");
    // Without the picks the damage is met: the skipped chunks were really skipped.
    let all: Result<Vec<_>, _> = reader.messages(&Filter::default()).collect();
    assert!(
        all.is_err(),
        "the damaged chunks were read without complaint"
    );
}

#[test]
fn the_image_stamps_record_is_trusted_only_where_it_agrees_with_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("rec.mcap");
    let image_times = record_with_images(&path, 12);
    let topics = ["/camera/image_raw/compressed".to_owned()];
    let stamps = |times: &[u64]| -> Vec<(u64, i64)> {
        times.iter().map(|&t| (t, t as i64 - 5_000_000)).collect()
    };
    let reader = LogReader::open(&[&path]).unwrap();
    assert_eq!(
        reader.image_stamps(&topics, &Filter::default()).unwrap(),
        Some(stamps(&image_times))
    );
    let window = Filter {
        start_ns: Some(image_times[3]),
        end_ns: Some(image_times[7]),
        ..Filter::default()
    };
    assert_eq!(
        reader.image_stamps(&topics, &window).unwrap(),
        Some(stamps(&image_times[3..7]))
    );

    // The same images with a record whose log times are not theirs (written by the `mcap`
    // crate, as a tool copying the record from another file would), and with none.
    let bytes = std::fs::read(&path).unwrap();
    for shift in [Some(1), None] {
        let copy = dir.path().join(format!("copy_{shift:?}.mcap"));
        let mut writer = mcap::Writer::new(std::io::BufWriter::new(
            std::fs::File::create(&copy).unwrap(),
        ))
        .unwrap();
        for message in mcap::MessageStream::new(&bytes).unwrap() {
            writer.write(&message.unwrap()).unwrap();
        }
        if let Some(shift) = shift {
            let moved: Vec<u64> = image_times.iter().map(|t| t + shift).collect();
            let entries = [(topics[0].clone(), stamps(&moved))].into();
            writer
                .write_metadata(&mcap::records::Metadata {
                    name: scanrig_log::image_stamps::RECORD.into(),
                    metadata: scanrig_log::image_stamps::encode(&entries),
                })
                .unwrap();
        }
        writer.finish().unwrap();
        drop(writer);
        let copied = LogReader::open(&[&copy]).unwrap();
        assert_eq!(
            copied.image_stamps(&topics, &Filter::default()).unwrap(),
            None
        );
    }

    // A writer given another file's record keeps only its own.
    let copy = dir.path().join("copied.mcap");
    let writer = LogWriter::create(&copy, WriterOptions::default()).unwrap();
    let records = reader.metadata().unwrap();
    for record in &records {
        writer
            .write_metadata(&record.name, record.metadata.clone())
            .unwrap();
    }
    writer.finish().unwrap();
    assert!(
        LogReader::open(&[&copy])
            .unwrap()
            .metadata()
            .unwrap()
            .iter()
            .all(|m| m.name != scanrig_log::image_stamps::RECORD),
        "the copied image-stamps record was dropped (a file without images has none of its own)"
    );
}
