//! The camera–laser time offset from a checkerboard moving in front of both sensors.
//!
//! A still board looks the same whenever it is seen, so still poses cannot show the offset;
//! a moving one can. The camera gives the board's pose in every frame of a stretch of motion
//! (a [`BoardTrack`]), the laser its returns, each with its own time. Were the frames'
//! stamps off by δ, the board each return is compared with would be the one of δ earlier or
//! later, and the returns would leave its plane by the board's speed along its normal times
//! δ. The fit finds the δ that puts the returns back on the planes: first by a search over
//! [`TimeOffsetOptions::search_s`] (truncated squares, so returns off the board do not pull),
//! then by a Huber LM on the returns on the board at the best δ, whose standard deviation
//! takes a jackknife over the frame intervals (a frame's pose error is shared by every return
//! compared with it).
//!
//! Between frames the pose is interpolated — the translation by a cubic Hermite through the
//! neighbouring frames (a board carried by hand speeds up and slows down; across the 0.1–0.3 s
//! between a slow camera's frames a straight line is millimetres off), the rotation by slerp;
//! returns outside a track, or between frames further apart than [`MAX_FRAME_GAP_S`], are
//! left out.
//! δ is a correction to the frames' host times: the camera's `time_offset_s` grows by it.

use nalgebra::{Quaternion, UnitQuaternion, Vector3};
use rayon::prelude::*;

use super::board_edges::Outline;
use super::intrinsics::Board;
use super::solve::{Loss, Problem, SolveError, SolveOptions, solve};
use super::target::EDGE_MARGIN_M;
use scanrig_core::rig::{RigToCamera, RigidTransform};

/// Frames further apart than this do not bracket a return: a 10 fps camera busy elsewhere may
/// deliver only every third or fourth.
pub const MAX_FRAME_GAP_S: f64 = 0.5;
/// Fewest frames a track of the board's motion needs: a stretch of a few frames is a jump
/// between still poses (a board put down elsewhere), or frames too sparse to sample the
/// motion.
pub const MIN_TRACK_FRAMES: usize = 8;
/// Search step, s.
const SEARCH_STEP_S: f64 = 0.001;
/// Distance from the plane beyond which a return counts as not the board's, m.
const ON_BOARD_M: f64 = 0.03;
/// The Huber scale of the refinement, m (the URG's range noise).
const LOSS_SCALE_M: f64 = 0.01;
/// Frame intervals with returns on the board the fit needs.
const MIN_INTERVALS: usize = 10;
/// The search looks at returns this near the board at zero correction, m, plus how far a
/// board carried at [`WALKING_SPEED_M_PER_S`] moves in the search's reach.
const NEAR_BOARD_M: f64 = 0.05;
const WALKING_SPEED_M_PER_S: f64 = 1.0;

/// The board's pose over a stretch of motion, as the camera saw it.
#[derive(Debug, Clone, PartialEq)]
pub struct BoardTrack {
    /// Each frame's host time (ns, through the current offset) and T_cam←board, in time
    /// order.
    pub frames: Vec<(i64, RigidTransform)>,
}

/// A laser return with its time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TimedReturn {
    pub host_ns: i64,
    /// Rig frame, m.
    pub point_m: [f64; 3],
}

/// Knobs of [`fit_time_offset`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TimeOffsetOptions {
    /// The search covers ±this around zero, s.
    pub search_s: f64,
    /// A fit whose σ is above this says the motion did not show the offset, s.
    pub max_std_dev_s: f64,
}

impl Default for TimeOffsetOptions {
    fn default() -> Self {
        TimeOffsetOptions {
            search_s: 0.1,
            max_std_dev_s: 0.002,
        }
    }
}

/// What the fit found.
#[derive(Debug, Clone, PartialEq)]
pub struct TimeOffsetFit {
    /// Add to the camera's `time_offset_s`, s.
    pub correction_s: f64,
    pub std_dev_s: f64,
    /// Returns on the board used.
    pub returns: usize,
    /// Frame intervals they fell in.
    pub intervals: usize,
    /// Their point-to-plane distances, m.
    pub residuals_m: Vec<f64>,
}

