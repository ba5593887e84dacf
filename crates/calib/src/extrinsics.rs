//! What every correspondence-based extrinsic estimator shares: its error type and the
//! quality report (per-point reprojection errors, their statistics and the leave-one-out
//! cross-validation that tells an honest fit from an over-fitted one).
//!
//! The estimators themselves are [`super::paper_fit`] (the paper's eq. 4–5),
//! [`super::pnp`] (T_cam←rig with known intrinsics) and [`super::dlt`] (a full projection
//! when the intrinsics are unknown).

use scanrig_core::rig::Residuals;

use super::{SolveError, residual_stats};

/// Why an extrinsic fit failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ExtrinsicsError {
    #[error("{model} needs at least {needed} correspondences, got {got}")]
    TooFewPoints {
        model: &'static str,
        needed: usize,
        got: usize,
    },
    #[error("degenerate correspondences for {model}: {reason}")]
    Degenerate { model: &'static str, reason: String },
    #[error(
        "{model}: no pose explains enough correspondences (best: {best} of {total} within \
         {threshold_px} px); check the pairs' order and units (metres, raw-image pixels)"
    )]
    NoConsensus {
        model: &'static str,
        best: usize,
        total: usize,
        threshold_px: f64,
    },
    #[error("{model}: point {index} (0-based) cannot be projected: it is behind the camera")]
    BehindCamera { model: &'static str, index: usize },
    #[error("{model}: {source}")]
    Solve {
        model: &'static str,
        source: SolveError,
    },
}

/// How well a fitted model reprojects its correspondences.
#[derive(Debug, Clone, PartialEq)]
pub struct FitQuality {
    /// Euclidean reprojection error of every correspondence used, px (input order).
    pub errors_px: Vec<f64>,
    /// Mean / RMS / max of `errors_px`.
    pub residuals: Residuals,
    /// Error of each point when the model is fitted without it, px: the error to expect on
    /// a point the fit has not seen. Far above `errors_px`, it says the model over-fits.
    pub loo_errors_px: Vec<f64>,
    /// Mean / RMS / max of `loo_errors_px`.
    pub loo: Residuals,
}

impl FitQuality {
    pub(crate) fn new(errors_px: Vec<f64>, loo_errors_px: Vec<f64>) -> Self {
        FitQuality {
            residuals: residual_stats(&errors_px, "px"),
            loo: residual_stats(&loo_errors_px, "px"),
            errors_px,
            loo_errors_px,
        }
    }
}

/// Leave-one-out: for each point `i`, `predict(i)` refits without it and returns its error.
pub(crate) fn leave_one_out(
    count: usize,
    predict: impl Fn(usize) -> Option<f64> + Sync,
) -> Vec<f64> {
    use rayon::prelude::*;
    (0..count)
        .into_par_iter()
        .map(|i| predict(i).unwrap_or(f64::INFINITY))
        .collect()
}

/// The singular values of the centred point set, largest first: (s1, s2, s3) tell a
/// spread-out set (all large) from a planar one (s3 ≈ 0) or a line (s2 ≈ s3 ≈ 0).
pub(crate) fn spread(points: &[[f64; 3]]) -> [f64; 3] {
    let n = points.len().max(1) as f64;
    let mut c = [0.0; 3];
    for p in points {
        for k in 0..3 {
            c[k] += p[k] / n;
        }
    }
    let m = nalgebra::DMatrix::from_fn(points.len(), 3, |r, k| points[r][k] - c[k]);
    let mut s: Vec<f64> = m.singular_values().iter().copied().collect();
    s.sort_by(|a, b| b.total_cmp(a));
    s.resize(3, 0.0);
    [s[0], s[1], s[2]]
}

/// How flat a point set may be (s3 / s1) before it counts as a plane, and how thin
/// (s2 / s1) before it counts as a line. Box corners over a room are far above both.
pub(crate) const PLANAR_RATIO: f64 = 1e-3;
pub(crate) const COLLINEAR_RATIO: f64 = 1e-3;

/// Rodrigues: the rotation matrix of rotation vector `w` (radians).
pub(crate) fn rotation_from_vector(w: [f64; 3]) -> nalgebra::Matrix3<f64> {
    nalgebra::Rotation3::new(nalgebra::Vector3::from(w)).into_inner()
}
