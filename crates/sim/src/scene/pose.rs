//! Where a scene object sits: [`Pose`] as a scene file writes it (position and roll–pitch–yaw
//! in degrees, easy to type), and [`Frame`], the rotation matrix ray casting uses.

use serde::{Deserialize, Serialize};

use super::SceneError;
use super::error::check;
use scanrig_core::geometry::vec3::{self, Mat3, Vec3};
use scanrig_core::rig::RigidTransform;

/// A local frame in the scene (rig) frame: R = Rz(yaw)·Ry(pitch)·Rx(roll) (fixed axes x, y,
/// z, as ROS's roll–pitch–yaw), then the translation `position_m`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Pose {
    /// The local origin in the scene frame, metres.
    pub position_m: Vec3,
    /// Roll, pitch, yaw in degrees.
    pub rpy_deg: [f64; 3],
}

/// Roll–pitch–yaw that turns a flat object to face the rig, looking back along −x: local x
/// points right as the rig sees it (−y), local y up (+z), local z (the front) towards −x.
pub const FACING_RIG_RPY_DEG: [f64; 3] = [90.0, 0.0, -90.0];

impl Pose {
    /// A pose at `position_m` facing the rig ([`FACING_RIG_RPY_DEG`]).
    pub fn facing_rig(position_m: Vec3) -> Self {
        Pose {
            position_m,
            rpy_deg: FACING_RIG_RPY_DEG,
        }
    }

    /// An unrotated pose at `position_m` (local axes = scene axes).
    pub fn at(position_m: Vec3) -> Self {
        Pose {
            position_m,
            rpy_deg: [0.0; 3],
        }
    }

    /// R (rig←local), row-major.
    pub fn rotation_matrix(&self) -> Mat3 {
        let [roll, pitch, yaw] = self.rpy_deg.map(f64::to_radians);
        let (sr, cr) = roll.sin_cos();
        let (sp, cp) = pitch.sin_cos();
        let (sy, cy) = yaw.sin_cos();
        let rz = [[cy, -sy, 0.0], [sy, cy, 0.0], [0.0, 0.0, 1.0]];
        let ry = [[cp, 0.0, sp], [0.0, 1.0, 0.0], [-sp, 0.0, cp]];
        let rx = [[1.0, 0.0, 0.0], [0.0, cr, -sr], [0.0, sr, cr]];
        vec3::mat_mul(&rz, &vec3::mat_mul(&ry, &rx))
    }

    /// T_rig←local as `rig` stores transforms.
    pub fn to_transform(&self) -> RigidTransform {
        RigidTransform::from_rotation_matrix(&self.rotation_matrix(), self.position_m)
    }

    pub(crate) fn frame(&self) -> Frame {
        Frame {
            origin_m: self.position_m,
            rotation: self.rotation_matrix(),
        }
    }

    pub(crate) fn validate(&self) -> Result<(), SceneError> {
        check::finite("position_m", &self.position_m)?;
        check::finite("rpy_deg", &self.rpy_deg)
    }
}

/// A pose with its rotation evaluated once, for the many rays that meet it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Frame {
    pub(crate) origin_m: Vec3,
    /// rig←local.
    pub(crate) rotation: Mat3,
}

impl Frame {
    pub(crate) fn local_point(&self, p_m: Vec3) -> Vec3 {
        vec3::mat_t_vec(&self.rotation, vec3::sub(p_m, self.origin_m))
    }

    pub(crate) fn local_direction(&self, d: Vec3) -> Vec3 {
        vec3::mat_t_vec(&self.rotation, d)
    }

    pub(crate) fn scene_point(&self, p_local_m: Vec3) -> Vec3 {
        vec3::add(vec3::mat_vec(&self.rotation, p_local_m), self.origin_m)
    }

    /// Local axis `axis` (0 = x, 1 = y, 2 = z) in the scene frame.
    pub(crate) fn axis(&self, axis: usize) -> Vec3 {
        vec3::column(&self.rotation, axis)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use scanrig_core::geometry::vec3::distance;

    #[test]
    fn facing_rig_turns_the_front_towards_minus_x() {
        let f = Pose::facing_rig([3.0, 0.0, 0.0]).frame();
        assert!(distance(f.axis(0), [0.0, -1.0, 0.0]) < 1e-15);
        assert!(distance(f.axis(1), [0.0, 0.0, 1.0]) < 1e-15);
        assert!(distance(f.axis(2), [-1.0, 0.0, 0.0]) < 1e-15);
    }

    #[test]
    fn yaw_turns_about_z_and_frames_round_trip() {
        let pose = Pose {
            position_m: [1.0, 2.0, 3.0],
            rpy_deg: [0.0, 0.0, 90.0],
        };
        let f = pose.frame();
        assert!(distance(f.axis(0), [0.0, 1.0, 0.0]) < 1e-15);
        let p = [0.3, -0.2, 0.9];
        assert!(distance(f.local_point(f.scene_point(p)), p) < 1e-15);
        assert!(distance(pose.to_transform().apply(p), f.scene_point(p)) < 1e-12);
    }
}
