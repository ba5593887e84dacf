//! T_cam←rig recovered from synthetic board views.

use super::*;

use crate::BoardSize;

const BOARD: Board = Board {
    size: BoardSize { cols: 8, rows: 6 },
    square_m: 0.05,
};

/// T_cam←rig of a camera 10 cm above the axis looking forward, turned by a little.
fn truth() -> RigToCamera {
    let nominal = RigidTransform::nominal_camera_from_rig();
    let twist = RigidTransform::from_rotation_matrix(
        &rotation([0.01, -0.02, 0.015]),
        [0.012, -0.004, 0.006],
    );
    twist.compose(&nominal)
}

fn rotation(w: [f64; 3]) -> [[f64; 3]; 3] {
    let r = Rotation3::from_scaled_axis(Vector3::new(w[0], w[1], w[2]));
    let m = r.matrix();
    [
        [m[(0, 0)], m[(0, 1)], m[(0, 2)]],
        [m[(1, 0)], m[(1, 1)], m[(1, 2)]],
        [m[(2, 0)], m[(2, 1)], m[(2, 2)]],
    ]
}

/// How far the synthetic board reaches beyond its printed pattern, m.
const MARGIN_M: f64 = 0.03;
/// The URG's beam step, rad.
const STEP_RAD: f64 = 0.352 * std::f64::consts::PI / 180.0;

/// A board pose in the camera at `distance` m, tilted by `w`, and the laser's scan lines
/// across it: a deterministic ±noise on each board range.
fn view(distance: f64, w: [f64; 3], noise_m: f64) -> BoardView {
    let mut k = 0;
    view_with(distance, w, 0.0, || {
        k += 1;
        if k % 2 == 0 { noise_m } else { -noise_m }
    })
}

/// [`view`] with each board range's noise drawn from `noise`: 24 horizontal scan lines
/// from the rig's origin over the board and a little beyond, beams every 0.352° from
/// `phase` steps on (the URG's grid is fixed, the board's place against it is not); the
/// board reaches [`MARGIN_M`] beyond its pattern, and a wall stands 1 m behind it.
fn view_with(distance: f64, w: [f64; 3], phase: f64, mut noise: impl FnMut() -> f64) -> BoardView {
    let r = rotation(w);
    let camera_from_board = RigidTransform::from_rotation_matrix(&r, [-0.15, -0.1, distance]);
    let rig_from_board = truth().inverse().compose(&camera_from_board);
    let board_from_rig = rig_from_board.inverse();
    let outline = Outline::of(&BOARD);
    let (lo, hi) = (outline.low_m, outline.high_m);
    let corners = [
        [lo[0], lo[1]],
        [hi[0], lo[1]],
        [hi[0], hi[1]],
        [lo[0], hi[1]],
    ]
    .map(|[x, y]| rig_from_board.apply([x, y, 0.0]));
    let span = |angle: fn(&[f64; 3]) -> f64| {
        let angles = corners.iter().map(angle);
        let low = angles.clone().fold(f64::INFINITY, f64::min);
        (low, angles.fold(f64::NEG_INFINITY, f64::max))
    };
    let (az_lo, az_hi) = span(|p| p[1].atan2(p[0]));
    let (el_lo, el_hi) = span(|p| p[2].atan2(p[0].hypot(p[1])));
    let o = board_from_rig.apply([0.0; 3]);
    let wall_z = -o[2].signum();
    let scans = (0..24)
        .map(|k| {
            let el = el_lo - 0.02 + (el_hi - el_lo + 0.04) * f64::from(k) / 23.0;
            let first = (az_lo / STEP_RAD).floor() as i32 - 8;
            let last = (az_hi / STEP_RAD).ceil() as i32 + 8;
            (first..=last)
                .map(|i| {
                    let az = (f64::from(i) + phase) * STEP_RAD;
                    let d = [el.cos() * az.cos(), el.cos() * az.sin(), el.sin()];
                    let far = board_from_rig.apply(d);
                    let db = [far[0] - o[0], far[1] - o[1], far[2] - o[2]];
                    let t = -o[2] / db[2];
                    let q = [o[0] + t * db[0], o[1] + t * db[1]];
                    let t_wall = (wall_z - o[2]) / db[2];
                    let range = if t > 0.0 && outline.contains(q, MARGIN_M) {
                        t + noise()
                    } else if t_wall > 0.0 {
                        t_wall
                    } else {
                        f64::NAN
                    };
                    d.map(|c| c * range)
                })
                .collect()
        })
        .collect();
    BoardView {
        camera_from_board,
        scans,
        corners_px: Vec::new(),
    }
}

