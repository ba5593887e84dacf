//! Faces squared up into exactly orthogonal planes, and where three planes meet.

use nalgebra::{Matrix3, Vector3};

use super::faces::{FittedFace, Segment, fit_plane};
use super::{CornerKind, ExtractedCorner};
use crate::extrinsics::rotation_from_vector;
use crate::solve::{Loss, Problem, SolveOptions, solve};

/// The faces of a box meet at right angles: refits `faces` as planes with exactly orthogonal
/// normals (one shared rotation, an offset each) by Levenberg–Marquardt over their members'
/// point-to-plane distances, each face's scaled by its own RMS and under a Cauchy loss. A
/// face seen obliquely (noisy, and trimmed unevenly where it meets the next) then borrows
/// its orientation from the well-seen one — the floor, a box top.
pub(super) fn square_up(patch: &[[f64; 3]], faces: &[&Segment]) -> Option<Vec<FittedFace>> {
    let n0: Vec<Vector3<f64>> = faces
        .iter()
        .map(|f| Vector3::from(f.plane.normal))
        .collect();
    // Gram–Schmidt, keeping each normal's sign.
    let mut basis: Vec<Vector3<f64>> = Vec::new();
    for n in &n0 {
        let mut v = *n;
        for b in &basis {
            v -= v.dot(b) * b;
        }
        basis.push(v.try_normalize(1e-9)?);
    }
    let problem = SquareUp {
        faces: faces
            .iter()
            .map(|f| {
                (
                    f.members.iter().map(|&m| patch[m]).collect::<Vec<_>>(),
                    f.plane.rms_m.max(1e-4),
                )
            })
            .collect(),
        basis: basis.clone(),
    };
    let mut start = vec![0.0; 3];
    start.extend(
        faces
            .iter()
            .zip(&basis)
            .map(|(f, b)| b.dot(&Vector3::from(f.plane.centroid_m))),
    );
    let options = SolveOptions {
        loss: Loss::Cauchy { scale: 2.0 },
        ..SolveOptions::default()
    };
    let fit = solve(&problem, &start, &options).ok()?;
    let rotation = rotation_from_vector([fit.params[0], fit.params[1], fit.params[2]]);
    faces
        .iter()
        .enumerate()
        .map(|(k, f)| {
            let n = rotation * basis[k];
            let d = fit.params[3 + k];
            let refit = fit_plane(patch, &f.members)?;
            let rms = (f
                .members
                .iter()
                .map(|&m| (n.dot(&Vector3::from(patch[m])) - d).powi(2))
                .sum::<f64>()
                / f.members.len().max(1) as f64)
                .sqrt();
            Some(FittedFace {
                normal: [n[0], n[1], n[2]],
                offset_m: d,
                rms_m: rms,
                ..refit
            })
        })
        .collect()
}

/// Orthogonal planes: a rotation vector (applied to `basis`) and one offset per face.
struct SquareUp {
    /// Each face's points and their RMS (the residuals' scale).
    faces: Vec<(Vec<[f64; 3]>, f64)>,
    basis: Vec<Vector3<f64>>,
}

impl Problem for SquareUp {
    fn parameter_count(&self) -> usize {
        3 + self.faces.len()
    }

    fn residuals(&self, q: &[f64], out: &mut Vec<f64>) {
        let r = rotation_from_vector([q[0], q[1], q[2]]);
        for (k, (points, rms)) in self.faces.iter().enumerate() {
            let n = r * self.basis[k];
            out.extend(
                points
                    .iter()
                    .map(|p| (n.dot(&Vector3::from(*p)) - q[3 + k]) / rms),
            );
        }
    }
}

/// The meeting point of three planes and its covariance.
pub(super) fn intersect(planes: [FittedFace; 3]) -> Option<ExtractedCorner> {
    let n = Matrix3::from_rows(&planes.map(|p| Vector3::from(p.normal).transpose()));
    let inverse = n.try_inverse()?;
    let d = Vector3::from(planes.map(|p| p.offset_m));
    let x = inverse * d;
    if !x.iter().all(|v| v.is_finite()) {
        return None;
    }
    let position_m = [x[0], x[1], x[2]];
    let variances = Vector3::from(planes.map(|p| p.variance_at_m2(position_m)));
    let cov = inverse * Matrix3::from_diagonal(&variances) * inverse.transpose();
    Some(ExtractedCorner {
        position_m,
        covariance_m2: std::array::from_fn(|i| std::array::from_fn(|j| cov[(i, j)])),
        kind: CornerKind::ThreePlanes,
        planes: planes.to_vec(),
        seed_distance_m: 0.0,
    })
}
