//! Where the laser's scan lines leave the checkerboard: the board's physical sides as the
//! laser sees them, for the target fit's edge residuals.
//!
//! Point-to-plane residuals say where the board's plane is, not where on that plane the
//! board lies: a pose's laser points may slide along it without cost. Its sides say that.
//! A scan line crosses a side between two neighbouring steps: the last return on the
//! board's plane, and the next step, which returns from behind the board (or not at all).
//! The side lies somewhere between the two beams, equally likely anywhere (the board does
//! not know the beam grid): the crossing is taken halfway, on the sight line extrapolated
//! half a step past the last board return, and its error is uniform over one step —
//! σ = step · cos α / √12 along the side's normal, α the angle between the scan line and
//! that normal. A line that crosses a side at a glancing angle (α > 60°) or near a corner
//! tells little and is not used.
//!
//! Where the sides are relative to the printed pattern is not known in advance: the board's
//! white margin, less whatever part of a beam's footprint the board must catch to return its
//! range. [`EdgeCrossing::residual_m`] takes it as one offset for all four sides, which the
//! fit estimates with the pose (the left side tells it one way, the right the other, so it
//! does not trade against the translation).
//!
//! Sight lines start at the rig's origin, the tilt axis, not at the laser's own (a few
//! centimetres off it): through a return on the plane the two lines differ by less than the
//! range noise's effect across a centimetre of plane, ≈ 0.2 mm at 1.5 m.

use super::intrinsics::Board;
use scanrig_core::rig::RigidTransform;

/// Board returns a run needs before its ends count as crossings.
const MIN_RUN: usize = 3;
/// Largest angle between a scan line and the normal of the side it crosses, as its cosine.
const MIN_CROSSING_COS: f64 = 0.5;
/// Smallest σ given to a crossing, m (the step is never that fine at a board's range).
const MIN_SIGMA_M: f64 = 0.0005;
/// How far outside the pattern a return on the plane still counts as the board's, m: the
/// widest margin expected around a printed pattern.
const MAX_MARGIN_M: f64 = 0.10;

/// The printed pattern's rectangle in the board's frame ([`Board::object_points`]'s: origin
/// at the first inner corner, x along a row, y along a column): one square beyond the inner
/// corners on every side.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Outline {
    pub low_m: [f64; 2],
    pub high_m: [f64; 2],
}

impl Outline {
    pub fn of(board: &Board) -> Self {
        let s = board.square_m;
        Outline {
            low_m: [-s, -s],
            high_m: [
                f64::from(board.size.cols) * s,
                f64::from(board.size.rows) * s,
            ],
        }
    }

    /// Whether board-frame (x, y) lies within the rectangle grown by `grow_m` on every side
    /// (shrunk where negative).
    pub fn contains(&self, xy: [f64; 2], grow_m: f64) -> bool {
        (0..2).all(|k| xy[k] >= self.low_m[k] - grow_m && xy[k] <= self.high_m[k] + grow_m)
    }
}

/// One scan line leaving (or entering) the board across one of its sides.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EdgeCrossing {
    /// The sight line half a step past the last board return: a rig-frame direction from
    /// the rig's origin.
    pub direction: [f64; 3],
    /// The board-frame axis the crossed side is normal to (0: a side along y, 1: along x).
    pub axis: usize,
    /// Whether that side is at the high end of the axis.
    pub high: bool,
    /// One standard deviation of where the side lies along its normal, m.
    pub sigma_m: f64,
}

impl EdgeCrossing {
    /// How far the crossing lies outside the side, along its normal (m): the side being the
    /// pattern's edge moved out by `offset_m`, the pose of the board `board_from_rig`. A
    /// sight line that no longer meets the plane in front of the rig gives a large finite
    /// value, as [`super::Problem::residuals`] asks.
    pub fn residual_m(
        &self,
        outline: &Outline,
        board_from_rig: &RigidTransform,
        offset_m: f64,
    ) -> f64 {
        let Some(q) = on_plane(board_from_rig, self.direction) else {
            return 1.0;
        };
        let k = self.axis;
        if self.high {
            q[k] - (outline.high_m[k] + offset_m)
        } else {
            (outline.low_m[k] - offset_m) - q[k]
        }
    }
}

