//! End-to-end `process` throughput against simply reading the same recording, in the same
//! run: the target is processing at most 2× the cost of reading and decompressing the MCAP.
//! The recording is the demo's (virtual rig, realistic, camera frames), processed with its
//! ground-truth calibration; `process` runs on all cores (rayon) and in a one-thread pool.
//! `cargo bench --no-default-features --bench process` (without the rerun feature no .rrd is
//! written; with it, the rerun encoder adds its own cost). `SCANRIG_DEMO_DIR=DIR` takes the
//! recording and calibration of a demo run before (`DIR/raw.mcap`, `DIR/calibration.toml`)
//! instead of running the demo, so two builds can be timed on the same bytes. The last lines
//! print the ratios, the CPU time of both (summed over all threads: the work done, which a
//! loaded machine hardly changes) and each stage's busy time ([`StageSeconds`]) against the
//! read.
//!
//! Before it, a table of what each chunk compression costs and saves on each channel of
//! `processed.mcap` (every channel's messages written again alone, with none, lz4, zstd 1 and
//! zstd 3; the fastest of three writes): the measurement behind the processed file's
//! compression per channel.

#[path = "support/best_of.rs"]
mod best_of;
#[path = "support/compression.rs"]
mod compression;
#[path = "support/cpu_time.rs"]
mod cpu_time;
#[path = "support/interleave.rs"]
mod interleave;

use cpu_time::least_cpu_seconds;
use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use interleave::interleaved;
use scanrig::jobs::process::{ProcessOptions, ProcessReport, StageSeconds, process};
use scanrig_log::{Filter, LogReader};
use std::path::PathBuf;

/// Reads and decompresses every message (no decoding): the baseline.
fn read_all(path: &std::path::Path) -> usize {
    let reader = LogReader::open(&[path]).expect("readable");
    reader
        .messages(&Filter::default())
        .map(|m| m.expect("intact").data.len())
        .sum()
}

fn process_once(raw: &std::path::Path, calibration: &std::path::Path) -> ProcessReport {
    let out = tempfile::tempdir().expect("temp dir");
    process_into(raw, calibration, out.path())
}

fn process_into(
    raw: &std::path::Path,
    calibration: &std::path::Path,
    dir: &std::path::Path,
) -> ProcessReport {
    let options = ProcessOptions::new(
        vec![raw.to_path_buf()],
        calibration.to_path_buf(),
        dir.join("out"),
    );
    process(&options, &scanrig::jobs::Quiet).expect("processes")
}

/// Per channel of `processed.mcap`: MB of messages, then per compression the file's size as
/// a fraction of the messages' and the write's speed.
fn print_compression(processed: &std::path::Path, scratch: &std::path::Path) {
    let header: Vec<String> = compression::CHOICES
        .iter()
        .map(|(name, _)| format!("{name}: size, MB/s"))
        .collect();
    println!("compression per channel ({}):", header.join("; "));
    for (topic, (payload, written)) in compression::per_channel(processed, scratch) {
        let cells: Vec<String> = written
            .iter()
            .map(|w| {
                format!(
                    "{:.3}, {:.0}",
                    w.bytes as f64 / payload as f64,
                    payload as f64 / 1e6 / w.time.as_secs_f64()
                )
            })
            .collect();
        println!(
            "  {topic} {:.1} MB: {}",
            payload as f64 / 1e6,
            cells.join("; ")
        );
    }
}

/// The demo's raw recording and calibration: those of the folder `SCANRIG_DEMO_DIR` names
/// (a demo run before, to compare builds on the same bytes), else of a new demo run in `dir`.
fn demo_recording(dir: &std::path::Path) -> (PathBuf, PathBuf) {
    if let Some(demo) = std::env::var_os("SCANRIG_DEMO_DIR").map(PathBuf::from) {
        return (demo.join("raw.mcap"), demo.join("calibration.toml"));
    }
    let demo = scanrig_cli::demo::run(&dir.join("demo")).expect("the demo runs");
    (demo.raw.clone(), demo.calibration.clone())
}

