//! `scanrig calibrate intrinsics --images DIR | --mcap FILE --board COLSxROWS --square M -o CALIB`:
//! reads the images (a folder of PNG/JPEG files, or `/camera/image_raw[/compressed]` of a
//! recording), detects the board ([`calib::detect_board`]), picks a recording's frames
//! ([`calib::select_views`]), calibrates ([`calib::calibrate_intrinsics`]), writes
//! `[camera]` and `[estimation.camera]`, and prints a summary or one JSON object.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{Context, bail};
use clap::Args;
use image::{GrayImage, Rgb, RgbImage};
use serde_json::json;

use super::{CalibrationOutput, update_calibration};
use scanrig::jobs::board_frames;
use scanrig_calib::{
    self as calib, Board, BoardSize, CalibError, FrameDetection, IntrinsicsOptions,
    IntrinsicsResult, SelectOptions, View,
};
use scanrig_core::rig::{InputFile, Section};
use scanrig_log::LogReader;

#[derive(Debug, Args)]
#[command(group(clap::ArgGroup::new("source").required(true).args(["images", "mcap"])))]
pub struct IntrinsicsArgs {
    /// A folder of PNG/JPEG images of the checkerboard (every file is used, by name order).
    #[arg(long, value_name = "DIR")]
    pub images: Option<PathBuf>,
    /// A recording: frames of /camera/image_raw or /camera/image_raw/compressed, one per
    /// still board pose (the sharpest), up to --max-views spread over positions and tilts.
    #[arg(long, value_name = "FILE")]
    pub mcap: Option<PathBuf>,
    /// Inner corners of the board, COLSxROWS (8x6 for a board of 9×7 squares).
    #[arg(long, value_name = "COLSxROWS", value_parser = parse_board)]
    pub board: BoardSize,
    /// Side of one square, metres.
    #[arg(long, value_name = "METRES")]
    pub square: f64,
    /// Views to calibrate from at most (recordings).
    #[arg(long, default_value_t = 30)]
    pub max_views: usize,
    /// Look at a recording's frames this far apart at least, seconds (detection costs time;
    /// a pose held still for a second still gets several looks).
    #[arg(long, default_value_t = 0.2)]
    pub frame_step_s: f64,
    #[command(flatten)]
    pub output: CalibrationOutput,
}

pub(super) fn parse_board(text: &str) -> Result<BoardSize, String> {
    BoardSize::parse(text).ok_or_else(|| {
        format!("expected inner corners as COLSxROWS (e.g. 8x6, both ≥ 2), got {text:?}")
    })
}

/// One image the board was looked for in.
struct Looked {
    name: String,
    gray: GrayImage,
    corners: Option<Vec<[f64; 2]>>,
}

pub fn run(args: &IntrinsicsArgs) -> anyhow::Result<ExitCode> {
    if !(args.square.is_finite() && args.square > 0.0) {
        bail!(
            "--square must be a positive length in metres, got {}",
            args.square
        );
    }
    let board = Board {
        size: args.board,
        square_m: args.square,
    };
    let (looked, inputs, source) = match (&args.images, &args.mcap) {
        (Some(dir), _) => {
            let (looked, inputs) = from_folder(dir, args.board)?;
            (looked, inputs, dir.display().to_string())
        }
        (None, Some(file)) => {
            let looked = from_recording(file, args)?;
            let input = InputFile::from_path(file)
                .with_context(|| format!("hashing {}", file.display()))?;
            (looked, vec![input], file.display().to_string())
        }
        (None, None) => bail!("give --images DIR or --mcap FILE"),
    };
    let without: Vec<&str> = looked
        .iter()
        .filter(|l| l.corners.is_none())
        .map(|l| l.name.as_str())
        .collect();
    let views: Vec<View> = looked
        .iter()
        .filter_map(|l| {
            l.corners.as_ref().map(|c| View {
                name: l.name.clone(),
                image_size: [l.gray.width(), l.gray.height()],
                corners_px: c.clone(),
            })
        })
        .collect();
    if views.is_empty() {
        bail!(
            "no {} checkerboard (inner corners) found in any of the {} images of {source}",
            args.board,
            looked.len()
        );
    }
    let result = calib::calibrate_intrinsics(&views, board, &IntrinsicsOptions::default())
        .with_context(|| format!("calibrating from {} views of {source}", views.len()))?;
    let notes = format!(
        "{} board, {} m squares; {} of {} views used, from {source}",
        args.board,
        args.square,
        result.used_views().count(),
        looked.len()
    );
    let estimation = result.estimation(inputs, notes);
    update_calibration(&args.output.output, |c| {
        c.camera = scanrig_core::rig::CameraModel {
            time_offset_s: c.camera.time_offset_s,
            ..result.camera
        };
        c.estimation.insert(Section::Camera, estimation);
    })?;
    if let Some(dir) = &args.output.overlay {
        write_overlays(dir, &looked, &result)?;
    }
    if args.output.json {
        println!(
            "{}",
            serde_json::to_string_pretty(&json_report(&result, &without, &args.output.output))?
        );
    } else {
        print_summary(&result, &without, &args.output.output);
    }
    Ok(ExitCode::SUCCESS)
}

