//! T_cam←rig from a checkerboard held still in several poses and seen by both sensors
//! (`calibrate extrinsics --mcap --board`, and the demo): the fit is
//! [`crate::jobs::target_extrinsics`]'s; this job writes what it found into the calibration
//! (`[camera_from_rig]`, the camera–laser time offset where the board moved, the refined
//! intrinsics when asked) and reports it.

use std::collections::BTreeMap;
use std::path::PathBuf;

use serde::Serialize;

use super::PoseEstimate;
use crate::jobs::board_frames::BoardFrames;
use crate::jobs::calibrate::{
    CalibrateError, CalibrationFile, input_files, start_calibration, with_intrinsics,
};
use crate::jobs::progress::Progress;
use crate::jobs::target_extrinsics::{PoseUse, TargetOptions, TargetReport, calibrate_target_with};
use scanrig_calib::residual_stats;
use scanrig_calib::target::Sides;
use scanrig_core::rig::{Calibration, InputFile, Section};
use scanrig_log::LogReader;

/// What to calibrate from.
#[derive(Debug, Clone)]
pub struct BoardJob {
    /// The parts of one recording.
    pub recording: Vec<PathBuf>,
    /// The board, how the poses are found and which parts of the fit run.
    pub options: TargetOptions,
    /// Intrinsics to use instead of the start calibration's (a scanrig calibration, an
    /// OpenCV or ROS YAML); without them and without the start calibration's `[camera]`,
    /// the recording's CameraInfo beside the image topic.
    pub intrinsics: Option<PathBuf>,
    /// The calibration the sweeps are rebuilt with and the fit starts from (default: the
    /// file updated when it exists, else the nominal rig).
    pub calibration: Option<PathBuf>,
}

/// What `calibrate extrinsics --mcap --board` found: its `--json` object.
#[derive(Debug, Clone, Serialize)]
pub struct BoardReport {
    pub model: &'static str,
    /// `target-planes[+sides][+intrinsics]+lm`.
    pub method: String,
    #[serde(flatten)]
    pub pose: PoseEstimate,
    /// The pose's standard deviations by the file's names, and the time offset's
    /// (`time_offset_s`) where the moving board showed it.
    pub std_dev: BTreeMap<String, f64>,
    /// Point-to-plane residuals of the board points, m.
    pub rms_m: f64,
    pub mean_m: f64,
    pub max_m: f64,
    pub poses: Vec<PoseUse>,
    pub points_per_pose: Vec<usize>,
    /// Where the scan lines cross the board's sides, when those took part.
    pub board_sides: Option<BoardSidesReport>,
    /// The intrinsics refined jointly, when asked.
    pub intrinsics: Option<RefinedIntrinsicsReport>,
    pub frames_looked: usize,
    pub frames_with_board: usize,
    pub time_offset: TimeOffsetReport,
    /// Where the intrinsics the board poses were solved with came from: a file, the start
    /// calibration, or the recording's CameraInfo.
    pub intrinsics_from: String,
    /// Board points fitted.
    #[serde(skip)]
    pub board_points: usize,
    /// One line on how the sides were used.
    #[serde(skip)]
    pub sides_note: String,
}

/// The board's sides in the fit.
#[derive(Debug, Clone, Serialize)]
pub struct BoardSidesReport {
    /// How far beyond the printed squares the laser finds the sides, m.
    pub offset_m: f64,
    pub offset_std_dev_m: f64,
    pub crossings_per_pose: Vec<usize>,
    /// Distance of the crossings outside their side, m.
    pub rms_m: f64,
    #[serde(skip)]
    pub crossings: usize,
}

/// The intrinsics refined with the extrinsics.
#[derive(Debug, Clone, Serialize)]
pub struct RefinedIntrinsicsReport {
    pub fx: f64,
    pub fy: f64,
    pub cx: f64,
    pub cy: f64,
    pub distortion: [f64; 5],
    /// One standard deviation per parameter, by name.
    pub std_dev: BTreeMap<String, f64>,
    /// The board corners' reprojection errors, px.
    pub mean_px: f64,
    pub rms_px: f64,
    pub max_px: f64,
}

