//! The outer loop: which parameters the data can tell, segment-and-fit rounds, the gate, the
//! solves with parameters held when the data does not constrain them.

use std::collections::BTreeMap;

use nalgebra::Vector3;

use super::beams::{Recording, window_of};
use super::parameter::{MechanicsParameter, at_bound};
use super::problem::PlaneProblem;
use super::report::{ObservabilityWarning, PlaneReference, ScannerFit, WarningKind, report};
use super::segmentation::{Cluster, find_floor, segment};
use super::{ScannerError, ScannerOptions};
use crate::solve::{Fit, Loss, SolveError, SolveOptions, solve};
use scanrig_core::rig::ScannerMechanics;
use scanrig_devices::servo::maestro::UPDATE_PERIOD;

/// With [`ScannerOptions::walls_plumb`], planes whose normal is within this of horizontal
/// (under the round's start mechanics) are held plumb.
pub(super) const PLUMB_WITHIN_RAD: f64 = 5.0 * std::f64::consts::PI / 180.0;

/// `clusters` without the members whose residual (in σ, in the problem's order) exceeds
/// `sigmas`.
pub(super) fn gate(clusters: Vec<Cluster>, residuals: &[f64], sigmas: f64) -> Vec<Cluster> {
    let mut at = 0;
    clusters
        .into_iter()
        .map(|mut c| {
            let own = residuals.get(at..at + c.members.len()).unwrap_or(&[]);
            at += c.members.len();
            if own.len() == c.members.len() {
                c.members = c
                    .members
                    .iter()
                    .zip(own)
                    .filter(|(_, r)| r.abs() <= sigmas)
                    .map(|(o, _)| *o)
                    .collect();
            }
            c
        })
        .filter(|c| c.members.len() >= 3)
        .collect()
}

/// One round's fit.
pub(super) struct RoundFit {
    pub(super) m: ScannerMechanics,
    pub(super) fit: Fit,
    pub(super) free: Vec<MechanicsParameter>,
    pub(super) unobservable: Vec<MechanicsParameter>,
    /// Each cluster's plane at the fit.
    pub(super) planes: Vec<(Vector3<f64>, f64)>,
    /// Each residual's point-to-plane distance at the fit, m.
    pub(super) distances_m: Vec<f64>,
}

/// How close the averaging window a solve used must be to its fitted lag's, s.
pub(super) const WINDOW_TOLERANCE_S: f64 = 2e-4;

/// Solves repeated with the fitted lag's window at most (it converges in one or two: the
/// window moves the lag by a fraction of its own change).
pub(super) const MAX_WINDOW_REFITS: usize = 4;

/// Fits `free` (the planes eliminated) from `m`; a mechanics parameter the solver finds
/// undetermined, or runs to the edge of the plausible (see [`at_bound`]), is held at its
/// value in `origin` and the fit repeated.
pub(super) fn fit_round(
    data: &[Recording],
    origin: &ScannerMechanics,
    m: &ScannerMechanics,
    mut free: Vec<MechanicsParameter>,
    clusters: &[Cluster],
    options: &ScannerOptions,
) -> Result<RoundFit, ScannerError> {
    let solve_options = SolveOptions {
        loss: Loss::Cauchy {
            scale: options.cauchy_sigmas,
        },
        max_reweights: 3,
        tolerance: 1e-10,
    };
    let mut unobservable = Vec::new();
    // The servo terms first, the lever arm held: they move points by centimetres, the lever
    // arm by millimetres, and a search over both at once from a poor start can wander off.
    let servo: Vec<MechanicsParameter> = free
        .iter()
        .copied()
        .filter(|p| !matches!(p, MechanicsParameter::Dx | MechanicsParameter::Dz))
        .collect();
    let mut m = *m;
    if !servo.is_empty() && servo.len() < free.len() {
        let first = solve_free(
            (data, origin),
            &m,
            servo,
            clusters,
            &solve_options,
            &mut unobservable,
        )?;
        m = first.m;
    }
    free.retain(|p| !unobservable.contains(p));
    solve_free(
        (data, origin),
        &m,
        free,
        clusters,
        &solve_options,
        &mut unobservable,
    )
}

