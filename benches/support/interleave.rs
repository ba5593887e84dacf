//! Fair ratios on a noisy machine: two workloads timed alternately.

use std::time::{Duration, Instant};

/// Mean times of `a` and `b`, run alternately for about two seconds (three rounds at least),
/// so a machine busy with something else slows both alike and their ratio stays fair.
pub fn interleaved(mut a: impl FnMut(), mut b: impl FnMut()) -> (Duration, Duration) {
    let (mut time_a, mut time_b, mut runs) = (Duration::ZERO, Duration::ZERO, 0u32);
    let start = Instant::now();
    while start.elapsed() < Duration::from_secs(2) || runs < 3 {
        let t = Instant::now();
        a();
        time_a += t.elapsed();
        let t = Instant::now();
        b();
        time_b += t.elapsed();
        runs += 1;
    }
    (time_a / runs, time_b / runs)
}
