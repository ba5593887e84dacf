//! Scanner mechanics — the lever arm (dx, dz) and the servo model (gain, zero, lag) — from
//! the planarity of the surfaces the sweeps see.
//!
//! Wrong mechanics bend and tear flat surfaces: a wrong gain curves the floor, a wrong lever
//! arm shifts the scan plane differently at every tilt, a wrong lag tilts the sweeps going up
//! one way and those going down the other, so the same wall seen twice no longer coincides.
//! [`calibrate_scanner`] therefore
//!
//! 1. takes each recording as read once by its caller ([`RawRecording::read`]): every beam
//!    before the servo model ([`RawBeam`]: range, beam angle, time) and the polled servo
//!    pulses;
//! 2. maps the beams through the current mechanics into organized sweeps and segments their
//!    large planes ([`super::planes`]); the segments of all sweeps and recordings are merged
//!    into the scene's planes (the scene is still, so one wall is one plane in every sweep);
//! 3. fits the mechanics and the planes (nuisance parameters) together by point-to-plane
//!    Levenberg–Marquardt over the re-mapped beams ([`super::solve`](mod@super::solve),
//!    Cauchy loss, residuals in units of the range noise σ(ρ)), then segments again with the
//!    fitted mechanics and fits once more, so the segmentation is not held back by the
//!    nominal start.
//!
//! The servo model fitted is the rig's (`scanrig_core::rig::ScannerMechanics`), φ = gain·(aim − 1500
//! µs) + zero, the aim being the pulse at t − lag through the deadband hysteresis h
//! (`servo_deadband_us`): a hobby servo ignores pulse changes within its deadband, so while it
//! moves its shaft trails the command by the constant pulse offset h against the direction of
//! motion (φ −= gain·h·sign(motion)), and standing still it stays h short of the pulse the way
//! it last moved. The fit uses only beams at steady motion or standing still, where the rig's
//! play operator is exactly that; near reversals, where the two differ, no beam is fitted.
//! Lag shifts the angle in proportion to the speed, the deadband by a constant per direction:
//! sweeps at two speeds tell them apart. At one speed they are the same effect; the deadband
//! is then kept at its start value (the lag absorbs the rest, lag + Δh/speed) and an
//! [`ObservabilityWarning`] says so.
//!
//! Servo zero is a rotation of the whole point cloud about the tilt axis, which planes alone
//! cannot see: it needs a reference. With [`ScannerOptions::floor_level`] the floor (the
//! lowest large horizontal plane) is taken as level — its normal fixed along z — and zero is
//! estimated against it; a rig standing tilted on a level floor then puts its own tilt into
//! zero. Without it zero keeps its start value and a warning says so.
//!
//! The scene decides how well the lever arm shows. A wall square to the rig at distance D
//! bends over a sweep by dx·(1 − cos φ) ≈ dx·φ²/2 and, for a gain error ε, by D·ε·φ²: one
//! curve, so such a wall cannot tell 3 mm of dx from 0.04 % of gain at 3.6 m. Walls seen
//! obliquely spread each scan's points over many distances, where the gain's bend grows
//! and the lever arm's does not: facing a room's corner
//! ([`scanrig_sim::scene::Scene::room_corner`] on the virtual rig) the fit holds dx and dz
//! within a millimetre, the default room only to a few.
//!
//! Details that matter on real data:
//!
//! * planes are nuisance parameters eliminated in closed form at every evaluation (variable
//!   projection, see `PlaneProblem`); the level floor keeps only its height;
//! * each point's noise is the range noise projected across its surface, σ(ρ)·|cos i|, so the
//!   far floor seen at a grazing angle is weighted as precise as it is, and the Cauchy loss
//!   and a 3σ gate after a first fit drop what lies off the surface; the incidence is that of
//!   each evaluation, which makes the residual the range residual (ρ − ρ̂)/σ(ρ): its
//!   derivatives then carry no range noise, which would bias the fit (see
//!   `PlaneProblem::residuals`);
//! * the segmentation's band is wide (`INLIER_DISTANCE_M`): one as narrow as the noise of a
//!   far wall truncates it and biases the lever arm;
//! * segment borders next to another segment or next to another object (the foot of a box
//!   standing on the floor) are left out, and planes facing along the tilt axis (side walls)
//!   are skipped: a return's y = ρ·sin θ depends on no mechanics;
//! * a sweep's points share its timing (the servo record's phase against the controller,
//!   the scans' stamps), so the standard deviations take a jackknife over the sweeps where
//!   it is larger than the covariance's ([`Problem::clusters`]; the lag's σ was half its
//!   error over seeds without it);
//! * the servo terms are fitted before the lever arm, and each fit is kept within a box
//!   around its start (lever arm ±5 cm, gain ±25 %, zero ±15°): far from the start planarity
//!   has trivial minima (a zero gain flattens every sweep into one plane).
//!
//! Whatever else the data cannot constrain is named: a parameter the solver finds
//! degenerate ([`SolveError::Degenerate`]) is held at its start value with a warning, and one
//! whose standard deviation exceeds [`ScannerOptions::weak`] is flagged.

use std::collections::BTreeMap;

use nalgebra::Vector3;

use super::planes::{Plane, PlaneOptions, away_from_others, fit_plane, segment_planes};
use super::solve::{Fit, Loss, Problem, SolveError, SolveOptions, solve};
use super::stats::residual_stats;
use scanrig_core::rig::{
    CENTRE_PULSE_US, Estimation, InputFile, Residuals, ScannerMechanics, rfc3339_utc,
};
use scanrig_devices::servo::maestro::UPDATE_PERIOD;
use scanrig_sweep::command::{CommandTrack, smoothing_window_s};
use scanrig_sweep::{OrganizedSweep, RangeNoise, RawBeam, RawRecording, SweepOptions};

/// The method name in `[estimation.scanner]`.
pub const METHOD: &str = "plane-lm";

/// A parameter of the fitted servo and lever-arm model.
/// Serialised by its name in the file ([`MechanicsParameter::name`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, serde::Serialize)]
pub enum MechanicsParameter {
    #[serde(rename = "dx_m")]
    Dx,
    #[serde(rename = "dz_m")]
    Dz,
    #[serde(rename = "servo_gain_rad_per_us")]
    ServoGain,
    #[serde(rename = "servo_zero_rad")]
    ServoZero,
    #[serde(rename = "servo_lag_s")]
    ServoLag,
    /// The servo's deadband hysteresis h (µs).
    #[serde(rename = "servo_deadband_us")]
    ServoDeadband,
}

impl MechanicsParameter {
    pub const ALL: [MechanicsParameter; 6] = [
        MechanicsParameter::Dx,
        MechanicsParameter::Dz,
        MechanicsParameter::ServoGain,
        MechanicsParameter::ServoZero,
        MechanicsParameter::ServoLag,
        MechanicsParameter::ServoDeadband,
    ];

    /// The name in the calibration file and the JSON output (with its unit).
    pub fn name(self) -> &'static str {
        match self {
            MechanicsParameter::Dx => "dx_m",
            MechanicsParameter::Dz => "dz_m",
            MechanicsParameter::ServoGain => "servo_gain_rad_per_us",
            MechanicsParameter::ServoZero => "servo_zero_rad",
            MechanicsParameter::ServoLag => "servo_lag_s",
            MechanicsParameter::ServoDeadband => "servo_deadband_us",
        }
    }
}

impl std::str::FromStr for MechanicsParameter {
    type Err = String;

    /// Its [`MechanicsParameter::name`], with or without the unit (`dx_m` or `dx`).
    fn from_str(text: &str) -> Result<Self, String> {
        MechanicsParameter::ALL
            .into_iter()
            .find(|p| {
                let name = p.name();
                text == name || name.rsplit_once('_').is_some_and(|(stem, _)| text == stem)
            })
            .ok_or_else(|| {
                let names: Vec<&str> = MechanicsParameter::ALL.iter().map(|p| p.name()).collect();
                format!(
                    "no mechanics parameter {text:?} (one of {})",
                    names.join(", ")
                )
            })
    }
}

impl std::fmt::Display for MechanicsParameter {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// Why a parameter is not (well) determined.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum WarningKind {
    /// Left at its start value by choice (no reference given).
    NotEstimated,
    /// Indistinguishable from another parameter on this data.
    Inseparable,
    /// The solver found it undetermined; left at its start value.
    Unobservable,
    /// Estimated, but with a standard deviation above [`ScannerOptions::weak`].
    Weak,
}

/// Something the data could not tell.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct ObservabilityWarning {
    pub parameter: MechanicsParameter,
    pub kind: WarningKind,
    pub message: String,
}

impl std::fmt::Display for ObservabilityWarning {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}: {}", self.parameter, self.message)
    }
}

/// Standard deviations above which an estimate is flagged [`WarningKind::Weak`].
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