/// The camera–laser time offset: estimated from the board carried about, or kept.
#[derive(Debug, Clone, Serialize)]
pub struct TimeOffsetReport {
    pub estimated: bool,
    /// `[camera] time_offset_s` as written.
    pub time_offset_s: f64,
    /// The change on the start calibration's offset, s.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub correction_s: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub time_offset_std_dev_s: Option<f64>,
    /// Laser returns on the moving board and camera frame intervals the fit used.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub returns: Option<usize>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub frame_intervals: Option<usize>,
    /// One sentence: the estimate, or why there is none and what the file keeps.
    pub note: String,
    /// Why there is no estimate.
    #[serde(skip)]
    pub not_estimated_because: Option<String>,
}

/// Runs the board flow on `job`'s recording and sets `[camera_from_rig]`, the time offset
/// and (when refined) `[camera]` in `file`; the file is not saved.
pub fn calibrate_from_board(
    job: &BoardJob,
    file: &mut CalibrationFile,
    progress: &dyn Progress,
) -> Result<BoardReport, CalibrateError> {
    let mut inputs = input_files(&job.recording)?;
    let camera_topic = job.options.camera_topic.as_deref();
    let (start, intrinsics_from) = with_intrinsics(
        start_calibration(job.calibration.as_deref(), file)?,
        job.intrinsics.as_deref(),
        &mut inputs,
        &job.recording,
        camera_topic,
        progress,
    )?;
    let reader = LogReader::open(&job.recording)?;
    let seen = crate::jobs::board_frames::look_for_board(
        &reader,
        camera_topic,
        job.options.board.size,
        job.options.frame_step_s,
    )?;
    progress.status(&format!(
        "looked at {} frames for the board",
        seen.frames.len()
    ));
    let from_frames = FromFrames {
        reader: &reader,
        seen: &seen,
        start: &start,
        inputs,
        intrinsics_from: &intrinsics_from,
    };
    from_frames.calibrate(&job.options, file)
}

/// The board flow from frames already looked at: the demo searched them for its intrinsics.
pub struct FromFrames<'a> {
    pub reader: &'a LogReader,
    pub seen: &'a BoardFrames,
    /// The calibration the sweeps are rebuilt with, the fit starts from and the time offset
    /// is corrected on.
    pub start: &'a Calibration,
    /// The estimation tables' inputs.
    pub inputs: Vec<InputFile>,
    /// Where the intrinsics came from, for the notes.
    pub intrinsics_from: &'a str,
}

