//! The pixel noise of a found board, measured where the image should be flat: the middle of
//! each of its squares, as the grey image's departure from its smoothed self.

use super::BoardSize;
use super::float_image::FloatImage;
use scanrig_core::numerics::stats::median;

/// Half-side of the patch sampled in each square, as a fraction of the square's side: well
/// inside it, clear of the blurred edges.
const PATCH_HALF_FRACTION: f64 = 0.15;
/// The median of a χ² variable of one degree of freedom: a squared Gaussian sample's median
/// is this fraction of its variance.
const CHI2_1_MEDIAN: f64 = 0.4549;

/// The white pixel noise σ of the board's image, grey levels: the median over its squares of
/// the robust (median-based) σ of `raw − smooth` in the square's middle, divided by that
/// residual's share of white noise (`smooth` is `raw` blurred by `smooth_sigma_px`).
/// `corners` row by row as [`super::detect_board`] returns them; `None` when no square has
/// a patch inside the image.
pub(super) fn board_noise(
    raw: &FloatImage,
    smooth: &FloatImage,
    smooth_sigma_px: f64,
    corners: &[[f64; 2]],
    board: BoardSize,
) -> Option<f64> {
    let (cols, rows) = (board.cols as usize, board.rows as usize);
    let mut per_square = Vec::with_capacity((cols - 1) * (rows - 1));
    let mut squares = Vec::new();
    for j in 0..rows - 1 {
        for i in 0..cols - 1 {
            let at = |di: usize, dj: usize| corners[(j + dj) * cols + i + di];
            let (a, b, c, d) = (at(0, 0), at(1, 0), at(0, 1), at(1, 1));
            let centre = [
                0.25 * (a[0] + b[0] + c[0] + d[0]),
                0.25 * (a[1] + b[1] + c[1] + d[1]),
            ];
            let side = (b[0] - a[0])
                .hypot(b[1] - a[1])
                .min((c[0] - a[0]).hypot(c[1] - a[1]));
            let half = ((PATCH_HALF_FRACTION * side) as i64).max(1);
            let (x0, y0) = (centre[0].round() as i64, centre[1].round() as i64);
            if x0 - half < 0
                || y0 - half < 0
                || x0 + half >= raw.width as i64
                || y0 + half >= raw.height as i64
            {
                continue;
            }
            squares.clear();
            for y in y0 - half..=y0 + half {
                for x in x0 - half..=x0 + half {
                    let (x, y) = (x as usize, y as usize);
                    let r = f64::from(raw.at(x, y) - smooth.at(x, y));
                    squares.push(r * r);
                }
            }
            per_square.extend(median(&mut squares).map(|m| m / CHI2_1_MEDIAN));
        }
    }
    // White noise of σ through `raw − G∗raw`: variance σ²·(1 − 2·G(0) + ΣG²), with the 2D
    // Gaussian's G(0) = 1/(2πs²) and ΣG² = 1/(4πs²).
    let s2 = smooth_sigma_px * smooth_sigma_px;
    let share = 1.0 - 1.0 / (std::f64::consts::PI * s2) + 1.0 / (4.0 * std::f64::consts::PI * s2);
    median(&mut per_square).map(|variance| (variance / share).sqrt())
}
