//! The point-to-plane least-squares problem in the mechanics, the planes eliminated.

use std::collections::BTreeMap;

use nalgebra::Vector3;

use super::beams::{Recording, beam_direction, incidence, point, tilt};
use super::parameter::{MechanicsParameter, excess};
use super::report::PlaneReference;
use super::segmentation::Cluster;
use crate::solve::Problem;
use scanrig_core::rig::ScannerMechanics;

/// An observation under trial mechanics.
pub(super) struct FitPoint {
    pub(super) p: Vector3<f64>,
    /// Its weight in its plane's fit, 1/(σ(ρ)·|cos i|)² with the incidence at segmentation
    /// (fixed, so the plane is a smooth function of the mechanics).
    pub(super) weight: f64,
    /// σ(ρ) of the (averaged) range.
    pub(super) range_sigma_m: f64,
    /// The beam's unit direction.
    pub(super) direction: Vector3<f64>,
}

/// The point-to-plane problem in the mechanics alone (private; see the module docs): for any
/// candidate mechanics every plane (a nuisance parameter) is at its weighted least-squares
/// best — in closed form, the
/// smallest eigenvector of the points' weighted scatter, or for the level floor the mean
/// height — and the residuals are the points' distances from those planes in units of their
/// noise. This is variable projection (Golub & Pereyra): the same minimum and the same
/// mechanics covariance as fitting the planes' parameters alongside, with a six-column
/// Jacobian instead of one with three columns more per plane.
pub(super) struct PlaneProblem<'a> {
    pub(super) data: &'a [Recording],
    pub(super) clusters: &'a [Cluster],
    pub(super) free: Vec<MechanicsParameter>,
    pub(super) fixed: ScannerMechanics,
    /// The round's start, the centre of [`Self::plausible`].
    pub(super) start: ScannerMechanics,
    /// The command's averaging window, fixed for the solve (see [`solve_free`]): were it to
    /// follow the trial lag, the model would resolve more of the controller's 10 ms staircase
    /// at lags under one update, and the staircase's edges give the residuals a false minimum
    /// there (seen: lag 4 ms for a true 20 ms, deadband 13 µs for 8, one run in six).
    pub(super) window_s: f64,
}

impl PlaneProblem<'_> {
    pub(super) fn mechanics(&self, params: &[f64]) -> ScannerMechanics {
        let mut m = self.fixed;
        for (value, p) in params.iter().zip(&self.free) {
            *p.value_mut(&mut m) = *value;
        }
        m
    }

    /// Whether `m` is within what a rig like the start can be (see [`at_bound`]).
    fn plausible(&self, m: &ScannerMechanics) -> bool {
        MechanicsParameter::ALL
            .iter()
            .all(|&p| excess(p, m, &self.start) < 1.0)
    }

    /// Each cluster's points under `m`.
    fn points(&self, m: &ScannerMechanics, cluster: &Cluster) -> Vec<FitPoint> {
        cluster
            .members
            .iter()
            .map(|o| {
                let track = &self.data[o.recording].track;
                // Covered by construction (see `sweep_beams`); `tilt` clamps the lag into
                // the covered range, so the fallback is never taken.
                let (phi, _) =
                    tilt(m, self.window_s, track, &o.beam).unwrap_or((m.servo_zero_rad, 0.0));
                let across_m = o.beam.sigma_m * o.incidence;
                FitPoint {
                    p: point(m, &o.beam, phi),
                    weight: 1.0 / (across_m * across_m),
                    range_sigma_m: o.beam.sigma_m,
                    direction: beam_direction(&o.beam, phi),
                }
            })
            .collect()
    }

    /// The best plane (unit normal oriented like the cluster's, offset) of weighted points.
    fn best_plane(&self, k: usize, points: &[FitPoint]) -> (Vector3<f64>, f64) {
        let total: f64 = points
            .iter()
            .map(|f| f.weight)
            .sum::<f64>()
            .max(f64::MIN_POSITIVE);
        let reference = self.clusters[k].reference;
        if reference == PlaneReference::Level {
            let normal = Vector3::new(0.0, 0.0, -1.0);
            let offset = points.iter().map(|f| -f.p.z * f.weight).sum::<f64>() / total;
            return (normal, offset);
        }
        // Plain sums: this runs for every plane at every evaluation of the residuals.
        let mut c = [0.0; 3];
        for FitPoint { p, weight: w, .. } in points {
            c[0] += p.x * w;
            c[1] += p.y * w;
            c[2] += p.z * w;
        }
        let centroid = Vector3::new(c[0] / total, c[1] / total, c[2] / total);
        let orient = |normal: Vector3<f64>| {
            // A consistent orientation: the residuals' signs must not flip between
            // evaluations.
            let normal = if normal.dot(&Vector3::from(self.clusters[k].plane.normal)) < 0.0 {
                -normal
            } else {
                normal
            };
            (normal, normal.dot(&centroid))
        };
        let mut sums = [0.0; 6];
        for FitPoint { p, weight: w, .. } in points {
            let (x, y, z) = (p.x - centroid.x, p.y - centroid.y, p.z - centroid.z);
            sums[0] += w * x * x;
            sums[1] += w * x * y;
            sums[2] += w * x * z;
            sums[3] += w * y * y;
            sums[4] += w * y * z;
            sums[5] += w * z * z;
        }
        let scatter = nalgebra::Matrix3::new(
            sums[0], sums[1], sums[2], sums[1], sums[3], sums[4], sums[2], sums[4], sums[5],
        );
        if reference == PlaneReference::Plumb {
            // The normal in the horizontal plane: the smaller eigenvector of the horizontal
            // scatter.
            let eigen =
                nalgebra::SymmetricEigen::new(scatter.fixed_view::<2, 2>(0, 0).into_owned());
            let n = eigen.eigenvectors.column(eigen.eigenvalues.imin());
            return orient(Vector3::new(n[0], n[1], 0.0));
        }
        let eigen = nalgebra::SymmetricEigen::new(scatter);
        orient(
            eigen
                .eigenvectors
                .column(eigen.eigenvalues.imin())
                .into_owned(),
        )
    }

    /// Every cluster's best plane under `params`, and every member's signed distance from
    /// its plane (m, in the order of the residuals).
    pub(super) fn planes_and_distances(
        &self,
        params: &[f64],
    ) -> (Vec<(Vector3<f64>, f64)>, Vec<f64>) {
        let m = self.mechanics(params);
        let mut distances = Vec::new();
        let planes = self
            .clusters
            .iter()
            .enumerate()
            .map(|(k, c)| {
                let points = self.points(&m, c);
                let (normal, offset) = self.best_plane(k, &points);
                distances.extend(points.iter().map(|f| normal.dot(&f.p) - offset));
                (normal, offset)
            })
            .collect();
        (planes, distances)
    }
}

