//! The joint least-squares problem of T_cam←rig: the board points' distances from their
//! planes, the sides' crossings, and with a camera the corners' reprojections.

use nalgebra::{Rotation3, Vector3};

use super::{MIN_CROSSINGS_PER_END, MIN_POINTS_PER_POSE, pose_from_params, pose_params};
use crate::board_edges::{EdgeCrossing, Outline};
use crate::intrinsics::{INTRINSICS, PER_VIEW, view_residuals};
use crate::solve::Problem;
use scanrig_core::rig::{CameraModel, RigToCamera, RigidTransform};

/// The residuals' units: each group is divided by its own, so that each weighs by what it
/// knows (the plane's and the pixels' from the last round's RMS, the edges' their step σ
/// times the factor the last round's edge residuals showed).
#[derive(Debug, Clone, Copy)]
pub(super) struct Scales {
    pub(super) plane_m: f64,
    pub(super) edge: f64,
    pub(super) pixel: f64,
}

/// The first round's pixel unit, px (a sub-pixel detector's corners).
pub(super) const FIRST_PIXEL_SCALE_PX: f64 = 0.2;
pub(super) const MIN_PIXEL_SCALE_PX: f64 = 0.01;

/// An edge crossing with the pose it belongs to.
pub(super) struct EdgeTerm {
    pub(super) pose: usize,
    pub(super) crossing: EdgeCrossing,
}

/// The camera's side of a joint refinement.
pub(super) struct CameraTerms {
    pub(super) object: Vec<[f64; 2]>,
    /// Per pose, its frame's detected corners in `object`'s order.
    pub(super) corners_px: Vec<Vec<[f64; 2]>>,
}

/// A solve's residuals back in their units.
pub(super) struct Residuals {
    pub(super) planes_m: Vec<f64>,
    pub(super) edges_m: Vec<f64>,
    /// u, v per corner per pose.
    pub(super) pixels_px: Vec<f64>,
}

/// Point-to-plane and edge residuals of all poses, and with a camera the corners'
/// reprojections. Parameters: a small change of the start estimate (rotation vector ω
/// applied before the start rotation, translation change δt); with edges, the sides'
/// offset from the pattern; with a camera, its intrinsics (fx fy cx cy k1 k2 p1 p2 k3) and
/// every board pose (rotation vector, translation), which otherwise stay as given.
pub(super) struct TargetProblem {
    pub(super) start: RigToCamera,
    /// Each laser point on the board, with its pose.
    pub(super) points: Vec<([f64; 3], usize)>,
    pub(super) per_pose: Vec<usize>,
    /// Empty unless both ends of each axis' crossings are seen enough to tell the sides'
    /// offset from a shift of the board ([`MIN_CROSSINGS_PER_END`]).
    pub(super) edges: Vec<EdgeTerm>,
    /// T_cam←board per pose (the start, when refined).
    pub(super) camera_from_board: Vec<RigidTransform>,
    pub(super) outline: Outline,
    pub(super) scales: Scales,
    pub(super) camera: Option<CameraTerms>,
}

impl TargetProblem {
    pub(super) fn new(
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
    pub(super) fn offset_at(&self) -> Option<usize> {
        (!self.edges.is_empty()).then_some(6)
    }

    pub(super) fn intrinsics_at(&self) -> usize {
        6 + usize::from(self.offset_at().is_some())
    }

    pub(super) fn pose_at(&self, pose: usize) -> usize {
        self.intrinsics_at() + INTRINSICS + PER_VIEW * pose
    }

    pub(super) fn start_params(
        &self,
        edge_offset_m: f64,
        camera: Option<&CameraModel>,
    ) -> Vec<f64> {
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

    pub(super) fn edges_per_pose(&self, poses: usize) -> Vec<usize> {
        let mut counts = vec![0; poses];
        for e in &self.edges {
            counts[e.pose] += 1;
        }
        counts
    }

    /// `residuals` (in the fit's units) back in their own.
    pub(super) fn residuals_in_units(&self, residuals: &[f64]) -> Residuals {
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
    pub(super) fn transform(&self, params: &[f64]) -> RigToCamera {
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
