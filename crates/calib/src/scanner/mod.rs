//! Scanner mechanics — the lever arm (dx, dz) and the servo model (gain, zero, lag) — from
//! the planarity of the surfaces the sweeps see.
//!
//! Wrong mechanics bend and tear flat surfaces: a wrong gain curves the floor, a wrong lever
//! arm shifts the scan plane differently at every tilt, a wrong lag tilts the sweeps going up
//! one way and those going down the other, so the same wall seen twice no longer coincides.
//! [`calibrate_scanner`] therefore
//!
//! 1. takes each recording as read once by its caller ([`RawRecording::read`]): every beam
//!    before the servo model ([`RawBeam`](scanrig_sweep::RawBeam): range, beam angle, time)
//!    and the polled servo pulses;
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
//! (`scanrig_sim::scene::Scene::room_corner` on the virtual rig) the fit holds dx and dz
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
//!   it is larger than the covariance's
//!   ([`Problem::clusters`](crate::solve::Problem::clusters); the lag's σ was half its error
//!   over seeds without it);
//! * the servo terms are fitted before the lever arm, and each fit is kept within a box
//!   around its start (lever arm ±5 cm, gain ±25 %, zero ±15°): far from the start planarity
//!   has trivial minima (a zero gain flattens every sweep into one plane).
//!
//! Whatever else the data cannot constrain is named: a parameter the solver finds
//! degenerate ([`SolveError::Degenerate`]) is held at its start value with a warning, and one
//! whose standard deviation exceeds [`ScannerOptions::weak`] is flagged.

mod beams;
mod options;
mod parameter;
mod problem;
mod report;
mod rounds;
mod segmentation;
#[cfg(test)]
mod tests;

use scanrig_core::rig::ScannerMechanics;
use scanrig_sweep::RawRecording;

use super::solve::SolveError;
use beams::Recording;
use rounds::fit_recordings;

pub use options::{ScannerOptions, WeakLimits};
pub use parameter::MechanicsParameter;
pub use report::{FittedPlane, ObservabilityWarning, PlaneReference, ScannerFit, WarningKind};

/// The method name in `[estimation.scanner]`.
pub const METHOD: &str = "plane-lm";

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
