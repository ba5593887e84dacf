//! Unwrapping the URG's 24-bit millisecond counter into epochs of unbounded device time.
//!
//! The counter wraps every 2^24 ms (≈ 4.66 h), real units repeat a value or step slightly
//! back, and `RS` or a reboot restarts it from zero. Each counter value is read together with
//! the host time it was observed at, so the unwrapper can tell these apart: the device must
//! have advanced by about as much as the host did. A value far from that expectation starts a
//! new *epoch*: a stretch of device time with its own clock line, which the estimators fit
//! separately.

/// Period of the SCIP timestamp: 24 bits of milliseconds.
pub const COUNTER_MODULUS_MS: i64 = 1 << 24;

const NS_PER_MS: i64 = 1_000_000;

/// An unwrapped device time: milliseconds of the device counter within one epoch.
///
/// `ms` starts at the epoch's first raw counter value and grows by 2^24 at each wrap, so it is
/// comparable only with times of the same `epoch`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct DeviceTime {
    /// Epoch number: 0 for the first observation, +1 at every detected counter reset.
    pub epoch: u32,
    /// Unwrapped counter value in milliseconds.
    pub ms: i64,
}

/// The value congruent to `raw_ms` modulo 2^24 that lies nearest to `expected_ms`.
///
/// Use it to unwrap a counter read long after the last one (e.g. TM1 samples minutes apart)
/// when the expected value comes from the host clock. Bits above the 24th are ignored, since
/// the wire format cannot carry them. Ties (exactly 2^23 away) resolve forward.
pub fn unwrap_near(raw_ms: u32, expected_ms: i64) -> i64 {
    let raw = i64::from(raw_ms) & (COUNTER_MODULUS_MS - 1);
    let half = COUNTER_MODULUS_MS / 2;
    let ahead = (raw - expected_ms.rem_euclid(COUNTER_MODULUS_MS)).rem_euclid(COUNTER_MODULUS_MS);
    let delta = if ahead > half {
        ahead - COUNTER_MODULUS_MS
    } else {
        ahead
    };
    expected_ms.saturating_add(delta)
}

/// How far the device may disagree with the host before the unwrapper declares a reset.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct UnwrapConfig {
    /// Fixed part of the tolerance. It must cover the largest difference in observation delay
    /// between two consecutive observations: a scan is observed when its last byte arrives
    /// (≈ 25–30 ms after capture on a USB UBG, over 1 s on a URG-04LX at 19200 bit/s), a TM1
    /// value within a round trip. Resets closer together than this go unnoticed.
    pub reset_tolerance_ms: i64,
    /// Worst-case rate difference between device and host clocks; the tolerance grows by this
    /// fraction of the host time elapsed since the previous observation, so long gaps (laser
    /// paused for hours) do not look like resets.
    pub drift_bound_ppm: f64,
}

impl Default for UnwrapConfig {
    fn default() -> Self {
        Self {
            reset_tolerance_ms: 3_000,
            drift_bound_ppm: 1_000.0,
        }
    }
}

/// The result of feeding one counter value to an [`Unwrapper`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Unwrapped {
    /// The unwrapped time.
    pub time: DeviceTime,
    /// True when this value opens an epoch: the very first value, or one after a reset.
    pub starts_epoch: bool,
}

/// Stateful unwrapper for one device; feed it every counter value in host-time order.
///
/// Small backward steps (repeated or slightly earlier values) are returned as they are,
/// slightly earlier, rather than being clamped or read as a wrap: clamping would bias the
/// estimators, and a wrap would jump 4.66 h.
#[derive(Debug, Clone)]
pub struct Unwrapper {
    config: UnwrapConfig,
    last: Option<Observation>,
}

#[derive(Debug, Clone, Copy)]
struct Observation {
    time: DeviceTime,
    host_ns: i64,
}

impl Unwrapper {
    /// An unwrapper that has seen nothing yet.
    pub fn new(config: UnwrapConfig) -> Self {
        Self { config, last: None }
    }

