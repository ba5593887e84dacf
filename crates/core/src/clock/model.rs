//! The measurement model both estimators share: coordinates, quantisation, what a TM1 sample
//! and a block of scans say about the clock line, and the tuning they have in common.
//!
//! Within an epoch, `x` is device time in ms since the epoch's origin and `y` is host time in
//! ns since the origin minus `x` at the nominal rate (10^6 ns per ms). The clock line is
//! `y = f(x)`: small and slowly varying, its slope in ns per ms is the host-versus-device rate
//! error in ppm. Working in `y` keeps every number a few seconds at most, so f64 is exact to
//! far below a nanosecond even on a host that has been up for months.
//!
//! * Quantisation: the counter reads the floor of the true device time, so a counter value `c`
//!   stands for `c + 0.5` ms on average (error uniform in ±0.5 ms, 0.29 ms RMS).
//! * A TM1 sample puts `f(x)` at the host midpoint of its exchange, error zero-mean when request
//!   and reply take equally long (an asymmetry is an offset nobody on the host can see). The
//!   device read its counter somewhere inside the exchange, so the midpoint is off by at most
//!   half the round trip: taken as uniform over that bracket, its σ² = rtt²/12 + (1 ms)²/12
//!   (the second term is the quantisation). Short exchanges thus weigh more, long ones (a
//!   scheduling hiccup on the host) hardly count.
//! * A scan arrives at `f(x) + delay`, delay ≥ some minimum `D` (rest of the sweep plus
//!   transfer). The earliest-arriving scan of a block of `n` consecutive scans lands at
//!   `f(x) + D + b_n`, where the bias `b_n` is the same for every block of `n`; the fits estimate
//!   `D + b_n` as one parameter, so scans give the line's shape and TM1 its absolute level.

use super::sample::{ClockSample, best_in_burst};
use super::unwrap::{DeviceTime, UnwrapConfig};

const NS_PER_MS: f64 = 1e6;

/// Tuning shared by the online and offline estimators.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct FitConfig {
    /// TM1 samples kept per burst, those with the lowest round trip. Kept samples are weighted
    /// by their round trip anyway; the cut only bounds how much a burst of bad exchanges counts.
    pub keep_per_burst: usize,
    /// Consecutive scans whose earliest arrival makes one envelope point. Larger blocks sit
    /// closer to the true minimum delay but give fewer points.
    pub envelope_block_scans: usize,
    /// Assumed noise of an envelope point (the offline fit re-estimates it from the data).
    pub envelope_sigma_ns: f64,
    /// Prior spread of the drift: what a clock with no data to say otherwise is allowed. It
    /// keeps a single burst from inventing a slope, and is negligible once data spans minutes.
    pub drift_prior_sigma_ppm: f64,
    /// Reset detection.
    pub unwrap: UnwrapConfig,
}

impl Default for FitConfig {
    fn default() -> Self {
        Self {
            keep_per_burst: 8,
            envelope_block_scans: 32,
            envelope_sigma_ns: 0.5e6,
            drift_prior_sigma_ppm: 200.0,
            unwrap: UnwrapConfig::default(),
        }
    }
}

/// One observation in epoch coordinates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Point {
    pub(crate) x_ms: f64,
    pub(crate) y_ns: f64,
}

/// A TM1 midpoint and its standard error (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Tm1Point {
    pub(crate) at: Point,
    pub(crate) sigma_ns: f64,
}

/// Variance of the counter's quantisation, ns²: uniform over 1 ms.
const QUANTISATION_VARIANCE_NS2: f64 = NS_PER_MS * NS_PER_MS / 12.0;

/// The origin of an epoch's coordinates: its first observation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Frame {
    origin_ms: i64,
    origin_ns: i64,
}

impl Frame {
    pub(crate) fn new(origin_ms: i64, origin_ns: i64) -> Self {
        Self {
            origin_ms,
            origin_ns,
        }
    }

    /// `x` of a counter value: the centre of its millisecond, relative to the origin.
    pub(crate) fn x_ms(&self, device_ms: i64) -> f64 {
        device_ms.saturating_sub(self.origin_ms) as f64 + 0.5
    }

    /// The observation of `host_ns` at `x_ms`.
    pub(crate) fn point(&self, x_ms: f64, host_ns: i64) -> Point {
        let host_rel_ns = host_ns.saturating_sub(self.origin_ns) as f64;
        Point {
            x_ms,
            y_ns: host_rel_ns - x_ms * NS_PER_MS,
        }
    }

