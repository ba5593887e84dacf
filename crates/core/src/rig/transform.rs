//! Rigid transforms between frames, stored as the calibration file stores them: a unit
//! quaternion (x, y, z, w — ROS order) and a translation in metres.
//!
//! Naming follows the target←source convention: `T_cam←rig` maps a point given in `rig` to
//! the same point in `camera_optical`, `p_cam = R·p_rig + t`.

use serde::{Deserialize, Serialize};

use super::{Error, check};

/// How far a stored quaternion's norm may be from 1. Files hold 17 significant digits, so a
/// well-written file is off by ~1e-16; anything past this is a typo or an unnormalised value.
pub const QUATERNION_NORM_TOLERANCE: f64 = 1e-6;

/// A rotation followed by a translation: `p_target = R·p_source + t`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RigidTransform {
    /// Unit quaternion (x, y, z, w) of R.
    pub rotation_xyzw: [f64; 4],
    /// t, metres, in the target frame.
    pub translation_m: [f64; 3],
}

/// T_cam←rig, the extrinsic calibration: `p_cam = R·p_rig + t`. Its [`RigidTransform::inverse`]
/// is T_rig←cam (the camera's pose in the rig frame).
pub type RigToCamera = RigidTransform;

/// Where the nominal camera's optical centre sits in the rig frame: on top of the tilt axis,
/// 0.10 m above it (x forward, y left, z up).
pub const NOMINAL_CAMERA_CENTRE_IN_RIG_M: [f64; 3] = [0.0, 0.0, 0.10];

impl RigidTransform {
    /// The transform that changes nothing.
    pub const IDENTITY: RigidTransform = RigidTransform {
        rotation_xyzw: [0.0, 0.0, 0.0, 1.0],
        translation_m: [0.0, 0.0, 0.0],
    };

    /// The nominal T_cam←rig: the camera looks along the rig's +x with its image upright
    /// (z_cam = +x_rig, x_cam = −y_rig, y_cam = −z_rig), its centre at
    /// [`NOMINAL_CAMERA_CENTRE_IN_RIG_M`]; so t = −R·c = (0, 0.10, 0) and the quaternion is
    /// (0.5, −0.5, 0.5, 0.5).
    pub fn nominal_camera_from_rig() -> RigToCamera {
        let r = [[0.0, -1.0, 0.0], [0.0, 0.0, -1.0], [1.0, 0.0, 0.0]];
        // 0 − v rather than −v, so the file says 0.0 and not -0.0.
        let t = mat_vec(&r, NOMINAL_CAMERA_CENTRE_IN_RIG_M).map(|v| 0.0 - v);
        RigidTransform::from_rotation_matrix(&r, t)
    }

    /// Builds a transform from a rotation matrix (row-major; must be orthonormal with
    /// determinant +1, as a solver's output is) and a translation. The quaternion is
    /// normalised and has w ≥ 0, so equal rotations give equal files.
    pub fn from_rotation_matrix(r: &[[f64; 3]; 3], translation_m: [f64; 3]) -> Self {
        // Shepperd's method: divide by the largest of the four candidates for stability.
        let trace = r[0][0] + r[1][1] + r[2][2];
        let q = if trace > 0.0 {
            let s = 2.0 * (1.0 + trace).sqrt();
            [
                (r[2][1] - r[1][2]) / s,
                (r[0][2] - r[2][0]) / s,
                (r[1][0] - r[0][1]) / s,
                s / 4.0,
            ]
        } else if r[0][0] > r[1][1] && r[0][0] > r[2][2] {
            let s = 2.0 * (1.0 + r[0][0] - r[1][1] - r[2][2]).sqrt();
            [
                s / 4.0,
                (r[0][1] + r[1][0]) / s,
                (r[0][2] + r[2][0]) / s,
                (r[2][1] - r[1][2]) / s,
            ]
        } else if r[1][1] > r[2][2] {
            let s = 2.0 * (1.0 + r[1][1] - r[0][0] - r[2][2]).sqrt();
            [
                (r[0][1] + r[1][0]) / s,
                s / 4.0,
                (r[1][2] + r[2][1]) / s,
                (r[0][2] - r[2][0]) / s,
            ]
        } else {
            let s = 2.0 * (1.0 + r[2][2] - r[0][0] - r[1][1]).sqrt();
            [
                (r[0][2] + r[2][0]) / s,
                (r[1][2] + r[2][1]) / s,
                s / 4.0,
                (r[1][0] - r[0][1]) / s,
            ]
        };
        RigidTransform {
            rotation_xyzw: canonical_unit(q),
            translation_m,
        }
    }

