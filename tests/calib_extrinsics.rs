//! Extrinsics from correspondences on the virtual rig: the paper's eq. 4–5 model against its
//! own coefficients, PnP on box corners extracted from a ray-cast sweep against the true
//! T_cam←rig, the honesty of the reported standard deviations over many seeds, bad input, and
//! the CLI end to end.

mod common;
mod sweep_support;

use std::path::Path;

use common::{json_of, scanrig};

use nalgebra::{Matrix3, Vector3};
use scanrig_calib::{
    self as calib, ClickOutcome, CornerOptions, Correspondence, ExtrinsicsError, PnpOptions,
    fit_paper_model, fit_projection, rig_to_paper_mm, solve_pnp,
};
use scanrig_calib::{Loss, PaperFit};
use scanrig_core::geometry::{LaserPose, RigCamera};
use scanrig_core::numerics::rng::Rng;
use scanrig_core::rig::{Calibration, PaperModel, RigToCamera, Section};
use scanrig_sim::laser::{Laser, LaserConfig, ScanTiming, UrgGeometry};
use scanrig_sim::rig::TrueRig;
use scanrig_sim::scene::Scene;
use scanrig_sim::urg::profile::Model;
use scanrig_sweep::filter::{Beam, RangeFilter};
use scanrig_sweep::{OrganizedSweep, SweepOptions};

fn paper() -> PaperModel {
    PaperModel {
        cx: [111.2, 479.1, 254.7, 39.0],
        cy: [175.8, 550.4, 235.3, 19.8],
    }
}

/// 24 points spread like the scene's box corners (1.6–3.2 m ahead, ±1 m sideways, floor to
/// rig height), with their eq. 4–5 pixels plus `noise_px` Gaussian noise per axis.
fn paper_pairs(seed: u64, noise_px: f64) -> Vec<Correspondence> {
    let mut rng = Rng::seed_from(seed);
    (0..24)
        .map(|i| {
            let t = f64::from(i);
            let p = [
                1.6 + 1.6 * ((0.37 * t).sin() * 0.5 + 0.5),
                1.0 * (0.91 * t).sin(),
                -0.6 + 0.55 * (1.7 * t).cos().abs(),
            ];
            let [u, v] = paper().project(rig_to_paper_mm(p)).expect("in front");
            Correspondence {
                point_m: p,
                pixel: [u + noise_px * rng.normal(), v + noise_px * rng.normal()],
            }
        })
        .collect()
}

/// (fitted − truth) / σ for all eight coefficients.
fn paper_z_scores(fit: &PaperFit) -> Vec<f64> {
    let truth = paper();
    let mut z = Vec::new();
    for k in 0..4 {
        z.push((fit.model.cx[k] - truth.cx[k]) / fit.std_dev_cx[k]);
        z.push((fit.model.cy[k] - truth.cy[k]) / fit.std_dev_cy[k]);
    }
    z
}

#[test]
fn paper_model_recovers_the_papers_coefficients_within_three_sigma() {
    let fit = fit_paper_model(&paper_pairs(1, 0.5)).expect("fit");
    eprintln!(
        "paper model on its own pairs + 0.5 px: cx {:?} ± {:?}, cy {:?} ± {:?}, mean {:.3} px, \
         loo {:.3} px",
        fit.model.cx,
        fit.std_dev_cx,
        fit.model.cy,
        fit.std_dev_cy,
        fit.quality.residuals.mean,
        fit.quality.loo.mean
    );
    for z in paper_z_scores(&fit) {
        assert!(z.abs() < 3.0, "z = {z}: {:?}", fit.model);
    }
    // 0.5 px per axis is a mean Euclidean error of 0.5·√(π/2) ≈ 0.63 px.
    assert!(
        (0.4..0.8).contains(&fit.quality.residuals.mean),
        "{:?}",
        fit.quality.residuals
    );
    assert!(fit.quality.loo.mean > fit.quality.residuals.mean);
}

