//! Corners that disagree with their neighbours: a refined corner is checked against where its
//! row and its column put it.
//!
//! Along a grid line the corners are equally spaced on the board, so in the image they lie
//! on a smooth curve (perspective and lens distortion bend it slowly): a cubic through the
//! two neighbours on each side predicts a corner to a small fraction of a pixel (next to a
//! line's end, through the end and the three beyond; the end corners are checked along
//! their other line, and the board's four outer corners not at all). A corner that sub-pixel
//! refinement pulled off its saddle (a blurred board's window reaching into the next
//! square's edge, a reflection) misses both its row's and its column's prediction; its
//! neighbours miss at most the one line they share with it. So a corner is *stray* when the
//! nearer of its two predictions is more than [`MAX_STRAY_PX`] away.

use super::{BoardSize, Rejection};

/// How far a corner may lie from the nearer of its row's and its column's prediction, px:
/// a corner's sub-pixel noise (≤ 0.1 px sharp, ≤ 0.3 px blurred by 3 px) carried by the
/// stencils (1–1.8 times) stays well within it on OpenCV's sample photos blurred by up to
/// 3 px, where a corner refined off its saddle lands 1–3 px away.
pub(super) const MAX_STRAY_PX: f64 = 1.0;

/// A corner off its neighbours' lines.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Stray {
    /// Index in the board's row-by-row order.
    pub index: usize,
    /// Distance to the nearer of its row's and its column's prediction, px.
    pub off_px: f64,
}

/// `corners`, or the rejection naming the corner farthest off its row and column.
pub(super) fn check(corners: Vec<[f64; 2]>, board: BoardSize) -> Result<Vec<[f64; 2]>, Rejection> {
    match worst_stray(&corners, board) {
        None => Ok(corners),
        Some(stray) => Err(Rejection::StrayCorner {
            index: stray.index,
            off_px: stray.off_px,
        }),
    }
}

/// The corner of `corners` (row by row, `board.cols` per row) farthest off its neighbours'
/// lines, if any is more than [`MAX_STRAY_PX`] off.
pub(super) fn worst_stray(corners: &[[f64; 2]], board: BoardSize) -> Option<Stray> {
    let (cols, rows) = (board.cols as usize, board.rows as usize);
    if corners.len() != cols * rows || cols < 5 || rows < 5 {
        return None;
    }
    let at = |r: usize, c: usize| corners[r * cols + c];
    (0..corners.len())
        .filter_map(|index| {
            let (r, c) = (index / cols, index % cols);
            let p = corners[index];
            let off = |q: [f64; 2]| (q[0] - p[0]).hypot(q[1] - p[1]);
            let along_row = interpolate(c, cols, |k| at(r, k));
            let along_column = interpolate(r, rows, |k| at(k, c));
            let off_px = match (along_row, along_column) {
                (Some(a), Some(b)) => off(a).min(off(b)),
                (Some(a), None) | (None, Some(a)) => off(a),
                (None, None) => return None,
            };
            Some(Stray { index, off_px })
        })
        .filter(|s| s.off_px > MAX_STRAY_PX)
        .max_by(|a, b| a.off_px.total_cmp(&b.off_px))
}

/// Where the other points of a line of `n` (`point(k)`) put its point `i`: a cubic through
/// two on each side, or next to an end through the one beyond it and the three on the other
/// side (Lagrange weights ¼, 1½, −1, ¼: a corner's noise grows 1.8 times, against 8 times
/// for a cubic extrapolated to the end itself); None at the line's ends.
fn interpolate(i: usize, n: usize, point: impl Fn(usize) -> [f64; 2]) -> Option<[f64; 2]> {
    /// (offset from `i`, weight): two on each side.
    const CENTRED: [(isize, f64); 4] = [
        (-2, -1.0 / 6.0),
        (-1, 4.0 / 6.0),
        (1, 4.0 / 6.0),
        (2, -1.0 / 6.0),
    ];
    /// (offset from `i` away from the near end, weight): the end and the three beyond `i`.
    const NEXT_TO_END: [(isize, f64); 4] = [(-1, 0.25), (1, 1.5), (2, -1.0), (3, 0.25)];
    let (stencil, away) = if i >= 2 && i + 2 < n {
        (CENTRED, 1)
    } else if n >= 5 && i == 1 {
        (NEXT_TO_END, 1)
    } else if n >= 5 && i + 2 == n {
        (NEXT_TO_END, -1)
    } else {
        return None;
    };
    Some([0, 1].map(|axis| {
        stencil
            .iter()
            .map(|&(offset, w)| w * point(i.wrapping_add_signed(away * offset))[axis])
            .sum()
    }))
}

#[cfg(test)]
mod tests {
    use super::*;

    const BOARD: BoardSize = BoardSize { cols: 9, rows: 6 };

    /// A 9 × 6 grid seen in perspective with barrel distortion, the image's corners pulled in
    /// by 13 % as OpenCV's sample camera's (k1 = −0.28).
    fn curved_grid() -> Vec<[f64; 2]> {
        let mut corners = Vec::new();
        for r in 0..6 {
            for c in 0..9 {
                let (x, y) = (f64::from(c) - 4.0, f64::from(r) - 2.5);
                let w = 1.0 + 0.04 * x + 0.03 * y;
                let (u, v) = (0.12 * x / w, 0.12 * y / w);
                let k = 1.0 - 0.25 * (u * u + v * v);
                corners.push([320.0 + 500.0 * u * k, 240.0 + 500.0 * v * k]);
            }
        }
        corners
    }

    #[test]
    fn a_strongly_distorted_grid_has_no_stray_corner() {
        let corners = curved_grid();
        assert_eq!(worst_stray(&corners, BOARD), None);
        let largest = (0..corners.len())
            .map(|i| {
                let (r, c) = (i / 9, i % 9);
                let Some(p) = interpolate(c, 9, |k| corners[r * 9 + k]) else {
                    return 0.0;
                };
                (p[0] - corners[i][0]).hypot(p[1] - corners[i][1])
            })
            .fold(0.0, f64::max);
        assert!(largest < 0.6, "row predictions off by {largest} px");
    }

    #[test]
    fn a_corner_moved_by_two_pixels_is_the_stray_one_wherever_it_is_but_the_outer_four() {
        for index in [1, 4, 9, 13, 22, 31, 44, 52] {
            let mut corners = curved_grid();
            corners[index][0] += 1.6;
            corners[index][1] -= 1.2;
            let stray = worst_stray(&corners, BOARD).expect("stray");
            assert_eq!(stray.index, index);
            assert!((stray.off_px - 2.0).abs() < 0.6, "{stray:?}");
        }
        for outer in [0, 8, 45, 53] {
            let mut corners = curved_grid();
            corners[outer][0] += 2.0;
            assert_eq!(worst_stray(&corners, BOARD), None);
        }
    }
}
