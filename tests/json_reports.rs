//! Every command's `--json` object has the top-level keys its report type documents: the
//! real binary on real inputs (a recording of every message type, correspondences and
//! checkerboard views rendered from the virtual rig's true camera, the URG emulator). The
//! keys of `process` and `calibrate extrinsics --board` are pinned in tests/process.rs (on
//! the demo's recordings), as are those of `calibrate scanner`.

mod common;

use std::path::Path;
use std::sync::Arc;

use common::{assert_keys, json_of, scanrig, start_sim, stop_cleanly, write_every_type};
use scanrig_calib::Correspondence;
use scanrig_core::clock::HostClock;
use scanrig_core::geometry::RigCamera;
use scanrig_devices::camera::PixelEncoding;
use scanrig_sim::camera::{SimCamera, SimCameraConfig};
use scanrig_sim::rig::TrueRig;
use scanrig_sim::scene::{Scene, intrinsics_schedule};
use scanrig_sim::urg::serve::{self, Endpoint};
use scanrig_sim::urg::{EmulatorConfig, UrgEmulator};

/// `calibrate extrinsics --pairs` fits' quality keys, shared by every model.
const QUALITY: [&str; 8] = [
    "mean_px",
    "rms_px",
    "max_px",
    "loo_mean_px",
    "loo_rms_px",
    "loo_max_px",
    "errors_px",
    "loo_errors_px",
];

/// T_cam←rig and its standard deviations.
const POSE: [&str; 4] = [
    "rotation_xyzw",
    "translation_m",
    "rotation_std_dev_deg",
    "translation_std_dev_m",
];

fn with(keys: &[&'static str], more: &[&[&'static str]]) -> Vec<&'static str> {
    let mut all = keys.to_vec();
    for m in more {
        all.extend_from_slice(m);
    }
    all
}

#[test]
fn info_and_recover() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("every_type.mcap");
    write_every_type(&path);
    let json = json_of(&scanrig(&["info", "--json", path.to_str().unwrap()]));
    let files = json.as_array().expect("one object per file");
    assert_eq!(files.len(), 1);
    assert_keys(
        &files[0],
        &[
            "path",
            "storage",
            "file_bytes",
            "profile",
            "library",
            "has_summary",
            "complete",
            "messages",
            "start_ns",
            "end_ns",
            "duration_s",
            "topics",
            "metadata",
            "attachments",
            "drops",
            "damage",
            "from_summary",
            "clock",
            "clock_problem",
        ],
    );

    let copy = dir.path().join("recovered.mcap");
    let out = scanrig(&[
        "recover",
        path.to_str().unwrap(),
        "-o",
        copy.to_str().unwrap(),
        "--json",
    ]);
    let json: serde_json::Value = serde_json::from_slice(&out.stdout).expect("JSON");
    assert_keys(
        &json,
        &[
            "messages",
            "channels",
            "metadata",
            "attachments",
            "damage",
            "summary_damage",
            "bytes_lost",
            "orphan_messages",
            "data_end_seen",
        ],
    );
}

/// Pairs of a grid of rig-frame points 1.5–3 m ahead and their pixels through `camera`.
fn write_pairs(camera: &RigCamera, path: &Path) {
    let mut pairs = Vec::new();
    for i in 0..4 {
        for j in 0..5 {
            for k in 0..3 {
                let point_m = [
                    1.5 + 0.5 * f64::from(i),
                    -0.6 + 0.3 * f64::from(j),
                    -0.3 + 0.3 * f64::from(k) + 0.05 * f64::from(j),
                ];
                if let Some(pixel) = camera.project(point_m) {
                    pairs.push(Correspondence { point_m, pixel });
                }
            }
        }
    }
    scanrig_calib::write_pairs(path, &pairs).unwrap();
}

#[test]
fn calibrate_extrinsics_from_pairs_by_model() {
    let dir = tempfile::tempdir().unwrap();
    let truth = TrueRig::default().calibration();
    let pairs = dir.path().join("pairs.csv");
    write_pairs(&RigCamera::from_calibration(&truth), &pairs);
    let intrinsics = dir.path().join("intrinsics.toml");
    truth.save(&intrinsics).unwrap();
    let output = dir.path().join("calibration.toml");
    let run = |extra: &[&str]| {
        let mut args = vec![
            "calibrate",
            "extrinsics",
            "--pairs",
            pairs.to_str().unwrap(),
            "-o",
            output.to_str().unwrap(),
            "--json",
        ];
        args.extend_from_slice(extra);
        json_of(&scanrig(&args))
    };
    let pose = run(&["--intrinsics", intrinsics.to_str().unwrap()]);
    assert_keys(
        &pose,
        &with(
            &[
                "model", "method", "std_dev", "points", "inliers", "outliers", "planar",
            ],
            &[&POSE, &QUALITY],
        ),
    );
    let paper = run(&["--model", "paper"]);
    assert_keys(
        &paper,
        &with(
            &[
                "model",
                "method",
                "paper_cx",
                "paper_cy",
                "paper_cx_std_dev",
                "paper_cy_std_dev",
                "std_dev",
                "points",
            ],
            &[&QUALITY],
        ),
    );
    let projection = run(&[]);
    assert_keys(
        &projection,
        &with(
            &[
                "model",
                "method",
                "intrinsics",
                "fx",
                "fy",
                "cx",
                "cy",
                "skew",
                "projection",
                "std_dev",
                "points",
            ],
            &[&POSE, &QUALITY],
        ),
    );
}

