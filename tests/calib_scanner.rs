//! Scanner-mechanics calibration on the virtual rig: sessions recorded through the real
//! recorder at two nodding speeds, the servo polled at 1 kHz (as the README asks of
//! calibration sessions: at 100 Hz the lag carries the polls' unknown phase against the
//! controller's 10 ms steps), calibrated with the floor level and the walls plumb, compared
//! with the simulator's truth.

mod sweep_support;

use sweep_support::*;

/// The `[sweep]` table body of a nodding sweep over ±40° at `speed_deg_per_s` (as the
/// README asks of calibration sessions: the lever arm bends a wall's image by 1 − cos φ,
/// which ±30° leaves three times weaker, σ(dx) 12 mm instead of 4 mm).
fn nodding(speed_deg_per_s: f64) -> String {
    format!(
        "mode = \"nodding\"\nstart_deg = -40.0\nend_deg = 40.0\nspeed_deg_per_s = {speed_deg_per_s:.1}\n\
         step_deg = 2.0\nsettle_s = 0.2\nscans_per_step = 4"
    )
}

/// Servo polls per second in calibration sessions.
const POLL_HZ: f64 = 1000.0;

/// A session on the realistic rig nodding at `speed_deg_per_s` for `seconds` in `scene`.
fn record(speed_deg_per_s: f64, seconds: f64, scene: Scene) -> Session {
    record_session(&SessionConfig {
        ideal: false,
        seconds,
        poll_hz: POLL_HZ,
        sweep: Some(nodding(speed_deg_per_s)),
        scene: Some(scene),
    })
}

/// The default room, its checkerboard parked.
fn default_room() -> Scene {
    Scene {
        schedule: None,
        ..Scene::calibration_area()
    }
}

/// Records the two sessions into `$SCANRIG_DEV_DIR` for working on the estimator by hand (on
/// the ideal rig when `$SCANRIG_DEV_IDEAL` is set).
#[test]
#[ignore = "a development helper"]
fn dev_record_sessions() {
    let dir = std::path::PathBuf::from(std::env::var("SCANRIG_DEV_DIR").expect("SCANRIG_DEV_DIR"));
    let ideal = std::env::var_os("SCANRIG_DEV_IDEAL").is_some();
    for speed in [30.0, 60.0] {
        let session = record_session(&SessionConfig {
            ideal,
            seconds: 9.0,
            poll_hz: POLL_HZ,
            sweep: Some(nodding(speed)),
            scene: None,
        });
        std::fs::copy(&session.path, dir.join(format!("nod{speed:.0}.mcap"))).expect("copied");
        session
            .truth
            .calibration()
            .save(&dir.join("truth.toml"))
            .expect("saved");
    }
}

use std::path::Path;
use std::sync::OnceLock;

use scanrig_calib::scanner::{
    MechanicsParameter, ScannerError, ScannerFit, ScannerOptions, WarningKind, calibrate_scanner,
};
use scanrig_core::rig::{Calibration, ScannerMechanics, Section};
use scanrig_log::LogReader;
use scanrig_sim::scene::Scene;
use scanrig_sweep::{RawRecording, SweepError};

/// One session nodding at 30°/s and one at 60°/s, 12 s each, in the default room, recorded
/// once for every test.
fn sessions() -> &'static [Session; 2] {
    static SESSIONS: OnceLock<[Session; 2]> = OnceLock::new();
    SESSIONS.get_or_init(|| [30.0, 60.0].map(|speed| record(speed, 12.0, default_room())))
}

/// The two sessions of [`sessions`] recorded facing a room's corner
/// ([`Scene::room_corner`]) instead.
fn corner_sessions() -> &'static [Session; 2] {
    static SESSIONS: OnceLock<[Session; 2]> = OnceLock::new();
    SESSIONS.get_or_init(|| [30.0, 60.0].map(|speed| record(speed, 12.0, Scene::room_corner())))
}

/// The fit of [`corner_sessions`] from the nominal mechanics, computed once.
fn corner_fit() -> &'static ScannerFit {
    static FIT: OnceLock<ScannerFit> = OnceLock::new();
    FIT.get_or_init(|| {
        fit_sessions(
            corner_sessions(),
            &ScannerMechanics::nominal(),
            &room_references(),
        )
    })
}

/// The room's references: the floor level, the walls plumb.
fn room_references() -> ScannerOptions {
    ScannerOptions {
        floor_level: true,
        walls_plumb: true,
        ..ScannerOptions::default()
    }
}

