//! When frames happen: [`FrameTiming`] (rate, jitter, delivery latency) and [`FrameClock`],
//! which says when frame i was really exposed (ground truth) and what stamp the camera put
//! on it.
//!
//! Times are scene seconds (the scene's schedule runs on them; the runner maps scene time 0
//! to a host-base instant). Frame i's mid-exposure is i / rate plus Gaussian jitter drawn
//! from its own stream (seed, frame), clamped to ±0.45 periods so frames never swap order.
//! The camera stamps it on its own clock, which runs `camera_minus_host_s` ahead of the
//! host base (the calibration's `camera.time_offset_s`): stamp = exposure + offset, exactly
//! (a camera's clock knows when it exposed; what it does not know is the host's time).

use scanrig_core::numerics::rng::Rng;

use super::SimCameraError;
use super::config::{positive, within};

/// The camera's frame timing.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrameTiming {
    pub rate_hz: f64,
    /// σ of each exposure's deviation from its nominal time, s.
    pub jitter_sigma_s: f64,
    /// From mid-exposure to the frame leaving the camera (readout and transfer), s.
    pub delivery_latency_s: f64,
}

impl Default for FrameTiming {
    /// 30 fps, 0.5 ms jitter, 8 ms from mid-exposure to delivery.
    fn default() -> Self {
        FrameTiming {
            rate_hz: 30.0,
            jitter_sigma_s: 0.0005,
            delivery_latency_s: 0.008,
        }
    }
}

/// Largest jitter, in periods, so consecutive frames keep their order.
const MAX_JITTER_PERIODS: f64 = 0.45;
/// Names the jitter streams among the simulator's others.
const JITTER_STREAM: u64 = 0x7133_E700_0000_0002;

impl FrameTiming {
    pub fn period_s(&self) -> f64 {
        1.0 / self.rate_hz
    }

    pub(crate) fn validate(&self) -> Result<(), SimCameraError> {
        positive("timing.rate_hz", self.rate_hz)?;
        within("timing.jitter_sigma_s", self.jitter_sigma_s, 0.0, 1.0)?;
        within(
            "timing.delivery_latency_s",
            self.delivery_latency_s,
            0.0,
            10.0,
        )
    }
}

/// Frame times of one camera.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrameClock {
    timing: FrameTiming,
    camera_minus_host_s: f64,
    seed: u64,
}

impl FrameClock {
    pub fn new(timing: FrameTiming, camera_minus_host_s: f64, seed: u64) -> Self {
        FrameClock {
            timing,
            camera_minus_host_s,
            seed,
        }
    }

    pub fn timing(&self) -> &FrameTiming {
        &self.timing
    }

    /// Camera clock minus host base, s.
    pub fn camera_minus_host_s(&self) -> f64 {
        self.camera_minus_host_s
    }

    /// The true mid-exposure time of frame `frame`, scene seconds (ground truth).
    pub fn exposure_time_s(&self, frame: u64) -> f64 {
        let period_s = self.timing.period_s();
        let nominal_s = frame as f64 * period_s;
        if self.timing.jitter_sigma_s == 0.0 {
            return nominal_s;
        }
        let limit_s = MAX_JITTER_PERIODS * period_s;
        let z = Rng::for_stream(&[self.seed, JITTER_STREAM, frame]).normal();
        nominal_s + (self.timing.jitter_sigma_s * z).clamp(-limit_s, limit_s)
    }

    /// When frame `frame` leaves the camera, scene seconds.
    pub fn delivery_time_s(&self, frame: u64) -> f64 {
        self.exposure_time_s(frame) + self.timing.delivery_latency_s
    }

    /// The capture stamp frame `frame` carries: its exposure on the camera's clock, ns from
    /// scene time 0 (the runner adds the host-base instant of scene time 0).
    pub fn stamp_ns(&self, frame: u64) -> i64 {
        seconds_to_ns(self.exposure_time_s(frame) + self.camera_minus_host_s)
    }
}

/// Seconds to whole nanoseconds, rounded (saturating far outside ±292 years).
pub(crate) fn seconds_to_ns(seconds: f64) -> i64 {
    (seconds * 1e9).round() as i64
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn jitter_has_its_sigma_the_rate_holds_and_stamps_carry_the_offset() {
        let timing = FrameTiming {
            rate_hz: 60.0,
            jitter_sigma_s: 0.001,
            delivery_latency_s: 0.004,
        };
        let clock = FrameClock::new(timing, 2.5, 7);
        let n = 20_000u64;
        let deviations: Vec<f64> = (0..n)
            .map(|i| clock.exposure_time_s(i) - i as f64 / 60.0)
            .collect();
        let mean = deviations.iter().sum::<f64>() / n as f64;
        let sigma = (deviations.iter().map(|d| (d - mean).powi(2)).sum::<f64>() / n as f64).sqrt();
        assert!(mean.abs() < 5e-5, "{mean}");
        assert!((sigma / 0.001 - 1.0).abs() < 0.05, "{sigma}");
        for i in [0, 1, 999] {
            let exposure_ns = seconds_to_ns(clock.exposure_time_s(i));
            assert!((clock.stamp_ns(i) - exposure_ns - 2_500_000_000).abs() <= 1);
            assert!((clock.delivery_time_s(i) - clock.exposure_time_s(i) - 0.004).abs() < 1e-12);
        }
        // Same seed, same times; another seed, other times.
        assert_eq!(
            FrameClock::new(timing, 2.5, 7).exposure_time_s(5),
            clock.exposure_time_s(5)
        );
        assert_ne!(
            FrameClock::new(timing, 2.5, 8).exposure_time_s(5),
            clock.exposure_time_s(5)
        );
    }

    #[test]
    fn huge_jitter_never_swaps_frames_and_none_is_exact() {
        let wild = FrameTiming {
            rate_hz: 100.0,
            jitter_sigma_s: 0.5,
            delivery_latency_s: 0.0,
        };
        let clock = FrameClock::new(wild, 0.0, 1);
        assert!((0..1000).all(|i| clock.exposure_time_s(i) < clock.exposure_time_s(i + 1)));
        let exact = FrameClock::new(
            FrameTiming {
                jitter_sigma_s: 0.0,
                ..wild
            },
            0.0,
            1,
        );
        assert_eq!(exact.exposure_time_s(3), 0.03);
        assert_eq!(exact.stamp_ns(3), 30_000_000);
    }
}
