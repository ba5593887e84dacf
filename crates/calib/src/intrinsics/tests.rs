//! The calibration recovers a known camera from synthetic views.

use super::*;
use scanrig_core::numerics::rng::Rng;

const TRUE_K: [f64; INTRINSICS] = [
    588.2, 586.9, 372.8, 241.7, -0.205, 0.086, 0.0006, -0.0005, -0.011,
];

fn board() -> Board {
    Board {
        size: BoardSize { cols: 8, rows: 6 },
        square_m: 0.06,
    }
}

/// Board poses (rotation vector, translation of the board's first corner) that keep the
/// 8×6 board in a 752×480 image, tilted various ways.
fn poses() -> Vec<[f64; PER_VIEW]> {
    vec![
        [0.0, 0.0, 0.0, -0.21, -0.15, 1.0],
        [0.5, 0.0, 0.0, -0.21, -0.15, 0.9],
        [-0.5, 0.2, 0.0, -0.21, -0.10, 1.0],
        [0.0, 0.6, 0.1, -0.15, -0.15, 1.1],
        [0.1, -0.6, -0.1, -0.25, -0.15, 1.0],
        [0.3, 0.4, 0.2, -0.45, -0.30, 1.3],
        [-0.3, -0.4, -0.2, 0.05, 0.02, 1.3],
        [0.4, -0.3, 0.0, 0.0, -0.35, 1.4],
    ]
}

fn views(noise_px: f64, seed: u64) -> Vec<View> {
    let object = board().object_points();
    let mut rng = Rng::seed_from(seed);
    poses()
        .iter()
        .enumerate()
        .map(|(i, pose)| View {
            name: format!("view{i}"),
            image_size: [752, 480],
            corners_px: object
                .iter()
                .map(|&p| {
                    let uv = project(&TRUE_K, pose, p).expect("in front");
                    assert!(
                        uv[0] > 0.0 && uv[0] < 752.0 && uv[1] > 0.0 && uv[1] < 480.0,
                        "{i}: {uv:?}"
                    );
                    [
                        uv[0] + noise_px * rng.normal(),
                        uv[1] + noise_px * rng.normal(),
                    ]
                })
                .collect(),
        })
        .collect()
}

#[test]
fn exact_corners_give_the_true_camera() {
    let r = calibrate_intrinsics(&views(0.0, 0), board(), &IntrinsicsOptions::default())
        .expect("calibrates");
    let c = r.camera;
    let got = [
        c.fx,
        c.fy,
        c.cx,
        c.cy,
        c.distortion[0],
        c.distortion[1],
        c.distortion[2],
        c.distortion[3],
        c.distortion[4],
    ];
    for (g, t) in got.iter().zip(TRUE_K) {
        assert!((g - t).abs() < 1e-6 * t.abs().max(1.0), "{got:?}");
    }
    assert!(r.rms_px < 1e-6, "{}", r.rms_px);
    assert!(r.views.iter().all(|v| v.used));
}

#[test]
fn lm_recovers_the_truth_from_a_perturbed_start() {
    let vs = views(0.0, 0);
    let object = board().object_points();
    let problem = Reprojection {
        object: &object,
        views: vs.iter().map(|v| v.corners_px.as_slice()).collect(),
    };
    let mut start = vec![560.0, 610.0, 360.0, 250.0, 0.0, 0.0, 0.0, 0.0, 0.0];
    for p in poses() {
        start.extend([
            p[0] + 0.05,
            p[1] - 0.04,
            p[2] + 0.03,
            p[3] + 0.02,
            p[4] - 0.02,
            p[5] * 1.05,
        ]);
    }
    let fit = solve(&problem, &start, &SolveOptions::default()).expect("fits");
    for (g, t) in fit.params.iter().zip(TRUE_K) {
        assert!(
            (g - t).abs() < 1e-6 * t.abs().max(1.0),
            "{:?}",
            &fit.params[..9]
        );
    }
}

