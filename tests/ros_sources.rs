//! Recordings of a nodding laser made by other drivers, written by an independent writer
//! (Python's `mcap-ros2-support`, `tools/write_nodding_ros.py`) from the virtual rig's scene
//! and ground truth: `sensor_msgs/LaserScan` as `urg_node` publishes it, the tilt as a
//! `sensor_msgs/JointState` joint or as `/tf` + `/tf_static`, the camera as `sensor_msgs/Image`.
//!
//! The ranges are the simulated URG's (range noise, 1 mm quantisation, mixed returns at
//! depth edges) at a known nod and lever arm; `scanrig process` rebuilds points within 1.2×
//! the range noise of the true surfaces (RMS of distance / σ, as for scanrig's own
//! recordings in `sweep_imperfect.rs`), colours them with the occlusion test's result of the
//! native path (`fuse_virtual_rig.rs`), and `calibrate scanner` recovers the lever arm, zero
//! and lag within the native path's targets (`calib_scanner.rs`). What is missing or wrong
//! is refused with the file, the topic and what was expected.

mod common;
mod fuse_support;

use std::path::{Path, PathBuf};

use common::{python, run_python_tool, scanrig};
use fuse_support::{hue, occluder_scene, paint_hue, render};
use scanrig::export::pointcloud2::{DecodedCloud, from_point_cloud2};
use scanrig_core::geometry::{LaserPose, RigCamera};
use scanrig_core::rig::{Calibration, CameraModel, PartialCalibration, ScannerMechanics};
use scanrig_log::msg::sensor_msgs::PointCloud2;
use scanrig_sim::laser::{Laser, LaserConfig, ScanTiming, UrgGeometry};
use scanrig_sim::scene::{CompiledScene, Scene, ScheduledPose, calibration_schedule};
use scanrig_sweep::RangeNoise;
use serde_json::{Value, json};

/// Host time of the simulation's t = 0.
const T0_NS: i64 = 1_797_238_800_000_000_000;
/// The UBG-04LX-F01's mirror period.
const PERIOD_S: f64 = 0.025;
/// Where the tf tree puts the tilt axis in `base_link`.
const MOUNT_M: [f64; 3] = [0.1, 0.0, 0.4];

/// The true rig: its lever arm, and the zero and lag a JointState record is off by.
fn truth() -> ScannerMechanics {
    ScannerMechanics {
        dx_m: 0.094,
        dz_m: 0.017,
        servo_zero_rad: 0.6_f64.to_radians(),
        servo_lag_s: 0.025,
        ..ScannerMechanics::nominal()
    }
}

/// A nod between ±`amplitude_rad` at `speed_rad_per_s` in the middle of each sweep, its
/// reversals rounded as a servo's are: a triangle wave through asin(k sin ωt).
#[derive(Debug, Clone, Copy)]
struct Nod {
    amplitude_rad: f64,
    speed_rad_per_s: f64,
}

impl Nod {
    const ROUNDING: f64 = 0.98;

    fn tilt_rad(&self, t_s: f64) -> f64 {
        let k = Self::ROUNDING;
        let omega = self.speed_rad_per_s * k.asin() / (self.amplitude_rad * k);
        self.amplitude_rad * (k * (omega * t_s).sin()).asin() / k.asin()
    }
}

fn ns(t_s: f64) -> i64 {
    T0_NS + (t_s * 1e9).round() as i64
}

/// The scans the simulated URG takes of `scene` for `seconds` while nodding, as urg_node's
/// `/scan` LaserScans (error codes become values below `range_min`, as it sends them).
fn laser_scans(
    scene: &CompiledScene,
    mechanics: &ScannerMechanics,
    nod: Nod,
    seconds: f64,
) -> Value {
    laser_scans_of(|_| scene, mechanics, nod, seconds)
}

