//! Zhang's closed-form camera calibration ("A flexible new technique for camera
//! calibration", 2000): the start that Levenberg–Marquardt refines in
//! [`super::intrinsics`].
//!
//! * [`homography`]: board plane (metres) → image (pixels) by the normalized DLT (Hartley's
//!   conditioning: centroid to the origin, mean distance √2, on both sides).
//! * [`intrinsics_from_homographies`]: every homography gives two linear constraints on
//!   B = K⁻ᵀK⁻¹ (r1 ⟂ r2 and |r1| = |r2|), plus zero skew as a third row per view; the null
//!   vector of the stacked system is B, and K follows in closed form. Views whose boards are
//!   parallel add the same constraints, which is why they cannot calibrate a camera.
//! * [`pose_from_homography`]: R and t of one view from K⁻¹H, R made orthonormal by SVD.
//!
//! Distortion is ignored here (it is zero in the closed form) and estimated by the refinement.

use nalgebra::{DMatrix, Matrix3, Rotation3, Vector3};

/// Why the closed form has no answer.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ZhangError {
    #[error("a homography needs at least 4 point pairs, got {0}")]
    TooFewPoints(usize),
    #[error("the points of a view are degenerate (collinear or repeated)")]
    DegeneratePoints,
    #[error("{0} views cannot determine the intrinsics (at least 2 with zero skew)")]
    TooFewViews(usize),
    #[error(
        "the views do not determine the intrinsics (the boards are parallel or the \
         homographies are inconsistent): {0}"
    )]
    Degenerate(&'static str),
}

/// Hartley's conditioning: translate the centroid to 0, scale the mean distance to √2.
fn conditioning(points: &[[f64; 2]]) -> Matrix3<f64> {
    let n = points.len().max(1) as f64;
    let (mx, my) = points
        .iter()
        .fold((0.0, 0.0), |(a, b), p| (a + p[0] / n, b + p[1] / n));
    let mean = points
        .iter()
        .map(|p| (p[0] - mx).hypot(p[1] - my))
        .sum::<f64>()
        / n;
    let s = if mean > 0.0 {
        std::f64::consts::SQRT_2 / mean
    } else {
        1.0
    };
    Matrix3::new(s, 0.0, -s * mx, 0.0, s, -s * my, 0.0, 0.0, 1.0)
}

/// The homography H with `image ≃ H·[x, y, 1]` from point pairs (normalized DLT), scaled to
/// H₃₃ = 1 where possible.
pub fn homography(plane: &[[f64; 2]], image: &[[f64; 2]]) -> Result<Matrix3<f64>, ZhangError> {
    let n = plane.len().min(image.len());
    if n < 4 {
        return Err(ZhangError::TooFewPoints(n));
    }
    let (tp, ti) = (conditioning(&plane[..n]), conditioning(&image[..n]));
    let apply = |t: &Matrix3<f64>, p: [f64; 2]| {
        let v = t * Vector3::new(p[0], p[1], 1.0);
        [v[0] / v[2], v[1] / v[2]]
    };
    let mut a = DMatrix::<f64>::zeros(2 * n, 9);
    for k in 0..n {
        let [x, y] = apply(&tp, plane[k]);
        let [u, v] = apply(&ti, image[k]);
        let rows = [
            [-x, -y, -1.0, 0.0, 0.0, 0.0, u * x, u * y, u],
            [0.0, 0.0, 0.0, -x, -y, -1.0, v * x, v * y, v],
        ];
        for (r, row) in rows.iter().enumerate() {
            for (c, value) in row.iter().enumerate() {
                a[(2 * k + r, c)] = *value;
            }
        }
    }
    let h = null_vector(a, 9).ok_or(ZhangError::DegeneratePoints)?;
    let hn = Matrix3::from_row_slice(h.as_slice());
    let ti_inv = ti.try_inverse().ok_or(ZhangError::DegeneratePoints)?;
    let mut out = ti_inv * hn * tp;
    let scale = if out[(2, 2)].abs() > 1e-12 {
        out[(2, 2)]
    } else {
        out.norm()
    };
    out /= scale;
    if out.iter().all(|v| v.is_finite()) {
        Ok(out)
    } else {
        Err(ZhangError::DegeneratePoints)
    }
}

