//! CPU time of a workload: user + system time of every thread of the bench. Unlike wall
//! time it leaves out the time other programs hold the core (preemption, a virtual machine's
//! steal), so it moves less between neighbouring runs on a shared machine; a neighbour on
//! the same physical core still slows it, so builds are compared alternately all the same.

/// The CPU time of the least of `n` runs of `f`, seconds.
pub fn least_cpu_seconds(n: usize, mut f: impl FnMut()) -> f64 {
    let cpu = || {
        let usage = nix::sys::resource::getrusage(nix::sys::resource::UsageWho::RUSAGE_SELF)
            .expect("getrusage");
        let seconds = |t: nix::sys::time::TimeVal| t.tv_sec() as f64 + t.tv_usec() as f64 * 1e-6;
        seconds(usage.user_time()) + seconds(usage.system_time())
    };
    (0..n)
        .map(|_| {
            let before = cpu();
            f();
            cpu() - before
        })
        .fold(f64::INFINITY, f64::min)
}
