//! End-to-end checks of the virtual camera against the lens model it renders through: points
//! and checkerboard corners land where [`scanrig_core::rig::CameraModel::project`] says, ideal mode
//! is exact and repeatable, and each imperfection does what its docs say.

use std::sync::Arc;

use super::*;
use crate::scene::{Paint, Plane, Pose, Rectangle, Scene, Shape, Surface};
use scanrig_core::geometry::{RigCamera, Vec3};
use scanrig_core::rig::Calibration;
use scanrig_devices::camera::{Frame, PixelEncoding};

fn nominal_camera() -> RigCamera {
    RigCamera::from_calibration(&Calibration::nominal())
}

/// The nominal camera at `factor` of its resolution (same field of view and lens), for
/// tests that need many pixels rendered but not 752×480 of them.
pub(super) fn scaled_camera(factor: f64) -> RigCamera {
    let mut cam = nominal_camera();
    let m = &mut cam.model;
    m.width = (f64::from(m.width) * factor).round() as u32;
    m.height = (f64::from(m.height) * factor).round() as u32;
    (m.fx, m.fy) = (m.fx * factor, m.fy * factor);
    (m.cx, m.cy) = ((m.cx + 0.5) * factor - 0.5, (m.cy + 0.5) * factor - 0.5);
    cam
}

fn surface(name: &str, shape: Shape) -> Surface {
    Surface {
        name: name.into(),
        reflectivity: 0.5,
        shape,
    }
}

/// A wall filling the view 2 m ahead, facing the camera, in one colour.
fn flat_wall(color: [u8; 3]) -> Scene {
    Scene {
        surfaces: vec![surface(
            "wall",
            Shape::Plane(Plane {
                point_m: [2.0, 0.0, 0.0],
                normal: [-1.0, 0.0, 0.0],
                paint: Paint::Color(color),
            }),
        )],
        schedule: None,
    }
}

/// Flat lighting (ambient only), so a fronto-parallel surface is uniformly bright.
fn flat_lit(mut config: SimCameraConfig) -> SimCameraConfig {
    config.shading = Shading { ambient: 1.0 };
    config
}

fn frame_of(config: &SimCameraConfig, scene: Scene, index: u64) -> Frame {
    SimCamera::new(config, scene)
        .expect("valid camera and scene")
        .frame(index)
        .expect("renders")
}

/// A grey image in f64, for sub-pixel measurements.
struct Grey {
    width: usize,
    values: Vec<f64>,
}

impl Grey {
    fn of_mono8(frame: &Frame) -> Grey {
        let width = frame.width as usize;
        Grey {
            width,
            values: frame
                .data
                .chunks(frame.step as usize)
                .flat_map(|row| row[..width].iter().map(|&v| f64::from(v)))
                .collect(),
        }
    }

    fn at(&self, x: usize, y: usize) -> f64 {
        self.values[y * self.width + x]
    }

    /// Smoothed by a Gaussian of σ `sigma_px` (separable, edges clamped): a sharp
    /// anti-aliased edge becomes smooth enough for bilinear interpolation to be unbiased.
    fn blurred(&self, sigma_px: f64) -> Grey {
        let radius = (3.0 * sigma_px).ceil() as i64;
        let kernel: Vec<f64> = (-radius..=radius)
            .map(|k| (-(k * k) as f64 / (2.0 * sigma_px * sigma_px)).exp())
            .collect();
        let total: f64 = kernel.iter().sum();
        let height = self.values.len() / self.width;
        let pass = |src: &[f64], along_x: bool| -> Vec<f64> {
            let (w, h) = (self.width as i64, height as i64);
            (0..w * h)
                .map(|i| {
                    let (x, y) = (i % w, i / w);
                    kernel
                        .iter()
                        .zip(-radius..=radius)
                        .map(|(k, d)| {
                            let (sx, sy) = if along_x {
                                ((x + d).clamp(0, w - 1), y)
                            } else {
                                (x, (y + d).clamp(0, h - 1))
                            };
                            k * src[(sy * w + sx) as usize]
                        })
                        .sum::<f64>()
                        / total
                })
                .collect()
        };
        let values = pass(&pass(&self.values, true), false);
        Grey {
            width: self.width,
            values,
        }
    }