/// Solves for `free` from `m`; a parameter the solver finds undetermined is recorded in
/// `unobservable`, held fixed, and the fit repeated.
pub(super) fn solve_free(
    (data, origin): (&[Recording], &ScannerMechanics),
    m: &ScannerMechanics,
    mut free: Vec<MechanicsParameter>,
    clusters: &[Cluster],
    solve_options: &SolveOptions,
    unobservable: &mut Vec<MechanicsParameter>,
) -> Result<RoundFit, ScannerError> {
    let mut m = *m;
    for p in unobservable.iter() {
        *p.value_mut(&mut m) = p.value(origin);
    }
    // With the lag free: first with the command averaged over a whole update (no staircase
    // edges, so no false minimum at short lags, whatever the start lag), then with the fitted
    // lag's own window until the two agree: the same model replay uses. With the lag held its
    // window is known from the start.
    let mut window_s = if free.contains(&MechanicsParameter::ServoLag) {
        UPDATE_PERIOD.as_secs_f64()
    } else {
        window_of(&m)
    };
    let mut window_refits = 0;
    loop {
        let problem = PlaneProblem {
            data,
            clusters,
            free: free.clone(),
            fixed: m,
            start: *origin,
            window_s,
        };
        let start: Vec<f64> = free.iter().map(|p| p.value(&m)).collect();
        match solve(&problem, &start, solve_options) {
            Ok(fit) => {
                let fitted = problem.mechanics(&fit.params);
                if let Some(i) = free.iter().position(|&p| at_bound(p, &fitted, origin)) {
                    let p = free.remove(i);
                    tracing::debug!("{p} ran to the edge of the plausible: {fitted:?}");
                    unobservable.push(p);
                    m = fitted;
                    *p.value_mut(&mut m) = p.value(origin);
                    if free.is_empty() {
                        return Err(ScannerError::Solve(SolveError::Degenerate {
                            parameter: i,
                            condition: f64::INFINITY,
                        }));
                    }
                    continue;
                }
                let wanted_s = window_of(&fitted);
                if (wanted_s - window_s).abs() > WINDOW_TOLERANCE_S
                    && window_refits < MAX_WINDOW_REFITS
                {
                    window_s = wanted_s;
                    window_refits += 1;
                    m = fitted;
                    continue;
                }
                let (planes, distances_m) = problem.planes_and_distances(&fit.params);
                return Ok(RoundFit {
                    m: problem.mechanics(&fit.params),
                    planes,
                    distances_m,
                    fit,
                    free,
                    unobservable: unobservable.clone(),
                });
            }
            Err(SolveError::Degenerate { parameter, .. }) if parameter < free.len() => {
                let p = free.remove(parameter);
                unobservable.push(p);
                *p.value_mut(&mut m) = p.value(origin);
                if free.is_empty() {
                    return Err(ScannerError::Solve(SolveError::Degenerate {
                        parameter,
                        condition: f64::INFINITY,
                    }));
                }
            }
            Err(e) => return Err(e.into()),
        }
    }
}

