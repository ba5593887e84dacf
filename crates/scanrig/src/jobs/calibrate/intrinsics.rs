//! Camera intrinsics from checkerboard views (`scanrig calibrate intrinsics`, and the demo):
//! the images are a folder of PNG/JPEG files or a recording's camera frames; the board is
//! detected ([`calib::detect_board`]), a recording's frames are chosen one per still pose
//! ([`calib::select_views`]), the camera calibrated ([`calib::calibrate_intrinsics`]) into
//! `[camera]` and `[estimation.camera]`, and optionally each view's reprojection drawn.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

use image::{GrayImage, Rgb, RgbImage};
use serde::Serialize;

use super::overlay::{draw_circle, draw_cross};
use super::{CalibrateError, CalibrationFile, file_name, input_files};
use crate::jobs::board_frames::{self, BoardFrames};
use crate::jobs::progress::Progress;
use scanrig_calib::{
    self as calib, Board, BoardSize, CalibError, FrameDetection, IntrinsicsOptions,
    IntrinsicsResult, Rejection, SelectOptions, View,
};
use scanrig_core::rig::{CameraModel, InputFile, Section};
use scanrig_log::LogReader;

/// Where the checkerboard's images come from.
#[derive(Debug, Clone)]
pub enum ImageSource {
    /// Every PNG/JPEG file of a folder, by name order; all of one size.
    Folder(PathBuf),
    /// A recording's camera frames at least `frame_step_s` apart, then up to `max_views`
    /// of them, one per still pose.
    Recording {
        path: PathBuf,
        /// The image topic (`--camera`); `None`: scanrig's image topics.
        camera_topic: Option<String>,
        max_views: usize,
        frame_step_s: f64,
    },
}

/// What to calibrate from.
#[derive(Debug, Clone)]
pub struct IntrinsicsJob {
    pub source: ImageSource,
    pub board: Board,
    /// Write each view's reprojection overlay into this folder.
    pub overlay: Option<PathBuf>,
}

/// What `calibrate intrinsics` found: its `--json` object.
#[derive(Debug, Clone, Serialize)]
pub struct IntrinsicsReport {
    pub fx: f64,
    pub fy: f64,
    pub cx: f64,
    pub cy: f64,
    /// k1 k2 p1 p2 k3.
    pub distortion: [f64; 5],
    pub width: u32,
    pub height: u32,
    /// Reprojection error over the used views' corners, px.
    pub mean_px: f64,
    pub rms_px: f64,
    pub max_px: f64,
    /// σ̂ of one residual coordinate, px: the scale of the standard deviations.
    pub residual_std_dev_px: f64,
    /// One standard deviation per parameter, by name (fx fy cx cy k1 k2 p1 p2 k3).
    pub std_dev: BTreeMap<String, f64>,
    pub views: Vec<ViewReport>,
    pub views_used: usize,
    pub views_rejected: Vec<String>,
    pub images_without_board: Vec<String>,
    /// Every image looked at, in order: whether the board was found, and why not.
    pub images: Vec<ImageReport>,
    /// The closed-form start (Zhang, no distortion).
    pub zhang: ZhangStart,
    /// The calibration file written.
    pub output: PathBuf,
}

/// One view's reprojection errors.
#[derive(Debug, Clone, Serialize)]
pub struct ViewReport {
    pub name: String,
    /// False when rejected as an outlier.
    pub used: bool,
    pub rms_px: f64,
    pub max_px: f64,
}

/// Whether the board was found in one image, and why not.
#[derive(Debug, Clone, Serialize)]
pub struct ImageReport {
    pub name: String,
    pub found: bool,
    /// Why no board was taken (`reason`: `no_corners`, `no_grid`, `wrong_size`,
    /// `incomplete`, `cut_by_border`, `ambiguous`, `too_blurred`, with its figures), and
    /// the sentence the text summary prints (`message`); absent when found.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rejection: Option<RejectionReport>,
    /// A recording's frame: whether it is one of the views calibrated from (one per still
    /// pose); absent for a folder's images, every one found being a view.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub chosen: Option<bool>,
}

impl ImageReport {
    fn new(name: &str, found: bool, rejection: Option<Rejection>, chosen: Option<bool>) -> Self {
        ImageReport {
            name: name.to_string(),
            found,
            rejection: rejection.map(|rejection| RejectionReport {
                rejection,
                message: rejection.to_string(),
            }),
            chosen,
        }
    }
}

