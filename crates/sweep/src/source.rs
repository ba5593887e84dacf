//! Where replay takes the laser and the tilt from: scanrig's own raw record, or the topics a
//! ROS driver publishes (`urg_node`'s `sensor_msgs/LaserScan`, a servo driver's
//! `sensor_msgs/JointState` or a moving `/tf`).
//!
//! The command-line spellings ([`LaserSource::from_str`], [`TiltSource::from_str`]) default
//! to the names those drivers publish under: `/scan`, `/joint_states`, frames `base_link` and
//! `laser`.

use std::fmt;
use std::str::FromStr;

/// `urg_node`'s scan topic.
pub const DEFAULT_SCAN_TOPIC: &str = "/scan";
/// The topic `joint_state_publisher` and the Dynamixel drivers publish on.
pub const DEFAULT_JOINT_STATES_TOPIC: &str = "/joint_states";
/// The robot's body frame by REP 105, the usual parent of a nodding laser.
pub const DEFAULT_FIXED_FRAME: &str = "base_link";
/// `urg_node`'s `frame_id`.
pub const DEFAULT_LASER_FRAME: &str = "laser";

/// The laser's record.
#[derive(Debug, Clone, PartialEq, Eq, Default, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum LaserSource {
    /// scanrig's raw SCIP frames (`/urg/scip`), clocked by `/urg/clock`.
    #[default]
    Scip,
    /// `sensor_msgs/msg/LaserScan` on `topic`: each ray at `header.stamp` + index ×
    /// `time_increment`, at `angle_min` + index × `angle_increment`.
    LaserScan { topic: String },
}

/// The tilt's record.
#[derive(Debug, Clone, PartialEq, Eq, Default, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum TiltSource {
    /// scanrig's servo polls (`/servo/state`) through the calibration's servo model.
    #[default]
    Servo,
    /// `sensor_msgs/msg/JointState` on `topic`, joint `joint`: its position is the tilt φ
    /// (positive pitches the scan plane up) before the calibration's `servo_zero_rad` and
    /// `servo_lag_s`; the lever arm is the calibration's.
    Joint { topic: String, joint: String },
    /// `/tf` and `/tf_static`: the pose of `laser_frame` in `fixed_frame` at each ray's time;
    /// the points are in `fixed_frame` (the calibration's `rig`).
    Tf {
        fixed_frame: String,
        laser_frame: String,
    },
}

/// A `--laser` or `--tilt` value that does not say a source.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{value:?}: {reason}")]
pub struct SourceSpecError {
    pub value: String,
    pub reason: &'static str,
}

impl FromStr for LaserSource {
    type Err = SourceSpecError;

    /// `scip` (scanrig's raw record) or a LaserScan topic; empty: [`DEFAULT_SCAN_TOPIC`].
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s.trim() {
            "scip" => Ok(LaserSource::Scip),
            "" => Ok(LaserSource::LaserScan {
                topic: DEFAULT_SCAN_TOPIC.into(),
            }),
            topic if topic.starts_with('/') => Ok(LaserSource::LaserScan {
                topic: topic.into(),
            }),
            _ => Err(SourceSpecError {
                value: s.into(),
                reason: "expected `scip` or a LaserScan topic starting with `/` (e.g. /scan)",
            }),
        }
    }
}

impl FromStr for TiltSource {
    type Err = SourceSpecError;

    /// `servo`; `tf`, `tf:LASER_FRAME` or `tf:FIXED_FRAME:LASER_FRAME`; `JOINT` (on
    /// [`DEFAULT_JOINT_STATES_TOPIC`]) or `TOPIC:JOINT`.
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let bad = |reason| SourceSpecError {
            value: s.into(),
            reason,
        };
        let s = s.trim();
        let parts: Vec<&str> = s.split(':').collect();
        let named = |p: &&str| !p.is_empty();
        match parts.as_slice() {
            ["servo"] => Ok(TiltSource::Servo),
            ["tf", rest @ ..] => {
                let (fixed, laser) = match rest {
                    [] => (DEFAULT_FIXED_FRAME, DEFAULT_LASER_FRAME),
                    [laser] if named(laser) => (DEFAULT_FIXED_FRAME, *laser),
                    [fixed, laser] if named(fixed) && named(laser) => (*fixed, *laser),
                    _ => return Err(bad("expected tf:FIXED_FRAME:LASER_FRAME")),
                };
                Ok(TiltSource::Tf {
                    fixed_frame: fixed.into(),
                    laser_frame: laser.into(),
                })
            }
            [joint] if named(joint) && !joint.starts_with('/') => Ok(TiltSource::Joint {
                topic: DEFAULT_JOINT_STATES_TOPIC.into(),
                joint: (*joint).into(),
            }),
            [topic, joint] if topic.starts_with('/') && named(joint) => Ok(TiltSource::Joint {
                topic: (*topic).into(),
                joint: (*joint).into(),
            }),
            _ => Err(bad(
                "expected `servo`, JOINT_STATES_TOPIC:JOINT (e.g. /joint_states:tilt) or \
                 tf:FIXED_FRAME:LASER_FRAME",
            )),
        }
    }
}

impl fmt::Display for LaserSource {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            LaserSource::Scip => f.write_str("scip"),
            LaserSource::LaserScan { topic } => f.write_str(topic),
        }
    }
}

impl fmt::Display for TiltSource {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            TiltSource::Servo => f.write_str("servo"),
            TiltSource::Joint { topic, joint } => write!(f, "{topic}:{joint}"),
            TiltSource::Tf {
                fixed_frame,
                laser_frame,
            } => write!(f, "tf:{fixed_frame}:{laser_frame}"),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spellings_round_trip_and_default_to_the_drivers_names() {
        for spec in ["scip", "/scan", "/front/scan"] {
            let source: LaserSource = spec.parse().expect("valid");
            assert_eq!(source.to_string(), spec);
        }
        assert_eq!(
            "".parse::<LaserSource>().expect("valid").to_string(),
            "/scan"
        );
        for spec in ["servo", "/joint_states:tilt", "tf:odom:hokuyo"] {
            let source: TiltSource = spec.parse().expect("valid");
            assert_eq!(source.to_string(), spec);
        }
        let expanded = |s: &str| s.parse::<TiltSource>().expect("valid").to_string();
        assert_eq!(expanded("tilt_joint"), "/joint_states:tilt_joint");
        assert_eq!(expanded("tf"), "tf:base_link:laser");
        assert_eq!(expanded("tf:hokuyo"), "tf:base_link:hokuyo");
        for bad in ["/joint_states", "tf:a:b:c", "tf::laser", "/js:"] {
            assert!(bad.parse::<TiltSource>().is_err(), "{bad} parsed");
        }
        assert!("scan".parse::<LaserSource>().is_err());
    }
}
