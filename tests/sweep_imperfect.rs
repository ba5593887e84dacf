//! Replay of a realistic session on the virtual rig — range noise, 1 mm quantisation, mixed
//! returns at depth edges, servo lag and deadband, a drifting sensor clock — with the true
//! calibration: points lie within their range noise of the scene, the veiling filter takes
//! out the mixed returns, and no error code ever becomes a point.

mod sweep_support;

use std::sync::OnceLock;

use scanrig_log::LogReader;
use scanrig_sweep::{RangeNoise, Reconstruction, SweepOptions, reconstruct};
use sweep_support::*;

fn session() -> &'static Session {
    static SESSION: OnceLock<Session> = OnceLock::new();
    SESSION.get_or_init(|| {
        record_session(&SessionConfig {
            ideal: false,
            seconds: 9.0,
            poll_hz: 100.0,
            sweep: None,
            scene: None,
        })
    })
}

fn replay(options: &SweepOptions) -> Reconstruction {
    let session = session();
    let reader = LogReader::open(&[&session.path]).expect("readable");
    reconstruct(&reader, &session.calibration(false), options).expect("replays")
}

/// Distance to the scene in range σ at the point's range.
fn normalised(j: &Judged) -> f64 {
    j.distance_m / RangeNoise::default().sigma_m(j.range_m)
}

#[test]
fn realistic_points_lie_within_their_range_noise() {
    let session = session();
    let rec = replay(&SweepOptions::default());
    let judged = judge(&rec, &raw_scans(&session.path), &session.scene);
    let rms =
        (judged.iter().map(|j| normalised(j).powi(2)).sum::<f64>() / judged.len() as f64).sqrt();
    let c = rec.counts;
    eprintln!(
        "realistic: {} points, RMS distance/σ {rms:.3}; removed: veiling {}, servo settling {}, \
         outside the servo record {}; error codes {} of {} beams; period {:.6} s; clock {:?}",
        judged.len(),
        c.veiling,
        c.servo_unsettled,
        c.outside_servo_record,
        c.error_codes,
        c.beams,
        rec.period_s,
        rec.clock,
    );
    assert!(rec.sweeps.len() >= 3);
    assert!(c.points * 10 >= (c.beams - c.error_codes) * 9, "{c:?}");
    assert!(rms <= 1.2, "RMS distance/σ {rms}");
}

#[test]
fn the_veiling_filter_removes_mixed_returns() {
    let session = session();
    let raw = raw_scans(&session.path);
    let filtered = replay(&SweepOptions::default());
    let unfiltered = replay(&SweepOptions {
        veil: None,
        ..SweepOptions::default()
    });
    // A point more than 5σ from every surface is a mixed return (noise gets there once in
    // millions).
    let off = |rec: &Reconstruction| {
        judge(rec, &raw, &session.scene)
            .iter()
            .filter(|j| normalised(j) > 5.0)
            .count()
    };
    let (before, after) = (off(&unfiltered), off(&filtered));
    // What the filter took: cells that are points without it and empty with it.
    let (mut removed, mut removed_on_a_surface) = (0, 0);
    for (a, b) in filtered.sweeps.iter().zip(&unfiltered.sweeps) {
        assert_eq!(a.frame_sequences, b.frame_sequences);
        for (cell, (p, q)) in a.cloud.points_m.iter().zip(&b.cloud.points_m).enumerate() {
            if p[0].is_nan() && !q[0].is_nan() {
                removed += 1;
                let range_mm = raw[&b.frame_sequences[cell / b.cloud.width]][cell % b.cloud.width];
                let j = Judged {
                    point_m: *q,
                    range_m: f64::from(range_mm) / 1000.0,
                    distance_m: session
                        .scene
                        .closest_surface(q.map(f64::from))
                        .expect("scene")
                        .1,
                };
                if normalised(&j) <= 1.0 {
                    removed_on_a_surface += 1;
                }
            }
        }
    }
    eprintln!(
        "veiling: {before} points beyond 5σ without the filter, {after} with it; it removed \
         {removed} points, {removed_on_a_surface} of them within 1σ of a surface"
    );
    // Cells the filter marks may also lack a tilt; those are no point either way.
    assert!(removed <= filtered.counts.veiling && removed * 10 >= filtered.counts.veiling * 9);
    assert!(before >= 100, "the simulator makes mixed returns: {before}");
    assert!(after * 10 <= before, "{after} of {before} remain");
    // Points of a surface lie within 1σ of it two times in three; what the filter removed
    // mostly does not.
    assert!(
        removed_on_a_surface * 3 <= removed,
        "mostly mixed returns removed"
    );
}