impl Problem for PlaneProblem<'_> {
    fn parameter_count(&self) -> usize {
        self.free.len()
    }

    fn residuals(&self, params: &[f64], out: &mut Vec<f64>) {
        let m = self.mechanics(params);
        if !self.plausible(&m) {
            // Far from any real rig, planarity has trivial minima (a zero gain flattens every
            // sweep into one plane): a wall of constant, large residuals keeps the search
            // near the start, where the true minimum is.
            let n: usize = self.clusters.iter().map(|c| c.members.len()).sum();
            out.extend(std::iter::repeat_n(1e3, n));
            return;
        }
        for (k, cluster) in self.clusters.iter().enumerate() {
            let points = self.points(&m, cluster);
            let (normal, offset) = self.best_plane(k, &points);
            // The distance over its own noise, σ(ρ)·|cos i| with the incidence of this
            // evaluation: that is the range residual, (ρ − ρ̂)/σ(ρ), whose derivatives hold no
            // noise. With the incidence fixed at segmentation the derivatives would carry the
            // point's range error through ∂(cos i)/∂mechanics — large at grazing incidence —
            // and, correlated with the residual, bias the fit (seen: dx 76 mm off on the
            // floor, σ 7 mm; 9 mm without range noise).
            out.extend(points.iter().map(|f| {
                (normal.dot(&f.p) - offset) / (f.range_sigma_m * incidence(&normal, &f.direction))
            }));
        }
    }

    /// The sweeps: a sweep's points share its timing (the servo record's phase, the scans'
    /// stamps), which the per-point noise does not describe.
    fn clusters(&self) -> Option<Vec<usize>> {
        let mut sweeps = BTreeMap::new();
        Some(
            self.clusters
                .iter()
                .flat_map(|c| &c.members)
                .map(|o| {
                    let next = sweeps.len();
                    *sweeps.entry((o.recording, o.sweep)).or_insert(next)
                })
                .collect(),
        )
    }

    fn derivative_step(&self, index: usize, value: f64) -> f64 {
        match self.free.get(index) {
            // The gain is ~0.0017 rad/µs: the default absolute step would be 0.06 % of it.
            Some(MechanicsParameter::ServoGain) => 1e-6 * value.abs().max(1e-4),
            _ => 1e-6 * value.abs().max(1.0),
        }
    }
}