fn poses(noise_m: f64) -> Vec<BoardView> {
    vec![
        view(1.0, [0.3, 0.0, 0.0], noise_m),
        view(1.2, [-0.3, 0.2, 0.0], noise_m),
        view(1.5, [0.0, 0.5, 0.1], noise_m),
        view(1.1, [0.2, -0.5, 0.0], noise_m),
        view(1.8, [-0.4, -0.3, 0.2], noise_m),
    ]
}

fn angle_deg(a: &RigToCamera, b: &RigToCamera) -> f64 {
    let ra = a.rotation_matrix();
    let rb = b.rotation_matrix();
    let trace: f64 = (0..3)
        .map(|i| (0..3).map(|k| ra[i][k] * rb[i][k]).sum::<f64>())
        .sum();
    ((trace - 1.0) / 2.0).clamp(-1.0, 1.0).acos().to_degrees()
}

#[test]
fn recovers_the_truth_from_the_nominal_start() {
    let fit = fit_target_extrinsics(
        &BOARD,
        &poses(0.005),
        &RigidTransform::nominal_camera_from_rig(),
        &TargetFitOptions::default(),
    )
    .expect("fits");
    let truth = truth();
    let distance_m = |a: &RigToCamera, b: &RigToCamera| -> f64 {
        (0..3)
            .map(|i| (a.translation_m[i] - b.translation_m[i]).powi(2))
            .sum::<f64>()
            .sqrt()
    };
    let dt = distance_m(&fit.camera_from_rig, &truth);
    let angle = angle_deg(&fit.camera_from_rig, &truth);
    eprintln!(
        "from the nominal start: {angle:.3}°, {:.2} mm off",
        dt * 1e3
    );
    assert!(dt < 0.003, "translation off by {dt} m");
    assert!(angle < 0.15, "rotation off by {angle}°");
    // Where it ends hardly depends on where it starts: the segmentation's window moves
    // with the estimate, so a few returns at its rim come and go between rounds (and
    // the estimate with them, by a fraction of its σ).
    let from_truth =
        fit_target_extrinsics(&BOARD, &poses(0.005), &truth, &TargetFitOptions::default())
            .expect("fits");
    let (ddt, dangle) = (
        distance_m(&fit.camera_from_rig, &from_truth.camera_from_rig),
        angle_deg(&fit.camera_from_rig, &from_truth.camera_from_rig),
    );
    eprintln!(
        "from the truth instead: {dangle:.5}°, {:.4} mm apart",
        ddt * 1e3
    );
    let norm = |v: [f64; 3]| v.iter().map(|x| x * x).sum::<f64>().sqrt();
    assert!(ddt < norm(fit.translation_std_m) / 3.0, "{ddt} m");
    assert!(dangle < norm(fit.rotation_std_deg) / 3.0, "{dangle}°");
    // The wall behind is never taken for the board.
    let board_returns = |v: &BoardView| {
        let pose = v.camera_from_board.inverse().compose(&truth);
        v.returns()
            .filter(|&p| pose.apply(p)[2].abs() < 0.01)
            .count()
    };
    let views = poses(0.005);
    for (n, v) in fit.points_per_pose.iter().zip(&views) {
        assert!(*n > 100 && *n <= board_returns(v), "{n}");
    }
    assert!(fit.translation_std_m.iter().all(|&s| s > 0.0 && s < 0.002));
}

