//! Instructions [`fuse_sweep`] executes per sweep, counted by valgrind's callgrind.
//!
//! Time on a shared or virtual machine moves by tens of percent between neighbouring runs of
//! one binary; the count of instructions executed does not move at all, so two builds of
//! fusion can be compared by one run of each. It does not see cache misses or the cost of a
//! division against an addition, so it complements the timings of `--bench fuse` rather
//! than replacing them.
//!
//! `cargo bench --no-default-features --bench fuse_instructions`: the bench starts itself
//! again under `valgrind --tool=callgrind`, counting only inside `fuse_sweep`, fuses the
//! `--bench fuse` sweep [`SWEEPS`] times on one thread, and prints the instructions per
//! sweep and per return. Where valgrind is not installed it says so and stops.

#[path = "support/fuse_case.rs"]
mod fuse_case;
#[path = "../tests/fuse_support/mod.rs"]
mod fuse_support;

use std::path::Path;
use std::process::Command;

use scanrig::fuse::{FuseOptions, fuse_sweep};

/// Sweeps fused under callgrind; the first fills the per-thread buffers, so the count per
/// sweep is an average over a first and later ones, as in `process`.
const SWEEPS: u64 = 2;

/// Set in the environment of the run under callgrind.
const UNDER_CALLGRIND: &str = "SCANRIG_FUSE_UNDER_CALLGRIND";

fn main() {
    if std::env::var_os(UNDER_CALLGRIND).is_some() {
        fuse_repeatedly();
        return;
    }
    let valgrind = Command::new("valgrind").arg("--version").output();
    if !valgrind.is_ok_and(|out| out.status.success()) {
        println!("SKIPPED fuse_instructions: valgrind is not installed (apt-get install valgrind)");
        return;
    }
    let counts =
        std::env::temp_dir().join(format!("scanrig-fuse-callgrind.{}", std::process::id()));
    let exe = std::env::current_exe().expect("the bench's own path");
    let run = Command::new("valgrind")
        .args([
            "--tool=callgrind",
            "--toggle-collect=scanrig::fuse::fusion::fuse_sweep",
        ])
        .arg(format!("--callgrind-out-file={}", counts.display()))
        .arg(exe)
        .env(UNDER_CALLGRIND, "1")
        .output()
        .expect("valgrind runs");
    assert!(
        run.status.success(),
        "callgrind: {}",
        String::from_utf8_lossy(&run.stderr)
    );
    let returns: u64 = String::from_utf8_lossy(&run.stdout)
        .trim()
        .parse()
        .expect("the fused sweep's returns");
    let instructions = total_instructions(&counts);
    let _ = std::fs::remove_file(&counts);
    let per_sweep = instructions / SWEEPS;
    println!(
        "fuse_instructions: fuse_sweep executes {:.1} M instructions per sweep of {returns} \
         returns = {:.0} per return (callgrind, one thread, mean of {SWEEPS} sweeps)",
        per_sweep as f64 / 1e6,
        per_sweep as f64 / returns as f64,
    );
}

/// Fuses the bench's sweep [`SWEEPS`] times on one thread and prints its returns.
fn fuse_repeatedly() {
    let case = fuse_case::calibration_area();
    let (projector, frames) = (case.projector(), case.frames());
    let options = FuseOptions::default();
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .expect("pool");
    one.install(|| {
        for _ in 0..SWEEPS {
            let fused = fuse_sweep(&case.sweep, &frames, &projector, &options).expect("fuses");
            drop(std::hint::black_box(fused));
        }
    });
    println!("{}", case.sweep.valid_points());
}

/// The instruction count callgrind wrote on its `summary:` (or `totals:`) line.
fn total_instructions(counts: &Path) -> u64 {
    let text = std::fs::read_to_string(counts).expect("callgrind's output");
    text.lines()
        .find_map(|line| {
            let rest = line
                .strip_prefix("summary:")
                .or_else(|| line.strip_prefix("totals:"))?;
            rest.split_whitespace().next()?.parse().ok()
        })
        .expect("a summary line in callgrind's output")
}
