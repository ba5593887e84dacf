//! The checkerboard detector and the intrinsics calibration on real photographs: OpenCV's
//! stereo sample pair (tests/fixtures/opencv-stereo, 13 + 13 hand-held 640×480 views of a
//! 9×6 board in a cluttered office), compared with OpenCV on the same images in the same
//! run, and the same photos altered in known ways.

mod common;

use std::path::{Path, PathBuf};

use common::{python, run_python_tool};
use image::GrayImage;
use proptest::prelude::*;
use scanrig_calib::{
    Board, BoardSize, IntrinsicsOptions, Rejection, View, calibrate_intrinsics, detect,
};

const BOARD: BoardSize = BoardSize { cols: 9, rows: 6 };
const SQUARE_M: f64 = 0.025;

fn camera_dir(camera: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures/opencv-stereo")
        .join(camera)
}

/// The photos of one camera (`left`, `right`), by name.
fn photos(camera: &str) -> Vec<PathBuf> {
    let mut paths: Vec<PathBuf> = std::fs::read_dir(camera_dir(camera))
        .expect("fixtures")
        .map(|e| e.expect("entry").path())
        .filter(|p| p.extension().is_some_and(|e| e == "jpg"))
        .collect();
    paths.sort();
    assert_eq!(paths.len(), 13, "{camera}: 13 photos");
    paths
}

fn gray(path: &Path) -> GrayImage {
    image::open(path).expect("photo").to_luma8()
}

/// OpenCV's detection and calibration of the same photos (tools/opencv_calibrate.py).
fn opencv(python: &Path, paths: &[PathBuf], dir: &Path) -> serde_json::Value {
    let case = dir.join("case.json");
    let json = serde_json::json!({
        "images": paths, "cols": BOARD.cols, "rows": BOARD.rows, "square_m": SQUARE_M,
    });
    std::fs::write(&case, serde_json::to_vec(&json).expect("json")).expect("case");
    serde_json::from_str(&run_python_tool(python, "opencv_calibrate.py", &[&case]))
        .expect("OpenCV's JSON")
}

/// RMS distance of each of our corners to the nearest of OpenCV's, px.
fn rms_to_nearest(ours: &[[f64; 2]], theirs: &[[f64; 2]]) -> (f64, f64) {
    let d: Vec<f64> = ours
        .iter()
        .map(|p| {
            theirs
                .iter()
                .map(|q| (p[0] - q[0]).hypot(p[1] - q[1]))
                .fold(f64::MAX, f64::min)
        })
        .collect();
    let rms = (d.iter().map(|e| e * e).sum::<f64>() / d.len() as f64).sqrt();
    (rms, d.iter().copied().fold(0.0, f64::max))
}