    /// The value at (x, y), bilinearly interpolated.
    fn bilinear(&self, x: f64, y: f64) -> f64 {
        let (x0, y0) = (x.floor(), y.floor());
        let (s, t) = (x - x0, y - y0);
        let (i, j) = (x0 as usize, y0 as usize);
        (1.0 - t) * ((1.0 - s) * self.at(i, j) + s * self.at(i + 1, j))
            + t * ((1.0 - s) * self.at(i, j + 1) + s * self.at(i + 1, j + 1))
    }
}

#[test]
fn small_squares_render_where_the_lens_model_projects_them() {
    let cam = nominal_camera();
    // 3 cm squares 2 m ahead facing the rig (parallel to the image plane), at the centre
    // and out towards the corners, where the lens moves points by tens of pixels.
    let centres: [Vec3; 5] = [
        [2.0, 0.0, 0.1],
        [2.0, 1.1, 0.7],
        [2.0, -1.1, 0.7],
        [2.0, 1.1, -0.5],
        [2.0, -0.5, -0.45],
    ];
    let scene = Scene {
        surfaces: centres
            .iter()
            .enumerate()
            .map(|(i, &c)| {
                surface(
                    &format!("square-{i}"),
                    Shape::Rectangle(Rectangle {
                        pose: Pose::facing_rig(c),
                        size_m: [0.03, 0.03],
                        paint: Paint::Color([255; 3]),
                    }),
                )
            })
            .collect(),
        schedule: None,
    };
    let mut config = flat_lit(SimCameraConfig::ideal(cam));
    config.encoding = PixelEncoding::Mono8;
    let frame = frame_of(&config, scene, 0);
    for c in centres {
        let [u, v] = cam.project_into_image(c).expect("in view");
        let pinhole_u = cam.model.fx * -c[1] / c[0] + cam.model.cx;
        let (mut sum, mut su, mut sv) = (0.0, 0.0, 0.0);
        for y in (v as usize - 12)..=(v as usize + 12) {
            for x in (u as usize - 12)..=(u as usize + 12) {
                let value = f64::from(frame.data[y * frame.step as usize + x]);
                sum += value;
                su += value * x as f64;
                sv += value * y as f64;
            }
        }
        let (cu, cv) = (su / sum, sv / sum);
        let error_px = (cu - u).hypot(cv - v);
        assert!(
            error_px < 0.1,
            "square at {c:?}: centroid ({cu}, {cv}), projection ({u}, {v})"
        );
        assert!(sum > 40.0 * 255.0, "square at {c:?} is too small: {sum}");
        if c[1].abs() > 1.0 {
            assert!(
                (pinhole_u - u).abs() > 10.0,
                "the lens should matter at {c:?}"
            );
        }
    }
}

/// OpenCV's `cornerSubPix` idea: at the true corner c every image gradient in a window is
/// orthogonal to (q − c), so c solves Σ g·gᵀ · (q − c) = 0; iterated with the window
/// centred on the estimate (bilinear samples of a smoothed image) so the two arms of each
/// edge stay balanced.
fn refine_corner(image: &Grey, start: [f64; 2]) -> [f64; 2] {
    const HALF_WINDOW: i32 = 5;
    let mut c = start;
    for _ in 0..50 {
        let (mut a, mut b) = ([[0.0; 2]; 2], [0.0; 2]);
        for dy in -HALF_WINDOW..=HALF_WINDOW {
            for dx in -HALF_WINDOW..=HALF_WINDOW {
                let q = [c[0] + f64::from(dx), c[1] + f64::from(dy)];
                let g = [
                    (image.bilinear(q[0] + 1.0, q[1]) - image.bilinear(q[0] - 1.0, q[1])) / 2.0,
                    (image.bilinear(q[0], q[1] + 1.0) - image.bilinear(q[0], q[1] - 1.0)) / 2.0,
                ];
                for r in 0..2 {
                    for k in 0..2 {
                        a[r][k] += g[r] * g[k];
                        b[r] += g[r] * g[k] * q[k];
                    }
                }
            }
        }
        let det = a[0][0] * a[1][1] - a[0][1] * a[1][0];
        let next = [
            (a[1][1] * b[0] - a[0][1] * b[1]) / det,
            (a[0][0] * b[1] - a[1][0] * b[0]) / det,
        ];
        let step = (next[0] - c[0]).hypot(next[1] - c[1]);
        c = next;
        if step < 1e-5 {
            break;
        }
    }
    c
}

