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
//! over the poses ([`Problem::clusters`]), since the errors of one pose's points are shared
//! (its sweep's tilt, its board pose, the beam grid's phase against its sides). Poses must
//! tilt the board in at least two different directions: boards that are all parallel leave
//! the translation along the plane and the rotation about its normal unobserved (the sides
//! pin only what the scan lines cross), and the fit says so.

use nalgebra::{Rotation3, Vector3};

use super::board_edges::{EdgeCrossing, Outline, edge_crossings};
use super::intrinsics::{
    Board, INTRINSICS, IntrinsicsStdDev, PER_VIEW, camera_model, view_residuals,
};
use super::solve::{Loss, Problem, SolveError, SolveOptions, solve};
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
        let board_from_rig: Vec<RigidTransform> = poses
            .iter()
            .map(|p| p.inverse().compose(&estimate))
            .collect();
        let segmented: Vec<Vec<[f64; 3]>> = views
            .iter()
            .zip(&board_from_rig)
            .map(|(v, pose)| board_points(&outline, v, pose, tolerance_m))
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
                if options.sides == Sides::Ignore || points.len() < MIN_POINTS_PER_POSE {
                    return Vec::new();
                }
                edge_crossings(&outline, &v.scans, pose, tolerance_m, edge_offset_m)
            })
            .collect();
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

/// The residuals' units: each group is divided by its own, so that each weighs by what it
/// knows (the plane's and the pixels' from the last round's RMS, the edges' their step σ
/// times the factor the last round's edge residuals showed).
#[derive(Debug, Clone, Copy)]
struct Scales {
    plane_m: f64,
    edge: f64,
    pixel: f64,
}

/// The first round's pixel unit, px (a sub-pixel detector's corners).
const FIRST_PIXEL_SCALE_PX: f64 = 0.2;
const MIN_PIXEL_SCALE_PX: f64 = 0.01;

/// An edge crossing with the pose it belongs to.
struct EdgeTerm {
    pose: usize,
    crossing: EdgeCrossing,
}

/// The camera's side of a joint refinement.
struct CameraTerms {
    object: Vec<[f64; 2]>,
    /// Per pose, its frame's detected corners in `object`'s order.
    corners_px: Vec<Vec<[f64; 2]>>,
}

/// A solve's residuals back in their units.
struct Residuals {
    planes_m: Vec<f64>,
    edges_m: Vec<f64>,
    /// u, v per corner per pose.
    pixels_px: Vec<f64>,
}

/// Point-to-plane and edge residuals of all poses, and with a camera the corners'
/// reprojections. Parameters: a small change of the start estimate (rotation vector ω
/// applied before the start rotation, translation change δt); with edges, the sides'
/// offset from the pattern; with a camera, its intrinsics (fx fy cx cy k1 k2 p1 p2 k3) and
/// every board pose (rotation vector, translation), which otherwise stay as given.
struct TargetProblem {
    start: RigToCamera,
    /// Each laser point on the board, with its pose.
    points: Vec<([f64; 3], usize)>,
    per_pose: Vec<usize>,
    /// Empty unless both ends of each axis' crossings are seen enough to tell the sides'
    /// offset from a shift of the board ([`MIN_CROSSINGS_PER_END`]).
    edges: Vec<EdgeTerm>,
    /// T_cam←board per pose (the start, when refined).
    camera_from_board: Vec<RigidTransform>,
    outline: Outline,
    scales: Scales,
    camera: Option<CameraTerms>,
}

impl TargetProblem {
    fn new(
        segmented: &[Vec<[f64; 3]>],
        crossings: Vec<Vec<EdgeCrossing>>,
        camera_from_board: &[RigidTransform],
        outline: Outline,
        start: RigToCamera,
        scales: Scales,
    ) -> Self {
        let mut points = Vec::new();
        let mut per_pose = Vec::with_capacity(segmented.len());
        for (pose, pts) in segmented.iter().enumerate() {
            if pts.len() < MIN_POINTS_PER_POSE {
                per_pose.push(0);
                continue;
            }
            points.extend(pts.iter().map(|&p| (p, pose)));
            per_pose.push(pts.len());
        }
        let mut edges: Vec<EdgeTerm> = crossings
            .into_iter()
            .enumerate()
            .flat_map(|(pose, c)| {
                c.into_iter()
                    .map(move |crossing| EdgeTerm { pose, crossing })
            })
            .collect();
        let ends = |high: bool| edges.iter().filter(|e| e.crossing.high == high).count();
        if ends(true).min(ends(false)) < MIN_CROSSINGS_PER_END {
            edges.clear();
        }
        TargetProblem {
            start,
            points,
            per_pose,
            edges,
            camera_from_board: camera_from_board.to_vec(),
            outline,
            scales,
            camera: None,
        }
    }

