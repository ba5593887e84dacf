//! T_cam←rig from a recording of a checkerboard held still in several poses, seen by both
//! sensors ([`scanrig_calib::target`] does the fit).
//!
//! 1. The board is looked for in the camera frames ([`super::board_frames`]).
//! 2. The sweeps are rebuilt with the calibration's scanner mechanics.
//! 3. A sweep is a *pose* when every frame taken during it shows the board and the board did
//!    not move (its corners stay within [`TargetOptions::still_px`] from the first frame to
//!    the last): the laser then saw the same board the camera did.
//! 4. The camera's board pose (T_cam←board) comes from PnP on that sweep's middle frame
//!    with the calibration's intrinsics; the sweep's returns are the laser's side.
//! 5. The joint fit over all poses, from the calibration's T_cam←rig: point-to-plane, and
//!    where the scan lines cross the board's sides, those too.

use scanrig_calib::residual_stats;
use scanrig_calib::target::{
    BoardView, Sides, TargetError, TargetFit, TargetFitOptions, fit_target_extrinsics,
};
use scanrig_calib::time_offset::{TimeOffsetError, TimeOffsetFit};
use scanrig_calib::{Board, Correspondence, ExtrinsicsError, PnpOptions, PoseFit, solve_pnp};
use scanrig_core::rig::{
    Calibration, CameraModel, Estimation, InputFile, pose_std_dev, rfc3339_utc,
};
use scanrig_log::LogReader;
use scanrig_sweep::{SweepOptions, reconstruct};

use super::board_frames::{self, BoardFrames, BoardFramesError, SeenFrame};

/// How to find and use the poses.
#[derive(Debug, Clone)]
pub struct TargetOptions {
    pub board: Board,
    /// Look at frames this far apart at least, s.
    pub frame_step_s: f64,
    /// Largest corner motion across a sweep for the board to count as still, px.
    pub still_px: f64,
    /// The laser and tilt sources ([`SweepOptions::laser`], [`SweepOptions::tilt`]).
    pub sweep: SweepOptions,
    /// The image topic the board is seen on; `None`: scanrig's image topics.
    pub camera_topic: Option<String>,
    /// Whether the board's sides, where the scan lines cross them, join the fit.
    pub sides: Sides,
    /// Refine the calibration's intrinsics jointly with the extrinsics.
    pub refine_intrinsics: bool,
}

impl TargetOptions {
    pub fn new(board: Board) -> Self {
        TargetOptions {
            board,
            frame_step_s: 0.25,
            still_px: 1.0,
            sweep: SweepOptions::default(),
            camera_topic: None,
            sides: Sides::Use,
            refine_intrinsics: false,
        }
    }
}

/// One pose used.
#[derive(Debug, Clone, serde::Serialize)]
pub struct PoseUse {
    /// The sweep's index in the recording.
    pub sweep: u32,
    /// The frame the board pose came from.
    pub frame: String,
    /// The PnP reprojection error of the board's corners, px (mean).
    pub board_mean_px: f64,
}

/// The key of the camera–laser time offset's σ (s) in `[estimation.camera_from_rig]
/// std_dev`, where a moving board showed it.
const TIME_OFFSET_STD_DEV: &str = "time_offset_s";

/// What the target calibration found.
#[derive(Debug, Clone)]
pub struct TargetReport {
    pub fit: TargetFit,
    /// The camera–laser time offset from the stretches where the board moved: `None` when
    /// it never did (still poses cannot show it), else the fit or why there is none.
    pub time_offset: Option<Result<TimeOffsetFit, TimeOffsetError>>,
    pub poses: Vec<PoseUse>,
    pub sweeps: usize,
    pub frames_looked: usize,
    pub frames_with_board: usize,
}

impl TargetReport {
    /// The estimation method's name: `target-planes`, then `+sides` when the board's sides
    /// took part and `+intrinsics` when the intrinsics were refined with it, then `+lm`.
    pub fn method(&self) -> String {
        let sides = if self.fit.edges.is_some() {
            "+sides"
        } else {
            ""
        };
        let intrinsics = if self.fit.camera.is_some() {
            "+intrinsics"
        } else {
            ""
        };
        format!("target-planes{sides}{intrinsics}+lm")
    }

    /// The `[estimation.camera]` table of the refined intrinsics, if they were: the corners'
    /// reprojection errors in px, one standard deviation per intrinsic parameter.
    pub fn camera_estimation(&self, inputs: Vec<InputFile>, notes: String) -> Option<Estimation> {
        let camera = self.fit.camera.as_ref()?;
        Some(Estimation {
            method: self.method(),
            date: rfc3339_utc(std::time::SystemTime::now()),
            notes,
            inputs,
            residuals: residual_stats(&camera.errors_px, "px"),
            std_dev: camera.std_dev.by_name(),
        })
    }

    /// The `[estimation.camera_from_rig]` table: [`Self::method`], the point-to-plane
    /// residuals in m, one standard deviation per rotation axis (deg) and translation axis
    /// (m), and the camera–laser time offset's (`time_offset_s`, s) where the moving
    /// board showed it: the offset is this run's estimate too, so the file says how well it
    /// is known, not only the notes.
    pub fn estimation(&self, inputs: Vec<InputFile>, notes: String) -> Estimation {
        let fit = &self.fit;
        let mut std_dev = pose_std_dev(fit.rotation_std_deg, fit.translation_std_m);
        if let Some(Ok(t)) = &self.time_offset {
            std_dev.insert(TIME_OFFSET_STD_DEV.into(), t.std_dev_s);
        }
        Estimation {
            method: self.method(),
            date: rfc3339_utc(std::time::SystemTime::now()),
            notes,
            inputs,
            residuals: residual_stats(&fit.residuals_m, "m"),
            std_dev,
        }
    }
}

