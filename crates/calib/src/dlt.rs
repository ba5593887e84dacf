//! Extrinsics when the intrinsics are unknown: the full 3×4 projection P ~ K·[R | t] by
//! Hartley-normalised DLT, decomposed into K (with skew), R and t, then refined by
//! Levenberg–Marquardt over (fx, fy, cx, cy, skew, rotation, translation) with a Huber loss.
//!
//! There is no lens distortion in this model: on a real lens the errors at the image's edges
//! grow, and the K it reports is an approximation fitted to the pairs, not a calibration of
//! the camera. Calibrate intrinsics from a checkerboard and pass them (`--intrinsics`) for the
//! full model ([`super::pnp`]). The linear step needs ≥ 6 points not all in one plane (a
//! plane has a family of projections that fit it exactly).
//!
//! [`linear_projection`] is shared with [`super::pnp`], which runs it on undistorted,
//! normalised image coordinates to get its closed-form start.

use nalgebra::{DMatrix, Matrix3, Matrix3x4, Vector3};

use super::extrinsics::{
    COLLINEAR_RATIO, ExtrinsicsError, FitQuality, PLANAR_RATIO, leave_one_out,
    rotation_from_vector, spread,
};
use super::pairs::Correspondence;
use super::{Loss, Problem, SolveOptions, solve};
use scanrig_core::rig::{CameraModel, RigToCamera, RigidTransform};

/// The fewest correspondences [`fit_projection`] takes: DLT's 11 unknowns need ≥ 6 points, and
/// one more leaves a residual degree of freedom for σ.
pub const DLT_MIN_POINTS: usize = 7;

const MODEL: &str = "the projection (DLT)";

/// Standard deviations of a projection fit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ProjectionStdDev {
    pub fx: f64,
    pub fy: f64,
    pub cx: f64,
    pub cy: f64,
    pub skew: f64,
    /// About the camera's x, y, z axes, degrees (a small rotation applied after R).
    pub rotation_deg: [f64; 3],
    pub translation_m: [f64; 3],
}

/// A fitted projection.
#[derive(Debug, Clone, PartialEq)]
pub struct ProjectionFit {
    /// fx, fy, cx, cy from the decomposition (image size as given, no distortion).
    pub camera: CameraModel,
    /// K's skew term (px); a real sensor has ≈ 0, so a large value flags bad pairs.
    pub skew: f64,
    pub camera_from_rig: RigToCamera,
    /// P = K·[R | t], scaled so ‖P₃,₁..₃‖ = 1 (the third row gives depth in metres).
    pub projection: [[f64; 4]; 3],
    pub std_dev: ProjectionStdDev,
    /// Covariance of (fx, fy, cx, cy, skew, ω₁..₃ in rad, t₁..₃ in m).
    pub covariance: DMatrix<f64>,
    /// Huber weight of each point (1 = fully trusted).
    pub weights: Vec<f64>,
    pub quality: FitQuality,
}

