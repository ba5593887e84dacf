//! Estimating the rig's parameters from data: camera intrinsics, rig→camera extrinsics and
//! scanner mechanics. Every estimator returns `rig` types plus the
//! [`Estimation`](crate::rig::Estimation) table the calibration file stores beside them.
//!
//! * [`solve`]: the nonlinear least-squares engine every method shares — Levenberg–Marquardt
//!   (the `levenberg-marquardt` crate) with robust losses by iterative reweighting, and the
//!   parameter covariance σ²·(JᵀWJ)⁻¹ that becomes the standard deviations in the file.
//! * [`residual_stats`]: mean / RMS / max of residual magnitudes for the estimation table.

pub mod chessboard;
pub mod solve;
pub mod stats;

pub use chessboard::{BoardSize, detect_board};
pub use solve::{Fit, Loss, Problem, SolveError, SolveOptions, solve};
pub use stats::residual_stats;
