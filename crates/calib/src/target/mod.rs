//! Extrinsics from a checkerboard seen by both sensors: for each still pose, the camera
//! gives the board's plane (its pose from the detected corners), the sweep gives laser points
//! on the board; T_cam←rig is the transform that puts every board point on its plane.
//!
//! The board points are found automatically: with the current estimate of T_cam←rig a laser
//! point is mapped into the board's frame and kept when it lies within a tolerance of the
//! plane and inside the printed pattern (shrunk by [`EDGE_MARGIN_M`], where beams straddle
//! the board's edge and return mixed ranges). The fit then minimises the point-to-plane
//! distances over all poses jointly (Huber loss), and the segmentation is repeated with the
//! tighter tolerance the fit's residuals allow.
//!
//! The plane says where the board is across it, not along it: the board's sides do
//! ([`super::board_edges`]). Where a scan line leaves the board, its crossing must lie on the
//! side the camera's board pose puts there, moved out from the printed pattern by one offset
//! (the board's margin) that the fit estimates too. Each group of residuals is divided by
//! what it knows — the plane residuals by their RMS, each crossing by its beam step's σ
//! scaled by what the edge residuals showed — and both enter one Huber fit.
//!
//! Each standard deviation is the larger of the plain least-squares one and a jackknife
//! over the poses ([`Problem::clusters`](crate::solve::Problem::clusters)), since the errors
//! of one pose's points are shared (its sweep's tilt, its board pose, the beam grid's phase
//! against its sides). Poses must tilt the board in at least two different directions:
//! boards that are all parallel leave the translation along the plane and the rotation
//! about its normal unobserved (the sides pin only what the scan lines cross), and the fit
//! says so.

mod problem;
#[cfg(test)]
mod tests;

use nalgebra::{Rotation3, Vector3};

use super::board_edges::{EdgeCrossing, Outline, edge_crossings};
use super::intrinsics::{Board, INTRINSICS, IntrinsicsStdDev, camera_model};
use super::solve::{Loss, SolveError, SolveOptions, solve};
use problem::{CameraTerms, FIRST_PIXEL_SCALE_PX, MIN_PIXEL_SCALE_PX, Scales, TargetProblem};
use scanrig_core::rig::{CameraModel, RigToCamera, RigidTransform};

/// Pattern edge zone left out of the board's points (mixed returns, half-beam overlap).
pub const EDGE_MARGIN_M: f64 = 0.015;
/// The first segmentation's tolerance around the plane, for a start as far off as the
/// nominal drawing (a few cm and degrees).
const FIRST_TOLERANCE_M: f64 = 0.10;
/// The tightest later tolerance (range noise of the URG is ~1 cm at short range).
const MIN_TOLERANCE_M: f64 = 0.03;
/// Segment-and-fit rounds.
const ROUNDS: usize = 4;
/// The plane residuals' unit in the first round, m (about the URG's range noise); later
/// rounds use the last one's RMS, but never less than [`MIN_PLANE_SCALE_M`].
const LOSS_SCALE_M: f64 = 0.01;
const MIN_PLANE_SCALE_M: f64 = 0.001;
/// Crossings of low and of high sides the edge residuals need: fewer cannot tell the
/// sides' offset from a shift of the board.
const MIN_CROSSINGS_PER_END: usize = 3;
/// Points a pose needs to count.
const MIN_POINTS_PER_POSE: usize = 20;

/// One still pose of the board.
#[derive(Debug, Clone)]
pub struct BoardView {
    /// The board's pose in the camera, T_cam←board (from the detected corners).
    pub camera_from_board: RigidTransform,
    /// The laser returns of the sweep taken while the board stood still, rig frame: one line
    /// per scan in step order, NaN where a step returned nothing (the board's sides are
    /// found between neighbouring steps).
    pub scans: Vec<Vec<[f64; 3]>>,
    /// The board's inner corners detected in the frame `camera_from_board` came from, in
    /// [`Board::object_points`] order, px (for refining the intrinsics; may stay empty).
    pub corners_px: Vec<[f64; 2]>,
}

impl BoardView {
    /// The returns, without the steps that had none.
    pub fn returns(&self) -> impl Iterator<Item = [f64; 3]> + '_ {
        self.scans
            .iter()
            .flatten()
            .copied()
            .filter(|p| p.iter().all(|c| c.is_finite()))
    }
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
    /// The board's sides as the laser saw them, if enough scan lines crossed them.
    pub edges: Option<EdgeFit>,
    /// The intrinsics, when refined jointly.
    pub camera: Option<RefinedCamera>,
}