fn fit_both(start: &ScannerMechanics, options: &ScannerOptions) -> ScannerFit {
    fit_sessions(sessions(), start, options)
}

fn fit_sessions(
    sessions: &[Session],
    start: &ScannerMechanics,
    options: &ScannerOptions,
) -> ScannerFit {
    let recordings: Vec<RawRecording> = sessions
        .iter()
        .map(|s| read(&s.path, start, options))
        .collect();
    calibrate_scanner(&recordings, start, options).expect("calibrates")
}

/// The recording at `path` read for a calibration from `start` with `options`.
fn read(path: &Path, start: &ScannerMechanics, options: &ScannerOptions) -> RawRecording {
    let reader = LogReader::open(&[path]).expect("readable");
    RawRecording::read(&reader, start, &options.sweep).expect("replays")
}

/// The fit of both sessions from the nominal mechanics, computed once.
fn two_speed_fit() -> &'static ScannerFit {
    static FIT: OnceLock<ScannerFit> = OnceLock::new();
    FIT.get_or_init(|| fit_both(&ScannerMechanics::nominal(), &room_references()))
}

/// The estimate's errors against the truth: dx, dz (mm), gain (%), zero (°), lag (ms).
fn errors(fit: &ScannerFit, truth: &ScannerMechanics) -> [f64; 5] {
    let m = &fit.mechanics;
    [
        (m.dx_m - truth.dx_m) * 1e3,
        (m.dz_m - truth.dz_m) * 1e3,
        (m.servo_gain_rad_per_us / truth.servo_gain_rad_per_us - 1.0) * 100.0,
        (m.servo_zero_rad - truth.servo_zero_rad).to_degrees(),
        (m.servo_lag_s - truth.servo_lag_s) * 1e3,
    ]
}

#[test]
fn two_speeds_estimate_lag_and_deadband_separately() {
    let fit = two_speed_fit();
    let truth = sessions()[0].calibration(false).scanner;
    let e = errors(fit, &truth);
    eprintln!(
        "two speeds {:?} deg/s: errors dx {:.2} mm, dz {:.2} mm, gain {:.3} %, zero {:.3} deg, \
         lag {:.2} ms; deadband {:.2} us; std dev {:?}; rms {:.4} m; warnings {:#?}",
        fit.speeds_deg_per_s,
        e[0],
        e[1],
        e[2],
        e[3],
        e[4],
        fit.mechanics.servo_deadband_us,
        fit.std_dev,
        fit.residuals.rms,
        fit.warnings
    );
    assert!(fit.estimated.contains(&MechanicsParameter::ServoLag));
    assert!(fit.estimated.contains(&MechanicsParameter::ServoDeadband));
    assert!(
        !fit.warnings
            .iter()
            .any(|w| w.kind == WarningKind::Inseparable),
        "{:?}",
        fit.warnings
    );
    // The HS-422's 8 µs deadband, within what the lag's 5 ms target leaves it at the slow
    // speed (5 ms × 300 µs/s = 1.5 µs: the two trade off along one sweep's trail).
    assert!(
        (fit.mechanics.servo_deadband_us - truth.servo_deadband_us).abs() < 1.5,
        "deadband {} µs, truth {}",
        fit.mechanics.servo_deadband_us,
        truth.servo_deadband_us
    );
    assert!(fit.residuals.rms > 0.0 && fit.residuals.rms < 0.05);
}

/// Never a silently wrong estimate: each parameter is within its target of the truth (dx, dz
/// 3 mm, gain 0.5 %, zero 0.2°, lag 5 ms), or a warning names it.
#[test]
fn every_parameter_is_within_its_target_or_flagged() {
    let fit = two_speed_fit();
    let truth = sessions()[0].calibration(false).scanner;
    let e = errors(fit, &truth);
    let targets = [
        (MechanicsParameter::Dx, 3.0),
        (MechanicsParameter::Dz, 3.0),
        (MechanicsParameter::ServoGain, 0.5),
        (MechanicsParameter::ServoZero, 0.2),
        (MechanicsParameter::ServoLag, 5.0),
    ];
    for ((parameter, target), error) in targets.into_iter().zip(e) {
        let flagged = fit.warnings.iter().any(|w| w.parameter == parameter);
        eprintln!("{parameter}: error {error:.3} (target {target}), flagged {flagged}");
        assert!(
            error.abs() < target || flagged,
            "{parameter}: error {error} beyond {target} without a warning"
        );
    }
}

