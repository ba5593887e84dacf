//! Extrinsics from a checkerboard seen by both sensors: for each still pose, the camera
//! gives the board's plane (its pose from the detected corners), the sweep gives laser points
//! on the board; T_cam←rig is the transform that puts every board point on its plane.
//!
//! The board points are found automatically: with the current estimate of T_cam←rig a laser
//! point is mapped into the board's frame and kept when it lies within a tolerance of the
//! plane and inside the printed pattern (shrunk by [`EDGE_MARGIN_M`], where beams straddle
//! the board's edge and return mixed ranges). The fit then minimises the point-to-plane
//! distances over all poses jointly (Huber loss), and the segmentation is repeated with the
//! tighter tolerance the fit's residuals allow. Each standard deviation is the larger of
//! the plain least-squares one and a jackknife over the poses ([`Problem::clusters`]), since
//! the errors of one pose's points are shared (its sweep's tilt, its board pose). Poses must
//! tilt the board in at least two different directions: boards that are all parallel leave
//! the translation along the plane and the rotation about its normal unobserved, and the
//! fit says so.

use nalgebra::{Rotation3, Vector3};

use super::intrinsics::Board;
use super::solve::{Loss, Problem, SolveError, SolveOptions, solve};
use crate::rig::{RigToCamera, RigidTransform};

/// Pattern edge zone left out of the board's points (mixed returns, half-beam overlap).
pub const EDGE_MARGIN_M: f64 = 0.015;
/// The first segmentation's tolerance around the plane, for a start as far off as the
/// nominal drawing (a few cm and degrees).
const FIRST_TOLERANCE_M: f64 = 0.10;
/// The tightest later tolerance (range noise of the URG is ~1 cm at short range).
const MIN_TOLERANCE_M: f64 = 0.03;
/// Segment-and-fit rounds.
const ROUNDS: usize = 4;
/// The fit's Huber loss scale, m (about the URG's range noise).
const LOSS_SCALE_M: f64 = 0.01;
/// Points a pose needs to count.
const MIN_POINTS_PER_POSE: usize = 20;

/// Whether board-frame (x, y) lies on the printed pattern (one square beyond the inner
/// corners on every side) at least `margin_m` from its edge. The board's frame is
/// [`Board::object_points`]'s: origin at the first inner corner, x along a row, y along a
/// column, z out of the board.
fn on_pattern(board: &Board, [x, y]: [f64; 2], margin_m: f64) -> bool {
    let s = board.square_m;
    let inside =
        |v: f64, corners: u32| v >= -s + margin_m && v <= f64::from(corners) * s - margin_m;
    inside(x, board.size.cols) && inside(y, board.size.rows)
}

/// One still pose of the board.
#[derive(Debug, Clone)]
pub struct BoardView {
    /// The board's pose in the camera, T_cam←board (from the detected corners).
    pub camera_from_board: RigidTransform,
    /// The laser returns of the sweep taken while the board stood still, rig frame.
    pub laser_points_m: Vec<[f64; 3]>,
}

/// What the fit found.
#[derive(Debug, Clone)]
pub struct TargetFit {
    pub camera_from_rig: RigToCamera,
    /// One standard deviation of the rotation about the camera's x, y, z axes, degrees.
    pub rotation_std_deg: [f64; 3],
    /// One standard deviation of the translation, metres (camera frame).
    pub translation_std_m: [f64; 3],
    /// Point-to-plane distances of the points used, metres.
    pub residuals_m: Vec<f64>,
    /// Board points used per pose (0: the pose was left out).
    pub points_per_pose: Vec<usize>,
}

/// Why the fit failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum TargetError {
    #[error(
        "only {usable} of {poses} board poses have at least {MIN_POINTS_PER_POSE} laser points \
         on the board; need 3 (is the board inside the sweep, and the start estimate within \
         {FIRST_TOLERANCE_M} m?)"
    )]
    TooFewPoses { poses: usize, usable: usize },
    #[error(
        "the board poses do not constrain the extrinsics (they need to tilt the board in at \
         least two directions): {0}"
    )]
    Degenerate(SolveError),
}

