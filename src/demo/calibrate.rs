//! The demo calibrates its rig from its recordings, as the README's calibration guide has a
//! user do: the scanner's mechanics from two nodding sessions of a room's corner at two
//! speeds; intrinsics from the checkerboard's still poses (the sharpest frame of each); then
//! T_cam←rig from the same poses seen by both sensors, through the calibrated scanner.

use scanrig::jobs::board_frames::{self, BoardFramesError};
use scanrig::jobs::target_extrinsics::{
    TargetCalibError, TargetOptions, TargetReport, calibrate_target_with,
};
use scanrig_calib::scanner::{ScannerError, ScannerFit, ScannerOptions, calibrate_scanner};
use scanrig_calib::{
    self as calib, Board, BoardSize, CalibError, FrameDetection, IntrinsicsOptions,
    IntrinsicsResult, SelectOptions, View,
};
use scanrig_core::rig::{Calibration, InputFile, ScannerMechanics, Section};
use scanrig_log::LogReader;
use scanrig_sim::scene::{Pose, Scene, ScheduledPose, Shape, TargetSchedule, calibration_schedule};
use scanrig_sweep::{RawRecording, SweepError};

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

/// What the demo's calibration found.
#[derive(Debug, Clone)]
pub struct DemoCalibration {
    pub calibration: Calibration,
    pub scanner: ScannerFit,
    pub intrinsics: IntrinsicsResult,
    pub extrinsics: TargetReport,
}

/// Why the demo could not calibrate.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum DemoCalibrationError {
    #[error("the demo scene has no scheduled checkerboard")]
    NoBoard,
    #[error("looking for the checkerboard: {0}")]
    Frames(#[from] BoardFramesError),
    #[error("intrinsics: {0}")]
    Intrinsics(#[from] CalibError),
    #[error("extrinsics: {0}")]
    Extrinsics(#[from] TargetCalibError),
    #[error("scanner mechanics: {0}")]
    Scanner(#[from] ScannerError),
    #[error("scanner mechanics: {0}")]
    ScannerRecording(#[from] SweepError),
}

/// The recordings the demo calibrates from, each opened, with its identity for the
/// estimation tables.
pub struct Recordings {
    /// The session with the checkerboard's still poses.
    pub target: (LogReader, InputFile),
    /// The nodding sessions at two speeds of a room's corner.
    pub scanner: Vec<LogReader>,
    pub scanner_inputs: Vec<InputFile>,
}

/// The scanner's mechanics from the nodding sessions, from the nominal drawing, the floor
/// level and the walls plumb.
fn calibrate_mechanics(sessions: &[LogReader]) -> Result<ScannerFit, DemoCalibrationError> {
    let options = ScannerOptions {
        floor_level: true,
        walls_plumb: true,
        ..ScannerOptions::default()
    };
    let start = ScannerMechanics::nominal();
    let recordings = sessions
        .iter()
        .map(|reader| RawRecording::read(reader, &start, &options.sweep))
        .collect::<Result<Vec<_>, _>>()?;
    Ok(calibrate_scanner(&recordings, &start, &options)?)
}

/// Calibrates the scanner, the camera and T_cam←rig from the demo's `recordings` (the
/// target's of `scene`), starting from the nominal rig.
pub fn calibrate(
    recordings: &Recordings,
    scene: &Scene,
) -> Result<DemoCalibration, DemoCalibrationError> {
    let scanner = calibrate_mechanics(&recordings.scanner)?;
    let (reader, input) = (&recordings.target.0, recordings.target.1.clone());
    let board = scene_board(scene).ok_or(DemoCalibrationError::NoBoard)?;
    let options = TargetOptions::new(board);
    let seen = board_frames::look_for_board(reader, board.size, options.frame_step_s)?;
    let detections: Vec<FrameDetection> = seen.frames.iter().map(|f| f.detection.clone()).collect();
    let chosen = calib::select_views(
        &detections,
        board.size,
        seen.image_size,
        &SelectOptions::default(),
    );
    let views: Vec<View> = chosen
        .iter()
        .filter_map(|&i| {
            let frame = &seen.frames[i];
            Some(View {
                name: frame.name.clone(),
                image_size: seen.image_size,
                corners_px: frame.detection.corners_px.clone()?,
            })
        })
        .collect();
    let intrinsics = calib::calibrate_intrinsics(&views, board, &IntrinsicsOptions::default())?;
    let mut calibration = Calibration::nominal();
    calibration.scanner = scanner.mechanics;
    calibration.estimation.insert(
        Section::Scanner,
        scanner.estimation(recordings.scanner_inputs.clone()),
    );
    calibration.camera = intrinsics.camera;
    calibration.estimation.insert(
        Section::Camera,
        intrinsics.estimation(
            vec![input.clone()],
            format!(
                "scanrig demo: {} of {} views",
                views.len(),
                seen.frames.len()
            ),
        ),
    );
    let extrinsics = calibrate_target_with(reader, &seen, &calibration, &options)?;
    calibration.camera_from_rig = extrinsics.fit.camera_from_rig;
    let time_offset = match &extrinsics.time_offset {
        Some(Ok(t)) => {
            calibration.camera.time_offset_s += t.correction_s;
            format!(
                "camera-laser time offset {:.2} ± {:.2} ms from the moving board",
                calibration.camera.time_offset_s * 1e3,
                t.std_dev_s * 1e3
            )
        }
        Some(Err(e)) => format!("camera-laser time offset not estimated: {e}"),
        None => "camera-laser time offset not estimated: the board never moved".into(),
    };
    let notes = format!(
        "scanrig demo: {} still board poses, through the calibrated scanner; {time_offset}",
        extrinsics.poses.len()
    );
    calibration.estimation.insert(
        Section::CameraFromRig,
        extrinsics.estimation(vec![input], notes),
    );
    Ok(DemoCalibration {
        calibration,
        scanner,
        intrinsics,
        extrinsics,
    })
}