/// The lever arm from planes alone, from the nominal drawing: no bias beyond what the data
/// allow — each of dx and dz within three of its reported standard deviations of the truth —
/// and those deviations millimetres, not a shrug. (With residuals across the surface instead
/// of along the beam, or a segmentation band as narrow as a far wall's noise, the range noise
/// runs dx 3–8 cm off.)
#[test]
fn the_lever_arm_from_planes_is_unbiased_within_its_standard_deviation() {
    let fit = two_speed_fit();
    let truth = sessions()[0].calibration(false).scanner;
    for (parameter, estimate, true_value) in [
        (MechanicsParameter::Dx, fit.mechanics.dx_m, truth.dx_m),
        (MechanicsParameter::Dz, fit.mechanics.dz_m, truth.dz_m),
    ] {
        assert!(fit.estimated.contains(&parameter), "{parameter} held");
        let sigma = fit.std_dev[parameter.name()];
        let error = estimate - true_value;
        eprintln!(
            "{parameter}: error {:.2} mm, σ {:.2} mm",
            error * 1e3,
            sigma * 1e3
        );
        // σ ≈ 4–5 mm; the jackknife over the ~13 sweeps that can raise it scatters by a
        // third itself (6.8 mm seen for dz), and on a loaded machine the real-time rig's
        // later polls have given 9.4 and 10.4 mm. A ±30° nod, too weak a geometry, gives
        // 12 mm: the bound lies between.
        assert!(sigma < 0.011, "{parameter}: σ {sigma} m");
        assert!(
            error.abs() < 3.0 * sigma,
            "{parameter}: error {error} m, σ {sigma} m"
        );
    }
}

/// dx and dz within 3 mm, gain 0.5 %, zero 0.2°, lag 5 ms of the truth from the nominal
/// drawing, in the scene the calibration guide
/// asks for: a room's corner seen across its diagonal, where every parameter is estimated.
/// (dx's σ, about 0.65 mm, sits below the 1 mm that flags it as weak — but the jackknife's
/// own scatter can lift it above, so no warning is ruled out here. In the default room,
/// whose back wall stands square to the rig, the lever arm is held only to σ ≈ 4–6 mm: see
/// `every_parameter_is_within_its_target_or_flagged`.)
#[test]
fn mechanics_within_3mm_and_0_2deg_in_a_room_corner() {
    let fit = corner_fit();
    for parameter in MechanicsParameter::ALL {
        assert!(fit.estimated.contains(&parameter), "{parameter} held");
    }
    assert_within_targets(fit, &corner_sessions()[0].calibration(false).scanner);
}

/// With the lever arm measured with a ruler (truth + 1 mm, − 1 mm) and held (`--hold
/// dx,dz`), the servo terms come out within gain 0.5 %, zero 0.2°, lag 5 ms of the truth. (From planes alone dz is
/// weak on realistic data, σ ≈ 5 mm, and flagged: see
/// `every_parameter_is_within_its_target_or_flagged`.)
#[test]
fn servo_within_0_5_percent_0_2deg_5ms_with_a_measured_lever_arm() {
    let truth = sessions()[0].calibration(false).scanner;
    let measured = ScannerMechanics {
        dx_m: truth.dx_m + 0.001,
        dz_m: truth.dz_m - 0.001,
        ..ScannerMechanics::nominal()
    };
    let options = ScannerOptions {
        hold: vec![MechanicsParameter::Dx, MechanicsParameter::Dz],
        ..room_references()
    };
    let fit = fit_both(&measured, &options);
    assert!(!fit.estimated.contains(&MechanicsParameter::Dx));
    assert!(
        fit.warnings
            .iter()
            .any(|w| w.parameter == MechanicsParameter::Dz && w.kind == WarningKind::NotEstimated)
    );
    assert_within_targets(&fit, &sessions()[0].calibration(false).scanner);
}

fn assert_within_targets(fit: &ScannerFit, truth: &ScannerMechanics) {
    let e = errors(fit, truth);
    eprintln!("errors {e:?}; warnings {:#?}", fit.warnings);
    assert!(e[0].abs() < 3.0, "dx {} mm", e[0]);
    assert!(e[1].abs() < 3.0, "dz {} mm", e[1]);
    assert!(e[2].abs() < 0.5, "gain {} %", e[2]);
    assert!(e[3].abs() < 0.2, "zero {} deg", e[3]);
    assert!(e[4].abs() < 5.0, "lag {} ms", e[4]);
}