/// Options of [`calibrate_scanner`].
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
    /// (see [`away_from_others`]).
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

/// A plane of the scene as fitted with the mechanics.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct FittedPlane {
    /// n·p = offset in the rig frame, |n| = 1.
    pub normal: [f64; 3],
    pub offset_m: f64,
    /// Beams of it in the fit.
    pub beams: usize,
    /// RMS point-to-plane distance, m.
    pub rms_m: f64,
    /// What the fit assumed of its orientation.
    pub reference: PlaneReference,
}

/// What a plane's orientation is held to in the fit.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum PlaneReference {
    /// Free: only planarity.
    Free,
    /// The floor, held level (normal along −z): [`ScannerOptions::floor_level`].
    Level,
    /// Held plumb (normal horizontal): [`ScannerOptions::walls_plumb`].
    Plumb,
}

/// The result of [`calibrate_scanner`].
#[derive(Debug, Clone)]
pub struct ScannerFit {
    /// The estimate; parameters not estimated keep their start values.
    pub mechanics: ScannerMechanics,
    /// The parameters estimated, in [`MechanicsParameter::ALL`] order.
    pub estimated: Vec<MechanicsParameter>,
    /// One standard deviation of each estimated parameter, by [`MechanicsParameter::name`].
    pub std_dev: BTreeMap<String, f64>,
    /// Point-to-plane distances of the fit's points (runs of up to
    /// [`ScannerOptions::block_beams`] beams averaged), m.
    pub residuals: Residuals,
    /// The same among the points the robust loss kept at half weight or more, m.
    pub inlier_rms_m: f64,
    pub planes: Vec<FittedPlane>,
    /// The nodding speeds seen (median per recording), °/s of the fitted gain; 0 for a
    /// recording that stands still while it scans (step mode).
    pub speeds_deg_per_s: Vec<f64>,
    /// Sweeps used.
    pub sweeps: usize,
    /// Beams in the final fit.
    pub beams: usize,
    /// Points they were averaged into (runs of neighbouring beams of one scan).
    pub points: usize,
    pub warnings: Vec<ObservabilityWarning>,
}

impl ScannerFit {
    /// The `[estimation.scanner]` table: this fit from `inputs`, dated now.
    pub fn estimation(&self, inputs: Vec<InputFile>) -> Estimation {
        let mut notes = format!(
            "{} beams on {} planes from {} sweeps; nodding speeds {:?} deg/s; deadband {:.2} us",
            self.beams,
            self.planes.len(),
            self.sweeps,
            self.speeds_deg_per_s
                .iter()
                .map(|s| (s * 10.0).round() / 10.0)
                .collect::<Vec<_>>(),
            self.mechanics.servo_deadband_us,
        );
        for w in &self.warnings {
            notes.push_str("; ");
            notes.push_str(&w.to_string());
        }
        Estimation {
            method: METHOD.into(),
            date: rfc3339_utc(std::time::SystemTime::now()),
            notes,
            inputs,
            residuals: self.residuals.clone(),
            std_dev: self.std_dev.clone(),
        }
    }
}

/// Why the mechanics cannot be estimated.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ScannerError {
    #[error("no recording given")]
    NoRecordings,
    #[error("the start mechanics: {0}")]
    Start(scanrig_core::rig::Error),
    #[error(
        "{files}: no sweep with usable beams where the servo was moving steadily or standing still"
    )]
    NoBeams { files: String },
    #[error(
        "{files}: no plane of at least {min_points} points found in any sweep: the scene needs \
         large flat surfaces (floor, walls)"
    )]
    NoPlanes { files: String, min_points: usize },
    #[error(
        "{files}: the floor is to be taken as level, but no large horizontal plane below the \
         scanner was found"
    )]
    NoFloor { files: String },
    #[error("the fit failed: {0}")]
    Solve(SolveError),
}

impl From<SolveError> for ScannerError {
    fn from(e: SolveError) -> Self {
        ScannerError::Solve(e)
    }
}

/// Lags the fit may try, s: beyond these the model is clamped (a lag outside them is not a
/// servo's, and the servo record around every beam is checked to cover them).
const LAG_RANGE_S: (f64, f64) = (-0.05, 0.15);
/// Polls further apart are not interpolated across.
const MAX_POLL_GAP_S: f64 = 0.1;
/// Below this the command counts as standing still, µs/s.
const STILL_US_PER_S: f64 = 0.5;
/// A beam counts as taken at steady speed when the command's speed just before it and
/// around it are both within this fraction of the sweep's typical speed, in the same
/// direction: near reversals the deadband and the lag's transient do not follow the model.
const STEADY_FRACTION: f64 = 0.8;
/// Windows the command's speed is measured over, s (the Maestro changes its output in 10 ms
/// steps, so a single poll interval is too noisy).
const SPEED_WINDOW_S: f64 = 0.05;
const BEFORE_WINDOW_S: f64 = 0.25;
/// Segments merge only if their boxes overlap once widened by this (box tops of similar
/// height stand apart).
const MERGE_MARGIN_M: f64 = 0.1;
/// The noise across a surface is σ(ρ)·|cos incidence|, but never taken below this fraction
/// of σ(ρ) (at grazing incidence the beam's footprint and the tilt's jitter take over).
const MIN_INCIDENCE_FACTOR: f64 = 0.15;
/// The segmentation's inlier distance, m: three σ of the URG's range noise at 4 m, so the
/// band takes a far wall's noise whole. A narrower band (the plane finder's 4 cm) keeps a far
/// wall's points near the plane of the mechanics it segments with, truncating their noise:
/// the bend the mechanics put in the wall then shows less than it is, and the fit follows the
/// truncation (seen: dx 15–34 mm off from ±30° sweeps, within 10 mm of the noiseless result
/// with this band). Points off their surface within it are the robust loss's and the gate's.
const INLIER_DISTANCE_M: f64 = 0.12;
/// A point off a segment's plane by more than this many range σ is another object.
const OBJECT_SIGMAS: f64 = 4.0;
/// Planes whose normal is within about 10° of the tilt axis are left out.
const AXIS_FACING_COS: f64 = 0.985;
/// With [`ScannerOptions::walls_plumb`], planes whose normal is within this of horizontal
/// (under the round's start mechanics) are held plumb.
const PLUMB_WITHIN_RAD: f64 = 5.0 * std::f64::consts::PI / 180.0;
/// A merged plane needs at least this many beams to be fitted.
const MIN_PLANE_BEAMS: usize = 30;

/// Estimates the scanner mechanics from `recordings` (each a separate recording of a still
/// scene, read with [`RawRecording::read`]), starting from `start`. See the module docs.
pub fn calibrate_scanner(
    recordings: &[RawRecording],
    start: &ScannerMechanics,
    options: &ScannerOptions,
) -> Result<ScannerFit, ScannerError> {
    if recordings.is_empty() {
        return Err(ScannerError::NoRecordings);
    }
    start.validate().map_err(ScannerError::Start)?;
    let files = recordings
        .iter()
        .map(|r| r.files.to_string())
        .collect::<Vec<_>>()
        .join(", ");
    let data: Vec<Recording> = recordings
        .iter()
        .map(|raw| Recording::from_raw(raw, start.servo_lag_s, options.sweep.noise))
        .collect();
    fit_recordings(&data, start, options, &files)
}

/// A beam as the fit uses it.
#[derive(Debug, Clone, Copy)]
struct Beam {
    cell: usize,
    /// ρ cos θ and ρ sin θ: the return in the scan plane.
    along_m: f64,
    across_m: f64,
    sigma_m: f64,
    /// Seconds on its recording's [`CommandTrack`].
    t_s: f64,
    /// The motion's sign (deadband offset against it); 0 with no motion on record.
    direction: f64,
    /// The command's speed around the beam, µs/s (signed).
    speed_us_per_s: f64,
    /// Taken at steady speed or standing still: fit it. (Others only help segmentation.)
    usable: bool,
}

#[derive(Debug, Clone)]
struct SweepBeams {
    width: usize,
    rows: usize,
    beams: Vec<Beam>,
    /// Median |speed| of its usable moving beams, µs/s (0 if none).
    speed_us_per_s: f64,
}

#[derive(Debug, Clone)]
struct Recording {
    track: CommandTrack,
    sweeps: Vec<SweepBeams>,
}

impl Recording {
    fn from_raw(raw: &RawRecording, start_lag_s: f64, noise: RangeNoise) -> Recording {
        let track = CommandTrack::new(raw.pulses.iter().copied(), MAX_POLL_GAP_S);
        let sweeps = raw
            .sweeps
            .iter()
            .map(|sweep| sweep_beams(&track, sweep, start_lag_s, noise))
            .filter(|s| !s.beams.is_empty())
            .collect();
        Recording { track, sweeps }
    }
}

