//! The camera model as `sensor_msgs/msg/CameraInfo` (`/camera/camera_info`).
//!
//! ROS reads a CameraInfo as: D and K describe the raw image, R rectifies it (identity for a
//! monocular camera), P projects into the rectified image. scanrig's rectified image keeps
//! the raw intrinsics, so P = [K | 0] ([`CameraModel::projection_matrix`]) and
//! `/camera/image_rect` is exactly the image P describes.

use scanrig_core::contract::frames;
use scanrig_core::rig::CameraModel;
use scanrig_log::msg::sensor_msgs::{CameraInfo, RegionOfInterest};
use scanrig_log::msg::std_msgs::Header;

const IDENTITY_3X3: [f64; 9] = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0];

/// The message for `model`, frame `camera_optical`, stamped `stamp_ns` (host base).
///
/// Binning 0 and an all-zero ROI are ROS's "full resolution, whole image".
pub fn camera_info(model: &CameraModel, stamp_ns: i64) -> CameraInfo {
    CameraInfo {
        header: Header::new(stamp_ns, frames::CAMERA_OPTICAL),
        height: model.height,
        width: model.width,
        distortion_model: model.model.name().into(),
        d: model.distortion.to_vec(),
        k: flatten(model.k_matrix()),
        r: IDENTITY_3X3,
        p: flatten(model.projection_matrix()),
        binning_x: 0,
        binning_y: 0,
        roi: RegionOfInterest::default(),
    }
}

/// Row-major flattening of a fixed-size matrix into ROS's fixed arrays.
fn flatten<const R: usize, const C: usize, const N: usize>(m: [[f64; C]; R]) -> [f64; N] {
    let mut out = [0.0; N];
    for (o, v) in out.iter_mut().zip(m.iter().flatten()) {
        *o = *v;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nominal_camera_gives_plumb_bob_k_identity_r_and_k0_p() {
        let info = camera_info(&CameraModel::nominal(), 5);
        assert_eq!(info.header, Header::new(5, "camera_optical"));
        assert_eq!((info.width, info.height), (752, 480));
        assert_eq!(info.distortion_model, "plumb_bob");
        assert_eq!(info.d, [-0.21, 0.08, 0.0007, -0.0004, -0.012]);
        assert_eq!(
            info.k,
            [585.0, 0.0, 371.3, 0.0, 583.2, 244.9, 0.0, 0.0, 1.0]
        );
        assert_eq!(info.r, IDENTITY_3X3);
        assert_eq!(
            info.p,
            [
                585.0, 0.0, 371.3, 0.0, 0.0, 583.2, 244.9, 0.0, 0.0, 0.0, 1.0, 0.0
            ]
        );
    }
}