#[test]
fn one_speed_warns_that_lag_and_deadband_are_inseparable_and_zero_needs_a_reference() {
    let options = ScannerOptions::default();
    let recording = read(&sessions()[0].path, &ScannerMechanics::nominal(), &options);
    let fit = calibrate_scanner(&[recording], &ScannerMechanics::nominal(), &options)
        .expect("calibrates");
    let kinds = |p: MechanicsParameter| -> Vec<WarningKind> {
        fit.warnings
            .iter()
            .filter(|w| w.parameter == p)
            .map(|w| w.kind)
            .collect()
    };
    eprintln!("{:#?}", fit.warnings);
    assert!(kinds(MechanicsParameter::ServoLag).contains(&WarningKind::Inseparable));
    assert!(kinds(MechanicsParameter::ServoDeadband).contains(&WarningKind::Inseparable));
    assert!(kinds(MechanicsParameter::ServoZero).contains(&WarningKind::NotEstimated));
    assert!(!fit.estimated.contains(&MechanicsParameter::ServoDeadband));
    assert!(!fit.estimated.contains(&MechanicsParameter::ServoZero));
    assert_eq!(fit.mechanics.servo_deadband_us, 0.0);
    assert_eq!(
        fit.mechanics.servo_zero_rad, 0.0,
        "zero keeps its start value"
    );
}

#[test]
fn bad_input_gives_clear_errors() {
    let session = &sessions()[0];
    let no_servo = derived(
        session,
        "no-servo",
        Keep {
            servo: false,
            ..Keep::ALL
        },
    );
    let reader = LogReader::open(&[&no_servo]).expect("readable");
    let e = RawRecording::read(
        &reader,
        &ScannerMechanics::nominal(),
        &room_references().sweep,
    )
    .expect_err("no servo record");
    assert!(matches!(e, SweepError::NoServoRecord { .. }), "{e}");
    assert!(e.to_string().contains("/servo/state"), "{e}");

    let mut options = room_references();
    options.planes.min_points = 10_000_000;
    let recording = read(&session.path, &ScannerMechanics::nominal(), &options);
    let e = calibrate_scanner(
        std::slice::from_ref(&recording),
        &ScannerMechanics::nominal(),
        &options,
    )
    .expect_err("no planes");
    assert!(matches!(e, ScannerError::NoPlanes { .. }), "{e}");
    assert!(e.to_string().contains("no plane"), "{e}");

    assert!(matches!(
        calibrate_scanner(&[], &ScannerMechanics::nominal(), &options),
        Err(ScannerError::NoRecordings)
    ));
    let broken = ScannerMechanics {
        servo_gain_rad_per_us: 0.0,
        ..ScannerMechanics::nominal()
    };
    assert!(matches!(
        calibrate_scanner(&[recording], &broken, &options),
        Err(ScannerError::Start(_))
    ));
}