/// Where the sight line along rig-frame `direction` meets the board's plane (z = 0 in the
/// board's frame), as board-frame (x, y); `None` when it runs parallel to the plane or meets
/// it behind the origin.
fn on_plane(board_from_rig: &RigidTransform, direction: [f64; 3]) -> Option<[f64; 2]> {
    let o = board_from_rig.apply([0.0; 3]);
    let far = board_from_rig.apply(direction);
    let d = [far[0] - o[0], far[1] - o[1], far[2] - o[2]];
    let t = -o[2] / d[2];
    (t.is_finite() && t > 0.0).then(|| [o[0] + t * d[0], o[1] + t * d[1]])
}

/// What one step of a scan line is, seen from the board.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Step {
    /// On the board's plane, on (or near) the board.
    Board,
    /// Behind the plane, or no return: what a beam past the board's side sees.
    Beyond,
    /// In front of the plane, or on it far from the board.
    Other,
}

fn classify(
    p: [f64; 3],
    board_from_rig: &RigidTransform,
    origin_z: f64,
    outline: &Outline,
    tolerance_m: f64,
) -> Step {
    if !p.iter().all(|c| c.is_finite()) {
        return Step::Beyond;
    }
    let q = board_from_rig.apply(p);
    if q[2].abs() <= tolerance_m {
        if outline.contains([q[0], q[1]], MAX_MARGIN_M) {
            Step::Board
        } else {
            Step::Other
        }
    } else if (q[2] > 0.0) != (origin_z > 0.0) {
        Step::Beyond
    } else {
        Step::Other
    }
}

