//! The sensor's 24-bit millisecond counter, exactly as the clock estimators model it:
//!
//! ```text
//!   device_ms = floor(offset_ms + (1 + drift) · host_ms)  mod 2^24
//!   host_ms   = (host_ns − origin_ns) / 10^6            origin: power-on (or RS / reboot)
//! ```
//!
//! The counter stamps each scan (its value at step 0) and answers TM1. RS and a reboot restart
//! it at 0 from the moment they happen, keeping the drift (the crystal does not change).

/// The counter wraps here (2^24 ms ≈ 4.66 h).
pub const COUNTER_MODULUS_MS: i64 = 1 << 24;

const NS_PER_MS: f64 = 1e6;

/// How the device clock relates to the host clock.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ClockConfig {
    /// Device time at the emulator's start, ms (the time since the sensor was powered on).
    pub offset_ms: f64,
    /// Rate error: the device counts `1 + drift` ms per host ms (100 ppm fast = `1e-4`).
    pub drift: f64,
}

impl Default for ClockConfig {
    fn default() -> Self {
        Self {
            offset_ms: 0.0,
            drift: 0.0,
        }
    }
}

impl ClockConfig {
    /// Finite values and a positive rate.
    pub(crate) fn is_valid(&self) -> bool {
        self.offset_ms.is_finite() && self.drift.is_finite() && self.drift > -1.0
    }
}

/// The counter of one power-on epoch.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DeviceClock {
    offset_ms: f64,
    drift: f64,
    origin_ns: i64,
}

impl DeviceClock {
    /// A clock that reads `config.offset_ms` at host time `origin_ns`.
    pub fn new(config: ClockConfig, origin_ns: i64) -> Self {
        Self {
            offset_ms: config.offset_ms,
            drift: config.drift,
            origin_ns,
        }
    }

    /// True device time at `host_ns`, ms (not wrapped, not floored).
    pub fn device_ms(&self, host_ns: i64) -> f64 {
        let host_ms = host_ns.saturating_sub(self.origin_ns) as f64 / NS_PER_MS;
        // offset + host + drift·host rather than offset + (1 + drift)·host: the same value
        // without rounding the rate to f64 first.
        self.offset_ms + host_ms + self.drift * host_ms
    }

    /// The counter at `host_ns`: the 24-bit value the sensor sends.
    pub fn counter_ms(&self, host_ns: i64) -> u32 {
        // `as` saturates on absurd values; the modulus keeps the result in 0..2^24.
        let ms = self.device_ms(host_ns).floor() as i64;
        ms.rem_euclid(COUNTER_MODULUS_MS) as u32
    }

    /// Device ms per host ms.
    pub fn rate(&self) -> f64 {
        1.0 + self.drift
    }

    /// Restarts the counter at 0 at `host_ns` (RS, reboot).
    pub fn reset(&mut self, host_ns: i64) {
        self.offset_ms = 0.0;
        self.origin_ns = host_ns;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: i64 = 1_000_000;

    #[test]
    fn follows_offset_and_drift() {
        let clock = DeviceClock::new(
            ClockConfig {
                offset_ms: 5_000.25,
                drift: 100e-6,
            },
            7 * MS,
        );
        assert_eq!(clock.counter_ms(7 * MS), 5_000);
        // 10 s later the device has counted 10 001 ms.
        assert_eq!(clock.counter_ms(7 * MS + 10_000 * MS), 15_001);
        let slow = DeviceClock::new(
            ClockConfig {
                offset_ms: 0.0,
                drift: -0.5,
            },
            0,
        );
        assert_eq!(slow.counter_ms(1_999_999), 0);
        assert_eq!(slow.counter_ms(2 * MS), 1);
    }

    #[test]
    fn wraps_at_2_pow_24() {
        let clock = DeviceClock::new(
            ClockConfig {
                offset_ms: (COUNTER_MODULUS_MS - 2) as f64,
                drift: 0.0,
            },
            0,
        );
        assert_eq!(clock.counter_ms(MS), (COUNTER_MODULUS_MS - 1) as u32);
        assert_eq!(clock.counter_ms(2 * MS), 0);
        assert_eq!(clock.counter_ms(5 * MS), 3);
        // Before the origin the counter still reads a valid 24-bit value.
        assert_eq!(
            DeviceClock::new(ClockConfig::default(), 0).counter_ms(-MS),
            (COUNTER_MODULUS_MS - 1) as u32
        );
    }

    #[test]
    fn reset_restarts_at_zero() {
        let mut clock = DeviceClock::new(
            ClockConfig {
                offset_ms: 1e6,
                drift: 0.0,
            },
            0,
        );
        clock.reset(3 * MS);
        assert_eq!(clock.counter_ms(3 * MS), 0);
        assert_eq!(clock.counter_ms(3 * MS + 42 * MS), 42);
    }
}