/// Fits P to `pairs` (see the module docs); `image_size` (width, height) goes into the
/// returned camera.
pub fn fit_projection(
    pairs: &[Correspondence],
    image_size: [u32; 2],
    loss: Loss,
) -> Result<ProjectionFit, ExtrinsicsError> {
    if pairs.len() < DLT_MIN_POINTS {
        return Err(ExtrinsicsError::TooFewPoints {
            model: MODEL,
            needed: DLT_MIN_POINTS,
            got: pairs.len(),
        });
    }
    let points: Vec<[f64; 3]> = pairs.iter().map(|p| p.point_m).collect();
    let [s1, s2, s3] = spread(&points);
    if s2 < COLLINEAR_RATIO * s1 || s3 < PLANAR_RATIO * s1 {
        return Err(ExtrinsicsError::Degenerate {
            model: MODEL,
            reason: "the 3D points lie in one plane (or on a line); a projection with unknown \
                     intrinsics needs points at different depths off any single plane — or \
                     pass --intrinsics"
                .into(),
        });
    }
    let pixels: Vec<[f64; 2]> = pairs.iter().map(|p| p.pixel).collect();
    let p = linear_projection(&points, &pixels).ok_or_else(|| ExtrinsicsError::Degenerate {
        model: MODEL,
        reason: "the linear system has no unique solution".into(),
    })?;
    let (k, r, t) = decompose(&p).ok_or_else(|| ExtrinsicsError::Degenerate {
        model: MODEL,
        reason: "the projection does not decompose into a camera".into(),
    })?;
    let problem = ProjectionProblem {
        pairs: pairs.to_vec(),
        r0: r,
    };
    let start = [
        k[(0, 0)],
        k[(1, 1)],
        k[(0, 2)],
        k[(1, 2)],
        k[(0, 1)],
        0.0,
        0.0,
        0.0,
        t[0],
        t[1],
        t[2],
    ];
    if let Some(index) = (0..pairs.len()).find(|&i| problem.depth(&start, i) <= 0.0) {
        return Err(ExtrinsicsError::BehindCamera {
            model: MODEL,
            index,
        });
    }
    let options = SolveOptions {
        loss,
        ..SolveOptions::default()
    };
    let fit = solve(&problem, &start, &options).map_err(|source| ExtrinsicsError::Solve {
        model: MODEL,
        source,
    })?;
    let errors_px = fit.group_norms(2);
    let loo = leave_one_out(pairs.len(), |i| {
        let mut rest = problem.pairs.clone();
        let held = rest.remove(i);
        let sub = ProjectionProblem {
            pairs: rest,
            r0: problem.r0,
        };
        let f = solve(&sub, &fit.params, &options).ok()?;
        let one = ProjectionProblem {
            pairs: vec![held],
            r0: problem.r0,
        };
        let mut out = Vec::new();
        one.residuals(&f.params, &mut out);
        Some(out.first()?.hypot(*out.get(1)?))
    });
    let q = &fit.params;
    let rotation = problem.rotation(q);
    let camera_from_rig = to_transform(&rotation, [q[8], q[9], q[10]]);
    let sd = fit.std_dev();
    let kf = Matrix3::new(q[0], q[4], q[2], 0.0, q[1], q[3], 0.0, 0.0, 1.0);
    let mut rt = Matrix3x4::zeros();
    rt.fixed_view_mut::<3, 3>(0, 0).copy_from(&rotation);
    rt.set_column(3, &Vector3::new(q[8], q[9], q[10]));
    let projection = kf * rt;
    Ok(ProjectionFit {
        camera: CameraModel {
            width: image_size[0],
            height: image_size[1],
            fx: q[0],
            fy: q[1],
            cx: q[2],
            cy: q[3],
            distortion: [0.0; 5],
            ..CameraModel::nominal()
        },
        skew: q[4],
        camera_from_rig,
        projection: std::array::from_fn(|r| std::array::from_fn(|c| projection[(r, c)])),
        std_dev: ProjectionStdDev {
            fx: sd[0],
            fy: sd[1],
            cx: sd[2],
            cy: sd[3],
            skew: sd[4],
            rotation_deg: [sd[5], sd[6], sd[7]].map(f64::to_degrees),
            translation_m: [sd[8], sd[9], sd[10]],
        },
        covariance: fit.covariance.clone(),
        weights: fit.weights.clone(),
        quality: FitQuality::new(errors_px, loo),
    })
}

/// The rigid transform of a rotation matrix and translation.
pub(crate) fn to_transform(r: &Matrix3<f64>, t: [f64; 3]) -> RigidTransform {
    let rows: [[f64; 3]; 3] = std::array::from_fn(|i| std::array::from_fn(|j| r[(i, j)]));
    RigidTransform::from_rotation_matrix(&rows, t)
}

/// (fx, fy, cx, cy, skew, ω, t) → pixel residuals, no distortion.
struct ProjectionProblem {
    pairs: Vec<Correspondence>,
    r0: Matrix3<f64>,
}

impl ProjectionProblem {
    fn rotation(&self, q: &[f64]) -> Matrix3<f64> {
        rotation_from_vector([q[5], q[6], q[7]]) * self.r0
    }

    fn depth(&self, q: &[f64], i: usize) -> f64 {
        let x = Vector3::from(self.pairs[i].point_m);
        (self.rotation(q) * x)[2] + q[10]
    }
}

/// The residual of a point behind the camera: large and finite so LM backs off.
const BEHIND_PX: f64 = 1e4;

impl Problem for ProjectionProblem {
    fn parameter_count(&self) -> usize {
        11
    }

    fn group_size(&self) -> usize {
        2
    }

    fn residuals(&self, q: &[f64], out: &mut Vec<f64>) {
        let r = self.rotation(q);
        let t = Vector3::new(q[8], q[9], q[10]);
        for p in &self.pairs {
            let c = r * Vector3::from(p.point_m) + t;
            if c[2] <= 0.0 {
                out.extend([BEHIND_PX, BEHIND_PX]);
                continue;
            }
            let (x, y) = (c[0] / c[2], c[1] / c[2]);
            out.push(q[0] * x + q[4] * y + q[2] - p.pixel[0]);
            out.push(q[1] * y + q[3] - p.pixel[1]);
        }
    }
}