/// [`laser_scans`] of a scene that changes: `scene_at` is the scene at a scan's time.
fn laser_scans_of<'s>(
    scene_at: impl Fn(f64) -> &'s CompiledScene,
    mechanics: &ScannerMechanics,
    nod: Nod,
    seconds: f64,
) -> Value {
    let geometry = UrgGeometry::UBG_04LX_F01;
    let angles = geometry.angles();
    let mut laser = Laser::new(LaserConfig::new(geometry, *mechanics), 11);
    let scans: Vec<Value> = (0..(seconds / PERIOD_S) as usize)
        .map(|k| {
            let timing = ScanTiming {
                step0_time_s: 0.2 + k as f64 * PERIOD_S,
                period_s: PERIOD_S,
            };
            let scan = laser.scan(scene_at(timing.step0_time_s), timing, |t| nod.tilt_rad(t));
            let intensities: Vec<f32> = scan
                .steps
                .iter()
                .map(|s| s.hit.map_or(0.0, |h| (1000.0 * h.strength) as f32))
                .collect();
            json!({
                "stamp_ns": ns(scan.steps[0].time_s),
                "ranges": scan.ranges_mm.iter().map(|&mm| mm as f32 / 1000.0).collect::<Vec<_>>(),
                "intensities": intensities,
            })
        })
        .collect();
    json!({
        "topic": "/scan",
        "frame_id": "laser",
        "angle_min": angles.angle_rad(geometry.amin),
        "angle_increment": angles.step_width_rad(),
        "time_increment": PERIOD_S / f64::from(geometry.ares),
        "scan_time": PERIOD_S,
        "range_min": f64::from(geometry.dmin_mm) / 1000.0,
        "range_max": f64::from(geometry.dmax_mm) / 1000.0,
        "scans": scans,
    })
}

/// A servo driver's `/joint_states` at 100 Hz: joint `tilt` reads the tilt `servo_lag_s`
/// ahead, less `servo_zero_rad` (what the calibration then puts back).
fn joint_states(mechanics: &ScannerMechanics, nod: Nod, seconds: f64) -> Value {
    let samples: Vec<Value> = (0..=(seconds * 100.0) as usize + 40)
        .map(|k| {
            let t = k as f64 * 0.01;
            json!({
                "stamp_ns": ns(t),
                "position": nod.tilt_rad(t + mechanics.servo_lag_s) - mechanics.servo_zero_rad,
            })
        })
        .collect();
    json!({"topic": "/joint_states", "names": ["tilt", "pan"], "samples": samples})
}

/// `/tf_static` base_link → tilt_mount and `/tf` tilt_mount → laser at 100 Hz, shifted by
/// `shift_s`.
fn transforms(mechanics: &ScannerMechanics, nod: Nod, seconds: f64, shift_s: f64) -> Value {
    let entry = |t_s: f64, parent: &str, child: &str, pose: scanrig_core::rig::RigidTransform| {
        json!({
            "stamp_ns": ns(t_s + shift_s), "parent": parent, "child": child,
            "translation": pose.translation_m, "rotation_xyzw": pose.rotation_xyzw,
        })
    };
    let mount = scanrig_core::rig::RigidTransform {
        rotation_xyzw: [0.0, 0.0, 0.0, 1.0],
        translation_m: MOUNT_M,
    };
    let moving: Vec<Value> = (0..=(seconds * 100.0) as usize + 40)
        .map(|k| {
            let t = k as f64 * 0.01;
            let pose = LaserPose::new(mechanics, nod.tilt_rad(t)).rig_from_laser();
            entry(t, "tilt_mount", "laser", pose)
        })
        .collect();
    json!({"static": [entry(0.0, "base_link", "tilt_mount", mount)], "moving": moving})
}

/// The nominal camera's frame of `scene`, once a second, as `/usb_cam/image_raw` rgb8.
fn images(dir: &Path, scene: &Scene, seconds: f64) -> Value {
    let image = render(scene, RigCamera::from_calibration(&Calibration::nominal()));
    std::fs::write(dir.join("frame.rgb"), image.as_raw()).expect("pixels written");
    let stamps: Vec<i64> = (0..=seconds as usize).map(|s| ns(s as f64)).collect();
    json!({
        "topic": "/usb_cam/image_raw", "frame_id": "usb_cam", "width": image.width(),
        "height": image.height(), "encoding": "rgb8",
        "frames": [{"raw": "frame.rgb", "stamps_ns": stamps}],
    })
}

/// `camera`'s intrinsics as a camera driver's `/usb_cam/camera_info`, once a second.
fn camera_info(camera: &CameraModel, seconds: f64) -> Value {
    let stamps: Vec<i64> = (0..=seconds as usize).map(|s| ns(s as f64)).collect();
    json!({
        "topic": "/usb_cam/camera_info", "frame_id": "usb_cam", "width": camera.width,
        "height": camera.height, "distortion_model": "plumb_bob", "d": camera.distortion,
        "k": camera.k_matrix().concat(), "p": camera.projection_matrix().concat(),
        "stamps_ns": stamps,
    })
}

/// Writes `scene` (the JSON of `tools/write_nodding_ros.py`) as `name`.mcap with Python.
fn write_mcap(python: &Path, dir: &Path, name: &str, scene: &Value) -> PathBuf {
    let json_path = dir.join(format!("{name}.json"));
    std::fs::write(&json_path, scene.to_string()).expect("scene written");
    let out = dir.join(format!("{name}.mcap"));
    let schemas = Path::new(env!("CARGO_MANIFEST_DIR")).join("crates/log/schemas");
    run_python_tool(
        python,
        "write_nodding_ros.py",
        &[&json_path, &out, &schemas],
    );
    out
}

