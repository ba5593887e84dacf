//! The target schedule: a checkerboard held still at a scripted list of poses, each for its
//! dwell time, as a person walking a board around the rig would (without the walking: the
//! board jumps between poses, so every frame and sweep sees it still). A pose may instead
//! be reached by moving there: over the first `move_s` of its dwell the board glides from
//! the pose before, starting and stopping smoothly (a half cosine), which is what a
//! camera–laser time offset shows in. Before the schedule starts and after it ends the board
//! stands at its pose in the scene, out of the way.

use serde::{Deserialize, Serialize};

use super::error::check;
use super::{Pose, SceneError};

/// Poses of the surface named `target` (a checkerboard) over time, from `start_s` on.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TargetSchedule {
    pub target: String,
    /// When the first pose begins (scene time, seconds); 0 if absent.
    #[serde(default)]
    pub start_s: f64,
    /// In order; written `[[schedule.pose]]` in a scene file.
    #[serde(rename = "pose")]
    pub poses: Vec<ScheduledPose>,
}

/// One pose and how long the board stays there.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScheduledPose {
    pub dwell_s: f64,
    pub pose: Pose,
    /// The part of the dwell spent moving here from the pose before (0: a jump; the first
    /// pose is always jumped to), s.
    #[serde(default)]
    pub move_s: f64,
}

impl TargetSchedule {
    /// When the last pose ends.
    pub fn end_s(&self) -> f64 {
        self.pose_start_s(self.poses.len())
    }

    /// When pose `index` begins: `start_s` plus the dwell times before it.
    pub fn pose_start_s(&self, index: usize) -> f64 {
        self.start_s
            + self
                .poses
                .iter()
                .take(index)
                .map(|p| p.dwell_s)
                .sum::<f64>()
    }

    /// Which pose holds at `t_s`; `None` before the start and from the end on, when the
    /// target stands at its pose in the scene.
    pub fn index_at(&self, t_s: f64) -> Option<usize> {
        if t_s < self.start_s {
            return None;
        }
        let mut end_s = self.start_s;
        self.poses.iter().position(|p| {
            end_s += p.dwell_s;
            t_s < end_s
        })
    }

    /// The target's scheduled pose at `t_s` (see [`Self::index_at`]), on its way there while
    /// the pose's `move_s` runs.
    pub fn pose_at(&self, t_s: f64) -> Option<Pose> {
        let index = self.index_at(t_s)?;
        let here = self.poses[index];
        let into_s = t_s - self.pose_start_s(index);
        match index.checked_sub(1) {
            Some(before) if into_s < here.move_s => {
                let u = into_s / here.move_s;
                let eased = (1.0 - (std::f64::consts::PI * u).cos()) / 2.0;
                let from = self.poses[before].pose;
                let lerp = |a: f64, b: f64| a + eased * (b - a);
                Some(Pose {
                    position_m: std::array::from_fn(|k| {
                        lerp(from.position_m[k], here.pose.position_m[k])
                    }),
                    rpy_deg: std::array::from_fn(|k| lerp(from.rpy_deg[k], here.pose.rpy_deg[k])),
                })
            }
            _ => Some(here.pose),
        }
    }

    /// Checks the values; the target's existence is checked by the scene.
    pub fn validate(&self) -> Result<(), SceneError> {
        if self.poses.is_empty() {
            return Err(SceneError::field("pose", "needs at least one pose"));
        }
        check::finite("start_s", &[self.start_s])?;
        for (i, p) in self.poses.iter().enumerate() {
            check::positive("dwell_s", &[p.dwell_s])
                .and_then(|()| check::non_negative("move_s", p.move_s))
                .and_then(|()| {
                    if p.move_s > p.dwell_s {
                        return Err(SceneError::field("move_s", "is longer than dwell_s"));
                    }
                    p.pose.validate().map_err(|e| e.within("pose"))
                })
                .map_err(|e| e.within(&format!("pose[{i}]")))?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn schedule() -> TargetSchedule {
        TargetSchedule {
            target: "board".into(),
            start_s: 2.0,
            poses: [1.0, 2.0, 0.5]
                .into_iter()
                .enumerate()
                .map(|(i, dwell_s)| ScheduledPose {
                    dwell_s,
                    pose: Pose::at([i as f64, 0.0, 0.0]),
                    move_s: 0.0,
                })
                .collect(),
        }
    }

    #[test]
    fn poses_hold_for_their_dwell_times() {
        let s = schedule();
        assert_eq!(s.end_s(), 5.5);
        assert_eq!(s.index_at(1.99), None);
        assert_eq!(s.index_at(2.0), Some(0));
        assert_eq!(s.index_at(2.99), Some(0));
        assert_eq!(s.index_at(3.0), Some(1));
        assert_eq!(s.index_at(5.2), Some(2));
        assert_eq!(s.index_at(5.5), None);
        assert_eq!(s.pose_start_s(2), 5.0);
        assert_eq!(s.pose_at(3.5).map(|p| p.position_m[0]), Some(1.0));
    }

    #[test]
    fn a_pose_reached_by_moving_is_glided_to_smoothly() {
        let mut s = schedule();
        s.poses[1].move_s = 1.0;
        s.poses[0].move_s = 0.5;
        // The first pose is jumped to whatever its move_s.
        assert_eq!(s.pose_at(2.0).map(|p| p.position_m[0]), Some(0.0));
        let x = |t: f64| s.pose_at(t).expect("scheduled").position_m[0];
        assert_eq!(x(3.0), 0.0);
        assert!((x(3.5) - 0.5).abs() < 1e-12);
        assert!((x(3.25) - (1.0 - std::f64::consts::FRAC_1_SQRT_2) / 2.0).abs() < 1e-12);
        // It starts and stops gently: a hundredth of the way in, a ten-thousandth moved.
        assert!(x(3.01) < 1e-3);
        assert!(x(3.99) > 1.0 - 1e-3);
        assert_eq!(x(4.0), 1.0);
        assert_eq!(x(4.9), 1.0);
        s.poses[2].move_s = 0.6;
        assert_eq!(
            s.validate()
                .expect_err("move longer than dwell")
                .field_path(),
            Some("pose[2].move_s")
        );
    }

    #[test]
    fn bad_dwell_names_the_pose() {
        let mut s = schedule();
        s.poses[1].dwell_s = 0.0;
        assert_eq!(
            s.validate().expect_err("zero dwell").field_path(),
            Some("pose[1].dwell_s")
        );
        let empty = TargetSchedule {
            poses: vec![],
            ..schedule()
        };
        assert_eq!(empty.index_at(0.0), None);
        assert!(empty.validate().is_err());
    }
}
