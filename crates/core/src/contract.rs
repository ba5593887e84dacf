//! The names of the data contract (`docs/architecture.md`, "Data contract"): topics, metadata
//! records and frame ids that the recorder, replay, the processors and the virtual rig must
//! spell the same way. One module owns them so a rename is one edit.

use std::path::PathBuf;

/// The topics of a raw recording.
pub mod topics {
    /// Every SCIP reply as read (authoritative).
    pub const SCIP: &str = "/urg/scip";
    /// Decoded scans for viewers.
    pub const SCAN: &str = "/urg/scan";
    /// TM1 exchanges.
    pub const CLOCK: &str = "/urg/clock";
    /// Every command sent to the servo controller.
    pub const SERVO_COMMAND: &str = "/servo/command";
    /// Polled servo positions.
    pub const SERVO_STATE: &str = "/servo/state";
    /// The tilt for viewers.
    pub const JOINT_STATES: &str = "/servo/joint_states";
    /// rig→laser per servo sample (raw recordings); the moving frames of processed files.
    pub const TF: &str = "/tf";
    /// Sweep start/end events.
    pub const SWEEP: &str = "/rig/sweep";
    /// Camera frames stored as `sensor_msgs/Image`.
    pub const CAMERA_RAW: &str = "/camera/image_raw";
    /// Camera frames stored as `sensor_msgs/CompressedImage` (PNG or JPEG).
    pub const CAMERA_COMPRESSED: &str = "/camera/image_raw/compressed";
    /// The camera's intrinsics beside its frames (`sensor_msgs/CameraInfo`), where a
    /// recording carries them.
    pub const CAMERA_INFO: &str = "/camera/camera_info";
}

/// The topics of a processed file (beside [`topics::TF`]).
pub mod processed_topics {
    /// One coloured `PointCloud2` per sweep.
    pub const POINTS: &str = "/sweep/points";
    /// Depth maps in the camera's rectified view.
    pub const DEPTH: &str = "/camera/depth";
    /// The rectified camera frame each depth map belongs to.
    pub const IMAGE_RECT: &str = "/camera/image_rect";
    /// The rectified camera's intrinsics.
    pub const CAMERA_INFO: &str = super::topics::CAMERA_INFO;
    /// The fixed frames (rig→camera).
    pub const TF_STATIC: &str = "/tf_static";
    /// The moving frames.
    pub const TF: &str = super::topics::TF;
}

/// The metadata records scanrig writes.
pub mod metadata {
    /// Tool version, start time, host, rig config, operator note, clock base.
    pub const RECORDING: &str = "scanrig.recording";
    /// The URG's VV/PP/II fields.
    pub const URG: &str = "scanrig.urg";
    /// Messages the recorder dropped, per topic (`topic` → count as decimal text).
    pub const DROPS: &str = "scanrig.drops";
    /// Stretches where a device fell silent during recording (`NNN.device` → `from_ns to_ns reason`).
    pub const GAPS: &str = "scanrig.gaps";
    /// Inputs, calibration and parameters of a processed file.
    pub const PROVENANCE: &str = "scanrig.provenance";
    /// What `scanrig filter` kept of which inputs (by SHA-256).
    pub const FILTER: &str = "scanrig.filter";
}

/// The frame ids (`docs/architecture.md`, "Frames and geometry").
pub mod frames {
    /// Origin on the tilt axis; x forward, y left, z up.
    pub const RIG: &str = "rig";
    /// The scan plane at the current tilt, origin at the mirror centre.
    pub const LASER: &str = "laser";
    /// The camera: z forward, x right, y down.
    pub const CAMERA_OPTICAL: &str = "camera_optical";
}

/// The directory of the virtual rig's stable device paths: `$XDG_RUNTIME_DIR/scanrig-sim/`,
/// else `scanrig-sim/` in the temp dir. The recorder resolves `sim:` device names there.
pub fn virtual_rig_dir() -> PathBuf {
    std::env::var_os("XDG_RUNTIME_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(std::env::temp_dir)
        .join("scanrig-sim")
}
