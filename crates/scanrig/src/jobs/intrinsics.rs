//! Where a job's camera intrinsics come from: the calibration file's `[camera]`, or — for a
//! file that leaves it out — the recording's `sensor_msgs/CameraInfo`, as a ROS camera driver
//! publishes it beside its images (`image_transport`'s convention: `camera_info` in the image
//! topic's namespace, e.g. `/usb_cam/camera_info` for `/usb_cam/image_raw` and
//! `/usb_cam/image_raw/compressed`; scanrig's own `/camera/camera_info`). The first message
//! on that topic is read; nothing else is guessed.

use std::path::{Path, PathBuf};

use scanrig_core::contract::topics::CAMERA_INFO;
use scanrig_core::rig::{Calibration, CameraModel, PartialCalibration};
use scanrig_log::msg::RosMessage;
use scanrig_log::msg::sensor_msgs::CameraInfo;
use scanrig_log::{Filter, LogError, LogReader};
use scanrig_sweep::Files;

/// Where the intrinsics in use came from: the `--json` reports' `intrinsics` and the
/// provenance's.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum IntrinsicsSource {
    /// The calibration file's `[camera]`.
    CalibrationFile,
    /// The first `sensor_msgs/msg/CameraInfo` on `topic`.
    CameraInfo { topic: String },
}

impl std::fmt::Display for IntrinsicsSource {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            IntrinsicsSource::CalibrationFile => f.write_str("the calibration file's [camera]"),
            IntrinsicsSource::CameraInfo { topic } => {
                write!(f, "the recording's {} on {topic}", CameraInfo::TYPE_NAME)
            }
        }
    }
}

/// Why there are no intrinsics.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum IntrinsicsError {
    #[error(transparent)]
    Log(#[from] LogError),
    #[error(
        "{}: no [camera] section, and {files} hold no {} on {topic}: give the raw-image \
         intrinsics in the calibration file's [camera], or record the camera driver's \
         camera_info",
        calibration.display(),
        CameraInfo::TYPE_NAME
    )]
    Missing {
        calibration: PathBuf,
        files: Files,
        topic: String,
    },
    #[error("{}: {topic} at log time {log_time_ns} ns: {source}", path.display())]
    BadCameraInfo {
        path: PathBuf,
        topic: String,
        log_time_ns: u64,
        source: Box<scanrig_core::rig::Error>,
    },
}

/// The `camera_info` topic beside `image_topic` (scanrig's own without one).
pub fn camera_info_topic(image_topic: Option<&str>) -> String {
    let Some(image) = image_topic else {
        return CAMERA_INFO.to_string();
    };
    let image = image.strip_suffix("/compressed").unwrap_or(image);
    match image.rsplit_once('/') {
        Some((namespace, _)) => format!("{namespace}/camera_info"),
        None => "camera_info".to_string(),
    }
}

/// `file`'s calibration with intrinsics: its own `[camera]`, else the first CameraInfo
/// beside `image_topic` ([`camera_info_topic`]) in the recording of `inputs` (only then
/// opened); `calibration` names the file in errors.
pub fn resolve<P: AsRef<Path>>(
    file: PartialCalibration,
    calibration: &Path,
    inputs: &[P],
    image_topic: Option<&str>,
) -> Result<(Calibration, IntrinsicsSource), IntrinsicsError> {
    if let Some(camera) = file.camera {
        return Ok((file.with_camera(camera), IntrinsicsSource::CalibrationFile));
    }
    let reader = LogReader::open(inputs)?;
    let reader = &reader;
    let topic = camera_info_topic(image_topic);
    let camera = recorded(reader, &topic)?.ok_or_else(|| IntrinsicsError::Missing {
        calibration: calibration.to_path_buf(),
        files: Files(reader.paths()),
        topic: topic.clone(),
    })?;
    Ok((
        file.with_camera(camera),
        IntrinsicsSource::CameraInfo { topic },
    ))
}

/// The intrinsics of the first CameraInfo on `topic`, if there is one.
fn recorded(reader: &LogReader, topic: &str) -> Result<Option<CameraModel>, IntrinsicsError> {
    let Some(message) = reader.messages(&Filter::topics([topic])).next() else {
        return Ok(None);
    };
    let message = message?;
    let info: CameraInfo = message.decode()?;
    CameraModel::from_camera_info(
        info.width,
        info.height,
        &info.distortion_model,
        &info.k,
        &info.d,
    )
    .map(Some)
    .map_err(|source| IntrinsicsError::BadCameraInfo {
        path: message.path.to_path_buf(),
        topic: topic.to_string(),
        log_time_ns: message.log_time_ns,
        source: Box::new(source),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn camera_info_sits_beside_the_image_topic() {
        assert_eq!(camera_info_topic(None), "/camera/camera_info");
        assert_eq!(
            camera_info_topic(Some("/usb_cam/image_raw")),
            "/usb_cam/camera_info"
        );
        assert_eq!(
            camera_info_topic(Some("/front/camera/image_raw/compressed")),
            "/front/camera/camera_info"
        );
        assert_eq!(camera_info_topic(Some("image")), "camera_info");
    }
}