/// The beams of `raw` whose servo record covers every lag the fit may try, classified.
fn sweep_beams(
    track: &CommandTrack,
    raw: &scanrig_sweep::RawSweep,
    start_lag_s: f64,
    noise: RangeNoise,
) -> SweepBeams {
    let lag0 = start_lag_s.clamp(LAG_RANGE_S.0, LAG_RANGE_S.1);
    let mut beams: Vec<Beam> = raw
        .beams
        .iter()
        .filter_map(|b: &RawBeam| {
            let t = track.seconds(b.time_ns);
            if !track.covers(
                t - LAG_RANGE_S.1 - BEFORE_WINDOW_S,
                t - LAG_RANGE_S.0 + 0.05,
            ) {
                return None;
            }
            let tau = t - lag0;
            let speed = track.speed(tau - SPEED_WINDOW_S, tau + SPEED_WINDOW_S)?;
            let (sin, cos) = b.angle_rad.sin_cos();
            Some(Beam {
                cell: b.cell,
                along_m: b.range_m * cos,
                across_m: b.range_m * sin,
                sigma_m: noise.sigma_m(b.range_m).max(1e-4),
                t_s: t,
                direction: if speed.abs() < STILL_US_PER_S {
                    track.last_direction(tau)
                } else {
                    speed.signum()
                },
                speed_us_per_s: speed,
                usable: false,
            })
        })
        .collect();
    let mut moving: Vec<f64> = beams
        .iter()
        .map(|b| b.speed_us_per_s.abs())
        .filter(|&s| s >= STILL_US_PER_S)
        .collect();
    let typical = median(&mut moving).unwrap_or(0.0);
    let mut steady: Vec<f64> = Vec::new();
    for beam in &mut beams {
        let tau = beam.t_s - lag0;
        let Some(before) = track.speed(tau - BEFORE_WINDOW_S, tau) else {
            continue;
        };
        let now = beam.speed_us_per_s;
        let still = now.abs() < STILL_US_PER_S && before.abs() < STILL_US_PER_S;
        let steady_motion = typical > 0.0
            && now.signum() == before.signum()
            && now.abs() >= STEADY_FRACTION * typical
            && before.abs() >= STEADY_FRACTION * typical;
        beam.usable = still || steady_motion;
        if steady_motion {
            steady.push(now.abs());
        }
    }
    SweepBeams {
        width: raw.width,
        rows: raw.rows,
        beams,
        speed_us_per_s: median(&mut steady).unwrap_or(0.0),
    }
}

fn median(values: &mut [f64]) -> Option<f64> {
    if values.is_empty() {
        return None;
    }
    values.sort_by(f64::total_cmp);
    Some(values[values.len() / 2])
}

/// The full mechanics vector the model uses: dx, dz, gain, zero, lag, deadband (the order of
/// [`MechanicsParameter::ALL`]).
type Mechanics = [f64; 6];

fn mechanics_vector(m: &ScannerMechanics) -> Mechanics {
    [
        m.dx_m,
        m.dz_m,
        m.servo_gain_rad_per_us,
        m.servo_zero_rad,
        m.servo_lag_s,
        m.servo_deadband_us,
    ]
}

/// The command's averaging window for the lag of `m` (see [`smoothing_window_s`]).
fn window_of(m: &Mechanics) -> f64 {
    smoothing_window_s(m[4].clamp(LAG_RANGE_S.0, LAG_RANGE_S.1))
}

/// The tilt of `beam` under `m`, the command averaged over `window_s`, with the command
/// pulse's offset from centre (∂φ/∂gain); `None` where the servo record has no pulse.
fn tilt(m: &Mechanics, window_s: f64, track: &CommandTrack, beam: &Beam) -> Option<(f64, f64)> {
    let lag = m[4].clamp(LAG_RANGE_S.0, LAG_RANGE_S.1);
    let pulse = track.smoothed(beam.t_s - lag, window_s)?;
    let offset_us = pulse - CENTRE_PULSE_US - beam.direction * m[5];
    Some((m[2] * offset_us + m[3], offset_us))
}

/// The rig-frame point of `beam` at tilt `phi` (DESIGN.md "Frames and geometry").
fn point(m: &Mechanics, beam: &Beam, phi: f64) -> Vector3<f64> {
    let (s, c) = phi.sin_cos();
    let reach = beam.along_m + m[0];
    Vector3::new(c * reach - s * m[1], beam.across_m, s * reach + c * m[1])
}

/// The unit direction of `beam` in the rig frame at tilt `phi`.
fn beam_direction(beam: &Beam, phi: f64) -> Vector3<f64> {
    let (s, c) = phi.sin_cos();
    let range = beam.along_m.hypot(beam.across_m).max(1e-3);
    Vector3::new(c * beam.along_m, beam.across_m, s * beam.along_m) / range
}

/// |cos incidence| of a beam along `direction` on a plane with `normal`, at least
/// [`MIN_INCIDENCE_FACTOR`].
fn incidence(normal: &Vector3<f64>, direction: &Vector3<f64>) -> f64 {
    normal.dot(direction).abs().max(MIN_INCIDENCE_FACTOR)
}

/// One sweep's beams through `m` as an organized cloud, for segmentation.
fn cloud(m: &Mechanics, track: &CommandTrack, sweep: &SweepBeams) -> OrganizedSweep {
    let cells = sweep.rows * sweep.width;
    let mut points_m = vec![[f32::NAN; 3]; cells];
    for beam in &sweep.beams {
        if let (Some((phi, _)), Some(cell)) = (
            tilt(m, window_of(m), track, beam),
            points_m.get_mut(beam.cell),
        ) {
            let p = point(m, beam, phi);
            *cell = [p.x as f32, p.y as f32, p.z as f32];
        }
    }
    OrganizedSweep {
        index: 0,
        width: sweep.width,
        first_step: 0,
        scan_stamps_ns: vec![0; sweep.rows],
        points_m,
        time_s: vec![0.0; cells],
        intensity: None,
    }
}

/// A point of the fit: a run of neighbouring beams of one scan on one plane, averaged.
///
/// Within one scan the tilt is the same for every beam (up to the few hundred µs between
/// them), and for a fixed tilt the point is linear in the return's scan-plane coordinates, so
/// the mean of the coordinates maps to the mean of the points — exactly the point-to-plane
/// information of the run, with its noise averaged. The fit then handles a few tens of
/// thousands of points instead of every beam.
#[derive(Debug, Clone, Copy)]
struct Observation {
    recording: usize,
    /// The sweep of the recording it was taken in.
    sweep: usize,
    beam: Beam,
    /// Beams averaged.
    count: usize,
    /// |cos incidence| on its plane when segmented (at least [`MIN_INCIDENCE_FACTOR`]): the
    /// plane's fit weights it by the noise across the surface, σ(ρ)·|cos i| (1 until
    /// segmented).
    incidence: f64,
}

/// A plane of the scene: the segments of all sweeps that are one surface.
#[derive(Debug, Clone)]
struct Cluster {
    plane: Plane,
    /// The union of its segments' boxes, m.
    bounds_m: [[f64; 3]; 2],
    members: Vec<Observation>,
    reference: PlaneReference,
}

/// Whether two boxes overlap once each is widened by `margin_m`.
fn overlap(a: &[[f64; 3]; 2], b: &[[f64; 3]; 2], margin_m: f64) -> bool {
    (0..3).all(|i| a[0][i] - margin_m <= b[1][i] && b[0][i] - margin_m <= a[1][i])
}

/// The usable beams of `cells` (a segment, ascending) averaged in runs of at most `block`
/// consecutive columns of one scan, then thinned evenly to at most `max` points.
fn observations(
    (recording, sweep_index): (usize, usize),
    sweep: &SweepBeams,
    by_cell: &[usize],
    cells: &[usize],
    block: usize,
    max: usize,
) -> Vec<Observation> {
    let block = block.max(1);
    let width = sweep.width.max(1);
    let mut out: Vec<Observation> = Vec::new();
    let mut run: Vec<Beam> = Vec::new();
    let mut run_key = None;
    let flush = |run: &mut Vec<Beam>, out: &mut Vec<Observation>| {
        if run.is_empty() {
            return;
        }
        let k = run.len() as f64;
        let mut mean = run[0];
        mean.along_m = run.iter().map(|b| b.along_m).sum::<f64>() / k;
        mean.across_m = run.iter().map(|b| b.across_m).sum::<f64>() / k;
        mean.t_s = run.iter().map(|b| b.t_s).sum::<f64>() / k;
        mean.sigma_m = run
            .iter()
            .map(|b| b.sigma_m * b.sigma_m)
            .sum::<f64>()
            .sqrt()
            / k;
        out.push(Observation {
            recording,
            sweep: sweep_index,
            beam: mean,
            count: run.len(),
            incidence: 1.0,
        });
        run.clear();
    };
    for &cell in cells {
        let Some(beam) = by_cell
            .get(cell)
            .and_then(|&i| sweep.beams.get(i))
            .filter(|b| b.usable)
        else {
            continue;
        };
        let key = (cell / width, (cell % width) / block, beam.direction as i8);
        if run_key != Some(key) {
            flush(&mut run, &mut out);
            run_key = Some(key);
        }
        run.push(*beam);
    }
    flush(&mut run, &mut out);
    let stride = out.len().div_ceil(max.max(1)).max(1);
    out.into_iter().step_by(stride).collect()
}

