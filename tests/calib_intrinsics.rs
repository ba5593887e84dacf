//! Camera intrinsics on the virtual rig: checkerboard views rendered through the *true*
//! camera with realistic sensor noise, calibrated by `scanrig_calib`, compared with the
//! truth and with OpenCV's `calibrateCamera` on the same images.

mod common;

use common::{python, run_python_tool};

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use scanrig_calib::{
    Board, BoardSize, CalibError, IntrinsicsOptions, View, calibrate_intrinsics, detect_board,
};
use scanrig_core::geometry::RigCamera;
use scanrig_core::rig::CameraModel;
use scanrig_devices::camera::PixelEncoding;
use scanrig_sim::camera::{SimCamera, SimCameraConfig};
use scanrig_sim::rig::TrueRig;
use scanrig_sim::scene::{Scene, Shape, intrinsics_schedule};

/// One rendered view: the image (mono, row-major) and where the truth projects the corners.
struct Rendered {
    width: u32,
    height: u32,
    gray: Vec<u8>,
    truth_px: Vec<[f64; 2]>,
}

fn true_camera() -> RigCamera {
    RigCamera::from_calibration(&TrueRig::default().calibration())
}

/// Renders the 20 views once per test binary (debug rendering is the slow part).
fn views() -> &'static [Rendered] {
    static VIEWS: OnceLock<Vec<Rendered>> = OnceLock::new();
    VIEWS.get_or_init(|| {
        let mut scene = Scene::calibration_area();
        let schedule = intrinsics_schedule("board", 10.0);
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

const SQUARE_M: f64 = 0.06;

fn board() -> Board {
    Board {
        size: BOARD,
        square_m: SQUARE_M,
    }
}

/// Our detections of every view, in order (all must be found).
fn detections() -> &'static [Vec<[f64; 2]>] {
    static DETECTED: OnceLock<Vec<Vec<[f64; 2]>>> = OnceLock::new();
    DETECTED.get_or_init(|| {
        views()
            .iter()
            .enumerate()
            .map(|(i, v)| detect_board(&gray(v), BOARD).unwrap_or_else(|| panic!("view {i}")))
            .collect()
    })
}

/// Focal (relative, %) and principal-point (px) errors against the truth.
fn errors_vs_truth(fx: f64, fy: f64, cx: f64, cy: f64) -> (f64, f64) {
    let truth = true_camera().model;
    let focal = ((fx - truth.fx) / truth.fx)
        .abs()
        .max(((fy - truth.fy) / truth.fy).abs())
        * 100.0;
    let pp = (cx - truth.cx).hypot(cy - truth.cy);
    (focal, pp)
}

#[test]
fn intrinsics_from_20_rendered_views_match_the_truth_and_opencv() {
    let detected = detections();
    let (floor_rms, _) = detection_error(detected);
    let calib_views: Vec<View> = views()
        .iter()
        .zip(detected)
        .enumerate()
        .map(|(i, (v, corners))| View {
            name: format!("view_{i:02}.png"),
            image_size: [v.width, v.height],
            corners_px: corners.clone(),
        })
        .collect();
    let result = calibrate_intrinsics(&calib_views, board(), &IntrinsicsOptions::default())
        .expect("calibrates");
    let c = result.camera;
    let truth = true_camera().model;
    let (focal_pct, pp_px) = errors_vs_truth(c.fx, c.fy, c.cx, c.cy);
    eprintln!(
        "scanrig: fx {:.3} fy {:.3} cx {:.3} cy {:.3} (truth {} {} {} {}) k {:?} (truth {:?})",
        c.fx,
        c.fy,
        c.cx,
        c.cy,
        truth.fx,
        truth.fy,
        truth.cx,
        truth.cy,
        c.distortion,
        truth.distortion
    );
    eprintln!(
        "scanrig: focal error {focal_pct:.4} %, principal point error {pp_px:.3} px, RMS {:.4} px \
         vs noise floor {floor_rms:.4} px; σ fx {:.3} cx {:.3} cy {:.3}; views used {}",
        result.rms_px,
        result.std_dev.fx,
        result.std_dev.cx,
        result.std_dev.cy,
        result.used_views().count()
    );
    assert!(focal_pct < 0.2, "focal length off by {focal_pct} %");
    assert!(pp_px < 0.5, "principal point off by {pp_px} px");
    assert!(
        (result.rms_px - floor_rms).abs() < 0.1 * floor_rms,
        "RMS {} px vs noise floor {floor_rms} px",
        result.rms_px
    );
    assert_eq!(result.used_views().count(), 20);
    // The truth lies within 3σ of the estimate (the σ are honest).
    for (name, e, t, sd) in [
        ("fx", c.fx, truth.fx, result.std_dev.fx),
        ("fy", c.fy, truth.fy, result.std_dev.fy),
        ("cx", c.cx, truth.cx, result.std_dev.cx),
        ("cy", c.cy, truth.cy, result.std_dev.cy),
    ] {
        assert!((e - t).abs() < 3.0 * sd, "{name} {e} ± {sd}, truth {t}");
    }

    let Some(python) = python() else { return };
    let dir = tempfile::tempdir().expect("tempdir");
    let paths = write_views(dir.path());
    let case = dir.path().join("case.json");
    std::fs::write(
        &case,
        serde_json::to_vec(&serde_json::json!({
            "images": paths, "cols": BOARD.cols, "rows": BOARD.rows, "square_m": SQUARE_M,
        }))
        .expect("json"),
    )
    .expect("case");
    let out = run_python_tool(&python, "opencv_calibrate.py", &[&case]);
    let cv: serde_json::Value = serde_json::from_str(&out).expect("OpenCV's JSON");
    let get = |k: &str| cv[k].as_f64().expect(k);
    let (cv_focal, cv_pp) = errors_vs_truth(get("fx"), get("fy"), get("cx"), get("cy"));
    eprintln!(
        "OpenCV: fx {:.3} fy {:.3} cx {:.3} cy {:.3}; focal error {cv_focal:.4} %, principal \
         point error {cv_pp:.3} px, RMS {:.4} px, {} views",
        get("fx"),
        get("fy"),
        get("cx"),
        get("cy"),
        get("rms_px"),
        cv["found"].as_array().map_or(0, Vec::len)
    );
    assert!(
        focal_pct <= cv_focal && pp_px <= cv_pp,
        "scanrig ({focal_pct} %, {pp_px} px) is worse than OpenCV ({cv_focal} %, {cv_pp} px)"
    );
}

#[test]
fn too_few_views_is_a_clear_error() {
    let detected = detections();
    let few: Vec<View> = detected[..2]
        .iter()
        .map(|c| View {
            name: "v".into(),
            image_size: [752, 480],
            corners_px: c.clone(),
        })
        .collect();
    let e =
        calibrate_intrinsics(&few, board(), &IntrinsicsOptions::default()).expect_err("two views");
    assert!(matches!(e, CalibError::TooFewViews { found: 2, .. }), "{e}");
    assert!(e.to_string().contains("at least 3"), "{e}");
}

fn run_cli(args: &[&str]) -> (bool, String, String) {
    let out = common::scanrig(args);
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn intrinsics_args<'a>(images: &'a str, output: &'a str) -> Vec<&'a str> {
    vec![
        "calibrate",
        "intrinsics",
        "--images",
        images,
        "--board",
        "8x6",
        "--square",
        "0.06",
        "-o",
        output,
    ]
}

#[test]
fn cli_calibrates_a_folder_of_rendered_pngs_and_updates_the_file() {
    let dir = tempfile::tempdir().expect("tempdir");
    let images = dir.path().join("images");
    std::fs::create_dir(&images).expect("mkdir");
    let paths = write_views(&images);
    let output = dir.path().join("calibration.toml");
    // An existing file: its other sections must survive.
    let mut existing = scanrig_core::rig::Calibration::nominal();
    existing.scanner.dx_m = 0.0935;
    existing.camera.time_offset_s = 0.012;
    existing.save(&output).expect("save");
    let overlay = dir.path().join("overlay");
    let (images_s, output_s, overlay_s) = (
        images.to_str().expect("utf-8"),
        output.to_str().expect("utf-8"),
        overlay.to_str().expect("utf-8"),
    );
    let mut args = intrinsics_args(images_s, output_s);
    args.extend(["--json", "--overlay", overlay_s]);
    let (ok, stdout, stderr) = run_cli(&args);
    assert!(ok, "{stderr}");
    let report: serde_json::Value = serde_json::from_str(&stdout).expect("one JSON object");
    let truth = true_camera().model;
    let f = |k: &str| {
        report[k]
            .as_f64()
            .unwrap_or_else(|| panic!("{k} in {report}"))
    };
    assert!((f("fx") - truth.fx).abs() < 0.002 * truth.fx, "{report}");
    assert!((f("cy") - truth.cy).abs() < 0.5, "{report}");
    assert_eq!(report["distortion"].as_array().map(Vec::len), Some(5));
    for k in ["mean_px", "rms_px", "max_px"] {
        assert!(f(k) > 0.0 && f(k) < 0.3, "{k}: {report}");
    }
    for p in ["fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2", "k3"] {
        let sd = report["std_dev"][p].as_f64().unwrap_or(-1.0);
        assert!(sd > 0.0 && sd.is_finite(), "std_dev.{p}: {report}");
    }
    assert_eq!(report["views_used"], 20);
    assert_eq!(report["views"].as_array().map(Vec::len), Some(20));
    assert!(report["views"][0]["rms_px"].as_f64().is_some());

    let saved = scanrig_core::rig::Calibration::load(&output).expect("load");
    assert_eq!(saved.camera.fx, f("fx"));
    assert_eq!(
        saved.camera.distortion[0],
        report["distortion"][0].as_f64().unwrap()
    );
    assert_eq!(
        saved.camera.time_offset_s, 0.012,
        "the clock offset is not the board's"
    );
    assert_eq!(saved.scanner.dx_m, 0.0935, "other sections are kept");
    let est = &saved.estimation[&scanrig_core::rig::Section::Camera];
    assert_eq!(est.method, "zhang+lm");
    assert_eq!(est.residuals.unit, "px");
    assert!((est.residuals.rms - f("rms_px")).abs() < 1e-9);
    assert_eq!(est.inputs.len(), 20);
    let first = std::fs::read(&paths[0]).expect("image");
    assert_eq!(
        est.inputs[0].sha256,
        scanrig_core::digest::sha256_hex(&first)
    );
    assert!(est.std_dev["fx"] > 0.0);
    assert!(overlay.join("view_00_overlay.png").is_file());

    // The human summary is the default (on a few views, to keep the test quick).
    let few = dir.path().join("few");
    std::fs::create_dir(&few).expect("mkdir");
    for i in [0, 3, 7, 11, 16] {
        save_png(&views()[i], &few.join(format!("v{i}.png")));
    }
    let (ok, stdout, stderr) = run_cli(&intrinsics_args(few.to_str().expect("utf-8"), output_s));
    assert!(ok, "{stderr}");
    assert!(stdout.contains("fx") && stdout.contains("RMS"), "{stdout}");
}

#[test]
fn cli_errors_no_board_mismatched_sizes_too_few_views() {
    let dir = tempfile::tempdir().expect("tempdir");
    let output = dir.path().join("c.toml");
    let output_s = output.to_str().expect("utf-8");

    let blank = dir.path().join("blank");
    std::fs::create_dir(&blank).unwrap();
    for i in 0..3 {
        image::GrayImage::from_pixel(752, 480, image::Luma([128]))
            .save(blank.join(format!("b{i}.png")))
            .unwrap();
    }
    let (ok, _, stderr) = run_cli(&intrinsics_args(blank.to_str().unwrap(), output_s));
    assert!(!ok);
    assert!(stderr.contains("no 8x6 checkerboard"), "{stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");

    let mixed = dir.path().join("mixed");
    std::fs::create_dir(&mixed).unwrap();
    save_png(&views()[0], &mixed.join("a.png"));
    image::GrayImage::from_pixel(640, 480, image::Luma([128]))
        .save(mixed.join("b.png"))
        .unwrap();
    let (ok, _, stderr) = run_cli(&intrinsics_args(mixed.to_str().unwrap(), output_s));
    assert!(!ok);
    assert!(
        stderr.contains("a.png is 752x480, b.png is 640x480"),
        "{stderr}"
    );

    let two = dir.path().join("two");
    std::fs::create_dir(&two).unwrap();
    save_png(&views()[0], &two.join("a.png"));
    save_png(&views()[5], &two.join("b.png"));
    let (ok, _, stderr) = run_cli(&intrinsics_args(two.to_str().unwrap(), output_s));
    assert!(!ok);
    assert!(
        stderr.contains("2 usable checkerboard views, at least 3"),
        "{stderr}"
    );
    assert!(!output.exists(), "nothing is written on failure");

    let (ok, _, stderr) = run_cli(&[
        "calibrate",
        "intrinsics",
        "--images",
        "x",
        "--board",
        "8",
        "--square",
        "0.06",
        "-o",
        output_s,
    ]);
    assert!(!ok);
    assert!(stderr.contains("COLSxROWS"), "{stderr}");
}

/// Poses in the recording test (fewer than 20 keeps the debug-built CLI quick).
const RECORDED_POSES: usize = 10;

/// A recording of the board walked through the first [`RECORDED_POSES`] poses: 4 still
/// frames at 5 Hz per pose, one frame in motion between poses (the next pose's image,
/// shifted as if still moving), and last a frame of the board taken away (flat grey).
fn write_recording(path: &Path) {
    use scanrig_log::msg::sensor_msgs::Image;
    use scanrig_log::{LogWriter, MessageTimes, WriterOptions};
    let writer = LogWriter::create(path, WriterOptions::default()).expect("writer");
    let channel = writer
        .add_channel::<Image>("/camera/image_raw")
        .expect("channel");
    let mut t_ns = common::T0_NS;
    let mut put = |gray: &[u8], w: u32, h: u32| {
        let msg = Image {
            header: common::header(0, "camera_optical"),
            height: h,
            width: w,
            encoding: "mono8".into(),
            is_bigendian: 0,
            step: w,
            data: gray.to_vec(),
        };
        writer
            .write(
                channel,
                MessageTimes {
                    log_time_ns: t_ns,
                    publish_time_ns: t_ns,
                },
                &msg,
            )
            .expect("write");
        t_ns += 200_000_000;
    };
    let poses = &views()[..RECORDED_POSES];
    for (i, v) in poses.iter().enumerate() {
        for _ in 0..4 {
            put(&v.gray, v.width, v.height);
        }
        if let Some(next) = poses.get(i + 1) {
            // Still moving: the next pose 6 px to the left of where it will stop.
            let w = next.width as usize;
            let shifted: Vec<u8> = next
                .gray
                .chunks(w)
                .flat_map(|row| {
                    row[6..]
                        .iter()
                        .chain(&row[..6])
                        .copied()
                        .collect::<Vec<_>>()
                })
                .collect();
            put(&shifted, next.width, next.height);
        }
    }
    let last = &poses[RECORDED_POSES - 1];
    put(&vec![128; last.gray.len()], last.width, last.height);
    writer.finish().expect("finish");
}

/// The CLI on a recording: one view per still pose, and in `images` every frame looked at,
/// whether the board was found and why not, and which frames are the views.
#[test]
fn cli_picks_one_frame_per_still_pose_from_a_recording_and_says_why_others_have_no_board() {
    let dir = tempfile::tempdir().expect("tempdir");
    let mcap = dir.path().join("board.mcap");
    write_recording(&mcap);
    let output = dir.path().join("c.toml");
    let (ok, stdout, stderr) = run_cli(&[
        "calibrate",
        "intrinsics",
        "--mcap",
        mcap.to_str().expect("utf-8"),
        "--board",
        "8x6",
        "--square",
        "0.06",
        "-o",
        output.to_str().expect("utf-8"),
        "--json",
    ]);
    assert!(ok, "{stderr}");
    let report: serde_json::Value = serde_json::from_str(&stdout).expect("JSON");
    assert_eq!(report["views_used"], RECORDED_POSES, "{report}");
    let images = report["images"].as_array().expect("images");
    assert_eq!(
        images.len(),
        5 * RECORDED_POSES,
        "every frame looked at: {report}"
    );
    let chosen = images.iter().filter(|i| i["chosen"] == true).count();
    assert_eq!(chosen, RECORDED_POSES, "{report}");
    assert!(
        images
            .iter()
            .filter(|i| i["chosen"] == true)
            .all(|i| i["found"] == true),
        "{report}"
    );
    let without: Vec<&serde_json::Value> = images.iter().filter(|i| i["found"] != true).collect();
    assert_eq!(without.len(), 1, "only the empty frame: {report}");
    assert_eq!(without[0]["rejection"]["reason"], "no_corners", "{report}");
    assert_eq!(
        without[0]["rejection"]["message"], "no checkerboard corners",
        "{report}"
    );
    assert_eq!(report["images_without_board"][0], without[0]["name"]);
    let truth = true_camera().model;
    let fx = report["fx"].as_f64().expect("fx");
    assert!((fx - truth.fx).abs() < 0.002 * truth.fx, "{report}");
    let saved = scanrig_core::rig::Calibration::load(&output).expect("load");
    let est = &saved.estimation[&scanrig_core::rig::Section::Camera];
    assert_eq!(est.inputs.len(), 1);
    assert_eq!(
        est.inputs[0].sha256,
        scanrig_core::digest::sha256_hex(&std::fs::read(&mcap).expect("mcap"))
    );
}