/// A [`Rejection`] with its sentence.
#[derive(Debug, Clone, Serialize)]
pub struct RejectionReport {
    #[serde(flatten)]
    pub rejection: Rejection,
    pub message: String,
}

/// The closed-form start of the intrinsics.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct ZhangStart {
    pub fx: f64,
    pub fy: f64,
    pub cx: f64,
    pub cy: f64,
}

/// One image the board was looked for in; `gray` only where an overlay needs it.
struct Looked {
    name: String,
    image_size: [u32; 2],
    gray: Option<GrayImage>,
    corners: Option<Vec<[f64; 2]>>,
    /// Why there are no corners, where known.
    rejection: Option<Rejection>,
    /// The grids of corners seen, for the overlay of a rejected image.
    grids: Vec<Vec<[f64; 2]>>,
}

impl Looked {
    fn report(&self) -> ImageReport {
        ImageReport::new(&self.name, self.corners.is_some(), self.rejection, None)
    }
}

/// Calibrates the camera from `job`'s images into `file`'s `[camera]` (its time offset
/// kept: checkerboards do not see clocks) and `[estimation.camera]`; the file is not saved.
pub fn calibrate_intrinsics(
    job: &IntrinsicsJob,
    file: &mut CalibrationFile,
    progress: &dyn Progress,
) -> Result<IntrinsicsReport, CalibrateError> {
    match &job.source {
        ImageSource::Folder(dir) => {
            let (looked, inputs) = from_folder(dir, job.board.size)?;
            let source_name = dir.display().to_string();
            let images = looked.iter().map(Looked::report).collect();
            calibrate_looked(
                &looked,
                images,
                inputs,
                &source_name,
                job.board,
                job.overlay.as_deref(),
                file,
            )
        }
        ImageSource::Recording {
            path,
            camera_topic,
            max_views,
            frame_step_s,
        } => {
            let reader = LogReader::open(&[path])?;
            let topic = camera_topic.as_deref();
            let seen = board_frames::look_for_board(&reader, topic, job.board.size, *frame_step_s)?;
            progress.status(&format!(
                "looked at {} frames of {}",
                seen.frames.len(),
                path.display()
            ));
            let overlay = job.overlay.as_deref();
            calibrate_from_frames(&reader, &seen, path, job.board, *max_views, overlay, file)
        }
    }
}

/// [`calibrate_intrinsics`] from the frames of `recording` already looked at (`seen`, the
/// `board` searched for in each), up to `max_views` of them: the demo looks once for the
/// intrinsics and the target.
pub fn calibrate_from_frames(
    reader: &LogReader,
    seen: &BoardFrames,
    recording: &Path,
    board: Board,
    max_views: usize,
    overlay: Option<&Path>,
    file: &mut CalibrationFile,
) -> Result<IntrinsicsReport, CalibrateError> {
    let (looked, images) = from_recording(reader, seen, board.size, max_views, overlay.is_some())?;
    let inputs = input_files(&[recording])?;
    let source_name = recording.display().to_string();
    calibrate_looked(&looked, images, inputs, &source_name, board, overlay, file)
}

/// The calibration from the views `looked` at (of `source_name`, hashed as `inputs`);
/// `images` says what was seen in every image or frame.
fn calibrate_looked(
    looked: &[Looked],
    images: Vec<ImageReport>,
    inputs: Vec<InputFile>,
    source_name: &str,
    board: Board,
    overlay: Option<&Path>,
    file: &mut CalibrationFile,
) -> Result<IntrinsicsReport, CalibrateError> {
    let views: Vec<View> = looked
        .iter()
        .filter_map(|l| {
            l.corners.as_ref().map(|c| View {
                name: l.name.clone(),
                image_size: l.image_size,
                corners_px: c.clone(),
            })
        })
        .collect();
    if views.is_empty() {
        if let Some(dir) = overlay {
            write_rejected_overlays(dir, looked)?;
        }
        return Err(CalibrateError::NoBoardFound {
            board: board.size,
            images: images.len(),
            source_name: source_name.to_string(),
            reasons: images
                .iter()
                .filter_map(|i| {
                    let r = i.rejection.as_ref()?;
                    Some(format!("\n  {}: {}", i.name, r.message))
                })
                .collect(),
        });
    }
    let result = calib::calibrate_intrinsics(&views, board, &IntrinsicsOptions::default())
        .map_err(|source| CalibrateError::Intrinsics {
            views: views.len(),
            source_name: source_name.to_string(),
            source,
        })?;
    let notes = format!(
        "{} board, {} m squares; {} of {} views used, from {source_name}",
        board.size,
        board.square_m,
        result.used_views().count(),
        images.len()
    );
    let calibration = &mut file.calibration;
    calibration.camera = Some(CameraModel {
        time_offset_s: calibration.camera.map_or(0.0, |c| c.time_offset_s),
        ..result.camera
    });
    calibration
        .estimation
        .insert(Section::Camera, result.estimation(inputs, notes));
    if let Some(dir) = overlay {
        write_overlays(dir, looked, &result)?;
        write_rejected_overlays(dir, looked)?;
    }
    let without = images
        .iter()
        .filter(|i| !i.found)
        .map(|i| i.name.clone())
        .collect();
    Ok(report(&result, without, images, &file.path))
}