/// Segments every sweep under `m` and merges the segments into the scene's planes; each
/// plane is refitted from all its points. Planes with too few beams are dropped.
fn segment(data: &[Recording], m: &Mechanics, options: &ScannerOptions) -> Vec<Cluster> {
    use rayon::prelude::*;
    let jobs: Vec<(usize, usize)> = data
        .iter()
        .enumerate()
        .flat_map(|(r, rec)| (0..rec.sweeps.len()).map(move |s| (r, s)))
        .collect();
    type Found = (Plane, [[f64; 3]; 2], Vec<Observation>);
    let segmented: Vec<Vec<Found>> = jobs
        .par_iter()
        .map(|&(r, s)| {
            let rec = &data[r];
            let sweep = &rec.sweeps[s];
            let organized = cloud(m, &rec.track, sweep);
            let mut by_cell = vec![usize::MAX; sweep.rows * sweep.width];
            for (i, beam) in sweep.beams.iter().enumerate() {
                if let Some(slot) = by_cell.get_mut(beam.cell) {
                    *slot = i;
                }
            }
            let segments = segment_planes(&organized, &options.planes);
            for seg in &segments {
                tracing::trace!(
                    "recording {r} sweep {s}: plane {:?} {:.3} m, {} cells, rms {:.4}",
                    seg.plane.normal,
                    seg.plane.offset_m,
                    seg.cells.len(),
                    seg.rms_m
                );
            }
            let inside = away_from_others(&segments, sweep.width, sweep.rows, options.border_cells);
            let inside: Vec<Vec<usize>> = segments
                .iter()
                .zip(inside)
                .map(|(segment, cells)| {
                    clear_of_objects(&organized, segment, &cells, sweep, options.object_cells)
                })
                .collect();
            segments
                .into_iter()
                .zip(inside)
                .map(|(segment, inner)| {
                    let members = observations(
                        (r, s),
                        sweep,
                        &by_cell,
                        &inner,
                        options.block_beams,
                        options.max_points_per_segment,
                    );
                    tracing::trace!(
                        "recording {r} sweep {s}: {:.3} m: {} cells, {} inside, {} points",
                        segment.plane.offset_m,
                        segment.cells.len(),
                        inner.len(),
                        members.len()
                    );
                    (segment.plane, segment.bounds_m, members)
                })
                .collect()
        })
        .collect();
    let mut clusters: Vec<Cluster> = Vec::new();
    for (plane, bounds_m, members) in segmented.into_iter().flatten() {
        let same = clusters.iter_mut().find(|c| {
            c.plane.angle_to(&plane) < options.merge_angle_rad
                && (c.plane.offset_m - plane.offset_m).abs() < options.merge_offset_m
                && overlap(&c.bounds_m, &bounds_m, MERGE_MARGIN_M)
        });
        match same {
            Some(cluster) => {
                cluster.members.extend(members);
                let [lo, hi] = &mut cluster.bounds_m;
                for (axis, (l, h)) in lo.iter_mut().zip(hi.iter_mut()).enumerate() {
                    *l = l.min(bounds_m[0][axis]);
                    *h = h.max(bounds_m[1][axis]);
                }
            }
            None => clusters.push(Cluster {
                plane,
                bounds_m,
                members,
                reference: PlaneReference::Free,
            }),
        }
    }
    clusters
        .into_iter()
        .filter(|c| c.members.iter().map(|o| o.count).sum::<usize>() >= MIN_PLANE_BEAMS)
        // A plane facing along the tilt axis (a side wall) tells nothing: a return's y,
        // ρ·sin θ, depends on no mechanics. It would only cost time.
        .filter(|c| c.plane.normal[1].abs() < AXIS_FACING_COS)
        .filter_map(|mut c| {
            let points: Vec<[f64; 3]> = c
                .members
                .iter()
                .filter_map(|o| observation_point(data, m, o))
                .map(Into::into)
                .collect();
            c.plane = fit_plane(&points)?.0;
            // The range noise acts along the beam: across a surface seen at a grazing angle
            // (the far floor) it is a fraction of σ(ρ). Weighting by the distance's own noise
            // gives those points their due and lets the robust loss see what lies off the
            // surface by more than that (the foot of a box face, the wall's bottom row).
            let normal = Vector3::from(c.plane.normal);
            for o in &mut c.members {
                let Some((phi, _)) = tilt(m, window_of(m), &data[o.recording].track, &o.beam)
                else {
                    continue;
                };
                o.incidence = incidence(&normal, &beam_direction(&o.beam, phi));
            }
            Some(c)
        })
        .collect()
}

fn observation_point(data: &[Recording], m: &Mechanics, o: &Observation) -> Option<Vector3<f64>> {
    let track = &data.get(o.recording)?.track;
    let (phi, _) = tilt(m, window_of(m), track, &o.beam)?;
    Some(point(m, &o.beam, phi))
}

/// The floor among `clusters`: the lowest large plane whose normal is within 15° of
/// vertical, below the scanner.
fn find_floor(data: &[Recording], m: &Mechanics, clusters: &[Cluster]) -> Option<usize> {
    let horizontal: Vec<(usize, f64, usize)> = clusters
        .iter()
        .enumerate()
        .filter(|(_, c)| c.plane.normal[2].abs() > 15_f64.to_radians().cos())
        .filter_map(|(i, c)| {
            let zs: Vec<f64> = c
                .members
                .iter()
                .filter_map(|o| observation_point(data, m, o))
                .map(|p| p.z)
                .collect();
            let mean = zs.iter().sum::<f64>() / zs.len().max(1) as f64;
            (mean < -0.1).then_some((i, mean, c.members.len()))
        })
        .collect();
    let largest = horizontal.iter().map(|h| h.2).max()?;
    horizontal
        .iter()
        .filter(|h| h.2 * 10 >= largest * 3)
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .map(|h| h.0)
}

/// An observation under trial mechanics.
struct FitPoint {
    p: Vector3<f64>,
    /// Its weight in its plane's fit, 1/(σ(ρ)·|cos i|)² with the incidence at segmentation
    /// (fixed, so the plane is a smooth function of the mechanics).
    weight: f64,
    /// σ(ρ) of the (averaged) range.
    range_sigma_m: f64,
    /// The beam's unit direction.
    direction: Vector3<f64>,
}

/// The point-to-plane problem in the mechanics alone (private; see the module docs): for any
/// candidate mechanics every plane (a nuisance parameter) is at its weighted least-squares
/// best — in closed form, the
/// smallest eigenvector of the points' weighted scatter, or for the level floor the mean
/// height — and the residuals are the points' distances from those planes in units of their
/// noise. This is variable projection (Golub & Pereyra): the same minimum and the same
/// mechanics covariance as fitting the planes' parameters alongside, with a six-column
/// Jacobian instead of one with three columns more per plane.
struct PlaneProblem<'a> {
    data: &'a [Recording],
    clusters: &'a [Cluster],
    free: Vec<MechanicsParameter>,
    fixed: Mechanics,
    /// The round's start, the centre of [`Self::plausible`].
    start: Mechanics,
    /// The command's averaging window, fixed for the solve (see [`solve_free`]): were it to
    /// follow the trial lag, the model would resolve more of the controller's 10 ms staircase
    /// at lags under one update, and the staircase's edges give the residuals a false minimum
    /// there (seen: lag 4 ms for a true 20 ms, deadband 13 µs for 8, one run in six).
    window_s: f64,
}