/// Why it failed.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum TargetCalibError {
    #[error(transparent)]
    Frames(#[from] BoardFramesError),
    #[error(transparent)]
    Sweep(#[from] scanrig_sweep::SweepError),
    #[error("board pose in frame {frame}: {source}")]
    BoardPose {
        frame: String,
        source: ExtrinsicsError,
    },
    #[error(
        "{frames_with_board} of {frames} frames show the board, but in no sweep it stood still \
         in every frame (of {sweeps} sweeps): hold each pose for a whole sweep"
    )]
    NoStillPoses {
        frames: usize,
        frames_with_board: usize,
        sweeps: usize,
    },
    #[error(transparent)]
    Fit(#[from] TargetError),
}

/// Runs the calibration; see the module docs.
pub fn calibrate_target(
    reader: &LogReader,
    calibration: &Calibration,
    options: &TargetOptions,
) -> Result<TargetReport, TargetCalibError> {
    let seen = board_frames::look_for_board(
        reader,
        options.camera_topic.as_deref(),
        options.board.size,
        options.frame_step_s,
    )?;
    calibrate_target_with(reader, &seen, calibration, options)
}

/// [`calibrate_target`] with the board already looked for in the recording's frames (the
/// demo searched them for its intrinsics).
pub fn calibrate_target_with(
    reader: &LogReader,
    seen: &BoardFrames,
    calibration: &Calibration,
    options: &TargetOptions,
) -> Result<TargetReport, TargetCalibError> {
    let reconstruction = reconstruct(reader, calibration, &options.sweep)?;
    let mut views = Vec::new();
    let mut poses = Vec::new();
    for sweep in &reconstruction.sweeps {
        let cloud = &sweep.cloud;
        let (Some(&start), Some(&end)) =
            (cloud.scan_stamps_ns.first(), cloud.scan_stamps_ns.last())
        else {
            continue;
        };
        let during: Vec<&SeenFrame> = seen
            .frames
            .iter()
            .filter(|f| (start..=end).contains(&calibration.camera.host_ns(f.stamp_ns)))
            .collect();
        let Some(middle) = still_board(&during, options.still_px) else {
            continue;
        };
        let corners = middle.detection.corners_px.as_deref().unwrap_or_default();
        let pose = board_pose(&options.board, corners, &calibration.camera).map_err(|source| {
            TargetCalibError::BoardPose {
                frame: middle.name.clone(),
                source,
            }
        })?;
        poses.push(PoseUse {
            sweep: cloud.index,
            frame: middle.name.clone(),
            board_mean_px: pose.quality.residuals.mean,
        });
        views.push(BoardView {
            camera_from_board: pose.camera_from_rig,
            scans: cloud
                .points_m
                .chunks(cloud.width)
                .map(|line| line.iter().map(|p| p.map(f64::from)).collect())
                .collect(),
            corners_px: corners.to_vec(),
        });
    }
    let frames_with_board = seen
        .frames
        .iter()
        .filter(|f| f.detection.corners_px.is_some())
        .count();
    if views.is_empty() {
        return Err(TargetCalibError::NoStillPoses {
            frames: seen.frames.len(),
            frames_with_board,
            sweeps: reconstruction.sweeps.len(),
        });
    }
    let fit = fit_target_extrinsics(
        &options.board,
        &views,
        &calibration.camera_from_rig,
        &TargetFitOptions {
            sides: options.sides,
            refine_intrinsics: options.refine_intrinsics.then_some(calibration.camera),
        },
    )?;
    // Through the intrinsics just refined, if they were.
    let camera_calibration = Calibration {
        camera: fit.camera.as_ref().map_or(calibration.camera, |c| c.model),
        ..calibration.clone()
    };
    let time_offset = super::time_offset::estimate_time_offset(
        reader,
        seen,
        &reconstruction,
        &camera_calibration,
        &fit.camera_from_rig,
        options,
    )?;
    Ok(TargetReport {
        fit,
        time_offset,
        poses,
        sweeps: reconstruction.sweeps.len(),
        frames_looked: seen.frames.len(),
        frames_with_board,
    })
}

/// T_cam←board from the board's detected inner corners (PnP through `camera`).
pub(super) fn board_pose(
    board: &Board,
    corners_px: &[[f64; 2]],
    camera: &CameraModel,
) -> Result<PoseFit, ExtrinsicsError> {
    let pairs: Vec<Correspondence> = board
        .object_points()
        .iter()
        .zip(corners_px)
        .map(|(&[x, y], &pixel)| Correspondence {
            point_m: [x, y, 0.0],
            pixel,
        })
        .collect();
    solve_pnp(&pairs, camera, &PnpOptions::default())
}

/// The middle frame of `during` if there are at least two, all show the board, and its
/// corners moved less than `still_px` from the first to the last.
fn still_board<'a>(during: &[&'a SeenFrame], still_px: f64) -> Option<&'a SeenFrame> {
    if during.len() < 2 {
        return None;
    }
    let corners: Vec<&[[f64; 2]]> = during
        .iter()
        .map(|f| f.detection.corners_px.as_deref())
        .collect::<Option<_>>()?;
    let (first, last) = (corners.first()?, corners.last()?);
    let moved = first
        .iter()
        .zip(last.iter())
        .map(|(a, b)| (a[0] - b[0]).hypot(a[1] - b[1]))
        .fold(0.0, f64::max);
    (moved < still_px).then(|| during[during.len() / 2])
}
