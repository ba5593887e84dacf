//! Where `process`'s time goes: each stage's busy time, measured as the job runs, so the
//! report (and `--json`) says which stage bounds the job.

use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

/// Busy seconds of each stage. The stages overlap, so they add up to more than the job's wall
/// time; the largest bounds it. `build`, `fuse` and `write` are summed over their threads; a stage's
/// waits on its neighbours' queues are not counted.
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize)]
pub struct StageSeconds {
    /// SHA-256 of the inputs, on a thread of its own beside the first pass.
    pub hash: f64,
    /// The first pass: the clock, servo record, sweep spans and camera frames' instants.
    pub first_pass: f64,
    /// The second pass's reading: chunks decompressed, each sweep's messages gathered.
    pub read: f64,
    /// The sweeps' SCIP frames decoded and their points built.
    pub build: f64,
    /// Camera frames decoded, sweeps coloured, depth maps made, frames rectified.
    pub fuse: f64,
    /// Every output encoded (summed over the workers, which encode the sweeps they built and
    /// write their PLY/PCD/PNG files), compressed and written (the writer thread).
    pub write: f64,
}

/// The stages [`StageClocks`] times.
#[derive(Debug, Clone, Copy)]
pub(super) enum Stage {
    Hash,
    FirstPass,
    Read,
    Build,
    Fuse,
    Write,
}

/// The stages' clocks, shared by their threads.
#[derive(Debug, Default)]
pub(super) struct StageClocks {
    nanos: [AtomicU64; 6],
}

impl StageClocks {
    /// Runs `f`, counting its time to `stage`.
    pub(super) fn time<T>(&self, stage: Stage, f: impl FnOnce() -> T) -> T {
        let started = Instant::now();
        let value = f();
        self.add(stage, started.elapsed());
        value
    }

    pub(super) fn add(&self, stage: Stage, time: Duration) {
        let nanos = u64::try_from(time.as_nanos()).unwrap_or(u64::MAX);
        self.nanos[stage as usize].fetch_add(nanos, Ordering::Relaxed);
    }

    pub(super) fn seconds(&self) -> StageSeconds {
        let s = |stage: Stage| self.nanos[stage as usize].load(Ordering::Relaxed) as f64 * 1e-9;
        StageSeconds {
            hash: s(Stage::Hash),
            first_pass: s(Stage::FirstPass),
            read: s(Stage::Read),
            build: s(Stage::Build),
            fuse: s(Stage::Fuse),
            write: s(Stage::Write),
        }
    }
}