#[test]
fn the_cli_writes_the_calibration_and_prints_json() {
    let [slow, fast] = sessions();
    let out = slow.dir.path().join("calibration.toml");
    let output = std::process::Command::new(env!("CARGO_BIN_EXE_scanrig"))
        .args([
            "calibrate",
            "scanner",
            "--floor-level",
            "--walls-plumb",
            "--json",
            "--mcap",
        ])
        .arg(&slow.path)
        .arg(&fast.path)
        .arg("-o")
        .arg(&out)
        .output()
        .expect("runs");
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let json: serde_json::Value = serde_json::from_slice(&output.stdout).expect("one JSON object");
    for key in [
        "dx_m",
        "dz_m",
        "servo_zero_rad",
        "servo_gain_rad_per_us",
        "servo_lag_s",
        "rms_m",
    ] {
        assert!(json[key].is_f64(), "{key}: {json}");
    }
    // A standard deviation per parameter: a number, or null for one not estimated (which a
    // warning then names).
    let estimated: Vec<&str> = json["estimated"]
        .as_array()
        .expect("estimated")
        .iter()
        .filter_map(|v| v.as_str())
        .collect();
    for key in [
        "dx_m",
        "dz_m",
        "servo_zero_rad",
        "servo_gain_rad_per_us",
        "servo_lag_s",
        "servo_deadband_us",
    ] {
        let sd = &json["std_dev"][key];
        if estimated.contains(&key) {
            assert!(sd.as_f64().is_some_and(|s| s > 0.0), "{key}: {json}");
        } else {
            assert!(sd.is_null(), "{key}: {json}");
            assert!(
                json["warnings"]
                    .as_array()
                    .expect("warnings")
                    .iter()
                    .any(|w| w["parameter"] == key),
                "{key} not estimated without a warning: {json}"
            );
        }
    }
    assert!(json["warnings"].is_array());
    let references: Vec<&str> = json["planes"]
        .as_array()
        .expect("planes")
        .iter()
        .filter_map(|p| p["reference"].as_str())
        .collect();
    assert_eq!(references.iter().filter(|r| **r == "level").count(), 1);
    assert!(references.contains(&"plumb"), "{references:?}");
    let calibration = Calibration::load(&out).expect("a valid calibration file");
    assert!((calibration.scanner.dx_m - json["dx_m"].as_f64().unwrap_or(f64::NAN)).abs() < 1e-12);
    let estimation = &calibration.estimation[&Section::Scanner];
    assert_eq!(estimation.method, "plane-lm");
    assert_eq!(estimation.inputs.len(), 2);
    assert_eq!(estimation.residuals.unit, "m");
    assert!(estimation.std_dev.contains_key("servo_lag_s"));
    assert!(estimation.inputs.iter().all(|i| i.sha256.len() == 64));

    // Bad input at the command line: a clear message and a non-zero exit, no panic.
    let missing = std::process::Command::new(env!("CARGO_BIN_EXE_scanrig"))
        .args(["calibrate", "scanner", "--mcap", "/nonexistent.mcap", "-o"])
        .arg(&out)
        .output()
        .expect("runs");
    assert!(!missing.status.success());
    let stderr = String::from_utf8_lossy(&missing.stderr);
    assert!(
        stderr.contains("nonexistent.mcap") && !stderr.contains("panicked"),
        "{stderr}"
    );
}

