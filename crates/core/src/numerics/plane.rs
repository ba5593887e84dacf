//! Planes n·p = d and their least-squares fits: the principal axes of the points' scatter,
//! the normal along the least variance (PCA). One fit for the scanner calibration's scene
//! planes, the box corners' faces and the plane segmentation of sweeps.

use nalgebra::{Matrix3, SymmetricEigen, Vector3};

/// A plane n·p = offset with |n| = 1 and offset ≥ 0 (the normal points away from the
/// origin, so one plane has one representation).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Plane {
    pub normal: [f64; 3],
    pub offset_m: f64,
}

impl Plane {
    /// The plane with normal `normal` (any length but zero) through `point`, oriented so that
    /// the offset is ≥ 0; `None` for a zero or non-finite normal.
    pub fn through(normal: [f64; 3], point: [f64; 3]) -> Option<Plane> {
        let n = Vector3::from(normal);
        let norm = n.norm();
        if !(norm.is_finite() && norm > 0.0) {
            return None;
        }
        let n = n / norm;
        let offset = n.dot(&Vector3::from(point));
        let (n, offset) = if offset < 0.0 {
            (-n, -offset)
        } else {
            (n, offset)
        };
        Some(Plane {
            normal: n.into(),
            offset_m: offset,
        })
    }

    /// Signed distance of `point` from the plane (positive on the far side from the origin).
    pub fn distance_m(&self, point: [f64; 3]) -> f64 {
        let [a, b, c] = self.normal;
        a * point[0] + b * point[1] + c * point[2] - self.offset_m
    }

    /// The angle between the two planes' normals, in [0, π/2] (orientation ignored).
    pub fn angle_to(&self, other: &Plane) -> f64 {
        let dot: f64 = self
            .normal
            .iter()
            .zip(&other.normal)
            .map(|(a, b)| a * b)
            .sum();
        dot.abs().min(1.0).acos()
    }
}

/// The weighted centroid and covariance of a point set.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Scatter {
    pub centroid: Vector3<f64>,
    /// Σ wᵢ (pᵢ − c)(pᵢ − c)ᵀ / Σ wᵢ, m².
    pub covariance: Matrix3<f64>,
    /// Points summed.
    pub count: usize,
}

impl Scatter {
    /// The scatter of `points` (point, weight), taken in two passes (the centroid, then the
    /// covariance about it); `None` unless the weights sum to more than 0.
    pub fn of<I>(points: I) -> Option<Scatter>
    where
        I: IntoIterator<Item = ([f64; 3], f64)>,
        I::IntoIter: Clone,
    {
        let points = points.into_iter();
        let (mut total, mut count, mut sum) = (0.0, 0, Vector3::zeros());
        for (p, w) in points.clone() {
            total += w;
            count += 1;
            sum += w * Vector3::from(p);
        }
        if total.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater) {
            return None;
        }
        let centroid = sum / total;
        let mut covariance = Matrix3::zeros();
        for (p, w) in points {
            let d = Vector3::from(p) - centroid;
            covariance += w * d * d.transpose();
        }
        covariance /= total;
        Some(Scatter {
            centroid,
            covariance,
            count,
        })
    }

    /// Its principal axes, least variance first.
    pub fn principal_axes(&self) -> PrincipalAxes {
        let eigen = SymmetricEigen::new(self.covariance);
        let mut order = [0usize, 1, 2];
        order.sort_by(|&a, &b| eigen.eigenvalues[a].total_cmp(&eigen.eigenvalues[b]));
        PrincipalAxes {
            axes: order.map(|k| eigen.eigenvectors.column(k).into_owned()),
            variances_m2: order.map(|k| eigen.eigenvalues[k]),
        }
    }
}

/// The principal axes of a [`Scatter`]: unit vectors and the variance along each (m²),
/// ascending. The first axis is the least-squares plane's normal (unoriented), the first
/// variance its mean squared distance from the plane.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PrincipalAxes {
    pub axes: [Vector3<f64>; 3],
    pub variances_m2: [f64; 3],
}

impl PrincipalAxes {
    /// Whether the points span a plane: a line (or a point) has two vanishing variances.
    pub fn spans_a_plane(&self) -> bool {
        let [smallest, middle, largest] = self.variances_m2;
        middle > 1e-9 * largest.max(f64::MIN_POSITIVE) && middle > smallest
    }
}

/// The least-squares plane of `points` and the RMS distance of the points from it; `None`
/// for fewer than three points or points on a line.
pub fn fit_plane(points: &[[f64; 3]]) -> Option<(Plane, f64)> {
    if points.len() < 3 {
        return None;
    }
    let scatter = Scatter::of(points.iter().map(|&p| (p, 1.0)))?;
    let principal = scatter.principal_axes();
    if !principal.spans_a_plane() {
        return None;
    }
    let plane = Plane::through(principal.axes[0].into(), scatter.centroid.into())?;
    Some((plane, principal.variances_m2[0].max(0.0).sqrt()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fit_plane_refuses_lines_and_orients_the_normal_away_from_the_origin() {
        assert!(fit_plane(&[[0.0; 3], [1.0, 0.0, 0.0], [2.0, 0.0, 0.0]]).is_none());
        assert!(fit_plane(&[[0.0; 3]; 2]).is_none());
        let (plane, rms) = fit_plane(&[
            [0.0, 0.0, -1.0],
            [1.0, 0.0, -1.0],
            [0.0, 1.0, -1.0],
            [1.0, 1.0, -1.0],
        ])
        .expect("a plane");
        assert!((plane.normal[2] + 1.0).abs() < 1e-12 && (plane.offset_m - 1.0).abs() < 1e-12);
        assert!(rms < 1e-12);
    }

    #[test]
    fn the_scatter_weights_its_points() {
        let scatter = Scatter::of([([0.0; 3], 3.0), ([4.0, 0.0, 0.0], 1.0)]).expect("weights");
        assert!((scatter.centroid.x - 1.0).abs() < 1e-12);
        assert!((scatter.covariance[(0, 0)] - 3.0).abs() < 1e-12);
        assert!(Scatter::of([([1.0; 3], 0.0)]).is_none());
        let axes = scatter.principal_axes();
        assert!((axes.axes[2].x.abs() - 1.0).abs() < 1e-12);
    }
}