/// The right singular vector of the smallest singular value of `a` (`columns` wide), `None`
/// when the null space is not one-dimensional (the two smallest singular values nearly
/// equal, relative to the largest).
fn null_vector(a: DMatrix<f64>, columns: usize) -> Option<Vec<f64>> {
    // AᵀA is small (columns²) however many rows A has.
    let ata = a.transpose() * &a;
    let eigen = ata.symmetric_eigen();
    let mut order: Vec<usize> = (0..columns).collect();
    order.sort_by(|&i, &j| eigen.eigenvalues[i].total_cmp(&eigen.eigenvalues[j]));
    let (smallest, second) = (order[0], order[1]);
    let largest = eigen.eigenvalues[order[columns - 1]]
        .abs()
        .max(f64::MIN_POSITIVE);
    if eigen.eigenvalues[second].abs() / largest < 1e-13 {
        return None;
    }
    Some(
        eigen
            .eigenvectors
            .column(smallest)
            .iter()
            .copied()
            .collect(),
    )
}

/// K (zero skew) from the homographies of at least two views.
pub fn intrinsics_from_homographies(
    homographies: &[Matrix3<f64>],
) -> Result<Matrix3<f64>, ZhangError> {
    if homographies.len() < 2 {
        return Err(ZhangError::TooFewViews(homographies.len()));
    }
    let v = |h: &Matrix3<f64>, i: usize, j: usize| {
        let (hi, hj) = (h.column(i), h.column(j));
        [
            hi[0] * hj[0],
            hi[0] * hj[1] + hi[1] * hj[0],
            hi[1] * hj[1],
            hi[2] * hj[0] + hi[0] * hj[2],
            hi[2] * hj[1] + hi[1] * hj[2],
            hi[2] * hj[2],
        ]
    };
    let mut rows: Vec<[f64; 6]> = Vec::new();
    for h in homographies {
        // Normalise each homography so every view weighs the same.
        let h = h / h.norm();
        rows.push(v(&h, 0, 1));
        let (a, b) = (v(&h, 0, 0), v(&h, 1, 1));
        rows.push(std::array::from_fn(|k| a[k] - b[k]));
    }
    // Zero skew (B12 = 0), weighted like one view's rows.
    let weight = rows
        .iter()
        .map(|r| r.iter().map(|x| x * x).sum::<f64>().sqrt())
        .sum::<f64>()
        / rows.len() as f64;
    rows.push([0.0, weight, 0.0, 0.0, 0.0, 0.0]);
    let a = DMatrix::from_fn(rows.len(), 6, |r, c| rows[r][c]);
    let b = null_vector(a, 6).ok_or(ZhangError::Degenerate("B is not unique"))?;
    let [mut b11, mut b12, mut b22, mut b13, mut b23, mut b33] =
        [b[0], b[1], b[2], b[3], b[4], b[5]];
    // B is defined up to sign: B11 > 0 for a real camera.
    if b11 < 0.0 {
        [b11, b12, b22, b13, b23, b33] = [-b11, -b12, -b22, -b13, -b23, -b33];
    }
    let den = b11 * b22 - b12 * b12;
    if den.is_nan() || den <= 0.0 || b11 <= 0.0 {
        return Err(ZhangError::Degenerate("B is not positive definite"));
    }
    let v0 = (b12 * b13 - b11 * b23) / den;
    let lambda = b33 - (b13 * b13 + v0 * (b12 * b13 - b11 * b23)) / b11;
    let alpha2 = lambda / b11;
    let beta2 = lambda * b11 / den;
    if alpha2.is_nan() || alpha2 <= 0.0 || beta2.is_nan() || beta2 <= 0.0 {
        return Err(ZhangError::Degenerate(
            "the focal lengths come out imaginary",
        ));
    }
    let (alpha, beta) = (alpha2.sqrt(), beta2.sqrt());
    let gamma = -b12 * alpha2 * beta / lambda;
    let u0 = gamma * v0 / beta - b13 * alpha2 / lambda;
    let k = Matrix3::new(alpha, 0.0, u0, 0.0, beta, v0, 0.0, 0.0, 1.0);
    if k.iter().all(|x| x.is_finite()) {
        Ok(k)
    } else {
        Err(ZhangError::Degenerate("K is not finite"))
    }
}

