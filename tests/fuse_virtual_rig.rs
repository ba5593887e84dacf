//! Fusion against the virtual rig's ground truth: occlusion-aware colours, dense depth maps
//! without interpolation across discontinuities, rectification, the paper model, bad input.

mod fuse_support;

use fuse_support::*;
use image::RgbImage;
use scanrig::fuse::{
    DepthMap, FramePolicy, FuseError, FuseOptions, Fusion, Projector, Rectifier, TimedFrame,
    fuse_sweep,
};
use scanrig_core::geometry::{RigCamera, vec3};
use scanrig_core::rig::CameraModel;
use scanrig_sim::scene::{CompiledScene, Ray, Scene, SurfaceId};

/// Tilts of the test sweeps: 80 scans from 20° down to 14° up (0.43° apart).
const TILTS_RAD: [f64; 2] = [-0.35, 0.25];
const ROWS: usize = 80;

struct Bench {
    compiled: CompiledScene,
    camera: RigCamera,
    image: RgbImage,
}

fn bench(camera: RigCamera) -> Bench {
    let scene = occluder_scene();
    Bench {
        compiled: scene.compile_at(0.0).expect("scene"),
        image: render(&scene, camera),
        camera,
    }
}

fn fuse(sweep: &VirtualSweep, image: &RgbImage, projector: &Projector) -> Fusion {
    let frames = [TimedFrame {
        stamp_ns: 1_000_000_000,
        image,
    }];
    fuse_sweep(&sweep.sweep, &frames, projector, &FuseOptions::default()).expect("fuses")
}

/// What the colours of a fused sweep are worth, against the truth.
#[derive(Debug, Default)]
struct ColourScore {
    hidden: usize,
    hidden_coloured: usize,
    visible: usize,
    visible_right: usize,
    visible_uncoloured: usize,
    visible_wrong: usize,
}

fn score(b: &Bench, sweep: &VirtualSweep, fusion: &Fusion) -> ColourScore {
    let centre = b.camera.centre_in_rig_m();
    let mut s = ColourScore::default();
    for (i, p) in sweep.true_points.iter().enumerate() {
        let (Some(surface), Some(p)) = (sweep.truth[i], *p) else {
            continue;
        };
        if b.camera.project_into_image(p).is_none() {
            continue;
        }
        let colour = fusion.colours[i];
        if hidden_from(&b.compiled, centre, p) {
            s.hidden += 1;
            s.hidden_coloured += usize::from(colour.is_some());
        } else {
            s.visible += 1;
            match colour {
                None => s.visible_uncoloured += 1,
                Some(c) if hue(c) == paint_hue(surface) => s.visible_right += 1,
                Some(_) => s.visible_wrong += 1,
            }
        }
    }
    s
}

#[test]
fn hidden_wall_points_stay_uncoloured_and_visible_points_take_their_surfaces_colour() {
    let (camera, mechanics) = nominal_rig();
    let b = bench(camera);
    let sweep = laser_sweep(&b.compiled, &mechanics, TILTS_RAD, ROWS, None, 0);
    let fusion = fuse(&sweep, &b.image, &Projector::Camera(camera));
    let s = score(&b, &sweep, &fusion);
    println!(
        "{s:?}, counts {:?}, guard {} px",
        fusion.counts, fusion.silhouette_radius_px
    );
    assert!(s.hidden > 300, "the scene must hide a band of wall: {s:?}");
    assert_eq!(
        s.hidden_coloured, 0,
        "no hidden point may be coloured: {s:?}"
    );
    let right = s.visible_right as f64 / s.visible as f64;
    assert!(
        right >= 0.99,
        "visible points coloured right: {right:.4} ({s:?})"
    );
    assert!(
        s.visible_wrong as f64 <= 0.002 * s.visible as f64,
        "wrong colours only in the antialiased silhouette band: {s:?}"
    );
    let c = fusion.counts;
    assert_eq!(
        c.coloured + c.occluded + c.outside_image + c.no_frame,
        c.points
    );
    assert_eq!(c.no_frame, 0);

    // Without the silhouette guard, wall points behind the panel's unmeshed border (between
    // its outermost returns and its true edge) are coloured blue: the guard is what holds.
    let mut options = FuseOptions::default();
    options.occlusion.silhouette_radius_px = Some(0);
    let frames = [TimedFrame {
        stamp_ns: 0,
        image: &b.image,
    }];
    let unguarded =
        fuse_sweep(&sweep.sweep, &frames, &Projector::Camera(camera), &options).expect("fuses");
    let u = score(&b, &sweep, &unguarded);
    println!("without the guard: {u:?}");
    assert!(u.hidden_coloured > 10, "{u:?}");
}