/// Development: the two-speed fit in the default room (`corner` in `$SCANRIG_DEV_VARIANT`:
/// the room's corner) with `$SCANRIG_DEV_VARIANT` added (comma-separated: `ceiling`,
/// `cabinet`, `pillar`; `no-boxes` takes the boxes out, `tall-boxes` makes them 2.5 m tall),
/// errors and σ printed. Knobs:
/// `$SCANRIG_DEV_SECONDS` per session (12), `$SCANRIG_DEV_RANGE_DEG` of the nodding (40),
/// `$SCANRIG_DEV_IDEAL` (any value: the ideal rig), and the fit's `$SCANRIG_DEV_MAX_POINTS`
/// (comma-separated: one fit each, on the same sessions), `$SCANRIG_DEV_BORDER`,
/// `$SCANRIG_DEV_OBJECT` cells, `$SCANRIG_DEV_MERGE_MM` (segments' merge offset),
/// `$SCANRIG_DEV_VEIL` (`SIGMAS,EDGE_RATIO` of replay's veil filter),
/// `$SCANRIG_DEV_HOLD_SERVO` (lag and deadband held at the truth).
#[test]
#[ignore = "a development helper"]
fn dev_scene_variants() {
    use scanrig_sim::scene::{BoxShape, Paint, Plane, Pose, Shape, Surface};
    let variant = std::env::var("SCANRIG_DEV_VARIANT").unwrap_or_default();
    let mut scene = if variant.split(',').any(|v| v == "corner") {
        Scene::room_corner()
    } else {
        default_room()
    };
    let add = |scene: &mut Scene, name: &str, shape: Shape| {
        scene.surfaces.push(Surface {
            name: name.into(),
            reflectivity: 0.8,
            shape,
        })
    };
    for v in variant.split(',') {
        match v {
            "ceiling" => add(
                &mut scene,
                "ceiling",
                Shape::Plane(Plane {
                    point_m: [0.0, 0.0, 1.9],
                    normal: [0.0, 0.0, -1.0],
                    paint: Paint::Color([220, 220, 220]),
                }),
            ),
            "cabinet" => add(
                &mut scene,
                "cabinet",
                Shape::Box(BoxShape {
                    pose: Pose {
                        position_m: [1.45, -0.2, 0.3],
                        rpy_deg: [0.0, 0.0, 0.0],
                    },
                    size_m: [0.3, 0.5, 1.8],
                    face_colors: [[150, 120, 90]; 6],
                }),
            ),
            "pillar" => add(
                &mut scene,
                "pillar",
                Shape::Box(BoxShape {
                    pose: Pose {
                        position_m: [1.2, 0.5, 0.3],
                        rpy_deg: [0.0, 0.0, 30.0],
                    },
                    size_m: [0.4, 0.4, 1.8],
                    face_colors: [[150, 150, 190]; 6],
                }),
            ),
            "no-boxes" => scene.surfaces.retain(|s| !matches!(s.shape, Shape::Box(_))),
            "tall-boxes" => {
                // The boxes' faces, 2.5 m tall: no tops in view.
                for surface in &mut scene.surfaces {
                    if let Shape::Box(b) = &mut surface.shape {
                        let grow = 2.5 - b.size_m[2];
                        b.size_m[2] = 2.5;
                        b.pose.position_m[2] += grow / 2.0;
                    }
                }
            }
            _ => {}
        }
    }
    let seconds: f64 = dev_env("SCANRIG_DEV_SECONDS").unwrap_or(12.0);
    let ideal = std::env::var_os("SCANRIG_DEV_IDEAL").is_some();
    let range_deg: f64 = dev_env("SCANRIG_DEV_RANGE_DEG").unwrap_or(40.0);
    let sessions: Vec<Session> = [30.0, 60.0]
        .into_iter()
        .map(|speed| {
            record_session(&SessionConfig {
                ideal,
                seconds,
                poll_hz: POLL_HZ,
                sweep: Some(
                    nodding(speed)
                        .replace("-40.0", &format!("{:.1}", -range_deg))
                        .replace("= 40.0", &format!("= {range_deg:.1}")),
                ),
                scene: Some(scene.clone()),
            })
        })
        .collect();
    let max_points = std::env::var("SCANRIG_DEV_MAX_POINTS").unwrap_or_else(|_| "3000".into());
    for max in max_points
        .split(',')
        .filter_map(|v| v.parse::<usize>().ok())
    {
        let mut options = room_references();
        options.max_points_per_segment = max;
        if let Some(v) = dev_env("SCANRIG_DEV_BORDER") {
            options.border_cells = v;
        }
        if let Some(v) = dev_env("SCANRIG_DEV_OBJECT") {
            options.object_cells = v;
        }
        if let Ok(v) = std::env::var("SCANRIG_DEV_VEIL") {
            let (sigmas, ratio) = v.split_once(',').expect("SIGMAS,EDGE_RATIO");
            options.sweep.veil = Some(scanrig_sweep::VeilFilter {
                sigmas: sigmas.parse().expect("sigmas"),
                edge_ratio: ratio.parse().expect("edge ratio"),
            });
        }
        if let Some(mm) = dev_env::<f64>("SCANRIG_DEV_MERGE_MM") {
            options.merge_offset_m = mm / 1000.0;
        }
        let truth = sessions[0].calibration(ideal).scanner;
        let mut start = ScannerMechanics::nominal();
        if std::env::var_os("SCANRIG_DEV_HOLD_SERVO").is_some() {
            options.hold = vec![
                MechanicsParameter::ServoLag,
                MechanicsParameter::ServoDeadband,
            ];
            start.servo_lag_s = truth.servo_lag_s;
            start.servo_deadband_us = truth.servo_deadband_us;
        }
        let recordings: Vec<RawRecording> = sessions
            .iter()
            .map(|s| read(&s.path, &start, &options))
            .collect();
        let fit = calibrate_scanner(&recordings, &start, &options).expect("calibrates");
        let e = errors(&fit, &truth);
        eprintln!(
            "max {max}: beams {} points {}: errors dx {:.2} mm, dz {:.2} mm, gain {:.3} %, zero {:.3} deg, lag {:.2} ms; σ dx {:.2} dz {:.2} mm; deadband {:.2} (true {:.2}) us",
            fit.beams,
            fit.points,
            e[0],
            e[1],
            e[2],
            e[3],
            e[4],
            fit.std_dev["dx_m"] * 1e3,
            fit.std_dev["dz_m"] * 1e3,
            fit.mechanics.servo_deadband_us,
            truth.servo_deadband_us
        );
    }
}

/// `$name` parsed, if set and valid (the development helpers' knobs).
fn dev_env<T: std::str::FromStr>(name: &str) -> Option<T> {
    std::env::var(name).ok().and_then(|s| s.parse().ok())
}