impl FromFrames<'_> {
    /// Fits and sets the result in `file`.
    pub fn calibrate(
        self,
        options: &TargetOptions,
        file: &mut CalibrationFile,
    ) -> Result<BoardReport, CalibrateError> {
        let target = calibrate_target_with(self.reader, self.seen, self.start, options)?;
        let sides_note = sides_note(&target, options.sides);
        let time_offset = time_offset(&target, self.start.camera.time_offset_s);
        let fit = &target.fit;
        let board = &options.board;
        let notes = format!(
            "{} board, {} m squares; {} still poses (sweeps {:?}) of {} sweeps; board points \
             per pose {:?}; {sides_note}; {}; intrinsics from {}",
            board.size,
            board.square_m,
            target.poses.len(),
            target.poses.iter().map(|p| p.sweep).collect::<Vec<_>>(),
            target.sweeps,
            fit.points_per_pose,
            time_offset.note,
            self.intrinsics_from
        );
        let camera_estimation = target.camera_estimation(self.inputs.clone(), notes.clone());
        let estimation = target.estimation(self.inputs, notes);
        let residuals = estimation.residuals.clone();
        let std_dev = estimation.std_dev.clone();
        let calibration = &mut file.calibration;
        calibration.camera_from_rig = fit.camera_from_rig;
        calibration
            .estimation
            .insert(Section::CameraFromRig, estimation);
        if let (Some(refined), Some(e)) = (&fit.camera, camera_estimation) {
            calibration.camera = Some(refined.model);
            calibration.estimation.insert(Section::Camera, e);
        }
        // A file that leaves the intrinsics to the recording gains a [camera] only for an
        // offset it did not have.
        if time_offset.estimated || calibration.camera.is_some() {
            calibration
                .camera
                .get_or_insert(self.start.camera)
                .time_offset_s = time_offset.time_offset_s;
        }
        Ok(BoardReport {
            model: "pinhole",
            method: target.method(),
            pose: PoseEstimate::new(
                &fit.camera_from_rig,
                fit.rotation_std_deg,
                fit.translation_std_m,
            ),
            std_dev,
            rms_m: residuals.rms,
            mean_m: residuals.mean,
            max_m: residuals.max,
            points_per_pose: fit.points_per_pose.clone(),
            board_sides: fit.edges.as_ref().map(|e| BoardSidesReport {
                offset_m: e.offset_m,
                offset_std_dev_m: e.offset_std_m,
                crossings_per_pose: e.per_pose.clone(),
                rms_m: residual_stats(&e.residuals_m, "m").rms,
                crossings: e.residuals_m.len(),
            }),
            intrinsics: fit.camera.as_ref().map(|r| {
                let errors = residual_stats(&r.errors_px, "px");
                RefinedIntrinsicsReport {
                    fx: r.model.fx,
                    fy: r.model.fy,
                    cx: r.model.cx,
                    cy: r.model.cy,
                    distortion: r.model.distortion,
                    std_dev: r.std_dev.by_name(),
                    mean_px: errors.mean,
                    rms_px: errors.rms,
                    max_px: errors.max,
                }
            }),
            frames_looked: target.frames_looked,
            frames_with_board: target.frames_with_board,
            time_offset,
            intrinsics_from: self.intrinsics_from.to_string(),
            board_points: fit.residuals_m.len(),
            sides_note,
            poses: target.poses,
        })
    }
}

/// How the board's sides took part in `target`'s fit.
fn sides_note(target: &TargetReport, sides: Sides) -> String {
    match (&target.fit.edges, sides) {
        (Some(e), _) => format!(
            "board sides {:.1} ± {:.1} mm beyond the printed squares, {} crossings (RMS {:.1} \
             mm)",
            e.offset_m * 1e3,
            e.offset_std_m * 1e3,
            e.residuals_m.len(),
            residual_stats(&e.residuals_m, "m").rms * 1e3
        ),
        (None, Sides::Ignore) => "board sides ignored (--ignore-board-sides)".into(),
        (None, Sides::Use) => "board sides not used: too few scan lines cross them".into(),
    }
}

/// The time offset `target` found on `start_offset_s`, or why there is none.
fn time_offset(target: &TargetReport, start_offset_s: f64) -> TimeOffsetReport {
    let why = match &target.time_offset {
        Some(Ok(t)) => {
            let offset_s = start_offset_s + t.correction_s;
            return TimeOffsetReport {
                estimated: true,
                time_offset_s: offset_s,
                correction_s: Some(t.correction_s),
                time_offset_std_dev_s: Some(t.std_dev_s),
                returns: Some(t.returns),
                frame_intervals: Some(t.intervals),
                note: format!(
                    "camera-laser time offset from the moving board: {:.2} ± {:.2} ms ({:+.2} \
                     ms on {:.2} ms; {} returns in {} frame intervals)",
                    offset_s * 1e3,
                    t.std_dev_s * 1e3,
                    t.correction_s * 1e3,
                    start_offset_s * 1e3,
                    t.returns,
                    t.intervals
                ),
                not_estimated_because: None,
            };
        }
        Some(Err(e)) => e.to_string(),
        // Every pose is a sweep the board stood still through, so where each sensor saw it
        // does not depend on when.
        None => "the board never moved in the frames looked at (still poses cannot show it; \
                 carry the board through the sweep)"
            .to_string(),
    };
    TimeOffsetReport {
        estimated: false,
        time_offset_s: start_offset_s,
        correction_s: None,
        time_offset_std_dev_s: None,
        returns: None,
        frame_intervals: None,
        note: format!(
            "camera-laser time offset not estimated: {why}; [camera] time_offset_s stays \
             {start_offset_s} s"
        ),
        not_estimated_because: Some(why),
    }
}