fn unit(p: [f64; 3]) -> [f64; 3] {
    let n = (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt();
    p.map(|c| c / n)
}

/// The crossings of the board's sides in `scans` (rig-frame returns, one line per scan in
/// step order, NaN where a step has no return), for the board at `board_from_rig`: returns
/// within `tolerance_m` of the plane are the board's, and a crossing counts when it lies
/// within `tolerance_m` of the side where `offset_m` puts it.
pub fn edge_crossings(
    outline: &Outline,
    scans: &[Vec<[f64; 3]>],
    board_from_rig: &RigidTransform,
    tolerance_m: f64,
    offset_m: f64,
) -> Vec<EdgeCrossing> {
    let origin_z = board_from_rig.apply([0.0; 3])[2];
    let mut crossings = Vec::new();
    for line in scans {
        let steps: Vec<Step> = line
            .iter()
            .map(|&p| classify(p, board_from_rig, origin_z, outline, tolerance_m))
            .collect();
        let mut start = 0;
        while start < steps.len() {
            if steps[start] != Step::Board {
                start += 1;
                continue;
            }
            let end = steps[start..]
                .iter()
                .position(|&s| s != Step::Board)
                .map_or(steps.len(), |n| start + n);
            if end - start >= MIN_RUN {
                // (last board return, the one inside it, the step beyond) at either end.
                let ends = [
                    start.checked_sub(1).map(|out| (start, start + 1, out)),
                    (end < steps.len()).then_some((end - 1, end - 2, end)),
                ];
                for (last, inner, out) in ends.into_iter().flatten() {
                    if steps[out] != Step::Beyond {
                        continue;
                    }
                    let crossing = crossing(outline, board_from_rig, line[last], line[inner]);
                    if let Some(c) = crossing
                        && c.residual_m(outline, board_from_rig, offset_m).abs() <= tolerance_m
                    {
                        crossings.push(c);
                    }
                }
            }
            start = end;
        }
    }
    crossings
}

/// The crossing half a step past `last` (a board return) away from `inner` (its neighbour
/// on the board), if it crosses a side squarely enough and away from the corners.
fn crossing(
    outline: &Outline,
    board_from_rig: &RigidTransform,
    last: [f64; 3],
    inner: [f64; 3],
) -> Option<EdgeCrossing> {
    let (d_last, d_inner) = (unit(last), unit(inner));
    let direction = std::array::from_fn(|k| 1.5 * d_last[k] - 0.5 * d_inner[k]);
    let q_edge = on_plane(board_from_rig, direction)?;
    let q_last = on_plane(board_from_rig, d_last)?;
    let half_step = [q_edge[0] - q_last[0], q_edge[1] - q_last[1]];
    let length = half_step[0].hypot(half_step[1]);
    let axis = usize::from(half_step[1].abs() > half_step[0].abs());
    let cos = half_step[axis].abs() / length;
    let other = 1 - axis;
    let along_side = (outline.low_m[other]..=outline.high_m[other]).contains(&q_edge[other]);
    (length > 0.0 && cos >= MIN_CROSSING_COS && along_side).then(|| EdgeCrossing {
        direction,
        axis,
        high: half_step[axis] > 0.0,
        sigma_m: (2.0 * length * cos / 12f64.sqrt()).max(MIN_SIGMA_M),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::BoardSize;

    const BOARD: Board = Board {
        size: BoardSize { cols: 8, rows: 6 },
        square_m: 0.05,
    };

    /// A board facing the rig 1.5 m ahead (board x to the rig's −y, board y down), its
    /// sides 0.03 m outside the pattern; one scan line across it at height `z_m`, beams
    /// every `step_rad` from the rig's origin; a wall 1 m behind the board.
    fn scene(z_m: f64, step_rad: f64) -> (RigidTransform, Vec<[f64; 3]>) {
        // Board (x, y, 0) is rig (1.5, 0.2 − x, 0.15 − y); the board's z points away.
        let rig_from_board = RigidTransform::from_rotation_matrix(
            &[[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]],
            [1.5, 0.2, 0.15],
        );
        let board_from_rig = rig_from_board.inverse();
        let outline = Outline::of(&BOARD);
        let line = (-150..150)
            .map(|i| {
                let a = f64::from(i) * step_rad;
                let d = unit([1.0, a.tan(), z_m / 1.5]);
                let hit = on_plane(&board_from_rig, d).expect("ahead");
                let range = if outline.contains(hit, 0.03) {
                    let o = board_from_rig.apply([0.0; 3]);
                    -o[2] / (board_from_rig.apply(d)[2] - o[2])
                } else {
                    // The wall at rig x = 2.5.
                    2.5 / d[0]
                };
                d.map(|c| c * range)
            })
            .collect();
        (board_from_rig, line)
    }

    #[test]
    fn a_scan_line_crosses_both_sides_where_the_margin_puts_them() {
        let outline = Outline::of(&BOARD);
        let step = 0.352_f64.to_radians();
        for z in [0.0, 0.05, -0.1] {
            let (pose, line) = scene(z, step);
            let found = edge_crossings(&outline, &[line], &pose, 0.02, 0.03);
            assert_eq!(found.len(), 2, "{found:?}");
            for c in &found {
                assert_eq!(c.axis, 0);
                // Uniform error over one step (≈ 9.2 mm at 1.5 m): within half a step.
                let r = c.residual_m(&outline, &pose, 0.03);
                assert!(r.abs() <= 0.0047, "{r}");
                assert!((c.sigma_m - 0.00266).abs() < 0.0002, "{}", c.sigma_m);
            }
            assert!(found.iter().any(|c| c.high) && found.iter().any(|c| !c.high));
        }
    }

    #[test]
    fn a_gap_inside_the_board_or_something_in_front_is_no_side() {
        let outline = Outline::of(&BOARD);
        let step = 0.352_f64.to_radians();
        let (pose, mut line) = scene(0.0, step);
        // A dropout in the middle of the board: its neighbours are far from any side.
        line[150] = [f64::NAN; 3];
        // Something in front of the board's last returns on its left (rig +y) ends the run
        // there: no crossing, though one half a step on would lie within the tolerance.
        for p in &mut line[178..182] {
            *p = p.map(|c| c * 0.5);
        }
        let found = edge_crossings(&outline, &[line], &pose, 0.02, 0.03);
        assert_eq!(found.len(), 1, "{found:?}");
    }
}