impl PlaneProblem<'_> {
    fn mechanics(&self, params: &[f64]) -> Mechanics {
        let mut m = self.fixed;
        for (value, p) in params.iter().zip(&self.free) {
            m[*p as usize] = *value;
        }
        m
    }

    /// Whether `m` is within what a rig like the start can be (see [`at_bound`]).
    fn plausible(&self, m: &Mechanics) -> bool {
        MechanicsParameter::ALL
            .iter()
            .all(|&p| excess(p, m, &self.start) < 1.0)
    }

    /// Each cluster's points under `m`.
    fn points(&self, m: &Mechanics, cluster: &Cluster) -> Vec<FitPoint> {
        cluster
            .members
            .iter()
            .map(|o| {
                let track = &self.data[o.recording].track;
                // Covered by construction (see `sweep_beams`); `tilt` clamps the lag into
                // the covered range, so the fallback is never taken.
                let (phi, _) = tilt(m, self.window_s, track, &o.beam).unwrap_or((m[3], 0.0));
                let across_m = o.beam.sigma_m * o.incidence;
                FitPoint {
                    p: point(m, &o.beam, phi),
                    weight: 1.0 / (across_m * across_m),
                    range_sigma_m: o.beam.sigma_m,
                    direction: beam_direction(&o.beam, phi),
                }
            })
            .collect()
    }

    /// The best plane (unit normal oriented like the cluster's, offset) of weighted points.
    fn best_plane(&self, k: usize, points: &[FitPoint]) -> (Vector3<f64>, f64) {
        let total: f64 = points
            .iter()
            .map(|f| f.weight)
            .sum::<f64>()
            .max(f64::MIN_POSITIVE);
        let reference = self.clusters[k].reference;
        if reference == PlaneReference::Level {
            let normal = Vector3::new(0.0, 0.0, -1.0);
            let offset = points.iter().map(|f| -f.p.z * f.weight).sum::<f64>() / total;
            return (normal, offset);
        }
        // Plain sums: this runs for every plane at every evaluation of the residuals.
        let mut c = [0.0; 3];
        for FitPoint { p, weight: w, .. } in points {
            c[0] += p.x * w;
            c[1] += p.y * w;
            c[2] += p.z * w;
        }
        let centroid = Vector3::new(c[0] / total, c[1] / total, c[2] / total);
        let orient = |normal: Vector3<f64>| {
            // A consistent orientation: the residuals' signs must not flip between
            // evaluations.
            let normal = if normal.dot(&Vector3::from(self.clusters[k].plane.normal)) < 0.0 {
                -normal
            } else {
                normal
            };
            (normal, normal.dot(&centroid))
        };
        let mut sums = [0.0; 6];
        for FitPoint { p, weight: w, .. } in points {
            let (x, y, z) = (p.x - centroid.x, p.y - centroid.y, p.z - centroid.z);
            sums[0] += w * x * x;
            sums[1] += w * x * y;
            sums[2] += w * x * z;
            sums[3] += w * y * y;
            sums[4] += w * y * z;
            sums[5] += w * z * z;
        }
        let scatter = nalgebra::Matrix3::new(
            sums[0], sums[1], sums[2], sums[1], sums[3], sums[4], sums[2], sums[4], sums[5],
        );
        if reference == PlaneReference::Plumb {
            // The normal in the horizontal plane: the smaller eigenvector of the horizontal
            // scatter.
            let eigen =
                nalgebra::SymmetricEigen::new(scatter.fixed_view::<2, 2>(0, 0).into_owned());
            let n = eigen.eigenvectors.column(eigen.eigenvalues.imin());
            return orient(Vector3::new(n[0], n[1], 0.0));
        }
        let eigen = nalgebra::SymmetricEigen::new(scatter);
        orient(
            eigen
                .eigenvectors
                .column(eigen.eigenvalues.imin())
                .into_owned(),
        )
    }

    /// Every cluster's best plane under `params`, and every member's signed distance from
    /// its plane (m, in the order of the residuals).
    fn planes_and_distances(&self, params: &[f64]) -> (Vec<(Vector3<f64>, f64)>, Vec<f64>) {
        let m = self.mechanics(params);
        let mut distances = Vec::new();
        let planes = self
            .clusters
            .iter()
            .enumerate()
            .map(|(k, c)| {
                let points = self.points(&m, c);
                let (normal, offset) = self.best_plane(k, &points);
                distances.extend(points.iter().map(|f| normal.dot(&f.p) - offset));
                (normal, offset)
            })
            .collect();
        (planes, distances)
    }
}

impl Problem for PlaneProblem<'_> {
    fn parameter_count(&self) -> usize {
        self.free.len()
    }

    fn residuals(&self, params: &[f64], out: &mut Vec<f64>) {
        let m = self.mechanics(params);
        if !self.plausible(&m) {
            // Far from any real rig, planarity has trivial minima (a zero gain flattens every
            // sweep into one plane): a wall of constant, large residuals keeps the search
            // near the start, where the true minimum is.
            let n: usize = self.clusters.iter().map(|c| c.members.len()).sum();
            out.extend(std::iter::repeat_n(1e3, n));
            return;
        }
        for (k, cluster) in self.clusters.iter().enumerate() {
            let points = self.points(&m, cluster);
            let (normal, offset) = self.best_plane(k, &points);
            // The distance over its own noise, σ(ρ)·|cos i| with the incidence of this
            // evaluation: that is the range residual, (ρ − ρ̂)/σ(ρ), whose derivatives hold no
            // noise. With the incidence fixed at segmentation the derivatives would carry the
            // point's range error through ∂(cos i)/∂mechanics — large at grazing incidence —
            // and, correlated with the residual, bias the fit (seen: dx 76 mm off on the
            // floor, σ 7 mm; 9 mm without range noise).
            out.extend(points.iter().map(|f| {
                (normal.dot(&f.p) - offset) / (f.range_sigma_m * incidence(&normal, &f.direction))
            }));
        }
    }

    /// The sweeps: a sweep's points share its timing (the servo record's phase, the scans'
    /// stamps), which the per-point noise does not describe.
    fn clusters(&self) -> Option<Vec<usize>> {
        let mut sweeps = BTreeMap::new();
        Some(
            self.clusters
                .iter()
                .flat_map(|c| &c.members)
                .map(|o| {
                    let next = sweeps.len();
                    *sweeps.entry((o.recording, o.sweep)).or_insert(next)
                })
                .collect(),
        )
    }

    fn derivative_step(&self, index: usize, value: f64) -> f64 {
        match self.free.get(index) {
            // The gain is ~0.0017 rad/µs: the default absolute step would be 0.06 % of it.
            Some(MechanicsParameter::ServoGain) => 1e-6 * value.abs().max(1e-4),
            _ => 1e-6 * value.abs().max(1.0),
        }
    }
}

/// The cells of `cells` (of `segment`) farther than `radius` rows and columns from any point
/// of `cloud` that lies off the segment's plane by more than [`OBJECT_SIGMAS`] range σ (and
/// twice the inlier distance): the foot of a box standing on the floor lies within the inlier
/// distance and joins the floor's segment, but the box above it does not, and keeping clear
/// of it keeps the foot out.
fn clear_of_objects(
    cloud: &OrganizedSweep,
    segment: &super::planes::PlaneSegment,
    cells: &[usize],
    sweep: &SweepBeams,
    radius: usize,
) -> Vec<usize> {
    let (width, rows) = (sweep.width, sweep.rows);
    if radius == 0 || width == 0 {
        return cells.to_vec();
    }
    let plane = &segment.plane;
    let object: Vec<bool> = cloud
        .points_m
        .iter()
        .map(|p| {
            if !p[0].is_finite() {
                return false;
            }
            let q = p.map(f64::from);
            let range = q[0].hypot(q[1]).hypot(q[2]);
            let limit = (OBJECT_SIGMAS * RangeNoise::default().sigma_m(range)).max(0.08);
            plane.distance_m(q).abs() > limit
        })
        .collect();
    // Dilate by `radius` along rows, then along columns.
    let mut along = vec![false; object.len()];
    for r in 0..rows {
        let mut last: Option<usize> = None;
        for c in 0..width {
            if object[r * width + c] {
                last = Some(c);
            }
            if last.is_some_and(|l| c - l <= radius) {
                along[r * width + c] = true;
            }
        }
        let mut next: Option<usize> = None;
        for c in (0..width).rev() {
            if object[r * width + c] {
                next = Some(c);
            }
            if next.is_some_and(|n| n - c <= radius) {
                along[r * width + c] = true;
            }
        }
    }
    let near = |cell: usize| {
        let (r, c) = (cell / width, cell % width);
        let lo = r.saturating_sub(radius);
        let hi = (r + radius).min(rows.saturating_sub(1));
        (lo..=hi).any(|rr| along.get(rr * width + c).copied().unwrap_or(false))
    };
    cells.iter().copied().filter(|&c| !near(c)).collect()
}

/// `clusters` without the members whose residual (in σ, in the problem's order) exceeds
/// `sigmas`.
fn gate(clusters: Vec<Cluster>, residuals: &[f64], sigmas: f64) -> Vec<Cluster> {
    let mut at = 0;
    clusters
        .into_iter()
        .map(|mut c| {
            let own = residuals.get(at..at + c.members.len()).unwrap_or(&[]);
            at += c.members.len();
            if own.len() == c.members.len() {
                c.members = c
                    .members
                    .iter()
                    .zip(own)
                    .filter(|(_, r)| r.abs() <= sigmas)
                    .map(|(o, _)| *o)
                    .collect();
            }
            c
        })
        .filter(|c| c.members.len() >= 3)
        .collect()
}

