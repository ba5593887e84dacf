//! The field bring-up commands against the emulators: `scanrig urg info|scan` on a URG
//! emulator over TCP, and `scanrig sim maestro` driven by the servo driver.

mod common;

use std::sync::Arc;
use std::time::Duration;

use common::*;
use scanrig_core::clock::HostClock;
use scanrig_devices::servo::device::{DeviceConfig, MaestroDevice, open_serial};
use scanrig_sim::urg::serve::{self, Endpoint};
use scanrig_sim::urg::{EmulatorConfig, UrgEmulator};

fn urg_over_tcp() -> (serve::Runner, String) {
    let clock = HostClock::start();
    let emulator = UrgEmulator::in_room(EmulatorConfig::default(), clock.now_ns()).unwrap();
    let runner =
        serve::serve_tcp(emulator, Arc::new(clock), "127.0.0.1:0".parse().unwrap()).unwrap();
    let Endpoint::Tcp(addr) = runner.endpoint() else {
        unreachable!()
    };
    (runner, addr.to_string())
}

#[test]
fn urg_info_names_the_sensor_and_its_geometry() {
    let (runner, addr) = urg_over_tcp();
    let out = scanrig(&["urg", "info", "--tcp", &addr]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{out:?}");
    assert!(
        text.contains("UBG-04LX-F01") && text.contains("steps 44–725 of 1024"),
        "{text}"
    );
    let out = scanrig(&["urg", "info", "--tcp", &addr, "--json"]);
    let json: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(json["parameters"]["dmax_mm"], 5600);
    runner.stop().unwrap();
}

#[test]
fn urg_scan_prints_scans_and_the_measured_period() {
    let (runner, addr) = urg_over_tcp();
    let out = scanrig(&["urg", "scan", "--tcp", &addr, "--scans", "12", "--json"]);
    assert!(out.status.success(), "{out:?}");
    let json: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let scans = json["scans"].as_array().unwrap();
    assert_eq!(scans.len(), 12);
    assert_eq!(scans[0]["ranges_mm"].as_array().unwrap().len(), 682);
    let period = json["period_ms"].as_f64().unwrap();
    assert!((period - 25.0).abs() < 0.5, "{period}");
    runner.stop().unwrap();
}

#[test]
fn a_missing_port_is_a_clear_error() {
    let out = scanrig(&["urg", "info", "--port", "/dev/does-not-exist"]);
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("/dev/does-not-exist") && err.contains("cannot open"),
        "{err}"
    );
}

#[test]
fn sim_maestro_serves_the_servo_driver() {
    let runtime = tempfile::tempdir().unwrap();
    let (sim, json) = start_sim(&["maestro"], runtime.path());
    let path = std::path::PathBuf::from(json["path"].as_str().unwrap());
    let port = open_serial(&path, 115_200).unwrap();
    let mut device = MaestroDevice::new(port, DeviceConfig::default());
    device.set_target(0, 7000).unwrap();
    std::thread::sleep(Duration::from_millis(30));
    assert_eq!(device.get_position(0).unwrap().value, 7000);
    stop_cleanly(sim);
    assert!(!path.exists(), "the link goes with the emulator");
}

#[test]
fn sim_writes_its_ground_truth() {
    let runtime = tempfile::tempdir().unwrap();
    let truth = runtime.path().join("truth");
    let (sim, _) = start_sim(&["--truth", truth.to_str().unwrap()], runtime.path());
    // At exit the whole rig prints its emulators' counters.
    let stopped: serde_json::Value = serde_json::from_str(stop_cleanly(sim).trim()).unwrap();
    assert!(stopped["urg"]["requests"].is_u64(), "{stopped}");
    assert!(stopped["maestro"]["bytes_received"].is_u64(), "{stopped}");
    let calibration =
        scanrig_core::rig::Calibration::load(&truth.join("calibration.toml")).unwrap();
    assert_eq!(
        calibration,
        scanrig_sim::rig::TrueRig::default().calibration()
    );
    let scene: toml::Value =
        toml::from_str(&std::fs::read_to_string(truth.join("scene_truth.toml")).unwrap()).unwrap();
    let seen_by_both = scene["corner"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|c| c.get("pixel").is_some() && c.get("laser").is_some())
        .count();
    assert!(
        seen_by_both >= 24,
        "{seen_by_both} box corners seen by both sensors"
    );
}

