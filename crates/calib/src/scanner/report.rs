//! What the fit found, what it could not tell, and the `[estimation.scanner]` table.

use std::collections::BTreeMap;

use super::beams::Recording;
use super::parameter::MechanicsParameter;
use super::rounds::{HELD_LEVER_ARM_SIGMA_M, RoundFit};
use super::segmentation::Cluster;
use super::{METHOD, ScannerOptions};
use crate::stats::residual_stats;
use scanrig_core::numerics::stats::median;
use scanrig_core::rig::{Estimation, InputFile, Residuals, ScannerMechanics, rfc3339_utc};
use scanrig_devices::servo::maestro::UPDATE_PERIOD;

/// Why a parameter is not (well) determined.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum WarningKind {
    /// Left at its start value by choice (no reference given).
    NotEstimated,
    /// Indistinguishable from another parameter on this data.
    Inseparable,
    /// The solver found it undetermined; left at its start value.
    Unobservable,
    /// Estimated, but with a standard deviation above [`ScannerOptions::weak`].
    Weak,
}

/// Something the data could not tell.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct ObservabilityWarning {
    pub parameter: MechanicsParameter,
    pub kind: WarningKind,
    pub message: String,
}

impl std::fmt::Display for ObservabilityWarning {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}: {}", self.parameter, self.message)
    }
}

/// A plane of the scene as fitted with the mechanics.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct FittedPlane {
    /// n·p = offset in the rig frame, |n| = 1.
    pub normal: [f64; 3],
    pub offset_m: f64,
    /// Beams of it in the fit.
    pub beams: usize,
    /// RMS point-to-plane distance, m.
    pub rms_m: f64,
    /// What the fit assumed of its orientation.
    pub reference: PlaneReference,
}

/// What a plane's orientation is held to in the fit.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum PlaneReference {
    /// Free: only planarity.
    Free,
    /// The floor, held level (normal along −z): [`ScannerOptions::floor_level`].
    Level,
    /// Held plumb (normal horizontal): [`ScannerOptions::walls_plumb`].
    Plumb,
}

/// The result of `calibrate_scanner`.
#[derive(Debug, Clone)]
pub struct ScannerFit {
    /// The estimate; parameters not estimated keep their start values.
    pub mechanics: ScannerMechanics,
    /// The parameters estimated, in [`MechanicsParameter::ALL`] order.
    pub estimated: Vec<MechanicsParameter>,
    /// One standard deviation of each estimated parameter, by [`MechanicsParameter::name`].
    pub std_dev: BTreeMap<String, f64>,
    /// Point-to-plane distances of the fit's points (runs of up to
    /// [`ScannerOptions::block_beams`] beams averaged), m.
    pub residuals: Residuals,
    /// The same among the points the robust loss kept at half weight or more, m.
    pub inlier_rms_m: f64,
    pub planes: Vec<FittedPlane>,
    /// The nodding speeds seen (median per recording), °/s of the fitted gain; 0 for a
    /// recording that stands still while it scans (step mode).
    pub speeds_deg_per_s: Vec<f64>,
    /// Sweeps used.
    pub sweeps: usize,
    /// Beams in the final fit.
    pub beams: usize,
    /// Points they were averaged into (runs of neighbouring beams of one scan).
    pub points: usize,
    pub warnings: Vec<ObservabilityWarning>,
}

impl ScannerFit {
    /// The `[estimation.scanner]` table: this fit from `inputs`, dated now.
    pub fn estimation(&self, inputs: Vec<InputFile>) -> Estimation {
        let mut notes = format!(
            "{} beams on {} planes from {} sweeps; nodding speeds {:?} deg/s; deadband {:.2} us",
            self.beams,
            self.planes.len(),
            self.sweeps,
            self.speeds_deg_per_s
                .iter()
                .map(|s| (s * 10.0).round() / 10.0)
                .collect::<Vec<_>>(),
            self.mechanics.servo_deadband_us,
        );
        for w in &self.warnings {
            notes.push_str("; ");
            notes.push_str(&w.to_string());
        }
        Estimation {
            method: METHOD.into(),
            date: rfc3339_utc(std::time::SystemTime::now()),
            notes,
            inputs,
            residuals: self.residuals.clone(),
            std_dev: self.std_dev.clone(),
        }
    }
}

/// The slowest recording's typical interval between servo polls, s.
pub(super) fn slowest_poll_s(data: &[Recording]) -> f64 {
    data.iter()
        .map(|r| r.track.median_interval_s())
        .fold(0.0, f64::max)
}

/// How much of the lag the polls' phase leaves open, s: polled every Δ, a step of the
/// controller's output (every update T) is known only to within min(Δ, T) — a uniform
/// spread, σ = min(Δ, T)/√12. 0 when polled at least five times per update, where the
/// interpolation resolves the steps.
pub(super) fn poll_phase_window_s(data: &[Recording]) -> f64 {
    let update_s = UPDATE_PERIOD.as_secs_f64();
    let poll_s = slowest_poll_s(data);
    if poll_s * 5.0 <= update_s {
        return 0.0;
    }
    poll_s.min(update_s)
}