fn report(
    result: &IntrinsicsResult,
    without: Vec<String>,
    images: Vec<ImageReport>,
    output: &Path,
) -> IntrinsicsReport {
    let c = &result.camera;
    IntrinsicsReport {
        fx: c.fx,
        fy: c.fy,
        cx: c.cx,
        cy: c.cy,
        distortion: c.distortion,
        width: c.width,
        height: c.height,
        mean_px: result.mean_px,
        rms_px: result.rms_px,
        max_px: result.max_px,
        residual_std_dev_px: result.sigma_px,
        std_dev: result.std_dev.by_name(),
        views: result
            .views
            .iter()
            .map(|v| ViewReport {
                name: v.name.clone(),
                used: v.used,
                rms_px: v.rms_px,
                max_px: v.max_px,
            })
            .collect(),
        views_used: result.used_views().count(),
        views_rejected: result
            .views
            .iter()
            .filter(|v| !v.used)
            .map(|v| v.name.clone())
            .collect(),
        images_without_board: without,
        images,
        zhang: ZhangStart {
            fx: result.zhang.fx,
            fy: result.zhang.fy,
            cx: result.zhang.cx,
            cy: result.zhang.cy,
        },
        output: output.to_path_buf(),
    }
}

/// Every PNG/JPEG in `dir` (by name), decoded to grey, the board looked for in each; the
/// inputs hashed. All images must be of one size.
fn from_folder(
    dir: &Path,
    board: BoardSize,
) -> Result<(Vec<Looked>, Vec<InputFile>), CalibrateError> {
    let io = |source| CalibrateError::Io {
        path: dir.to_path_buf(),
        source,
    };
    let mut paths: Vec<PathBuf> = std::fs::read_dir(dir)
        .map_err(io)?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.extension()
                .and_then(|e| e.to_str())
                .is_some_and(|e| matches!(e.to_ascii_lowercase().as_str(), "png" | "jpg" | "jpeg"))
        })
        .collect();
    paths.sort();
    if paths.is_empty() {
        return Err(CalibrateError::NoImages {
            dir: dir.to_path_buf(),
        });
    }
    let mut grays: Vec<(String, GrayImage)> = Vec::with_capacity(paths.len());
    for path in &paths {
        let name = file_name(path);
        let gray = image::open(path)
            .map_err(|source| CalibrateError::Image {
                path: path.clone(),
                source,
            })?
            .to_luma8();
        if let Some((first, first_gray)) = grays.first()
            && first_gray.dimensions() != gray.dimensions()
        {
            return Err(CalibrateError::Images(CalibError::MismatchedImageSizes {
                first: first.clone(),
                first_size: [first_gray.width(), first_gray.height()],
                other: name,
                other_size: [gray.width(), gray.height()],
            }));
        }
        grays.push((name, gray));
    }
    let inputs = input_files(&paths)?;
    Ok((detect_all(grays, board), inputs))
}

/// The board in every image, in parallel.
fn detect_all(grays: Vec<(String, GrayImage)>, board: BoardSize) -> Vec<Looked> {
    use rayon::prelude::*;
    grays
        .into_par_iter()
        .map(|(name, gray)| {
            let detection = calib::detect(&gray, board);
            Looked {
                corners: detection.corners.as_ref().ok().cloned(),
                rejection: detection.corners.err(),
                grids: detection.grids,
                image_size: [gray.width(), gray.height()],
                name,
                gray: Some(gray),
            }
        })
        .collect()
}