#[test]
fn paper_model_standard_deviations_are_honest_over_50_seeds() {
    let z: Vec<f64> = (0..50)
        .flat_map(|seed| {
            paper_z_scores(&fit_paper_model(&paper_pairs(100 + seed, 0.5)).expect("fit"))
        })
        .collect();
    let within = |k: f64| z.iter().filter(|z| z.abs() < k).count() as f64 / z.len() as f64;
    eprintln!(
        "paper std devs over 50 seeds × 8 coefficients: {:.1}% within 1σ, {:.1}% within 2σ, {:.1}% within 3σ",
        100.0 * within(1.0),
        100.0 * within(2.0),
        100.0 * within(3.0)
    );
    // Gaussian: 68.3 %, 95.4 %, 99.7 % (400 samples: ±2.3 % and ±1 % at one sigma).
    assert!(within(2.0) >= 0.92, "{}", within(2.0));
    assert!((0.60..0.77).contains(&within(1.0)), "{}", within(1.0));
    assert!(within(3.0) >= 0.98);
}

// ---------------------------------------------------------------------------------------
// The virtual rig's box corners.

/// The true rig and the default scene's box corners both sensors see: (true position, true
/// raw-image pixel).
/// (true rig-frame position, true raw-image pixel) of each corner.
type SceneCorners = Vec<([f64; 3], [f64; 2])>;

fn scene_corners() -> (TrueRig, SceneCorners) {
    let truth = TrueRig::default();
    let scene = Scene::calibration_area().compile_at(0.0).expect("scene");
    let camera = RigCamera::from_calibration(&truth.calibration());
    let tilt = 40_f64.to_radians();
    let envelope = UrgGeometry::UBG_04LX_F01.envelope(truth.mechanics(), [-tilt, tilt]);
    let corners = scene
        .visible_box_corners(&camera, &envelope)
        .into_iter()
        .map(|c| (c.corner.position_m, c.pixel))
        .collect();
    (truth, corners)
}

/// One slow sweep of the default scene ray-cast through the true mechanics with the URG's
/// realistic noise (range noise ≈ 1 % of range, quantisation, mixed pixels), through
/// replay's range filters (the mixed returns at depth edges dropped): tilt from −28° to +6°
/// at 6°/s, one scan per 25 ms — a calibration sweep, slower than a survey sweep.
fn calibration_sweep(truth: &TrueRig, seed: u64) -> OrganizedSweep {
    let geometry = UrgGeometry::UBG_04LX_F01;
    let mechanics = truth.mechanics();
    let mut laser = Laser::new(LaserConfig::new(geometry, mechanics), seed);
    let scene = Scene::calibration_area().compile_at(0.0).expect("scene");
    // Replay's filters: error codes, and the mixed returns at depth edges dropped.
    let filter = RangeFilter::new(
        &Model::Ubg04lxF01.profile().parameters(),
        &SweepOptions::default(),
    );
    let (from, to, rate, period) = (
        (-28_f64).to_radians(),
        6_f64.to_radians(),
        6_f64.to_radians(),
        0.025,
    );
    let scans = ((to - from) / rate / period) as usize;
    let width = geometry.steps().count();
    let mut sweep = OrganizedSweep {
        index: 0,
        width,
        first_step: geometry.amin,
        scan_stamps_ns: Vec::new(),
        points_m: Vec::new(),
        time_s: Vec::new(),
        intensity: None,
    };
    for k in 0..scans {
        let timing = ScanTiming {
            step0_time_s: k as f64 * period,
            period_s: period,
        };
        let scan = laser.scan(&scene, timing, |t| from + rate * t);
        sweep
            .scan_stamps_ns
            .push((timing.step0_time_s * 1e9) as i64);
        for (step, beam) in scan.steps.iter().zip(filter.classify(&scan.ranges_mm)) {
            let point = match beam {
                Beam::Range(range_m) => LaserPose::new(&mechanics, step.tilt_rad)
                    .point_m(range_m, step.beam_angle_rad)
                    .map(|v| v as f32),
                _ => [f32::NAN; 3],
            };
            sweep.points_m.push(point);
            sweep.time_s.push(step.time_s as f32);
        }
    }
    sweep
}

