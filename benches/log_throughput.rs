//! Write and read throughput of the log layer against the bare `mcap` crate on the same bytes,
//! in the same run: `cargo bench --bench log_throughput`.
//!
//! Message sizes: scan-sized (3 KB, a SCIP MD frame) and image-sized (1 MB). Both sides write
//! zstd level 3 chunks of 4 MiB to a file; the layer adds its flush timer (chunk close + fsync
//! every 0.5 s), channel bookkeeping and, on reading, chunk CRC checks and log-time ordering.
//! The target is a cost under 10 % over bare `mcap`. Reading is measured both ways the layer
//! offers: owned messages (`messages`, a copy each) and borrowed ones (`cursor`, no copy or
//! allocation per message).
//!
//! `read_compression` reads 2000 scans of the URG emulator (SCIP MD replies of about 2 KB)
//! from files bare `mcap` wrote with lz4 and with zstd chunks: lz4 is chosen for read speed,
//! so it must read at least as fast as zstd.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::Path;

use criterion::{BatchSize, Criterion, Throughput, criterion_group, criterion_main};
use enumset::enum_set;
use scanrig_log::{Filter, LogReader, LogWriter, MessageTimes, WriterOptions};
use scanrig_sim::urg::{EmulatorConfig, UrgEmulator};

struct Case {
    name: &'static str,
    payload: Vec<u8>,
    count: u64,
}

/// Deterministic, moderately compressible bytes (like SCIP text or a camera image).
fn payload(len: usize, seed: u64) -> Vec<u8> {
    let mut state = seed | 1;
    (0..len)
        .map(|i| {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (i / 64) as u8 ^ (state as u8 & 0x0f)
        })
        .collect()
}

fn cases() -> [Case; 2] {
    [
        Case {
            name: "scan_3KB",
            payload: payload(3 * 1024, 7),
            count: 2000,
        },
        Case {
            name: "image_1MB",
            payload: payload(1 << 20, 11),
            count: 24,
        },
    ]
}

fn times(i: u64) -> MessageTimes {
    MessageTimes {
        log_time_ns: 1_000_000_000 + i * 25_000_000,
        publish_time_ns: 0,
    }
}

fn write_scanrig(path: &Path, case: &Case) {
    let options = WriterOptions {
        overwrite: true,
        ..WriterOptions::default()
    };
    let writer = LogWriter::create(path, options).unwrap();
    let schema = scanrig_log::msg::definition("scanrig_msgs/msg/ScipFrame").unwrap();
    let channel = writer
        .add_raw_channel(
            "/urg/scip",
            Some(("scanrig_msgs/msg/ScipFrame", "ros2msg", schema.as_bytes())),
            "cdr",
            BTreeMap::new(),
        )
        .unwrap();
    for i in 0..case.count {
        writer
            .write_raw(channel, None, times(i), &case.payload)
            .unwrap();
    }
    writer.finish().unwrap();
}

fn write_bare(path: &Path, case: &Case) {
    write_bare_with(
        path,
        case.count,
        std::slice::from_ref(&case.payload),
        mcap::Compression::Zstd,
    );
}

/// `count` messages whose payloads cycle through `payloads`.
fn write_bare_with(path: &Path, count: u64, payloads: &[Vec<u8>], compression: mcap::Compression) {
    let mut writer = mcap::WriteOptions::new()
        .profile("ros2")
        .compression(Some(compression))
        .compression_level(3)
        .chunk_size(Some(4 << 20))
        .create(BufWriter::new(File::create(path).unwrap()))
        .unwrap();
    let schema = scanrig_log::msg::definition("scanrig_msgs/msg/ScipFrame").unwrap();
    let schema_id = writer
        .add_schema("scanrig_msgs/msg/ScipFrame", "ros2msg", schema.as_bytes())
        .unwrap();
    let channel_id = writer
        .add_channel(schema_id, "/urg/scip", "cdr", &BTreeMap::new())
        .unwrap();
    for i in 0..count {
        let t = times(i);
        let header = mcap::records::MessageHeader {
            channel_id,
            sequence: i as u32,
            log_time: t.log_time_ns,
            publish_time: t.publish_time_ns,
        };
        let payload = &payloads[i as usize % payloads.len()];
        writer.write_to_known_channel(&header, payload).unwrap();
    }
    writer.finish().unwrap();
}

fn bench_write(c: &mut Criterion) {
    let dir = tempfile::tempdir().unwrap();
    for case in cases() {
        let mut group = c.benchmark_group(format!("write/{}", case.name));
        group.sample_size(10);
        group.throughput(Throughput::Bytes(case.payload.len() as u64 * case.count));
        let path = dir.path().join("w.mcap");
        group.bench_function("bare_mcap", |b| b.iter(|| write_bare(&path, &case)));
        group.bench_function("scanrig_log", |b| b.iter(|| write_scanrig(&path, &case)));
        group.finish();
    }
}