/// Hartley's similarity normalisation of 2D points: centroid to the origin, mean distance √2.
fn normalize_2d(points: &[[f64; 2]]) -> Matrix3<f64> {
    let n = points.len().max(1) as f64;
    let c = points
        .iter()
        .fold([0.0; 2], |a, p| [a[0] + p[0] / n, a[1] + p[1] / n]);
    let mean = points
        .iter()
        .map(|p| (p[0] - c[0]).hypot(p[1] - c[1]))
        .sum::<f64>()
        / n;
    let s = if mean > 0.0 {
        std::f64::consts::SQRT_2 / mean
    } else {
        1.0
    };
    Matrix3::new(s, 0.0, -s * c[0], 0.0, s, -s * c[1], 0.0, 0.0, 1.0)
}

/// The 3D counterpart: centroid to the origin, mean distance √3.
fn normalize_3d(points: &[[f64; 3]]) -> nalgebra::Matrix4<f64> {
    let n = points.len().max(1) as f64;
    let mut c = [0.0; 3];
    for p in points {
        for k in 0..3 {
            c[k] += p[k] / n;
        }
    }
    let mean = points
        .iter()
        .map(|p| ((p[0] - c[0]).powi(2) + (p[1] - c[1]).powi(2) + (p[2] - c[2]).powi(2)).sqrt())
        .sum::<f64>()
        / n;
    let s = if mean > 0.0 { 3f64.sqrt() / mean } else { 1.0 };
    nalgebra::Matrix4::new(
        s,
        0.0,
        0.0,
        -s * c[0],
        0.0,
        s,
        0.0,
        -s * c[1],
        0.0,
        0.0,
        s,
        -s * c[2],
        0.0,
        0.0,
        0.0,
        1.0,
    )
}

/// The null vector of `a` (the right singular vector of its smallest singular value), padded
/// with zero rows when `a` has fewer rows than columns.
pub(crate) fn null_vector(a: DMatrix<f64>) -> Option<nalgebra::DVector<f64>> {
    let cols = a.ncols();
    let a = if a.nrows() < cols {
        a.resize_vertically(cols, 0.0)
    } else {
        a
    };
    let svd = a.svd(false, true);
    let v_t = svd.v_t?;
    let (index, _) = svd
        .singular_values
        .iter()
        .enumerate()
        .min_by(|x, y| x.1.total_cmp(y.1))?;
    let v = v_t.row(index).transpose();
    v.iter().all(|x| x.is_finite()).then_some(v)
}

/// Normalised DLT: the 3×4 P (up to scale) with `pixels[i] ~ P·[points[i]; 1]`, at least 6
/// points off any plane. `None` when the system is degenerate.
pub fn linear_projection(points: &[[f64; 3]], pixels: &[[f64; 2]]) -> Option<Matrix3x4<f64>> {
    if points.len() < 6 || points.len() != pixels.len() {
        return None;
    }
    let t3 = normalize_3d(points);
    let t2 = normalize_2d(pixels);
    let mut a = DMatrix::zeros(2 * points.len(), 12);
    for (i, (p, uv)) in points.iter().zip(pixels).enumerate() {
        let x = t3 * nalgebra::Vector4::new(p[0], p[1], p[2], 1.0);
        let m = t2 * Vector3::new(uv[0], uv[1], 1.0);
        let (u, v, w) = (m[0], m[1], m[2]);
        for k in 0..4 {
            a[(2 * i, 4 + k)] = -w * x[k];
            a[(2 * i, 8 + k)] = v * x[k];
            a[(2 * i + 1, k)] = w * x[k];
            a[(2 * i + 1, 8 + k)] = -u * x[k];
        }
    }
    let h = null_vector(a)?;
    let pn = Matrix3x4::from_fn(|r, c| h[4 * r + c]);
    let p = t2.try_inverse()? * pn * t3;
    let scale = p.fixed_view::<1, 3>(2, 0).norm();
    (scale > 0.0 && scale.is_finite()).then(|| p / scale)
}

