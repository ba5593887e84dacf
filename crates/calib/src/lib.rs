//! Estimating the rig's parameters from data: camera intrinsics, rig→camera extrinsics and
//! scanner mechanics. Every estimator returns `rig` types plus the
//! [`Estimation`](scanrig_core::rig::Estimation) table the calibration file stores beside them.
//!
//! * [`solve`](mod@solve): the nonlinear least-squares engine every method shares —
//!   Levenberg–Marquardt (the `levenberg-marquardt` crate) with robust losses by iterative
//!   reweighting, and the parameter covariance (σ̂²·(JᵀJ)⁻¹, Huber's M-estimator form for
//!   robust losses, a jackknife over clusters of shared error) that becomes the standard
//!   deviations in the file.
//! * [`target`]: T_cam←rig from checkerboard poses seen by both sensors (point-to-plane).
//! * [`detect_board`] ([`chessboard`]): the inner-corner grid of a checkerboard, sub-pixel;
//!   [`detect`] says why an image has none ([`Rejection`]).
//! * [`calibrate_intrinsics`] ([`intrinsics`], with [`zhang`]'s closed form): camera
//!   intrinsics and their standard deviations from checkerboard [`View`]s.
//! * [`select_views`] ([`views`]): which frames of a recording to calibrate from.
//! * [`planes`]: plane segmentation of organized sweeps (RANSAC + region growing).
//! * [`scanner`]: scanner mechanics (lever arm, servo gain/zero/lag) from planar surfaces.
//! * [`residual_stats`]: mean / RMS / max of residual magnitudes for the estimation table.
//!
//! Extrinsics from point correspondences ([`Correspondence`]: rig-frame point ↔ raw-image
//! pixel, read by [`read_pairs`]):
//!
//! * [`fit_paper_model`]: the paper's translation-only eq. 4–5, per axis, as published.
//! * [`solve_pnp`]: T_cam←rig with known intrinsics (DLT/homography start in RANSAC, robust
//!   LM through the full lens model).
//! * [`fit_projection`]: a full 3×4 projection when the intrinsics are unknown (DLT + LM, no
//!   distortion), decomposed into K, R, t.
//! * [`extract_corner`]: a box corner in laser sweeps as the meeting point of fitted planes
//!   near a clicked pixel's sight line, so users never pick 3D points by hand.
//!
//! Each fit reports per-point errors, their leave-one-out counterpart ([`FitQuality`]) and
//! the parameters' standard deviations.

pub mod board_edges;
pub mod box_corners;
pub mod chessboard;
pub mod dlt;
pub mod extrinsics;
pub mod intrinsics;
pub mod pairs;
pub mod paper_fit;
pub mod planes;
pub mod pnp;
pub mod scanner;
pub mod solve;
pub mod stats;
pub mod target;
pub mod time_offset;
pub mod views;
pub mod zhang;

pub use chessboard::{BoardSize, Detection, Rejection, detect, detect_board};
pub use intrinsics::{
    Board, CalibError, IntrinsicsOptions, IntrinsicsResult, IntrinsicsStdDev, View, ViewResult,
    calibrate_intrinsics,
};
pub use planes::{Plane, PlaneOptions, PlaneSegment, away_from_others, fit_plane, segment_planes};
pub use scanner::{
    MechanicsParameter, ObservabilityWarning, ScannerError, ScannerFit, ScannerOptions,
    WarningKind, calibrate_scanner,
};
pub use solve::{BlockLayout, Fit, Loss, Problem, SolveError, SolveOptions, solve};
pub use stats::residual_stats;

pub use box_corners::{
    ClickOutcome, ClickedCorners, CornerError, CornerKind, CornerOptions, CornerSeed,
    EXTRACTED_CORNER_INLIER_PX, ExtractedCorner, FittedFace, MAX_SWEEP_SPREAD_M, Returns,
    SweepReturns, extract_corner, extract_corner_verified, find_clicked_corners,
};
pub use dlt::{ProjectionFit, ProjectionStdDev, fit_projection};
pub use extrinsics::{ExtrinsicsError, FitQuality};
pub use pairs::{Correspondence, PairsError, read_pairs, write_pairs};
pub use paper_fit::{PaperFit, fit_paper_model, rig_to_paper_mm};
pub use pnp::{PnpOptions, PoseFit, solve_pnp};
pub use views::{FrameDetection, SelectOptions, board_sharpness, select_views};
