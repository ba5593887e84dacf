//! The camera–laser time offset from the stretches of a target recording in which the board
//! moved ([`scanrig_calib::time_offset`] does the fit).
//!
//! 1. Motion is found in the frames the target calibration already looked at (one every
//!    [`super::target_extrinsics::TargetOptions::frame_step_s`]): two neighbours that both
//!    show the board, its corners more than `still_px` apart.
//! 2. Every frame of those stretches is searched for the board, and each one found gives a
//!    board pose (PnP through the calibration's intrinsics) at its host time; a frame without
//!    the board, or a gap, ends a track.
//! 3. The laser's returns during the tracks, each at its own time, and T_cam←rig from the
//!    still poses go to the fit.

use scanrig_calib::Board;
use scanrig_calib::time_offset::{
    BoardTrack, MAX_FRAME_GAP_S, MIN_TRACK_FRAMES, TimeOffsetError, TimeOffsetFit,
    TimeOffsetOptions, TimedReturn, fit_time_offset,
};
use scanrig_core::rig::{Calibration, RigToCamera};
use scanrig_log::LogReader;
use scanrig_sweep::Reconstruction;

use super::board_frames::{self, BoardFrames, BoardFramesError, SeenFrame};
use super::target_extrinsics::TargetOptions;

/// Estimates the offset, if the board moved while the camera watched it: `None` when it
/// never did (the data cannot show the offset), else the fit or why there is none (among
/// the reasons: it only jumped between still poses).
pub fn estimate_time_offset(
    reader: &LogReader,
    seen: &BoardFrames,
    reconstruction: &Reconstruction,
    calibration: &Calibration,
    camera_from_rig: &RigToCamera,
    options: &TargetOptions,
) -> Result<Option<Result<TimeOffsetFit, TimeOffsetError>>, BoardFramesError> {
    let (board, topic) = (&options.board, options.camera_topic.as_deref());
    let windows = moving_windows(&seen.frames, options.still_px);
    if windows.is_empty() {
        return Ok(None);
    }
    let mut tracks = Vec::new();
    for (start_ns, end_ns) in windows {
        let frames =
            board_frames::look_for_board_between(reader, topic, board.size, start_ns, end_ns)?;
        tracks.extend(board_tracks(&frames.frames, calibration, board));
    }
    let tracks = match timeable(tracks) {
        Ok(tracks) => tracks,
        Err(e) => return Ok(Some(Err(e))),
    };
    let spans: Vec<(i64, i64)> = tracks
        .iter()
        .filter_map(|t: &BoardTrack| Some((t.frames.first()?.0, t.frames.last()?.0)))
        .collect();
    let margin_ns = (TimeOffsetOptions::default().search_s * 1e9) as i64;
    let during = |t: i64| {
        spans
            .iter()
            .any(|&(a, b)| (a - margin_ns..=b + margin_ns).contains(&t))
    };
    let mut returns = Vec::new();
    for sweep in &reconstruction.sweeps {
        let cloud = &sweep.cloud;
        let Some(&first_ns) = cloud.scan_stamps_ns.first() else {
            continue;
        };
        for (p, &t) in cloud.points_m.iter().zip(&cloud.time_s) {
            let host_ns = first_ns + (f64::from(t) * 1e9) as i64;
            if p[0].is_finite() && during(host_ns) {
                returns.push(TimedReturn {
                    host_ns,
                    point_m: p.map(f64::from),
                });
            }
        }
    }
    Ok(Some(fit_time_offset(
        board,
        camera_from_rig,
        &tracks,
        &returns,
        &TimeOffsetOptions::default(),
    )))
}

/// Log-time stretches between neighbouring looked-at frames that both show the board and
/// whose corners moved more than `still_px` between them, merged where they touch.
fn moving_windows(frames: &[SeenFrame], still_px: f64) -> Vec<(u64, u64)> {
    let mut windows: Vec<(u64, u64)> = Vec::new();
    for pair in frames.windows(2) {
        let (Some(a), Some(b)) = (&pair[0].detection.corners_px, &pair[1].detection.corners_px)
        else {
            continue;
        };
        let moved = a
            .iter()
            .zip(b)
            .map(|(p, q)| (p[0] - q[0]).hypot(p[1] - q[1]))
            .fold(0.0, f64::max);
        if moved <= still_px {
            continue;
        }
        let (start, end) = (pair[0].log_time_ns, pair[1].log_time_ns + 1);
        match windows.last_mut() {
            Some(last) if last.1 >= start => last.1 = end,
            _ => windows.push((start, end)),
        }
    }
    windows
}

/// Fastest the board may move between frames and still be interpolated, m/s (a board
/// carried at a brisk walk).
const MAX_BOARD_SPEED_M_PER_S: f64 = 1.5;