/// R and t (board → camera: `p_cam = R·[x, y, 0] + t`) of one view, the board in front.
pub fn pose_from_homography(
    k: &Matrix3<f64>,
    h: &Matrix3<f64>,
) -> Option<(Rotation3<f64>, Vector3<f64>)> {
    let m = k.try_inverse()? * h;
    let (c1, c2, c3) = (m.column(0), m.column(1), m.column(2));
    let mut lambda = 2.0 / (c1.norm() + c2.norm());
    if !lambda.is_finite() {
        return None;
    }
    if c3[2] * lambda < 0.0 {
        lambda = -lambda;
    }
    let r1 = c1 * lambda;
    let r2 = c2 * lambda;
    let r3 = r1.cross(&r2);
    let t = c3 * lambda;
    let approx = Matrix3::from_columns(&[r1, r2, r3]);
    let svd = approx.svd(true, true);
    let (u, v_t) = (svd.u?, svd.v_t?);
    let mut r = u * v_t;
    if r.determinant() < 0.0 {
        let mut u = u;
        u.column_mut(2).neg_mut();
        r = u * v_t;
    }
    Some((Rotation3::from_matrix_unchecked(r), t))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn k_true() -> Matrix3<f64> {
        Matrix3::new(588.2, 0.0, 372.8, 0.0, 586.9, 241.7, 0.0, 0.0, 1.0)
    }

    fn board() -> Vec<[f64; 2]> {
        (0..6)
            .flat_map(|r| (0..8).map(move |c| [c as f64 * 0.06, r as f64 * 0.06]))
            .collect()
    }

    fn poses() -> Vec<(Rotation3<f64>, Vector3<f64>)> {
        [
            ([0.3, -0.2, 0.1], [-0.2, -0.15, 1.2]),
            ([-0.4, 0.1, -0.2], [-0.1, -0.1, 1.0]),
            ([0.1, 0.5, 0.3], [-0.25, -0.2, 1.5]),
            ([-0.2, -0.4, 0.0], [-0.1, -0.05, 0.9]),
        ]
        .into_iter()
        .map(|(r, t)| (Rotation3::new(Vector3::from(r)), Vector3::from(t)))
        .collect()
    }

    fn project(k: &Matrix3<f64>, r: &Rotation3<f64>, t: &Vector3<f64>, p: [f64; 2]) -> [f64; 2] {
        let c = k * (r * Vector3::new(p[0], p[1], 0.0) + t);
        [c[0] / c[2], c[1] / c[2]]
    }

    #[test]
    fn exact_homographies_give_k_and_the_poses_exactly() {
        let k = k_true();
        let plane = board();
        let mut hs = Vec::new();
        for (r, t) in poses() {
            let image: Vec<[f64; 2]> = plane.iter().map(|&p| project(&k, &r, &t, p)).collect();
            hs.push(homography(&plane, &image).expect("homography"));
        }
        let estimated = intrinsics_from_homographies(&hs).expect("K");
        assert!((estimated - k).abs().max() < 1e-6, "{estimated}");
        for (h, (r, t)) in hs.iter().zip(poses()) {
            let (re, te) = pose_from_homography(&estimated, h).expect("pose");
            let dr = (re.matrix() - r.matrix()).norm();
            assert!(dr < 1e-8, "{dr}");
            assert!((te - t).norm() < 1e-8, "{}", (te - t).norm());
        }
    }

    #[test]
    fn parallel_boards_are_degenerate() {
        let k = k_true();
        let plane = board();
        let r = Rotation3::new(Vector3::new(0.3, -0.2, 0.0));
        let hs: Vec<Matrix3<f64>> = [[-0.2, -0.1, 1.0], [0.0, 0.0, 1.4], [-0.3, 0.1, 2.0]]
            .into_iter()
            .map(|t| {
                let t = Vector3::from(t);
                let image: Vec<[f64; 2]> = plane.iter().map(|&p| project(&k, &r, &t, p)).collect();
                homography(&plane, &image).expect("homography")
            })
            .collect();
        assert!(matches!(
            intrinsics_from_homographies(&hs),
            Err(ZhangError::Degenerate(_))
        ));
        assert!(matches!(
            intrinsics_from_homographies(&hs[..1]),
            Err(ZhangError::TooFewViews(1))
        ));
    }

    #[test]
    fn collinear_points_have_no_homography() {
        let plane: Vec<[f64; 2]> = (0..6).map(|i| [i as f64, 0.0]).collect();
        let image = plane.clone();
        assert!(homography(&plane, &image).is_err());
        assert_eq!(
            homography(&plane[..3], &image[..3]),
            Err(ZhangError::TooFewPoints(3))
        );
    }
}