/// Every PNG/JPEG in `dir` (by name), decoded to grey, the board looked for in each; the
/// inputs hashed. All images must be of one size.
fn from_folder(dir: &Path, board: BoardSize) -> anyhow::Result<(Vec<Looked>, Vec<InputFile>)> {
    let mut paths: Vec<PathBuf> = std::fs::read_dir(dir)
        .with_context(|| format!("reading the folder {}", dir.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.extension()
                .and_then(|e| e.to_str())
                .is_some_and(|e| matches!(e.to_ascii_lowercase().as_str(), "png" | "jpg" | "jpeg"))
        })
        .collect();
    paths.sort();
    if paths.is_empty() {
        bail!("{} holds no PNG or JPEG images", dir.display());
    }
    let mut grays: Vec<(String, GrayImage)> = Vec::with_capacity(paths.len());
    let mut inputs = Vec::with_capacity(paths.len());
    for path in &paths {
        let name = path.file_name().map_or_else(
            || path.display().to_string(),
            |n| n.to_string_lossy().into_owned(),
        );
        let image =
            image::open(path).with_context(|| format!("reading the image {}", path.display()))?;
        let gray = image.to_luma8();
        if let Some((first, first_gray)) = grays.first()
            && first_gray.dimensions() != gray.dimensions()
        {
            return Err(CalibError::MismatchedImageSizes {
                first: first.clone(),
                first_size: [first_gray.width(), first_gray.height()],
                other: name,
                other_size: [gray.width(), gray.height()],
            }
            .into());
        }
        inputs.push(
            InputFile::from_path(path).with_context(|| format!("hashing {}", path.display()))?,
        );
        grays.push((name, gray));
    }
    let looked = detect_all(grays, board);
    Ok((looked, inputs))
}

/// The board in every image, in parallel.
fn detect_all(grays: Vec<(String, GrayImage)>, board: BoardSize) -> Vec<Looked> {
    use rayon::prelude::*;
    grays
        .into_par_iter()
        .map(|(name, gray)| {
            let corners = calib::detect_board(&gray, board);
            Looked {
                name,
                gray,
                corners,
            }
        })
        .collect()
}

/// Frames of a recording's camera topic at least `frame_step_s` apart, the board looked
/// for in each ([`board_frames::look_for_board`]), then one per still pose
/// ([`calib::select_views`]); the chosen frames are decoded again for the overlays. Frames
/// without a board are only counted.
fn from_recording(file: &Path, args: &IntrinsicsArgs) -> anyhow::Result<Vec<Looked>> {
    let reader = LogReader::open(&[file]).with_context(|| format!("opening {}", file.display()))?;
    let seen = board_frames::look_for_board(&reader, args.board, args.frame_step_s)?;
    let detections: Vec<FrameDetection> = seen.frames.iter().map(|s| s.detection.clone()).collect();
    let chosen = calib::select_views(
        &detections,
        args.board,
        seen.image_size,
        &SelectOptions {
            max_views: args.max_views.max(1),
            ..SelectOptions::default()
        },
    );
    if chosen.is_empty() {
        // Nothing usable: say how many frames were looked at.
        return Ok(seen
            .frames
            .into_iter()
            .map(|s| Looked {
                name: s.name,
                gray: GrayImage::new(1, 1),
                corners: None,
            })
            .collect());
    }
    let wanted: BTreeSet<u64> = chosen.iter().map(|&i| seen.frames[i].log_time_ns).collect();
    let mut grays = board_frames::gray_frames(&reader, &wanted)?;
    Ok(chosen
        .iter()
        .filter_map(|&i| {
            let frame = &seen.frames[i];
            Some(Looked {
                name: frame.name.clone(),
                gray: grays.remove(&frame.log_time_ns)?,
                corners: frame.detection.corners_px.clone(),
            })
        })
        .collect())
}

