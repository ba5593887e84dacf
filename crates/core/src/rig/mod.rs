//! The rig's parameters as types, and the calibration file that stores them.
//!
//! * [`CameraModel`]: raw-image intrinsics (pinhole + Brown–Conrady "plumb_bob") and the
//!   camera clock offset; [`CameraModel::project`], [`CameraModel::undistort_normalized`].
//! * [`RigToCamera`] (a [`RigidTransform`]): the extrinsics T_cam←rig, `p_cam = R·p_rig + t`.
//! * [`ScannerMechanics`]: the laser's lever arm and the servo pulse↔tilt model.
//! * [`PaperModel`]: the paper's eq. 4–5 per-axis model, to reproduce its numbers.
//! * [`Estimation`]: how a section was estimated (method, inputs by SHA-256, residuals, σ).
//! * [`Calibration`]: all of the above; TOML via [`Calibration::load`] / [`Calibration::save`].
//!
//! Cameras also import from and export to ROS `camera_info` YAML
//! ([`CameraModel::from_ros_yaml`]; a `sensor_msgs/CameraInfo` message's parts:
//! [`CameraModel::from_camera_info`]) and OpenCV `FileStorage` YAML
//! ([`CameraModel::from_opencv_yaml`]).
//!
//! Every value that comes from a file is validated, and every error names the field (and the
//! file): see [`Error`].

mod calibration;
mod camera;
mod check;
mod error;
mod estimation;
mod file;
mod io;
mod opencv_yaml;
mod paper;
mod ros_intrinsics;
mod ros_yaml;
mod scanner;
mod transform;
mod yaml;

pub use calibration::{Calibration, PartialCalibration};
pub use camera::{CameraModel, DistortionModel, RadialFold};
pub use error::{Error, ErrorKind};
pub use estimation::{Estimation, InputFile, Residuals, Section, pose_std_dev, rfc3339_utc};
pub use file::FORMAT_VERSION;
pub use io::write_file_atomic;
pub use paper::PaperModel;
pub use scanner::{
    CENTRE_PULSE_US, MAX_PULSE_QUARTER_US, ScannerMechanics, play_us, quarter_us_to_us,
    us_to_quarter_us,
};
pub use transform::{
    NOMINAL_CAMERA_CENTRE_IN_RIG_M, QUATERNION_NORM_TOLERANCE, RigToCamera, RigidTransform,
};
