//! The demo calibrates its rig from its recordings, as the calibration guide (`docs/calibration.md`) has a
//! user do: the scanner's mechanics from two nodding sessions of a room's corner at two
//! speeds; intrinsics from the checkerboard's still poses (the sharpest frame of each); then
//! T_cam←rig from the same poses seen by both sensors, through the calibrated scanner.

use std::path::PathBuf;

use scanrig::jobs::Quiet;
use scanrig::jobs::board_frames;
use scanrig::jobs::calibrate::extrinsics::BoardReport;
use scanrig::jobs::calibrate::extrinsics::board::FromFrames;
use scanrig::jobs::calibrate::intrinsics::{IntrinsicsReport, calibrate_from_frames};
use scanrig::jobs::calibrate::scanner::{ScannerJob, ScannerReport, calibrate_mechanics};
use scanrig::jobs::calibrate::{CalibrateError, CalibrationFile, input_files};
use scanrig::jobs::target_extrinsics::TargetOptions;
use scanrig_calib::scanner::ScannerOptions;
use scanrig_calib::{Board, BoardSize, SelectOptions};
use scanrig_core::rig::Calibration;
use scanrig_log::LogReader;
use scanrig_sim::scene::{Pose, Scene, ScheduledPose, Shape, TargetSchedule, calibration_schedule};

/// Poses of the default schedule the demo shows, each held long enough for a whole sweep.
const POSES: usize = 8;
/// Seconds each pose is held: a sweep (2 s) fits in any window this long.
const DWELL_S: f64 = 4.5;
/// When the first pose begins, scene seconds.
const START_S: f64 = 1.0;
/// After the still poses the board is carried to and fro, for the camera–laser time offset:
/// glides between these two places (distance ahead, height, lean back °), each taking this
/// long, this many times.
const NEAR_FAR: [(f64, f64, f64); 2] = [(1.15, 0.10, 15.0), (1.65, 0.10, 15.0)];
const GLIDE_S: f64 = 1.5;
const GLIDES: usize = 7;

/// The default scene with a shorter schedule for the demo: `POSES` still poses, then the
/// board carried to and fro between `NEAR_FAR`.
pub fn demo_scene() -> Scene {
    let mut scene = Scene::calibration_area();
    if let Some(schedule) = &mut scene.schedule {
        let defaults = calibration_schedule(&schedule.target, START_S);
        let still = defaults.poses.iter().take(POSES).map(|&p| ScheduledPose {
            dwell_s: DWELL_S,
            ..p
        });
        let glides = (0..GLIDES).map(|k| {
            let (x, z, lean_deg) = NEAR_FAR[k % 2];
            ScheduledPose {
                dwell_s: GLIDE_S,
                pose: Pose {
                    position_m: [x, 0.0, z],
                    rpy_deg: [90.0 - lean_deg, 0.0, -90.0],
                },
                move_s: GLIDE_S,
            }
        });
        *schedule = TargetSchedule {
            start_s: START_S,
            poses: still.chain(glides).collect(),
            ..defaults
        };
    }
    scene
}

/// The checkerboard of `scene`'s schedule.
pub fn scene_board(scene: &Scene) -> Option<Board> {
    let target = &scene.schedule.as_ref()?.target;
    scene.surfaces.iter().find_map(|s| match &s.shape {
        Shape::Checkerboard(board) if &s.name == target => Some(Board {
            size: BoardSize {
                cols: board.inner_corners[0],
                rows: board.inner_corners[1],
            },
            square_m: board.square_m,
        }),
        _ => None,
    })
}

/// What the demo's calibration found: the reports of the jobs `scanrig calibrate` runs.
#[derive(Debug, Clone)]
pub struct DemoCalibration {
    pub calibration: Calibration,
    pub scanner: ScannerReport,
    pub intrinsics: IntrinsicsReport,
    pub extrinsics: BoardReport,
}

/// Why the demo could not calibrate.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum DemoCalibrationError {
    #[error("the demo scene has no scheduled checkerboard")]
    NoBoard,
    #[error("scanner mechanics: {0}")]
    Scanner(Box<CalibrateError>),
    #[error("intrinsics: {0}")]
    Intrinsics(Box<CalibrateError>),
    #[error("extrinsics: {0}")]
    Extrinsics(Box<CalibrateError>),
}

/// A job's error as the step `step` of the demo's calibration, for `map_err`.
fn in_step(
    step: fn(Box<CalibrateError>) -> DemoCalibrationError,
) -> impl Fn(CalibrateError) -> DemoCalibrationError {
    move |e| step(Box::new(e))
}

/// The recordings the demo calibrates from.
#[derive(Debug, Clone)]
pub struct Recordings {
    /// The session with the checkerboard's still poses, then the board carried about.
    pub target: PathBuf,
    /// The nodding sessions at two speeds of a room's corner.
    pub scanner: Vec<PathBuf>,
}

/// Calibrates, from the nominal rig, the scanner (from the nodding sessions, the floor level
/// and the walls plumb), the camera and T_cam←rig (from the target's of `scene`, through the
/// calibrated scanner) into `file`, as `scanrig calibrate scanner|intrinsics|extrinsics`
/// would; the file is not saved.
pub fn calibrate(
    recordings: &Recordings,
    scene: &Scene,
    file: &mut CalibrationFile,
) -> Result<DemoCalibration, DemoCalibrationError> {
    let board = scene_board(scene).ok_or(DemoCalibrationError::NoBoard)?;
    let scanner = ScannerJob {
        recordings: recordings.scanner.clone(),
        start: None,
        options: ScannerOptions {
            floor_level: true,
            walls_plumb: true,
            ..ScannerOptions::default()
        },
    };
    let scanner = calibrate_mechanics(&scanner, file, &Quiet)
        .map_err(in_step(DemoCalibrationError::Scanner))?;
    // The board is looked for once, for the intrinsics and the extrinsics.
    let options = TargetOptions::new(board);
    let target = &recordings.target;
    let looked = || -> Result<_, CalibrateError> {
        let reader = LogReader::open(&[target])?;
        let seen = board_frames::look_for_board(&reader, None, board.size, options.frame_step_s)?;
        Ok((reader, seen))
    };
    let (reader, seen) = looked().map_err(in_step(DemoCalibrationError::Intrinsics))?;
    let max_views = SelectOptions::default().max_views;
    let intrinsics = calibrate_from_frames(&reader, &seen, target, board, max_views, None, file)
        .map_err(in_step(DemoCalibrationError::Intrinsics))?;
    let extrinsics = file
        .complete()
        .and_then(|start| Ok((start, input_files(&[target])?)))
        .and_then(|(start, inputs)| {
            FromFrames {
                reader: &reader,
                seen: &seen,
                start: &start,
                inputs,
                intrinsics_from: "the same recording's still poses",
            }
            .calibrate(&options, file)
        })
        .map_err(in_step(DemoCalibrationError::Extrinsics))?;
    Ok(DemoCalibration {
        calibration: file
            .complete()
            .map_err(in_step(DemoCalibrationError::Extrinsics))?,
        scanner,
        intrinsics,
        extrinsics,
    })
}