/// Intrinsics refined with the extrinsics.
#[derive(Debug, Clone, PartialEq)]
pub struct RefinedCamera {
    pub model: CameraModel,
    pub std_dev: IntrinsicsStdDev,
    /// Reprojection error of every corner of every pose, px.
    pub errors_px: Vec<f64>,
}

/// The edge residuals' part of the fit.
#[derive(Debug, Clone, PartialEq)]
pub struct EdgeFit {
    /// How far outside the printed pattern the laser finds the board's sides, m: the
    /// board's margin, less what of a beam the board must catch to return its range.
    pub offset_m: f64,
    pub offset_std_m: f64,
    /// Distance of each crossing outside its side, m.
    pub residuals_m: Vec<f64>,
    /// Crossings used per pose.
    pub per_pose: Vec<usize>,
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
        "refining the intrinsics needs every pose's board corners; pose {pose} has {found} of \
         {expected}"
    )]
    NoCorners {
        pose: usize,
        found: usize,
        expected: usize,
    },
    #[error(
        "the board poses do not constrain the extrinsics (they need to tilt the board in at \
         least two directions): {0}"
    )]
    Degenerate(SolveError),
}

/// Whether the fit uses the board's sides.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Sides {
    /// Where enough scan lines cross them.
    #[default]
    Use,
    /// Point-to-plane only: for a board whose sides are hidden (a frame, clamps) or not
    /// straight.
    Ignore,
}

/// What the fit uses and refines besides T_cam←rig.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TargetFitOptions {
    pub sides: Sides,
    /// Refine these intrinsics jointly: every pose's detected corners join the fit, and its
    /// board pose becomes a parameter (so the laser's view of the board informs the camera's).
    /// `None`: the board poses and the intrinsics stay as the camera gave them.
    pub refine_intrinsics: Option<CameraModel>,
}

/// Fits T_cam←rig to `views`, starting from `start` (e.g. the nominal drawing).
pub fn fit_target_extrinsics(
    board: &Board,
    views: &[BoardView],
    start: &RigToCamera,
    options: &TargetFitOptions,
) -> Result<TargetFit, TargetError> {
    let outline = Outline::of(board);
    let object = board.object_points();
    if options.refine_intrinsics.is_some()
        && let Some(pose) = views
            .iter()
            .position(|v| v.corners_px.len() != object.len())
    {
        return Err(TargetError::NoCorners {
            pose,
            found: views[pose].corners_px.len(),
            expected: object.len(),
        });
    }
    let mut estimate = *start;
    let mut poses: Vec<RigidTransform> = views.iter().map(|v| v.camera_from_board).collect();
    let mut camera = options.refine_intrinsics;
    let mut tolerance_m = FIRST_TOLERANCE_M;
    let mut scales = Scales {
        plane_m: LOSS_SCALE_M,
        edge: 1.0,
        pixel: FIRST_PIXEL_SCALE_PX,
    };
    let mut edge_offset_m = 0.0;
    let mut last = None;
    for _ in 0..ROUNDS {
        let (segmented, crossings) = pose_data(
            (&outline, views),
            &poses,
            &estimate,
            tolerance_m,
            options.sides,
            edge_offset_m,
        )?;
        let problem = TargetProblem {
            camera: camera.map(|_| CameraTerms {
                object: object.clone(),
                corners_px: views.iter().map(|v| v.corners_px.clone()).collect(),
            }),
            ..TargetProblem::new(&segmented, crossings, &poses, outline, estimate, scales)
        };
        let fit = solve(
            &problem,
            &problem.start_params(edge_offset_m, camera.as_ref()),
            &SolveOptions {
                loss: Loss::Huber { scale: 1.0 },
                ..SolveOptions::default()
            },
        )
        .map_err(TargetError::Degenerate)?;
        estimate = problem.transform(&fit.params);
        let residuals = problem.residuals_in_units(&fit.residuals);
        let rms = |r: &[f64]| (r.iter().map(|r| r * r).sum::<f64>() / r.len().max(1) as f64).sqrt();
        let plane_rms_m = rms(&residuals.planes_m);
        tolerance_m = (4.0 * plane_rms_m).max(MIN_TOLERANCE_M);
        let sd = fit.std_dev();
        let edges = problem.offset_at().map(|at| {
            edge_offset_m = fit.params[at];
            let normalised: Vec<f64> = residuals
                .edges_m
                .iter()
                .zip(&problem.edges)
                .map(|(r, e)| r / e.crossing.sigma_m)
                .collect();
            scales.edge = rms(&normalised).clamp(0.5, 10.0);
            EdgeFit {
                offset_m: edge_offset_m,
                offset_std_m: sd[at],
                residuals_m: residuals.edges_m.clone(),
                per_pose: problem.edges_per_pose(views.len()),
            }
        });
        let refined = camera.map(|start_camera| {
            let at = problem.intrinsics_at();
            let k: [f64; INTRINSICS] = std::array::from_fn(|i| fit.params[at + i]);
            let model = CameraModel {
                time_offset_s: start_camera.time_offset_s,
                ..camera_model(&k, [start_camera.width, start_camera.height])
            };
            poses = (0..views.len())
                .map(|v| pose_from_params(&fit.params[problem.pose_at(v)..]))
                .collect();
            scales.pixel = rms(&residuals.pixels_px).max(MIN_PIXEL_SCALE_PX);
            camera = Some(model);
            RefinedCamera {
                model,
                std_dev: IntrinsicsStdDev::from_slice(&sd[at..at + INTRINSICS]),
                errors_px: residuals
                    .pixels_px
                    .chunks(2)
                    .map(|uv| uv[0].hypot(uv[1]))
                    .collect(),
            }
        });
        scales.plane_m = plane_rms_m.max(MIN_PLANE_SCALE_M);
        last = Some(TargetFit {
            camera_from_rig: estimate,
            rotation_std_deg: [sd[0], sd[1], sd[2]].map(f64::to_degrees),
            translation_std_m: [sd[3], sd[4], sd[5]],
            residuals_m: residuals.planes_m,
            points_per_pose: problem.per_pose.clone(),
            edges,
            camera: refined,
        });
    }
    // ROUNDS ≥ 1, so a fit exists; the error arm only keeps the compiler honest.
    last.ok_or(TargetError::TooFewPoses {
        poses: views.len(),
        usable: 0,
    })
}