/// Fits T_cam←rig to `views`, starting from `start` (e.g. the nominal drawing).
pub fn fit_target_extrinsics(
    board: &Board,
    views: &[BoardView],
    start: &RigToCamera,
) -> Result<TargetFit, TargetError> {
    let mut estimate = *start;
    let mut tolerance_m = FIRST_TOLERANCE_M;
    let mut last = None;
    for _ in 0..ROUNDS {
        let segmented: Vec<Vec<[f64; 3]>> = views
            .iter()
            .map(|v| board_points(board, v, &estimate, tolerance_m))
            .collect();
        let usable = segmented
            .iter()
            .filter(|p| p.len() >= MIN_POINTS_PER_POSE)
            .count();
        if usable < 3 {
            return Err(TargetError::TooFewPoses {
                poses: views.len(),
                usable,
            });
        }
        let problem = PlaneProblem::new(views, &segmented, estimate);
        let fit = solve(
            &problem,
            &[0.0; 6],
            &SolveOptions {
                loss: Loss::Huber {
                    scale: LOSS_SCALE_M,
                },
                ..SolveOptions::default()
            },
        )
        .map_err(TargetError::Degenerate)?;
        estimate = problem.transform(&fit.params);
        let rms = (fit.residuals.iter().map(|r| r * r).sum::<f64>()
            / fit.residuals.len().max(1) as f64)
            .sqrt();
        tolerance_m = (4.0 * rms).max(MIN_TOLERANCE_M);
        let sd = fit.std_dev();
        last = Some(TargetFit {
            camera_from_rig: estimate,
            rotation_std_deg: [sd[0], sd[1], sd[2]].map(f64::to_degrees),
            translation_std_m: [sd[3], sd[4], sd[5]],
            residuals_m: fit.residuals,
            points_per_pose: problem.points_per_pose(),
        });
    }
    // ROUNDS ≥ 1, so a fit exists; the error arm only keeps the compiler honest.
    last.ok_or(TargetError::TooFewPoses {
        poses: views.len(),
        usable: 0,
    })
}

/// The laser points of `view` on the board's pattern, given T_cam←rig `estimate`.
pub fn board_points(
    board: &Board,
    view: &BoardView,
    estimate: &RigToCamera,
    tolerance_m: f64,
) -> Vec<[f64; 3]> {
    let board_from_rig = view.camera_from_board.inverse().compose(estimate);
    view.laser_points_m
        .iter()
        .copied()
        .filter(|&p| {
            let [x, y, z] = board_from_rig.apply(p);
            z.abs() <= tolerance_m && on_pattern(board, [x, y], EDGE_MARGIN_M)
        })
        .collect()
}

/// Point-to-plane residuals of all poses for a small change (rotation vector ω applied
/// before the start rotation, translation change δt) of the start estimate.
struct PlaneProblem {
    start: RigToCamera,
    /// Per point: the plane (unit normal n, offset d: n·p_cam = d in the camera frame).
    points: Vec<([f64; 3], [f64; 3], f64)>,
    per_pose: Vec<usize>,
}

impl PlaneProblem {
    fn new(views: &[BoardView], segmented: &[Vec<[f64; 3]>], start: RigToCamera) -> Self {
        let mut points = Vec::new();
        let mut per_pose = Vec::with_capacity(views.len());
        for (view, pts) in views.iter().zip(segmented) {
            if pts.len() < MIN_POINTS_PER_POSE {
                per_pose.push(0);
                continue;
            }
            let r = view.camera_from_board.rotation_matrix();
            let normal = [r[0][2], r[1][2], r[2][2]];
            let t = view.camera_from_board.translation_m;
            let d = normal[0] * t[0] + normal[1] * t[1] + normal[2] * t[2];
            points.extend(pts.iter().map(|&p| (p, normal, d)));
            per_pose.push(pts.len());
        }
        PlaneProblem {
            start,
            points,
            per_pose,
        }
    }

    fn points_per_pose(&self) -> Vec<usize> {
        self.per_pose.clone()
    }

    /// The estimate for parameters `[ω, δt]`.
    fn transform(&self, params: &[f64]) -> RigToCamera {
        let r0 = self.start.rotation_matrix();
        let r0 = nalgebra::Matrix3::from_fn(|i, j| r0[i][j]);
        let delta = Rotation3::from_scaled_axis(Vector3::new(params[0], params[1], params[2]));
        let r = delta.matrix() * r0;
        let rows = [
            [r[(0, 0)], r[(0, 1)], r[(0, 2)]],
            [r[(1, 0)], r[(1, 1)], r[(1, 2)]],
            [r[(2, 0)], r[(2, 1)], r[(2, 2)]],
        ];
        let t0 = self.start.translation_m;
        RigidTransform::from_rotation_matrix(
            &rows,
            [t0[0] + params[3], t0[1] + params[4], t0[2] + params[5]],
        )
    }
}

impl Problem for PlaneProblem {
    fn parameter_count(&self) -> usize {
        6
    }

    fn residuals(&self, params: &[f64], out: &mut Vec<f64>) {
        let t = self.transform(params);
        out.extend(self.points.iter().map(|&(p, n, d)| {
            let q = t.apply(p);
            n[0] * q[0] + n[1] * q[1] + n[2] * q[2] - d
        }));
    }

    fn derivative_step(&self, _index: usize, _value: f64) -> f64 {
        1e-7
    }

