//! The scanner's mechanics from recordings of a still scene with large planes (`scanrig
//! calibrate scanner`, and the demo): each recording read once ([`RawRecording::read`]),
//! the fit [`scanrig_calib::scanner`]'s, written into `[scanner]` and `[estimation.scanner]`.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::Serialize;

use super::{CalibrateError, CalibrationFile, input_files, start_calibration};
use crate::jobs::progress::Progress;
use scanrig_calib::scanner::{
    FittedPlane, MechanicsParameter, ObservabilityWarning, ScannerOptions, calibrate_scanner,
};
use scanrig_core::rig::{ScannerMechanics, Section};
use scanrig_log::LogReader;
use scanrig_sweep::{RawRecording, TiltSource};

/// What to calibrate from.
#[derive(Debug, Clone)]
pub struct ScannerJob {
    /// Each a separate recording of a still scene.
    pub recordings: Vec<PathBuf>,
    /// The calibration whose `[scanner]` the fit starts from (default: the file updated).
    pub start: Option<PathBuf>,
    pub options: ScannerOptions,
}

/// What `calibrate scanner` found: its `--json` object.
#[derive(Debug, Clone, Serialize)]
pub struct ScannerReport {
    pub dx_m: f64,
    pub dz_m: f64,
    pub servo_zero_rad: f64,
    pub servo_gain_rad_per_us: f64,
    pub servo_lag_s: f64,
    pub servo_deadband_us: f64,
    /// Point-to-plane residuals, m.
    pub rms_m: f64,
    pub mean_m: f64,
    pub max_m: f64,
    /// The same among the points the robust loss kept at half weight or more, m.
    pub inlier_rms_m: f64,
    /// One standard deviation of every parameter by name; `None` for those not estimated.
    pub std_dev: BTreeMap<&'static str, Option<f64>>,
    pub estimated: Vec<MechanicsParameter>,
    pub warnings: Vec<ObservabilityWarning>,
    pub planes: Vec<FittedPlane>,
    /// The nodding speed of each recording, °/s.
    pub speeds_deg_per_s: Vec<f64>,
    pub sweeps: usize,
    pub beams: usize,
    /// The calibration file written.
    pub output: String,
    /// The mechanics estimated (the fields above, together).
    #[serde(skip)]
    pub mechanics: ScannerMechanics,
    /// The mechanics the fit started from.
    #[serde(skip)]
    pub start: ScannerMechanics,
}

/// Fits the mechanics to `job`'s recordings and sets `[scanner]` and
/// `[estimation.scanner]` in `file`; the file is not saved.
pub fn calibrate_mechanics(
    job: &ScannerJob,
    file: &mut CalibrationFile,
    progress: &dyn Progress,
) -> Result<ScannerReport, CalibrateError> {
    let (start, options) = for_tilt_source(
        start_calibration(job.start.as_deref(), file)?.0.scanner,
        &job.options,
    )?;
    let job = &ScannerJob {
        options,
        ..job.clone()
    };
    let recordings = job
        .recordings
        .iter()
        .map(|path| read(path, &start, &job.options))
        .collect::<Result<Vec<_>, _>>()?;
    progress.status(&format!(
        "read {} sweeps from {} recordings",
        recordings.iter().map(|r| r.sweeps.len()).sum::<usize>(),
        recordings.len()
    ));
    let fit = calibrate_scanner(&recordings, &start, &job.options)?;
    let estimation = fit.estimation(input_files(&job.recordings)?);
    file.calibration.scanner = fit.mechanics;
    file.calibration
        .estimation
        .insert(Section::Scanner, estimation);
    let m = &fit.mechanics;
    Ok(ScannerReport {
        dx_m: m.dx_m,
        dz_m: m.dz_m,
        servo_zero_rad: m.servo_zero_rad,
        servo_gain_rad_per_us: m.servo_gain_rad_per_us,
        servo_lag_s: m.servo_lag_s,
        servo_deadband_us: m.servo_deadband_us,
        rms_m: fit.residuals.rms,
        mean_m: fit.residuals.mean,
        max_m: fit.residuals.max,
        inlier_rms_m: fit.inlier_rms_m,
        std_dev: MechanicsParameter::ALL
            .iter()
            .map(|p| (p.name(), fit.std_dev.get(p.name()).copied()))
            .collect(),
        estimated: fit.estimated,
        warnings: fit.warnings,
        planes: fit.planes,
        speeds_deg_per_s: fit.speeds_deg_per_s,
        sweeps: fit.sweeps,
        beams: fit.beams,
        output: file.path.display().to_string(),
        mechanics: fit.mechanics,
        start,
    })
}

/// The start mechanics and options for the recordings' tilt source. A joint's angle is the
/// tilt before zero and lag: the gain does not apply and a measured angle has no deadband, so
/// the fit leaves both out ([`ScannerOptions::tilt_is_measured`]; the deadband at 0) and
/// estimates the lever arm, zero and lag. A `/tf` record has no tilt to fit.
fn for_tilt_source(
    start: ScannerMechanics,
    options: &ScannerOptions,
) -> Result<(ScannerMechanics, ScannerOptions), CalibrateError> {
    match &options.sweep.tilt {
        TiltSource::Servo => Ok((start, options.clone())),
        TiltSource::Joint { .. } => {
            let start = ScannerMechanics {
                servo_deadband_us: 0.0,
                ..start
            };
            Ok((start, options.clone()))
        }
        tilt @ TiltSource::Tf { .. } => Err(CalibrateError::PoseTilt { tilt: tilt.clone() }),
    }
}

/// One recording's raw beams and servo pulses, through the start mechanics.
fn read(
    path: &Path,
    start: &ScannerMechanics,
    options: &ScannerOptions,
) -> Result<RawRecording, CalibrateError> {
    let reader = LogReader::open(&[path])?;
    Ok(RawRecording::read(&reader, start, &options.sweep)?)
}