/// Why there is no estimate.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum TimeOffsetError {
    #[error(
        "the moving board was seen by the laser in {intervals} frame intervals; the time offset \
         needs {MIN_INTERVALS} (move the board through the sweep for longer)"
    )]
    TooLittleMotion { intervals: usize },
    #[error(
        "the board was followed moving in at most {longest_frames} frames in a row; timing its \
         motion needs {MIN_TRACK_FRAMES} (still poses cannot show the offset: carry the board through \
         the sweep for a few seconds, slowly enough for the camera to follow it)"
    )]
    TooFewFrames { longest_frames: usize },
    #[error(
        "the board's motion does not show the time offset (σ {:.1} ms): move it towards and \
         away from the rig, or turn it, while the laser sweeps it",
        std_dev_s * 1e3
    )]
    NotObservable { std_dev_s: f64 },
    #[error("the time offset fit failed: {0}")]
    Solve(#[from] SolveError),
}

/// Fits the correction to the frames' times (see the module docs).
pub fn fit_time_offset(
    board: &Board,
    camera_from_rig: &RigToCamera,
    tracks: &[BoardTrack],
    returns: &[TimedReturn],
    options: &TimeOffsetOptions,
) -> Result<TimeOffsetFit, TimeOffsetError> {
    let outline = Outline::of(board);
    let mut problem = OffsetProblem {
        tracks,
        outline,
        returns: returns
            .iter()
            .map(|r| (r.host_ns, camera_from_rig.apply(r.point_m)))
            .collect(),
    };
    // Only returns near the board matter to the search: within how far it moves in the
    // search's reach (a board at walking speed) of its plane and outline.
    let reach_m = NEAR_BOARD_M + WALKING_SPEED_M_PER_S * options.search_s;
    let near: Vec<(i64, [f64; 3])> = problem
        .returns
        .iter()
        .copied()
        .filter(|&(host_ns, q)| {
            problem
                .locate(host_ns, q, 0.0)
                .is_some_and(|(z, xy)| z.abs() <= reach_m && outline.contains(xy, reach_m))
        })
        .collect();
    problem.returns = near;
    let steps = (options.search_s / SEARCH_STEP_S).round() as i64;
    // Truncated squares: a return off the board (or off the tracks) costs as much as one
    // at the truncation, so no δ gains by pushing returns off the pattern.
    let cost = |delta_s: f64| -> f64 {
        problem
            .on_pattern(delta_s)
            .map(|(_, d)| d.powi(2).min(ON_BOARD_M.powi(2)) - ON_BOARD_M.powi(2))
            .sum()
    };
    let best_s = (-steps..=steps)
        .into_par_iter()
        .map(|k| {
            let delta_s = k as f64 * SEARCH_STEP_S;
            (delta_s, cost(delta_s))
        })
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .map_or(0.0, |(delta_s, _)| delta_s);
    let members: Vec<usize> = problem
        .on_pattern(best_s)
        .filter(|(_, d)| d.abs() <= ON_BOARD_M)
        .map(|(i, _)| i)
        .collect();
    let intervals = problem.intervals(&members, best_s);
    let distinct = {
        let mut v = intervals.clone();
        v.sort_unstable();
        v.dedup();
        v.len()
    };
    let selected = Selected {
        problem: &problem,
        members,
        intervals,
    };
    if distinct < MIN_INTERVALS {
        return Err(TimeOffsetError::TooLittleMotion {
            intervals: distinct,
        });
    }
    let fit = solve(
        &selected,
        &[best_s],
        &SolveOptions {
            loss: Loss::Huber {
                scale: LOSS_SCALE_M,
            },
            ..SolveOptions::default()
        },
    )
    .map_err(|e| match e {
        // The residuals do not change with δ at all: the board never moved.
        SolveError::Degenerate { .. } => TimeOffsetError::NotObservable {
            std_dev_s: f64::INFINITY,
        },
        e => TimeOffsetError::Solve(e),
    })?;
    let std_dev_s = fit.std_dev()[0];
    if std_dev_s.is_nan() || std_dev_s > options.max_std_dev_s {
        return Err(TimeOffsetError::NotObservable { std_dev_s });
    }
    Ok(TimeOffsetFit {
        correction_s: fit.params[0],
        std_dev_s,
        returns: selected.members.len(),
        intervals: distinct,
        residuals_m: fit.residuals,
    })
}

/// The returns (camera frame) against the tracks.
struct OffsetProblem<'a> {
    tracks: &'a [BoardTrack],
    outline: Outline,
    returns: Vec<(i64, [f64; 3])>,
}

