//! The recording time base, and the one trait every driver stamps through.
//!
//! Convention (the data contract's "Clocks"): **host base ns = `CLOCK_MONOTONIC` ns + one
//! epoch offset fixed when the recording starts**. The offset is "Unix time minus monotonic
//! time", sampled once, so stamps read as Unix times in viewers yet never jump when NTP steps
//! the wall clock, and a device stamp on `CLOCK_MONOTONIC` (a V4L2 buffer, GStreamer's system
//! clock) converts by adding the offset.
//!
//! This is the one place in [`crate::clock`] that reads an OS clock. Drivers take a
//! [`TimeSource`] — the recorder's [`HostClock`], or in tests any `Fn() -> i64` — so every
//! stamp of a recording is on the same base.

use std::time::{SystemTime, UNIX_EPOCH};

use nix::time::{ClockId, clock_gettime};

/// Now on the host base, in ns.
pub trait TimeSource: Send + Sync {
    fn now_ns(&self) -> i64;

    /// `host base − CLOCK_MONOTONIC`, in ns: add it to a `CLOCK_MONOTONIC` reading to put it
    /// on the host base. The default measures it by bracketing one [`TimeSource::now_ns`]
    /// call between two monotonic readings (exact to the call's duration).
    fn offset_from_monotonic_ns(&self) -> i64 {
        let before_ns = monotonic_now_ns();
        let host_ns = self.now_ns();
        let after_ns = monotonic_now_ns();
        host_ns - (before_ns + (after_ns - before_ns) / 2)
    }
}

/// Any `Fn() -> i64` is a time source (tests hand in fake clocks this way).
impl<F: Fn() -> i64 + Send + Sync> TimeSource for F {
    fn now_ns(&self) -> i64 {
        self()
    }
}

/// The recording time base: `CLOCK_MONOTONIC` plus the epoch offset fixed at [`start`].
/// Cheap to copy; every copy reads the same base.
///
/// [`start`]: HostClock::start
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct HostClock {
    /// Unix time minus monotonic time at the start, ns (stored in `scanrig.recording`).
    pub epoch_offset_ns: i64,
}

impl HostClock {
    /// Fixes the epoch offset now (at recording start).
    pub fn start() -> Self {
        Self {
            epoch_offset_ns: wall_now_ns() - monotonic_now_ns(),
        }
    }

    /// The current host-base time in ns.
    pub fn now_ns(&self) -> i64 {
        monotonic_now_ns() + self.epoch_offset_ns
    }
}

impl TimeSource for HostClock {
    fn now_ns(&self) -> i64 {
        HostClock::now_ns(self)
    }

    fn offset_from_monotonic_ns(&self) -> i64 {
        self.epoch_offset_ns
    }
}

/// `CLOCK_MONOTONIC` in ns: what `std::time::Instant` reads on Linux, and the clock V4L2
/// buffers and GStreamer's system clock stamp with.
pub fn monotonic_now_ns() -> i64 {
    // Linux guarantees CLOCK_MONOTONIC; failing to read it would be a broken kernel.
    let ts = clock_gettime(ClockId::CLOCK_MONOTONIC).expect("CLOCK_MONOTONIC is always readable");
    ts.tv_sec() * 1_000_000_000 + ts.tv_nsec()
}

/// The wall clock (CLOCK_REALTIME) in ns since the Unix epoch; may step with NTP.
pub fn wall_now_ns() -> i64 {
    match SystemTime::now().duration_since(UNIX_EPOCH) {
        Ok(d) => i64::try_from(d.as_nanos()).unwrap_or(i64::MAX),
        Err(before_epoch) => -i64::try_from(before_epoch.duration().as_nanos()).unwrap_or(i64::MAX),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_base_reads_as_unix_time_and_never_goes_back() {
        let clock = HostClock::start();
        let a = clock.now_ns();
        let b = clock.now_ns();
        assert!(b >= a);
        assert!((a - wall_now_ns()).abs() < 1_000_000_000);
        assert_eq!(
            TimeSource::offset_from_monotonic_ns(&clock),
            clock.epoch_offset_ns
        );
    }

    #[test]
    fn offset_from_monotonic_recovers_a_fixed_offset() {
        let clock = || monotonic_now_ns() + 1_000_000_000_000;
        let offset_ns = clock.offset_from_monotonic_ns();
        assert!(
            (offset_ns - 1_000_000_000_000).abs() < 50_000_000,
            "{offset_ns}"
        );
    }
}