    /// R as a row-major 3×3 matrix.
    pub fn rotation_matrix(&self) -> [[f64; 3]; 3] {
        let [x, y, z, w] = self.rotation_xyzw;
        [
            [
                1.0 - 2.0 * (y * y + z * z),
                2.0 * (x * y - z * w),
                2.0 * (x * z + y * w),
            ],
            [
                2.0 * (x * y + z * w),
                1.0 - 2.0 * (x * x + z * z),
                2.0 * (y * z - x * w),
            ],
            [
                2.0 * (x * z - y * w),
                2.0 * (y * z + x * w),
                1.0 - 2.0 * (x * x + y * y),
            ],
        ]
    }

    /// The rotation as nalgebra's, for solvers that parametrise it.
    pub fn rotation(&self) -> nalgebra::Rotation3<f64> {
        let r = self.rotation_matrix();
        nalgebra::Rotation3::from_matrix_unchecked(nalgebra::Matrix3::from_fn(|i, j| r[i][j]))
    }

    /// Builds a transform from nalgebra's rotation (a solver's) and a translation.
    pub fn from_rotation(r: &nalgebra::Rotation3<f64>, translation_m: [f64; 3]) -> Self {
        let m = r.matrix();
        let rows = std::array::from_fn(|i| std::array::from_fn(|j| m[(i, j)]));
        Self::from_rotation_matrix(&rows, translation_m)
    }

    /// Maps a point from the source frame to the target frame: R·p + t.
    pub fn apply(&self, p: [f64; 3]) -> [f64; 3] {
        let rp = mat_vec(&self.rotation_matrix(), p);
        let t = self.translation_m;
        [rp[0] + t[0], rp[1] + t[1], rp[2] + t[2]]
    }

    /// The transform back: T_source←target, `p = Rᵀ·(p' − t)`.
    pub fn inverse(&self) -> Self {
        let [x, y, z, w] = self.rotation_xyzw;
        let conjugate = RigidTransform {
            rotation_xyzw: [-x, -y, -z, w],
            translation_m: [0.0; 3],
        };
        let t = conjugate.apply(self.translation_m);
        RigidTransform {
            rotation_xyzw: canonical_unit(conjugate.rotation_xyzw),
            translation_m: [-t[0], -t[1], -t[2]],
        }
    }

    /// `self ∘ first`: applies `first`, then `self` (T_a←c = T_a←b ∘ T_b←c).
    pub fn compose(&self, first: &RigidTransform) -> Self {
        let [ax, ay, az, aw] = self.rotation_xyzw;
        let [bx, by, bz, bw] = first.rotation_xyzw;
        let q = [
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
            aw * bw - ax * bx - ay * by - az * bz,
        ];
        RigidTransform {
            rotation_xyzw: canonical_unit(q),
            translation_m: self.apply(first.translation_m),
        }
    }

    /// Rejects non-finite values and quaternions whose norm is not 1 within
    /// [`QUATERNION_NORM_TOLERANCE`].
    pub fn validate(&self) -> Result<(), Error> {
        check::all_finite("rotation_xyzw", &self.rotation_xyzw)?;
        check::all_finite("translation_m", &self.translation_m)?;
        let norm = self.rotation_xyzw.iter().map(|c| c * c).sum::<f64>().sqrt();
        if (norm - 1.0).abs() > QUATERNION_NORM_TOLERANCE {
            return Err(Error::field(
                "rotation_xyzw",
                format!(
                    "quaternion must have unit norm (within {QUATERNION_NORM_TOLERANCE}), \
                     got norm {norm}"
                ),
            ));
        }
        Ok(())
    }
}

