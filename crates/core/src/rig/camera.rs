//! The camera's intrinsics: pinhole K plus Brown–Conrady distortion ("plumb_bob", the model of
//! Bouguet's toolbox, OpenCV and ROS), for the raw (unrectified) image.
//!
//! Coordinates: `camera_optical` (z forward, x right, y down, metres); *normalized* image
//! coordinates are (x/z, y/z) before (`undistorted`) or after (`distorted`) the lens model;
//! pixels are (u, v) with the origin at the centre of the top-left pixel, as OpenCV does.

use std::cmp::Ordering;

use serde::{Deserialize, Serialize};

use super::{Error, check};

/// The lens distortion model. Only `plumb_bob` exists today; the field is in the file so a
/// later model is an explicit change, not a silent reinterpretation of five numbers.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum DistortionModel {
    /// Radial k1, k2, k3 and tangential p1, p2 (OpenCV's first five coefficients).
    #[default]
    #[serde(rename = "plumb_bob")]
    PlumbBob,
}

impl DistortionModel {
    /// The name used by ROS `distortion_model` and by the calibration file.
    pub fn name(self) -> &'static str {
        match self {
            DistortionModel::PlumbBob => "plumb_bob",
        }
    }
}

/// Intrinsics of the raw camera image, and its clock offset.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraModel {
    /// Image width in pixels.
    pub width: u32,
    /// Image height in pixels.
    pub height: u32,
    pub model: DistortionModel,
    /// Focal length along x, in pixels.
    pub fx: f64,
    /// Focal length along y, in pixels.
    pub fy: f64,
    /// Principal point x, in pixels.
    pub cx: f64,
    /// Principal point y, in pixels.
    pub cy: f64,
    /// k1, k2, p1, p2, k3 (OpenCV order).
    pub distortion: [f64; 5],
    /// Camera clock minus host clock, seconds: a capture stamp `t_cam` happened at host time
    /// `t_cam - time_offset_s`.
    pub time_offset_s: f64,
}

/// Where a [`CameraModel`]'s radial polynomial turns back ([`CameraModel::radial_fold`]).
///
/// Brown–Conrady polynomials turn back beyond some radius (the nominal lens's k3 < 0 does so
/// near 60° off axis), and a point past the turn would land at a wrong pixel inside the
/// image; [`CameraModel::project`] refuses such points instead. Exact: d(r·radial)/dr =
/// g(r²) with g(s) = 1 + 3k1·s + 5k2·s² + 7k3·s³, positive on [0, r2] iff positive at r2
/// and at every turning point of g inside it. The turning points depend on the lens alone,
/// so they are solved once and only g(r2) is left per point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RadialFold {
    three_k1: f64,
    five_k2: f64,
    k3: f64,
    /// The smallest positive turning point of g where g is not positive (+∞: none).
    first_bad_turn: f64,
}

impl RadialFold {
    /// g(s), the slope of the distorted radius at radius² `s`.
    #[inline]
    fn slope(&self, s: f64) -> f64 {
        1.0 + s * (self.three_k1 + s * (self.five_k2 + s * 7.0 * self.k3))
    }

    /// Whether the radial model is still increasing out to radius² `r2` (false for NaN).
    #[inline]
    pub fn allows(&self, r2: f64) -> bool {
        // `first_bad_turn` is never NaN, and a NaN `r2` fails the first test.
        self.slope(r2) > 0.0 && r2 <= self.first_bad_turn
    }
}

/// Newton iterations allowed for [`CameraModel::undistort_normalized`]; it converges in a
/// handful inside the image, so hitting the limit means there is no inverse.
const UNDISTORT_MAX_ITERATIONS: usize = 30;
/// Residual in normalized coordinates at which the inverse is accepted (≈ 1e-9 px at f ≈ 600).
const UNDISTORT_TOLERANCE: f64 = 1e-12;

impl CameraModel {
    /// A 752×480 camera resembling the rig's Firefly MV with its usual lens; the values the
    /// recorder and simulator use before any calibration.
    pub fn nominal() -> Self {
        CameraModel {
            width: 752,
            height: 480,
            model: DistortionModel::PlumbBob,
            fx: 585.0,
            fy: 583.2,
            cx: 371.3,
            cy: 244.9,
            distortion: [-0.21, 0.08, 0.0007, -0.0004, -0.012],
            time_offset_s: 0.0,
        }
    }

    /// The camera of the rectified image: the same K and size, no distortion (see
    /// [`Self::projection_matrix`]).
    pub fn rectified(&self) -> Self {
        CameraModel {
            distortion: [0.0; 5],
            ..*self
        }
    }