/// Both cameras: the board is found in every photo, and — with OpenCV present — in exactly
/// the photos OpenCV finds it in, the corners within 0.1 px RMS of OpenCV's `cornerSubPix`;
/// the calibration's RMS at most 1.1 × OpenCV's and fx, fy, cx, cy within 3σ of OpenCV's.
#[test]
fn both_cameras_are_found_and_calibrated_like_opencv_within_0_1_px_and_3_sigma() {
    for camera in ["left", "right"] {
        let paths = photos(camera);
        let mut views = Vec::new();
        for path in &paths {
            let image = gray(path);
            let detection = detect(&image, BOARD);
            let corners = detection
                .corners
                .unwrap_or_else(|r| panic!("{}: {r}", path.display()));
            views.push(View {
                name: path.display().to_string(),
                image_size: [image.width(), image.height()],
                corners_px: corners,
            });
        }
        let board = Board {
            size: BOARD,
            square_m: SQUARE_M,
        };
        let ours =
            calibrate_intrinsics(&views, board, &IntrinsicsOptions::default()).expect("calibrates");
        let c = ours.camera;
        eprintln!(
            "{camera}: scanrig fx {:.2} fy {:.2} cx {:.2} cy {:.2} k {:?}, RMS {:.4} px, {} of 13 views used",
            c.fx,
            c.fy,
            c.cx,
            c.cy,
            c.distortion,
            ours.rms_px,
            ours.used_views().count()
        );
        assert_eq!(ours.used_views().count(), 13, "{camera}: every view used");
        let Some(python) = python() else { continue };
        let dir = tempfile::tempdir().expect("tempdir");
        let cv = opencv(&python, &paths, dir.path());
        let found: Vec<&str> = cv["found"]
            .as_array()
            .expect("found")
            .iter()
            .map(|v| v.as_str().expect("path"))
            .collect();
        assert_eq!(found.len(), 13, "{camera}: OpenCV finds all 13");
        let mut worst = (0.0f64, String::new());
        let mut sum_sq = 0.0;
        for (view, theirs) in views.iter().zip(cv["corners"].as_array().expect("corners")) {
            let theirs: Vec<[f64; 2]> = serde_json::from_value(theirs.clone()).expect("corners");
            let (rms, max) = rms_to_nearest(&view.corners_px, &theirs);
            assert!(max < 1.0, "{}: a corner {max} px from OpenCV's", view.name);
            sum_sq += rms * rms;
            if rms > worst.0 {
                worst = (rms, view.name.clone());
            }
        }
        let rms = (sum_sq / views.len() as f64).sqrt();
        eprintln!(
            "{camera}: corners vs OpenCV cornerSubPix: RMS {rms:.4} px, worst view {:.4} px ({})",
            worst.0, worst.1
        );
        assert!(rms < 0.1, "{camera}: {rms} px RMS from OpenCV's corners");
        let get = |k: &str| cv[k].as_f64().expect(k);
        let sd = |k: &str| cv["std_dev"][k].as_f64().expect(k);
        eprintln!(
            "{camera}: OpenCV fx {:.2}±{:.2} fy {:.2}±{:.2} cx {:.2}±{:.2} cy {:.2}±{:.2}, RMS {:.4} px",
            get("fx"),
            sd("fx"),
            get("fy"),
            sd("fy"),
            get("cx"),
            sd("cx"),
            get("cy"),
            sd("cy"),
            get("rms_px")
        );
        assert!(
            ours.rms_px <= 1.1 * get("rms_px"),
            "{camera}: RMS {} px vs OpenCV's {} px",
            ours.rms_px,
            get("rms_px")
        );
        for (name, value) in [("fx", c.fx), ("fy", c.fy), ("cx", c.cx), ("cy", c.cy)] {
            assert!(
                (value - get(name)).abs() <= 3.0 * sd(name),
                "{camera}: {name} {value} vs OpenCV's {} ± {}",
                get(name),
                sd(name)
            );
        }
    }
}

/// Where OpenCV finds no board, none is found either: each of the left camera's photos
/// cropped through the middle of its board (the board cut by the border) next to the whole
/// photos, given to OpenCV in one run. OpenCV finds exactly the whole ones, and so does the
/// detector, the crops each rejected as cut by the border.
#[test]
fn no_board_is_found_where_opencv_finds_none() {
    let Some(python) = python() else { return };
    let dir = tempfile::tempdir().expect("tempdir");
    let whole = photos("left");
    let mut crops = Vec::new();
    for path in &whole {
        let image = gray(path);
        let corners = detect(&image, BOARD).corners.expect("whole photo");
        let xs: Vec<f64> = corners.iter().map(|p| p[0]).collect();
        let cut = 0.5 * (min(&xs) + max(&xs));
        let cropped =
            image::imageops::crop_imm(&image, 0, 0, cut as u32, image.height()).to_image();
        let outcome = detect(&cropped, BOARD).corners;
        assert!(
            matches!(outcome, Err(Rejection::CutByBorder { .. })),
            "{} cropped at x = {cut:.0}: {outcome:?}",
            path.display()
        );
        let name = path.file_stem().expect("name").to_string_lossy();
        let crop = dir.path().join(format!("{name}_cropped.png"));
        cropped.save(&crop).expect("crop");
        crops.push(crop);
    }
    let all: Vec<PathBuf> = whole.iter().chain(&crops).cloned().collect();
    let cv = opencv(&python, &all, dir.path());
    let found: Vec<PathBuf> = cv["found"]
        .as_array()
        .expect("found")
        .iter()
        .map(|v| PathBuf::from(v.as_str().expect("path")))
        .collect();
    assert_eq!(found, whole, "OpenCV finds the whole photos' boards only");
}