/// Without its sides the fit knows each pose only across the board's plane; with them,
/// also along it.
#[test]
fn the_sides_pin_the_board_along_its_plane() {
    let truth = truth();
    let views = poses(0.005);
    let sides =
        fit_target_extrinsics(&BOARD, &views, &truth, &TargetFitOptions::default()).expect("fits");
    let planes = fit_target_extrinsics(
        &BOARD,
        &views,
        &truth,
        &TargetFitOptions {
            sides: Sides::Ignore,
            ..TargetFitOptions::default()
        },
    )
    .expect("fits");
    assert!(planes.edges.is_none());
    // Returns on lines too short to cross a side: no sides, and no error.
    let dotted: Vec<BoardView> = views
        .iter()
        .map(|v| BoardView {
            scans: v.returns().map(|p| vec![p]).collect(),
            ..v.clone()
        })
        .collect();
    let fit =
        fit_target_extrinsics(&BOARD, &dotted, &truth, &TargetFitOptions::default()).expect("fits");
    assert!(fit.edges.is_none());
    let edges = sides.edges.as_ref().expect("the sides are seen");
    eprintln!(
        "sides' offset {:.4} ± {:.4} m (truth {MARGIN_M}); crossings per pose {:?}; σ \
         rotation {:.4?}° → {:.4?}°, translation {:.5?} m → {:.5?} m",
        edges.offset_m,
        edges.offset_std_m,
        edges.per_pose,
        planes.rotation_std_deg,
        sides.rotation_std_deg,
        planes.translation_std_m,
        sides.translation_std_m
    );
    let off = edges.offset_m - MARGIN_M;
    assert!(
        off.abs() < 0.001 && off.abs() < 3.0 * edges.offset_std_m,
        "{off} m"
    );
    assert!(
        edges.per_pose.iter().all(|&n| n >= 20),
        "{:?}",
        edges.per_pose
    );
    // The scan lines cross the left and right sides: the rotation about the camera's
    // axis and the translation across the image (camera x) gain; the sides they run
    // along (top, bottom) add nothing to camera y.
    assert!(sides.rotation_std_deg[2] < 0.85 * planes.rotation_std_deg[2]);
    assert!(sides.translation_std_m[0] < 0.9 * planes.translation_std_m[0]);
    let residual_rms = (edges.residuals_m.iter().map(|r| r * r).sum::<f64>()
        / edges.residuals_m.len() as f64)
        .sqrt();
    // Uniform over one 0.352° step at 1–1.8 m: 1.8–3.2 mm RMS.
    assert!((0.001..0.004).contains(&residual_rms), "{residual_rms} m");
}

/// Ten poses of the board, (distance, tilt) as [`view_with`] takes them.
const TEN_POSES: [(f64, [f64; 3]); 10] = [
    (1.0, [0.3, 0.0, 0.0]),
    (1.2, [-0.3, 0.2, 0.0]),
    (1.5, [0.0, 0.5, 0.1]),
    (1.1, [0.2, -0.5, 0.0]),
    (1.8, [-0.4, -0.3, 0.2]),
    (1.3, [0.5, 0.3, -0.1]),
    (2.0, [0.1, -0.2, 0.3]),
    (0.9, [-0.2, -0.4, -0.2]),
    (1.6, [0.4, 0.4, 0.0]),
    (1.4, [-0.5, 0.1, 0.1]),
];

/// The camera of the joint refinement's tests: the demo's, with a lens.
fn true_camera() -> CameraModel {
    CameraModel {
        fx: 588.0,
        fy: 586.8,
        cx: 376.0,
        cy: 240.0,
        distortion: [-0.12, 0.08, 0.0008, -0.0005, 0.0],
        ..CameraModel::nominal()
    }
}

/// [`TEN_POSES`] as the sensors see them when the intrinsics believed are `camera`: the
/// corners through the true lens with 0.1 px of noise, each board pose from PnP on them
/// through `camera`.
fn seen_through(camera: &CameraModel, seed: u64) -> Vec<BoardView> {
    use crate::{Correspondence, PnpOptions, solve_pnp};
    let mut rng = scanrig_core::numerics::rng::Rng::seed_from(seed);
    let object = BOARD.object_points();
    TEN_POSES
        .iter()
        .map(|&(d, w)| {
            let phase = rng.uniform();
            let mut view = view_with(d, w, phase, || 0.01 * rng.normal());
            view.corners_px = object
                .iter()
                .map(|&[x, y]| {
                    let p = view.camera_from_board.apply([x, y, 0.0]);
                    let [u, v] = true_camera().project(p).expect("in front");
                    [u + 0.1 * rng.normal(), v + 0.1 * rng.normal()]
                })
                .collect();
            let pairs: Vec<Correspondence> = object
                .iter()
                .zip(&view.corners_px)
                .map(|(&[x, y], &pixel)| Correspondence {
                    point_m: [x, y, 0.0],
                    pixel,
                })
                .collect();
            view.camera_from_board = solve_pnp(&pairs, camera, &PnpOptions::default())
                .expect("pnp")
                .camera_from_rig;
            view
        })
        .collect()
}