/// The report of the final `round` on `clusters`, with `warnings` so far and the spread
/// `held` lever-arm terms leave in the others ([`super::rounds`]).
pub(super) fn report(
    data: &[Recording],
    options: &ScannerOptions,
    round: RoundFit,
    clusters: &[Cluster],
    held: &BTreeMap<MechanicsParameter, f64>,
    mut warnings: Vec<ObservabilityWarning>,
) -> ScannerFit {
    let m = round.m;
    let std_dev = std_devs(data, options, &round, held, &mut warnings);
    let metres = &round.distances_m;
    let inliers: Vec<f64> = metres
        .iter()
        .zip(&round.fit.weights)
        .filter(|(_, w)| **w >= 0.5)
        .map(|(r, _)| *r)
        .collect();
    let planes = fitted_planes(&round, clusters);
    let speeds_deg = speeds_deg_per_s(data, m.servo_gain_rad_per_us);
    let mechanics = ScannerMechanics {
        servo_lag_s: m.servo_lag_s.max(0.0),
        servo_deadband_us: m.servo_deadband_us.max(0.0),
        ..m
    };
    ScannerFit {
        mechanics,
        estimated: MechanicsParameter::ALL
            .into_iter()
            .filter(|p| round.free.contains(p))
            .collect(),
        std_dev,
        residuals: residual_stats(metres, "m"),
        inlier_rms_m: residual_stats(&inliers, "m").rms,
        planes,
        speeds_deg_per_s: speeds_deg,
        sweeps: data.iter().map(|r| r.sweeps.len()).sum(),
        beams: clusters
            .iter()
            .flat_map(|c| &c.members)
            .map(|o| o.count)
            .sum(),
        points: metres.len(),
        warnings,
    }
}

/// Each estimated parameter's standard deviation, by name: the fit's, with the spread the
/// `held` terms leave and, for the lag, the polls' phase; warnings for the weak ones.
fn std_devs(
    data: &[Recording],
    options: &ScannerOptions,
    round: &RoundFit,
    held: &BTreeMap<MechanicsParameter, f64>,
    warnings: &mut Vec<ObservabilityWarning>,
) -> BTreeMap<String, f64> {
    let sd = round.fit.std_dev();
    // A measured joint angle is interpolated between its samples; there is no controller
    // output stepping unseen between them.
    let poll_phase_window_s = if options.tilt_is_measured() {
        0.0
    } else {
        poll_phase_window_s(data)
    };
    let poll_phase_s = poll_phase_window_s / 12_f64.sqrt();
    let mut std_dev = BTreeMap::new();
    for (i, parameter) in round.free.iter().enumerate() {
        let inherited = held.get(parameter).copied().unwrap_or(0.0);
        let mut sigma = sd[i].hypot(inherited);
        if *parameter == MechanicsParameter::ServoLag && poll_phase_s > 0.0 {
            sigma = sigma.hypot(poll_phase_s);
            if poll_phase_s > options.weak.lag_s {
                warnings.push(ObservabilityWarning {
                    parameter: *parameter,
                    kind: WarningKind::Weak,
                    message: format!(
                        "the servo was polled only every {:.1} ms: the record cannot tell when \
                         within that the controller stepped its output (every {:.0} ms), so the \
                         lag carries the polls' unknown phase, ±{:.1} ms (σ {:.1} ms, in its \
                         standard deviation); record calibration sessions with [servo] \
                         poll_hz = 1000",
                        slowest_poll_s(data) * 1e3,
                        UPDATE_PERIOD.as_secs_f64() * 1e3,
                        poll_phase_window_s / 2.0 * 1e3,
                        poll_phase_s * 1e3,
                    ),
                });
            }
        }
        std_dev.insert(parameter.name().to_string(), sigma);
        let limit = options.weak.limit(*parameter, &round.m);
        if sigma > limit {
            warnings.push(ObservabilityWarning {
                parameter: *parameter,
                kind: WarningKind::Weak,
                message: format!(
                    "weakly constrained: standard deviation {sigma:.3e} exceeds {limit:.3e}{}; \
                     more planes of different orientation, or more sweeps, would pin it down",
                    if inherited > 0.0 {
                        format!(
                            " ({inherited:.3e} of it from the lever arm held at its start, \
                             taken as good to {:.0} mm)",
                            HELD_LEVER_ARM_SIGMA_M * 1e3
                        )
                    } else {
                        String::new()
                    }
                ),
            });
        }
    }
    std_dev
}

/// The planes of `round` with their beams, their RMS distance and their reference.
fn fitted_planes(round: &RoundFit, clusters: &[Cluster]) -> Vec<FittedPlane> {
    // The residuals come cluster by cluster, member by member (see `PlaneProblem`).
    let order: Vec<usize> = clusters
        .iter()
        .enumerate()
        .flat_map(|(k, c)| std::iter::repeat_n(k, c.members.len()))
        .collect();
    let metres = &round.distances_m;
    round
        .planes
        .iter()
        .enumerate()
        .map(|(k, (normal, offset))| {
            let own: Vec<f64> = metres
                .iter()
                .zip(&order)
                .filter(|&(_, &plane)| plane == k)
                .map(|(r, _)| *r)
                .collect();
            FittedPlane {
                normal: (*normal).into(),
                offset_m: *offset,
                beams: clusters[k].members.iter().map(|o| o.count).sum(),
                rms_m: residual_stats(&own, "m").rms,
                reference: clusters[k].reference,
            }
        })
        .collect()
}

/// The nodding speed of each recording (median of its sweeps'), °/s under `gain`, to
/// 0.01°/s; 0 for one that never moves steadily.
fn speeds_deg_per_s(data: &[Recording], gain: f64) -> Vec<f64> {
    let mut speeds_deg: Vec<f64> = data
        .iter()
        .map(|r| {
            let mut s: Vec<f64> = r
                .sweeps
                .iter()
                .map(|s| s.speed_us_per_s)
                .filter(|&s| s > 0.0)
                .collect();
            median(&mut s).map_or(0.0, |s| (s * gain.abs()).to_degrees())
        })
        .collect();
    speeds_deg
        .iter_mut()
        .for_each(|s| *s = (*s * 100.0).round() / 100.0);
    speeds_deg
}
