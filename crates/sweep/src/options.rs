//! [`SweepOptions`]: every choice replay makes, with defaults a user of the rig can start from.
//!
//! The defaults keep every beam whose geometry can be trusted and drop what the sensor or the
//! servo cannot vouch for: error codes, ranges outside the sensor's DMIN..DMAX, veiling points
//! at depth edges, beams fired while the servo was still catching up with a jump of its
//! command, and beams outside the servo record.

use scanrig_core::clock::OfflineConfig;

use super::source::{LaserSource, TiltSource};

/// Where the sweep boundaries come from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize)]
pub enum SplitSource {
    /// `/rig/sweep` events when the recording has any, else the servo's reversals.
    #[default]
    Auto,
    /// Only `/rig/sweep` events (a recording without them has no sweeps).
    Events,
    /// Only the servo record's reversals, whatever events there are.
    Reversals,
}

pub use scanrig_urg::noise::RangeNoise;

/// The veiling (mixed-pixel) test on in-scan neighbours.
///
/// A beam whose footprint straddles a depth edge returns a blend of the two depths: a point
/// floating between the near and the far surface. It is dropped when
///
/// * it lies strictly between its two neighbours' ranges,
/// * it differs from both by more than `sigmas` range σ (so noise on one surface never
///   qualifies; the threshold grows with the range), and
/// * the neighbours differ from each other by more than `edge_ratio` times the step between
///   beams on either side of them — a depth edge, not a steep slope: along a surface seen
///   obliquely consecutive ranges change by similar steps, however large.
///
/// A thin object one beam wide is kept: it does not lie between its neighbours, which agree
/// with each other. So is a point next to an error code, which cannot be judged.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct VeilFilter {
    /// Range noise the point must stand out by, in σ of [`SweepOptions::noise`].
    pub sigmas: f64,
    /// How much larger than the steps around it the jump across the point must be.
    pub edge_ratio: f64,
}

impl Default for VeilFilter {
    fn default() -> Self {
        Self {
            sigmas: 3.0,
            edge_ratio: 4.0,
        }
    }
}

/// Every choice replay makes; see the module docs. Build it with struct update syntax:
/// `SweepOptions { voxel_m: Some(0.05), ..SweepOptions::default() }`.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct SweepOptions {
    /// The laser's record: scanrig's `/urg/scip`, or LaserScans on a topic.
    pub laser: LaserSource,
    /// The tilt's record: scanrig's `/servo/state`, a JointState joint, or `/tf`.
    pub tilt: TiltSource,
    /// Where sweep boundaries come from.
    pub split: SplitSource,
    /// A reversal of the servo's commanded position is taken once it has come back this far
    /// from its extreme (tilt through the calibration's servo model), so a jitter of a few
    /// quarter-microseconds never splits a sweep.
    pub reversal_hysteresis_rad: f64,
    /// The servo channel the tilt servo is on; `None`: the only channel in `/servo/state`.
    pub servo_channel: Option<u8>,
    /// Shortest range kept, m; `None`: the sensor's DMIN.
    pub min_range_m: Option<f64>,
    /// Longest range kept, m; `None`: the sensor's DMAX.
    pub max_range_m: Option<f64>,
    /// The veiling test; `None` keeps mixed returns.
    pub veil: Option<VeilFilter>,
    /// The sensor's range noise (the veiling threshold grows with it).
    pub noise: RangeNoise,
    /// The servo's top speed. When the command jumps by more than the servo turns in one
    /// controller update (a move at unlimited speed: step mode, the move to the first angle),
    /// the shaft is still on its way for |jump|/rate plus five time constants
    /// (`servo_lag_s`), and beams fired meanwhile are dropped. HS-422 at 4.8 V: 60° in 0.21 s.
    pub max_servo_rate_rad_per_s: f64,
    /// Polls further apart than this are not interpolated across (the servo was unplugged,
    /// the recorder stalled): beams in between are dropped.
    pub max_servo_gap_s: f64,
    /// Drop beams whose tilt the servo record does not pin down to within this. The command
    /// is only known at the polls; between two polls that differ, the controller changed its
    /// output at an instant nobody recorded (every 10 ms on the Maestro), so an interpolated
    /// tilt may be off by up to the difference. `None` keeps every beam (interpolated);
    /// `Some(0.0)` keeps only beams between equal polls, which needs polls much faster than
    /// the controller's updates (`poll_hz` ≫ 100) while nodding. See [`Self::tilt_margin_s`].
    pub max_tilt_uncertainty_rad: Option<f64>,
    /// How far around a beam's time the uncertainty looks for a change of the command: covers
    /// a poll's sampling window (half its round trip) and the error of the beam's time.
    pub tilt_margin_s: f64,
    /// Scans on either side whose step-0 stamps are fitted with one line to place each stamp
    /// between the sensor's 1 ms counter ticks (see `timing`); 0 keeps the clock's stamps.
    pub scan_train_half_window: usize,
    /// When the recording has no TM1 samples at all: step 0 is taken as the receive time
    /// minus this; `None`: the sweep of the mirror to AMAX (period · (AMAX + 1) / ARES).
    pub fallback_delay_s: Option<f64>,
    /// The offline clock smoother's tuning.
    pub clock: OfflineConfig,
    /// Also give each sweep a voxel-downsampled, unorganized cloud with this cell size, m.
    pub voxel_m: Option<f64>,
    /// Build sweeps on all cores (rayon) rather than one after another.
    pub parallel: bool,
}

impl Default for SweepOptions {
    fn default() -> Self {
        Self {
            laser: LaserSource::Scip,
            tilt: TiltSource::Servo,
            split: SplitSource::Auto,
            reversal_hysteresis_rad: 0.5_f64.to_radians(),
            servo_channel: None,
            min_range_m: None,
            max_range_m: None,
            veil: Some(VeilFilter::default()),
            noise: RangeNoise::URG_04LX,
            max_servo_rate_rad_per_s: 60_f64.to_radians() / 0.21,
            max_servo_gap_s: 0.25,
            max_tilt_uncertainty_rad: None,
            tilt_margin_s: 0.5e-3,
            scan_train_half_window: 200,
            fallback_delay_s: None,
            clock: OfflineConfig::default(),
            voxel_m: None,
            parallel: true,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn noise_is_10_mm_near_and_1_percent_far() {
        let n = RangeNoise::default();
        assert_eq!(n.sigma_m(0.4), 0.010);
        assert!((n.sigma_m(3.0) - 0.030).abs() < 1e-15);
    }
}