#[test]
fn hidden_points_the_raw_image_sees_beyond_the_rectified_one_stay_uncoloured() {
    // The panel at the right edge of the view: the band of wall it hides reaches the raw
    // image's border, ~37 px of which lies beyond the rectified image (barrel distortion).
    let (camera, mechanics) = nominal_rig();
    let scene = scene_with_panel_at([PANEL_X_M, -0.65, -0.05]);
    let b = Bench {
        compiled: scene.compile_at(0.0).expect("scene"),
        image: render(&scene, camera),
        camera,
    };
    let sweep = laser_sweep(&b.compiled, &mechanics, TILTS_RAD, ROWS, None, 0);
    let projector = Projector::Camera(camera);
    let fusion = fuse(&sweep, &b.image, &projector);
    let centre = camera.centre_in_rig_m();
    let (mut beyond, mut beyond_coloured) = (0, 0);
    for (i, p) in sweep.true_points.iter().enumerate() {
        let Some(p) = *p else { continue };
        let off_rectified = projector
            .project_rectified(p)
            .is_some_and(|q| !projector.contains_pixel(q.pixel));
        if off_rectified
            && camera.project_into_image(p).is_some()
            && hidden_from(&b.compiled, centre, p)
        {
            beyond += 1;
            beyond_coloured += usize::from(fusion.colours[i].is_some());
        }
    }
    let s = score(&b, &sweep, &fusion);
    println!("{beyond} hidden points beyond the rectified view, {beyond_coloured} coloured; {s:?}");
    assert!(
        beyond > 20,
        "the scene must put hidden points there: {beyond}"
    );
    assert_eq!(beyond_coloured, 0);
    assert_eq!(s.hidden_coloured, 0, "{s:?}");
    assert!(s.visible_right as f64 >= 0.99 * s.visible as f64, "{s:?}");
}

#[test]
fn a_noisy_laser_still_hides_the_occluded_band() {
    let (camera, mechanics) = nominal_rig();
    let b = bench(camera);
    let sweep = laser_sweep(&b.compiled, &mechanics, TILTS_RAD, ROWS, Some(7), 0);
    let fusion = fuse(&sweep, &b.image, &Projector::Camera(camera));
    let s = score(&b, &sweep, &fusion);
    println!("{s:?}, counts {:?}", fusion.counts);
    assert!(s.hidden > 300, "{s:?}");
    let hidden_uncoloured = 1.0 - s.hidden_coloured as f64 / s.hidden as f64;
    assert!(hidden_uncoloured >= 0.99, "{hidden_uncoloured:.4} {s:?}");
    let right = s.visible_right as f64 / s.visible as f64;
    assert!(
        right >= 0.97,
        "visible points coloured right: {right:.4} ({s:?})"
    );
}

/// The true depth (camera z) and surface at every rectified pixel, row-major.
fn true_depth(b: &Bench) -> Vec<Option<(f64, SurfaceId)>> {
    let m = &b.camera.model;
    let r = b.camera.camera_from_rig.rotation_matrix();
    let origin = b.camera.centre_in_rig_m();
    let (w, h) = (m.width as usize, m.height as usize);
    (0..w * h)
        .map(|i| {
            let (u, v) = ((i % w) as f64, (i / w) as f64);
            let d_cam = vec3::normalize([(u - m.cx) / m.fx, (v - m.cy) / m.fy, 1.0])?;
            let ray = Ray {
                origin_m: origin,
                direction: vec3::mat_t_vec(&r, d_cam),
            };
            let hit = b.compiled.nearest_hit(&ray, 100.0)?;
            Some((hit.distance_m * d_cam[2], hit.surface))
        })
        .collect()
}

/// Errors of a depth map's known pixels against the truth: (known, errors sorted, worst).
fn depth_errors(map: &DepthMap, truth: &[Option<(f64, SurfaceId)>]) -> Vec<f64> {
    let mut errors: Vec<f64> = map
        .depth_m
        .iter()
        .zip(truth)
        .filter(|(d, _)| d.is_finite())
        .map(|(&d, t)| t.map_or(f64::INFINITY, |(z, _)| (f64::from(d) - z).abs()))
        .collect();
    errors.sort_by(f64::total_cmp);
    errors
}

fn quantile(sorted: &[f64], q: f64) -> f64 {
    sorted[((sorted.len() - 1) as f64 * q) as usize]
}