/// P = K·[R | t] with K upper triangular, positive diagonal, K₃₃ = 1, det R = +1 (RQ by a
/// flipped QR). `None` for a P whose left 3×3 is singular.
pub(crate) fn decompose(p: &Matrix3x4<f64>) -> Option<(Matrix3<f64>, Matrix3<f64>, [f64; 3])> {
    let mut p = *p;
    let mut m: Matrix3<f64> = p.fixed_view::<3, 3>(0, 0).into_owned();
    if m.determinant() < 0.0 {
        p = -p;
        m = -m;
    }
    if m.determinant().abs() < f64::MIN_POSITIVE {
        return None;
    }
    let flip = Matrix3::new(0.0, 0.0, 1.0, 0.0, 1.0, 0.0, 1.0, 0.0, 0.0);
    let qr = (flip * m).transpose().qr();
    let (q, r) = (qr.q(), qr.r());
    let mut k = flip * r.transpose() * flip;
    let mut rot = flip * q.transpose();
    let d = Matrix3::from_diagonal(&Vector3::from_fn(
        |i, _| {
            if k[(i, i)] < 0.0 { -1.0 } else { 1.0 }
        },
    ));
    k *= d;
    rot = d * rot;
    if rot.determinant() < 0.0 {
        return None;
    }
    let t = k.try_inverse()? * p.column(3);
    let k = k / k[(2, 2)];
    Some((k, rot, [t[0], t[1], t[2]]))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::extrinsics::rotation_from_vector;

    pub(crate) fn scene_points() -> Vec<[f64; 3]> {
        (0..20)
            .map(|i| {
                let t = f64::from(i);
                [
                    1.5 + 0.1 * t,
                    0.9 * (0.7 * t).sin(),
                    -0.5 + 0.5 * (1.3 * t).cos().abs(),
                ]
            })
            .collect()
    }

    fn truth() -> (Matrix3<f64>, Matrix3<f64>, Vector3<f64>) {
        let k = Matrix3::new(580.0, 0.0, 370.0, 0.0, 585.0, 240.0, 0.0, 0.0, 1.0);
        let nominal = Matrix3::new(0.0, -1.0, 0.0, 0.0, 0.0, -1.0, 1.0, 0.0, 0.0);
        let r = rotation_from_vector([0.01, -0.02, 0.015]) * nominal;
        (k, r, Vector3::new(0.01, 0.1, 0.02))
    }

    fn pairs() -> Vec<Correspondence> {
        let (k, r, t) = truth();
        scene_points()
            .into_iter()
            .map(|p| {
                let c = k * (r * Vector3::from(p) + t);
                Correspondence {
                    point_m: p,
                    pixel: [c[0] / c[2], c[1] / c[2]],
                }
            })
            .collect()
    }

    #[test]
    fn recovers_an_exact_projection() {
        let fit = fit_projection(&pairs(), [752, 480], Loss::Squared).expect("fit");
        let (k, r, t) = truth();
        assert!(
            (fit.camera.fx - k[(0, 0)]).abs() < 1e-6,
            "{}",
            fit.camera.fx
        );
        assert!((fit.camera.cy - k[(1, 2)]).abs() < 1e-6);
        assert!(fit.skew.abs() < 1e-6);
        let want = to_transform(&r, [t[0], t[1], t[2]]);
        for (a, b) in fit
            .camera_from_rig
            .translation_m
            .iter()
            .zip(want.translation_m)
        {
            assert!((a - b).abs() < 1e-9);
        }
        for (a, b) in fit
            .camera_from_rig
            .rotation_xyzw
            .iter()
            .zip(want.rotation_xyzw)
        {
            assert!((a - b).abs() < 1e-9);
        }
        assert!(fit.quality.residuals.max < 1e-6 && fit.quality.loo.max < 1e-5);
    }

    #[test]
    fn decomposition_inverts_composition() {
        let (k, r, t) = truth();
        let mut p = Matrix3x4::zeros();
        p.fixed_view_mut::<3, 3>(0, 0).copy_from(&(k * r));
        p.set_column(3, &(k * t));
        let (k2, r2, t2) = decompose(&(-2.5 * p)).expect("camera");
        assert!((k2 - k).norm() < 1e-9 && (r2 - r).norm() < 1e-12);
        assert!((Vector3::from(t2) - t).norm() < 1e-12);
    }

    #[test]
    fn coplanar_points_are_degenerate() {
        let mut pairs = pairs();
        for p in &mut pairs {
            p.point_m[0] = 2.0;
        }
        let e = fit_projection(&pairs, [752, 480], Loss::Squared).expect_err("planar");
        assert!(e.to_string().contains("one plane"), "{e}");
        assert!(matches!(
            fit_projection(&pairs[..6], [752, 480], Loss::Squared),
            Err(ExtrinsicsError::TooFewPoints {
                needed: 7,
                got: 6,
                ..
            })
        ));
    }
}