    /// The poses: a pose's points share its sweep's tilt error and the camera's board pose.
    fn clusters(&self) -> Option<Vec<usize>> {
        Some(
            self.per_pose
                .iter()
                .enumerate()
                .flat_map(|(pose, &n)| std::iter::repeat_n(pose, n))
                .collect(),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    use crate::calib::BoardSize;

    const BOARD: Board = Board {
        size: BoardSize { cols: 8, rows: 6 },
        square_m: 0.05,
    };

    /// T_cam←rig of a camera 10 cm above the axis looking forward, turned by a little.
    fn truth() -> RigToCamera {
        let nominal = RigidTransform::nominal_camera_from_rig();
        let twist = RigidTransform::from_rotation_matrix(
            &rotation([0.01, -0.02, 0.015]),
            [0.012, -0.004, 0.006],
        );
        twist.compose(&nominal)
    }

    fn rotation(w: [f64; 3]) -> [[f64; 3]; 3] {
        let r = Rotation3::from_scaled_axis(Vector3::new(w[0], w[1], w[2]));
        let m = r.matrix();
        [
            [m[(0, 0)], m[(0, 1)], m[(0, 2)]],
            [m[(1, 0)], m[(1, 1)], m[(1, 2)]],
            [m[(2, 0)], m[(2, 1)], m[(2, 2)]],
        ]
    }

    /// A board pose in the camera at `distance` m, tilted by `w`, and laser points on it:
    /// a grid over the pattern in the board frame mapped into the rig through the truth,
    /// with a deterministic ±noise along the normal, plus points off the board.
    fn view(distance: f64, w: [f64; 3], noise_m: f64) -> BoardView {
        let mut k = 0;
        view_with(distance, w, || {
            k += 1;
            if k % 2 == 0 { noise_m } else { -noise_m }
        })
    }

    /// [`view`] with each board point's offset along the normal drawn from `noise`.
    fn view_with(distance: f64, w: [f64; 3], mut noise: impl FnMut() -> f64) -> BoardView {
        let r = rotation(w);
        let camera_from_board = RigidTransform::from_rotation_matrix(&r, [-0.15, -0.1, distance]);
        let rig_from_board = truth().inverse().compose(&camera_from_board);
        let mut laser_points_m = Vec::new();
        for i in 0..30 {
            for j in 0..20 {
                let x = -0.04 + 0.4 * f64::from(i) / 29.0;
                let y = -0.04 + 0.3 * f64::from(j) / 19.0;
                laser_points_m.push(rig_from_board.apply([x, y, noise()]));
            }
        }
        // A wall 1 m behind the board, seen around it.
        for i in 0..100 {
            laser_points_m.push(rig_from_board.apply([f64::from(i) * 0.01 - 0.3, 0.5, -1.0]));
        }
        BoardView {
            camera_from_board,
            laser_points_m,
        }
    }

    fn poses(noise_m: f64) -> Vec<BoardView> {
        vec![
            view(1.0, [0.3, 0.0, 0.0], noise_m),
            view(1.2, [-0.3, 0.2, 0.0], noise_m),
            view(1.5, [0.0, 0.5, 0.1], noise_m),
            view(1.1, [0.2, -0.5, 0.0], noise_m),
            view(1.8, [-0.4, -0.3, 0.2], noise_m),
        ]
    }

    fn angle_deg(a: &RigToCamera, b: &RigToCamera) -> f64 {
        let ra = a.rotation_matrix();
        let rb = b.rotation_matrix();
        let trace: f64 = (0..3)
            .map(|i| (0..3).map(|k| ra[i][k] * rb[i][k]).sum::<f64>())
            .sum();
        ((trace - 1.0) / 2.0).clamp(-1.0, 1.0).acos().to_degrees()
    }

    #[test]
    fn recovers_the_truth_from_the_nominal_start() {
        let fit = fit_target_extrinsics(
            &BOARD,
            &poses(0.005),
            &RigidTransform::nominal_camera_from_rig(),
        )
        .expect("fits");
        let truth = truth();
        let dt: f64 = (0..3)
            .map(|i| (fit.camera_from_rig.translation_m[i] - truth.translation_m[i]).powi(2))
            .sum::<f64>()
            .sqrt();
        assert!(dt < 0.002, "translation off by {dt} m");
        assert!(angle_deg(&fit.camera_from_rig, &truth) < 0.05);
        // The wall behind is never taken for the board.
        assert!(
            fit.points_per_pose.iter().all(|&n| n > 0 && n <= 600),
            "{:?}",
            fit.points_per_pose
        );
        assert!(fit.translation_std_m.iter().all(|&s| s > 0.0 && s < 0.002));
    }

    /// Ten poses of the board, (distance, tilt) as [`view_with`] takes them.
    const TEN_POSES: [(f64, [f64; 3]); 10] = [
        (1.0, [0.3, 0.0, 0.0]),
        (1.2, [-0.3, 0.2, 0.0]),
        (1.5, [0.0, 0.5, 0.1]),
        (1.1, [0.2, -0.5, 0.0]),
        (1.8, [-0.4, -0.3, 0.2]),
        (1.3, [0.5, 0.3, -0.1]),
        (2.0, [0.1, -0.2, 0.3]),
        (0.9, [-0.2, -0.4, -0.2]),
        (1.6, [0.4, 0.4, 0.0]),
        (1.4, [-0.5, 0.1, 0.1]),
    ];

    /// Over 60 seeds of [`TEN_POSES`] with 1 cm range-like noise, each laser point also
    /// turned about the tilt axis by its pose's `tilt_error(rng)` (rad): the RMS of each
    /// parameter's error over its reported σ (rx ry rz tx ty tz).
    fn z_score_rms(mut tilt_error: impl FnMut(&mut crate::sim::rng::Rng) -> f64) -> [f64; 6] {
        let truth = truth();
        let seeds = 60;
        let mut z_squared = [0.0; 6];
        for seed in 0..seeds {
            let mut rng = crate::sim::rng::Rng::seed_from(seed);
            let views: Vec<BoardView> = TEN_POSES
                .iter()
                .map(|&(d, w)| {
                    let mut view = view_with(d, w, || 0.01 * rng.normal());
                    let tilt = RigidTransform::from_rotation_matrix(
                        &rotation([0.0, tilt_error(&mut rng), 0.0]),
                        [0.0; 3],
                    );
                    for p in &mut view.laser_points_m {
                        *p = tilt.apply(*p);
                    }
                    view
                })
                .collect();
            let fit = fit_target_extrinsics(&BOARD, &views, &truth).expect("fits");
            let r_fit = fit.camera_from_rig.rotation_matrix();
            let r_truth = truth.rotation_matrix();
            let m = |r: [[f64; 3]; 3]| nalgebra::Matrix3::from_fn(|i, j| r[i][j]);
            let delta = Rotation3::from_matrix(&(m(r_fit) * m(r_truth).transpose()));
            let w = delta.scaled_axis();
            for axis in 0..3 {
                let rotation = w[axis].to_degrees() / fit.rotation_std_deg[axis];
                let translation = (fit.camera_from_rig.translation_m[axis]
                    - truth.translation_m[axis])
                    / fit.translation_std_m[axis];
                z_squared[axis] += rotation * rotation;
                z_squared[3 + axis] += translation * translation;
            }
        }
        z_squared.map(|s| (s / seeds as f64).sqrt())
    }

    /// The reported standard deviations mean what they say: with independent range noise,
    /// each parameter's error over its σ has an RMS near 1 over 60 seeds.
    #[test]
    fn standard_deviations_match_the_errors_over_seeds() {
        let rms = z_score_rms(|_| 0.0);
        eprintln!("error / sigma RMS (rx ry rz tx ty tz): {rms:?}");
        // 60 seeds put the RMS of an honest z-score within ±0.25 of 1 at about 3σ; the
        // larger of the plain and the pose-robust σ leans a little above the truth.
        assert!(rms.iter().all(|r| (0.7..1.3).contains(r)), "{rms:?}");
    }

    /// ... and still when each pose's points share an error: every sweep's tilt off by
    /// 3 mrad (σ; a 6 ms timing error at 30°/s). The plain covariance, which counts 600
    /// points per pose as independent, put the RMS at 2.3 here, the sandwich without the
    /// leave-one-out (CR1) at 1.5.
    #[test]
    fn standard_deviations_hold_when_each_sweep_has_its_own_tilt_error() {
        let rms = z_score_rms(|rng| 3e-3 * rng.normal());
        eprintln!("error / sigma RMS (rx ry rz tx ty tz): {rms:?}");
        assert!(rms.iter().all(|r| (0.6..1.4).contains(r)), "{rms:?}");
    }

    #[test]
    fn parallel_boards_are_reported_as_degenerate() {
        let parallel: Vec<BoardView> = [1.0, 1.3, 1.6]
            .iter()
            .map(|&d| view(d, [0.0, 0.0, 0.0], 0.002))
            .collect();
        let e = fit_target_extrinsics(&BOARD, &parallel, &truth()).expect_err("degenerate");
        assert!(matches!(e, TargetError::Degenerate(_)), "{e}");
    }

    #[test]
    fn too_few_poses_with_board_points_is_an_error() {
        let mut views = poses(0.002);
        views.truncate(2);
        let e = fit_target_extrinsics(&BOARD, &views, &truth()).expect_err("two poses");
        assert!(
            matches!(e, TargetError::TooFewPoses { usable: 2, .. }),
            "{e}"
        );
    }
}
