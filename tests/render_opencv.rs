//! The virtual camera against OpenCV: in rendered frames of the checkerboard's calibration
//! poses, OpenCV's detector (`findChessboardCorners` + `cornerSubPix`) finds the corners where
//! the true camera model projects the board's true corners.

mod common;

use common::*;
use scanrig_core::geometry::RigCamera;
use scanrig_core::rig::Calibration;
use scanrig_devices::camera::PixelEncoding;
use scanrig_sim::camera::{SimCamera, SimCameraConfig};
use scanrig_sim::rig::TrueRig;
use scanrig_sim::scene::{Scene, Shape};

#[test]
fn opencv_finds_the_corners_where_the_truth_projects() {
    let Some(python) = python() else { return };
    let dir = tempfile::tempdir().unwrap();
    let scene = Scene::calibration_area();
    let schedule = scene.schedule.clone().unwrap();
    let calibration: Calibration = TrueRig::default().calibration();
    let camera = RigCamera::from_calibration(&calibration);
    let mut config = SimCameraConfig::ideal(camera);
    config.encoding = PixelEncoding::Mono8;
    let mut sim = SimCamera::new(&config, scene).unwrap();
    let mut cases = Vec::new();
    for pose in [0, 3, 7, 8, 11, 14] {
        let t_s = schedule.pose_start_s(pose) + 1.0;
        let frame = sim
            .frame((t_s * config.timing.rate_hz).round() as u64)
            .unwrap();
        let path = dir.path().join(format!("pose_{pose}.png"));
        image::save_buffer(
            &path,
            &frame.data,
            frame.width,
            frame.height,
            image::ExtendedColorType::L8,
        )
        .unwrap();
        let compiled = sim.cache().scene().compile_at(t_s).unwrap();
        let board = compiled.surface_id("board").unwrap();
        let Some(Shape::Checkerboard(b)) = compiled.surface(board).map(|s| &s.shape) else {
            panic!("no board")
        };
        let corners: Vec<[f64; 2]> = b
            .inner_corners_m()
            .into_iter()
            .map(|c| camera.project_into_image(c).unwrap())
            .collect();
        cases.push(serde_json::json!({
            "image": path, "cols": b.inner_corners[0], "rows": b.inner_corners[1], "corners": corners,
        }));
    }
    let cases_path = dir.path().join("cases.json");
    std::fs::write(&cases_path, serde_json::to_vec(&cases).unwrap()).unwrap();
    let out = run_python_tool(&python, "check_opencv_corners.py", &[&cases_path]);
    eprintln!("{out}");
    let rms: f64 = out
        .lines()
        .last()
        .unwrap()
        .split_whitespace()
        .nth(1)
        .unwrap()
        .parse()
        .unwrap();
    assert!(
        rms < 0.1,
        "OpenCV's corners are {rms} px RMS from the true projections"
    );
}
