//! Replay: raw SCIP frames + the servo record + the clock model into timed 3D sweeps; or the
//! records a ROS driver leaves (`sensor_msgs/LaserScan`, a `JointState` joint or `/tf`),
//! through the same sweep builder ([`source`]).
//!
//! [`reconstruct`] takes a recording ([`LogReader`](scanrig_log::LogReader)) and a
//! [`Calibration`](scanrig_core::rig::Calibration) and returns a
//! [`Reconstruction`]: one [`Sweep`] per sweep of the nodding scanner, each holding the
//! [`OrganizedSweep`] every later stage (fusion, export) takes. For custom parallelism,
//! [`Replay::prepare`] once and [`Replay::build`] each sweep (from any thread); to hold no
//! more than a sweep's scans, [`Replay::prepare_streamed`] keeps only their headers and
//! [`Replay::build_from`] takes each sweep's frames as the recording is read again.
//!
//! The steps, one module each:
//!
//! * `frames`: `/urg/scip` decoded again with `Reply::parse` — the raw frames are
//!   authoritative, `/urg/scan` is never read; bad frames are counted, PP is kept
//!   (`params`: from the `scanrig.urg` metadata when no PP reply was recorded).
//! * `timing`: step 0 of every scan on the host base through the offline clock, placed
//!   between the sensor's 1 ms ticks by the regularity of the mirror; the period measured.
//! * `tilt`: the tilt at each beam's own time from the servo polls and the calibration's
//!   servo model (with its lag).
//! * `split`: sweep boundaries from `/rig/sweep`, or from the servo's reversals.
//! * `ros`, `scans`, `pose`, [`tf_buffer`]: the LaserScan, JointState and `/tf` sources: the
//!   rows of either laser record, the pose of either tilt record, the time-interpolating
//!   transform buffer.
//! * [`filter`]: error codes, range limits, veiling points at depth edges.
//! * `build`: per-beam kinematics through [`scanrig_core::geometry::LaserPose`] into the organized
//!   grid; `voxel`: an optional downsampled copy.
//!
//! Options and their defaults: [`SweepOptions`].

mod build;
mod cloud;
pub mod command;
pub mod filter;
mod frames;
mod options;
mod params;
mod pose;
mod raw;
mod replay;
mod ros;
mod scans;
mod search;
pub mod source;
mod split;
mod suggest;
pub mod tf_buffer;
mod tilt;
mod timing;
mod voxel;

use std::fmt;
use std::path::PathBuf;

pub use build::{BeamCounts, RawBeam, RawSweep, Sweep};
pub use cloud::OrganizedSweep;
pub use options::{RangeNoise, SplitSource, SweepOptions, VeilFilter};
pub use raw::RawRecording;
pub use replay::{Reconstruction, Replay, clock_sample, reconstruct};
pub use source::{LaserSource, TiltSource};
pub use split::SweepSpan;
pub use suggest::suggested_flags;
pub use timing::ClockSource;

/// The topics replay reads.
pub mod topics {
    pub use scanrig_core::contract::topics::{CLOCK, SCIP, SERVO_STATE, SWEEP};
}

/// The files of a recording, for messages.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Files(pub Vec<PathBuf>);

impl fmt::Display for Files {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let names: Vec<String> = self.0.iter().map(|p| p.display().to_string()).collect();
        f.write_str(&names.join(", "))
    }
}

/// Why a recording cannot be replayed. Every variant names the files and what is missing.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum SweepError {
    #[error(transparent)]
    Log(#[from] scanrig_log::LogError),
    #[error("calibration: {0}")]
    Calibration(scanrig_core::rig::Error),
    #[error(
        "{files}: no {} messages: the raw laser record is missing (replay never uses /urg/scan)",
        topics::SCIP
    )]
    NoScipFrames { files: Files },
    #[error(
        "{files}: {} holds {frames} frames ({bad} undecodable) but no scan of an MD/MS/ME stream",
        topics::SCIP
    )]
    NoScans {
        files: Files,
        frames: usize,
        bad: usize,
    },
    #[error(
        "{files}: the sensor's geometry is unknown: no PP reply in {} and no `parameters.*` keys in the {} metadata",
        topics::SCIP,
        scanrig_core::contract::metadata::URG
    )]
    NoParameters { files: Files },
    #[error("{}: {} metadata: {source}", path.display(), scanrig_core::contract::metadata::URG)]
    BadParameters {
        path: PathBuf,
        source: params::MetadataError,
    },
    #[error("{files}: {}: {source}", topics::CLOCK)]
    Clock {
        files: Files,
        source: scanrig_core::clock::ClockError,
    },
    #[error(
        "{files}: no {} messages{}: the tilt of the scans cannot be known",
        topics::SERVO_STATE,
        channel.map_or(String::new(), |c| format!(" for channel {c}"))
    )]
    NoServoRecord { files: Files, channel: Option<u8> },
    #[error(
        "{files}: {} holds channels {channels:?}: say which is the tilt servo (SweepOptions::servo_channel)",
        topics::SERVO_STATE
    )]
    AmbiguousServoChannel { files: Files, channels: Vec<u8> },
    #[error(
        "{files}: no {expected} messages on {topic}; the files hold: {}",
        if present.is_empty() { "no topics".to_owned() } else { present.join(", ") }
    )]
    MissingTopic {
        files: Files,
        topic: String,
        expected: &'static str,
        present: Vec<String>,
    },
    #[error(
        "{files}: no JointState on {topic} names joint {joint:?} (the joints named: {})",
        names.join(", ")
    )]
    NoJoint {
        files: Files,
        topic: String,
        joint: String,
        names: Vec<String>,
    },
    #[error("{}: {topic} at log time {log_time_ns} ns: {reason}", path.display())]
    BadJointState {
        path: PathBuf,
        topic: String,
        log_time_ns: u64,
        reason: String,
    },
    #[error("{files}: /tf, /tf_static: {source}")]
    Tf {
        files: Files,
        source: tf_buffer::TfError,
    },
    #[error(
        "{files}: {} frame {ordinal} (sequence {sequence}) no longer holds the scan it held when the recording was first read: the files changed while being processed",
        topics::SCIP
    )]
    ScanChanged {
        files: Files,
        ordinal: usize,
        sequence: u64,
    },
}