    /// K = [[fx, 0, cx], [0, fy, cy], [0, 0, 1]], row-major (no skew).
    pub fn k_matrix(&self) -> [[f64; 3]; 3] {
        [
            [self.fx, 0.0, self.cx],
            [0.0, self.fy, self.cy],
            [0.0, 0.0, 1.0],
        ]
    }

    /// P = [K | 0]: the rectified image keeps the raw intrinsics. ROS `camera_info` exports
    /// and `/camera/camera_info` both use this, so `image_rect` means the same everywhere.
    pub fn projection_matrix(&self) -> [[f64; 4]; 3] {
        let k = self.k_matrix();
        k.map(|[a, b, c]| [a, b, c, 0.0])
    }

    /// Applies the lens model to undistorted normalized coordinates.
    #[inline]
    pub fn distort_normalized(&self, undistorted: [f64; 2]) -> [f64; 2] {
        let [k1, k2, p1, p2, k3] = self.distortion;
        let [x, y] = undistorted;
        let r2 = x * x + y * y;
        let radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3));
        [
            x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x),
            y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y,
        ]
    }

    /// The Jacobian ∂distorted/∂undistorted of [`Self::distort_normalized`], row-major.
    fn distortion_jacobian(&self, undistorted: [f64; 2]) -> [[f64; 2]; 2] {
        let [k1, k2, p1, p2, k3] = self.distortion;
        let [x, y] = undistorted;
        let r2 = x * x + y * y;
        let radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3));
        let radial_d = k1 + r2 * (2.0 * k2 + r2 * 3.0 * k3); // d radial / d r²
        let cross = 2.0 * x * y * radial_d + 2.0 * p1 * x + 2.0 * p2 * y;
        [
            [
                radial + 2.0 * x * x * radial_d + 2.0 * p1 * y + 6.0 * p2 * x,
                cross,
            ],
            [
                cross,
                radial + 2.0 * y * y * radial_d + 6.0 * p1 * y + 2.0 * p2 * x,
            ],
        ]
    }

    /// Whether the radial model is still increasing out to radius² `r2`
    /// ([`RadialFold::allows`]).
    fn radial_is_monotonic_to(&self, r2: f64) -> bool {
        self.radial_fold().allows(r2)
    }

    /// Where the radial model turns back, solved once: what [`Self::project`] checks every
    /// point against, for callers that project many points through one model.
    pub fn radial_fold(&self) -> RadialFold {
        let [k1, k2, _, _, k3] = self.distortion;
        let shape = RadialFold {
            three_k1: 3.0 * k1,
            five_k2: 5.0 * k2,
            k3,
            first_bad_turn: f64::INFINITY,
        };
        // g'(s) = 3k1 + 10k2·s + 21k3·s²
        let (a, b, c) = (21.0 * k3, 10.0 * k2, 3.0 * k1);
        let turning_points: [Option<f64>; 2] = if a != 0.0 {
            let disc = b * b - 4.0 * a * c;
            if disc < 0.0 {
                [None, None]
            } else {
                let sq = disc.sqrt();
                [Some((-b - sq) / (2.0 * a)), Some((-b + sq) / (2.0 * a))]
            }
        } else if b != 0.0 {
            [Some(-c / b), None]
        } else {
            [None, None]
        };
        let first_bad_turn = turning_points
            .into_iter()
            .flatten()
            .filter(|&s| s > 0.0 && shape.slope(s).partial_cmp(&0.0) != Some(Ordering::Greater))
            .fold(f64::INFINITY, f64::min);
        RadialFold {
            first_bad_turn,
            ..shape
        }
    }

    /// Inverts [`Self::distort_normalized`] by Newton's method from the distorted point.
    ///
    /// `None` when there is no inverse on the lens model's monotonic part (far outside the
    /// image, or non-finite input).
    pub fn undistort_normalized(&self, distorted: [f64; 2]) -> Option<[f64; 2]> {
        let mut p = distorted;
        for _ in 0..UNDISTORT_MAX_ITERATIONS {
            let d = self.distort_normalized(p);
            let e = [d[0] - distorted[0], d[1] - distorted[1]];
            if e[0].hypot(e[1]) < UNDISTORT_TOLERANCE {
                let r2 = p[0] * p[0] + p[1] * p[1];
                return self.radial_is_monotonic_to(r2).then_some(p);
            }
            let [[a, b], [c, d]] = self.distortion_jacobian(p);
            let det = a * d - b * c;
            if !(det.is_finite() && det > 0.0) {
                return None;
            }
            p = [
                p[0] - (d * e[0] - b * e[1]) / det,
                p[1] - (a * e[1] - c * e[0]) / det,
            ];
        }
        None
    }

    /// The host-base instant of a frame whose recorded capture stamp is `stamp_ns`: the
    /// stamp minus `time_offset_s`. (The recorder has already mapped a socket camera's own
    /// clock with `rig.toml`'s `[camera] clock_offset_s`; this is what the recorded stamps
    /// are still ahead of the exposure, as calibrated afterwards.)
    pub fn host_ns(&self, stamp_ns: i64) -> i64 {
        stamp_ns.saturating_sub((self.time_offset_s * 1e9).round() as i64)
    }

    /// Projects a point in `camera_optical` (metres) to raw-image pixels (u, v).
    ///
    /// `None` for points not in front of the camera (z ≤ 0) or beyond the radius where the
    /// distortion polynomial turns back. The pixel may lie outside the image; callers check.
    pub fn project(&self, p_cam: [f64; 3]) -> Option<[f64; 2]> {
        self.project_within(&self.radial_fold(), p_cam)
    }

    /// [`Self::project`] with the model's [`RadialFold`] solved beforehand.
    #[inline]
    pub fn project_within(&self, fold: &RadialFold, p_cam: [f64; 3]) -> Option<[f64; 2]> {
        let [x, y, z] = p_cam;
        if z.is_nan() || z <= 0.0 {
            return None;
        }
        let n = [x / z, y / z];
        if !fold.allows(n[0] * n[0] + n[1] * n[1]) {
            return None;
        }
        let [xd, yd] = self.distort_normalized(n);
        Some([self.fx * xd + self.cx, self.fy * yd + self.cy])
    }

    /// Rejects values no real camera has; errors name the field (`fx`, `distortion[2]`, …).
    pub fn validate(&self) -> Result<(), Error> {
        for (field, size) in [("width", self.width), ("height", self.height)] {
            if size == 0 {
                return Err(Error::field(field, "image size must be positive, got 0"));
            }
        }
        check::positive("fx", "focal length", self.fx)?;
        check::positive("fy", "focal length", self.fy)?;
        check_principal_point("cx", self.cx, self.width)?;
        check_principal_point("cy", self.cy, self.height)?;
        check::all_finite("distortion", &self.distortion)?;
        check::finite("time_offset_s", self.time_offset_s)
    }
}