fn bench(c: &mut Criterion) {
    let dir = tempfile::tempdir().expect("temp dir");
    let (raw, calibration) = demo_recording(dir.path());
    let one_thread = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .expect("a pool");
    let report = process_into(&raw, &calibration, dir.path());
    print_compression(&report.outputs.processed, dir.path());
    let bytes = std::fs::metadata(&raw).expect("raw").len();

    let mut group = c.benchmark_group("process");
    group.throughput(Throughput::Bytes(bytes));
    group.sample_size(10);
    group.bench_function("read_decompress", |b| b.iter(|| read_all(&raw)));
    group.bench_function("process_rayon", |b| {
        b.iter(|| process_once(&raw, &calibration))
    });
    group.bench_function("process_one_thread", |b| {
        b.iter(|| one_thread.install(|| process_once(&raw, &calibration)))
    });
    group.finish();

    let (read, rayon_time) = interleaved(
        || {
            std::hint::black_box(read_all(&raw));
        },
        || drop(process_once(&raw, &calibration)),
    );
    let (_, one_time) = interleaved(
        || {
            std::hint::black_box(read_all(&raw));
        },
        || drop(one_thread.install(|| process_once(&raw, &calibration))),
    );
    let ratio = |t: std::time::Duration| t.as_secs_f64() / read.as_secs_f64();
    println!(
        "process: {} sweeps, {} points ({:.1} % coloured), {:.1} MB raw on {} threads: read {:.1} ms, \
         process {:.1} ms (rayon) = {:.2}x read, {:.1} ms (one thread) = {:.2}x read; \
         {:.2} M points/s (rayon)",
        report.sweeps,
        report.points,
        100.0 * report.coloured_fraction(),
        bytes as f64 / 1e6,
        rayon::current_num_threads(),
        read.as_secs_f64() * 1e3,
        rayon_time.as_secs_f64() * 1e3,
        ratio(rayon_time),
        one_time.as_secs_f64() * 1e3,
        ratio(one_time),
        report.points as f64 / rayon_time.as_secs_f64() / 1e6,
    );
    let cpu_read = least_cpu_seconds(3, || {
        std::hint::black_box(read_all(&raw));
    });
    let cpu_process = least_cpu_seconds(3, || drop(process_once(&raw, &calibration)));
    println!(
        "process CPU time (all threads, least of three): read {:.1} ms, process {:.1} ms = {:.2}x read's",
        cpu_read * 1e3,
        cpu_process * 1e3,
        cpu_process / cpu_read,
    );
    let stages = stage_seconds(&raw, &calibration, dir.path());
    let share = |s: f64| format!("{:.2}x", s / read.as_secs_f64());
    println!(
        "process stages (busy time / read, {} threads): first pass {}, hash {}, read {}, build {}, fuse {}, write {}",
        rayon::current_num_threads(),
        share(stages.first_pass),
        share(stages.hash),
        share(stages.read),
        share(stages.build),
        share(stages.fuse),
        share(stages.write),
    );
}

/// The stages' busy times of a few runs, each the least seen (the run least disturbed).
fn stage_seconds(
    raw: &std::path::Path,
    calibration: &std::path::Path,
    dir: &std::path::Path,
) -> StageSeconds {
    (0..3)
        .map(|i| {
            let out = dir.join(format!("stages{i}"));
            let stages = process_into(raw, calibration, &out).stages;
            std::fs::remove_dir_all(&out).expect("removed");
            stages
        })
        .reduce(|a, b| StageSeconds {
            hash: a.hash.min(b.hash),
            first_pass: a.first_pass.min(b.first_pass),
            read: a.read.min(b.read),
            build: a.build.min(b.build),
            fuse: a.fuse.min(b.fuse),
            write: a.write.min(b.write),
        })
        .unwrap_or_default()
}

criterion_group!(benches, bench);
criterion_main!(benches);