#[test]
fn the_dense_depth_map_is_the_scenes_depth_and_never_bridges_a_discontinuity() {
    let (camera, mechanics) = nominal_rig();
    let b = bench(camera);
    let sweep = laser_sweep(&b.compiled, &mechanics, TILTS_RAD, ROWS, None, 0);
    let fusion = fuse(&sweep, &b.image, &Projector::Camera(camera));
    let truth = true_depth(&b);
    let errors = depth_errors(&fusion.depth, &truth);
    let pixels = truth.len();
    let (median, p99, worst) = (
        quantile(&errors, 0.5),
        quantile(&errors, 0.99),
        quantile(&errors, 1.0),
    );
    println!(
        "dense: {} of {pixels} px known; error median {median:.2e} m, p99 {p99:.2e} m, \
         worst {worst:.3} m, {} px over 3 mm",
        errors.len(),
        errors.iter().filter(|&&e| e > 0.003).count()
    );
    assert!(
        errors.len() > pixels / 2,
        "the sweep covers most of the image"
    );
    assert!(median < 1e-4 && p99 < 0.003, "exact planes, exact depth");
    // The panel is 1 m ahead of a wall at 3 m: a triangle bridging them, or wall depth
    // showing through the panel's unmeshed border, would err by ~2 m. Creases (floor to
    // wall) may err by a fraction of a laser cell.
    assert!(worst < 0.03, "worst error {worst} m");
    let over_3mm = errors.iter().filter(|&&e| e > 0.003).count();
    assert!(
        over_3mm * 100 < errors.len(),
        "only the crease: {over_3mm} px over 3 mm"
    );
    // The panel's silhouette band in the truth is NaN or the panel's depth.
    let w = camera.model.width as usize;
    let mut band = 0;
    for (i, t) in truth.iter().enumerate() {
        let Some((z, surface)) = *t else { continue };
        let beside_other = [i.wrapping_sub(1), i + 1, i.wrapping_sub(w), i + w]
            .iter()
            .any(|&j| {
                truth
                    .get(j)
                    .is_some_and(|u| u.is_some_and(|(_, s)| s != surface))
            });
        if beside_other && surface.index() == 2 {
            band += 1;
            let d = fusion.depth.depth_m[i];
            assert!(
                d.is_nan() || (f64::from(d) - z).abs() < 0.01,
                "pixel {i}: {d} vs {z}"
            );
        }
    }
    assert!(band > 500, "the panel's outline is in view: {band} px");
}

#[test]
fn a_noisy_laser_gives_depth_within_its_noise() {
    let (camera, mechanics) = nominal_rig();
    let b = bench(camera);
    let sweep = laser_sweep(&b.compiled, &mechanics, TILTS_RAD, ROWS, Some(11), 0);
    let fusion = fuse(&sweep, &b.image, &Projector::Camera(camera));
    let truth = true_depth(&b);
    // Relative errors: σ is 1 % of the range here (all of the scene is beyond 1 m).
    let mut relative: Vec<f64> = fusion
        .depth
        .depth_m
        .iter()
        .zip(&truth)
        .filter(|(d, _)| d.is_finite())
        .map(|(&d, t)| t.map_or(f64::INFINITY, |(z, _)| (f64::from(d) - z).abs() / z))
        .collect();
    relative.sort_by(f64::total_cmp);
    let (median, p99, worst) = (
        quantile(&relative, 0.5),
        quantile(&relative, 0.99),
        quantile(&relative, 1.0),
    );
    println!("noisy dense: median {median:.4}, p99 {p99:.4}, worst {worst:.4} of the depth");
    assert!(
        median < 0.01,
        "interpolation averages noise below σ: {median}"
    );
    assert!(p99 < 0.035, "within ~3σ: {p99}");
    assert!(worst < 0.2, "no bridged discontinuity (~200 %): {worst}");
}