/// Where return `host_ns` meets a track when the frames' times are corrected by `delta_s`:
/// (track, the frame before it, the fraction of the way to the next).
fn bracket(tracks: &[BoardTrack], host_ns: i64, delta_s: f64) -> Option<(usize, usize, f64)> {
    // A frame at corrected time t_f − δ is the one to compare with a return at t_f − δ:
    // the return's time on the frames' clock is host + δ.
    let t = host_ns as f64 + delta_s * 1e9;
    tracks.iter().enumerate().find_map(|(k, track)| {
        let i = track.frames.partition_point(|(f, _)| (*f as f64) <= t);
        let (before, after) = (track.frames.get(i.checked_sub(1)?)?, track.frames.get(i)?);
        let gap = (after.0 - before.0) as f64;
        (gap > 0.0 && gap <= MAX_FRAME_GAP_S * 1e9).then(|| (k, i - 1, (t - before.0 as f64) / gap))
    })
}

/// The board's pose a fraction `u` of the way from frame `i` to frame `i + 1` of `frames`.
fn interpolate(frames: &[(i64, RigidTransform)], i: usize, u: f64) -> RigidTransform {
    let (a, b) = (&frames[i].1, &frames[i + 1].1);
    let q = |t: &RigidTransform| {
        let [x, y, z, w] = t.rotation_xyzw;
        UnitQuaternion::from_quaternion(Quaternion::new(w, x, y, z))
    };
    let r = q(a).slerp(&q(b), u);
    let at = |k: usize| {
        (
            frames[k].0 as f64 * 1e-9,
            Vector3::from(frames[k].1.translation_m),
        )
    };
    let ((t1, p1), (t2, p2)) = (at(i), at(i + 1));
    let h = t2 - t1;
    // Tangents by central differences where a neighbour exists, one-sided at a track's end.
    let (t0, p0) = i.checked_sub(1).map_or((t1, p1), at);
    let (t3, p3) = if i + 2 < frames.len() {
        at(i + 2)
    } else {
        (t2, p2)
    };
    let m1 = (p2 - p0) / (t2 - t0);
    let m2 = (p3 - p1) / (t3 - t1);
    let (s2, s3) = (u * u, u * u * u);
    let t = p1 * (2.0 * s3 - 3.0 * s2 + 1.0)
        + m1 * (h * (s3 - 2.0 * s2 + u))
        + p2 * (3.0 * s2 - 2.0 * s3)
        + m2 * (h * (s3 - s2));
    RigidTransform::from_rotation(&r.to_rotation_matrix(), [t[0], t[1], t[2]])
}

impl OffsetProblem<'_> {
    /// (index, signed distance from the board's plane) of every return that falls within a
    /// track and on the board's pattern, the frames' times corrected by `delta_s`.
    fn on_pattern(&self, delta_s: f64) -> impl Iterator<Item = (usize, f64)> + '_ {
        self.returns
            .iter()
            .enumerate()
            .filter_map(move |(i, &(host_ns, q))| {
                let (z, xy) = self.locate(host_ns, q, delta_s)?;
                self.outline.contains(xy, -EDGE_MARGIN_M).then_some((i, z))
            })
    }

    /// Camera-frame return `q` at `host_ns` in the board's frame: its signed distance from
    /// the plane and its place on it; `None` outside every track.
    fn locate(&self, host_ns: i64, q: [f64; 3], delta_s: f64) -> Option<(f64, [f64; 2])> {
        let (k, i, u) = bracket(self.tracks, host_ns, delta_s)?;
        let frames = &self.tracks[k].frames;
        let pose = interpolate(frames, i, u);
        let [x, y, z] = pose.inverse().apply(q);
        Some((z, [x, y]))
    }

    /// The frame interval (numbered over all tracks) each of `members` falls in at
    /// `delta_s`.
    fn intervals(&self, members: &[usize], delta_s: f64) -> Vec<usize> {
        let firsts: Vec<usize> = self
            .tracks
            .iter()
            .scan(0, |n, t| {
                let first = *n;
                *n += t.frames.len();
                Some(first)
            })
            .collect();
        members
            .iter()
            .map(|&m| {
                bracket(self.tracks, self.returns[m].0, delta_s)
                    .map_or(usize::MAX, |(k, i, _)| firsts[k] + i)
            })
            .collect()
    }
}

/// The returns on the board at the search's best δ, for the refinement.
struct Selected<'a> {
    problem: &'a OffsetProblem<'a>,
    members: Vec<usize>,
    /// The frame interval of each member at the best δ.
    intervals: Vec<usize>,
}