/// Box corners from the sweeps, as `calibrate extrinsics --corners` finds them: clicked at
/// `corners`' pixels, the sight lines cast first through the *nominal* calibration (what a
/// user has before calibrating), then through the pose of that first round: (extracted
/// position, true position, clicked pixel) of the corners found.
fn extracted_corners(
    truth: &TrueRig,
    corners: &[([f64; 3], [f64; 2])],
    sweeps: &[&OrganizedSweep],
) -> Vec<([f64; 3], [f64; 3], [f64; 2])> {
    let returns = calib::SweepReturns::of(sweeps);
    let nominal = Calibration {
        camera: truth.camera,
        ..Calibration::nominal()
    };
    let pixels: Vec<[f64; 2]> = corners.iter().map(|c| c.1).collect();
    let pnp = PnpOptions {
        inlier_px: calib::EXTRACTED_CORNER_INLIER_PX,
        ..PnpOptions::default()
    };
    let found = calib::find_clicked_corners(
        &returns,
        &pixels,
        &RigCamera::from_calibration(&nominal),
        &CornerOptions::default(),
        &pnp,
    );
    assert!(found.reseeded);
    corners
        .iter()
        .zip(&found.outcomes)
        .filter_map(|(&(true_m, pixel), outcome)| match outcome {
            ClickOutcome::Found(c) => Some((c.position_m, true_m, pixel)),
            other => {
                eprintln!("corner at {true_m:?} ({pixel:?}): {other:?}");
                None
            }
        })
        .collect()
}

fn rotation_error_deg(a: &RigToCamera, b: &RigToCamera) -> f64 {
    let ra = Matrix3::from(a.rotation_matrix()).transpose();
    let rb = Matrix3::from(b.rotation_matrix()).transpose();
    let d = ra.transpose() * rb;
    ((d.trace() - 1.0) / 2.0)
        .clamp(-1.0, 1.0)
        .acos()
        .to_degrees()
}

fn translation_error_m(a: &RigToCamera, b: &RigToCamera) -> f64 {
    (Vector3::from(a.translation_m) - Vector3::from(b.translation_m)).norm()
}

/// Rotation vector (degrees, camera frame) of R_fit·R_trueᵀ: the error in the
/// parametrisation whose standard deviations PnP reports.
fn rotation_error_vector_deg(fit: &RigToCamera, truth: &RigToCamera) -> [f64; 3] {
    let rf = Matrix3::from(fit.rotation_matrix()).transpose();
    let rt = Matrix3::from(truth.rotation_matrix()).transpose();
    let d = nalgebra::Rotation3::from_matrix_unchecked(rf * rt.transpose());
    d.scaled_axis().map(f64::to_degrees).into()
}

/// Adds `sigma_px` Gaussian noise to every pixel (a sub-pixel corner picker's).
fn with_pixel_noise(pairs: &mut [Correspondence], seed: u64, sigma_px: f64) {
    let mut rng = Rng::seed_from(seed);
    for p in pairs {
        p.pixel[0] += sigma_px * rng.normal();
        p.pixel[1] += sigma_px * rng.normal();
    }
}