/// One round's fit.
struct RoundFit {
    m: Mechanics,
    fit: Fit,
    free: Vec<MechanicsParameter>,
    unobservable: Vec<MechanicsParameter>,
    /// Each cluster's plane at the fit.
    planes: Vec<(Vector3<f64>, f64)>,
    /// Each residual's point-to-plane distance at the fit, m.
    distances_m: Vec<f64>,
}

/// How far parameter `p` of `m` has moved from `start`, as a fraction of the most a rig like
/// the start can differ: lever arm 3 cm, gain 25 %, zero 15°, deadband 30 µs, lag to the
/// ends of the lags the fit may try.
fn excess(p: MechanicsParameter, m: &Mechanics, start: &Mechanics) -> f64 {
    let i = p as usize;
    match p {
        MechanicsParameter::Dx | MechanicsParameter::Dz => (m[i] - start[i]).abs() / 0.03,
        MechanicsParameter::ServoGain => (m[i] / start[i] - 1.0).abs() / 0.25,
        MechanicsParameter::ServoZero => (m[i] - start[i]).abs() / 15_f64.to_radians(),
        MechanicsParameter::ServoDeadband => m[i].abs() / 30.0,
        MechanicsParameter::ServoLag => {
            let centre = 0.5 * (LAG_RANGE_S.0 + LAG_RANGE_S.1);
            (m[i] - centre).abs() / (0.5 * (LAG_RANGE_S.1 - LAG_RANGE_S.0))
        }
    }
}

/// Whether the fit ran parameter `p` to the edge of what is plausible: the scene does not
/// hold it, something the model lacks pulls it.
fn at_bound(p: MechanicsParameter, m: &Mechanics, start: &Mechanics) -> bool {
    excess(p, m, start) > 0.97
}

/// How close the averaging window a solve used must be to its fitted lag's, s.
const WINDOW_TOLERANCE_S: f64 = 2e-4;

/// Solves repeated with the fitted lag's window at most (it converges in one or two: the
/// window moves the lag by a fraction of its own change).
const MAX_WINDOW_REFITS: usize = 4;

/// Fits `free` (the planes eliminated) from `m`; a mechanics parameter the solver finds
/// undetermined, or runs to the edge of the plausible (see [`at_bound`]), is held at its
/// value in `origin` and the fit repeated.
fn fit_round(
    data: &[Recording],
    origin: &Mechanics,
    m: &Mechanics,
    mut free: Vec<MechanicsParameter>,
    clusters: &[Cluster],
    options: &ScannerOptions,
) -> Result<RoundFit, ScannerError> {
    let solve_options = SolveOptions {
        loss: Loss::Cauchy {
            scale: options.cauchy_sigmas,
        },
        max_reweights: 3,
        tolerance: 1e-10,
    };
    let mut unobservable = Vec::new();
    // The servo terms first, the lever arm held: they move points by centimetres, the lever
    // arm by millimetres, and a search over both at once from a poor start can wander off.
    let servo: Vec<MechanicsParameter> = free
        .iter()
        .copied()
        .filter(|p| !matches!(p, MechanicsParameter::Dx | MechanicsParameter::Dz))
        .collect();
    let mut m = *m;
    if !servo.is_empty() && servo.len() < free.len() {
        let first = solve_free(
            (data, origin),
            &m,
            servo,
            clusters,
            &solve_options,
            &mut unobservable,
        )?;
        m = first.m;
    }
    free.retain(|p| !unobservable.contains(p));
    solve_free(
        (data, origin),
        &m,
        free,
        clusters,
        &solve_options,
        &mut unobservable,
    )
}

/// Solves for `free` from `m`; a parameter the solver finds undetermined is recorded in
/// `unobservable`, held fixed, and the fit repeated.
fn solve_free(
    (data, origin): (&[Recording], &Mechanics),
    m: &Mechanics,
    mut free: Vec<MechanicsParameter>,
    clusters: &[Cluster],
    solve_options: &SolveOptions,
    unobservable: &mut Vec<MechanicsParameter>,
) -> Result<RoundFit, ScannerError> {
    let mut m = *m;
    for p in unobservable.iter() {
        m[*p as usize] = origin[*p as usize];
    }
    // With the lag free: first with the command averaged over a whole update (no staircase
    // edges, so no false minimum at short lags, whatever the start lag), then with the fitted
    // lag's own window until the two agree: the same model replay uses. With the lag held its
    // window is known from the start.
    let mut window_s = if free.contains(&MechanicsParameter::ServoLag) {
        UPDATE_PERIOD.as_secs_f64()
    } else {
        window_of(&m)
    };
    let mut window_refits = 0;
    loop {
        let problem = PlaneProblem {
            data,
            clusters,
            free: free.clone(),
            fixed: m,
            start: *origin,
            window_s,
        };
        let start: Vec<f64> = free.iter().map(|p| m[*p as usize]).collect();
        match solve(&problem, &start, solve_options) {
            Ok(fit) => {
                let fitted = problem.mechanics(&fit.params);
                if let Some(i) = free.iter().position(|&p| at_bound(p, &fitted, origin)) {
                    let p = free.remove(i);
                    tracing::debug!("{p} ran to the edge of the plausible: {fitted:?}");
                    unobservable.push(p);
                    m = fitted;
                    m[p as usize] = origin[p as usize];
                    if free.is_empty() {
                        return Err(ScannerError::Solve(SolveError::Degenerate {
                            parameter: i,
                            condition: f64::INFINITY,
                        }));
                    }
                    continue;
                }
                let wanted_s = window_of(&fitted);
                if (wanted_s - window_s).abs() > WINDOW_TOLERANCE_S
                    && window_refits < MAX_WINDOW_REFITS
                {
                    window_s = wanted_s;
                    window_refits += 1;
                    m = fitted;
                    continue;
                }
                let (planes, distances_m) = problem.planes_and_distances(&fit.params);
                return Ok(RoundFit {
                    m: problem.mechanics(&fit.params),
                    planes,
                    distances_m,
                    fit,
                    free,
                    unobservable: unobservable.clone(),
                });
            }
            Err(SolveError::Degenerate { parameter, .. }) if parameter < free.len() => {
                let p = free.remove(parameter);
                unobservable.push(p);
                m[p as usize] = origin[p as usize];
                if free.is_empty() {
                    return Err(ScannerError::Solve(SolveError::Degenerate {
                        parameter,
                        condition: f64::INFINITY,
                    }));
                }
            }
            Err(e) => return Err(e.into()),
        }
    }
}