/// The principal point may sit off centre, even a little outside a cropped image, but not
/// more than half the image size beyond an edge: that is a swapped or mistyped value.
fn check_principal_point(field: &str, value_px: f64, size_px: u32) -> Result<(), Error> {
    check::finite(field, value_px)?;
    let size = f64::from(size_px);
    if (-0.5 * size..=1.5 * size).contains(&value_px) {
        Ok(())
    } else {
        Err(Error::field(
            field,
            format!(
                "principal point {value_px} px is far outside the image ({size_px} px); \
                 allowed {} to {}",
                -0.5 * size,
                1.5 * size
            ),
        ))
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use proptest::prelude::*;

    prop_compose! {
        /// Any valid camera: principal point inside the image, moderate distortion.
        pub(crate) fn arb_camera()(
            width in 1u32..5000, height in 1u32..5000,
            fx in 1.0f64..5000.0, fy in 1.0f64..5000.0,
            cx_frac in 0.0f64..1.0, cy_frac in 0.0f64..1.0,
            distortion in prop::array::uniform5(-1.0f64..1.0),
            time_offset_s in -100.0f64..100.0,
        ) -> CameraModel {
            CameraModel {
                width, height, fx, fy,
                cx: cx_frac * f64::from(width), cy: cy_frac * f64::from(height),
                distortion, time_offset_s,
                ..CameraModel::nominal()
            }
        }
    }

    fn pinhole() -> CameraModel {
        CameraModel {
            distortion: [0.0; 5],
            ..CameraModel::nominal()
        }
    }

    #[test]
    fn point_on_optical_axis_lands_on_principal_point() {
        let cam = CameraModel::nominal();
        assert_eq!(cam.project([0.0, 0.0, 2.5]), Some([cam.cx, cam.cy]));
    }

    #[test]
    fn zero_distortion_is_pinhole() {
        let cam = pinhole();
        let [u, v] = cam.project([0.3, -0.2, 2.0]).expect("in front");
        assert!((u - (cam.fx * 0.15 + cam.cx)).abs() < 1e-12);
        assert!((v - (cam.fy * -0.1 + cam.cy)).abs() < 1e-12);
        assert_eq!(cam.undistort_normalized([0.15, -0.1]), Some([0.15, -0.1]));
    }

    #[test]
    fn projection_matches_k_matrix() {
        let cam = pinhole();
        let k = cam.k_matrix();
        let p = [0.4, 0.1, 1.6];
        let h: Vec<f64> = k
            .iter()
            .map(|row| row.iter().zip(p).map(|(a, b)| a * b).sum())
            .collect();
        let [u, v] = cam.project(p).expect("in front");
        assert!((u - h[0] / h[2]).abs() < 1e-9 && (v - h[1] / h[2]).abs() < 1e-9);
        assert_eq!(cam.projection_matrix()[1], [0.0, cam.fy, cam.cy, 0.0]);
    }

    #[test]
    fn behind_camera_does_not_project() {
        let cam = CameraModel::nominal();
        assert_eq!(cam.project([0.0, 0.0, -1.0]), None);
        assert_eq!(cam.project([0.1, 0.0, 0.0]), None);
        assert_eq!(cam.project([0.1, 0.0, f64::NAN]), None);
    }

    #[test]
    fn nominal_barrel_distortion_pulls_corners_in() {
        let cam = CameraModel::nominal();
        let [u, _] = cam.project([0.6, 0.0, 1.0]).expect("inside fold");
        assert!(u < cam.fx * 0.6 + cam.cx);
    }

    #[test]
    fn points_past_the_distortion_fold_are_refused() {
        // g(s) = 1 - 0.63 s + … turns negative near s ≈ 3.5 for the nominal lens.
        let cam = CameraModel::nominal();
        assert!(cam.project([1.0, 0.0, 1.0]).is_some());
        assert_eq!(cam.project([3.0, 0.0, 1.0]), None);
        assert_eq!(cam.undistort_normalized([f64::NAN, 0.0]), None);
    }

    proptest! {
        #[test]
        fn undistort_inverts_distort_inside_the_image(
            x in -0.75f64..0.75, y in -0.5f64..0.5,
            k1 in -0.4f64..0.4, k2 in -0.2f64..0.2, p1 in -0.01f64..0.01,
            p2 in -0.01f64..0.01, k3 in -0.05f64..0.05,
        ) {
            let cam = CameraModel { distortion: [k1, k2, p1, p2, k3], ..CameraModel::nominal() };
            // Strong lenses fold back inside this range; past the fold there is no inverse, and
            // right before it the radial map is nearly flat, so the inverse is ill-conditioned
            // (1e-9 in the image is then 1e-7 in the plane). Keep a slope margin of 0.1.
            let s = x * x + y * y;
            prop_assume!(cam.radial_is_monotonic_to(s));
            prop_assume!(1.0 + 3.0 * k1 * s + 5.0 * k2 * s * s + 7.0 * k3 * s * s * s > 0.1);
            let d = cam.distort_normalized([x, y]);
            let back = cam.undistort_normalized(d).expect("inverse exists inside the image");
            prop_assert!((back[0] - x).abs() < 1e-9 && (back[1] - y).abs() < 1e-9);
        }
    }

    #[test]
    fn jacobian_matches_finite_differences() {
        let cam = CameraModel::nominal();
        let p = [0.31, -0.22];
        let j = cam.distortion_jacobian(p);
        let h = 1e-6;
        for (axis, column) in [[h, 0.0], [0.0, h]].into_iter().enumerate() {
            let plus = cam.distort_normalized([p[0] + column[0], p[1] + column[1]]);
            let minus = cam.distort_normalized([p[0] - column[0], p[1] - column[1]]);
            for row in 0..2 {
                let numeric = (plus[row] - minus[row]) / (2.0 * h);
                assert!((numeric - j[row][axis]).abs() < 1e-8);
            }
        }
    }

    #[test]
    fn validation_names_each_field() {
        let nominal = CameraModel::nominal();
        let cases: [(&str, CameraModel); 8] = [
            (
                "width",
                CameraModel {
                    width: 0,
                    ..nominal
                },
            ),
            (
                "height",
                CameraModel {
                    height: 0,
                    ..nominal
                },
            ),
            (
                "fx",
                CameraModel {
                    fx: -3.0,
                    ..nominal
                },
            ),
            (
                "fy",
                CameraModel {
                    fy: f64::INFINITY,
                    ..nominal
                },
            ),
            (
                "cx",
                CameraModel {
                    cx: 5000.0,
                    ..nominal
                },
            ),
            (
                "cy",
                CameraModel {
                    cy: -300.0,
                    ..nominal
                },
            ),
            (
                "distortion[3]",
                CameraModel {
                    distortion: [0.0, 0.0, 0.0, f64::NAN, 0.0],
                    ..nominal
                },
            ),
            (
                "time_offset_s",
                CameraModel {
                    time_offset_s: f64::NAN,
                    ..nominal
                },
            ),
        ];
        for (field, cam) in cases {
            let e = cam.validate().expect_err(field);
            assert_eq!(e.field_path(), Some(field), "{e}");
        }
        let e = CameraModel {
            fx: -3.0,
            ..nominal
        }
        .validate()
        .expect_err("fx");
        assert_eq!(e.to_string(), "fx: focal length must be positive, got -3");
        assert!(nominal.validate().is_ok());
    }
}