/// `DIR/<view>_overlay.png`: the image with each detected corner as a green cross and its
/// reprojection through the calibrated model as a red circle (rejected views too).
fn write_overlays(dir: &Path, looked: &[Looked], result: &IntrinsicsResult) -> anyhow::Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    for view in &result.views {
        let Some(l) = looked.iter().find(|l| l.name == view.name) else {
            continue;
        };
        let Some(corners) = &l.corners else { continue };
        let mut rgb: RgbImage = image::DynamicImage::ImageLuma8(l.gray.clone()).to_rgb8();
        for p in corners {
            draw_cross(&mut rgb, *p, 4, Rgb([0, 220, 0]));
        }
        for p in &view.reprojected_px {
            draw_circle(&mut rgb, *p, 3.0, Rgb([255, 40, 40]));
        }
        let stem = Path::new(&view.name)
            .file_stem()
            .map_or_else(|| view.name.clone(), |s| s.to_string_lossy().into_owned());
        let path = dir.join(format!("{stem}_overlay.png"));
        rgb.save(&path)
            .with_context(|| format!("writing {}", path.display()))?;
    }
    Ok(())
}

fn put(img: &mut RgbImage, x: i64, y: i64, colour: Rgb<u8>) {
    if x >= 0 && y >= 0 && (x as u32) < img.width() && (y as u32) < img.height() {
        img.put_pixel(x as u32, y as u32, colour);
    }
}

fn draw_cross(img: &mut RgbImage, [u, v]: [f64; 2], arm: i64, colour: Rgb<u8>) {
    let (x, y) = (u.round() as i64, v.round() as i64);
    for d in -arm..=arm {
        put(img, x + d, y, colour);
        put(img, x, y + d, colour);
    }
}

fn draw_circle(img: &mut RgbImage, [u, v]: [f64; 2], radius: f64, colour: Rgb<u8>) {
    if !(u.is_finite() && v.is_finite()) {
        return;
    }
    for k in 0..32 {
        let a = f64::from(k) * std::f64::consts::TAU / 32.0;
        put(
            img,
            (u + radius * a.cos()).round() as i64,
            (v + radius * a.sin()).round() as i64,
            colour,
        );
    }
}

fn json_report(result: &IntrinsicsResult, without: &[&str], output: &Path) -> serde_json::Value {
    let c = &result.camera;
    let s = &result.std_dev;
    json!({
        "fx": c.fx, "fy": c.fy, "cx": c.cx, "cy": c.cy,
        "distortion": c.distortion,
        "width": c.width, "height": c.height,
        "mean_px": result.mean_px, "rms_px": result.rms_px, "max_px": result.max_px,
        "sigma_px": result.sigma_px,
        "std_dev": s.by_name(),
        "views": result.views.iter().map(|v| json!({
            "name": v.name, "used": v.used, "rms_px": v.rms_px, "max_px": v.max_px,
        })).collect::<Vec<_>>(),
        "views_used": result.used_views().count(),
        "views_rejected": result.views.iter().filter(|v| !v.used).map(|v| v.name.as_str()).collect::<Vec<_>>(),
        "images_without_board": without,
        "zhang": { "fx": result.zhang.fx, "fy": result.zhang.fy, "cx": result.zhang.cx, "cy": result.zhang.cy },
        "output": output,
    })
}

fn print_summary(result: &IntrinsicsResult, without: &[&str], output: &Path) {
    let c = &result.camera;
    let s = &result.std_dev;
    println!(
        "camera intrinsics (zhang+lm, plumb_bob), {}x{}, ± one standard deviation:",
        c.width, c.height
    );
    println!(
        "  fx {:10.3} ± {:.3} px    fy {:10.3} ± {:.3} px",
        c.fx, s.fx, c.fy, s.fy
    );
    println!(
        "  cx {:10.3} ± {:.3} px    cy {:10.3} ± {:.3} px",
        c.cx, s.cx, c.cy, s.cy
    );
    for (name, (v, sd)) in calib::intrinsics::DISTORTION_NAMES
        .iter()
        .zip(c.distortion.iter().zip(s.distortion))
    {
        println!("  {name} {v:12.6} ± {sd:.6}");
    }
    println!(
        "reprojection error over {} views: mean {:.3} px, RMS {:.3} px, max {:.3} px",
        result.used_views().count(),
        result.mean_px,
        result.rms_px,
        result.max_px
    );
    for v in &result.views {
        println!(
            "  {:<32} RMS {:.3} px  max {:.3} px{}",
            v.name,
            v.rms_px,
            v.max_px,
            if v.used { "" } else { "  REJECTED (outlier)" }
        );
    }
    if !without.is_empty() {
        println!(
            "no board found in {} images: {}",
            without.len(),
            without.join(", ")
        );
    }
    println!(
        "wrote [camera] and [estimation.camera] to {}",
        output.display()
    );
}