/// Intrinsics 1 % and a few pixels off bend every board pose the camera gives, and the
/// extrinsics with them; refined jointly, the corners and the laser's board points put
/// both right — as far as ten boards near the image's centre tell the principal point
/// and the lens (σ 1.5–2 px, 0.05 in k1: the σ says so, and the errors keep to it).
#[test]
fn refining_the_intrinsics_jointly_recovers_them_and_the_extrinsics() {
    let truth = truth();
    let believed = CameraModel {
        fx: 588.0 * 1.01,
        fy: 586.8 * 1.01,
        cx: 373.0,
        cy: 242.5,
        distortion: [-0.10, 0.06, 0.0, 0.0, 0.0],
        ..true_camera()
    };
    let views = seen_through(&believed, 5);
    let fixed =
        fit_target_extrinsics(&BOARD, &views, &truth, &TargetFitOptions::default()).expect("fits");
    let options = TargetFitOptions {
        refine_intrinsics: Some(believed),
        ..TargetFitOptions::default()
    };
    let joint = fit_target_extrinsics(&BOARD, &views, &truth, &options).expect("fits");
    let camera = joint.camera.as_ref().expect("refined");
    let (m, sd, t) = (&camera.model, &camera.std_dev, true_camera());
    let error = |fit: &TargetFit| {
        let dt = (0..3)
            .map(|i| (fit.camera_from_rig.translation_m[i] - truth.translation_m[i]).powi(2))
            .sum::<f64>()
            .sqrt();
        (angle_deg(&fit.camera_from_rig, &truth), dt)
    };
    let (fixed_deg, fixed_m) = error(&fixed);
    let (joint_deg, joint_m) = error(&joint);
    eprintln!(
        "fx {:.2} ± {:.2} (truth {}), fy {:.2} ± {:.2} ({}), cx {:.2} ± {:.2} ({}), cy {:.2} \
         ± {:.2} ({}), k1 {:.4} ± {:.4} ({}); corner RMS {:.3} px; extrinsics {fixed_deg:.3}° \
         {:.2} mm off with the believed intrinsics, {joint_deg:.3}° {:.2} mm refined",
        m.fx,
        sd.fx,
        t.fx,
        m.fy,
        sd.fy,
        t.fy,
        m.cx,
        sd.cx,
        t.cx,
        m.cy,
        sd.cy,
        t.cy,
        m.distortion[0],
        sd.distortion[0],
        t.distortion[0],
        crate::residual_stats(&camera.errors_px, "px").rms,
        fixed_m * 1e3,
        joint_m * 1e3
    );
    for (fit, truth, sd) in [
        (m.fx, t.fx, sd.fx),
        (m.fy, t.fy, sd.fy),
        (m.cx, t.cx, sd.cx),
        (m.cy, t.cy, sd.cy),
    ] {
        assert!((fit - truth).abs() < 4.0 * sd, "{fit} vs {truth} (σ {sd})");
    }
    assert!((m.fx / t.fx - 1.0).abs() < 2e-3 && (m.fy / t.fy - 1.0).abs() < 2e-3);
    assert!((m.distortion[0] - t.distortion[0]).abs() < 4.0 * sd.distortion[0]);
    assert_eq!(m.time_offset_s, believed.time_offset_s);
    assert!(
        fixed_deg > 0.3 && fixed_m > 0.01,
        "the believed intrinsics hardly matter"
    );
    // Within the extrinsics' targets (0.2°, 5 mm), and a fraction of the error the
    // believed intrinsics leave.
    assert!(
        joint_deg < 0.2 && joint_m < 0.005,
        "{joint_deg}° {joint_m} m"
    );
    assert!(joint_deg < 0.5 * fixed_deg && joint_m < 0.3 * fixed_m);
}

#[test]
fn refining_the_intrinsics_needs_every_poses_corners() {
    let mut views = seen_through(&true_camera(), 6);
    views[3].corners_px.pop();
    let options = TargetFitOptions {
        refine_intrinsics: Some(true_camera()),
        ..TargetFitOptions::default()
    };
    let e = fit_target_extrinsics(&BOARD, &views, &truth(), &options).expect_err("47 corners");
    assert!(
        matches!(
            e,
            TargetError::NoCorners {
                pose: 3,
                found: 47,
                expected: 48
            }
        ),
        "{e}"
    );
}