impl Problem for Selected<'_> {
    fn parameter_count(&self) -> usize {
        1
    }

    fn residuals(&self, params: &[f64], out: &mut Vec<f64>) {
        out.extend(self.members.iter().map(|&m| {
            let (host_ns, q) = self.problem.returns[m];
            // Off every track at this δ: as far as a return can be and still count.
            self.problem
                .locate(host_ns, q, params[0])
                .map_or(ON_BOARD_M, |(z, _)| z)
        }));
    }

    fn derivative_step(&self, _index: usize, _value: f64) -> f64 {
        1e-5
    }

    /// The frame intervals: a frame's pose error is shared by every return compared with
    /// it.
    fn clusters(&self) -> Option<Vec<usize>> {
        Some(self.intervals.clone())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::BoardSize;
    use scanrig_core::numerics::rng::Rng;

    const BOARD: Board = Board {
        size: BoardSize { cols: 8, rows: 6 },
        square_m: 0.06,
    };

    /// The board `amplitude_m` either side of 1.4 m ahead of the camera, to and fro along
    /// the optical axis every 3 s, leaning back 20°.
    fn pose_at(t_s: f64, amplitude_m: f64) -> RigidTransform {
        let distance = 1.4 + amplitude_m * (std::f64::consts::TAU * t_s / 3.0).sin();
        let lean = nalgebra::Rotation3::from_axis_angle(&Vector3::x_axis(), 20f64.to_radians());
        RigidTransform::from_rotation(&lean, [-0.21, -0.12, distance])
    }

    /// Frames every 1/30 s for 6 s stamped `late_s` late; scans every 25 ms, each beam at its
    /// own time, nodding ±12° in 2 s, returns on the board (1 cm range noise) and a wall
    /// 3 m ahead.
    fn recording(
        late_s: f64,
        amplitude_m: f64,
    ) -> (RigToCamera, Vec<BoardTrack>, Vec<TimedReturn>) {
        let camera_from_rig = RigidTransform::nominal_camera_from_rig();
        let frames = (0..180)
            .map(|i| {
                let t = f64::from(i) / 30.0;
                (((t + late_s) * 1e9) as i64, pose_at(t, amplitude_m))
            })
            .collect();
        let outline = Outline::of(&BOARD);
        let mut rng = Rng::seed_from(3);
        let mut returns = Vec::new();
        for scan in 0..240 {
            let t0 = f64::from(scan) * 0.025;
            let tilt = 12f64.to_radians() * (std::f64::consts::PI * t0).sin();
            for step in -60..=60 {
                let t = t0 + f64::from(step + 60) * 0.025 / 1024.0;
                let azimuth = f64::from(step) * 0.352f64.to_radians();
                let d = [
                    tilt.cos() * azimuth.cos(),
                    tilt.cos() * azimuth.sin(),
                    tilt.sin(),
                ];
                let board_from_rig = pose_at(t, amplitude_m).inverse().compose(&camera_from_rig);
                let o = board_from_rig.apply([0.0; 3]);
                let far = board_from_rig.apply(d);
                let along = -o[2] / (far[2] - o[2]);
                let hit = [
                    o[0] + along * (far[0] - o[0]),
                    o[1] + along * (far[1] - o[1]),
                ];
                let range = if along > 0.0 && outline.contains(hit, 0.03) {
                    along + 0.01 * rng.normal()
                } else {
                    3.0 / d[0]
                };
                returns.push(TimedReturn {
                    host_ns: (t * 1e9) as i64,
                    point_m: d.map(|c| c * range),
                });
            }
        }
        (camera_from_rig, vec![BoardTrack { frames }], returns)
    }

    #[test]
    fn frames_stamped_late_are_found_out_by_the_moving_board() {
        let (pose, tracks, returns) = recording(0.012, 0.2);
        let fit = fit_time_offset(
            &BOARD,
            &pose,
            &tracks,
            &returns,
            &TimeOffsetOptions::default(),
        )
        .expect("fits");
        eprintln!(
            "correction {:.2} ± {:.2} ms from {} returns in {} frame intervals",
            fit.correction_s * 1e3,
            fit.std_dev_s * 1e3,
            fit.returns,
            fit.intervals
        );
        let error = fit.correction_s - 0.012;
        assert!(error.abs() < 0.001, "{} ms off", error * 1e3);
        assert!(error.abs() < 3.0 * fit.std_dev_s + 1e-4);
        assert!(fit.std_dev_s < 0.001 && fit.returns > 1000);
    }

    #[test]
    fn a_still_board_cannot_show_the_offset() {
        let (pose, tracks, returns) = recording(0.012, 0.0);
        let e = fit_time_offset(
            &BOARD,
            &pose,
            &tracks,
            &returns,
            &TimeOffsetOptions::default(),
        )
        .expect_err("still");
        assert!(
            matches!(
                e,
                TimeOffsetError::NotObservable { .. } | TimeOffsetError::Solve(_)
            ),
            "{e}"
        );
    }
}
