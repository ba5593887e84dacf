//! The calibration jobs behind `scanrig calibrate` and the demo: [`intrinsics`] (the camera
//! from checkerboard views), [`extrinsics`] (T_cam←rig from correspondences or a target) and
//! [`scanner`] (the scanner's mechanics from planes). Each takes typed options and the
//! [`Calibration`] to update, sets the sections it estimates with their
//! `[estimation.*]` tables, and returns a report that serialises to the command's `--json`
//! object. [`CalibrationFile`] loads and saves the file around them.
//!
//! The pieces every job shares live here: where a job starts from ([`start_calibration`]),
//! the board's check ([`board`]), reading intrinsics ([`load_intrinsics`]) and hashing the
//! inputs ([`input_files`]).

pub mod extrinsics;
pub mod intrinsics;
mod overlay;
pub mod scanner;

use std::path::{Path, PathBuf};

use crate::jobs::Progress;
use crate::jobs::intrinsics::IntrinsicsSource;
use scanrig_calib::{Board, BoardSize};
use scanrig_core::rig::{Calibration, CameraModel, InputFile, PartialCalibration};

/// Why a calibration job failed. Every variant names the file, the setting or the step at
/// fault.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum CalibrateError {
    #[error("{}: {source}", path.display())]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    /// A calibration, intrinsics or input file could not be read, hashed or written; `what`
    /// says which role it plays.
    #[error("{what}: {source}")]
    File {
        what: String,
        source: scanrig_core::rig::Error,
    },
    #[error("{}: {source}", path.display())]
    Image {
        path: PathBuf,
        source: image::ImageError,
    },
    #[error("the board's square must be a positive length in metres, got {square_m}")]
    BadSquare { square_m: f64 },
    #[error("{} holds no PNG or JPEG images", dir.display())]
    NoImages { dir: PathBuf },
    #[error(
        "no {board} checkerboard (inner corners) found in any of the {images} images of {source_name}{reasons}"
    )]
    NoBoardFound {
        board: BoardSize,
        images: usize,
        source_name: String,
        /// Each image's reason, one `\n  NAME: REASON` line per image (empty when unknown).
        reasons: String,
    },
    #[error("calibrating from {views} views of {source_name}: {source}")]
    Intrinsics {
        views: usize,
        source_name: String,
        source: scanrig_calib::CalibError,
    },
    /// The images cannot be calibrated from together (of different sizes).
    #[error(transparent)]
    Images(scanrig_calib::CalibError),
    #[error(
        "{}: no [camera] to take the image size from: give --image (the frame the pixels \
         were picked in) or --intrinsics",
        calibration.display()
    )]
    NoImageSize { calibration: PathBuf },
    #[error("the recording has no laser points in any sweep")]
    NoLaserPoints,
    #[error(
        "--tilt {tilt}: a /tf record gives the laser's pose, not a tilt to fit mechanics to; \
         calibrate scanner takes scanrig's servo record or a JointState joint"
    )]
    PoseTilt { tilt: scanrig_sweep::TiltSource },
    #[error(transparent)]
    Log(#[from] scanrig_log::LogError),
    #[error(transparent)]
    RecordedIntrinsics(#[from] Box<crate::jobs::intrinsics::IntrinsicsError>),
    #[error(transparent)]
    Sweep(#[from] scanrig_sweep::SweepError),
    #[error(transparent)]
    Frames(#[from] super::board_frames::BoardFramesError),
    #[error(transparent)]
    Pairs(#[from] scanrig_calib::PairsError),
    #[error(transparent)]
    Extrinsics(#[from] scanrig_calib::ExtrinsicsError),
    #[error(transparent)]
    Target(#[from] super::target_extrinsics::TargetCalibError),
    #[error(transparent)]
    Scanner(#[from] scanrig_calib::ScannerError),
}

/// An error of a file playing the role `what` (e.g. "the start calibration"); the error
/// names the file itself.
fn file_error(what: &str) -> impl FnOnce(scanrig_core::rig::Error) -> CalibrateError {
    let what = what.to_string();
    move |source| CalibrateError::File { what, source }
}

/// The calibration file a job updates: loaded when it exists (else the nominal rig), saved
/// atomically with the job's sections set and every other section kept. A file without
/// `[camera]` (its intrinsics left to the recordings' CameraInfo) stays without one unless
/// a job estimates something of the camera.
#[derive(Debug, Clone)]
pub struct CalibrationFile {
    pub path: PathBuf,
    pub calibration: PartialCalibration,
}

impl CalibrationFile {
    /// `calibration`, to be saved at `path`.
    pub fn new(path: PathBuf, calibration: Calibration) -> Self {
        CalibrationFile {
            path,
            calibration: calibration.into(),
        }
    }

    /// Loads `path`, or starts from the nominal rig where there is no file yet.
    pub fn open(path: &Path) -> Result<Self, CalibrateError> {
        let calibration = if path.exists() {
            PartialCalibration::load(path).map_err(file_error("the calibration file to update"))?
        } else {
            Calibration::nominal().into()
        };
        Ok(CalibrationFile {
            path: path.to_path_buf(),
            calibration,
        })
    }

    /// The calibration as it stands, refused while it has no `[camera]`.
    pub fn complete(&self) -> Result<Calibration, CalibrateError> {
        let in_file = |e: scanrig_core::rig::Error| e.in_file(&self.path);
        self.calibration
            .clone()
            .complete()
            .map_err(|e| file_error("the calibration")(in_file(e)))
    }

    /// Writes the calibration back (atomically).
    pub fn save(&self) -> Result<(), CalibrateError> {
        self.calibration
            .save(&self.path)
            .map_err(file_error("writing the calibration"))
    }
}

/// The calibration a job starts from: the file at `explicit` when given, else the one it
/// updates (as read, or the nominal rig where there was no file); with its path, for
/// messages (`None`: the nominal rig).
pub fn start_calibration(
    explicit: Option<&Path>,
    file: &CalibrationFile,
) -> Result<(PartialCalibration, PathBuf), CalibrateError> {
    match explicit {
        Some(path) => Ok((
            PartialCalibration::load(path).map_err(file_error("the start calibration"))?,
            path.to_path_buf(),
        )),
        None => Ok((file.calibration.clone(), file.path.clone())),
    }
}

/// `start` with intrinsics: those of `intrinsics` when given (hashed into `inputs`), else its
/// own `[camera]`, else the CameraInfo beside `image_topic` in `recording`
/// ([`crate::jobs::intrinsics`], said through `progress`); with a note of where they came
/// from.
pub fn with_intrinsics(
    (start, start_path): (PartialCalibration, PathBuf),
    intrinsics: Option<&Path>,
    inputs: &mut Vec<InputFile>,
    recording: &[PathBuf],
    image_topic: Option<&str>,
    progress: &dyn Progress,
) -> Result<(Calibration, String), CalibrateError> {
    if let Some(path) = intrinsics {
        inputs.extend(input_files(&[path])?);
        return Ok((start.with_camera(load_intrinsics(path)?), file_name(path)));
    }
    let (calibration, source) =
        crate::jobs::intrinsics::resolve(start, &start_path, recording, image_topic)
            .map_err(Box::new)?;
    let note = match source {
        IntrinsicsSource::CalibrationFile => "the start calibration".to_string(),
        IntrinsicsSource::CameraInfo { .. } => {
            progress.status(&format!(
                "{}: no [camera]: camera intrinsics from {source}",
                start_path.display()
            ));
            source.to_string()
        }
    };
    Ok((calibration, note))
}

/// The board of `size` inner corners and squares of `square_m`, refused unless the square is
/// a positive length.
pub fn board(size: BoardSize, square_m: f64) -> Result<Board, CalibrateError> {
    if !(square_m.is_finite() && square_m > 0.0) {
        return Err(CalibrateError::BadSquare { square_m });
    }
    Ok(Board { size, square_m })
}

/// Camera intrinsics from a scanrig calibration (TOML), an OpenCV YAML or a ROS camera_info
/// YAML, told apart by the extension and, for YAML, the OpenCV header.
pub fn load_intrinsics(path: &Path) -> Result<CameraModel, CalibrateError> {
    let what = "the intrinsics";
    let ext = path
        .extension()
        .map(|e| e.to_string_lossy().to_ascii_lowercase());
    match ext.as_deref() {
        Some("yaml" | "yml") => {
            let text = std::fs::read_to_string(path).map_err(|source| CalibrateError::Io {
                path: path.to_path_buf(),
                source,
            })?;
            if text.starts_with("%YAML") || text.contains("opencv-matrix") {
                CameraModel::load_opencv_yaml(path).map_err(file_error(what))
            } else {
                CameraModel::load_ros_yaml(path).map_err(file_error(what))
            }
        }
        _ => Ok(Calibration::load(path).map_err(file_error(what))?.camera),
    }
}

/// Each of `paths` named and hashed for an `[estimation.*]` table's `inputs`.
pub fn input_files<P: AsRef<Path>>(paths: &[P]) -> Result<Vec<InputFile>, CalibrateError> {
    let mut inputs = Vec::with_capacity(paths.len());
    for given in paths {
        let given = given.as_ref();
        if !scanrig_log::source::is_url(given) {
            inputs.push(InputFile::from_path(given).map_err(file_error("hashing"))?);
            continue;
        }
        // A prefix ending in `/` is the parts under it, each named and hashed.
        for url in scanrig_log::recording_files(given)? {
            let (sha256, _) = scanrig_log::source::sha256(&url)?;
            inputs.push(InputFile {
                file: file_name(&url),
                sha256,
            });
        }
    }
    Ok(inputs)
}

/// The file name of `path` (the whole path when it has none), for notes and messages.
fn file_name(path: &Path) -> String {
    path.file_name().map_or_else(
        || path.display().to_string(),
        |n| n.to_string_lossy().into_owned(),
    )
}
