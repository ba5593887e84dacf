//! When scans happen: the mirror turns continuously from power-on, one scan per turn.
//!
//! ```text
//!   host time ─────┬───────────────────────┬───────────────────────┬────
//!                  step 0 of scan k        step 0 of scan k+1      …     period_host
//!                  ├──── AMAX/ARES · period ────┤
//!                                               data ready (sweep of the measured area done)
//! ```
//!
//! The motor is timed by the sensor's own crystal, so a turn lasts `60 000 / rpm` ms of
//! *device* time and `that / (1 + drift)` of host time: consecutive scan timestamps differ by
//! the nominal period, as on a real sensor, while the host sees the drifted one. A scan's data
//! goes out when the sweep has passed the last measurable step (AMAX), `period · AMAX / ARES`
//! after step 0, whatever range the command asked for.

const NS_PER_MS: f64 = 1e6;

/// The scan schedule of one motor speed setting.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Motor {
    /// Host time of step 0 of scan 0.
    origin_ns: i64,
    /// One turn in host ns.
    period_ns: f64,
    /// From step 0 to data ready, host ns.
    sweep_ns: f64,
}

impl Motor {
    /// A motor whose scan 0 starts at `origin_ns`, turning once per `period_device_ms` of
    /// device time on a clock of `rate` device ms per host ms; data ready after the fraction
    /// `ready_fraction` of a turn.
    pub(crate) fn new(
        origin_ns: i64,
        period_device_ms: f64,
        rate: f64,
        ready_fraction: f64,
    ) -> Self {
        let period_ns = period_device_ms * NS_PER_MS / rate;
        Self {
            origin_ns,
            period_ns,
            sweep_ns: period_ns * ready_fraction,
        }
    }

    /// Host time of step 0 of scan `k`.
    pub(crate) fn step0_ns(&self, k: u64) -> i64 {
        self.origin_ns
            .saturating_add((k as f64 * self.period_ns).round() as i64)
    }

    /// Host time at which scan `k`'s data is complete.
    pub(crate) fn ready_ns(&self, k: u64) -> i64 {
        self.step0_ns(k)
            .saturating_add(self.sweep_ns.round() as i64)
    }

    /// The first scan whose step 0 is at or after `host_ns`.
    pub(crate) fn first_at_or_after(&self, host_ns: i64) -> u64 {
        let elapsed = host_ns.saturating_sub(self.origin_ns);
        if elapsed <= 0 {
            return 0;
        }
        let mut k = (elapsed as f64 / self.period_ns).floor() as u64;
        // Rounding in step0_ns may put the estimate one scan off either way.
        while k > 0 && self.step0_ns(k - 1) >= host_ns {
            k -= 1;
        }
        while self.step0_ns(k) < host_ns {
            k += 1;
        }
        k
    }

    /// The latest scan that started at or after `since_ns` and is complete at `now_ns`.
    pub(crate) fn latest_complete(&self, since_ns: i64, now_ns: i64) -> Option<u64> {
        let first = self.first_at_or_after(since_ns);
        if self.ready_ns(first) > now_ns {
            return None;
        }
        let mut k = self.first_at_or_after(now_ns.saturating_sub(self.sweep_ns.round() as i64));
        while k > first && self.ready_ns(k) > now_ns {
            k -= 1;
        }
        while self.ready_ns(k + 1) <= now_ns {
            k += 1;
        }
        Some(k.max(first))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: i64 = 1_000_000;

    fn ubg() -> Motor {
        Motor::new(1_000 * MS, 25.0, 1.0, 725.0 / 1024.0)
    }

    #[test]
    fn scans_every_period_with_data_after_the_sweep() {
        let m = ubg();
        assert_eq!(m.step0_ns(0), 1_000 * MS);
        assert_eq!(m.step0_ns(4), 1_100 * MS);
        assert_eq!(m.ready_ns(0) - m.step0_ns(0), 17_700_195);
        let fast = Motor::new(0, 25.0, 1.0 + 1e-3, 0.5);
        assert_eq!(fast.step0_ns(1000), 24_975_024_975);
    }

    #[test]
    fn finds_scans_by_time() {
        let m = ubg();
        assert_eq!(m.first_at_or_after(0), 0);
        assert_eq!(m.first_at_or_after(1_000 * MS), 0);
        assert_eq!(m.first_at_or_after(1_000 * MS + 1), 1);
        assert_eq!(m.first_at_or_after(1_025 * MS), 1);
        assert_eq!(m.latest_complete(1_000 * MS, 1_010 * MS), None);
        assert_eq!(m.latest_complete(1_000 * MS, m.ready_ns(0)), Some(0));
        assert_eq!(m.latest_complete(1_000 * MS, m.ready_ns(3) + 1), Some(3));
        // Nothing before the laser came on counts.
        assert_eq!(m.latest_complete(1_051 * MS, m.ready_ns(3) - 1), None);
        assert_eq!(m.latest_complete(1_051 * MS, m.ready_ns(3)), Some(3));
    }
}
