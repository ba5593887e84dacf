//! End-to-end `process` throughput against simply reading the same recording, in the same
//! run: the target is processing at most 2× the cost of reading and decompressing the MCAP.
//! The recording is the demo's (virtual rig, realistic, camera frames), processed with its
//! ground-truth calibration; `process` runs on all cores (rayon) and in a one-thread pool.
//! `cargo bench --no-default-features --bench process` (without the rerun feature no .rrd is
//! written; with it, the rerun encoder adds its own cost). The last line prints the ratios.

#[path = "support/interleave.rs"]
mod interleave;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use interleave::interleaved;
use scanrig::jobs::process::{ProcessOptions, ProcessReport, process};
use scanrig_log::{Filter, LogReader};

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
    let options = ProcessOptions::new(
        vec![raw.to_path_buf()],
        calibration.to_path_buf(),
        out.path().join("out"),
    );
    process(&options, &scanrig::jobs::Quiet).expect("processes")
}

fn bench(c: &mut Criterion) {
    let dir = tempfile::tempdir().expect("temp dir");
    let demo = scanrig_cli::demo::run(&dir.path().join("demo")).expect("the demo runs");
    let (raw, calibration) = (demo.raw.clone(), demo.calibration.clone());
    let one_thread = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .expect("a pool");
    let report = process_once(&raw, &calibration);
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
}

criterion_group!(benches, bench);
criterion_main!(benches);