/// A calibration file with the nominal camera and `scanner`.
fn calibration(dir: &Path, scanner: ScannerMechanics) -> PathBuf {
    let path = dir.join("calibration.toml");
    Calibration {
        scanner,
        ..Calibration::nominal()
    }
    .save(&path)
    .expect("calibration saved");
    path
}

/// A calibration file with `scanner` and no `[camera]`: the intrinsics are the recording's.
fn calibration_without_camera(dir: &Path, scanner: ScannerMechanics) -> PathBuf {
    let path = dir.join("calibration_without_camera.toml");
    let mut partial = PartialCalibration::from(Calibration {
        scanner,
        ..Calibration::nominal()
    });
    partial.camera = None;
    partial.save(&path).expect("calibration saved");
    path
}

/// `scanrig process` with `flags`, its JSON report and the sweeps it wrote.
fn process(input: &Path, calib: &Path, out: &Path, flags: &[&str]) -> (Value, Vec<DecodedCloud>) {
    let (input, calib, out_s) = (
        input.to_str().unwrap(),
        calib.to_str().unwrap(),
        out.to_str().unwrap(),
    );
    let mut args = vec!["process", input, "-c", calib, "-o", out_s, "--json"];
    args.extend_from_slice(flags);
    let report = common::json_of(&scanrig(&args));
    let clouds = scanrig_log::LogReader::open(&[out.join("processed.mcap")])
        .expect("readable")
        .read_topic::<PointCloud2>("/sweep/points")
        .expect("decodes")
        .into_iter()
        .map(|(_, m)| from_point_cloud2(&m).expect("a cloud"))
        .collect();
    (report, clouds)
}

/// One written point: where it is, its colour, when its ray fired (sim seconds).
struct Point {
    p_m: [f64; 3],
    rgb: Option<[u8; 3]>,
    t_s: f64,
}

fn points(clouds: &[DecodedCloud], offset_m: [f64; 3]) -> Vec<Point> {
    let mut out = Vec::new();
    for c in clouds {
        let t0_s = (c.header.stamp.as_nanos() - T0_NS) as f64 * 1e-9;
        let times = c.time_s.as_ref().expect("t field");
        for (i, p) in c.points_m.iter().enumerate() {
            if !p[0].is_finite() {
                continue;
            }
            let rgb = c.rgb.as_ref().map(|v| v[i]).filter(|&c| c != [0, 0, 0]);
            out.push(Point {
                p_m: [0, 1, 2].map(|k| f64::from(p[k]) - offset_m[k]),
                rgb,
                t_s: t0_s + f64::from(times[i]),
            });
        }
    }
    out
}

/// RMS over the points of their distance to `scene` in range σ, the range measured from
/// the mirror's true position when the ray fired.
fn rms_distance_in_sigma(points: &[Point], scene: &CompiledScene, nod: Nod) -> f64 {
    let m = truth();
    let noise = RangeNoise::default();
    let sum: f64 = points
        .iter()
        .map(|pt| {
            let origin = LaserPose::new(&m, nod.tilt_rad(pt.t_s)).origin_m();
            let range = scanrig_core::geometry::vec3::norm(scanrig_core::geometry::vec3::sub(
                pt.p_m, origin,
            ));
            let (_, d) = scene.closest_surface(pt.p_m).expect("a scene");
            (d / noise.sigma_m(range)).powi(2)
        })
        .sum();
    (sum / points.len().max(1) as f64).sqrt()
}

const NOD: Nod = Nod {
    amplitude_rad: 0.35,
    speed_rad_per_s: 0.52,
};
const SECONDS: f64 = 6.0;