/// The built-in room corner (`--scene room-corner`): every return of an ideal sweep on its
/// floor or one of its two walls, each seen at length.
#[test]
fn sim_snapshot_of_the_built_in_room_corner() {
    use scanrig_sim::scene::{FLOOR_Z_M, ROOM_CORNER_APEX_M};
    let dir = tempfile::tempdir().unwrap();
    let out = scanrig(&[
        "sim",
        "--ideal",
        "--scene",
        "room-corner",
        "snapshot",
        "--out",
        dir.path().to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{out:?}");
    let ply = std::fs::read(dir.path().join("snapshot.ply")).unwrap();
    let mut on = [0usize; 3];
    for [x, y, z] in ply_points(&ply) {
        let off = [
            (z - FLOOR_Z_M).abs(),
            (x + y - ROOM_CORNER_APEX_M).abs() * std::f64::consts::FRAC_1_SQRT_2,
            (x - y - ROOM_CORNER_APEX_M).abs() * std::f64::consts::FRAC_1_SQRT_2,
        ];
        let (surface, distance) = off
            .iter()
            .copied()
            .enumerate()
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .unwrap();
        assert!(
            distance < 0.005,
            "({x}, {y}, {z}) on none of the corner's surfaces"
        );
        on[surface] += 1;
    }
    assert!(
        on.iter().all(|&n| n > 2_000),
        "floor, left, right wall: {on:?}"
    );
}

#[test]
fn sim_names_a_scene_it_does_not_know() {
    let out = scanrig(&[
        "sim",
        "--scene",
        "room-corer",
        "snapshot",
        "--out",
        "/nonexistent",
    ]);
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains(
            "--scene room-corer: neither a built-in scene (calibration-area, room-corner) nor a file"
        ),
        "{stderr}"
    );
}

/// The x, y, z of every vertex of a binary little-endian PLY whose first three properties
/// are them, as floats.
fn ply_points(ply: &[u8]) -> Vec<[f64; 3]> {
    let end = b"end_header\n";
    let body = ply.windows(end.len()).position(|w| w == end).unwrap() + end.len();
    let header = String::from_utf8_lossy(&ply[..body]);
    let stride: usize = header
        .lines()
        .filter_map(|l| l.strip_prefix("property "))
        .map(|p| match p.split_whitespace().next() {
            Some("float") => 4,
            Some("uchar") => 1,
            other => panic!("property type {other:?}"),
        })
        .sum();
    ply[body..]
        .chunks_exact(stride)
        .map(|r| {
            std::array::from_fn(|k| {
                f64::from(f32::from_le_bytes(r[4 * k..4 * k + 4].try_into().unwrap()))
            })
        })
        .collect()
}

#[test]
fn sim_snapshot_renders_a_frame_and_casts_a_sweep() {
    let dir = tempfile::tempdir().unwrap();
    let out = scanrig(&[
        "sim",
        "--ideal",
        "snapshot",
        "--out",
        dir.path().to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{out:?}");
    let frame = image::open(dir.path().join("snapshot.png")).unwrap();
    assert_eq!((frame.width(), frame.height()), (752, 480));
    let ply = std::fs::read(dir.path().join("snapshot.ply")).unwrap();
    let header = String::from_utf8_lossy(&ply[..200]);
    let vertices: usize = header
        .lines()
        .find_map(|l| l.strip_prefix("element vertex "))
        .unwrap()
        .trim()
        .parse()
        .unwrap();
    // 80 scans of 682 steps; the room is closed, so almost every beam returns.
    assert!(vertices > 50_000, "{vertices}");
    assert!(String::from_utf8_lossy(&out.stdout).contains(&format!("{vertices} points")));
}
