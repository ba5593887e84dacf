//! Replay throughput, in beams (cells of the organized sweeps) per second, on a session
//! recorded on the virtual rig (realistic mode, 12 s, 6 sweeps): the whole
//! [`reconstruct`] (read, decode, clock fit, split, kinematics) and the per-sweep build
//! alone, each on all cores (rayon) and on one, in the same run.
//! `cargo bench --bench sweep`; the last lines print the rayon / one-core ratios.

#[path = "support/interleave.rs"]
mod interleave;
#[path = "../tests/sweep_support/mod.rs"]
mod sweep_support;

use std::time::Duration;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use interleave::interleaved;
use scanrig_log::LogReader;
use scanrig_sweep::{Replay, SweepOptions, reconstruct};
use sweep_support::{SessionConfig, record_session};

fn options(parallel: bool) -> SweepOptions {
    SweepOptions {
        parallel,
        ..SweepOptions::default()
    }
}

fn replay(c: &mut Criterion) {
    let session = record_session(&SessionConfig {
        ideal: false,
        seconds: 12.0,
        poll_hz: 100.0,
        sweep: None,
        scene: None,
    });
    let reader = LogReader::open(&[&session.path]).expect("readable");
    let calibration = session.calibration(false);
    let beams = reconstruct(&reader, &calibration, &options(true))
        .expect("replays")
        .counts
        .beams;
    let prepared =
        |parallel| Replay::prepare(&reader, &calibration, &options(parallel)).expect("prepares");
    let (all_cores, one_core) = (prepared(true), prepared(false));

    let mut group = c.benchmark_group("sweep");
    group.throughput(Throughput::Elements(beams as u64));
    group.sample_size(10);
    for (name, parallel) in [("rayon", true), ("one_core", false)] {
        group.bench_function(format!("reconstruct_{name}"), |b| {
            b.iter(|| reconstruct(&reader, &calibration, &options(parallel)))
        });
        let replay = if parallel { &all_cores } else { &one_core };
        group.bench_function(format!("build_{name}"), |b| b.iter(|| replay.build_all()));
    }
    group.finish();

    let rate = |t: Duration| beams as f64 / t.as_secs_f64() / 1e6;
    let whole = interleaved(
        || drop(reconstruct(&reader, &calibration, &options(true))),
        || drop(reconstruct(&reader, &calibration, &options(false))),
    );
    let build = interleaved(
        || drop(all_cores.build_all()),
        || drop(one_core.build_all()),
    );
    println!(
        "sweep: {beams} beams on {} threads; reconstruct {:.2} M beams/s (rayon) vs {:.2} \
         (one core), ratio {:.2}; build {:.2} vs {:.2}, ratio {:.2}",
        rayon::current_num_threads(),
        rate(whole.0),
        rate(whole.1),
        whole.1.as_secs_f64() / whole.0.as_secs_f64(),
        rate(build.0),
        rate(build.1),
        build.1.as_secs_f64() / build.0.as_secs_f64(),
    );
}

criterion_group!(benches, replay);
criterion_main!(benches);
