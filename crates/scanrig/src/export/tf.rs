//! Rig transforms as `geometry_msgs/msg/TransformStamped`, for `/tf_static` and `/tf`.
//!
//! A TransformStamped from `header.frame_id` (parent) to `child_frame_id` carries the child's
//! pose in the parent, T_parent←child: it maps child coordinates to parent coordinates. The
//! calibration stores the other direction for the camera (T_cam←rig), so the camera's entry
//! is its inverse; mixing the two up puts the camera behind the rig in every viewer.

use scanrig_core::contract::frames;
use scanrig_core::rig::RigToCamera;
use scanrig_log::msg::geometry_msgs::TransformStamped;
use scanrig_log::msg::transforms::transform_stamped;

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
    use scanrig_core::rig::RigidTransform;
    use scanrig_log::msg::std_msgs::Header;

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
