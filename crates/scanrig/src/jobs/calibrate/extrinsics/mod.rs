//! T_cam←rig (or the paper's eq. 4–5 model) for `scanrig calibrate extrinsics`, from
//! point correspondences given as a pairs CSV or found from a recording's sweeps and the
//! pixels a user clicked ([`calibrate_from_pairs`]), or from a checkerboard held still in
//! several poses and seen by both sensors ([`board::calibrate_from_board`]).

pub mod board;
mod report;

use std::path::{Path, PathBuf};

use image::Rgb;

use super::overlay::{draw_circle, draw_cross};
use super::{
    CalibrateError, CalibrationFile, file_name, input_files, load_intrinsics, start_calibration,
    with_intrinsics,
};
use crate::jobs::progress::Progress;
use scanrig_calib::{self as calib, ClickOutcome, CornerOptions, Correspondence, Loss, PnpOptions};
use scanrig_core::geometry::RigCamera;
use scanrig_core::rig::{CameraModel, InputFile, Section, rfc3339_utc};

pub use board::{BoardJob, BoardReport, calibrate_from_board};
pub use report::{
    PairsReport, PaperReport, PoseEstimate, PoseReport, ProjectionReport, QualityReport,
};

/// Where the correspondences come from.
#[derive(Debug, Clone)]
pub enum PairsSource {
    /// A CSV with header `x,y,z,u,v` (rig-frame metres, raw-image pixels).
    Csv(PathBuf),
    /// The box corners clicked in a camera frame (a CSV `u,v`), found in the sweeps of a
    /// recording's parts; the pairs used are written to `write_pairs` when given.
    ClickedCorners {
        recording: Vec<PathBuf>,
        pixels: PathBuf,
        write_pairs: Option<PathBuf>,
    },
}

/// The model to fit.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ExtrinsicsModel {
    /// 6-DoF T_cam←rig through the camera model (PnP); without intrinsics a full projection
    /// by DLT.
    Pinhole,
    /// The paper's translation-only per-axis eq. 4–5.
    Paper,
}

/// A reprojection overlay: the camera frame the pixels were taken from, and the folder to
/// write `extrinsics_overlay.png` into.
#[derive(Debug, Clone)]
pub struct ExtrinsicsOverlay {
    pub image: PathBuf,
    pub dir: PathBuf,
}

/// What to calibrate from and how.
#[derive(Debug, Clone)]
pub struct PairsJob {
    pub source: PairsSource,
    pub model: ExtrinsicsModel,
    /// Camera intrinsics (a scanrig calibration, an OpenCV or ROS YAML); without them the
    /// pinhole model estimates a full projection.
    pub intrinsics: Option<PathBuf>,
    /// With clicked corners: the calibration the sweeps are rebuilt with and the sight lines
    /// cast through (default: the file updated when it exists, else the nominal rig).
    pub calibration: Option<PathBuf>,
    /// RANSAC inlier threshold, px (default: [`PnpOptions`]'s for a CSV, a tighter one for
    /// extracted corners).
    pub inlier_px: Option<f64>,
    /// Huber scale of the refinement, px (0: plain least squares).
    pub huber_px: f64,
    /// The camera image the pixels were taken from, for its size (the DLT model's
    /// `[camera]`) when there are no intrinsics.
    pub image: Option<PathBuf>,
    pub overlay: Option<ExtrinsicsOverlay>,
    /// With clicked corners: the laser and tilt sources the sweeps are rebuilt from.
    pub sweep: scanrig_sweep::SweepOptions,
    /// With clicked corners: the image topic whose CameraInfo stands in for a start
    /// calibration without `[camera]` (`None`: scanrig's).
    pub camera_topic: Option<String>,
}

/// Fits `job`'s model to its correspondences and sets the sections it estimates in `file`
/// (`[camera_from_rig]`, `[paper_model]`, and `[camera]` for the DLT model's K); the file is
/// not saved.
pub fn calibrate_from_pairs(
    job: &PairsJob,
    file: &mut CalibrationFile,
    progress: &dyn Progress,
) -> Result<PairsReport, CalibrateError> {
    let (pairs, mut inputs) = match &job.source {
        PairsSource::Csv(path) => {
            let pairs = calib::read_pairs(path)?;
            (pairs, input_files(&[path])?)
        }
        PairsSource::ClickedCorners {
            recording,
            pixels,
            write_pairs,
        } => clicked_pairs(
            job,
            recording,
            pixels,
            write_pairs.as_deref(),
            file,
            progress,
        )?,
    };
    let intrinsics = match &job.intrinsics {
        Some(path) => {
            inputs.extend(input_files(&[path])?);
            Some(load_intrinsics(path)?)
        }
        None => None,
    };
    let fitting = Fitting {
        inputs,
        date: rfc3339_utc(std::time::SystemTime::now()),
        loss: if job.huber_px > 0.0 {
            Loss::Huber {
                scale: job.huber_px,
            }
        } else {
            Loss::Squared
        },
    };
    let (report, drawn) = match (job.model, intrinsics) {
        (ExtrinsicsModel::Paper, _) => fitting.paper(&pairs, file)?,
        (ExtrinsicsModel::Pinhole, Some(camera)) => fitting.pnp(job, &pairs, camera, file)?,
        (ExtrinsicsModel::Pinhole, None) => {
            let size = image_size(job.image.as_deref(), file)?;
            fitting.projection(&pairs, size, file)?
        }
    };
    if let Some(overlay) = &job.overlay {
        write_overlay(overlay, &drawn)?;
    }
    Ok(report)
}

