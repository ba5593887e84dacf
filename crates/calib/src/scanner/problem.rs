//! The point-to-plane least-squares problem in the mechanics, the planes eliminated.

use std::collections::BTreeMap;

use nalgebra::{SymmetricEigen, Vector3};

use super::beams::{Recording, beam_direction, incidence, point, tilt};
use super::parameter::{MechanicsParameter, excess};
use super::report::PlaneReference;
use super::segmentation::Cluster;
use crate::solve::Problem;
use scanrig_core::numerics::plane::Scatter;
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
    /// The command's averaging window, fixed for the solve (see
    /// [`solve_free`](super::rounds::solve_free)): were it to follow the trial lag, the model
    /// would resolve more of the controller's 10 ms staircase at lags under one update, and
    /// the staircase's edges give the residuals a false minimum there (seen: lag 4 ms for a
    /// true 20 ms, deadband 13 µs for 8, one run in six).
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

    /// Whether `m` is within what a rig like the start can be (see
    /// [`at_bound`](super::parameter::at_bound)).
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
        let segmented = &self.clusters[k].plane;
        let Some(scatter) = Scatter::of(points.iter().map(|f| (f.p.into(), f.weight))) else {
            return (Vector3::from(segmented.normal), segmented.offset_m);
        };
        let normal = if reference == PlaneReference::Plumb {
            // The normal in the horizontal plane: the smaller eigenvector of the horizontal
            // scatter.
            let eigen =
                SymmetricEigen::new(scatter.covariance.fixed_view::<2, 2>(0, 0).into_owned());
            let n = eigen.eigenvectors.column(eigen.eigenvalues.imin());
            Vector3::new(n[0], n[1], 0.0)
        } else {
            scatter.principal_axes().axes[0]
        };
        // A consistent orientation: the residuals' signs must not flip between evaluations.
        let normal = if normal.dot(&Vector3::from(segmented.normal)) < 0.0 {
            -normal
        } else {
            normal
        };
        (normal, normal.dot(&scatter.centroid))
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