fn left01() -> GrayImage {
    gray(&photos("left")[0])
}

/// A board cut by a crop — through its squares, just inside or outside a line of corners,
/// from the right and from below, sharp and blurred — is rejected as cut by the border,
/// never taken as a smaller grid; the grid it reports fits in the corners left inside and
/// lacks at most one line of those more than 8 px inside (corners nearer the new border
/// cannot be found, and a line cut aslant is partly so near).
#[test]
fn a_board_cut_by_a_crop_is_rejected_as_cut_by_the_border() {
    let image = left01();
    let corners = detect(&image, BOARD).corners.expect("left01");
    let xs: Vec<f64> = corners.iter().map(|p| p[0]).collect();
    let ys: Vec<f64> = corners.iter().map(|p| p[1]).collect();
    let (left, right) = (min(&xs), max(&xs));
    let (top, bottom) = (min(&ys), max(&ys));
    // (crop width, crop height): through the last corner column and row, 4 px either side
    // of it, a third of the way in.
    let crops = [
        (right - 10.0, f64::from(image.height())),
        (right - 4.0, f64::from(image.height())),
        (right + 4.0, f64::from(image.height())),
        (left + 0.35 * (right - left), f64::from(image.height())),
        (f64::from(image.width()), bottom - 4.0),
        (f64::from(image.width()), bottom + 4.0),
        (f64::from(image.width()), top + 0.5 * (bottom - top)),
    ];
    for sigma in [0.0, 1.5] {
        for &(width, height) in &crops {
            let cropped =
                image::imageops::crop_imm(&image, 0, 0, width as u32, height as u32).to_image();
            let input = if sigma > 0.0 {
                blurred(&cropped, sigma)
            } else {
                cropped
            };
            let inside = |margin: f64| {
                corners
                    .iter()
                    .filter(|p| p[0] < width - margin && p[1] < height - margin)
                    .count()
            };
            let outcome = detect(&input, BOARD).corners;
            let Err(Rejection::CutByBorder { found, asked }) = outcome else {
                panic!("σ {sigma} px blur, cropped to {width:.0} × {height:.0}: {outcome:?}");
            };
            assert_eq!(asked, BOARD);
            let count = found.corner_count();
            let line = BOARD.cols.max(BOARD.rows) as usize;
            assert!(
                count <= inside(0.0) && count + line >= inside(8.0),
                "σ {sigma} px blur, cropped to {width:.0} × {height:.0}: {found} grid reported, \
                 {} to {} corners inside",
                inside(8.0),
                inside(0.0)
            );
        }
    }
}

fn min(v: &[f64]) -> f64 {
    v.iter().copied().fold(f64::MAX, f64::min)
}

fn max(v: &[f64]) -> f64 {
    v.iter().copied().fold(f64::MIN, f64::max)
}

/// Two photos side by side: two boards of the asked size make the view ambiguous; asked
/// for another size, the message says what was seen.
#[test]
fn a_second_board_pasted_in_makes_the_view_ambiguous() {
    let a = left01();
    let b = gray(&photos("left")[1]);
    let mut both = GrayImage::new(a.width() + b.width(), a.height());
    image::imageops::replace(&mut both, &a, 0, 0);
    image::imageops::replace(&mut both, &b, i64::from(a.width()), 0);
    let outcome = detect(&both, BOARD).corners;
    assert_eq!(
        outcome,
        Err(Rejection::Ambiguous {
            count: 2,
            asked: BOARD
        })
    );
    let asked = BoardSize { cols: 8, rows: 6 };
    let outcome = detect(&a, asked).corners.expect_err("a 9x6 board");
    assert_eq!(
        outcome.to_string(),
        "found 9x6 inner corners; asked for 8x6"
    );
}

/// Gaussian blur of σ px, through OpenCV's definition of the kernel's radius (3σ).
fn blurred(image: &GrayImage, sigma: f32) -> GrayImage {
    image::imageops::blur(image, sigma)
}