/// Per view, its board points and its edge crossings.
type PoseData = (Vec<Vec<[f64; 3]>>, Vec<Vec<EdgeCrossing>>);

/// Each view's board points and, unless `sides` are ignored, its edge crossings, the board
/// at its pose through `estimate`; too few usable poses is an error.
fn pose_data(
    (outline, views): (&Outline, &[BoardView]),
    poses: &[RigidTransform],
    estimate: &RigToCamera,
    tolerance_m: f64,
    sides: Sides,
    edge_offset_m: f64,
) -> Result<PoseData, TargetError> {
    let board_from_rig: Vec<RigidTransform> = poses
        .iter()
        .map(|p| p.inverse().compose(estimate))
        .collect();
    let segmented: Vec<Vec<[f64; 3]>> = views
        .iter()
        .zip(&board_from_rig)
        .map(|(v, pose)| board_points(outline, v, pose, tolerance_m))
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
    let crossings: Vec<Vec<EdgeCrossing>> = views
        .iter()
        .zip(&segmented)
        .zip(&board_from_rig)
        .map(|((v, points), pose)| {
            if sides == Sides::Ignore || points.len() < MIN_POINTS_PER_POSE {
                return Vec::new();
            }
            edge_crossings(outline, &v.scans, pose, tolerance_m, edge_offset_m)
        })
        .collect();
    Ok((segmented, crossings))
}

/// The returns of `view` on the board's pattern, the board at `board_from_rig`.
fn board_points(
    outline: &Outline,
    view: &BoardView,
    board_from_rig: &RigidTransform,
    tolerance_m: f64,
) -> Vec<[f64; 3]> {
    view.returns()
        .filter(|&p| {
            let [x, y, z] = board_from_rig.apply(p);
            z.abs() <= tolerance_m && outline.contains([x, y], -EDGE_MARGIN_M)
        })
        .collect()
}

/// A board pose as parameters: rotation vector (board → camera), translation.
fn pose_params(pose: &RigidTransform) -> [f64; 6] {
    let w = pose.rotation().scaled_axis();
    let t = pose.translation_m;
    [w[0], w[1], w[2], t[0], t[1], t[2]]
}

fn pose_from_params(p: &[f64]) -> RigidTransform {
    RigidTransform::from_rotation(
        &Rotation3::new(Vector3::new(p[0], p[1], p[2])),
        [p[3], p[4], p[5]],
    )
}
