//! Whether a found board is sharp enough for sub-pixel corners: the spread of its edges,
//! measured across the middle of every grid line between two neighbouring corners.
//!
//! A step edge of contrast C blurred by a Gaussian of σ has a steepest slope of
//! C / (σ √(2π)), so σ = C / (√(2π) · steepest slope). Blur spread over a large part of the
//! squares mixes the squares around a corner with their neighbours unevenly (a
//! foreshortened board's squares differ in size), so the corners move: on OpenCV's sample
//! photos (squares of 33–45 px, edges of σ 1.2–1.6 px sharp) a Gaussian blur moved them by
//! 0.1 px RMS with the edges spread over 0.07–0.095 of the squares, and by 0.25–0.5 px at
//! 0.09–0.12; motion blur also makes a corner's place depend on how the motion went.

use super::Rejection;
use super::float_image::FloatImage;
use scanrig_core::numerics::stats::median;

/// Largest accepted edge spread σ, as a fraction of the square's side: more than twice
/// that of any sharp view of the tests (the virtual camera's small squares reach 0.044).
pub(super) const MAX_EDGE_SIGMA_FRACTION: f64 = 0.1;
/// Half-length of the profile across an edge, as a fraction of the square's side.
const PROFILE_HALF_FRACTION: f64 = 0.35;
/// Profile sample spacing, px.
const PROFILE_STEP_PX: f64 = 0.5;

/// `Err(TooBlurred)` when the median edge spread exceeds [`MAX_EDGE_SIGMA_FRACTION`] of
/// the median square side, over the grid lines between the neighbouring corners `pairs`.
pub(super) fn check(
    raw: &FloatImage,
    pairs: impl IntoIterator<Item = [[f64; 2]; 2]>,
) -> Result<(), Rejection> {
    let mut sigmas = Vec::new();
    let mut sides = Vec::new();
    for [a, b] in pairs {
        sides.push((b[0] - a[0]).hypot(b[1] - a[1]));
        sigmas.extend(edge_sigma(raw, a, b));
    }
    let (Some(sigma), Some(side)) = (median(&mut sigmas), median(&mut sides)) else {
        return Ok(());
    };
    if sigma > MAX_EDGE_SIGMA_FRACTION * side {
        return Err(Rejection::TooBlurred {
            edge_sigma_px: sigma,
            square_px: side,
        });
    }
    Ok(())
}

/// The edge spread σ across the middle of the grid line from corner `a` to corner `b`;
/// `None` where the profile leaves the image or shows no edge.
fn edge_sigma(raw: &FloatImage, a: [f64; 2], b: [f64; 2]) -> Option<f64> {
    let side = (b[0] - a[0]).hypot(b[1] - a[1]);
    if side < 4.0 {
        return None;
    }
    let normal = [-(b[1] - a[1]) / side, (b[0] - a[0]) / side];
    let mid = [0.5 * (a[0] + b[0]), 0.5 * (a[1] + b[1])];
    let half = PROFILE_HALF_FRACTION * side;
    let n = (2.0 * half / PROFILE_STEP_PX).floor() as usize + 1;
    let profile: Vec<f64> = (0..n)
        .map(|i| {
            let s = -half + i as f64 * PROFILE_STEP_PX;
            raw.sample_at([mid[0] + s * normal[0], mid[1] + s * normal[1]])
                .map(f64::from)
        })
        .collect::<Option<_>>()?;
    let ends = 3.min(n / 4).max(1);
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    let contrast = (mean(&profile[n - ends..]) - mean(&profile[..ends])).abs();
    let steepest = profile
        .windows(3)
        .map(|w| (w[2] - w[0]).abs() / (2.0 * PROFILE_STEP_PX))
        .fold(0.0, f64::max);
    (contrast > 10.0 && steepest > 0.0)
        .then(|| contrast / ((2.0 * std::f64::consts::PI).sqrt() * steepest))
}
