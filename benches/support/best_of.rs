//! The fastest of a few runs: what a workload costs when nothing else on the machine gets in
//! its way, for comparisons with a reference timed the same way.

use std::time::{Duration, Instant};

/// The shortest of `n` timed runs of `f`.
pub fn best_of(n: usize, mut f: impl FnMut()) -> Duration {
    (0..n)
        .map(|_| {
            let t = Instant::now();
            f();
            t.elapsed()
        })
        .min()
        .unwrap_or_default()
}