#[test]
fn the_sparse_depth_map_holds_each_return_at_its_pixel() {
    let (camera, mechanics) = nominal_rig();
    let b = bench(camera);
    let sweep = laser_sweep(&b.compiled, &mechanics, TILTS_RAD, ROWS, None, 0);
    let fusion = fuse(&sweep, &b.image, &Projector::Camera(camera));
    let known = fusion.sparse_depth.known_pixels();
    let in_view = sweep
        .sweep
        .points_m
        .iter()
        .filter(|p| {
            p[0].is_finite()
                && Projector::Camera(camera)
                    .project_rectified(p.map(f64::from))
                    .is_some_and(|q| Projector::Camera(camera).contains_pixel(q.pixel))
        })
        .count();
    println!("sparse: {known} px from {in_view} returns in view");
    assert!(
        known <= in_view && known * 10 > in_view * 9,
        "one pixel per return, few shared"
    );
    // Its values are returns' depths: the scene's depth at the pixel, within the slope of
    // half a pixel — or, where a hidden return finds no nearer one on its pixel, the hidden
    // surface's (the holes of a splat map, why colouring tests against the dense mesh).
    let truth = true_depth(&b);
    let (mut agree, mut leaks, mut other) = (0, 0, 0);
    for (s, t) in fusion.sparse_depth.depth_m.iter().zip(&truth) {
        let (true, Some((z, _))) = (s.is_finite(), *t) else {
            continue;
        };
        let s = f64::from(*s);
        if (s - z).abs() < 0.01 + 0.01 * z {
            agree += 1;
        } else if s > z + 0.5 {
            leaks += 1;
        } else {
            other += 1;
        }
    }
    println!("sparse vs truth: {agree} agree, {leaks} hidden returns show through, {other} other");
    assert!(agree as f64 >= 0.97 * known as f64, "{agree} of {known}");
    assert!(leaks > 0, "the scene hides returns that a splat map shows");
    assert!(other * 1000 <= known, "{other} of {known}");
}

#[test]
fn rectification_matches_a_distortion_free_camera_with_the_same_k() {
    let (camera, _) = nominal_rig();
    let scene = Scene::calibration_area();
    let raw = render(&scene, camera);
    let pinhole = RigCamera {
        model: CameraModel {
            distortion: [0.0; 5],
            ..camera.model
        },
        ..camera
    };
    let want = render(&scene, pinhole);
    let rectifier = Rectifier::new(&camera.model).expect("map");
    assert_eq!(rectifier.rectified_model(), pinhole.model);
    let got = rectifier.rectify(&raw).expect("same size");
    // Compare where the rectified pixel's ray lands inside the raw image with a pixel to
    // spare (the corners of the rectified image see past the raw image and are black).
    let mut diffs = Vec::new();
    for (x, y, p) in got.enumerate_pixels() {
        let d_cam = [
            (f64::from(x) - camera.model.cx) / camera.model.fx,
            (f64::from(y) - camera.model.cy) / camera.model.fy,
            1.0,
        ];
        let Some([u, v]) = camera.model.project(d_cam) else {
            continue;
        };
        if u < 1.0
            || v < 1.0
            || u > f64::from(camera.model.width) - 2.0
            || v > f64::from(camera.model.height) - 2.0
        {
            continue;
        }
        let q = want.get_pixel(x, y);
        let diff = (0..3)
            .map(|c| i32::from(p[c]).abs_diff(i32::from(q[c])))
            .max()
            .unwrap_or(0);
        diffs.push(diff);
    }
    diffs.sort_unstable();
    let n = diffs.len();
    let mean = diffs.iter().map(|&d| f64::from(d)).sum::<f64>() / n as f64;
    let (p50, p99) = (diffs[n / 2], diffs[n * 99 / 100]);
    let big = diffs.iter().filter(|&&d| d > 40).count() as f64 / n as f64;
    println!(
        "rectified vs pinhole render: {n} px, mean {mean:.2}, p50 {p50}, p99 {p99}, >40: {big:.4}"
    );
    assert!(n > 300_000);
    assert!(p50 <= 1 && mean < 2.5, "pixel-level agreement");
    // Only edges (resampling blurs them by up to a pixel) differ much.
    assert!(big < 0.01, "{big}");
    // Without rectification the same comparison fails: the distortion moves pixels by tens.
    let unrectified = raw
        .pixels()
        .zip(want.pixels())
        .filter(|(a, b)| (0..3).any(|c| a[c].abs_diff(b[c]) > 40))
        .count() as f64
        / f64::from(raw.width() * raw.height());
    assert!(unrectified > 5.0 * big, "the test can fail: {unrectified}");
}

#[test]
fn the_paper_model_colours_and_maps_depth_through_its_equations() {
    let (camera, mechanics) = nominal_rig();
    let m = camera.model;
    let (paper, pinhole) = paper_model_of(camera);
    let b = bench(pinhole);
    let projector = Projector::Paper {
        model: paper,
        width: m.width,
        height: m.height,
    };
    assert!(projector.describe().contains("no rectification"));
    let sweep = laser_sweep(&b.compiled, &mechanics, TILTS_RAD, ROWS, None, 0);
    let fusion = fuse(&sweep, &b.image, &projector);
    let s = score(&b, &sweep, &fusion);
    println!("paper model: {s:?}");
    assert!(s.hidden > 300 && s.hidden_coloured == 0, "{s:?}");
    assert!(s.visible_right as f64 >= 0.99 * s.visible as f64, "{s:?}");
    // Depth = forward distance x_rig, which for this camera is its z.
    let errors = depth_errors(&fusion.depth, &true_depth(&b));
    assert!(quantile(&errors, 0.99) < 0.003 && quantile(&errors, 1.0) < 0.05);
}