/// Moderate blur still gives the board within 0.3 px of the sharp photo's corners; heavy
/// blur (edges spread over more than a tenth of the squares) is rejected as too blurred,
/// whether the whole grid is still seen or blur has already taken some of its corners, and
/// blur that leaves nothing like a corner as no corners: never a wrong grid.
#[test]
fn moderate_blur_is_found_within_0_3_px_and_heavy_blur_rejected_as_too_blurred() {
    let image = left01();
    let sharp = detect(&image, BOARD).corners.expect("left01");
    let soft = detect(&blurred(&image, 1.5), BOARD)
        .corners
        .expect("σ 1.5 px blur");
    let (rms, _) = rms_to_nearest(&soft, &sharp);
    assert!(
        rms < 0.3,
        "blurred corners {rms} px RMS from the sharp ones"
    );
    // At σ 5 px every corner is still seen, at σ 6 px three are lost.
    for sigma in [5.0, 6.0] {
        let detection = detect(&blurred(&image, sigma), BOARD);
        let largest = detection.grids.first().map_or(0, Vec::len);
        match detection.corners {
            Err(Rejection::TooBlurred {
                edge_sigma_px,
                square_px,
            }) => {
                assert!(
                    edge_sigma_px > 0.1 * square_px && edge_sigma_px < 1.2 * f64::from(sigma),
                    "σ {sigma} px blur: edges of σ {edge_sigma_px} px on {square_px} px squares"
                );
                assert!(
                    largest >= 40,
                    "σ {sigma} px blur: a grid of {largest} corners"
                );
            }
            other => panic!("σ {sigma} px blur: {other:?}"),
        }
    }
    assert_eq!(
        detect(&blurred(&image, 9.0), BOARD).corners,
        Err(Rejection::NoCorners),
        "σ 9 px blur"
    );
}

/// How far a blurred photo's corners may lie from the sharp photo's, px.
#[derive(Clone, Copy)]
struct CornerBound {
    rms_px: f64,
    max_px: f64,
}

/// The blurs every sample photo is put through, σ px, each with the bound on how far its
/// found corners may lie from the sharp photo's: up to σ 2 px the edges stay well within
/// the detector's limit; at σ 3 px some reach the tenth of the squares it takes, which moves
/// the corners by up to half a pixel RMS, and no corner may be a pixel off.
const BLURS: [(f32, CornerBound); 4] = [
    (
        1.0,
        CornerBound {
            rms_px: 0.15,
            max_px: 0.5,
        },
    ),
    (
        1.5,
        CornerBound {
            rms_px: 0.15,
            max_px: 0.5,
        },
    ),
    (
        2.0,
        CornerBound {
            rms_px: 0.15,
            max_px: 0.6,
        },
    ),
    (
        3.0,
        CornerBound {
            rms_px: 0.5,
            max_px: 1.0,
        },
    ),
];