#[test]
fn pnp_on_box_corners_from_plane_intersections_beats_the_paper() {
    let (truth, corners) = scene_corners();
    // Three calibration sweeps, as a user records a still scene for a while (the CLI pools
    // every sweep of the recording): more returns on each face, more scan lines ending at
    // each side.
    let sweeps: Vec<OrganizedSweep> = (7..10)
        .map(|seed| calibration_sweep(&truth, seed))
        .collect();
    // Clicked with a sub-pixel corner picker's 0.3 px noise.
    let mut clicked: Vec<Correspondence> = corners
        .iter()
        .map(|&(point_m, pixel)| Correspondence { point_m, pixel })
        .collect();
    with_pixel_noise(&mut clicked, 3, 0.3);
    let clicked: Vec<([f64; 3], [f64; 2])> = clicked.iter().map(|c| (c.point_m, c.pixel)).collect();
    let found = extracted_corners(&truth, &clicked, &sweeps.iter().collect::<Vec<_>>());
    let errors_mm: Vec<f64> = found
        .iter()
        .map(|(e, t, _)| 1000.0 * (Vector3::from(*e) - Vector3::from(*t)).norm())
        .collect();
    let good = errors_mm.iter().filter(|&&e| e < 15.0).count();
    eprintln!(
        "{} corners both sensors see; {} extracted from {} sweeps ({} within 15 mm of the \
         truth); 3D errors mm: {:.1?}",
        corners.len(),
        found.len(),
        sweeps.len(),
        good,
        errors_mm
    );
    assert!(found.len() >= 24, "{} corners extracted", found.len());
    assert!(good >= 22, "{good} corners within 15 mm");
    let pairs: Vec<Correspondence> = found
        .iter()
        .map(|&(p, _, pixel)| Correspondence { point_m: p, pixel })
        .collect();
    // The CLI's threshold for extracted corners.
    let options = PnpOptions {
        inlier_px: calib::EXTRACTED_CORNER_INLIER_PX,
        ..PnpOptions::default()
    };
    let fit = solve_pnp(&pairs, &truth.camera, &options).expect("pnp");
    let rot_err = rotation_error_deg(&fit.camera_from_rig, &truth.camera_from_rig);
    let trans_err = translation_error_m(&fit.camera_from_rig, &truth.camera_from_rig);
    let paper = fit_paper_model(&pairs).expect("paper model");
    eprintln!(
        "PnP on {} extracted corners ({} rejected by RANSAC: {:?}): mean {:.2} px, RMS {:.2} px, \
         max {:.2} px, leave-one-out mean {:.2} px; rotation error {:.3}° (σ {:.3?}°), \
         translation error {:.1} mm (σ {:.1?} mm); paper model on the same pairs: mean {:.2} px, \
         leave-one-out {:.2} px",
        pairs.len(),
        fit.outliers().len(),
        fit.outliers(),
        fit.quality.residuals.mean,
        fit.quality.residuals.rms,
        fit.quality.residuals.max,
        fit.quality.loo.mean,
        rot_err,
        fit.rotation_std_deg,
        1000.0 * trans_err,
        fit.translation_std_m.map(|v| v * 1000.0),
        paper.quality.residuals.mean,
        paper.quality.loo.mean
    );
    assert!(
        fit.quality.residuals.mean < 1.5,
        "{:?}",
        fit.quality.residuals
    );
    assert!(fit.quality.loo.mean < 2.5, "{:?}", fit.quality.loo);
    // At least 24 corners from plane intersections, every one kept by PnP.
    assert!(
        fit.quality.errors_px.len() >= 24,
        "{} corners kept",
        fit.quality.errors_px.len()
    );
    assert!(rot_err < 0.5, "rotation off by {rot_err}°");
    assert!(trans_err < 0.025, "translation off by {trans_err} m");
    // The reported uncertainty covers the actual error (3σ, per axis).
    let dr = rotation_error_vector_deg(&fit.camera_from_rig, &truth.camera_from_rig);
    for k in 0..3 {
        assert!(
            dr[k].abs() < 3.0 * fit.rotation_std_deg[k] + 0.02,
            "{dr:?} vs {:?}",
            fit.rotation_std_deg
        );
        let dt = fit.camera_from_rig.translation_m[k] - truth.camera_from_rig.translation_m[k];
        assert!(
            dt.abs() < 3.0 * fit.translation_std_m[k] + 0.002,
            "{dt} vs {:?}",
            fit.translation_std_m
        );
    }
    assert!(paper.quality.residuals.mean > fit.quality.residuals.mean);
}

#[test]
fn paper_and_pinhole_models_on_the_scenes_box_corners() {
    let (truth, corners) = scene_corners();
    let pairs: Vec<Correspondence> = corners
        .iter()
        .map(|&(p, pixel)| Correspondence { point_m: p, pixel })
        .collect();
    let paper = fit_paper_model(&pairs).expect("paper model");
    let pnp = solve_pnp(&pairs, &truth.camera, &PnpOptions::default()).expect("pnp");
    let dlt = fit_projection(&pairs, [752, 480], Loss::Squared).expect("dlt");
    eprintln!(
        "the scene's {} box corners seen by both sensors, true 3D and true pixels:\n  paper \
         eq. 4-5: cx {:.1?} (σ {:.1?}), cy {:.1?} (σ {:.1?}); mean {:.2} px, RMS {:.2} px, max \
         {:.2} px, leave-one-out mean {:.2} px\n  pinhole (true intrinsics): mean {:.4} px\n  \
         DLT (no intrinsics, no distortion): mean {:.2} px, leave-one-out {:.2} px, fx {:.1} fy {:.1}",
        pairs.len(),
        paper.model.cx,
        paper.std_dev_cx,
        paper.model.cy,
        paper.std_dev_cy,
        paper.quality.residuals.mean,
        paper.quality.residuals.rms,
        paper.quality.residuals.max,
        paper.quality.loo.mean,
        pnp.quality.residuals.mean,
        dlt.quality.residuals.mean,
        dlt.quality.loo.mean,
        dlt.camera.fx,
        dlt.camera.fy,
    );
    assert!(pairs.len() >= 24);
    // Translation-only, no distortion: a few pixels, like the paper's 4.7 px.
    assert!((1.0..10.0).contains(&paper.quality.residuals.mean));
    assert!(pnp.quality.residuals.mean < 1e-3);
    assert!(rotation_error_deg(&pnp.camera_from_rig, &truth.camera_from_rig) < 1e-4);
    assert!(dlt.quality.residuals.mean < paper.quality.residuals.mean);
}