/// Each pair's pixel and where the fitted model puts its point (if in front of it).
type Drawn = Vec<([f64; 2], Option<[f64; 2]>)>;

/// What every model's fit shares: the inputs and date of its estimation tables, the loss.
struct Fitting {
    inputs: Vec<InputFile>,
    date: String,
    loss: Loss,
}

impl Fitting {
    fn paper(
        &self,
        pairs: &[Correspondence],
        file: &mut CalibrationFile,
    ) -> Result<(PairsReport, Drawn), CalibrateError> {
        let fit = calib::fit_paper_model(pairs)?;
        let report = PaperReport::new(&fit);
        let estimation = report::estimation(
            "paper-eq4-5",
            &self.date,
            &self.inputs,
            &fit.quality,
            report.std_dev.clone(),
            "",
        );
        file.calibration.paper_model = Some(fit.model);
        file.calibration
            .estimation
            .insert(Section::PaperModel, estimation);
        let drawn = pairs
            .iter()
            .map(|p| {
                (
                    p.pixel,
                    fit.model.project(calib::rig_to_paper_mm(p.point_m)),
                )
            })
            .collect();
        Ok((PairsReport::Paper(report), drawn))
    }

    fn pnp(
        &self,
        job: &PairsJob,
        pairs: &[Correspondence],
        camera: CameraModel,
        file: &mut CalibrationFile,
    ) -> Result<(PairsReport, Drawn), CalibrateError> {
        let default_inlier_px = match job.source {
            PairsSource::Csv(_) => PnpOptions::default().inlier_px,
            PairsSource::ClickedCorners { .. } => calib::EXTRACTED_CORNER_INLIER_PX,
        };
        let options = PnpOptions {
            inlier_px: job.inlier_px.unwrap_or(default_inlier_px),
            loss: self.loss,
            ..PnpOptions::default()
        };
        let fit = calib::solve_pnp(pairs, &camera, &options)?;
        let intrinsics_name = job.intrinsics.as_deref().map(file_name).unwrap_or_default();
        let mut notes = format!("intrinsics from {intrinsics_name}");
        if !fit.outliers().is_empty() {
            notes += &format!(
                "; rejected pairs (RANSAC or leave-one-out) {:?}",
                fit.outliers()
            );
        }
        let report = PoseReport::new(&fit);
        let estimation = report::estimation(
            "pnp-ransac+lm",
            &self.date,
            &self.inputs,
            &fit.quality,
            report.std_dev.clone(),
            &notes,
        );
        file.calibration.camera_from_rig = fit.camera_from_rig;
        file.calibration
            .estimation
            .insert(Section::CameraFromRig, estimation);
        let rig_camera = RigCamera {
            model: camera,
            camera_from_rig: fit.camera_from_rig,
        };
        Ok((PairsReport::Pose(report), project_all(pairs, &rig_camera)))
    }

    fn projection(
        &self,
        pairs: &[Correspondence],
        size: [u32; 2],
        file: &mut CalibrationFile,
    ) -> Result<(PairsReport, Drawn), CalibrateError> {
        let fit = calib::fit_projection(pairs, size, self.loss)?;
        let notes = "no intrinsics given: full projection by DLT + LM without distortion; \
                     [camera] holds its K (skew dropped, distortion zero)";
        let (std_camera, std_pose) = report::projection_std_dev(&fit);
        let estimation = |std_dev| {
            report::estimation(
                "dlt+lm",
                &self.date,
                &self.inputs,
                &fit.quality,
                std_dev,
                notes,
            )
        };
        let calibration = &mut file.calibration;
        calibration.camera = Some(CameraModel {
            time_offset_s: calibration.camera.map_or(0.0, |c| c.time_offset_s),
            ..fit.camera
        });
        calibration.camera_from_rig = fit.camera_from_rig;
        calibration
            .estimation
            .insert(Section::CameraFromRig, estimation(std_pose));
        calibration
            .estimation
            .insert(Section::Camera, estimation(std_camera));
        let rig_camera = RigCamera {
            model: fit.camera,
            camera_from_rig: fit.camera_from_rig,
        };
        let drawn = project_all(pairs, &rig_camera);
        Ok((PairsReport::Projection(ProjectionReport::new(&fit)), drawn))
    }
}

