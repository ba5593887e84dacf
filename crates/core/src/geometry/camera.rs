//! Rig-frame points seen by the camera: T_cam←rig from [`RigidTransform`], then the lens
//! model of [`CameraModel::project`]. Thin wrappers; the maths lives in `rig`.

use super::vec3::Vec3;
use crate::rig::{Calibration, CameraModel, RigToCamera};

/// A camera as mounted on the rig: its intrinsics and T_cam←rig.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RigCamera {
    pub model: CameraModel,
    pub camera_from_rig: RigToCamera,
}

impl RigCamera {
    /// The camera of a calibration (intrinsics and extrinsics).
    pub fn from_calibration(calibration: &Calibration) -> Self {
        RigCamera {
            model: calibration.camera,
            camera_from_rig: calibration.camera_from_rig,
        }
    }

    /// A rig-frame point in `camera_optical`.
    pub fn to_camera(&self, p_rig_m: Vec3) -> Vec3 {
        self.camera_from_rig.apply(p_rig_m)
    }

    /// Raw-image pixel of a rig-frame point; `None` behind the camera or past the lens
    /// model's fold. The pixel may be outside the image: see [`Self::project_into_image`].
    pub fn project(&self, p_rig_m: Vec3) -> Option<[f64; 2]> {
        self.model.project(self.to_camera(p_rig_m))
    }

    /// [`Self::project`], kept only if the pixel falls on the image.
    pub fn project_into_image(&self, p_rig_m: Vec3) -> Option<[f64; 2]> {
        self.project(p_rig_m).filter(|&uv| self.contains_pixel(uv))
    }

    /// Whether (u, v) lies on the sensor; pixel centres are at integers (OpenCV), so the
    /// image spans −0.5 … size − 0.5.
    pub fn contains_pixel(&self, [u, v]: [f64; 2]) -> bool {
        let inside = |x: f64, size: u32| (-0.5..f64::from(size) - 0.5).contains(&x);
        inside(u, self.model.width) && inside(v, self.model.height)
    }

    /// The optical centre in the rig frame (where sight lines start).
    pub fn centre_in_rig_m(&self) -> Vec3 {
        self.camera_from_rig.inverse().translation_m
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::vec3::distance;
    use crate::rig::NOMINAL_CAMERA_CENTRE_IN_RIG_M;

    #[test]
    fn nominal_camera_sees_a_point_ahead_at_its_principal_point() {
        let cam = RigCamera::from_calibration(&Calibration::nominal());
        let uv = cam.project_into_image([2.0, 0.0, 0.10]).expect("ahead");
        assert!((uv[0] - cam.model.cx).abs() < 1e-9 && (uv[1] - cam.model.cy).abs() < 1e-9);
        assert!(distance(cam.centre_in_rig_m(), NOMINAL_CAMERA_CENTRE_IN_RIG_M) < 1e-12);
    }

    #[test]
    fn left_and_up_in_the_rig_are_left_and_up_in_the_image() {
        let cam = RigCamera::from_calibration(&Calibration::nominal());
        let [u, v] = cam.project([2.0, 0.3, 0.4]).expect("ahead");
        assert!(u < cam.model.cx && v < cam.model.cy);
    }

    #[test]
    fn points_behind_or_beside_the_image_are_not_in_it() {
        let cam = RigCamera::from_calibration(&Calibration::nominal());
        assert_eq!(cam.project([-2.0, 0.0, 0.1]), None);
        assert!(cam.project([1.0, 1.5, 0.1]).is_some());
        assert_eq!(cam.project_into_image([1.0, 1.5, 0.1]), None);
        assert!(cam.contains_pixel([-0.5, 0.0]) && !cam.contains_pixel([751.5, 0.0]));
    }
}