#[test]
fn laserscan_and_jointstate_points_lie_within_1_2_sigma_and_take_the_native_colours() {
    let Some(python) = python() else { return };
    let dir = tempfile::tempdir().expect("temp dir");
    let scene = occluder_scene();
    let compiled = scene.compile_at(0.0).expect("scene");
    let m = truth();
    let recording = json!({
        "scan": laser_scans(&compiled, &m, NOD, SECONDS),
        "joints": joint_states(&m, NOD, SECONDS),
        "image": images(dir.path(), &scene, SECONDS),
        "camera_info": camera_info(&CameraModel::nominal(), SECONDS),
    });
    let input = write_mcap(&python, dir.path(), "joint", &recording);
    assert_suggests(
        &input,
        "--laser --tilt /joint_states:tilt --camera /usb_cam/image_raw",
    );
    let calib = calibration(dir.path(), m);
    let out = dir.path().join("out");
    let (report, clouds) = process(
        &input,
        &calib,
        &out,
        &[
            "--laser",
            "--tilt",
            "/joint_states:tilt",
            "--camera",
            "/usb_cam/image_raw",
        ],
    );
    assert_eq!(report["clock"], "HeaderStamps", "{report}");
    assert!(report["sweeps"].as_u64().unwrap() >= 2, "{report}");
    assert!(
        clouds.iter().all(|c| c.intensity.is_some()),
        "intensities kept"
    );
    let pts = points(&clouds, [0.0; 3]);
    let rms = rms_distance_in_sigma(&pts, &compiled, NOD);
    eprintln!(
        "{} points, RMS distance/σ {rms:.3}; counts {}",
        pts.len(),
        report["counts"]
    );
    assert!(pts.len() > 20_000, "{}", pts.len());
    assert!(rms <= 1.2, "RMS distance/σ {rms}");

    // The occlusion-aware colours, judged as the native path's noisy-laser test judges them.
    let camera = RigCamera::from_calibration(&Calibration::nominal());
    let centre = camera.centre_in_rig_m();
    let (mut hidden, mut hidden_coloured, mut visible, mut right) = (0, 0, 0, 0);
    for pt in &pts {
        if camera.project_into_image(pt.p_m).is_none() {
            continue;
        }
        let (surface, _) = compiled.closest_surface(pt.p_m).expect("a scene");
        // Blocked short of the point by more than its noise (3 σ at 4 m): by another surface.
        if compiled.is_blocked(centre, pt.p_m, 0.15) {
            hidden += 1;
            hidden_coloured += usize::from(pt.rgb.is_some());
        } else {
            visible += 1;
            right += usize::from(pt.rgb.is_some_and(|c| hue(c) == paint_hue(surface)));
        }
    }
    eprintln!("hidden {hidden} ({hidden_coloured} coloured), visible {visible} ({right} right)");
    assert!(hidden > 300, "the panel hides a band of wall: {hidden}");
    assert!(
        hidden_coloured as f64 <= 0.01 * hidden as f64,
        "{hidden_coloured} of {hidden}"
    );
    assert!(
        right as f64 >= 0.97 * visible as f64,
        "{right} of {visible}"
    );

    let provenance = provenance(&out);
    let parameters: Value = serde_json::from_str(&provenance["parameters"]).expect("JSON");
    assert_eq!(parameters["laser"], "/scan");
    assert_eq!(parameters["tilt"], "/joint_states:tilt");
    assert_eq!(parameters["camera"], "/usb_cam/image_raw");
    assert_eq!(report["intrinsics"], "calibration_file", "{report}");

    // The same recording with a calibration that leaves [camera] out: the intrinsics are the
    // recording's CameraInfo (the same camera), said so, and every point takes the colour it
    // took with the file's.
    let no_camera = calibration_without_camera(dir.path(), m);
    let out_info = dir.path().join("out_camera_info");
    let flags = [
        "--laser",
        "--tilt",
        "/joint_states:tilt",
        "--camera",
        "/usb_cam/image_raw",
    ];
    let run = scanrig(
        &[
            &[
                "process",
                input.to_str().unwrap(),
                "-c",
                no_camera.to_str().unwrap(),
            ][..],
            &["-o", out_info.to_str().unwrap(), "--json"],
            &flags,
        ]
        .concat(),
    );
    assert_says_intrinsics_from_camera_info(&run);
    let report_info = common::json_of(&run);
    assert_eq!(
        report_info["intrinsics"],
        json!({"camera_info": {"topic": "/usb_cam/camera_info"}}),
        "{report_info}"
    );
    let clouds_info: Vec<DecodedCloud> =
        scanrig_log::LogReader::open(&[out_info.join("processed.mcap")])
            .expect("readable")
            .read_topic::<PointCloud2>("/sweep/points")
            .expect("decodes")
            .into_iter()
            .map(|(_, m)| from_point_cloud2(&m).expect("a cloud"))
            .collect();
    let with_info = points(&clouds_info, [0.0; 3]);
    assert_eq!(with_info.len(), pts.len());
    assert!(
        with_info.iter().zip(&pts).all(|(a, b)| a.rgb == b.rgb),
        "the colours differ from those through the file's intrinsics"
    );
    assert_eq!(report_info["colour"], report["colour"]);
    let parameters: Value =
        serde_json::from_str(&self::provenance(&out_info)["parameters"]).expect("JSON");
    assert_eq!(
        parameters["intrinsics"],
        "the recording's sensor_msgs/msg/CameraInfo on /usb_cam/camera_info"
    );
}