/// Renders the checkerboard's intrinsics poses through the true camera into `dir`.
fn write_board_views(dir: &Path, views: usize) {
    let mut scene = Scene::calibration_area();
    let schedule = intrinsics_schedule("board", 10.0);
    scene.schedule = Some(schedule.clone());
    let mut config = SimCameraConfig::new(RigCamera::from_calibration(
        &TrueRig::default().calibration(),
    ));
    config.encoding = PixelEncoding::Mono8;
    let mut camera = SimCamera::new(&config, scene).unwrap();
    for pose in 0..views.min(schedule.poses.len()) {
        let t_s = schedule.pose_start_s(pose) + 1.0;
        let frame = camera
            .frame((t_s * config.timing.rate_hz).round() as u64)
            .unwrap();
        image::save_buffer(
            dir.join(format!("view_{pose:02}.png")),
            &frame.data,
            frame.width,
            frame.height,
            image::ExtendedColorType::L8,
        )
        .unwrap();
    }
}

#[test]
fn calibrate_intrinsics_from_images() {
    let dir = tempfile::tempdir().unwrap();
    let images = dir.path().join("images");
    std::fs::create_dir_all(&images).unwrap();
    write_board_views(&images, 6);
    let output = dir.path().join("calibration.toml");
    let json = json_of(&scanrig(&[
        "calibrate",
        "intrinsics",
        "--images",
        images.to_str().unwrap(),
        "--board",
        "8x6",
        "--square",
        "0.06",
        "-o",
        output.to_str().unwrap(),
        "--json",
    ]));
    assert_keys(
        &json,
        &[
            "fx",
            "fy",
            "cx",
            "cy",
            "distortion",
            "width",
            "height",
            "mean_px",
            "rms_px",
            "max_px",
            "residual_std_dev_px",
            "std_dev",
            "views",
            "views_used",
            "views_rejected",
            "images_without_board",
            "images",
            "zhang",
            "output",
        ],
    );
    assert_keys(&json["views"][0], &["name", "used", "rms_px", "max_px"]);
    assert_keys(&json["images"][0], &["name", "found"]);
}

#[test]
fn urg_info_and_scan() {
    let clock = HostClock::start();
    let emulator = UrgEmulator::in_room(EmulatorConfig::default(), clock.now_ns()).unwrap();
    let runner =
        serve::serve_tcp(emulator, Arc::new(clock), "127.0.0.1:0".parse().unwrap()).unwrap();
    let Endpoint::Tcp(addr) = runner.endpoint() else {
        panic!("served over TCP")
    };
    let addr = addr.to_string();
    let info = json_of(&scanrig(&["urg", "info", "--tcp", &addr, "--json"]));
    assert_keys(&info, &["version", "parameters", "status"]);
    let scan = json_of(&scanrig(&[
        "urg", "scan", "--tcp", &addr, "--scans", "3", "--json",
    ]));
    assert_keys(&scan, &["scans", "period_ms", "driver"]);
    assert_keys(
        &scan["scans"][0],
        &["timestamp_ms", "host_receive_ns", "first_step", "ranges_mm"],
    );
    runner.stop().unwrap();
}

/// The first line `scanrig sim --json ARGS…` prints, then the emulator is stopped (SIGTERM).
fn sim_started(args: &[&str]) -> serde_json::Value {
    let runtime = tempfile::tempdir().unwrap();
    let (sim, started) = start_sim(args, runtime.path());
    stop_cleanly(sim);
    started
}

#[test]
fn sim_emulators() {
    assert_keys(&sim_started(&["maestro"]), &["path"]);
    assert_keys(
        &sim_started(&["urg", "--tcp", "127.0.0.1:0"]),
        &["device", "model", "tcp"],
    );
    assert_keys(&sim_started(&["urg"]), &["device", "model", "path"]);
}