#[test]
fn standard_deviations_match_the_spread_over_noise_seeds() {
    // z = (estimate − truth)/σ over seeds should have unit RMS.
    let noise = 0.2;
    let mut z2 = [0.0; 4];
    let seeds = 20;
    for seed in 1..=seeds {
        let r = calibrate_intrinsics(&views(noise, seed), board(), &IntrinsicsOptions::default())
            .expect("calibrates");
        let c = r.camera;
        let s = r.std_dev;
        for (k, (e, t, sd)) in [
            (c.fx, TRUE_K[0], s.fx),
            (c.fy, TRUE_K[1], s.fy),
            (c.cx, TRUE_K[2], s.cx),
            (c.cy, TRUE_K[3], s.cy),
        ]
        .into_iter()
        .enumerate()
        {
            z2[k] += ((e - t) / sd).powi(2) / seeds as f64;
        }
        assert!((r.sigma_px - noise).abs() < 0.03, "σ̂ {}", r.sigma_px);
    }
    let z_rms: Vec<f64> = z2.iter().map(|v| v.sqrt()).collect();
    eprintln!("RMS of (estimate − truth)/σ over {seeds} seeds, fx fy cx cy: {z_rms:.2?}");
    // χ² with 20 samples: the RMS of z lies within 0.6..1.6 with high probability (40
    // seeds gave 1.21 1.22 0.99 1.00: the linearised σ of the focal lengths is ~20 %
    // optimistic at 8 views with 0.2 px noise).
    assert!(
        z_rms.iter().all(|z| (0.6..1.6).contains(z)),
        "z RMS {z_rms:?}"
    );
}

#[test]
fn an_outlier_view_is_rejected_and_the_rest_refitted() {
    let mut vs = views(0.05, 3);
    for p in &mut vs[5].corners_px {
        p[0] += 3.0 * (p[1] / 50.0).sin();
    }
    let r = calibrate_intrinsics(&vs, board(), &IntrinsicsOptions::default()).expect("calibrates");
    let used: Vec<bool> = r.views.iter().map(|v| v.used).collect();
    assert_eq!(used.iter().filter(|u| !**u).count(), 1, "{used:?}");
    assert!(!used[5]);
    assert!((r.camera.fx - TRUE_K[0]).abs() < 1.0, "{}", r.camera.fx);
}

#[test]
fn bad_input_gives_clear_errors() {
    let vs = views(0.0, 0);
    let e = calibrate_intrinsics(&vs[..2], board(), &IntrinsicsOptions::default())
        .expect_err("two views");
    assert!(
        matches!(
            e,
            CalibError::TooFewViews {
                found: 2,
                needed: 3,
                ..
            }
        ),
        "{e}"
    );
    let mut odd = vs.clone();
    odd[3].image_size = [640, 480];
    let e = calibrate_intrinsics(&odd, board(), &IntrinsicsOptions::default()).expect_err("sizes");
    assert!(
        e.to_string().contains("view0 is 752x480, view3 is 640x480"),
        "{e}"
    );
    let mut short = vs.clone();
    short[1].corners_px.pop();
    let e =
        calibrate_intrinsics(&short, board(), &IntrinsicsOptions::default()).expect_err("corners");
    assert!(e.to_string().contains("view1: 47 corners"), "{e}");
    let e = calibrate_intrinsics(
        &vs,
        Board {
            square_m: 0.0,
            ..board()
        },
        &IntrinsicsOptions::default(),
    )
    .expect_err("square");
    assert!(matches!(e, CalibError::BadSquare(_)));
}

#[test]
fn parallel_boards_are_refused() {
    let object = board().object_points();
    let vs: Vec<View> = [
        [-0.2, -0.15, 1.0],
        [-0.3, -0.1, 1.3],
        [-0.1, -0.2, 0.9],
        [-0.25, -0.05, 1.6],
    ]
    .iter()
    .enumerate()
    .map(|(i, t)| View {
        name: format!("v{i}"),
        image_size: [752, 480],
        corners_px: object
            .iter()
            .map(|&p| project(&TRUE_K, &[0.3, 0.2, 0.0, t[0], t[1], t[2]], p).expect("front"))
            .collect(),
    })
    .collect();
    let e =
        calibrate_intrinsics(&vs, board(), &IntrinsicsOptions::default()).expect_err("parallel");
    assert!(matches!(e, CalibError::Degenerate(_)), "{e}");
}