/// The board's pose in every frame that shows it, split into tracks where a frame does not,
/// where frames are more than [`MAX_FRAME_GAP_S`] apart, or where the board jumped (moved
/// faster than [`MAX_BOARD_SPEED_M_PER_S`]); [`timeable`] keeps those long enough.
fn board_tracks(frames: &[SeenFrame], calibration: &Calibration, board: &Board) -> Vec<BoardTrack> {
    let mut tracks = Vec::new();
    let mut current = BoardTrack { frames: Vec::new() };
    let gap_ns = (MAX_FRAME_GAP_S * 1e9) as i64;
    for frame in frames {
        let host_ns = calibration.camera.host_ns(frame.stamp_ns);
        let pose = frame.detection.corners_px.as_ref().and_then(|corners| {
            super::target_extrinsics::board_pose(board, corners, &calibration.camera).ok()
        });
        let continues = current.frames.last().zip(pose.as_ref()).is_some_and(
            |(&(last_ns, last_pose), pose)| {
                let dt_s = (host_ns - last_ns) as f64 * 1e-9;
                let moved_m = (0..3)
                    .map(|k| {
                        (pose.camera_from_rig.translation_m[k] - last_pose.translation_m[k]).powi(2)
                    })
                    .sum::<f64>()
                    .sqrt();
                host_ns - last_ns <= gap_ns && moved_m <= MAX_BOARD_SPEED_M_PER_S * dt_s
            },
        );
        if pose.is_none() || !continues {
            tracks.push(std::mem::replace(
                &mut current,
                BoardTrack { frames: Vec::new() },
            ));
        }
        if let Some(pose) = pose {
            current.frames.push((host_ns, pose.camera_from_rig));
        }
    }
    tracks.push(current);
    tracks.retain(|t| !t.frames.is_empty());
    tracks
}

/// The tracks long enough to time the board's motion by ([`MIN_TRACK_FRAMES`]), or, if
/// none is, why not: the board only jumped between still poses, or the camera's frames were
/// too sparse to follow its motion (a loaded machine rendering the virtual rig's glide at a
/// few frames per second) — the data cannot tell which, and the message names both.
fn timeable(mut tracks: Vec<BoardTrack>) -> Result<Vec<BoardTrack>, TimeOffsetError> {
    let longest_frames = tracks.iter().map(|t| t.frames.len()).max().unwrap_or(0);
    tracks.retain(|t| t.frames.len() >= MIN_TRACK_FRAMES);
    if tracks.is_empty() {
        return Err(TimeOffsetError::TooFewFrames { longest_frames });
    }
    Ok(tracks)
}

#[cfg(test)]
mod tests {
    use super::*;
    use scanrig_calib::{BoardSize, FrameDetection, Rejection};
    use scanrig_core::rig::RigidTransform;

    const BOARD: Board = Board {
        size: BoardSize { cols: 8, rows: 6 },
        square_m: 0.06,
    };

    /// A frame at `t_s` showing the board `distance_m` ahead of the nominal camera (or not).
    fn frame(t_s: f64, distance_m: Option<f64>) -> SeenFrame {
        let camera = Calibration::nominal().camera;
        let corners = distance_m.map(|d| {
            let pose = RigidTransform::from_rotation_matrix(
                &[[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
                [-0.21, -0.15, d],
            );
            BOARD
                .object_points()
                .iter()
                .map(|&[x, y]| camera.project(pose.apply([x, y, 0.0])).expect("in front"))
                .collect()
        });
        let ns = (t_s * 1e9) as i64;
        SeenFrame {
            log_time_ns: ns as u64,
            stamp_ns: ns,
            name: format!("t{t_s:.3}s"),
            rejection: corners.is_none().then_some(Rejection::NoCorners),
            detection: FrameDetection {
                sharpness: 1.0,
                corners_px: corners,
            },
        }
    }

    #[test]
    fn motion_is_where_neighbouring_frames_see_the_board_move() {
        // Still, moving for three looks, a look without the board, moving, still.
        let distances = [1.2, 1.2, 1.3, 1.4, 1.5, 1.5, 1.5];
        let mut frames: Vec<SeenFrame> = distances
            .iter()
            .enumerate()
            .map(|(i, &d)| frame(0.25 * i as f64, Some(d)))
            .collect();
        frames.push(frame(1.75, None));
        frames.push(frame(2.0, Some(1.6)));
        frames.push(frame(2.25, Some(1.7)));
        let windows = moving_windows(&frames, 1.0);
        let ns = |t: f64| (t * 1e9) as u64;
        assert_eq!(
            windows,
            vec![(ns(0.25), ns(1.0) + 1), (ns(2.0), ns(2.25) + 1)]
        );
    }

    #[test]
    fn tracks_end_where_the_board_is_missing_or_jumps() {
        // 10 fps at 0.3 m/s, a jump of 0.3 m after frame 19, no board in frame 30.
        let frames: Vec<SeenFrame> = (0..40)
            .map(|i| {
                let t = f64::from(i) * 0.1;
                let d = 1.2 + 0.03 * f64::from(i) + if i >= 20 { 0.3 } else { 0.0 };
                frame(t, (i != 30).then_some(d))
            })
            .collect();
        let tracks = board_tracks(&frames, &Calibration::nominal(), &BOARD);
        let lengths: Vec<usize> = tracks.iter().map(|t| t.frames.len()).collect();
        assert_eq!(lengths, vec![20, 10, 9]);
        let depth = |t: &BoardTrack, k: usize| t.frames[k].1.translation_m[2];
        assert!(
            (depth(&tracks[1], 0) - 2.1).abs() < 1e-3,
            "{}",
            depth(&tracks[1], 0)
        );
        assert_eq!(timeable(tracks).map(|t| t.len()), Ok(3));
        // A stretch shorter than MIN_TRACK_FRAMES is a jump, not motion: refused, with the
        // longest stretch followed.
        let short = board_tracks(
            &frames[..MIN_TRACK_FRAMES - 1],
            &Calibration::nominal(),
            &BOARD,
        );
        let refused = timeable(short).map(|t| t.len());
        assert_eq!(
            refused,
            Err(TimeOffsetError::TooFewFrames {
                longest_frames: MIN_TRACK_FRAMES - 1
            })
        );
        let message = refused.unwrap_err().to_string();
        assert!(message.starts_with("the board was followed"), "{message}");
    }
}
