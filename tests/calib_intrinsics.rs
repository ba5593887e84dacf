//! Camera intrinsics on the virtual rig: checkerboard views rendered through the *true*
//! camera with realistic sensor noise, calibrated by `scanrig::calib`, compared with the
//! truth and with OpenCV's `calibrateCamera` on the same images.

mod common;

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use scanrig::calib::{BoardSize, detect_board};
use scanrig::camera::PixelEncoding;
use scanrig::geometry::RigCamera;
use scanrig::rig::CameraModel;
use scanrig::sim::camera::{SimCamera, SimCameraConfig};
use scanrig::sim::rig::TrueRig;
use scanrig::sim::scene::{Pose, Scene, ScheduledPose, Shape, calibration_schedule};

/// One rendered view: the image (mono, row-major) and where the truth projects the corners.
struct Rendered {
    width: u32,
    height: u32,
    gray: Vec<u8>,
    truth_px: Vec<[f64; 2]>,
}

/// The 16 poses of the default schedule plus 4 that put the board into the image's corners,
/// where distortion is strongest.
fn schedule_20() -> scanrig::sim::scene::TargetSchedule {
    let mut schedule = calibration_schedule("board", 10.0);
    // In pose 9 a box hides the board's lower corner from the camera (the detector rightly
    // finds no full grid there): lift the board clear of it.
    schedule.poses[9].pose.position_m[2] += 0.12;
    // (distance ahead, offset left, height, lean back °, turn left °), as the default's.
    for (x, y, z, lean_deg, turn_deg) in [
        (1.05, 0.22, 0.22, 20.0, -30.0),
        (1.05, -0.22, 0.22, -20.0, 30.0),
        (1.10, 0.22, -0.08, -25.0, -20.0),
        (1.10, -0.22, -0.08, 25.0, 20.0),
    ] {
        schedule.poses.push(ScheduledPose {
            dwell_s: 5.0,
            pose: Pose {
                position_m: [x, y, z],
                rpy_deg: [90.0 - lean_deg, 0.0, -90.0 + turn_deg],
            },
        });
    }
    schedule
}

fn true_camera() -> RigCamera {
    RigCamera::from_calibration(&TrueRig::default().calibration())
}

/// Renders the 20 views once per test binary (debug rendering is the slow part).
fn views() -> &'static [Rendered] {
    static VIEWS: OnceLock<Vec<Rendered>> = OnceLock::new();
    VIEWS.get_or_init(|| {
        let mut scene = Scene::calibration_area();
        let schedule = schedule_20();
        scene.schedule = Some(schedule.clone());
        let camera = true_camera();
        let mut config = SimCameraConfig::new(camera);
        config.encoding = PixelEncoding::Mono8;
        config.seed = 7;
        let mut sim = SimCamera::new(&config, scene).expect("camera");
        (0..schedule.poses.len())
            .map(|pose| {
                let t_s = schedule.pose_start_s(pose) + 1.0;
                let index = (t_s * config.timing.rate_hz).round() as u64;
                let frame = sim.frame(index).expect("frame");
                let compiled = sim.cache().scene().compile_at(t_s).expect("scene");
                let board = compiled.surface_id("board").expect("board");
                let Some(Shape::Checkerboard(b)) = compiled.surface(board).map(|s| &s.shape) else {
                    panic!("no board")
                };
                let truth_px = b
                    .inner_corners_m()
                    .into_iter()
                    .map(|c| {
                        camera
                            .project_into_image(c)
                            .unwrap_or_else(|| panic!("pose {pose}: a corner is off the image"))
                    })
                    .collect();
                Rendered {
                    width: frame.width,
                    height: frame.height,
                    gray: frame.data,
                    truth_px,
                }
            })
            .collect()
    })
}

/// View `i` alone (for debugging the detector).
fn views_subset(i: usize) -> Rendered {
    let dir = PathBuf::from("/tmp/intr/views");
    let img = image::open(dir.join(format!("view_{i:02}.png")))
        .unwrap()
        .to_luma8();
    Rendered {
        width: img.width(),
        height: img.height(),
        gray: img.into_raw(),
        truth_px: vec![],
    }
}

fn save_png(view: &Rendered, path: &Path) {
    image::save_buffer(
        path,
        &view.gray,
        view.width,
        view.height,
        image::ExtendedColorType::L8,
    )
    .expect("png");
}