fn bench_read(c: &mut Criterion) {
    let dir = tempfile::tempdir().unwrap();
    for case in cases() {
        let path = dir.path().join(format!("{}.mcap", case.name));
        write_scanrig(&path, &case);
        let mut group = c.benchmark_group(format!("read/{}", case.name));
        group.sample_size(10);
        group.throughput(Throughput::Bytes(case.payload.len() as u64 * case.count));
        // Bare mcap as it reads by default (no chunk CRC check), and doing the same checks as
        // the layer (the like-for-like baseline).
        for (name, options) in [
            ("bare_mcap", enum_set!()),
            (
                "bare_mcap_crc",
                enum_set!(mcap::read::Options::ValidateChunkCrcs),
            ),
        ] {
            group.bench_function(name, |b| {
                b.iter_batched(
                    || std::fs::read(&path).unwrap(),
                    |bytes| {
                        let stream =
                            mcap::MessageStream::new_with_options(&bytes, options).unwrap();
                        assert_eq!(
                            stream.map(|m| m.unwrap().data.len() as u64).sum::<u64>(),
                            case.count * case.payload.len() as u64
                        );
                    },
                    BatchSize::LargeInput,
                )
            });
        }
        group.bench_function("scanrig_log", |b| {
            b.iter(|| assert_eq!(read_owned(&path), case.count * case.payload.len() as u64))
        });
        group.bench_function("scanrig_log_cursor", |b| {
            b.iter(|| assert_eq!(read_borrowed(&path), case.count * case.payload.len() as u64))
        });
        group.finish();
    }
}

/// Payload bytes of every message, read as owned messages.
fn read_owned(path: &Path) -> u64 {
    let reader = LogReader::open(&[path]).unwrap();
    reader
        .messages(&Filter::default())
        .map(|m| m.unwrap().data.len() as u64)
        .sum()
}

/// Payload bytes of every message, read borrowed from the decompressed chunks.
fn read_borrowed(path: &Path) -> u64 {
    let reader = LogReader::open(&[path]).unwrap();
    let mut cursor = reader.cursor(&Filter::default());
    let mut bytes = 0;
    while let Some(m) = cursor.next() {
        bytes += m.unwrap().data.len() as u64;
    }
    bytes
}

/// The URG emulator's MD replies for `count` scans of its room: noisy ranges in SCIP's
/// 3-character encoding, as the recorder stores them on `/urg/scip`.
fn scip_scans(count: usize) -> Vec<Vec<u8>> {
    let mut emulator = UrgEmulator::in_room(EmulatorConfig::default(), 0).unwrap();
    let mut bytes = emulator.feed(b"MD0044072501000\n", 1_000_000);
    let mut now = 1_000_000;
    while emulator.counters().scans <= count as u64 {
        now += 1_000_000;
        bytes.extend(emulator.poll(now));
    }
    bytes
        .split_inclusive(|&b| b == b'\n')
        .fold(vec![Vec::new()], |mut replies, line| {
            replies
                .last_mut()
                .expect("one reply open")
                .extend_from_slice(line);
            if line == b"\n" {
                replies.push(Vec::new());
            }
            replies
        })
        .into_iter()
        // The command's acknowledgement is a few bytes; each scan about 2 KB.
        .filter(|reply| reply.len() > 1000)
        .take(count)
        .collect()
}

fn bench_read_compression(c: &mut Criterion) {
    let dir = tempfile::tempdir().unwrap();
    // Scans as recorded, each different: one payload repeated would let zstd's long matches
    // turn the whole file into copies of one message.
    let scans = scip_scans(2000);
    let bytes: u64 = scans.iter().map(|s| s.len() as u64).sum();
    let mut group = c.benchmark_group("read_compression/scip_scans");
    group.sample_size(10);
    group.throughput(Throughput::Bytes(bytes));
    for (name, compression) in [
        ("zstd", mcap::Compression::Zstd),
        ("lz4", mcap::Compression::Lz4),
    ] {
        let path = dir.path().join(format!("{name}.mcap"));
        write_bare_with(&path, scans.len() as u64, &scans, compression);
        group.bench_function(format!("scanrig_log_cursor_{name}"), |b| {
            b.iter(|| assert_eq!(read_borrowed(&path), bytes))
        });
    }
    group.finish();
}

criterion_group!(benches, bench_write, bench_read, bench_read_compression);
criterion_main!(benches);