#[test]
fn pnp_standard_deviations_are_consistent_with_the_errors_over_50_seeds() {
    let (truth, corners) = scene_corners();
    let mut z = Vec::new();
    for seed in 0..50u64 {
        let mut rng = Rng::seed_from(1000 + seed);
        // Corners as plane intersections place them (≈ 4 mm per axis), pixels as a sub-pixel
        // picker does (0.5 px).
        let pairs: Vec<Correspondence> = corners
            .iter()
            .map(|&(p, [u, v])| Correspondence {
                point_m: p.map(|c| c + 0.004 * rng.normal()),
                pixel: [u + 0.5 * rng.normal(), v + 0.5 * rng.normal()],
            })
            .collect();
        let fit = solve_pnp(&pairs, &truth.camera, &PnpOptions::default()).expect("pnp");
        let dr = rotation_error_vector_deg(&fit.camera_from_rig, &truth.camera_from_rig);
        for (k, dr) in dr.iter().enumerate() {
            z.push(dr / fit.rotation_std_deg[k]);
            let dt = fit.camera_from_rig.translation_m[k] - truth.camera_from_rig.translation_m[k];
            z.push(dt / fit.translation_std_m[k]);
        }
    }
    let within = |k: f64| z.iter().filter(|v| v.abs() < k).count() as f64 / z.len() as f64;
    let rms = (z.iter().map(|v| v * v).sum::<f64>() / z.len() as f64).sqrt();
    eprintln!(
        "PnP pose errors / reported σ over 50 seeds × 6 parameters: RMS {rms:.2}, {:.1}% within \
         1σ, {:.1}% within 2σ, {:.1}% within 3σ",
        100.0 * within(1.0),
        100.0 * within(2.0),
        100.0 * within(3.0)
    );
    assert!((0.75..1.3).contains(&rms), "z RMS {rms}");
    assert!(within(2.0) >= 0.88, "{}", within(2.0));
    assert!(within(3.0) >= 0.97, "{}", within(3.0));
}

#[test]
fn too_few_degenerate_and_collinear_pairs_are_clear_errors() {
    let (truth, corners) = scene_corners();
    let pairs: Vec<Correspondence> = corners
        .iter()
        .map(|&(p, pixel)| Correspondence { point_m: p, pixel })
        .collect();
    let e = solve_pnp(&pairs[..5], &truth.camera, &PnpOptions::default()).expect_err("5 pairs");
    assert!(
        matches!(
            e,
            ExtrinsicsError::TooFewPoints {
                needed: 6,
                got: 5,
                ..
            }
        ),
        "{e}"
    );
    let e = fit_paper_model(&pairs[..4]).expect_err("4 pairs");
    assert!(e.to_string().contains("at least 5"), "{e}");
    let e = fit_projection(&pairs[..6], [752, 480], Loss::Squared).expect_err("6 pairs");
    assert!(matches!(e, ExtrinsicsError::TooFewPoints { .. }), "{e}");
    // The bottom corners all lie on the floor: coplanar, which DLT cannot use and PnP can.
    let floor: Vec<Correspondence> = pairs
        .iter()
        .filter(|p| (p.point_m[2] + 0.6).abs() < 1e-9)
        .copied()
        .collect();
    assert!(floor.len() >= 8, "{}", floor.len());
    let e = fit_projection(&floor, [752, 480], Loss::Squared).expect_err("coplanar");
    assert!(
        matches!(e, ExtrinsicsError::Degenerate { .. }) && e.to_string().contains("plane"),
        "{e}"
    );
    let planar = solve_pnp(&floor, &truth.camera, &PnpOptions::default()).expect("planar PnP");
    assert!(planar.planar && planar.quality.residuals.max < 1e-3);
    // Points on one line leave the rotation about it free.
    let line: Vec<Correspondence> = (0..10)
        .map(|i| {
            let p = [1.5 + 0.1 * f64::from(i), 0.05 * f64::from(i), -0.2];
            let pixel = RigCamera::from_calibration(&truth.calibration())
                .project(p)
                .expect("in front");
            Correspondence { point_m: p, pixel }
        })
        .collect();
    let e = solve_pnp(&line, &truth.camera, &PnpOptions::default()).expect_err("collinear");
    assert!(e.to_string().contains("one line"), "{e}");
    let e = fit_projection(&line, [752, 480], Loss::Squared).expect_err("collinear");
    assert!(matches!(e, ExtrinsicsError::Degenerate { .. }), "{e}");
    // Pixels that no pose explains.
    let mut scrambled = pairs.clone();
    let n = scrambled.len();
    for i in 0..n {
        scrambled[i].pixel = pairs[(i * 7 + 3) % n].pixel;
    }
    let e = solve_pnp(&scrambled, &truth.camera, &PnpOptions::default()).expect_err("scrambled");
    assert!(matches!(e, ExtrinsicsError::NoConsensus { .. }), "{e}");
}

