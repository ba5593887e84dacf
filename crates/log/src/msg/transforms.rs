//! The rig's transforms as `geometry_msgs/msg/TransformStamped`, for `/tf` and `/tf_static`.
//!
//! A TransformStamped from `header.frame_id` (parent) to `child_frame_id` carries the child's
//! pose in the parent, T_parent←child: it maps child coordinates to parent coordinates. The
//! calibration stores the other direction for the camera (T_cam←rig), so the camera's entry
//! is its inverse; mixing the two up puts the camera behind the rig in every viewer. The
//! recorder and the processed-file writers both publish these, so they live with the message
//! types rather than with either.

use scanrig_core::contract::frames;
use scanrig_core::geometry::LaserPose;
use scanrig_core::rig::{RigToCamera, RigidTransform, ScannerMechanics};

use super::geometry_msgs::{Quaternion, Transform, TransformStamped, Vector3};
use super::std_msgs::Header;

/// `parent_from_child` (T_parent←child) as the message `parent` → `child` at `stamp_ns`.
pub fn transform_stamped(
    parent_from_child: &RigidTransform,
    stamp_ns: i64,
    parent: &str,
    child: &str,
) -> TransformStamped {
    let [x, y, z] = parent_from_child.translation_m;
    let [qx, qy, qz, qw] = parent_from_child.rotation_xyzw;
    TransformStamped {
        header: Header::new(stamp_ns, parent),
        child_frame_id: child.into(),
        transform: Transform {
            translation: Vector3 { x, y, z },
            rotation: Quaternion {
                x: qx,
                y: qy,
                z: qz,
                w: qw,
            },
        },
    }
}

/// `rig` → `laser` at tilt `tilt_rad`, for `/tf` once per servo sample or scan.
pub fn rig_to_laser(
    mechanics: &ScannerMechanics,
    tilt_rad: f64,
    stamp_ns: i64,
) -> TransformStamped {
    let pose = LaserPose::new(mechanics, tilt_rad).rig_from_laser();
    transform_stamped(&pose, stamp_ns, frames::RIG, frames::LASER)
}

/// `rig` → `camera_optical` from the extrinsics T_cam←rig (so the message holds T_rig←cam).
pub fn rig_to_camera(camera_from_rig: &RigToCamera, stamp_ns: i64) -> TransformStamped {
    transform_stamped(
        &camera_from_rig.inverse(),
        stamp_ns,
        frames::RIG,
        frames::CAMERA_OPTICAL,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Applies a message's transform to a child-frame point.
    fn apply(t: &TransformStamped, p: [f64; 3]) -> [f64; 3] {
        let q = t.transform.rotation;
        let v = t.transform.translation;
        RigidTransform {
            rotation_xyzw: [q.x, q.y, q.z, q.w],
            translation_m: [v.x, v.y, v.z],
        }
        .apply(p)
    }

    #[test]
    fn laser_entry_maps_a_laser_point_as_the_kinematics_do() {
        let mechanics = ScannerMechanics::nominal();
        let (tilt, rho, theta) = (0.3_f64, 2.0_f64, 0.4_f64);
        let t = rig_to_laser(&mechanics, tilt, 0);
        assert_eq!(
            (t.header.frame_id.as_str(), t.child_frame_id.as_str()),
            ("rig", "laser")
        );
        let in_laser = [rho * theta.cos(), rho * theta.sin(), 0.0];
        let expected = LaserPose::new(&mechanics, tilt).point_m(rho, theta);
        let mapped = apply(&t, in_laser);
        assert!(close(mapped, expected), "{mapped:?} {expected:?}");
    }

    fn close(a: [f64; 3], b: [f64; 3]) -> bool {
        a.iter().zip(b).all(|(x, y)| (x - y).abs() < 1e-12)
    }

    #[test]
    fn camera_entry_places_the_camera_where_it_is_mounted() {
        let t = rig_to_camera(&RigidTransform::nominal_camera_from_rig(), 9);
        assert_eq!(t.header, Header::new(9, "rig"));
        assert_eq!(t.child_frame_id, "camera_optical");
        // The optical centre is 0.10 m above the tilt axis; the optical axis is the rig's +x.
        assert!(close(apply(&t, [0.0; 3]), [0.0, 0.0, 0.10]));
        assert!(close(apply(&t, [0.0, 0.0, 2.0]), [2.0, 0.0, 0.10]));
    }
}