/// `scanrig info` on `input` suggests `flags` for `process`.
/// `run` said on stderr that the intrinsics came from the driver's CameraInfo.
fn assert_says_intrinsics_from_camera_info(run: &std::process::Output) {
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(
        stderr.contains(
            "no [camera]: camera intrinsics from the recording's sensor_msgs/msg/CameraInfo \
             on /usb_cam/camera_info"
        ),
        "{stderr}"
    );
}

fn assert_suggests(input: &Path, flags: &str) {
    let run = scanrig(&["info", input.to_str().unwrap()]);
    let stdout = String::from_utf8_lossy(&run.stdout);
    assert!(run.status.success(), "{stdout}");
    let expected = format!("recorded by ROS drivers: process it with {flags}\n");
    assert!(stdout.contains(&expected), "{expected:?} not in {stdout}");
}

/// The `scanrig.provenance` record of a processed folder.
fn provenance(out: &Path) -> std::collections::BTreeMap<String, String> {
    let info = scanrig_log::info(&out.join("processed.mcap")).expect("info");
    info.metadata
        .into_iter()
        .find(|m| m.name == "scanrig.provenance")
        .expect("provenance")
        .entries
}

#[test]
fn laserscan_and_tf_points_lie_within_1_2_sigma_in_the_fixed_frame() {
    let Some(python) = python() else { return };
    let dir = tempfile::tempdir().expect("temp dir");
    let compiled = occluder_scene().compile_at(0.0).expect("scene");
    let m = truth();
    let recording = json!({
        "scan": laser_scans(&compiled, &m, NOD, SECONDS),
        "tf": transforms(&m, NOD, SECONDS, 0.0),
    });
    let input = write_mcap(&python, dir.path(), "tf", &recording);
    assert_suggests(&input, "--laser --tilt tf:base_link:laser");
    // The lever arm, zero and lag of the calibration do not apply: the tf tree has the pose.
    let calib = calibration(dir.path(), ScannerMechanics::nominal());
    let (report, clouds) = process(
        &input,
        &calib,
        &dir.path().join("out"),
        &["--laser", "/scan", "--tilt", "tf:base_link:laser"],
    );
    assert!(report["sweeps"].as_u64().unwrap() >= 2, "{report}");
    let pts = points(&clouds, MOUNT_M);
    let rms = rms_distance_in_sigma(&pts, &compiled, NOD);
    eprintln!("{} points, RMS distance/σ {rms:.3}", pts.len());
    assert!(pts.len() > 20_000, "{}", pts.len());
    assert!(rms <= 1.2, "RMS distance/σ {rms}");
}

/// Runs `scanrig process` expecting a refusal; its stderr.
fn refusal(input: &Path, calib: &Path, out: &Path, flags: &[&str]) -> String {
    let mut args = vec![
        "process",
        input.to_str().unwrap(),
        "-c",
        calib.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
    ];
    args.extend_from_slice(flags);
    let run = scanrig(&args);
    let stderr = String::from_utf8_lossy(&run.stderr).into_owned();
    assert_eq!(run.status.code(), Some(1), "{flags:?}: {stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");
    stderr
}