    /// Host time of device time `x_ms` given the line's value `f_ns` there.
    pub(crate) fn host_ns(&self, x_ms: f64, f_ns: f64) -> i64 {
        // `as` saturates on overflow, which only absurd inputs reach.
        self.origin_ns
            .saturating_add((x_ms * NS_PER_MS + f_ns).round() as i64)
    }
}

/// The TM1 points of one burst: its `keep` lowest-round-trip samples, placed at their host
/// midpoints. `times` holds the unwrapped counter of each sample of `burst`.
pub(crate) fn burst_points(
    burst: &[ClockSample],
    times: &[DeviceTime],
    keep: usize,
    frame: &Frame,
) -> Vec<Tm1Point> {
    best_in_burst(burst, keep)
        .into_iter()
        .filter_map(|i| {
            let sample = burst.get(i)?;
            let time = times.get(i)?;
            let rtt_ns = sample.round_trip_ns()? as f64;
            Some(Tm1Point {
                at: frame.point(frame.x_ms(time.ms), sample.host_mid_ns()),
                sigma_ns: (rtt_ns * rtt_ns / 12.0 + QUANTISATION_VARIANCE_NS2).sqrt(),
            })
        })
        .collect()
}

/// Device clock rate relative to the host, in ppm (positive: the device runs fast), from the
/// slope of `f` in ns per ms.
pub(crate) fn drift_ppm(slope_ns_per_ms: f64) -> f64 {
    -slope_ns_per_ms * NS_PER_MS / (NS_PER_MS + slope_ns_per_ms)
}

/// Standard error of [`drift_ppm`] from that of the slope.
pub(crate) fn drift_std_dev_ppm(slope_ns_per_ms: f64, slope_sigma: f64) -> f64 {
    let rate = NS_PER_MS + slope_ns_per_ms;
    slope_sigma * NS_PER_MS * NS_PER_MS / (rate * rate)
}

/// Finds the earliest-arriving scan of each block of consecutive scans.
///
/// "Earliest" is measured by a caller's key, normally the residual against the current line,
/// so drift within a block does not favour its first scans.
#[derive(Debug, Clone)]
pub(crate) struct BlockMin {
    len: usize,
    count: usize,
    best: Option<(Point, f64)>,
}

impl BlockMin {
    pub(crate) fn new(len: usize) -> Self {
        Self {
            len: len.max(1),
            count: 0,
            best: None,
        }
    }

    /// Adds a scan; returns the block's earliest point when this scan completes the block.
    pub(crate) fn push(&mut self, point: Point, key: f64) -> Option<Point> {
        if self.best.is_none_or(|(_, best_key)| key < best_key) {
            self.best = Some((point, key));
        }
        self.count += 1;
        if self.count < self.len {
            return None;
        }
        self.count = 0;
        self.best.take().map(|(p, _)| p)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frame_round_trips_and_centres_the_millisecond() {
        let frame = Frame::new(1_000, 7_000_000_000);
        let x = frame.x_ms(1_010);
        assert_eq!(x, 10.5);
        let p = frame.point(x, 7_010_600_000);
        assert!((p.y_ns - 100_000.0).abs() < 1e-6);
        assert_eq!(frame.host_ns(p.x_ms, p.y_ns), 7_010_600_000);
    }

    #[test]
    fn drift_sign_and_size() {
        // Device 100 ppm fast: host advances 1/1.0001 ms per device ms.
        let slope = 1e6 / 1.0001 - 1e6;
        assert!((drift_ppm(slope) - 100.0).abs() < 1e-6);
        assert!((drift_std_dev_ppm(slope, 1.0) - 1.0002).abs() < 1e-4);
    }

    #[test]
    fn block_min_picks_the_smallest_key_per_block() {
        let mut blocks = BlockMin::new(3);
        let p = |x| Point { x_ms: x, y_ns: 0.0 };
        let emitted: Vec<Option<f64>> = [(1.0, 5.0), (2.0, 1.0), (3.0, 4.0), (4.0, 9.0)]
            .into_iter()
            .map(|(x, key)| blocks.push(p(x), key).map(|q| q.x_ms))
            .collect();
        assert_eq!(emitted, [None, None, Some(2.0), None]);
    }
}