/// Segments, fits, and reports; `data` holds every recording's beams.
fn fit_recordings(
    data: &[Recording],
    start: &ScannerMechanics,
    options: &ScannerOptions,
    files: &str,
) -> Result<ScannerFit, ScannerError> {
    let usable = data
        .iter()
        .flat_map(|r| &r.sweeps)
        .flat_map(|s| &s.beams)
        .filter(|b| b.usable)
        .count();
    if usable == 0 {
        return Err(ScannerError::NoBeams {
            files: files.into(),
        });
    }
    let mut warnings = Vec::new();
    let mut free = vec![
        MechanicsParameter::Dx,
        MechanicsParameter::Dz,
        MechanicsParameter::ServoGain,
    ];
    if options.floor_level || options.walls_plumb {
        free.push(MechanicsParameter::ServoZero);
    } else {
        warnings.push(ObservabilityWarning {
            parameter: MechanicsParameter::ServoZero,
            kind: WarningKind::NotEstimated,
            message: "kept at its start value: planes alone cannot see it (it turns the whole \
                      cloud about the tilt axis, like a tilt of the rig); take the floor as \
                      level (--floor-level) to estimate it"
                .into(),
        });
    }
    let mut speeds: Vec<f64> = data
        .iter()
        .flat_map(|r| &r.sweeps)
        .map(|s| s.speed_us_per_s)
        .filter(|&s| s > 0.0)
        .collect();
    speeds.sort_by(f64::total_cmp);
    let gain0 = start.servo_gain_rad_per_us.abs();
    match (speeds.first(), speeds.last()) {
        (None, _) | (_, None) => {
            for parameter in [
                MechanicsParameter::ServoLag,
                MechanicsParameter::ServoDeadband,
            ] {
                warnings.push(ObservabilityWarning {
                    parameter,
                    kind: WarningKind::NotEstimated,
                    message: "the servo never moved steadily while the laser scanned (step \
                              mode?): lag and deadband cannot be seen; kept at the start value"
                        .into(),
                });
            }
        }
        (Some(&slow), Some(&fast)) if fast < options.min_speed_ratio * slow => {
            free.push(MechanicsParameter::ServoLag);
            warnings.push(ObservabilityWarning {
                parameter: MechanicsParameter::ServoLag,
                kind: WarningKind::Inseparable,
                message: format!(
                    "all sweeps run at one speed ({:.1} deg/s): lag and deadband hysteresis \
                     are not separable (the lag shifts the angle in proportion to the speed, \
                     the deadband by a constant per direction); the deadband keeps its start \
                     value and this lag absorbs the rest (lag + Δdeadband/speed); record sweeps at two speeds",
                    (slow * gain0).to_degrees()
                ),
            });
            warnings.push(ObservabilityWarning {
                parameter: MechanicsParameter::ServoDeadband,
                kind: WarningKind::Inseparable,
                message: "not estimated: inseparable from the lag at one sweep speed; kept at \
                          its start value"
                    .into(),
            });
        }
        _ => free.extend([
            MechanicsParameter::ServoLag,
            MechanicsParameter::ServoDeadband,
        ]),
    }

    for parameter in &options.hold {
        if free.contains(parameter) {
            warnings.push(ObservabilityWarning {
                parameter: *parameter,
                kind: WarningKind::NotEstimated,
                message: "held at its start value, as asked".into(),
            });
        }
    }
    free.retain(|p| !options.hold.contains(p));
    let origin = mechanics_vector(start);
    let mut m = origin;
    let mut last: Option<(RoundFit, Vec<Cluster>)> = None;
    for _ in 0..options.rounds.max(1) {
        let clock = std::time::Instant::now();
        let mut clusters = segment(data, &m, options);
        tracing::debug!("segmented in {:.1} s", clock.elapsed().as_secs_f64());
        if clusters.is_empty() {
            return Err(ScannerError::NoPlanes {
                files: files.into(),
                min_points: options.planes.min_points,
            });
        }
        if options.floor_level {
            let floor = find_floor(data, &m, &clusters).ok_or_else(|| ScannerError::NoFloor {
                files: files.into(),
            })?;
            clusters[floor].reference = PlaneReference::Level;
        }
        if options.walls_plumb {
            for c in &mut clusters {
                if c.plane.normal[2].abs() < PLUMB_WITHIN_RAD.sin() {
                    c.reference = PlaneReference::Plumb;
                }
            }
        }
        for (k, c) in clusters.iter().enumerate() {
            tracing::debug!(
                "plane {k}: normal {:?} offset {:.3} m, {} beams, {:?}",
                c.plane.normal,
                c.plane.offset_m,
                c.members.len(),
                c.reference
            );
        }
        let first = fit_round(data, &origin, &m, free.clone(), &clusters, options)?;
        // Trim what lies off its surface by more than the gate (the foot of a box standing
        // on the floor joins the floor's segment within the inlier distance) and fit again.
        let clusters = gate(clusters, &first.fit.residuals, options.gate_sigmas);
        let round = fit_round(data, &origin, &first.m, free.clone(), &clusters, options)?;
        tracing::debug!(
            "round: mechanics {:?}, sigma {:.3}, {:.1} s, {} evaluations",
            round.m,
            round.fit.sigma,
            clock.elapsed().as_secs_f64(),
            round.fit.evaluations
        );
        m = round.m;
        last = Some((round, clusters));
    }
    let Some((round, clusters)) = last else {
        return Err(ScannerError::NoPlanes {
            files: files.into(),
            min_points: options.planes.min_points,
        });
    };
    for parameter in &round.unobservable {
        warnings.push(ObservabilityWarning {
            parameter: *parameter,
            kind: WarningKind::Unobservable,
            message: "the scene does not constrain it (the fit is degenerate in it, or runs it \
                      to the edge of the plausible: too few planes of different orientation, \
                      or an effect the model lacks); kept at its start value"
                .into(),
        });
    }
    let held = held_spread(data, &origin, &round, &clusters, options)?;
    Ok(report(data, options, round, &clusters, &held, warnings))
}

/// The slowest recording's typical interval between servo polls, s.
fn slowest_poll_s(data: &[Recording]) -> f64 {
    data.iter()
        .map(|r| r.track.median_interval_s())
        .fold(0.0, f64::max)
}

/// How much of the lag the polls' phase leaves open, s: polled every Δ, a step of the
/// controller's output (every update T) is known only to within min(Δ, T) — a uniform
/// spread, σ = min(Δ, T)/√12. 0 when polled at least five times per update, where the
/// interpolation resolves the steps.
fn poll_phase_window_s(data: &[Recording]) -> f64 {
    let update_s = UPDATE_PERIOD.as_secs_f64();
    let poll_s = slowest_poll_s(data);
    if poll_s * 5.0 <= update_s {
        return 0.0;
    }
    poll_s.min(update_s)
}

/// How uncertain a lever arm is that the fit holds at its start (measured with a ruler, or
/// taken from a drawing), m: what [`held_spread`] carries into the other parameters.
const HELD_LEVER_ARM_SIGMA_M: f64 = 0.002;

/// The spread each estimated parameter inherits from the lever-arm terms held at their start
/// (asked to, or unobservable): the fit repeated with each moved by
/// [`HELD_LEVER_ARM_SIGMA_M`], the shifts of the others added in quadrature, by parameter.
/// A gain fitted with dx held is only as good as dx: on walls the two bend the sweep alike.
fn held_spread(
    data: &[Recording],
    origin: &Mechanics,
    round: &RoundFit,
    clusters: &[Cluster],
    options: &ScannerOptions,
) -> Result<[f64; 6], ScannerError> {
    let mut variance = [0.0; 6];
    for held in [MechanicsParameter::Dx, MechanicsParameter::Dz] {
        if round.free.contains(&held) {
            continue;
        }
        let (mut moved_origin, mut moved) = (*origin, round.m);
        moved_origin[held as usize] += HELD_LEVER_ARM_SIGMA_M;
        moved[held as usize] += HELD_LEVER_ARM_SIGMA_M;
        let refit = fit_round(
            data,
            &moved_origin,
            &moved,
            round.free.clone(),
            clusters,
            options,
        )?;
        for p in &round.free {
            variance[*p as usize] += (refit.m[*p as usize] - round.m[*p as usize]).powi(2);
        }
    }
    Ok(variance.map(f64::sqrt))
}