// ---------------------------------------------------------------------------------------
// The CLI.

fn write_truth_pairs(dir: &Path) -> (TrueRig, std::path::PathBuf) {
    let (truth, corners) = scene_corners();
    let mut pairs: Vec<Correspondence> = corners
        .iter()
        .map(|&(p, pixel)| Correspondence { point_m: p, pixel })
        .collect();
    with_pixel_noise(&mut pairs, 11, 0.3);
    let path = dir.join("pairs.csv");
    calib::write_pairs(&path, &pairs).expect("write pairs");
    (truth, path)
}

fn num(v: &serde_json::Value, key: &str) -> f64 {
    v[key]
        .as_f64()
        .unwrap_or_else(|| panic!("{key} missing in {v}"))
}

#[test]
fn cli_pinhole_with_intrinsics_writes_camera_from_rig_and_json() {
    let dir = tempfile::tempdir().expect("tempdir");
    let (truth, pairs) = write_truth_pairs(dir.path());
    // Intrinsics as OpenCV YAML, the way most users have them.
    let yaml = dir.path().join("camera.yaml");
    std::fs::write(&yaml, truth.camera.to_opencv_yaml().expect("yaml")).expect("write yaml");
    let out_path = dir.path().join("calibration.toml");
    let out = scanrig(&[
        "calibrate",
        "extrinsics",
        "--pairs",
        pairs.to_str().unwrap(),
        "--intrinsics",
        yaml.to_str().unwrap(),
        "-o",
        out_path.to_str().unwrap(),
        "--json",
    ]);
    let json = json_of(&out);
    eprintln!("{json}");
    for key in [
        "rotation_xyzw",
        "translation_m",
        "rotation_std_dev_deg",
        "translation_std_dev_m",
    ] {
        assert_eq!(
            json[key].as_array().map(Vec::len),
            Some(if key == "rotation_xyzw" { 4 } else { 3 }),
            "{key}"
        );
    }
    assert!(num(&json, "mean_px") < 0.6 && num(&json, "loo_mean_px") >= num(&json, "mean_px"));
    assert!(num(&json, "rms_px") > 0.0 && num(&json, "max_px") >= num(&json, "rms_px"));
    assert_eq!(json["std_dev"].as_object().map(|m| m.len()), Some(6));
    let written = Calibration::load(&out_path).expect("calibration written");
    assert!(rotation_error_deg(&written.camera_from_rig, &truth.camera_from_rig) < 0.05);
    assert!(translation_error_m(&written.camera_from_rig, &truth.camera_from_rig) < 0.003);
    let est = &written.estimation[&Section::CameraFromRig];
    assert_eq!(est.method, "pnp-ransac+lm");
    assert_eq!(est.inputs.len(), 2);
    assert_eq!(est.inputs[0].file, "pairs.csv");
    assert_eq!(
        est.inputs[0].sha256,
        scanrig_core::digest::sha256_hex(&std::fs::read(&pairs).expect("read"))
    );
    assert_eq!(est.residuals.unit, "px");
    assert!(
        est.std_dev.contains_key("rotation_x_deg") && est.std_dev.contains_key("translation_z_m")
    );
    // The human summary, and the overlay on a camera frame.
    let frame = dir.path().join("frame.png");
    image::RgbImage::new(752, 480).save(&frame).expect("frame");
    let overlay = dir.path().join("overlay");
    let out = scanrig(&[
        "calibrate",
        "extrinsics",
        "--pairs",
        pairs.to_str().unwrap(),
        "--intrinsics",
        out_path.to_str().unwrap(),
        "-o",
        out_path.to_str().unwrap(),
        "--overlay",
        overlay.to_str().unwrap(),
        "--image",
        frame.to_str().unwrap(),
    ]);
    let drawn = image::open(overlay.join("extrinsics_overlay.png"))
        .expect("overlay")
        .to_rgb8();
    assert!(
        drawn.pixels().any(|p| p.0 == [0, 255, 0]) && drawn.pixels().any(|p| p.0 == [255, 0, 0])
    );
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success() && text.contains("leave-one-out") && text.contains("PnP"),
        "{text}"
    );
}