#[test]
fn per_scan_frames_colour_each_row_from_its_own_frame() {
    let (camera, mechanics) = nominal_rig();
    let b = bench(camera);
    let sweep = laser_sweep(&b.compiled, &mechanics, TILTS_RAD, ROWS, None, 0);
    let black = RgbImage::new(camera.model.width, camera.model.height);
    // Frame 0 (the scene) at the sweep's start, frame 1 (black) at its end.
    let frames = [
        TimedFrame {
            stamp_ns: 0,
            image: &b.image,
        },
        TimedFrame {
            stamp_ns: (ROWS as i64 - 1) * 25_000_000,
            image: &black,
        },
    ];
    let options = FuseOptions {
        frame_policy: FramePolicy::PerScan,
        ..FuseOptions::default()
    };
    let fusion =
        fuse_sweep(&sweep.sweep, &frames, &Projector::Camera(camera), &options).expect("fuses");
    assert_eq!(fusion.frames.used(), vec![0, 1]);
    let w = sweep.sweep.width;
    for (i, c) in fusion.colours.iter().enumerate() {
        let Some(c) = c else { continue };
        let from_black = fusion.frames.per_row[i / w] == Some(1);
        assert_eq!(*c == [0, 0, 0], from_black, "cell {i}");
    }
    // The sweep middle is 0.99 s from either: with a 0.5 s limit, nothing is coloured.
    let options = FuseOptions {
        max_frame_gap_ns: Some(500_000_000),
        ..FuseOptions::default()
    };
    let fusion =
        fuse_sweep(&sweep.sweep, &frames, &Projector::Camera(camera), &options).expect("fuses");
    assert_eq!(fusion.counts.coloured, 0);
    assert_eq!(fusion.counts.no_frame, fusion.counts.points);
}

#[test]
fn bad_input_gives_errors_not_panics() {
    let (camera, mechanics) = nominal_rig();
    let scene = occluder_scene().compile_at(0.0).expect("scene");
    let sweep = laser_sweep(&scene, &mechanics, TILTS_RAD, 8, None, 0);
    let projector = Projector::Camera(camera);
    let small = RgbImage::new(640, 480);
    let frames = [TimedFrame {
        stamp_ns: 0,
        image: &small,
    }];
    let e =
        fuse_sweep(&sweep.sweep, &frames, &projector, &FuseOptions::default()).expect_err("size");
    assert!(matches!(
        e,
        FuseError::ImageSize {
            frame: 0,
            width: 640,
            ..
        }
    ));
    let text = e.to_string();
    assert!(
        text.contains("640×480") && text.contains("752×480"),
        "{text}"
    );

    // No frames: depth maps, no colours, every return counted.
    let fusion = fuse_sweep(&sweep.sweep, &[], &projector, &FuseOptions::default())
        .expect("no frames is fine");
    assert_eq!(fusion.counts.no_frame, fusion.counts.points);
    assert!(fusion.counts.points > 0 && fusion.depth.known_pixels() > 0);

    let mut torn = sweep.sweep.clone();
    torn.points_m.pop();
    let e = fuse_sweep(&torn, &[], &projector, &FuseOptions::default()).expect_err("shape");
    assert!(
        matches!(
            e,
            FuseError::SweepShape {
                field: "points_m",
                ..
            }
        ),
        "{e}"
    );

    let mut empty = sweep.sweep.clone();
    empty.scan_stamps_ns.clear();
    empty.points_m.clear();
    let fusion = fuse_sweep(&empty, &[], &projector, &FuseOptions::default()).expect("empty");
    assert_eq!(fusion.counts.points, 0);

    let mut options = FuseOptions::default();
    options.mesh.max_edge_fraction = f64::NAN;
    let e = fuse_sweep(&sweep.sweep, &[], &projector, &options).expect_err("option");
    assert!(e.to_string().contains("mesh.max_edge_fraction"), "{e}");

    let mut zero = camera;
    zero.model.width = 0;
    let e = fuse_sweep(
        &sweep.sweep,
        &[],
        &Projector::Camera(zero),
        &FuseOptions::default(),
    )
    .expect_err("empty image");
    assert!(matches!(e, FuseError::ImageGeometry { .. }), "{e}");
}