#[test]
fn error_codes_never_become_points() {
    let session = session();
    let raw = raw_scans(&session.path);
    let everything = SweepOptions {
        veil: None,
        min_range_m: Some(0.0),
        max_range_m: Some(1e3),
        ..SweepOptions::default()
    };
    let rec = replay(&everything);
    let dmin_mm = rec
        .parameters
        .as_ref()
        .expect("a SCIP record has PP")
        .dmin_mm;
    let (mut codes, mut points) = (0, 0);
    for sweep in &rec.sweeps {
        for (row, sequence) in sweep.frame_sequences.iter().enumerate() {
            for (column, &value) in raw[sequence].iter().enumerate() {
                let cell = sweep.cloud.point(row, column);
                if value < dmin_mm {
                    codes += 1;
                    assert!(cell.is_none(), "error code {value} became a point");
                } else if cell.is_some() {
                    points += 1;
                }
            }
        }
    }
    assert!(codes > 0, "the session has error codes");
    assert_eq!(codes, rec.counts.error_codes);
    assert_eq!(points, rec.counts.points);
}

/// The servo's deadband makes its shaft trail the pulse by a direction-dependent amount: a
/// replay without it tilts the sweeps going up one way and those going down the other, and
/// the floor seen by the two lies centimetres apart. With the calibration's deadband
/// hysteresis (`servo_deadband_us`) both put it where it is.
#[test]
fn rising_and_falling_sweeps_put_the_floor_at_the_same_height() {
    use scanrig_sim::scene::FLOOR_Z_M;
    let session = session();
    let bias = |calibration: &scanrig_core::rig::Calibration| {
        let reader = LogReader::open(&[&session.path]).expect("readable");
        let rec = reconstruct(&reader, calibration, &SweepOptions::default()).expect("replays");
        // Mean signed height above the floor of floor points (the floor their nearest
        // surface), for rising [0] and falling [1] sweeps.
        let (mut sum, mut count) = ([0.0f64; 2], [0usize; 2]);
        for sweep in &rec.sweeps {
            let tilts: Vec<f64> = sweep.scan_tilts_rad.iter().flatten().copied().collect();
            let (Some(first), Some(last)) = (tilts.first(), tilts.last()) else {
                continue;
            };
            let i = usize::from(last < first);
            for p in sweep.cloud.points_m.iter().filter(|p| !p[0].is_nan()) {
                let p64 = p.map(f64::from);
                let height = p64[2] - FLOOR_Z_M;
                let (_, nearest) = session.scene.closest_surface(p64).expect("a scene");
                if height.abs() < 0.05 && (height.abs() - nearest).abs() < 1e-6 {
                    sum[i] += height;
                    count[i] += 1;
                }
            }
        }
        assert!(count.iter().all(|&c| c > 1000), "floor points {count:?}");
        [sum[0] / count[0] as f64, sum[1] / count[1] as f64]
    };
    let truth = session.calibration(false);
    let without = bias(&scanrig_core::rig::Calibration {
        scanner: scanrig_core::rig::ScannerMechanics {
            servo_deadband_us: 0.0,
            ..truth.scanner
        },
        ..truth.clone()
    });
    let with = bias(&truth);
    eprintln!(
        "floor height, rising / falling sweeps: without the deadband {:+.2} / {:+.2} mm \
         (apart {:.2} mm); with {} us {:+.2} / {:+.2} mm (apart {:.2} mm)",
        without[0] * 1e3,
        without[1] * 1e3,
        (without[0] - without[1]).abs() * 1e3,
        truth.scanner.servo_deadband_us,
        with[0] * 1e3,
        with[1] * 1e3,
        (with[0] - with[1]).abs() * 1e3,
    );
    // Seen over runs with the HS-422's 8 µs: 35–45 mm apart without the term, 2.8–5.8 mm
    // with it (what is left is the session's poll phase against the Maestro's 10 ms steps
    // at the default 100 Hz polls, which varies per run and which the record cannot show).
    assert!(truth.scanner.servo_deadband_us > 0.0);
    let (apart_without, apart_with) = ((without[0] - without[1]).abs(), (with[0] - with[1]).abs());
    assert!(
        apart_without > 0.008,
        "the deadband shows without its term: {without:?}"
    );
    assert!(
        apart_with < 0.008 && apart_with < 0.3 * apart_without,
        "{with:?} vs {without:?}"
    );
    assert!(with.iter().all(|b| b.abs() < 0.006), "{with:?}");
}