fn report(
    data: &[Recording],
    options: &ScannerOptions,
    round: RoundFit,
    clusters: &[Cluster],
    held: &[f64; 6],
    mut warnings: Vec<ObservabilityWarning>,
) -> ScannerFit {
    let m = round.m;
    let sd = round.fit.std_dev();
    let poll_phase_window_s = poll_phase_window_s(data);
    let poll_phase_s = poll_phase_window_s / 12_f64.sqrt();
    let mut std_dev = BTreeMap::new();
    for (i, parameter) in round.free.iter().enumerate() {
        let inherited = held[*parameter as usize];
        let mut sigma = sd[i].hypot(inherited);
        if *parameter == MechanicsParameter::ServoLag && poll_phase_s > 0.0 {
            sigma = sigma.hypot(poll_phase_s);
            if poll_phase_s > options.weak.lag_s {
                warnings.push(ObservabilityWarning {
                    parameter: *parameter,
                    kind: WarningKind::Weak,
                    message: format!(
                        "the servo was polled only every {:.1} ms: the record cannot tell when \
                         within that the controller stepped its output (every {:.0} ms), so the \
                         lag carries the polls' unknown phase, ±{:.1} ms (σ {:.1} ms, in its \
                         standard deviation); record calibration sessions with [servo] \
                         poll_hz = 1000",
                        slowest_poll_s(data) * 1e3,
                        UPDATE_PERIOD.as_secs_f64() * 1e3,
                        poll_phase_window_s / 2.0 * 1e3,
                        poll_phase_s * 1e3,
                    ),
                });
            }
        }
        std_dev.insert(parameter.name().to_string(), sigma);
        let limits = &options.weak;
        let limit = match parameter {
            MechanicsParameter::Dx => limits.dx_m,
            MechanicsParameter::Dz => limits.dz_m,
            MechanicsParameter::ServoGain => limits.gain_fraction * m[2].abs(),
            MechanicsParameter::ServoZero => limits.zero_rad,
            MechanicsParameter::ServoLag => limits.lag_s,
            MechanicsParameter::ServoDeadband => limits.deadband_us,
        };
        if sigma > limit {
            warnings.push(ObservabilityWarning {
                parameter: *parameter,
                kind: WarningKind::Weak,
                message: format!(
                    "weakly constrained: standard deviation {sigma:.3e} exceeds {limit:.3e}{}; \
                     more planes of different orientation, or more sweeps, would pin it down",
                    if inherited > 0.0 {
                        format!(
                            " ({inherited:.3e} of it from the lever arm held at its start, \
                             taken as good to {:.0} mm)",
                            HELD_LEVER_ARM_SIGMA_M * 1e3
                        )
                    } else {
                        String::new()
                    }
                ),
            });
        }
    }
    // The residuals come cluster by cluster, member by member (see `PlaneProblem`).
    let order: Vec<usize> = clusters
        .iter()
        .enumerate()
        .flat_map(|(k, c)| std::iter::repeat_n(k, c.members.len()))
        .collect();
    let metres = &round.distances_m;
    let inliers: Vec<f64> = metres
        .iter()
        .zip(&round.fit.weights)
        .filter(|(_, w)| **w >= 0.5)
        .map(|(r, _)| *r)
        .collect();
    let planes = round
        .planes
        .iter()
        .enumerate()
        .map(|(k, (normal, offset))| {
            let own: Vec<f64> = metres
                .iter()
                .zip(&order)
                .filter(|&(_, &plane)| plane == k)
                .map(|(r, _)| *r)
                .collect();
            FittedPlane {
                normal: (*normal).into(),
                offset_m: *offset,
                beams: clusters[k].members.iter().map(|o| o.count).sum(),
                rms_m: residual_stats(&own, "m").rms,
                reference: clusters[k].reference,
            }
        })
        .collect();
    let mut speeds_deg: Vec<f64> = data
        .iter()
        .map(|r| {
            let mut s: Vec<f64> = r
                .sweeps
                .iter()
                .map(|s| s.speed_us_per_s)
                .filter(|&s| s > 0.0)
                .collect();
            median(&mut s).map_or(0.0, |s| (s * m[2].abs()).to_degrees())
        })
        .collect();
    speeds_deg
        .iter_mut()
        .for_each(|s| *s = (*s * 100.0).round() / 100.0);
    let mechanics = ScannerMechanics {
        dx_m: m[0],
        dz_m: m[1],
        servo_gain_rad_per_us: m[2],
        servo_zero_rad: m[3],
        servo_lag_s: m[4].max(0.0),
        servo_deadband_us: m[5].max(0.0),
    };
    ScannerFit {
        mechanics,
        estimated: MechanicsParameter::ALL
            .into_iter()
            .filter(|p| round.free.contains(p))
            .collect(),
        std_dev,
        residuals: residual_stats(metres, "m"),
        inlier_rms_m: residual_stats(&inliers, "m").rms,
        planes,
        speeds_deg_per_s: speeds_deg,
        sweeps: data.iter().map(|r| r.sweeps.len()).sum(),
        beams: clusters
            .iter()
            .flat_map(|c| &c.members)
            .map(|o| o.count)
            .sum(),
        points: metres.len(),
        warnings,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use scanrig_sweep::RawSweep;

    /// Planes of a synthetic room (n·p = d): floor, back wall, side walls, a slanted panel.
    fn room() -> Vec<Plane> {
        let n = |v: [f64; 3]| Vector3::from(v).normalize().into();
        vec![
            Plane {
                normal: [0.0, 0.0, -1.0],
                offset_m: 0.6,
            },
            Plane {
                normal: [1.0, 0.0, 0.0],
                offset_m: 3.6,
            },
            Plane {
                normal: [0.0, 1.0, 0.0],
                offset_m: 2.2,
            },
            Plane {
                normal: [0.0, -1.0, 0.0],
                offset_m: 2.2,
            },
            Plane {
                normal: n([0.8, 0.6, 0.1]),
                offset_m: 1.8,
            },
        ]
    }

    fn truth() -> (ScannerMechanics, f64) {
        (
            ScannerMechanics {
                dx_m: 0.0935,
                dz_m: 0.0182,
                servo_zero_rad: 0.6_f64.to_radians(),
                servo_gain_rad_per_us: 0.0017,
                servo_lag_s: 0.020,
                servo_deadband_us: 3.0,
            },
            3.0,
        )
    }

    /// A recording of `planes` nodding ±300 µs at `speed_us_per_s` through `truth` (with
    /// deadband `h_us`), ranges with a deterministic ±`noise_m` pattern.
    fn synthetic(
        planes: &[Plane],
        speed_us_per_s: f64,
        truth: &ScannerMechanics,
        h_us: f64,
        noise_m: f64,
        seconds: f64,
    ) -> Recording {
        let amplitude = 300.0;
        let half_period = 2.0 * amplitude / speed_us_per_s;
        let command = |t: f64| {
            let phase = (t / half_period).rem_euclid(2.0);
            let tri = if phase < 1.0 { phase } else { 2.0 - phase };
            CENTRE_PULSE_US - amplitude + 2.0 * amplitude * tri
        };
        let direction = |t: f64| {
            if (t / half_period).rem_euclid(2.0) < 1.0 {
                1.0
            } else {
                -1.0
            }
        };
        let track = CommandTrack::new(
            (0..=(seconds * 100.0) as i64).map(|k| (k * 10_000_000, command(k as f64 * 0.01))),
            MAX_POLL_GAP_S,
        );
        let width = 120;
        let mut sweeps = Vec::new();
        let mut scan_t = 0.3;
        let mut counter = 0u64;
        let mut sweep_index = -1i64;
        let mut raw: Option<RawSweep> = None;
        while scan_t < seconds - 0.3 {
            let index = (scan_t / half_period).floor() as i64;
            if index != sweep_index {
                if let Some(done) = raw.take() {
                    sweeps.push(sweep_beams(&track, &done, 0.0, RangeNoise::default()));
                }
                sweep_index = index;
                raw = Some(RawSweep {
                    width,
                    rows: 0,
                    beams: Vec::new(),
                });
            }
            let Some(current) = raw.as_mut() else { break };
            let row = current.rows;
            current.rows += 1;
            for j in 0..width {
                let theta = (-115.0 + 230.0 * j as f64 / width as f64).to_radians();
                let t = scan_t + 0.025 * j as f64 / width as f64 * 0.66;
                let tau = t - truth.servo_lag_s;
                let phi = truth.tilt_rad(command(tau) - direction(tau) * h_us);
                let pose = scanrig_core::geometry::LaserPose::new(truth, phi);
                let (o, d) = (
                    Vector3::from(pose.origin_m()),
                    Vector3::from(pose.beam_direction(theta)),
                );
                let hit = planes
                    .iter()
                    .filter_map(|pl| {
                        let n = Vector3::from(pl.normal);
                        let along = n.dot(&d);
                        let range = (pl.offset_m - n.dot(&o)) / along;
                        (along.abs() > 1e-6 && range > 0.1).then_some(range)
                    })
                    .min_by(f64::total_cmp);
                let Some(range) = hit.filter(|r| *r < 5.0) else {
                    continue;
                };
                counter += 1;
                let wiggle = noise_m * ((counter * 7919 % 13) as f64 / 6.0 - 1.0);
                current.beams.push(RawBeam {
                    cell: row * width + j,
                    range_m: range + wiggle,
                    angle_rad: theta,
                    time_ns: (t * 1e9).round() as i64,
                });
            }
            scan_t += 0.025;
        }
        if let Some(done) = raw {
            sweeps.push(sweep_beams(&track, &done, 0.0, RangeNoise::default()));
        }
        Recording { track, sweeps }
    }

    fn options() -> ScannerOptions {
        ScannerOptions {
            floor_level: true,
            ..ScannerOptions::default()
        }
    }

    #[test]
    fn recovers_synthetic_mechanics_from_two_speeds() {
        let (m, h) = truth();
        let data = [
            synthetic(&room(), 300.0, &m, h, 0.005, 8.0),
            synthetic(&room(), 600.0, &m, h, 0.005, 6.0),
        ];
        let fit = fit_recordings(&data, &ScannerMechanics::nominal(), &options(), "synthetic")
            .expect("fits");
        let e = fit.mechanics;
        eprintln!(
            "{e:?} deadband {} sd {:?} warnings {:?}",
            e.servo_deadband_us, fit.std_dev, fit.warnings
        );
        assert!((e.dx_m - m.dx_m).abs() < 1e-3, "{e:?}");
        assert!((e.dz_m - m.dz_m).abs() < 1e-3, "{e:?}");
        assert!((e.servo_gain_rad_per_us / m.servo_gain_rad_per_us - 1.0).abs() < 1e-3);
        assert!((e.servo_zero_rad - m.servo_zero_rad).abs() < 0.05_f64.to_radians());
        assert!((e.servo_lag_s - m.servo_lag_s).abs() < 2e-3, "{e:?}");
        assert!(
            (e.servo_deadband_us - h).abs() < 0.5,
            "{}",
            e.servo_deadband_us
        );
        // The synthetic room pins every parameter down: nothing inseparable or unobservable
        // (a weak-constraint note on the lever arm is fair with 5 mm noise).
        assert!(
            fit.warnings.iter().all(|w| w.kind == WarningKind::Weak),
            "{:?}",
            fit.warnings
        );
        // Polled at 100 Hz, the lag carries the polls' phase: σ ≥ 10 ms/√12, and said so.
        assert!(fit.std_dev["servo_lag_s"] >= 0.010 / 12_f64.sqrt());
        assert!(
            fit.warnings
                .iter()
                .any(|w| w.parameter == MechanicsParameter::ServoLag
                    && w.message.contains("poll_hz = 1000")),
            "{:?}",
            fit.warnings
        );
    }
}