#[test]
fn absent_or_mistyped_topics_missing_joints_and_unlinked_or_stale_tf_are_refused_by_name() {
    let Some(python) = python() else { return };
    let dir = tempfile::tempdir().expect("temp dir");
    let compiled = occluder_scene().compile_at(0.0).expect("scene");
    let m = truth();
    let seconds = 2.0;
    let recording = json!({
        "scan": laser_scans(&compiled, &m, NOD, seconds),
        "joints": joint_states(&m, NOD, seconds),
        // Stamped a minute after the scans: every lookup would extrapolate.
        "tf": transforms(&m, NOD, seconds, 60.0),
    });
    let input = write_mcap(&python, dir.path(), "refusals", &recording);
    let calib = calibration(dir.path(), m);
    let out = dir.path().join("out");
    let file = input.display().to_string();
    let cases: [(&[&str], &[&str]); 6] = [
        (
            &["--laser", "/front/scan", "--tilt", "tilt"],
            &[
                "/front/scan",
                "sensor_msgs/msg/LaserScan",
                "/scan (sensor_msgs/msg/LaserScan)",
            ],
        ),
        (
            &["--laser", "/joint_states", "--tilt", "tilt"],
            &[
                "/joint_states",
                "sensor_msgs/msg/LaserScan",
                "sensor_msgs/msg/JointState",
            ],
        ),
        (
            &["--laser", "--tilt", "/joint_states:elbow"],
            &["/joint_states", "\"elbow\"", "pan, tilt"],
        ),
        (
            &["--laser", "--tilt", "tf:map:laser"],
            &[
                "no chain of transforms connects map and laser",
                "tilt_mount",
            ],
        ),
        (
            &["--laser", "--tilt", "tf:base_link:laser"],
            &["tilt_mount → laser", "would extrapolate"],
        ),
        (&["--laser"], &["/servo/state"]),
    ];
    for (flags, expected) in cases {
        let stderr = refusal(&input, &calib, &out, flags);
        for part in expected.iter().copied().chain([file.as_str()]) {
            assert!(stderr.contains(part), "{flags:?}: {part:?} not in {stderr}");
        }
    }
    // No intrinsics anywhere: the file has no [camera] and the recording no CameraInfo.
    let no_camera = calibration_without_camera(dir.path(), m);
    let flags = [
        "--laser",
        "--tilt",
        "tilt",
        "--camera",
        "/usb_cam/image_raw",
    ];
    let stderr = refusal(&input, &no_camera, &out, &flags);
    for part in [
        no_camera.display().to_string().as_str(),
        "no [camera] section",
        file.as_str(),
        "sensor_msgs/msg/CameraInfo on /usb_cam/camera_info",
    ] {
        assert!(stderr.contains(part), "{part:?} not in {stderr}");
    }
    assert!(!out.exists(), "nothing written on a refusal");
}

#[test]
fn calibrate_scanner_on_laserscan_and_jointstate_recovers_the_lever_arm_zero_and_lag() {
    let Some(python) = python() else { return };
    let dir = tempfile::tempdir().expect("temp dir");
    let compiled = Scene::room_corner().compile_at(0.0).expect("scene");
    let m = truth();
    // ±40° at 30°/s, as the calibration guide asks of a calibration session.
    let nod = Nod {
        amplitude_rad: 40_f64.to_radians(),
        speed_rad_per_s: 30_f64.to_radians(),
    };
    let seconds = 12.0;
    let recording = json!({
        "scan": laser_scans(&compiled, &m, nod, seconds),
        "joints": joint_states(&m, nod, seconds),
    });
    let input = write_mcap(&python, dir.path(), "corner", &recording);
    let output = dir.path().join("calibration.toml");
    let report = common::json_of(&scanrig(&[
        "calibrate",
        "scanner",
        "--mcap",
        input.to_str().unwrap(),
        "--laser",
        "--tilt",
        "/joint_states:tilt",
        "--floor-level",
        "--walls-plumb",
        "-o",
        output.to_str().unwrap(),
        "--json",
    ]));
    let found = |key: &str| report[key].as_f64().unwrap_or(f64::NAN);
    let errors = [
        (found("dx_m") - m.dx_m) * 1e3,
        (found("dz_m") - m.dz_m) * 1e3,
        (found("servo_zero_rad") - m.servo_zero_rad).to_degrees(),
        (found("servo_lag_s") - m.servo_lag_s) * 1e3,
    ];
    eprintln!("errors dx, dz mm, zero deg, lag ms: {errors:?}; {report}");
    assert!(errors[0].abs() < 3.0, "dx {} mm", errors[0]);
    assert!(errors[1].abs() < 3.0, "dz {} mm", errors[1]);
    assert!(errors[2].abs() < 0.2, "zero {} deg", errors[2]);
    assert!(errors[3].abs() < 5.0, "lag {} ms", errors[3]);
    assert_eq!(
        found("servo_gain_rad_per_us"),
        ScannerMechanics::nominal().servo_gain_rad_per_us,
        "a joint's angle has no gain to fit"
    );
    // A measured joint has no servo model: nothing about polling, gain or deadband is said.
    let warnings = report["warnings"].to_string();
    for servo_only in ["polled", "poll_hz", "deadband", "as asked", "servo_gain"] {
        assert!(
            !warnings.contains(servo_only),
            "{servo_only:?} in {warnings}"
        );
    }
}