/// Segments, fits, and reports; `data` holds every recording's beams.
pub(super) fn fit_recordings(
    data: &[Recording],
    start: &ScannerMechanics,
    options: &ScannerOptions,
    files: &str,
) -> Result<ScannerFit, ScannerError> {
    let usable = data
        .iter()
        .flat_map(|r| &r.sweeps)
        .flat_map(|s| &s.beams)
        .filter(|b| b.usable)
        .count();
    if usable == 0 {
        return Err(ScannerError::NoBeams {
            files: files.into(),
        });
    }
    let (free, mut warnings) = free_parameters(data, start, options);
    let origin = *start;
    let mut m = origin;
    let mut last: Option<(RoundFit, Vec<Cluster>)> = None;
    for _ in 0..options.rounds.max(1) {
        let clock = std::time::Instant::now();
        let mut clusters = segment(data, &m, options);
        tracing::debug!("segmented in {:.1} s", clock.elapsed().as_secs_f64());
        if clusters.is_empty() {
            return Err(ScannerError::NoPlanes {
                files: files.into(),
                min_points: options.planes.min_points,
            });
        }
        hold_references(data, &m, &mut clusters, options, files)?;
        for (k, c) in clusters.iter().enumerate() {
            tracing::debug!(
                "plane {k}: normal {:?} offset {:.3} m, {} beams, {:?}",
                c.plane.normal,
                c.plane.offset_m,
                c.members.len(),
                c.reference
            );
        }
        let first = fit_round(data, &origin, &m, free.clone(), &clusters, options)?;
        // Trim what lies off its surface by more than the gate (the foot of a box standing
        // on the floor joins the floor's segment within the inlier distance) and fit again.
        let clusters = gate(clusters, &first.fit.residuals, options.gate_sigmas);
        let round = fit_round(data, &origin, &first.m, free.clone(), &clusters, options)?;
        tracing::debug!(
            "round: mechanics {:?}, sigma {:.3}, {:.1} s, {} evaluations",
            round.m,
            round.fit.sigma,
            clock.elapsed().as_secs_f64(),
            round.fit.evaluations
        );
        m = round.m;
        last = Some((round, clusters));
    }
    let Some((round, clusters)) = last else {
        return Err(ScannerError::NoPlanes {
            files: files.into(),
            min_points: options.planes.min_points,
        });
    };
    for parameter in &round.unobservable {
        warnings.push(ObservabilityWarning {
            parameter: *parameter,
            kind: WarningKind::Unobservable,
            message: "the scene does not constrain it (the fit is degenerate in it, or runs it \
                      to the edge of the plausible: too few planes of different orientation, \
                      or an effect the model lacks); kept at its start value"
                .into(),
        });
    }
    let held = held_spread(data, &origin, &round, &clusters, options)?;
    Ok(report(data, options, round, &clusters, &held, warnings))
}

/// The parameters `data` can tell under `options`, and warnings for those it cannot (kept at
/// their values in `start`).
fn free_parameters(
    data: &[Recording],
    start: &ScannerMechanics,
    options: &ScannerOptions,
) -> (Vec<MechanicsParameter>, Vec<ObservabilityWarning>) {
    let mut warnings = Vec::new();
    // A measured joint angle has no pulse gain and no deadband: neither is fitted nor
    // warned about.
    let servo_model = !options.tilt_is_measured();
    let mut free = vec![MechanicsParameter::Dx, MechanicsParameter::Dz];
    if servo_model {
        free.push(MechanicsParameter::ServoGain);
    }
    if options.floor_level || options.walls_plumb {
        free.push(MechanicsParameter::ServoZero);
    } else {
        warnings.push(ObservabilityWarning {
            parameter: MechanicsParameter::ServoZero,
            kind: WarningKind::NotEstimated,
            message: "kept at its start value: planes alone cannot see it (it turns the whole \
                      cloud about the tilt axis, like a tilt of the rig); take the floor as \
                      level (--floor-level) to estimate it"
                .into(),
        });
    }
    let mut speeds: Vec<f64> = data
        .iter()
        .flat_map(|r| &r.sweeps)
        .map(|s| s.speed_us_per_s)
        .filter(|&s| s > 0.0)
        .collect();
    speeds.sort_by(f64::total_cmp);
    let gain0 = start.servo_gain_rad_per_us.abs();
    match (speeds.first(), speeds.last()) {
        (None, _) | (_, None) => {
            let mut unseen = vec![MechanicsParameter::ServoLag];
            if servo_model {
                unseen.push(MechanicsParameter::ServoDeadband);
            }
            for parameter in unseen {
                warnings.push(ObservabilityWarning {
                    parameter,
                    kind: WarningKind::NotEstimated,
                    message: "the tilt never moved steadily while the laser scanned (step \
                              mode?): lag and deadband cannot be seen; kept at the start value"
                        .into(),
                });
            }
        }
        // Without a deadband the lag alone shifts the angle in proportion to the speed: one
        // speed shows it.
        _ if !servo_model => free.push(MechanicsParameter::ServoLag),
        (Some(&slow), Some(&fast)) if fast < options.min_speed_ratio * slow => {
            free.push(MechanicsParameter::ServoLag);
            warnings.push(ObservabilityWarning {
                parameter: MechanicsParameter::ServoLag,
                kind: WarningKind::Inseparable,
                message: format!(
                    "all sweeps run at one speed ({:.1} deg/s): lag and deadband hysteresis \
                     are not separable (the lag shifts the angle in proportion to the speed, \
                     the deadband by a constant per direction); the deadband keeps its start \
                     value and this lag absorbs the rest (lag + Δdeadband/speed); record sweeps at two speeds",
                    (slow * gain0).to_degrees()
                ),
            });
            warnings.push(ObservabilityWarning {
                parameter: MechanicsParameter::ServoDeadband,
                kind: WarningKind::Inseparable,
                message: "not estimated: inseparable from the lag at one sweep speed; kept at \
                          its start value"
                    .into(),
            });
        }
        _ => free.extend([
            MechanicsParameter::ServoLag,
            MechanicsParameter::ServoDeadband,
        ]),
    }

    for parameter in &options.hold {
        if free.contains(parameter) {
            warnings.push(ObservabilityWarning {
                parameter: *parameter,
                kind: WarningKind::NotEstimated,
                message: "held at its start value, as asked".into(),
            });
        }
    }
    free.retain(|p| !options.hold.contains(p));
    (free, warnings)
}