/// Every sample photo, left and right, blurred by each of [`BLURS`]: the board is found
/// with its corners within the bound of the sharp photo's, or rejected as too blurred or
/// for a corner off its row and column — never as cut by the border or for any other
/// reason. The photos are shared out over the
/// machine's cores; the outcomes per blur are printed (docs/validation.md, "Too blurred").
#[test]
fn every_photo_blurred_up_to_3_px_is_found_near_its_sharp_corners_or_rejected_as_too_blurred() {
    let paths: Vec<PathBuf> = ["left", "right"].into_iter().flat_map(photos).collect();
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
    let chunk = paths.len().div_ceil(threads);
    let outcomes: Vec<BlurOutcome> = std::thread::scope(|scope| {
        let workers: Vec<_> = paths
            .chunks(chunk)
            .map(|part| {
                scope.spawn(move || {
                    part.iter()
                        .flat_map(|p| blurred_outcomes(p))
                        .collect::<Vec<_>>()
                })
            })
            .collect();
        workers
            .into_iter()
            .flat_map(|w| w.join().expect("worker"))
            .collect()
    });
    let mut failures = Vec::new();
    for (sigma, bound) in BLURS {
        let of_sigma: Vec<&BlurOutcome> = outcomes.iter().filter(|o| o.sigma == sigma).collect();
        let mut moved: Vec<f64> = of_sigma
            .iter()
            .filter_map(|o| o.corners.as_ref().ok().map(|&(rms, _)| rms))
            .collect();
        moved.sort_by(f64::total_cmp);
        let farthest = of_sigma
            .iter()
            .filter_map(|o| o.corners.as_ref().ok().map(|&(_, max)| max))
            .fold(0.0, f64::max);
        let count = |reason: fn(&Rejection) -> bool| {
            of_sigma
                .iter()
                .filter(|o| o.corners.as_ref().err().is_some_and(reason))
                .count()
        };
        let too_blurred = count(|r| matches!(r, Rejection::TooBlurred { .. }));
        let stray = count(|r| matches!(r, Rejection::StrayCorner { .. }));
        eprintln!(
            "σ {sigma} px: {} of {} found, corners moved {:.3}–{:.3} px RMS (median {:.3}), at most {farthest:.3} px; {too_blurred} too blurred, {stray} with a stray corner",
            moved.len(),
            of_sigma.len(),
            moved.first().unwrap_or(&f64::NAN),
            moved.last().unwrap_or(&f64::NAN),
            moved.get(moved.len() / 2).unwrap_or(&f64::NAN),
        );
        for o in of_sigma {
            match o.corners {
                Ok((rms, max)) if rms >= bound.rms_px || max >= bound.max_px => {
                    failures.push(format!(
                        "{}, σ {sigma} px: corners {rms:.3} px RMS, up to {max:.3} px, from the sharp ones",
                        o.name
                    ))
                }
                Ok(_)
                | Err(Rejection::TooBlurred { .. })
                | Err(Rejection::StrayCorner { .. }) => {}
                Err(other) => failures.push(format!("{}, σ {sigma} px: {other}", o.name)),
            }
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

/// One photo under one blur: how far its corners moved from the sharp photo's (px RMS), or
/// why it was rejected.
struct BlurOutcome {
    name: String,
    sigma: f32,
    /// RMS and largest distance to the sharp photo's corners, px.
    corners: Result<(f64, f64), Rejection>,
}

/// One photo under each of [`BLURS`].
fn blurred_outcomes(path: &Path) -> Vec<BlurOutcome> {
    let image = gray(path);
    let sharp = detect(&image, BOARD).corners.expect("sharp photo");
    let name = path
        .file_name()
        .map_or_else(String::new, |n| n.to_string_lossy().into_owned());
    BLURS
        .into_iter()
        .map(|(sigma, _)| BlurOutcome {
            name: name.clone(),
            sigma,
            corners: detect(&blurred(&image, sigma), BOARD)
                .corners
                .map(|corners| rms_to_nearest(&corners, &sharp)),
        })
        .collect()
}

/// Darkened by gamma 2.2 and with Gaussian noise of σ 8 grey levels (a seeded generator),
/// the board is found within 0.3 px RMS of the clean photo's corners.
#[test]
fn gamma_and_noise_leave_the_corners_within_0_3_px() {
    let image = left01();
    let clean = detect(&image, BOARD).corners.expect("left01");
    let mut rng = scanrig_core::numerics::rng::Rng::seed_from(11);
    let altered = GrayImage::from_fn(image.width(), image.height(), |x, y| {
        let v = f64::from(image.get_pixel(x, y)[0]) / 255.0;
        let noisy = 255.0 * v.powf(2.2) + 8.0 * rng.normal();
        image::Luma([noisy.round().clamp(0.0, 255.0) as u8])
    });
    let found = detect(&altered, BOARD).corners.expect("gamma and noise");
    let (rms, _) = rms_to_nearest(&found, &clean);
    assert!(rms < 0.3, "{rms} px RMS from the clean corners");
}

/// The CLI on a folder of real photos, with the wrong board size: an error naming each
/// image and what was seen instead.
#[test]
fn cli_with_the_wrong_board_size_says_what_it_found() {
    let dir = tempfile::tempdir().expect("tempdir");
    let output = dir.path().join("calibration.toml");
    let overlay = dir.path().join("overlay");
    let out = common::scanrig(&[
        "calibrate",
        "intrinsics",
        "--images",
        camera_dir("left").to_str().expect("utf-8"),
        "--board",
        "8x6",
        "--square",
        "0.025",
        "-o",
        output.to_str().expect("utf-8"),
        "--overlay",
        overlay.to_str().expect("utf-8"),
    ]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{stderr}");
    assert!(
        stderr.contains("left01.jpg: found 9x6 inner corners; asked for 8x6"),
        "{stderr}"
    );
    assert!(
        overlay.join("left01_rejected.png").is_file(),
        "rejected overlay"
    );
    assert!(!output.exists(), "nothing written");
}

/// The CLI calibrates the right camera's photos; its JSON lists every image as found.
#[test]
fn cli_calibrates_the_right_camera_and_reports_every_image() {
    let dir = tempfile::tempdir().expect("tempdir");
    let output = dir.path().join("calibration.toml");
    let json = common::json_of(&common::scanrig(&[
        "calibrate",
        "intrinsics",
        "--images",
        camera_dir("right").to_str().expect("utf-8"),
        "--board",
        "9x6",
        "--square",
        "0.025",
        "-o",
        output.to_str().expect("utf-8"),
        "--json",
    ]));
    let images = json["images"].as_array().expect("images");
    assert_eq!(images.len(), 13, "{json}");
    assert!(images.iter().all(|i| i["found"] == true), "{json}");
    assert_eq!(json["views_used"], 13, "{json}");
    assert!(json["rms_px"].as_f64().is_some_and(|r| r < 0.5), "{json}");
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]
    /// No image makes the detector panic: arbitrary sizes and bytes, and real photos with
    /// arbitrary rectangles painted over them.
    #[test]
    fn no_image_makes_the_detector_panic(
        width in 1u32..96,
        height in 1u32..96,
        bytes in proptest::collection::vec(any::<u8>(), 96 * 96),
        rect in (0u32..640, 0u32..480, 1u32..200, 1u32..200, any::<u8>()),
    ) {
        let noise = GrayImage::from_fn(width, height, |x, y| image::Luma([bytes[(y * 96 + x) as usize]]));
        let _ = detect(&noise, BOARD);
        let mut photo = left01();
        let (x0, y0, w, h, v) = rect;
        for y in y0..(y0 + h).min(photo.height()) {
            for x in x0..(x0 + w).min(photo.width()) {
                photo.put_pixel(x, y, image::Luma([v]));
            }
        }
        let _ = detect(&photo, BOARD);
    }
}

/// The photo as a colour image (channels weighted like a warm light) and as the RGGB Bayer
/// mosaic a raw camera would deliver, each turned grey the way scanrig reads it (luma; a
/// recording's Bayer frames debayered first): the board within 0.3 px RMS of the grey
/// photo's corners.
#[test]
fn colour_and_bayer_input_give_the_grey_photos_corners_within_0_3_px() {
    let image = left01();
    let grey = detect(&image, BOARD).corners.expect("left01");
    let gains = [1.0, 0.85, 0.6];
    let channel =
        |x: u32, y: u32, c: usize| (f64::from(image.get_pixel(x, y)[0]) * gains[c]).round() as u8;
    let colour = image::RgbImage::from_fn(image.width(), image.height(), |x, y| {
        image::Rgb([channel(x, y, 0), channel(x, y, 1), channel(x, y, 2)])
    });
    let from_colour = image::DynamicImage::ImageRgb8(colour).to_luma8();
    // RGGB: red at (even, even), blue at (odd, odd), green elsewhere.
    let mosaic: Vec<u8> = (0..image.height())
        .flat_map(|y| (0..image.width()).map(move |x| (x, y)))
        .map(|(x, y)| match (y % 2, x % 2) {
            (0, 0) => channel(x, y, 0),
            (1, 1) => channel(x, y, 2),
            _ => channel(x, y, 1),
        })
        .collect();
    let bayer = scanrig_log::msg::sensor_msgs::Image {
        height: image.height(),
        width: image.width(),
        encoding: "bayer_rggb8".into(),
        step: image.width(),
        data: mosaic,
        ..Default::default()
    };
    let debayered = scanrig_devices::camera::rgb::to_rgb(&bayer).expect("debayer");
    let from_bayer = image::DynamicImage::ImageRgb8(debayered).to_luma8();
    for (name, input) in [("colour", from_colour), ("bayer", from_bayer)] {
        let found = detect(&input, BOARD).corners.expect(name);
        let (rms, _) = rms_to_nearest(&found, &grey);
        assert!(
            rms < 0.3,
            "{name}: {rms} px RMS from the grey photo's corners"
        );
    }
}