    /// Where the sides' offset is among the parameters, if the edges take part.
    fn offset_at(&self) -> Option<usize> {
        (!self.edges.is_empty()).then_some(6)
    }

    fn intrinsics_at(&self) -> usize {
        6 + usize::from(self.offset_at().is_some())
    }

    fn pose_at(&self, pose: usize) -> usize {
        self.intrinsics_at() + INTRINSICS + PER_VIEW * pose
    }

    fn start_params(&self, edge_offset_m: f64, camera: Option<&CameraModel>) -> Vec<f64> {
        let mut params = vec![0.0; 6];
        if self.offset_at().is_some() {
            params.push(edge_offset_m);
        }
        if let Some(c) = camera {
            params.extend([c.fx, c.fy, c.cx, c.cy]);
            params.extend(c.distortion);
            params.extend(self.camera_from_board.iter().flat_map(pose_params));
        }
        params
    }

    fn edges_per_pose(&self, poses: usize) -> Vec<usize> {
        let mut counts = vec![0; poses];
        for e in &self.edges {
            counts[e.pose] += 1;
        }
        counts
    }

    /// `residuals` (in the fit's units) back in their own.
    fn residuals_in_units(&self, residuals: &[f64]) -> Residuals {
        let (planes, rest) = residuals.split_at(self.points.len());
        let (edges, pixels) = rest.split_at(self.edges.len());
        Residuals {
            planes_m: planes.iter().map(|r| r * self.scales.plane_m).collect(),
            edges_m: edges
                .iter()
                .zip(&self.edges)
                .map(|(r, e)| r * e.crossing.sigma_m * self.scales.edge)
                .collect(),
            pixels_px: pixels.iter().map(|r| r * self.scales.pixel).collect(),
        }
    }

    /// The estimate for parameters `[ω, δt, …]`.
    fn transform(&self, params: &[f64]) -> RigToCamera {
        let delta = Rotation3::from_scaled_axis(Vector3::new(params[0], params[1], params[2]));
        let t0 = self.start.translation_m;
        RigidTransform::from_rotation(
            &(delta * self.start.rotation()),
            [t0[0] + params[3], t0[1] + params[4], t0[2] + params[5]],
        )
    }
}

impl Problem for TargetProblem {
    fn parameter_count(&self) -> usize {
        match self.camera {
            Some(_) => self.pose_at(self.camera_from_board.len()),
            None => self.intrinsics_at(),
        }
    }

    fn residuals(&self, params: &[f64], out: &mut Vec<f64>) {
        let t = self.transform(params);
        let poses: Vec<RigidTransform> = match self.camera {
            Some(_) => (0..self.camera_from_board.len())
                .map(|v| pose_from_params(&params[self.pose_at(v)..]))
                .collect(),
            None => self.camera_from_board.clone(),
        };
        // Each pose's plane in the camera frame: unit normal n, offset d (n·p = d).
        let planes: Vec<([f64; 3], f64)> = poses
            .iter()
            .map(|pose| {
                let r = pose.rotation_matrix();
                let n = [r[0][2], r[1][2], r[2][2]];
                let p = pose.translation_m;
                (n, n[0] * p[0] + n[1] * p[1] + n[2] * p[2])
            })
            .collect();
        out.extend(self.points.iter().map(|&(p, pose)| {
            let (n, d) = planes[pose];
            let q = t.apply(p);
            (n[0] * q[0] + n[1] * q[1] + n[2] * q[2] - d) / self.scales.plane_m
        }));
        if let Some(at) = self.offset_at() {
            let board_from_rig: Vec<RigidTransform> =
                poses.iter().map(|b| b.inverse().compose(&t)).collect();
            out.extend(self.edges.iter().map(|e| {
                e.crossing
                    .residual_m(&self.outline, &board_from_rig[e.pose], params[at])
                    / (e.crossing.sigma_m * self.scales.edge)
            }));
        }
        if let Some(camera) = &self.camera {
            let at = self.intrinsics_at();
            let k = &params[at..at + INTRINSICS];
            let first = out.len();
            for (v, corners) in camera.corners_px.iter().enumerate() {
                let pose = &params[self.pose_at(v)..self.pose_at(v) + PER_VIEW];
                view_residuals(k, pose, &camera.object, corners, out);
            }
            for r in &mut out[first..] {
                *r /= self.scales.pixel;
            }
        }
    }