#[test]
fn a_laserscan_whose_cdr_does_not_decode_is_refused_with_its_file_and_topic() {
    use scanrig_log::msg::sensor_msgs::LaserScan;
    use scanrig_log::{LogWriter, MessageTimes, WriterOptions};
    let dir = tempfile::tempdir().expect("temp dir");
    let input = dir.path().join("torn.mcap");
    let writer = LogWriter::create(&input, WriterOptions::default()).expect("created");
    let scan = writer.add_channel::<LaserScan>("/scan").expect("channel");
    let message = LaserScan {
        ranges: vec![1.0; 100],
        ..LaserScan::default()
    };
    let mut bytes = scanrig_log::msg::encode(&message).expect("encodes");
    bytes.truncate(bytes.len() / 2);
    let times = MessageTimes {
        log_time_ns: T0_NS as u64,
        publish_time_ns: T0_NS as u64,
    };
    writer
        .write_raw(scan.id(), None, times, &bytes)
        .expect("written");
    writer.finish().expect("finished");
    let calib = calibration(dir.path(), truth());
    let stderr = refusal(
        &input,
        &calib,
        &dir.path().join("out"),
        &["--laser", "--tilt", "tilt"],
    );
    for part in [
        input.display().to_string().as_str(),
        "/scan",
        "sensor_msgs/msg/LaserScan",
    ] {
        assert!(stderr.contains(part), "{part:?} not in {stderr}");
    }
}

/// Still checkerboard poses for the target-based extrinsics: the default schedule's first
/// eight, each held long enough for a whole sweep, as the demo's.
const BOARD_POSES: usize = 8;
const BOARD_DWELL_S: f64 = 4.5;
const BOARD_START_S: f64 = 0.5;

/// The calibration area with the board through [`BOARD_POSES`] still poses.
fn board_scene() -> Scene {
    let mut scene = Scene::calibration_area();
    let schedule = scene.schedule.as_mut().expect("a schedule");
    let defaults = calibration_schedule(&schedule.target, BOARD_START_S);
    schedule.start_s = BOARD_START_S;
    schedule.poses = defaults
        .poses
        .iter()
        .take(BOARD_POSES)
        .map(|&p| ScheduledPose {
            dwell_s: BOARD_DWELL_S,
            ..p
        })
        .collect();
    scene
}

/// The camera's true pose: the nominal one turned by about a degree and shifted by about a
/// centimetre, so that a fit left at its start is far outside the targets.
fn true_camera_from_rig() -> scanrig_core::rig::RigToCamera {
    let (a, b) = (1.0_f64.to_radians(), -0.7_f64.to_radians());
    // About the camera's x, then its y.
    let turn = [
        [b.cos(), a.sin() * b.sin(), a.cos() * b.sin()],
        [0.0, a.cos(), -a.sin()],
        [-b.sin(), a.sin() * b.cos(), a.cos() * b.cos()],
    ];
    let tweak =
        scanrig_core::rig::RigidTransform::from_rotation_matrix(&turn, [0.012, -0.008, 0.006]);
    tweak.compose(&Calibration::nominal().camera_from_rig)
}

/// The true camera's frames of `scene` at 2 Hz: one render per board pose, sent at every
/// instant the board stood there (and the parked board's before and after).
fn board_images(dir: &Path, scene: &Scene, camera: RigCamera, seconds: f64) -> Value {
    let mut frames: Vec<Value> = Vec::new();
    let mut last: Option<(Option<scanrig_sim::scene::Pose>, usize)> = None;
    for k in 0..=(seconds * 2.0) as usize {
        let t = k as f64 * 0.5 + 0.25;
        let pose = scene.board_pose_at(t);
        let index = match last {
            Some((p, i)) if p == pose => i,
            _ => {
                let image = render(&scene.scene_at(t), camera);
                let raw = format!("board_{}.rgb", frames.len());
                std::fs::write(dir.join(&raw), image.as_raw()).expect("pixels written");
                frames.push(json!({"raw": raw, "stamps_ns": []}));
                frames.len() - 1
            }
        };
        last = Some((pose, index));
        frames[index]["stamps_ns"]
            .as_array_mut()
            .expect("stamps")
            .push(json!(ns(t)));
    }
    let size = CameraModel::nominal();
    json!({
        "topic": "/usb_cam/image_raw", "frame_id": "usb_cam", "width": size.width,
        "height": size.height, "encoding": "rgb8", "frames": frames,
    })
}

