//! Whether a found board is sharp enough for sub-pixel corners: the spread of its edges,
//! measured across the middle of every grid line between two neighbouring corners.
//!
//! A step edge of contrast C blurred by a Gaussian of σ has a steepest slope of
//! C / (σ √(2π)), so σ = C / (√(2π) · steepest slope). Blur spread over a large part of the
//! squares leaves the four squares around a corner mixed, and a corner's position then
//! depends on how the blur (motion in particular) was distributed in time.

use super::BoardSize;
use super::Rejection;
use super::float_image::FloatImage;
use scanrig_core::numerics::stats::median;

/// Largest accepted edge spread σ, as a fraction of the square's side.
pub(super) const MAX_EDGE_SIGMA_FRACTION: f64 = 0.2;
/// Half-length of the profile across an edge, as a fraction of the square's side.
const PROFILE_HALF_FRACTION: f64 = 0.35;
/// Profile sample spacing, px.
const PROFILE_STEP_PX: f64 = 0.5;

/// `Err(TooBlurred)` when the median edge spread exceeds [`MAX_EDGE_SIGMA_FRACTION`] of
/// the median square side; `corners` row by row as [`super::detect_board`] returns them.
pub(super) fn check(
    raw: &FloatImage,
    corners: &[[f64; 2]],
    board: BoardSize,
) -> Result<(), Rejection> {
    let cols = board.cols as usize;
    let mut sigmas = Vec::new();
    let mut sides = Vec::new();
    for (k, &a) in corners.iter().enumerate() {
        let (row, col) = (k / cols, k % cols);
        let right = (col + 1 < cols).then(|| corners[k + 1]);
        let below = corners
            .get(k + cols)
            .filter(|_| row + 1 < board.rows as usize)
            .copied();
        for b in right.into_iter().chain(below) {
            let side = (b[0] - a[0]).hypot(b[1] - a[1]);
            sides.push(side);
            if let Some(sigma) = edge_sigma(raw, a, b) {
                sigmas.push(sigma);
            }
        }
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