#[test]
fn cli_paper_model_and_dlt_without_intrinsics() {
    let dir = tempfile::tempdir().expect("tempdir");
    let (truth, pairs) = write_truth_pairs(dir.path());
    let out_path = dir.path().join("calibration.toml");
    let json = json_of(&scanrig(&[
        "calibrate",
        "extrinsics",
        "--pairs",
        pairs.to_str().unwrap(),
        "--model",
        "paper",
        "-o",
        out_path.to_str().unwrap(),
        "--json",
    ]));
    for key in [
        "paper_cx",
        "paper_cy",
        "paper_cx_std_dev",
        "paper_cy_std_dev",
    ] {
        assert_eq!(json[key].as_array().map(Vec::len), Some(4), "{key}");
    }
    assert!(num(&json, "mean_px") > 1.0 && num(&json, "loo_mean_px") > 0.0);
    let written = Calibration::load(&out_path).expect("written");
    let paper = written.paper_model.expect("[paper_model]");
    assert_eq!(json["paper_cx"][1].as_f64(), Some(paper.cx[1]));
    assert_eq!(
        written.estimation[&Section::PaperModel].method,
        "paper-eq4-5"
    );
    assert!(!written.estimation.contains_key(&Section::CameraFromRig));

    // No intrinsics: DLT, which says so, and writes its K.
    let json = json_of(&scanrig(&[
        "calibrate",
        "extrinsics",
        "--pairs",
        pairs.to_str().unwrap(),
        "-o",
        out_path.to_str().unwrap(),
        "--json",
    ]));
    assert_eq!(json["method"], "dlt+lm");
    assert!(
        json["intrinsics"]
            .as_str()
            .is_some_and(|s| s.contains("DLT"))
    );
    // No distortion in the model: K absorbs the barrel lens and the pose the rest, so only
    // rough agreement with the truth is expected (the pinhole model with intrinsics is the
    // accurate one).
    assert!(
        (num(&json, "fx") / truth.camera.fx - 1.0).abs() < 0.15,
        "{json}"
    );
    assert!(num(&json, "mean_px") < 5.0, "{json}");
    let written = Calibration::load(&out_path).expect("written");
    assert_eq!(written.estimation[&Section::Camera].method, "dlt+lm");
    assert!(
        written.paper_model.is_some(),
        "the [paper_model] already in the file is kept"
    );
    let rot_err = rotation_error_deg(&written.camera_from_rig, &truth.camera_from_rig);
    eprintln!("DLT without intrinsics: rotation off by {rot_err:.2}°");
    assert!(rot_err < 10.0, "{rot_err}");
}

#[test]
fn cli_bad_pairs_files_are_clear_errors() {
    let dir = tempfile::tempdir().expect("tempdir");
    let out_path = dir.path().join("calibration.toml");
    let bad = dir.path().join("bad.csv");
    let cases: [(&str, &str); 4] = [
        (
            "x,y,z,u,v\n1,2,3,4,5\n1,2,x3,4,5\n",
            "bad.csv:3:5: `z` must be a finite number",
        ),
        ("x,y,z,u\n1,2,3,4\n", "no column `v`"),
        (
            "x,y,z,u,v\n1,2,3,4,5\n",
            "at least 6 correspondences, got 1",
        ),
        ("", "no header line"),
    ];
    for (text, message) in cases {
        std::fs::write(&bad, text).expect("write");
        let out = scanrig(&[
            "calibrate",
            "extrinsics",
            "--pairs",
            bad.to_str().unwrap(),
            "--intrinsics",
            "/nonexistent-but-unread.toml",
            "-o",
            out_path.to_str().unwrap(),
        ]);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{text:?} succeeded");
        assert!(!stderr.contains("panicked"), "{stderr}");
        if !message.contains("at least") {
            assert!(stderr.contains(message), "{text:?}: {stderr}");
        }
        assert!(!out_path.exists(), "nothing written on bad input");
    }
    // Missing input selection is a usage error.
    let out = scanrig(&["calibrate", "extrinsics", "-o", out_path.to_str().unwrap()]);
    assert!(!out.status.success());
}

