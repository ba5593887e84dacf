//! The faces in a patch of laser points: sequential MSAC, then exclusive re-assignment and
//! least-squares refits.

use nalgebra::Vector3;

use super::CornerOptions;
use scanrig_core::numerics::plane::Scatter;
use scanrig_core::numerics::ransac::cheapest;
use scanrig_core::numerics::rng::SplitMix64;

/// A box face's plane fitted to laser points: n·p = offset, |n| = 1 (unoriented: the
/// normal is the principal axis as fitted), with what the offset's variance at a corner
/// needs ([`numerics::plane`](scanrig_core::numerics::plane) has the plain plane).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FittedFace {
    pub normal: [f64; 3],
    pub offset_m: f64,
    pub centroid_m: [f64; 3],
    /// Inliers it was fitted to.
    pub points: usize,
    /// RMS point-to-plane distance of the inliers, m.
    pub rms_m: f64,
    /// In-plane axes and the points' variance along them (m²), for the offset's variance.
    pub(super) axes: [[f64; 3]; 2],
    pub(super) spread_m2: [f64; 2],
}

impl FittedFace {
    /// Signed distance of `p`, m.
    pub fn distance_m(&self, p: [f64; 3]) -> f64 {
        Vector3::from(self.normal).dot(&Vector3::from(p)) - self.offset_m
    }

    /// Variance (m²) of the fitted plane's position along its normal at `q`.
    pub(super) fn variance_at_m2(&self, q: [f64; 3]) -> f64 {
        let d = Vector3::from(q) - Vector3::from(self.centroid_m);
        let n = self.points.max(1) as f64;
        let lever: f64 = self
            .axes
            .iter()
            .zip(self.spread_m2)
            .map(|(a, s)| d.dot(&Vector3::from(*a)).powi(2) / s.max(1e-12))
            .sum();
        self.rms_m.powi(2) * (1.0 + lever) / n
    }
}

/// A plane and the patch points only it explains.
pub(super) struct Segment {
    pub(super) plane: FittedFace,
    pub(super) members: Vec<usize>,
}

/// Sequential RANSAC, then exclusive re-assignment and refits.
pub(super) fn segment(patch: &[[f64; 3]], band: f64, options: &CornerOptions) -> Vec<Segment> {
    let mut rng = SplitMix64::new(options.seed);
    let mut free: Vec<usize> = (0..patch.len()).collect();
    let mut planes: Vec<FittedFace> = Vec::new();
    // Sample points must span a triangle large against the noise, else the normal is noise.
    let min_area = (1.5 * band).powi(2);
    while planes.len() < options.max_planes && free.len() >= options.min_plane_points {
        // MSAC: the hypothesis with the least truncated squared distance, which prefers the
        // true face over a tilted plane that also grazes its neighbours' edge strips.
        let draw = |rng: &mut SplitMix64| {
            let s = rng.sample(free.len(), 3);
            let [p, q, r] = [s[0], s[1], s[2]].map(|i| Vector3::from(patch[free[i]]));
            let n = (q - p).cross(&(r - p));
            if n.norm() < min_area {
                return None;
            }
            let n = n.normalize();
            options.allows_face_normal(&n).then(|| (n, n.dot(&p)))
        };
        let cost = |(n, d): &(Vector3<f64>, f64)| -> f64 {
            free.iter()
                .map(|&i| {
                    (n.dot(&Vector3::from(patch[i])) - d)
                        .powi(2)
                        .min(band * band)
                })
                .sum()
        };
        let Some((_, mut plane)) = cheapest(&mut rng, options.ransac_iterations, draw, cost) else {
            break;
        };
        let mut fitted = None;
        for _ in 0..5 {
            let weights: Vec<(usize, f64)> = free
                .iter()
                .filter_map(|&i| {
                    let r = (plane.0.dot(&Vector3::from(patch[i])) - plane.1) / band;
                    (r.abs() < 1.0).then(|| (i, (1.0 - r * r).powi(2)))
                })
                .collect();
            match fit_weighted_plane(patch, &weights) {
                Some(f) => {
                    plane = (Vector3::from(f.normal), f.offset_m);
                    fitted = Some(f);
                }
                None => break,
            }
        }
        let Some(fitted) = fitted else {
            break;
        };
        let members: Vec<usize> = free
            .iter()
            .copied()
            .filter(|&i| fitted.distance_m(patch[i]).abs() < band)
            .collect();
        if members.len() < options.min_plane_points {
            break;
        }
        let mut taken = vec![false; patch.len()];
        for &i in &members {
            taken[i] = true;
        }
        free.retain(|&i| !taken[i]);
        planes.push(fitted);
    }
    // Exclusive assignment and refit. A point within the wide band of two planes (an edge
    // strip) belongs to neither; a point belongs to a plane within its own 3·rms (so a face
    // seen at grazing incidence, whose noise along its normal is small, sheds the mixed
    // returns beyond its far edge that the wide band let in).
    let mut segments = Vec::new();
    let mut own_band: Vec<f64> = vec![band; planes.len()];
    for _ in 0..4 {
        let mut members: Vec<Vec<usize>> = vec![Vec::new(); planes.len()];
        for (i, p) in patch.iter().enumerate() {
            let near: Vec<usize> = (0..planes.len())
                .filter(|&k| planes[k].distance_m(*p).abs() < band)
                .collect();
            if let [only] = near[..]
                && planes[only].distance_m(*p).abs() < own_band[only]
            {
                members[only].push(i);
            }
        }
        segments = planes
            .iter()
            .zip(members)
            .filter_map(|(_, m)| {
                (m.len() >= options.min_plane_points)
                    .then(|| fit_plane(patch, &m).map(|plane| Segment { plane, members: m }))
                    .flatten()
            })
            .collect();
        planes = segments.iter().map(|s| s.plane).collect();
        own_band = planes
            .iter()
            .map(|p| (3.0 * p.rms_m).clamp(0.003, band))
            .collect();
    }
    segments
}

/// Least-squares plane (PCA) through `patch[members]`.
pub(super) fn fit_plane(patch: &[[f64; 3]], members: &[usize]) -> Option<FittedFace> {
    let weights: Vec<(usize, f64)> = members.iter().map(|&i| (i, 1.0)).collect();
    fit_weighted_plane(patch, &weights)
}

/// Weighted least-squares plane (weighted PCA) through `patch` points `(index, weight)`.
fn fit_weighted_plane(patch: &[[f64; 3]], weights: &[(usize, f64)]) -> Option<FittedFace> {
    if weights.len() < 3 {
        return None;
    }
    let scatter = Scatter::of(weights.iter().map(|&(i, w)| (patch[i], w)))?;
    let principal = scatter.principal_axes();
    let [normal, a2, a1] = principal.axes;
    let c = scatter.centroid;
    let offset = normal.dot(&c);
    let rms = principal.variances_m2[0].max(0.0).sqrt();
    let ok = normal.iter().all(|v| v.is_finite()) && offset.is_finite();
    ok.then(|| FittedFace {
        normal: normal.into(),
        offset_m: offset,
        centroid_m: c.into(),
        points: weights.len(),
        rms_m: rms,
        axes: [a1.into(), a2.into()],
        spread_m2: [principal.variances_m2[2], principal.variances_m2[1]],
    })
}