/// Smoothing before the corner search. Measured on this test's 192 corners with σ 1.5 px
/// and a ±5 px window: 0.048 px RMS with the default 3×3 adaptive anti-aliasing, 0.045 px
/// with 4×4; the estimator's own floor (8×8 or 16×16 sub-samples) is 0.027 px.
const BLUR_SIGMA_PX: f64 = 1.5;

#[test]
fn checkerboard_corners_are_where_the_true_corners_project() {
    let scene = Scene::calibration_area();
    let schedule = scene
        .schedule
        .clone()
        .expect("the default scene has a schedule");
    let cam = nominal_camera();
    let mut config = SimCameraConfig::ideal(cam);
    config.encoding = PixelEncoding::Mono8;
    let mut camera = SimCamera::new(&config, scene).expect("valid");
    let (mut sum_sq, mut count, mut worst) = (0.0, 0usize, 0.0f64);
    // Frontal near, leaning back 45°, turned 45°, and far.
    for pose in [0, 7, 8, 14] {
        let t_s = schedule.pose_start_s(pose) + 1.0;
        let index = (t_s * config.timing.rate_hz).round() as u64;
        let frame = camera.frame(index).expect("renders");
        let image = Grey::of_mono8(&frame).blurred(BLUR_SIGMA_PX);
        let compiled = camera.cache().scene().compile_at(t_s).expect("valid");
        let board = compiled.surface_id("board").expect("board");
        let Some(Shape::Checkerboard(b)) = compiled.surface(board).map(|s| &s.shape) else {
            panic!("the board is a checkerboard");
        };
        for corner in b.inner_corners_m() {
            let truth = cam
                .project_into_image(corner)
                .expect("every corner is in view");
            let inside = |x: f64, size: u32| (8.0..f64::from(size) - 8.0).contains(&x);
            if !inside(truth[0], cam.model.width) || !inside(truth[1], cam.model.height) {
                continue;
            }
            let start = [truth[0].round() + 0.3, truth[1].round() - 0.3];
            let found = refine_corner(&image, start);
            let error = (found[0] - truth[0]).hypot(found[1] - truth[1]);
            sum_sq += error * error;
            worst = worst.max(error);
            count += 1;
        }
    }
    let rms = (sum_sq / count as f64).sqrt();
    eprintln!("checkerboard corners: {count} corners, RMS {rms:.4} px, worst {worst:.4} px");
    assert!(count >= 150, "only {count} corners measured");
    assert!(
        rms <= 0.1,
        "RMS {rms} px over {count} corners (worst {worst} px)"
    );
}

#[test]
fn ideal_frames_are_exact_noise_free_and_repeatable() {
    let config = SimCameraConfig::ideal(scaled_camera(0.25));
    let scene = Scene::calibration_area();
    let mut camera = SimCamera::new(&config, scene.clone()).expect("valid");
    let a = camera.frame(3).expect("renders");
    // Same scene instant (the board is parked), another frame number: the same bytes.
    assert_eq!(camera.frame(4).expect("renders").data, a.data);
    assert_eq!(frame_of(&config, scene, 3), a);
    // Exactly the clean image, rounded: no noise, no vignetting, unit exposure.
    let clean = camera.clean_at(0.0).expect("renders");
    for (bytes, rgb) in a.data.chunks_exact(3).zip(clean.pixels()) {
        let want = rgb.map(|l| (255.0 * l + 0.5) as u8);
        assert_eq!(bytes, want);
    }
    assert_eq!((a.capture_stamp_ns, a.sequence), (100_000_000, 3));
}

#[test]
fn the_ray_table_renders_what_the_exact_inverse_renders() {
    let camera = scaled_camera(0.25);
    let scene = Scene::calibration_area().compile_at(0.0).expect("valid");
    let render = |rays| Renderer::new(&camera, rays, Antialias::default(), Shading::default());
    let table = render(RayMode::Table).render(&scene);
    let exact = render(RayMode::Exact).render(&scene);
    // The table's rays differ from the exact ones by ~1e-4 px, so now and then a sub-sample
    // that lies that close to an edge lands on its other side: one sub-sample's worth.
    let differences: Vec<f32> = table
        .pixels()
        .iter()
        .zip(exact.pixels())
        .map(|(a, b)| (0..3).map(|c| (a[c] - b[c]).abs()).fold(0.0, f32::max))
        .collect();
    let differing = differences.iter().filter(|&&d| d > 0.5 / 255.0).count();
    let worst = differences.iter().copied().fold(0.0f32, f32::max);
    assert!(
        differing * 1000 < differences.len(),
        "{differing} pixels differ"
    );
    let samples = Antialias::default().pattern().len() as f32;
    assert!(worst <= 1.0 / samples + 1e-6, "{worst}");
}

