//! Estimating the rig's parameters from data: camera intrinsics, rig→camera extrinsics and
//! scanner mechanics. Every estimator returns `rig` types plus the
//! [`Estimation`](crate::rig::Estimation) table the calibration file stores beside them.
//!
//! * [`solve`]: the nonlinear least-squares engine every method shares — Levenberg–Marquardt
//!   (the `levenberg-marquardt` crate) with robust losses by iterative reweighting, and the
//!   parameter covariance σ²·(JᵀWJ)⁻¹ that becomes the standard deviations in the file.
//! * [`planes`]: plane segmentation of organized sweeps (RANSAC + region growing).
//! * [`scanner`]: scanner mechanics (lever arm, servo gain/zero/lag) from planar surfaces.
//! * [`residual_stats`]: mean / RMS / max of residual magnitudes for the estimation table.

pub mod planes;
pub mod scanner;
pub mod solve;
pub mod stats;

pub use planes::{Plane, PlaneOptions, PlaneSegment, away_from_others, fit_plane, segment_planes};
pub use scanner::{
    MechanicsParameter, ObservabilityWarning, ScannerError, ScannerFit, ScannerOptions,
    WarningKind, calibrate_scanner,
};
pub use solve::{Fit, Loss, Problem, SolveError, SolveOptions, solve};
pub use stats::residual_stats;