/// Normalises a quaternion and picks the sign with w ≥ 0 (q and −q are the same rotation).
fn canonical_unit(q: [f64; 4]) -> [f64; 4] {
    let norm = q.iter().map(|c| c * c).sum::<f64>().sqrt();
    let sign = if q[3] < 0.0 { -1.0 } else { 1.0 };
    q.map(|c| sign * c / norm)
}

fn mat_vec(m: &[[f64; 3]; 3], v: [f64; 3]) -> [f64; 3] {
    m.map(|row| row[0] * v[0] + row[1] * v[1] + row[2] * v[2])
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn close(a: [f64; 3], b: [f64; 3], tol: f64) -> bool {
        a.iter().zip(b).all(|(x, y)| (x - y).abs() < tol)
    }

    fn arb_transform() -> impl Strategy<Value = RigidTransform> {
        (
            prop::array::uniform4(-1.0f64..1.0),
            prop::array::uniform3(-5.0f64..5.0),
        )
            .prop_filter("quaternion away from zero", |(q, _)| {
                q.iter().map(|c| c * c).sum::<f64>() > 0.01
            })
            .prop_map(|(q, t)| RigidTransform {
                rotation_xyzw: canonical_unit(q),
                translation_m: t,
            })
    }

    #[test]
    fn nominal_camera_looks_along_rig_x_with_image_upright() {
        let t = RigidTransform::nominal_camera_from_rig();
        assert_eq!(t.rotation_xyzw, [0.5, -0.5, 0.5, 0.5]);
        assert_eq!(
            t.translation_m.map(f64::to_bits),
            [0.0, 0.10, 0.0].map(f64::to_bits)
        );
        // A point 2 m ahead at camera height is on the optical axis.
        assert!(close(t.apply([2.0, 0.0, 0.10]), [0.0, 0.0, 2.0], 1e-12));
        // Left in the rig is −x in the image, up in the rig is −y in the image.
        assert!(close(t.apply([2.0, 1.0, 0.10]), [-1.0, 0.0, 2.0], 1e-12));
        assert!(close(t.apply([2.0, 0.0, 1.10]), [0.0, -1.0, 2.0], 1e-12));
        assert!(close(
            t.inverse().translation_m,
            NOMINAL_CAMERA_CENTRE_IN_RIG_M,
            1e-12
        ));
        assert!(t.validate().is_ok());
    }

    #[test]
    fn non_unit_quaternion_is_rejected_by_name() {
        let t = RigidTransform {
            rotation_xyzw: [0.0, 0.0, 0.0, 1.00001],
            ..RigidTransform::IDENTITY
        };
        let e = t.validate().expect_err("norm");
        assert_eq!(e.field_path(), Some("rotation_xyzw"));
        let t = RigidTransform {
            translation_m: [0.0, f64::NAN, 0.0],
            ..RigidTransform::IDENTITY
        };
        assert_eq!(
            t.validate().expect_err("nan").field_path(),
            Some("translation_m[1]")
        );
    }

    proptest! {
        #[test]
        fn inverse_undoes_apply(t in arb_transform(), p in prop::array::uniform3(-10.0f64..10.0)) {
            prop_assert!(close(t.inverse().apply(t.apply(p)), p, 1e-9));
        }

        #[test]
        fn matrix_round_trips_through_quaternion(t in arb_transform()) {
            let back = RigidTransform::from_rotation_matrix(&t.rotation_matrix(), t.translation_m);
            for (a, b) in back.rotation_xyzw.iter().zip(t.rotation_xyzw) {
                prop_assert!((a - b).abs() < 1e-9);
            }
        }

        #[test]
        fn compose_is_apply_twice(
            a in arb_transform(), b in arb_transform(), p in prop::array::uniform3(-10.0f64..10.0),
        ) {
            prop_assert!(close(a.compose(&b).apply(p), a.apply(b.apply(p)), 1e-9));
        }
    }
}