/// Over 60 seeds of [`TEN_POSES`] with 1 cm range-like noise, each laser point also
/// turned about the tilt axis by its pose's `tilt_error(rng)` (rad): the RMS of each
/// parameter's error over its reported σ (rx ry rz tx ty tz).
fn z_score_rms(
    mut tilt_error: impl FnMut(&mut scanrig_core::numerics::rng::Rng) -> f64,
) -> [f64; 6] {
    let truth = truth();
    let seeds = 60;
    let mut z_squared = [0.0; 6];
    for seed in 0..seeds {
        let mut rng = scanrig_core::numerics::rng::Rng::seed_from(seed);
        let views: Vec<BoardView> = TEN_POSES
            .iter()
            .map(|&(d, w)| {
                let phase = rng.uniform();
                let mut view = view_with(d, w, phase, || 0.01 * rng.normal());
                let tilt = RigidTransform::from_rotation_matrix(
                    &rotation([0.0, tilt_error(&mut rng), 0.0]),
                    [0.0; 3],
                );
                for p in view.scans.iter_mut().flatten() {
                    *p = tilt.apply(*p);
                }
                view
            })
            .collect();
        let fit = fit_target_extrinsics(&BOARD, &views, &truth, &TargetFitOptions::default())
            .expect("fits");
        let w = (fit.camera_from_rig.rotation() * truth.rotation().inverse()).scaled_axis();
        for axis in 0..3 {
            let rotation = w[axis].to_degrees() / fit.rotation_std_deg[axis];
            let translation = (fit.camera_from_rig.translation_m[axis] - truth.translation_m[axis])
                / fit.translation_std_m[axis];
            z_squared[axis] += rotation * rotation;
            z_squared[3 + axis] += translation * translation;
        }
    }
    z_squared.map(|s| (s / seeds as f64).sqrt())
}

/// The reported standard deviations mean what they say: with independent range noise,
/// each parameter's error over its σ has an RMS near 1 over 60 seeds.
#[test]
fn standard_deviations_match_the_errors_over_seeds() {
    let rms = z_score_rms(|_| 0.0);
    eprintln!("error / sigma RMS (rx ry rz tx ty tz): {rms:?}");
    // 60 seeds put the RMS of an honest z-score within ±0.25 of 1 at about 3σ; the
    // larger of the plain and the pose-robust σ leans a little above the truth.
    assert!(rms.iter().all(|r| (0.7..1.3).contains(r)), "{rms:?}");
}

/// ... and still when each pose's points share an error: every sweep's tilt off by
/// 3 mrad (σ; a 6 ms timing error at 30°/s). The plain covariance, which counts 600
/// points per pose as independent, put the RMS at 2.3 here, the sandwich without the
/// leave-one-out (CR1) at 1.5.
#[test]
fn standard_deviations_hold_when_each_sweep_has_its_own_tilt_error() {
    let rms = z_score_rms(|rng| 3e-3 * rng.normal());
    eprintln!("error / sigma RMS (rx ry rz tx ty tz): {rms:?}");
    assert!(rms.iter().all(|r| (0.6..1.4).contains(r)), "{rms:?}");
}

#[test]
fn parallel_boards_are_reported_as_degenerate() {
    let parallel: Vec<BoardView> = [1.0, 1.3, 1.6]
        .iter()
        .map(|&d| view(d, [0.0, 0.0, 0.0], 0.002))
        .collect();
    let e = fit_target_extrinsics(&BOARD, &parallel, &truth(), &TargetFitOptions::default())
        .expect_err("degenerate");
    assert!(matches!(e, TargetError::Degenerate(_)), "{e}");
}

#[test]
fn too_few_poses_with_board_points_is_an_error() {
    let mut views = poses(0.002);
    views.truncate(2);
    let e = fit_target_extrinsics(&BOARD, &views, &truth(), &TargetFitOptions::default())
        .expect_err("two poses");
    assert!(
        matches!(e, TargetError::TooFewPoses { usable: 2, .. }),
        "{e}"
    );
}