/// Writes the views as PNGs plus `truth.json` into `dir`.
fn write_views(dir: &Path) -> Vec<PathBuf> {
    let mut truth = Vec::new();
    let paths = views()
        .iter()
        .enumerate()
        .map(|(i, v)| {
            let path = dir.join(format!("view_{i:02}.png"));
            save_png(v, &path);
            truth.push(serde_json::json!({"image": path, "corners": v.truth_px}));
            path
        })
        .collect();
    std::fs::write(
        dir.join("truth.json"),
        serde_json::to_vec(&truth).expect("json"),
    )
    .expect("truth");
    paths
}

/// Not a check: writes the rendered views into `$SCANRIG_DUMP_DIR` for inspection.
#[test]
#[ignore]
fn dump_rendered_views() {
    let dir = PathBuf::from(std::env::var_os("SCANRIG_DUMP_DIR").expect("SCANRIG_DUMP_DIR"));
    std::fs::create_dir_all(&dir).unwrap();
    write_views(&dir);
    let truth: CameraModel = true_camera().model;
    eprintln!("{truth:?}");
}

const BOARD: BoardSize = BoardSize { cols: 8, rows: 6 };

fn gray(view: &Rendered) -> image::GrayImage {
    image::GrayImage::from_raw(view.width, view.height, view.gray.clone()).expect("size")
}

/// Index of the true corner nearest each detected one.
fn nearest_truth(view: &Rendered, corners: &[[f64; 2]]) -> Vec<(usize, f64)> {
    corners
        .iter()
        .map(|d| {
            view.truth_px
                .iter()
                .map(|t| (d[0] - t[0]).hypot(d[1] - t[1]))
                .enumerate()
                .min_by(|a, b| a.1.total_cmp(&b.1))
                .expect("corners")
        })
        .collect()
}

/// RMS and max of detected vs true corners over all views (the rendering noise floor).
fn detection_error(detected: &[Vec<[f64; 2]>]) -> (f64, f64) {
    let errors: Vec<f64> = views()
        .iter()
        .zip(detected)
        .flat_map(|(view, corners)| nearest_truth(view, corners))
        .map(|(_, e)| e)
        .collect();
    let rms = (errors.iter().map(|e| e * e).sum::<f64>() / errors.len() as f64).sqrt();
    (rms, errors.iter().copied().fold(0.0, f64::max))
}

/// Whether detected corner k is true corner perm[k] under one of the grid's symmetries
/// (the board's own frame is arbitrary up to those; the order must be a grid order).
fn is_grid_order(perm: &[usize], board: BoardSize) -> bool {
    let (c, r) = (board.cols as usize, board.rows as usize);
    let maps: [&dyn Fn(usize, usize) -> usize; 4] = [
        &|i, j| j * c + i,
        &|i, j| j * c + (c - 1 - i),
        &|i, j| (r - 1 - j) * c + i,
        &|i, j| (r - 1 - j) * c + (c - 1 - i),
    ];
    maps.iter()
        .any(|m| (0..r).all(|j| (0..c).all(|i| perm.get(j * c + i) == Some(&m(i, j)))))
}

#[test]
fn the_detector_finds_every_grid_in_order_within_a_tenth_of_a_pixel() {
    let mut detected = Vec::new();
    let mut failures = Vec::new();
    for (i, v) in views().iter().enumerate() {
        match detect_board(&gray(v), BOARD) {
            Some(corners) => {
                let matched = nearest_truth(v, &corners);
                let perm: Vec<usize> = matched.iter().map(|m| m.0).collect();
                let worst = matched.iter().map(|m| m.1).fold(0.0, f64::max);
                if !is_grid_order(&perm, BOARD) || worst > 1.0 {
                    failures.push(format!("view {i}: wrong order or corner ({worst:.2} px)"));
                } else {
                    detected.push(corners);
                }
            }
            None => failures.push(format!("view {i}: no board found")),
        }
    }
    assert!(failures.is_empty(), "{failures:#?}");
    let (rms, max) = detection_error(&detected);
    eprintln!("detected vs true corners: RMS {rms:.4} px, max {max:.4} px");
    assert!(rms < 0.1, "RMS {rms} px");
    assert!(max < 0.5, "max {max} px");
}

#[test]
#[ignore]
fn debug_one_view() {
    let i: usize = std::env::var("VIEW").unwrap().parse().unwrap();
    let v = &views_subset(i);
    eprintln!("{:?}", detect_board(&gray(v), BOARD).map(|c| c.len()));
}