    fn derivative_step(&self, index: usize, value: f64) -> f64 {
        // The intrinsics in pixels (and distortion) move on their own scale.
        let at = self.intrinsics_at();
        if self.camera.is_some() && (at..at + INTRINSICS).contains(&index) {
            1e-6 * value.abs().max(1.0)
        } else {
            1e-7
        }
    }

    /// The poses: a pose's points share its sweep's tilt error and the camera's board pose,
    /// its crossings the beam grid's phase against its sides, its corners the frame's.
    fn clusters(&self) -> Option<Vec<usize>> {
        let corners = self.camera.iter().flat_map(|c| {
            c.corners_px
                .iter()
                .enumerate()
                .flat_map(|(pose, corners)| std::iter::repeat_n(pose, 2 * corners.len()))
        });
        Some(
            self.points
                .iter()
                .map(|p| p.1)
                .chain(self.edges.iter().map(|e| e.pose))
                .chain(corners)
                .collect(),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    use crate::BoardSize;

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

    /// How far the synthetic board reaches beyond its printed pattern, m.
    const MARGIN_M: f64 = 0.03;
    /// The URG's beam step, rad.
    const STEP_RAD: f64 = 0.352 * std::f64::consts::PI / 180.0;

    /// A board pose in the camera at `distance` m, tilted by `w`, and the laser's scan lines
    /// across it: a deterministic ±noise on each board range.
    fn view(distance: f64, w: [f64; 3], noise_m: f64) -> BoardView {
        let mut k = 0;
        view_with(distance, w, 0.0, || {
            k += 1;
            if k % 2 == 0 { noise_m } else { -noise_m }
        })
    }

    /// [`view`] with each board range's noise drawn from `noise`: 24 horizontal scan lines
    /// from the rig's origin over the board and a little beyond, beams every 0.352° from
    /// `phase` steps on (the URG's grid is fixed, the board's place against it is not); the
    /// board reaches [`MARGIN_M`] beyond its pattern, and a wall stands 1 m behind it.
    fn view_with(
        distance: f64,
        w: [f64; 3],
        phase: f64,
        mut noise: impl FnMut() -> f64,
    ) -> BoardView {
        let r = rotation(w);
        let camera_from_board = RigidTransform::from_rotation_matrix(&r, [-0.15, -0.1, distance]);
        let rig_from_board = truth().inverse().compose(&camera_from_board);
        let board_from_rig = rig_from_board.inverse();
        let outline = Outline::of(&BOARD);
        let (lo, hi) = (outline.low_m, outline.high_m);
        let corners = [
            [lo[0], lo[1]],
            [hi[0], lo[1]],
            [hi[0], hi[1]],
            [lo[0], hi[1]],
        ]
        .map(|[x, y]| rig_from_board.apply([x, y, 0.0]));
        let span = |angle: fn(&[f64; 3]) -> f64| {
            let angles = corners.iter().map(angle);
            let low = angles.clone().fold(f64::INFINITY, f64::min);
            (low, angles.fold(f64::NEG_INFINITY, f64::max))
        };
        let (az_lo, az_hi) = span(|p| p[1].atan2(p[0]));
        let (el_lo, el_hi) = span(|p| p[2].atan2(p[0].hypot(p[1])));
        let o = board_from_rig.apply([0.0; 3]);
        let wall_z = -o[2].signum();
        let scans = (0..24)
            .map(|k| {
                let el = el_lo - 0.02 + (el_hi - el_lo + 0.04) * f64::from(k) / 23.0;
                let first = (az_lo / STEP_RAD).floor() as i32 - 8;
                let last = (az_hi / STEP_RAD).ceil() as i32 + 8;
                (first..=last)
                    .map(|i| {
                        let az = (f64::from(i) + phase) * STEP_RAD;
                        let d = [el.cos() * az.cos(), el.cos() * az.sin(), el.sin()];
                        let far = board_from_rig.apply(d);
                        let db = [far[0] - o[0], far[1] - o[1], far[2] - o[2]];
                        let t = -o[2] / db[2];
                        let q = [o[0] + t * db[0], o[1] + t * db[1]];
                        let t_wall = (wall_z - o[2]) / db[2];
                        let range = if t > 0.0 && outline.contains(q, MARGIN_M) {
                            t + noise()
                        } else if t_wall > 0.0 {
                            t_wall
                        } else {
                            f64::NAN
                        };
                        d.map(|c| c * range)
                    })
                    .collect()
            })
            .collect();
        BoardView {
            camera_from_board,
            scans,
            corners_px: Vec::new(),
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
            &TargetFitOptions::default(),
        )
        .expect("fits");
        let truth = truth();
        let distance_m = |a: &RigToCamera, b: &RigToCamera| -> f64 {
            (0..3)
                .map(|i| (a.translation_m[i] - b.translation_m[i]).powi(2))
                .sum::<f64>()
                .sqrt()
        };
        let dt = distance_m(&fit.camera_from_rig, &truth);
        let angle = angle_deg(&fit.camera_from_rig, &truth);
        eprintln!(
            "from the nominal start: {angle:.3}°, {:.2} mm off",
            dt * 1e3
        );
        assert!(dt < 0.003, "translation off by {dt} m");
        assert!(angle < 0.15, "rotation off by {angle}°");
        // Where it ends hardly depends on where it starts: the segmentation's window moves
        // with the estimate, so a few returns at its rim come and go between rounds (and
        // the estimate with them, by a fraction of its σ).
        let from_truth =
            fit_target_extrinsics(&BOARD, &poses(0.005), &truth, &TargetFitOptions::default())
                .expect("fits");
        let (ddt, dangle) = (
            distance_m(&fit.camera_from_rig, &from_truth.camera_from_rig),
            angle_deg(&fit.camera_from_rig, &from_truth.camera_from_rig),
        );
        eprintln!(
            "from the truth instead: {dangle:.5}°, {:.4} mm apart",
            ddt * 1e3
        );
        let norm = |v: [f64; 3]| v.iter().map(|x| x * x).sum::<f64>().sqrt();
        assert!(ddt < norm(fit.translation_std_m) / 3.0, "{ddt} m");
        assert!(dangle < norm(fit.rotation_std_deg) / 3.0, "{dangle}°");
        // The wall behind is never taken for the board.
        let board_returns = |v: &BoardView| {
            let pose = v.camera_from_board.inverse().compose(&truth);
            v.returns()
                .filter(|&p| pose.apply(p)[2].abs() < 0.01)
                .count()
        };
        let views = poses(0.005);
        for (n, v) in fit.points_per_pose.iter().zip(&views) {
            assert!(*n > 100 && *n <= board_returns(v), "{n}");
        }
        assert!(fit.translation_std_m.iter().all(|&s| s > 0.0 && s < 0.002));
    }

    /// Without its sides the fit knows each pose only across the board's plane; with them,
    /// also along it.
    #[test]
    fn the_sides_pin_the_board_along_its_plane() {
        let truth = truth();
        let views = poses(0.005);
        let sides = fit_target_extrinsics(&BOARD, &views, &truth, &TargetFitOptions::default())
            .expect("fits");
        let planes = fit_target_extrinsics(
            &BOARD,
            &views,
            &truth,
            &TargetFitOptions {
                sides: Sides::Ignore,
                ..TargetFitOptions::default()
            },
        )
        .expect("fits");
        assert!(planes.edges.is_none());
        // Returns on lines too short to cross a side: no sides, and no error.
        let dotted: Vec<BoardView> = views
            .iter()
            .map(|v| BoardView {
                scans: v.returns().map(|p| vec![p]).collect(),
                ..v.clone()
            })
            .collect();
        let fit = fit_target_extrinsics(&BOARD, &dotted, &truth, &TargetFitOptions::default())
            .expect("fits");
        assert!(fit.edges.is_none());
        let edges = sides.edges.as_ref().expect("the sides are seen");
        eprintln!(
            "sides' offset {:.4} ± {:.4} m (truth {MARGIN_M}); crossings per pose {:?}; σ \
             rotation {:.4?}° → {:.4?}°, translation {:.5?} m → {:.5?} m",
            edges.offset_m,
            edges.offset_std_m,
            edges.per_pose,
            planes.rotation_std_deg,
            sides.rotation_std_deg,
            planes.translation_std_m,
            sides.translation_std_m
        );
        let off = edges.offset_m - MARGIN_M;
        assert!(
            off.abs() < 0.001 && off.abs() < 3.0 * edges.offset_std_m,
            "{off} m"
        );
        assert!(
            edges.per_pose.iter().all(|&n| n >= 20),
            "{:?}",
            edges.per_pose
        );
        // The scan lines cross the left and right sides: the rotation about the camera's
        // axis and the translation across the image (camera x) gain; the sides they run
        // along (top, bottom) add nothing to camera y.
        assert!(sides.rotation_std_deg[2] < 0.85 * planes.rotation_std_deg[2]);
        assert!(sides.translation_std_m[0] < 0.9 * planes.translation_std_m[0]);
        let residual_rms = (edges.residuals_m.iter().map(|r| r * r).sum::<f64>()
            / edges.residuals_m.len() as f64)
            .sqrt();
        // Uniform over one 0.352° step at 1–1.8 m: 1.8–3.2 mm RMS.
        assert!((0.001..0.004).contains(&residual_rms), "{residual_rms} m");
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

    /// The camera of the joint refinement's tests: the demo's, with a lens.
    fn true_camera() -> CameraModel {
        CameraModel {
            fx: 588.0,
            fy: 586.8,
            cx: 376.0,
            cy: 240.0,
            distortion: [-0.12, 0.08, 0.0008, -0.0005, 0.0],
            ..CameraModel::nominal()
        }
    }

    /// [`TEN_POSES`] as the sensors see them when the intrinsics believed are `camera`: the
    /// corners through the true lens with 0.1 px of noise, each board pose from PnP on them
    /// through `camera`.
    fn seen_through(camera: &CameraModel, seed: u64) -> Vec<BoardView> {
        use crate::{Correspondence, PnpOptions, solve_pnp};
        let mut rng = scanrig_core::numerics::rng::Rng::seed_from(seed);
        let object = BOARD.object_points();
        TEN_POSES
            .iter()
            .map(|&(d, w)| {
                let phase = rng.uniform();
                let mut view = view_with(d, w, phase, || 0.01 * rng.normal());
                view.corners_px = object
                    .iter()
                    .map(|&[x, y]| {
                        let p = view.camera_from_board.apply([x, y, 0.0]);
                        let [u, v] = true_camera().project(p).expect("in front");
                        [u + 0.1 * rng.normal(), v + 0.1 * rng.normal()]
                    })
                    .collect();
                let pairs: Vec<Correspondence> = object
                    .iter()
                    .zip(&view.corners_px)
                    .map(|(&[x, y], &pixel)| Correspondence {
                        point_m: [x, y, 0.0],
                        pixel,
                    })
                    .collect();
                view.camera_from_board = solve_pnp(&pairs, camera, &PnpOptions::default())
                    .expect("pnp")
                    .camera_from_rig;
                view
            })
            .collect()
    }

    /// Intrinsics 1 % and a few pixels off bend every board pose the camera gives, and the
    /// extrinsics with them; refined jointly, the corners and the laser's board points put
    /// both right — as far as ten boards near the image's centre tell the principal point
    /// and the lens (σ 1.5–2 px, 0.05 in k1: the σ says so, and the errors keep to it).
    #[test]
    fn refining_the_intrinsics_jointly_recovers_them_and_the_extrinsics() {
        let truth = truth();
        let believed = CameraModel {
            fx: 588.0 * 1.01,
            fy: 586.8 * 1.01,
            cx: 373.0,
            cy: 242.5,
            distortion: [-0.10, 0.06, 0.0, 0.0, 0.0],
            ..true_camera()
        };
        let views = seen_through(&believed, 5);
        let fixed = fit_target_extrinsics(&BOARD, &views, &truth, &TargetFitOptions::default())
            .expect("fits");
        let options = TargetFitOptions {
            refine_intrinsics: Some(believed),
            ..TargetFitOptions::default()
        };
        let joint = fit_target_extrinsics(&BOARD, &views, &truth, &options).expect("fits");
        let camera = joint.camera.as_ref().expect("refined");
        let (m, sd, t) = (&camera.model, &camera.std_dev, true_camera());
        let error = |fit: &TargetFit| {
            let dt = (0..3)
                .map(|i| (fit.camera_from_rig.translation_m[i] - truth.translation_m[i]).powi(2))
                .sum::<f64>()
                .sqrt();
            (angle_deg(&fit.camera_from_rig, &truth), dt)
        };
        let (fixed_deg, fixed_m) = error(&fixed);
        let (joint_deg, joint_m) = error(&joint);
        eprintln!(
            "fx {:.2} ± {:.2} (truth {}), fy {:.2} ± {:.2} ({}), cx {:.2} ± {:.2} ({}), cy {:.2} \
             ± {:.2} ({}), k1 {:.4} ± {:.4} ({}); corner RMS {:.3} px; extrinsics {fixed_deg:.3}° \
             {:.2} mm off with the believed intrinsics, {joint_deg:.3}° {:.2} mm refined",
            m.fx,
            sd.fx,
            t.fx,
            m.fy,
            sd.fy,
            t.fy,
            m.cx,
            sd.cx,
            t.cx,
            m.cy,
            sd.cy,
            t.cy,
            m.distortion[0],
            sd.distortion[0],
            t.distortion[0],
            crate::residual_stats(&camera.errors_px, "px").rms,
            fixed_m * 1e3,
            joint_m * 1e3
        );
        for (fit, truth, sd) in [
            (m.fx, t.fx, sd.fx),
            (m.fy, t.fy, sd.fy),
            (m.cx, t.cx, sd.cx),
            (m.cy, t.cy, sd.cy),
        ] {
            assert!((fit - truth).abs() < 4.0 * sd, "{fit} vs {truth} (σ {sd})");
        }
        assert!((m.fx / t.fx - 1.0).abs() < 2e-3 && (m.fy / t.fy - 1.0).abs() < 2e-3);
        assert!((m.distortion[0] - t.distortion[0]).abs() < 4.0 * sd.distortion[0]);
        assert_eq!(m.time_offset_s, believed.time_offset_s);
        assert!(
            fixed_deg > 0.3 && fixed_m > 0.01,
            "the believed intrinsics hardly matter"
        );
        // Within the extrinsics' targets (0.2°, 5 mm), and a fraction of the error the
        // believed intrinsics leave.
        assert!(
            joint_deg < 0.2 && joint_m < 0.005,
            "{joint_deg}° {joint_m} m"
        );
        assert!(joint_deg < 0.5 * fixed_deg && joint_m < 0.3 * fixed_m);
    }

    #[test]
    fn refining_the_intrinsics_needs_every_poses_corners() {
        let mut views = seen_through(&true_camera(), 6);
        views[3].corners_px.pop();
        let options = TargetFitOptions {
            refine_intrinsics: Some(true_camera()),
            ..TargetFitOptions::default()
        };
        let e = fit_target_extrinsics(&BOARD, &views, &truth(), &options).expect_err("47 corners");
        assert!(
            matches!(
                e,
                TargetError::NoCorners {
                    pose: 3,
                    found: 47,
                    expected: 48
                }
            ),
            "{e}"
        );
    }

    /// Over 60 seeds of [`TEN_POSES`] with 1 cm range-like noise, each laser point also
    /// turned about the tilt axis by its pose's `tilt_error(rng)` (rad): the RMS of each
    /// parameter's error over its reported σ (rx ry rz tx ty tz).
    fn z_score_rms(
        mut tilt_error: impl FnMut(&mut scanrig_core::numerics::rng::Rng) -> f64,
    ) -> [f64; 6] {
        let truth = truth();
        let seeds = 60;
        let mut z_squared = [0.0; 6];
        for seed in 0..seeds {
            let mut rng = scanrig_core::numerics::rng::Rng::seed_from(seed);
            let views: Vec<BoardView> = TEN_POSES
                .iter()
                .map(|&(d, w)| {
                    let phase = rng.uniform();
                    let mut view = view_with(d, w, phase, || 0.01 * rng.normal());
                    let tilt = RigidTransform::from_rotation_matrix(
                        &rotation([0.0, tilt_error(&mut rng), 0.0]),
                        [0.0; 3],
                    );
                    for p in view.scans.iter_mut().flatten() {
                        *p = tilt.apply(*p);
                    }
                    view
                })
                .collect();
            let fit = fit_target_extrinsics(&BOARD, &views, &truth, &TargetFitOptions::default())
                .expect("fits");
            let w = (fit.camera_from_rig.rotation() * truth.rotation().inverse()).scaled_axis();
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
        let e = fit_target_extrinsics(&BOARD, &parallel, &truth(), &TargetFitOptions::default())
            .expect_err("degenerate");
        assert!(matches!(e, TargetError::Degenerate(_)), "{e}");
    }

    #[test]
    fn too_few_poses_with_board_points_is_an_error() {
        let mut views = poses(0.002);
        views.truncate(2);
        let e = fit_target_extrinsics(&BOARD, &views, &truth(), &TargetFitOptions::default())
            .expect_err("two poses");
        assert!(
            matches!(e, TargetError::TooFewPoses { usable: 2, .. }),
            "{e}"
        );
    }
}