    /// Unwrap `raw_ms`, observed at `host_ns` on the host base.
    pub fn push(&mut self, raw_ms: u32, host_ns: i64) -> Unwrapped {
        let raw = i64::from(raw_ms) & (COUNTER_MODULUS_MS - 1);
        let (time, starts_epoch) = match self.last {
            None => (DeviceTime { epoch: 0, ms: raw }, true),
            Some(last) => {
                let elapsed_ns = host_ns.saturating_sub(last.host_ns);
                let expected_ms = last.time.ms.saturating_add(elapsed_ns / NS_PER_MS);
                let candidate_ms = unwrap_near(raw_ms, expected_ms);
                let tolerance_ms = self.config.reset_tolerance_ms as f64
                    + self.config.drift_bound_ppm * 1e-6 * (elapsed_ns as f64 / 1e6).abs();
                if (candidate_ms.saturating_sub(expected_ms) as f64).abs() > tolerance_ms {
                    let epoch = last.time.epoch.saturating_add(1);
                    (DeviceTime { epoch, ms: raw }, true)
                } else {
                    let epoch = last.time.epoch;
                    (
                        DeviceTime {
                            epoch,
                            ms: candidate_ms,
                        },
                        false,
                    )
                }
            }
        };
        self.last = Some(Observation { time, host_ns });
        Unwrapped { time, starts_epoch }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    const MS: i64 = NS_PER_MS;

    fn feed(values: &[(u32, i64)]) -> Vec<Unwrapped> {
        let mut unwrapper = Unwrapper::new(UnwrapConfig::default());
        values
            .iter()
            .map(|&(raw, host_ms)| unwrapper.push(raw, host_ms * MS))
            .collect()
    }

    #[test]
    fn forward_wrap_continues_counting() {
        let top = (COUNTER_MODULUS_MS - 10) as u32;
        let out = feed(&[(top, 0), (15, 25), (40, 50)]);
        let ms: Vec<i64> = out.iter().map(|u| u.time.ms).collect();
        assert_eq!(
            ms,
            [
                COUNTER_MODULUS_MS - 10,
                COUNTER_MODULUS_MS + 15,
                COUNTER_MODULUS_MS + 40
            ]
        );
        assert!(out.iter().all(|u| u.time.epoch == 0));
    }

    #[test]
    fn repeated_and_slightly_earlier_values_are_kept_without_a_wrap() {
        let out = feed(&[(1000, 0), (1000, 25), (1049, 50), (1047, 75), (1100, 100)]);
        let ms: Vec<i64> = out.iter().map(|u| u.time.ms).collect();
        assert_eq!(ms, [1000, 1000, 1049, 1047, 1100]);
        assert!(out.iter().skip(1).all(|u| !u.starts_epoch));
    }

    #[test]
    fn backward_jitter_at_the_wrap_stays_below_it() {
        let out = feed(&[(3, 0), ((COUNTER_MODULUS_MS - 2) as u32, 25)]);
        assert_eq!(out[1].time.ms, -2);
        assert!(!out[1].starts_epoch);
    }

    #[test]
    fn reset_to_zero_opens_a_new_epoch() {
        let out = feed(&[(900_000, 0), (900_025, 25), (0, 60), (25, 85)]);
        assert!(out[0].starts_epoch);
        assert!(out[2].starts_epoch);
        assert_eq!(out[2].time, DeviceTime { epoch: 1, ms: 0 });
        assert_eq!(out[3].time, DeviceTime { epoch: 1, ms: 25 });
    }

    #[test]
    fn reset_just_before_the_wrap_is_caught_by_the_host_clock() {
        // The counter was 100 ms below the wrap, the device restarted at 0: a plain 24-bit
        // difference reads that as a 100 ms forward wrap, but the host saw 20 s pass.
        let top = (COUNTER_MODULUS_MS - 100) as u32;
        let out = feed(&[(top, 0), (20, 20_000)]);
        assert!(out[1].starts_epoch);
    }

    #[test]
    fn long_gap_with_drift_is_not_a_reset() {
        // Three hours of silence, device 300 ppm fast: 3.24 s ahead of the host.
        let gap_ms = 3 * 3_600_000;
        let device_after = 5_000 + gap_ms + gap_ms * 3 / 10_000;
        let raw = (device_after % COUNTER_MODULUS_MS) as u32;
        let out = feed(&[(5_000, 0), (raw, gap_ms)]);
        assert!(!out[1].starts_epoch);
        assert_eq!(out[1].time.ms, device_after);
    }

    #[test]
    fn extreme_host_times_do_not_panic() {
        let out = feed(&[(1, i64::MIN / MS), (2, i64::MAX / MS), (u32::MAX, 0)]);
        assert_eq!(out.len(), 3);
    }

    proptest! {
        #[test]
        fn unwrap_near_is_congruent_and_nearest(raw in 0u32..(1 << 24), expected in -(1i64 << 40)..(1i64 << 40)) {
            let got = unwrap_near(raw, expected);
            prop_assert_eq!(got.rem_euclid(COUNTER_MODULUS_MS), i64::from(raw));
            prop_assert!((got - expected).abs() <= COUNTER_MODULUS_MS / 2);
        }
    }
}