/// Marks the floor of `clusters` level and the walls plumb, as `options` ask.
fn hold_references(
    data: &[Recording],
    m: &ScannerMechanics,
    clusters: &mut [Cluster],
    options: &ScannerOptions,
    files: &str,
) -> Result<(), ScannerError> {
    if options.floor_level {
        let floor = find_floor(data, m, clusters).ok_or_else(|| ScannerError::NoFloor {
            files: files.into(),
        })?;
        clusters[floor].reference = PlaneReference::Level;
    }
    if options.walls_plumb {
        for c in clusters.iter_mut() {
            if c.plane.normal[2].abs() < PLUMB_WITHIN_RAD.sin() {
                c.reference = PlaneReference::Plumb;
            }
        }
    }
    Ok(())
}

/// How uncertain a lever arm is that the fit holds at its start (measured with a ruler, or
/// taken from a drawing), m: what [`held_spread`] carries into the other parameters.
pub(super) const HELD_LEVER_ARM_SIGMA_M: f64 = 0.002;

/// The spread each estimated parameter inherits from the lever-arm terms held at their start
/// (asked to, or unobservable): the fit repeated with each moved by
/// [`HELD_LEVER_ARM_SIGMA_M`], the shifts of the others added in quadrature, by parameter.
/// A gain fitted with dx held is only as good as dx: on walls the two bend the sweep alike.
pub(super) fn held_spread(
    data: &[Recording],
    origin: &ScannerMechanics,
    round: &RoundFit,
    clusters: &[Cluster],
    options: &ScannerOptions,
) -> Result<BTreeMap<MechanicsParameter, f64>, ScannerError> {
    let mut variance: BTreeMap<MechanicsParameter, f64> = BTreeMap::new();
    for held in [MechanicsParameter::Dx, MechanicsParameter::Dz] {
        if round.free.contains(&held) {
            continue;
        }
        let (mut moved_origin, mut moved) = (*origin, round.m);
        *held.value_mut(&mut moved_origin) += HELD_LEVER_ARM_SIGMA_M;
        *held.value_mut(&mut moved) += HELD_LEVER_ARM_SIGMA_M;
        let refit = fit_round(
            data,
            &moved_origin,
            &moved,
            round.free.clone(),
            clusters,
            options,
        )?;
        for p in &round.free {
            *variance.entry(*p).or_default() += (p.value(&refit.m) - p.value(&round.m)).powi(2);
        }
    }
    Ok(variance.into_iter().map(|(p, v)| (p, v.sqrt())).collect())
}