#[test]
fn adaptive_anti_aliasing_matches_supersampling_every_pixel() {
    let camera = scaled_camera(0.25);
    let scene = Scene::calibration_area().compile_at(0.0).expect("valid");
    let render = |adaptive| {
        let antialias = Antialias {
            samples_per_axis: 4,
            adaptive,
        };
        Renderer::new(&camera, RayMode::Table, antialias, Shading::default()).render(&scene)
    };
    let (adaptive, full) = (render(true), render(false));
    let differing = adaptive
        .pixels()
        .iter()
        .zip(full.pixels())
        .filter(|(a, b)| (0..3).any(|c| (a[c] - b[c]).abs() > 1.0 / 255.0))
        .count();
    let pixels = full.pixels().len();
    assert!(
        differing * 1000 < pixels,
        "{differing} of {pixels} pixels differ"
    );
    // A quarter-size image has 4× the edge pixels per pixel; at full size the saving is 8×.
    assert!(adaptive.stats().rays_cast * 3 < full.stats().rays_cast);
}

#[test]
fn noise_has_the_modelled_sigma_at_dark_and_bright_levels() {
    let noise = SensorNoise {
        read_sigma_dn: 1.5,
        electrons_per_dn: 10.0,
    };
    for (grey, gain) in [(10u8, 1.0), (120, 1.5)] {
        let mut config = flat_lit(SimCameraConfig::ideal(scaled_camera(0.5)));
        config.encoding = PixelEncoding::Mono8;
        config.sensor.gain = gain;
        config.sensor.noise = Some(noise);
        let frame = frame_of(&config, flat_wall([grey; 3]), 0);
        let n = frame.data.len() as f64;
        let mean = frame.data.iter().map(|&v| f64::from(v)).sum::<f64>() / n;
        let var = frame
            .data
            .iter()
            .map(|&v| (f64::from(v) - mean).powi(2))
            .sum::<f64>()
            / n;
        let signal_dn = f64::from(grey) * gain;
        // Rounding to whole DN adds 1/12 DN² of its own.
        let want = (noise.sigma_dn(signal_dn, gain).powi(2) + 1.0 / 12.0).sqrt();
        assert!(
            (mean - signal_dn).abs() < 0.2,
            "mean {mean} for {signal_dn}"
        );
        assert!(
            (var.sqrt() / want - 1.0).abs() < 0.1,
            "σ {} for {want}",
            var.sqrt()
        );
    }
}

#[test]
fn each_pixel_format_picks_its_channels() {
    let (r, g, b) = (200u8, 100u8, 50u8);
    let config = |encoding| {
        let mut c = flat_lit(SimCameraConfig::ideal(scaled_camera(0.125)));
        c.encoding = encoding;
        c
    };
    let frame = |encoding| frame_of(&config(encoding), flat_wall([r, g, b]), 0);
    let site = |f: &Frame, x: usize, y: usize| f.data[y * f.step as usize + x];
    for (encoding, tile) in [
        (PixelEncoding::BayerRggb8, [[r, g], [g, b]]),
        (PixelEncoding::BayerBggr8, [[b, g], [g, r]]),
        (PixelEncoding::BayerGbrg8, [[g, b], [r, g]]),
        (PixelEncoding::BayerGrbg8, [[g, r], [b, g]]),
    ] {
        let f = frame(encoding);
        assert_eq!(
            (f.step, f.data.len()),
            (f.width, (f.width * f.height) as usize)
        );
        for (y, x) in [(0, 0), (0, 1), (1, 0), (1, 1), (10, 21), (33, 4)] {
            assert_eq!(
                site(&f, x, y),
                tile[y % 2][x % 2],
                "{encoding} at ({x}, {y})"
            );
        }
    }
    let rgb = frame(PixelEncoding::Rgb8);
    assert_eq!(&rgb.data[..6], &[r, g, b, r, g, b]);
    assert_eq!(&frame(PixelEncoding::Bgr8).data[..3], &[b, g, r]);
    let luma = 0.299 * f64::from(r) + 0.587 * f64::from(g) + 0.114 * f64::from(b);
    assert_eq!(frame(PixelEncoding::Mono8).data[0], luma.round() as u8);
}

