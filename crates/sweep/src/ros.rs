//! The records a ROS driver leaves, read into replay's inputs: `sensor_msgs/LaserScan` into
//! rows, a `sensor_msgs/JointState` joint into a tilt record, `/tf` + `/tf_static` into a
//! transform buffer. Whatever is missing or malformed is refused with the file, the topic and
//! what was expected ([`SweepError`]); nothing is guessed.

use std::collections::BTreeMap;
use std::path::PathBuf;

use scanrig_log::MessageView;
use scanrig_log::msg::RosMessage;
use scanrig_log::msg::sensor_msgs::{JointState, LaserScan};
use scanrig_log::msg::tf2_msgs::TfMessage;

use super::filter::RangeFilter;
use super::options::SweepOptions;
use super::pose::TfPoses;
use super::replay::LaserRecord;
use super::scans::{RosScan, RosScans, Scans};
use super::tf_buffer::TransformBuffer;
use super::timing::ClockSource;
use super::{Files, SweepError};

/// The moving transforms' topic.
pub const TF: &str = scanrig_core::contract::topics::TF;
/// The fixed transforms' topic.
pub const TF_STATIC: &str = scanrig_core::contract::processed_topics::TF_STATIC;

/// A decoded message with where it was read, for errors that point at it.
#[derive(Debug, Clone)]
pub(crate) struct Logged<T> {
    pub path: PathBuf,
    pub log_time_ns: u64,
    pub message: T,
}

impl<T: RosMessage> Logged<T> {
    pub fn decode(message: &MessageView) -> Result<Self, scanrig_log::LogError> {
        Ok(Logged {
            path: message.path().to_path_buf(),
            log_time_ns: message.log_time_ns,
            message: message.decode()?,
        })
    }
}

/// The topics the files hold, as `topic (type)`, for an error about one that is missing.
fn present_topics(files: &Files) -> Vec<String> {
    let mut topics: Vec<String> = files
        .0
        .iter()
        .filter_map(|p| scanrig_log::info(p).ok())
        .flat_map(|info| info.topics)
        .map(|t| format!("{} ({})", t.topic, t.schema))
        .collect();
    topics.sort();
    topics.dedup();
    topics
}

fn missing(files: &Files, topic: &str, expected: &'static str) -> SweepError {
    SweepError::MissingTopic {
        files: files.clone(),
        topic: topic.into(),
        expected,
        present: present_topics(files),
    }
}

/// The LaserScans of `topic` (in log-time order) as rows; the shape most of them share is
/// the grid's, the others are left out.
pub(crate) fn laser_scans(
    messages: Vec<LaserScan>,
    files: &Files,
    topic: &str,
    options: &SweepOptions,
) -> Result<LaserRecord, SweepError> {
    let scans: Vec<RosScan> = (0u64..)
        .zip(messages)
        .filter(|(_, m)| !m.ranges.is_empty())
        .map(|(sequence, message)| RosScan { sequence, message })
        .collect();
    if scans.is_empty() {
        return Err(missing(files, topic, LaserScan::TYPE_NAME));
    }
    let decoded = scans.len();
    let mut tally: BTreeMap<(usize, u32, u32), usize> = BTreeMap::new();
    for s in &scans {
        *tally.entry(s.shape()).or_default() += 1;
    }
    let main = tally.into_iter().max_by_key(|&(_, n)| n).map(|(k, _)| k);
    let scans: Vec<RosScan> = scans
        .into_iter()
        .filter(|s| Some(s.shape()) == main)
        .collect();
    let scans = RosScans::new(scans, RangeFilter::for_laser_scan(options));
    Ok(LaserRecord {
        period_s: scans.period_s(),
        scans_other_geometry: decoded - scans.scans.len(),
        scans: Scans::Ros(scans),
        parameters: None,
        clock: ClockSource::HeaderStamps,
        frames: decoded,
        frames_bad: 0,
        scans_decoded: decoded,
    })
}

/// The angle of `joint` in each JointState of `topic` that names it: (header stamp ns, rad).
pub(crate) fn joint_angles(
    messages: &[Logged<JointState>],
    files: &Files,
    topic: &str,
    joint: &str,
) -> Result<Vec<(i64, f64)>, SweepError> {
    if messages.is_empty() {
        return Err(missing(files, topic, JointState::TYPE_NAME));
    }
    let mut angles = Vec::with_capacity(messages.len());
    for logged in messages {
        let m = &logged.message;
        let Some(i) = m.name.iter().position(|n| n == joint) else {
            continue;
        };
        let Some(&angle) = m.position.get(i).filter(|a| a.is_finite()) else {
            return Err(SweepError::BadJointState {
                path: logged.path.clone(),
                topic: topic.into(),
                log_time_ns: logged.log_time_ns,
                reason: format!(
                    "joint {joint:?} is name {i} of {} but has no finite position ({} positions)",
                    m.name.len(),
                    m.position.len()
                ),
            });
        };
        angles.push((m.header.stamp.as_nanos(), angle));
    }
    if angles.is_empty() {
        let mut names: Vec<String> = messages
            .iter()
            .flat_map(|l| l.message.name.iter().cloned())
            .collect();
        names.sort();
        names.dedup();
        return Err(SweepError::NoJoint {
            files: files.clone(),
            topic: topic.into(),
            joint: joint.into(),
            names,
        });
    }
    Ok(angles)
}

/// The poses of `[fixed, laser]` from `/tf` and `/tf_static` (`(is_static, message)` pairs),
/// refused when no chain links them or when their motion's record misses every scan of
/// `scan_stamps_ns` (sorted).
pub(crate) fn tf_poses(
    messages: &[(bool, TfMessage)],
    files: &Files,
    [fixed, laser]: [&str; 2],
    scan_stamps_ns: &[i64],
    options: &SweepOptions,
) -> Result<TfPoses, SweepError> {
    if messages.is_empty() {
        return Err(missing(files, TF, TfMessage::TYPE_NAME));
    }
    let mut buffer = TransformBuffer::new(options.max_servo_gap_s);
    for (fixed_edge, message) in messages {
        buffer.insert(&message.transforms, *fixed_edge);
    }
    buffer.seal();
    let tf_error = |source| SweepError::Tf {
        files: files.clone(),
        source,
    };
    let poses = TfPoses::new(buffer, fixed, laser).map_err(tf_error)?;
    let (Some(&first), Some(&last)) = (scan_stamps_ns.first(), scan_stamps_ns.last()) else {
        return Ok(poses);
    };
    let overlaps = poses
        .span_ns()
        .is_none_or(|(from, to)| from <= last && to >= first);
    if !overlaps {
        // No scan has a pose: say why with the lookup of the first.
        poses.lookup(first).map_err(tf_error)?;
    }
    Ok(poses)
}