#[test]
fn cli_finds_the_clicked_corners_in_a_recording() {
    // A real session through the recorder on the virtual rig, with a slow calibration sweep.
    let session = sweep_support::record_session(&sweep_support::SessionConfig {
        ideal: false,
        seconds: 13.0,
        poll_hz: 100.0,
        sweep: Some(
            "mode = \"nodding\"\nstart_deg = -28.0\nend_deg = 6.0\nspeed_deg_per_s = 6.0\n\
             step_deg = 2.0\nsettle_s = 0.2\nscans_per_step = 4"
                .into(),
        ),
        scene: None,
    });
    let dir = session.dir.path();
    let truth = session.truth.clone();
    // Before calibrating the extrinsics: mechanics known (from `calibrate scanner`), the
    // intrinsics known, T_cam<-rig nominal.
    let before = Calibration {
        camera_from_rig: Calibration::nominal().camera_from_rig,
        ..session.calibration(false)
    };
    let before_path = dir.join("before.toml");
    before.save(&before_path).expect("save");
    let (_, corners) = scene_corners();
    let mut clicks = String::from("# clicked in frame 0\nu,v\n");
    let mut rng = Rng::seed_from(5);
    for (_, [u, v]) in &corners {
        clicks += &format!(
            "{:.2},{:.2}\n",
            u + 0.3 * rng.normal(),
            v + 0.3 * rng.normal()
        );
    }
    let clicks_path = dir.join("clicks.csv");
    std::fs::write(&clicks_path, clicks).expect("write");
    let out_path = dir.join("calibration.toml");
    let used = dir.join("used_pairs.csv");
    let out = scanrig(&[
        "calibrate",
        "extrinsics",
        "--mcap",
        session.path.to_str().unwrap(),
        "--corners",
        clicks_path.to_str().unwrap(),
        "--calibration",
        before_path.to_str().unwrap(),
        "--intrinsics",
        before_path.to_str().unwrap(),
        "--write-pairs",
        used.to_str().unwrap(),
        "-o",
        out_path.to_str().unwrap(),
        "--json",
    ]);
    eprintln!("{}", String::from_utf8_lossy(&out.stderr));
    for p in calib::read_pairs(&used).unwrap_or_default() {
        let nearest = corners
            .iter()
            .map(|(t, _)| 1000.0 * (Vector3::from(*t) - Vector3::from(p.point_m)).norm())
            .fold(f64::INFINITY, f64::min);
        let reprojected = RigCamera::from_calibration(&truth.calibration()).project(p.point_m);
        eprintln!(
            "pair {:?}: nearest true corner {nearest:.1} mm, true reprojection {reprojected:?}",
            p.pixel
        );
    }
    let json = json_of(&out);
    let written = Calibration::load(&out_path).expect("written");
    let rot = rotation_error_deg(&written.camera_from_rig, &truth.camera_from_rig);
    let trans = translation_error_m(&written.camera_from_rig, &truth.camera_from_rig);
    let pairs = calib::read_pairs(&used).expect("pairs written");
    eprintln!(
        "--mcap --corners: {} pairs from {} clicks, {} inliers, mean {:.2} px, loo {:.2} px; \
         rotation off {rot:.3}°, translation off {:.1} mm",
        pairs.len(),
        corners.len(),
        num(&json, "inliers"),
        num(&json, "mean_px"),
        num(&json, "loo_mean_px"),
        1000.0 * trans
    );
    eprintln!(
        "reported σ: rotation {} deg, translation {} m",
        json["rotation_std_dev_deg"], json["translation_std_dev_m"]
    );
    // A live recording (real time, so not bit-reproducible): at least 24 of the 39 clicks
    // found and kept as corners from plane intersections, below 1.5 px, the pose within what
    // the ray-cast test above allows.
    assert!(pairs.len() >= 24, "{} pairs", pairs.len());
    assert!(num(&json, "inliers") >= 24.0, "{json}");
    assert!(num(&json, "mean_px") < 1.5, "{json}");
    assert!(rot < 0.5 && trans < 0.025, "{rot}° {trans} m");
    let inputs = &written.estimation[&Section::CameraFromRig].inputs;
    assert!(
        inputs.iter().any(|i| i.file == "session.mcap"),
        "{inputs:?}"
    );
}