#[test]
fn vignetting_darkens_the_corners_by_the_configured_amount() {
    let mut config = flat_lit(SimCameraConfig::ideal(scaled_camera(0.25)));
    config.encoding = PixelEncoding::Mono8;
    config.sensor.vignetting = Some(Vignetting {
        corner_illumination: 0.5,
    });
    let f = frame_of(&config, flat_wall([200; 3]), 0);
    let at = |x: usize, y: usize| f.data[y * f.step as usize + x];
    let (cx, cy) = (
        config.camera.model.cx.round() as usize,
        config.camera.model.cy.round() as usize,
    );
    assert!(at(cx, cy) >= 199, "{}", at(cx, cy));
    let corner = at(f.width as usize - 1, f.height as usize - 1);
    assert!((95..=110).contains(&corner), "{corner}");
}

#[test]
fn exposure_and_gain_scale_and_clip() {
    let mut config = flat_lit(SimCameraConfig::ideal(scaled_camera(0.125)));
    config.encoding = PixelEncoding::Mono8;
    config.sensor.exposure = 0.5;
    assert_eq!(frame_of(&config, flat_wall([100; 3]), 0).data[0], 50);
    config.sensor.gain = 8.0;
    assert_eq!(frame_of(&config, flat_wall([100; 3]), 0).data[0], 255);
}

#[test]
fn the_static_cache_reuses_clean_frames_and_adds_fresh_noise() {
    let config = SimCameraConfig::new(scaled_camera(0.25));
    let mut camera = SimCamera::new(&config, Scene::calibration_area()).expect("valid");
    let clock = *camera.clock();
    let (a, b) = (
        camera.frame(0).expect("frame"),
        camera.frame(1).expect("frame"),
    );
    assert_eq!((camera.cache().renders(), camera.cache().reuses()), (1, 1));
    assert_ne!(a.data, b.data, "fresh noise per frame");
    let (clean_a, clean_b) = (
        camera.clean_at(clock.exposure_time_s(0)).expect("cached"),
        camera.clean_at(clock.exposure_time_s(1)).expect("cached"),
    );
    assert!(Arc::ptr_eq(&clean_a, &clean_b));
    // The schedule moves the board: a new render, and the clean image changes.
    let moved = (crate::scene::SCHEDULE_START_S * config.timing.rate_hz) as u64 + 5;
    camera.frame(moved).expect("frame");
    assert_eq!(camera.cache().renders(), 2);
    let clean_moved = camera
        .clean_at(clock.exposure_time_s(moved))
        .expect("cached");
    assert_ne!(clean_moved.pixels(), clean_a.pixels());
    // The same frame number from a fresh camera: the same noise.
    let mut again = SimCamera::new(&config, Scene::calibration_area()).expect("valid");
    assert_eq!(again.frame(1).expect("frame").data, b.data);
}

#[test]
fn frames_carry_their_camera_clock_stamps() {
    let mut cam = scaled_camera(0.125);
    cam.model.time_offset_s = -1.25;
    let mut camera = SimCamera::new(&SimCameraConfig::new(cam), flat_wall([90; 3])).expect("valid");
    let clock = *camera.clock();
    for index in [0, 7, 300] {
        let f = camera.frame(index).expect("frame");
        assert_eq!(f.sequence, index);
        assert_eq!(f.capture_stamp_ns, clock.stamp_ns(index));
        let exposure_ns = timing::seconds_to_ns(clock.exposure_time_s(index));
        assert!((f.capture_stamp_ns - exposure_ns + 1_250_000_000).abs() <= 1);
    }
    assert_ne!(clock.exposure_time_s(7), 7.0 / 30.0, "jitter is on");
}

#[test]
fn a_bad_scene_or_setting_is_refused_with_its_name() {
    let mut scene = flat_wall([1; 3]);
    if let Shape::Plane(p) = &mut scene.surfaces[0].shape {
        p.normal = [0.0; 3];
    }
    let e = SimCamera::new(&SimCameraConfig::nominal(), scene).expect_err("zero normal");
    assert!(e.to_string().contains("surface[0].plane.normal"), "{e}");
    let mut config = SimCameraConfig::nominal();
    config.sensor.noise = Some(SensorNoise {
        read_sigma_dn: 1.0,
        electrons_per_dn: 0.0,
    });
    let e = SimCamera::new(&config, flat_wall([1; 3])).expect_err("no electrons");
    assert!(
        e.to_string().contains("sensor.noise.electrons_per_dn"),
        "{e}"
    );
}
