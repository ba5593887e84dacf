//! The fit on synthetic recordings of a known room.

use nalgebra::Vector3;

use super::beams::{MAX_POLL_GAP_S, Recording, sweep_beams};
use super::rounds::fit_recordings;
use super::*;
use crate::planes::Plane;
use scanrig_core::rig::CENTRE_PULSE_US;
use scanrig_sweep::command::CommandTrack;
use scanrig_sweep::{RangeNoise, RawBeam, RawSweep};

/// Planes of a synthetic room (n·p = d): floor, back wall, side walls, a slanted panel.
fn room() -> Vec<Plane> {
    let n = |v: [f64; 3]| Vector3::from(v).normalize().into();
    vec![
        Plane {
            normal: [0.0, 0.0, -1.0],
            offset_m: 0.6,
        },
        Plane {
            normal: [1.0, 0.0, 0.0],
            offset_m: 3.6,
        },
        Plane {
            normal: [0.0, 1.0, 0.0],
            offset_m: 2.2,
        },
        Plane {
            normal: [0.0, -1.0, 0.0],
            offset_m: 2.2,
        },
        Plane {
            normal: n([0.8, 0.6, 0.1]),
            offset_m: 1.8,
        },
    ]
}

fn truth() -> (ScannerMechanics, f64) {
    (
        ScannerMechanics {
            dx_m: 0.0935,
            dz_m: 0.0182,
            servo_zero_rad: 0.6_f64.to_radians(),
            servo_gain_rad_per_us: 0.0017,
            servo_lag_s: 0.020,
            servo_deadband_us: 3.0,
        },
        3.0,
    )
}

/// A recording of `planes` nodding ±300 µs at `speed_us_per_s` through `truth` (with
/// deadband `h_us`), ranges with a deterministic ±`noise_m` pattern.
fn synthetic(
    planes: &[Plane],
    speed_us_per_s: f64,
    truth: &ScannerMechanics,
    h_us: f64,
    noise_m: f64,
    seconds: f64,
) -> Recording {
    let amplitude = 300.0;
    let half_period = 2.0 * amplitude / speed_us_per_s;
    let command = |t: f64| {
        let phase = (t / half_period).rem_euclid(2.0);
        let tri = if phase < 1.0 { phase } else { 2.0 - phase };
        CENTRE_PULSE_US - amplitude + 2.0 * amplitude * tri
    };
    let direction = |t: f64| {
        if (t / half_period).rem_euclid(2.0) < 1.0 {
            1.0
        } else {
            -1.0
        }
    };
    let track = CommandTrack::new(
        (0..=(seconds * 100.0) as i64).map(|k| (k * 10_000_000, command(k as f64 * 0.01))),
        MAX_POLL_GAP_S,
    );
    let width = 120;
    let mut sweeps = Vec::new();
    let mut scan_t = 0.3;
    let mut counter = 0u64;
    let mut sweep_index = -1i64;
    let mut raw: Option<RawSweep> = None;
    while scan_t < seconds - 0.3 {
        let index = (scan_t / half_period).floor() as i64;
        if index != sweep_index {
            if let Some(done) = raw.take() {
                sweeps.push(sweep_beams(&track, &done, 0.0, RangeNoise::default()));
            }
            sweep_index = index;
            raw = Some(RawSweep {
                width,
                rows: 0,
                beams: Vec::new(),
            });
        }
        let Some(current) = raw.as_mut() else { break };
        let row = current.rows;
        current.rows += 1;
        for j in 0..width {
            let theta = (-115.0 + 230.0 * j as f64 / width as f64).to_radians();
            let t = scan_t + 0.025 * j as f64 / width as f64 * 0.66;
            let tau = t - truth.servo_lag_s;
            let phi = truth.tilt_rad(command(tau) - direction(tau) * h_us);
            let pose = scanrig_core::geometry::LaserPose::new(truth, phi);
            let (o, d) = (
                Vector3::from(pose.origin_m()),
                Vector3::from(pose.beam_direction(theta)),
            );
            let hit = planes
                .iter()
                .filter_map(|pl| {
                    let n = Vector3::from(pl.normal);
                    let along = n.dot(&d);
                    let range = (pl.offset_m - n.dot(&o)) / along;
                    (along.abs() > 1e-6 && range > 0.1).then_some(range)
                })
                .min_by(f64::total_cmp);
            let Some(range) = hit.filter(|r| *r < 5.0) else {
                continue;
            };
            counter += 1;
            let wiggle = noise_m * ((counter * 7919 % 13) as f64 / 6.0 - 1.0);
            current.beams.push(RawBeam {
                cell: row * width + j,
                range_m: range + wiggle,
                angle_rad: theta,
                time_ns: (t * 1e9).round() as i64,
            });
        }
        scan_t += 0.025;
    }
    if let Some(done) = raw {
        sweeps.push(sweep_beams(&track, &done, 0.0, RangeNoise::default()));
    }
    Recording { track, sweeps }
}

fn options() -> ScannerOptions {
    ScannerOptions {
        floor_level: true,
        ..ScannerOptions::default()
    }
}

#[test]
fn recovers_synthetic_mechanics_from_two_speeds() {
    let (m, h) = truth();
    let data = [
        synthetic(&room(), 300.0, &m, h, 0.005, 8.0),
        synthetic(&room(), 600.0, &m, h, 0.005, 6.0),
    ];
    let fit =
        fit_recordings(&data, &ScannerMechanics::nominal(), &options(), "synthetic").expect("fits");
    let e = fit.mechanics;
    eprintln!(
        "{e:?} deadband {} sd {:?} warnings {:?}",
        e.servo_deadband_us, fit.std_dev, fit.warnings
    );
    assert!((e.dx_m - m.dx_m).abs() < 1e-3, "{e:?}");
    assert!((e.dz_m - m.dz_m).abs() < 1e-3, "{e:?}");
    assert!((e.servo_gain_rad_per_us / m.servo_gain_rad_per_us - 1.0).abs() < 1e-3);
    assert!((e.servo_zero_rad - m.servo_zero_rad).abs() < 0.05_f64.to_radians());
    assert!((e.servo_lag_s - m.servo_lag_s).abs() < 2e-3, "{e:?}");
    assert!(
        (e.servo_deadband_us - h).abs() < 0.5,
        "{}",
        e.servo_deadband_us
    );
    // The synthetic room pins every parameter down: nothing inseparable or unobservable
    // (a weak-constraint note on the lever arm is fair with 5 mm noise).
    assert!(
        fit.warnings.iter().all(|w| w.kind == WarningKind::Weak),
        "{:?}",
        fit.warnings
    );
    // Polled at 100 Hz, the lag carries the polls' phase: σ ≥ 10 ms/√12, and said so.
    assert!(fit.std_dev["servo_lag_s"] >= 0.010 / 12_f64.sqrt());
    assert!(
        fit.warnings
            .iter()
            .any(|w| w.parameter == MechanicsParameter::ServoLag
                && w.message.contains("poll_hz = 1000")),
        "{:?}",
        fit.warnings
    );
}