fn project_all(pairs: &[Correspondence], camera: &RigCamera) -> Drawn {
    pairs
        .iter()
        .map(|p| (p.pixel, camera.project(p.point_m)))
        .collect()
}

/// The image size for the DLT model's camera: `image`'s, else the updated file's camera's.
fn image_size(image: Option<&Path>, file: &CalibrationFile) -> Result<[u32; 2], CalibrateError> {
    let Some(camera) = &file.calibration.camera else {
        return Err(CalibrateError::NoImageSize {
            calibration: file.path.clone(),
        });
    };
    if let Some(path) = image {
        let (w, h) = image::image_dimensions(path).map_err(|source| CalibrateError::Image {
            path: path.to_path_buf(),
            source,
        })?;
        return Ok([w, h]);
    }
    Ok([camera.width, camera.height])
}

/// The clicked-corners flow: each clicked pixel's sight line cast through the start
/// calibration, the corner found in the sweeps around it; skipped clicks are reported
/// through `progress`.
fn clicked_pairs(
    job: &PairsJob,
    recording: &[PathBuf],
    pixels_path: &Path,
    write_pairs: Option<&Path>,
    file: &CalibrationFile,
    progress: &dyn Progress,
) -> Result<(Vec<Correspondence>, Vec<InputFile>), CalibrateError> {
    let pixels = calib::pairs::read_pixels(pixels_path)?;
    let mut inputs = input_files(&[pixels_path])?;
    inputs.extend(input_files(recording)?);
    let (calibration, _) = with_intrinsics(
        start_calibration(job.calibration.as_deref(), file)?,
        None,
        &mut inputs,
        recording,
        job.camera_topic.as_deref(),
        progress,
    )?;
    let reader = scanrig_log::LogReader::open(recording)?;
    let reconstruction = scanrig_sweep::reconstruct(&reader, &calibration, &job.sweep)?;
    let clouds: Vec<&scanrig_sweep::OrganizedSweep> =
        reconstruction.sweeps.iter().map(|s| &s.cloud).collect();
    let returns = calib::SweepReturns::of(&clouds);
    if returns.is_empty() {
        return Err(CalibrateError::NoLaserPoints);
    }
    let camera = RigCamera::from_calibration(&calibration);
    let pnp = PnpOptions {
        inlier_px: job.inlier_px.unwrap_or(calib::EXTRACTED_CORNER_INLIER_PX),
        ..PnpOptions::default()
    };
    let found =
        calib::find_clicked_corners(&returns, &pixels, &camera, &CornerOptions::default(), &pnp);
    for (i, (outcome, pixel)) in found.outcomes.iter().zip(&pixels).enumerate() {
        match outcome {
            ClickOutcome::Found(_) => {}
            ClickOutcome::OutsideLens => progress.status(&format!(
                "corner {i} at {pixel:?}: outside the lens model, skipped"
            )),
            ClickOutcome::Duplicate { of } => progress.status(&format!(
                "corner {i} at {pixel:?}: the same 3D corner as an earlier click ({of}), skipped"
            )),
            ClickOutcome::Missed(e) => {
                progress.status(&format!("corner {i} at {pixel:?}: {e}; skipped"))
            }
        }
    }
    let pairs = found.pairs(&pixels);
    progress.status(&format!(
        "{} of {} clicked corners found in {} sweeps{}",
        pairs.len(),
        pixels.len(),
        clouds.len(),
        if found.reseeded {
            " (sight lines re-drawn through the pose of a first round)"
        } else {
            ""
        }
    ));
    if let Some(path) = write_pairs {
        calib::write_pairs(path, &pairs).map_err(|source| CalibrateError::File {
            what: "writing the pairs".into(),
            source,
        })?;
    }
    Ok((pairs, inputs))
}

/// Draws each observed pixel (green circle) and its reprojection (red cross) on the image.
fn write_overlay(overlay: &ExtrinsicsOverlay, drawn: &Drawn) -> Result<(), CalibrateError> {
    let image_error = |path: &Path| {
        let path = path.to_path_buf();
        move |source| CalibrateError::Image { path, source }
    };
    let mut img = image::open(&overlay.image)
        .map_err(image_error(&overlay.image))?
        .to_rgb8();
    for (observed, predicted) in drawn {
        draw_circle(&mut img, observed.map(f64::round), 5.0, Rgb([0, 255, 0]));
        if let Some(p) = predicted {
            draw_cross(&mut img, *p, 4, Rgb([255, 0, 0]));
        }
    }
    let dir = &overlay.dir;
    std::fs::create_dir_all(dir).map_err(|source| CalibrateError::Io {
        path: dir.clone(),
        source,
    })?;
    let out = dir.join("extrinsics_overlay.png");
    img.save(&out).map_err(image_error(&out))
}