/// `calibrate extrinsics --mcap --board` on a LaserScan + JointState + Image recording of the
/// board's still poses, with a calibration file that leaves the intrinsics to the
/// recording's CameraInfo: T_cam←rig within the native path's targets (0.2°, 5 mm; see
/// `process.rs`), from the nominal pose a degree and a centimetre away; the file stays
/// without [camera]. `calibrate intrinsics --mcap --camera` finds the rendering camera from
/// the same frames.
#[test]
fn calibrate_extrinsics_on_laserscan_jointstate_and_image_finds_the_camera_within_0_2_deg_and_5_mm()
{
    let Some(python) = python() else { return };
    let dir = tempfile::tempdir().expect("temp dir");
    let scene = board_scene();
    let seconds = BOARD_START_S + BOARD_POSES as f64 * BOARD_DWELL_S;
    let compiled: Vec<CompiledScene> = (0..BOARD_POSES)
        .map(|i| {
            let t = BOARD_START_S + (i as f64 + 0.5) * BOARD_DWELL_S;
            scene.compile_at(t).expect("scene")
        })
        .collect();
    let scene_at = |t: f64| {
        let i = ((t - BOARD_START_S) / BOARD_DWELL_S).floor().max(0.0) as usize;
        &compiled[i.min(BOARD_POSES - 1)]
    };
    let m = truth();
    // ±40° at 40°/s: a sweep of 2 s, a whole one in every pose.
    let nod = Nod {
        amplitude_rad: 40_f64.to_radians(),
        speed_rad_per_s: 40_f64.to_radians(),
    };
    let camera = RigCamera {
        model: CameraModel::nominal(),
        camera_from_rig: true_camera_from_rig(),
    };
    let recording = json!({
        "scan": laser_scans_of(scene_at, &m, nod, seconds - 0.3),
        "joints": joint_states(&m, nod, seconds),
        "image": board_images(dir.path(), &scene, camera, seconds),
        "camera_info": camera_info(&camera.model, seconds),
    });
    let input = write_mcap(&python, dir.path(), "board", &recording);
    let output = calibration_without_camera(dir.path(), m);
    let run = scanrig(&[
        "calibrate",
        "extrinsics",
        "--mcap",
        input.to_str().unwrap(),
        "--board",
        "8x6",
        "--square",
        "0.06",
        "--laser",
        "--tilt",
        "/joint_states:tilt",
        "--camera",
        "/usb_cam/image_raw",
        "-o",
        output.to_str().unwrap(),
        "--json",
    ]);
    assert_says_intrinsics_from_camera_info(&run);
    let json = common::json_of(&run);
    assert_eq!(
        json["intrinsics_from"],
        "the recording's sensor_msgs/msg/CameraInfo on /usb_cam/camera_info"
    );
    let written = PartialCalibration::load(&output).expect("written");
    assert_eq!(written.camera, None, "the intrinsics stay the recording's");
    let (rotation_deg, translation_mm) =
        common::transform_error(&written.camera_from_rig, &camera.camera_from_rig);
    eprintln!(
        "target extrinsics from LaserScan + JointState + Image ({}): {} poses, rotation \
         {rotation_deg:.3}°, translation {translation_mm:.1} mm off the truth",
        json["method"],
        json["poses"].as_array().map_or(0, Vec::len),
    );
    assert!(
        json["poses"]
            .as_array()
            .is_some_and(|p| p.len() >= BOARD_POSES),
        "{json}"
    );
    assert!(rotation_deg < 0.2, "rotation {rotation_deg}°");
    assert!(translation_mm < 5.0, "translation {translation_mm} mm");

    // The intrinsics from the same frames of the driver's topic: fx, fy within 0.3 % and the
    // principal point within 1.5 px of the camera that rendered them (eight poses; the demo's
    // twenty reach 0.2 % and 0.5 px).
    let intrinsics = common::json_of(&scanrig(&[
        "calibrate",
        "intrinsics",
        "--mcap",
        input.to_str().unwrap(),
        "--camera",
        "/usb_cam/image_raw",
        "--board",
        "8x6",
        "--square",
        "0.06",
        "-o",
        dir.path().join("intrinsics.toml").to_str().unwrap(),
        "--json",
    ]));
    let truth = CameraModel::nominal();
    let get = |key: &str| intrinsics[key].as_f64().unwrap_or(f64::NAN);
    let (fx, fy) = (get("fx") / truth.fx - 1.0, get("fy") / truth.fy - 1.0);
    let (cx, cy) = (get("cx") - truth.cx, get("cy") - truth.cy);
    eprintln!(
        "intrinsics from /usb_cam/image_raw: fx {:+.3} %, fy {:+.3} %, cx {cx:+.2} px, cy {cy:+.2} px, {} views",
        fx * 100.0,
        fy * 100.0,
        intrinsics["views_used"]
    );
    assert!(intrinsics["views_used"].as_u64() >= Some(BOARD_POSES as u64 - 1));
    assert!(fx.abs() < 0.003 && fy.abs() < 0.003, "fx {fx}, fy {fy}");
    assert!(cx.abs() < 1.5 && cy.abs() < 1.5, "cx {cx} px, cy {cy} px");
}