/// One frame per still pose of the frames looked at ([`calib::select_views`]), decoded
/// again only for the overlays, and what was seen in every frame looked at.
fn from_recording(
    reader: &LogReader,
    seen: &BoardFrames,
    board: BoardSize,
    max_views: usize,
    with_images: bool,
) -> Result<(Vec<Looked>, Vec<ImageReport>), CalibrateError> {
    let detections: Vec<FrameDetection> = seen.frames.iter().map(|s| s.detection.clone()).collect();
    let chosen = calib::select_views(
        &detections,
        board,
        seen.image_size,
        &SelectOptions {
            max_views: max_views.max(1),
            ..SelectOptions::default()
        },
    );
    let images = seen
        .frames
        .iter()
        .enumerate()
        .map(|(i, frame)| {
            let found = frame.detection.corners_px.is_some();
            ImageReport::new(
                &frame.name,
                found,
                frame.rejection,
                Some(chosen.contains(&i)),
            )
        })
        .collect();
    let mut grays = if with_images {
        let wanted: BTreeSet<u64> = chosen.iter().map(|&i| seen.frames[i].log_time_ns).collect();
        board_frames::gray_frames(reader, seen.topic.as_deref(), &wanted)?
    } else {
        Default::default()
    };
    let looked = chosen
        .iter()
        .map(|&i| {
            let frame = &seen.frames[i];
            Looked {
                name: frame.name.clone(),
                image_size: seen.image_size,
                gray: grays.remove(&frame.log_time_ns),
                corners: frame.detection.corners_px.clone(),
                rejection: None,
                grids: Vec::new(),
            }
        })
        .collect();
    Ok((looked, images))
}

/// `DIR/<view>_overlay.png`: the image with each detected corner as a green cross and its
/// reprojection through the calibrated model as a red circle (rejected views too).
fn write_overlays(
    dir: &Path,
    looked: &[Looked],
    result: &IntrinsicsResult,
) -> Result<(), CalibrateError> {
    std::fs::create_dir_all(dir).map_err(|source| CalibrateError::Io {
        path: dir.to_path_buf(),
        source,
    })?;
    for view in &result.views {
        let Some(l) = looked.iter().find(|l| l.name == view.name) else {
            continue;
        };
        let (Some(corners), Some(gray)) = (&l.corners, &l.gray) else {
            continue;
        };
        let mut rgb: RgbImage = image::DynamicImage::ImageLuma8(gray.clone()).to_rgb8();
        for p in corners {
            draw_cross(&mut rgb, *p, 4, Rgb([0, 220, 0]));
        }
        for p in &view.reprojected_px {
            draw_circle(&mut rgb, *p, 3.0, Rgb([255, 40, 40]));
        }
        let path = dir.join(format!("{}_overlay.png", stem(&view.name)));
        rgb.save(&path)
            .map_err(|source| CalibrateError::Image { path, source })?;
    }
    Ok(())
}

/// `DIR/<image>_rejected.png` for each image whose board was rejected: every grid of
/// corners seen in it, the largest in orange and the rest in blue, so the reason the report
/// gives can be checked on the image.
fn write_rejected_overlays(dir: &Path, looked: &[Looked]) -> Result<(), CalibrateError> {
    std::fs::create_dir_all(dir).map_err(|source| CalibrateError::Io {
        path: dir.to_path_buf(),
        source,
    })?;
    for l in looked.iter().filter(|l| l.rejection.is_some()) {
        let Some(gray) = &l.gray else { continue };
        let mut rgb: RgbImage = image::DynamicImage::ImageLuma8(gray.clone()).to_rgb8();
        for (k, grid) in l.grids.iter().enumerate() {
            let colour = if k == 0 {
                Rgb([255, 140, 0])
            } else {
                Rgb([60, 120, 255])
            };
            for p in grid {
                draw_cross(&mut rgb, *p, 4, colour);
            }
        }
        let path = dir.join(format!("{}_rejected.png", stem(&l.name)));
        rgb.save(&path)
            .map_err(|source| CalibrateError::Image { path, source })?;
    }
    Ok(())
}

/// A view's file name without its extension, for overlay names.
fn stem(name: &str) -> String {
    Path::new(name)
        .file_stem()
        .map_or_else(|| name.to_string(), |s| s.to_string_lossy().into_owned())
}
