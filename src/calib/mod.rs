//! Estimating the rig's parameters from data: camera intrinsics, rig→camera extrinsics and
//! scanner mechanics. Every estimator returns `rig` types plus the
//! [`Estimation`](crate::rig::Estimation) table the calibration file stores beside them.
//!
//! * [`solve`]: the nonlinear least-squares engine every method shares — Levenberg–Marquardt
//!   (the `levenberg-marquardt` crate) with robust losses by iterative reweighting, and the
//!   parameter covariance σ²·(JᵀWJ)⁻¹ that becomes the standard deviations in the file.
//! * [`detect_board`] ([`chessboard`]): the inner-corner grid of a checkerboard, sub-pixel.
//! * [`calibrate_intrinsics`] ([`intrinsics`], with [`zhang`]'s closed form): camera
//!   intrinsics and their standard deviations from checkerboard [`View`]s.
//! * [`select_views`] ([`views`]): which frames of a recording to calibrate from.
//! * [`residual_stats`]: mean / RMS / max of residual magnitudes for the estimation table.

pub mod chessboard;
pub mod intrinsics;
pub mod solve;
pub mod stats;
pub mod views;
pub mod zhang;

pub use chessboard::{BoardSize, detect_board};
pub use intrinsics::{
    Board, CalibError, IntrinsicsOptions, IntrinsicsResult, IntrinsicsStdDev, View, ViewResult,
    calibrate_intrinsics,
};
pub use solve::{Fit, Loss, Problem, SolveError, SolveOptions, solve};
pub use stats::residual_stats;
pub use views::{FrameDetection, SelectOptions, board_sharpness, select_views};
