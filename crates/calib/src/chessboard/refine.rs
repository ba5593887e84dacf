//! Sub-pixel corners: Förstner's estimate, as OpenCV's `cornerSubPix`, in a window scaled
//! to the local square size and capped by the image's pixel noise.
//!
//! A corner's sub-pixel error has two sources: pixel noise, which a larger window averages
//! down, and whatever in the window departs from two straight edges crossing (lens
//! curvature, uneven focus and light, JPEG's 8 × 8 blocks), which a larger window takes in
//! more of and which differs from photo to photo. So the window grows with the noise there
//! is to average: a clean image keeps OpenCV's default 11 × 11 (half 5), and every
//! [`NOISE_PER_HALF_PX`] of noise measured in the board's squares adds a pixel to the half
//! window, up to 19 × 19.

use super::BoardSize;
use super::float_image::{FloatImage, Gradients};

/// Förstner window half-size as a fraction of the distance to the nearest grid neighbour.
const REFINE_WINDOW_FRACTION: f64 = 0.4;
const REFINE_MIN_HALF_PX: i64 = 3;
/// The largest half window on a noise-free image: OpenCV's `cornerSubPix` default.
const CLEAN_MAX_HALF_PX: i64 = 5;
/// The largest half window however noisy the image.
const REFINE_MAX_HALF_PX: i64 = 9;
/// Pixel noise (σ, grey levels) that lets the half window grow by one pixel.
const NOISE_PER_HALF_PX: f64 = 0.4;
/// Smoothing of the image before its gradients are taken, px.
const GRADIENT_SIGMA_PX: f32 = 0.7;
/// A corner refined further than this from its saddle point, px, had its window reach past
/// its four squares (the thin outer row of a foreshortened board, the board's frame, a
/// shadow): it is refined again in the smallest window. The saddle point is good to about
/// half a pixel.
const MAX_REFINE_SHIFT_PX: f64 = 1.0;

/// The largest half window for an image of `noise_sigma` grey levels of pixel noise.
fn max_half(noise_sigma: f64) -> i64 {
    let grown = (noise_sigma / NOISE_PER_HALF_PX).round();
    if grown.is_finite() {
        (CLEAN_MAX_HALF_PX + grown as i64).clamp(CLEAN_MAX_HALF_PX, REFINE_MAX_HALF_PX)
    } else {
        CLEAN_MAX_HALF_PX
    }
}

/// Förstner refinement of every corner (see the module docs) in `raw`, whose pixel noise
/// σ is `noise_sigma` grey levels.
pub(super) fn refine(
    raw: &FloatImage,
    corners: &[[f64; 2]],
    board: BoardSize,
    noise_sigma: f64,
) -> Vec<[f64; 2]> {
    let gradients = &board_gradients(raw, corners);
    let cols = board.cols as usize;
    let max_half = max_half(noise_sigma);
    corners
        .iter()
        .enumerate()
        .map(|(k, &p)| {
            let (r, c) = (k / cols, k % cols);
            let mut nearest = f64::MAX;
            for (dr, dc) in [(0i64, 1i64), (0, -1), (1, 0), (-1, 0)] {
                let (rr, cc) = (r as i64 + dr, c as i64 + dc);
                if rr >= 0 && cc >= 0 && (cc as usize) < cols && (rr as u32) < board.rows {
                    let q = corners[rr as usize * cols + cc as usize];
                    nearest = nearest.min((q[0] - p[0]).hypot(q[1] - p[1]));
                }
            }
            let half = ((REFINE_WINDOW_FRACTION * nearest).round() as i64)
                .clamp(REFINE_MIN_HALF_PX, max_half);
            let refined = forstner(gradients, p, half);
            if (refined[0] - p[0]).hypot(refined[1] - p[1]) > MAX_REFINE_SHIFT_PX {
                forstner(gradients, p, REFINE_MIN_HALF_PX)
            } else {
                refined
            }
        })
        .collect()
}

/// The gradients of the smoothed image around the board only (the rest of the image is
/// never looked at): its corners' bounding box widened by every pixel a window can reach —
/// a corner moves at most a half window before it is given up, its window reaches another
/// half window on, and the smoothing and the gradients' border a few pixels more — so the
/// gradients there are those of the whole image's.
fn board_gradients(raw: &FloatImage, corners: &[[f64; 2]]) -> Gradients {
    let reach = (2 * REFINE_MAX_HALF_PX + 2) as f64 + (3.0 * GRADIENT_SIGMA_PX).ceil() as f64;
    let (mut lo, mut hi) = ([f64::MAX; 2], [f64::MIN; 2]);
    for p in corners {
        for axis in 0..2 {
            lo[axis] = lo[axis].min(p[axis]);
            hi[axis] = hi[axis].max(p[axis]);
        }
    }
    let start = |v: f64| (v - reach).floor().max(0.0) as usize;
    let end = |v: f64| (v + reach).ceil().max(0.0) as usize + 1;
    let (x0, y0) = (start(lo[0]), start(lo[1]));
    raw.crop(x0, y0, end(hi[0]), end(hi[1]))
        .gaussian(GRADIENT_SIGMA_PX)
        .gradients([x0.min(raw.width - 1), y0.min(raw.height - 1)])
}

/// Iterates q ← (Σ w·g·gᵀ)⁻¹ Σ w·g·gᵀ·x over the pixels x of a (2·half+1)² window around q,
/// w Gaussian in the distance to q; stops when q moves < 0.001 px, keeps the start if the
/// normal matrix is singular or q wanders off more than `half`.
fn forstner(gradients: &Gradients, start: [f64; 2], half: i64) -> [f64; 2] {
    let (w, h) = (gradients.width as i64, gradients.height as i64);
    let [x0, y0] = gradients.origin.map(|o| o as i64);
    let sigma = half as f64 / 1.5;
    let mut q = start;
    for _ in 0..20 {
        let (cx, cy) = (q[0].round() as i64, q[1].round() as i64);
        if cx - half < x0 + 1
            || cy - half < y0 + 1
            || cx + half >= x0 + w - 1
            || cy + half >= y0 + h - 1
        {
            return q;
        }
        let (mut a, mut b, mut c, mut bx, mut by) = (0.0, 0.0, 0.0, 0.0, 0.0);
        for y in cy - half..=cy + half {
            for x in cx - half..=cx + half {
                let [gx, gy] = gradients.g[((y - y0) * w + x - x0) as usize];
                let (gx, gy) = (f64::from(gx), f64::from(gy));
                let (dx, dy) = (x as f64 - q[0], y as f64 - q[1]);
                let wt = (-(dx * dx + dy * dy) / (2.0 * sigma * sigma)).exp();
                let (gxx, gxy, gyy) = (wt * gx * gx, wt * gx * gy, wt * gy * gy);
                a += gxx;
                b += gxy;
                c += gyy;
                bx += gxx * x as f64 + gxy * y as f64;
                by += gxy * x as f64 + gyy * y as f64;
            }
        }
        let det = a * c - b * b;
        if det.is_nan() || det.abs() <= 1e-12 * (a * c).abs().max(1e-30) {
            return q;
        }
        let next = [(c * bx - b * by) / det, (a * by - b * bx) / det];
        let moved = (next[0] - q[0]).hypot(next[1] - q[1]);
        if (next[0] - start[0]).hypot(next[1] - start[1]) > half as f64 {
            return start;
        }
        q = next;
        if moved < 1e-3 {
            break;
        }
    }
    q
}
