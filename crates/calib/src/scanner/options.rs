//! What [`calibrate_scanner`](super::calibrate_scanner) assumes of the scene and how it fits.

use super::parameter::MechanicsParameter;
use crate::planes::PlaneOptions;
use scanrig_core::rig::ScannerMechanics;
use scanrig_sweep::{SweepOptions, TiltSource};

/// Standard deviations above which an estimate is flagged
/// [`WarningKind::Weak`](super::WarningKind::Weak).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WeakLimits {
    pub dx_m: f64,
    pub dz_m: f64,
    /// Relative to the gain.
    pub gain_fraction: f64,
    pub zero_rad: f64,
    pub lag_s: f64,
    pub deadband_us: f64,
}

impl WeakLimits {
    /// The limit for parameter `p` of `m`.
    pub fn limit(&self, p: MechanicsParameter, m: &ScannerMechanics) -> f64 {
        match p {
            MechanicsParameter::Dx => self.dx_m,
            MechanicsParameter::Dz => self.dz_m,
            MechanicsParameter::ServoGain => self.gain_fraction * m.servo_gain_rad_per_us.abs(),
            MechanicsParameter::ServoZero => self.zero_rad,
            MechanicsParameter::ServoLag => self.lag_s,
            MechanicsParameter::ServoDeadband => self.deadband_us,
        }
    }
}

impl Default for WeakLimits {
    /// A third of what a calibration is expected to reach (3 mm, 0.5 %, 0.2°, 5 ms), so a
    /// flagged parameter is one whose 3σ exceeds that.
    fn default() -> Self {
        WeakLimits {
            dx_m: 0.001,
            dz_m: 0.001,
            gain_fraction: 0.0017,
            zero_rad: 0.067_f64.to_radians(),
            lag_s: 0.0017,
            deadband_us: 1.0,
        }
    }
}

/// Options of `calibrate_scanner`.
#[derive(Debug, Clone)]
pub struct ScannerOptions {
    /// Take the floor (the lowest large horizontal plane) as level and estimate the servo
    /// zero against it. Off: zero keeps its start value.
    pub floor_level: bool,
    /// Take the near-vertical planes (walls, the sides of boxes and furniture) as plumb: their
    /// normals held horizontal. A wrong dz tilts the sweep's image of a wall by an angle that
    /// plane fits absorb; held plumb, the wall's tilt shows dz (and, with walls at different
    /// distances, the zero). For indoor scenes; off where walls lean.
    pub walls_plumb: bool,
    /// Parameters kept at their start values (measured otherwise, e.g. the lever arm with a
    /// ruler, where the scene holds them only weakly).
    pub hold: Vec<MechanicsParameter>,
    /// Replay options (servo channel, range filters, noise model).
    pub sweep: SweepOptions,
    /// Plane segmentation.
    pub planes: PlaneOptions,
    /// Neighbouring beams of one scan averaged into one point of the fit (see the module
    /// docs): the noise averages out, the geometry does not change.
    pub block_beams: usize,
    /// Cells this close (in rows and columns) to another segment are left out of the fit
    /// (see [`away_from_others`](crate::planes::away_from_others)).
    pub border_cells: usize,
    /// Cells this close to another object (a point well off the segment's plane) are left
    /// out of the fit.
    pub object_cells: usize,
    /// Points (averaged runs) per plane segment of one sweep at most (an even subsample).
    /// High enough to keep every run of a wall or floor segment: at 300 the 2 × 12 s ±40°
    /// sessions of the virtual rig kept 54k of the segments' 85k beams, σ(dx) 4.0 mm against
    /// 3.1 mm with all of them, for a few seconds more of fitting.
    pub max_points_per_segment: usize,
    /// Cauchy loss scale, in units of each point's noise across its surface: points off the
    /// surface by several σ (the foot of a box standing on the floor, within the segmentation's
    /// inlier distance) fade out instead of pulling the plane.
    pub cauchy_sigmas: f64,
    /// After a first fit, points off their plane by more than this many σ are dropped and the
    /// fit repeated.
    pub gate_sigmas: f64,
    /// Segment-and-fit rounds (the first segments with the start mechanics).
    pub rounds: usize,
    /// Sweeps whose speeds differ by less than this factor count as one speed (lag and
    /// deadband not separable).
    pub min_speed_ratio: f64,
    /// Segments of different sweeps are one plane when their normals differ by less than
    /// this, their distances from the tilt axis by less than `merge_offset_m` (a wrong lag
    /// turns a sweep about the axis, which keeps the distance; a wrong gain does not) and
    /// their extents overlap.
    pub merge_angle_rad: f64,
    pub merge_offset_m: f64,
    /// Standard deviations above which a warning is given.
    pub weak: WeakLimits,
}

impl Default for ScannerOptions {
    fn default() -> Self {
        ScannerOptions {
            floor_level: false,
            walls_plumb: false,
            hold: Vec::new(),
            sweep: SweepOptions::default(),
            planes: PlaneOptions {
                distance_m: INLIER_DISTANCE_M,
                ..PlaneOptions::default()
            },
            block_beams: 12,
            border_cells: 3,
            object_cells: 8,
            max_points_per_segment: 3000,
            cauchy_sigmas: 2.5,
            gate_sigmas: 3.0,
            rounds: 2,
            min_speed_ratio: 1.3,
            merge_angle_rad: 6_f64.to_radians(),
            merge_offset_m: 0.08,
            weak: WeakLimits::default(),
        }
    }
}

/// The segmentation's inlier distance, m: three σ of the URG's range noise at 4 m, so the
/// band takes a far wall's noise whole. A narrower band (the plane finder's 4 cm) keeps a far
/// wall's points near the plane of the mechanics it segments with, truncating their noise:
/// the bend the mechanics put in the wall then shows less than it is, and the fit follows the
/// truncation (seen: dx 15–34 mm off from ±30° sweeps, within 10 mm of the noiseless result
/// with this band). Points off their surface within it are the robust loss's and the gate's.
pub(super) const INLIER_DISTANCE_M: f64 = 0.12;

impl ScannerOptions {
    /// Whether the tilt is a measured joint angle (a `sensor_msgs/JointState` joint) rather
    /// than scanrig's servo record: it has no servo model to fit — no pulse gain, no
    /// deadband, no controller output stepping between polls.
    pub fn tilt_is_measured(&self) -> bool {
        matches!(self.sweep.tilt, TiltSource::Joint { .. })
    }
}
