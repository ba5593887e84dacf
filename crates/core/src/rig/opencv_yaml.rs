//! OpenCV `FileStorage` YAML, as `calibrateCamera` samples write it and `cv::FileStorage`
//! reads it.
//!
//! Two things in it are not plain YAML 1.2, and each is handled on purpose:
//! * The first line `%YAML:1.0` is OpenCV's own spelling of a directive (YAML's is
//!   `%YAML 1.1`), and libyaml rejects it. Import turns that line into a comment, which keeps
//!   line numbers in errors true to the file.
//! * Matrices are tagged `!!opencv-matrix`. libyaml expands the `!!` handle to the
//!   `tag:yaml.org,2002:` namespace, and serde_norway ignores tags in that namespace on
//!   mappings, so a tagged matrix reads as its plain `rows`/`cols`/`dt`/`data` mapping
//!   (pinned by `reads_calibrate_camera_output`). Untagged matrices read the same way.

use std::path::Path;

use super::io::parse_file;
use super::yaml::{self, MatrixStyle};
use super::{CameraModel, Error};

/// OpenCV's directive line, which its reader requires first.
const OPENCV_DIRECTIVE: &str = "%YAML:1.0";

/// OpenCV's layout: tagged, three-space indent, element type `d` (f64).
const OPENCV_MATRIX: MatrixStyle = MatrixStyle {
    tag: " !!opencv-matrix",
    indent: "   ",
    element_type: true,
};

impl CameraModel {
    /// Reads OpenCV `FileStorage` YAML text (time offset 0). Distortion may be 1×n or n×1
    /// with 4, 5 or 8 coefficients, the extra rational terms being zero.
    pub fn from_opencv_yaml(text: &str) -> Result<Self, Error> {
        let plain = if text.starts_with("%YAML") {
            format!("#{text}")
        } else {
            text.to_string()
        };
        yaml::parse_camera(&plain)
    }

    /// Reads an OpenCV `FileStorage` YAML file; errors carry the path.
    pub fn load_opencv_yaml(path: &Path) -> Result<Self, Error> {
        parse_file(path, Self::from_opencv_yaml)
    }

    /// Writes OpenCV `FileStorage` YAML for a validated camera (distortion as 1×5).
    pub fn to_opencv_yaml(&self) -> Result<String, Error> {
        self.validate()?;
        let mut out = format!(
            "{OPENCV_DIRECTIVE}\n---\nimage_width: {}\nimage_height: {}\n",
            self.width, self.height
        );
        yaml::write_matrix(
            &mut out,
            "camera_matrix",
            &OPENCV_MATRIX,
            3,
            3,
            &self.k_matrix().concat(),
        );
        yaml::write_matrix(
            &mut out,
            "distortion_coefficients",
            &OPENCV_MATRIX,
            1,
            5,
            &self.distortion,
        );
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rig::camera::tests::arb_camera;
    use proptest::prelude::*;

    proptest! {
        #[test]
        fn any_camera_round_trips(cam in arb_camera()) {
            let text = cam.to_opencv_yaml().expect("valid camera writes");
            let back = CameraModel::from_opencv_yaml(&text).expect("written YAML reads");
            prop_assert_eq!(back, CameraModel { time_offset_s: 0.0, ..cam });
        }
    }

    /// Laid out exactly as OpenCV's calibration sample writes its output (`%.16e` numbers,
    /// wrapped flow sequences, `0.` and `1.`), with this rig's values.
    const CALIBRATE_CAMERA_OUTPUT: &str = "\
%YAML:1.0
---
calibration_time: \"Thu Jun  6 10:12:44 2024\"
nr_of_frames: 24
image_width: 752
image_height: 480
board_width: 9
board_height: 6
square_size: 2.5000000000000000e+01
flags: 0
camera_matrix: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 5.8500000000000000e+02, 0., 3.7130000000000001e+02, 0.,
       5.8320000000000005e+02, 2.4490000000000001e+02, 0., 0., 1. ]
distortion_coefficients: !!opencv-matrix
   rows: 5
   cols: 1
   dt: d
   data: [ -2.0999999999999999e-01, 8.0000000000000002e-02,
       6.9999999999999999e-04, -4.0000000000000002e-04,
       -1.2000000000000000e-02 ]
avg_reprojection_error: 1.8234567890123457e-01
per_view_reprojection_errors: !!opencv-matrix
   rows: 2
   cols: 1
   dt: f
   data: [ 1.81234568e-01, 1.83456793e-01 ]
";

    #[test]
    fn reads_calibrate_camera_output() {
        let cam = CameraModel::from_opencv_yaml(CALIBRATE_CAMERA_OUTPUT).expect("OpenCV output");
        assert_eq!(cam, CameraModel::nominal());
    }

    #[test]
    fn accepts_4_and_8_coefficients_when_extras_are_zero() {
        let four = CALIBRATE_CAMERA_OUTPUT
            .replacen("rows: 5\n", "rows: 4\n", 1)
            .replacen(",\n       -1.2000000000000000e-02 ]", " ]", 1);
        let cam = CameraModel::from_opencv_yaml(&four).expect("4 coefficients");
        assert_eq!(cam.distortion, [-0.21, 0.08, 0.0007, -0.0004, 0.0]);

        let eight = CALIBRATE_CAMERA_OUTPUT
            .replacen("rows: 5\n   cols: 1", "rows: 1\n   cols: 8", 1)
            .replacen(
                "-1.2000000000000000e-02 ]",
                "-1.2000000000000000e-02, 0., 0., 0. ]",
                1,
            );
        let cam = CameraModel::from_opencv_yaml(&eight).expect("8 coefficients");
        assert_eq!(cam, CameraModel::nominal());

        let rational = eight.replacen("0., 0., 0. ]", "0., 1.5e-03, 0. ]", 1);
        let e = CameraModel::from_opencv_yaml(&rational).expect_err("k5 ≠ 0");
        assert_eq!(e.field_path(), Some("distortion_coefficients.data[6]"));

        let fourteen = CALIBRATE_CAMERA_OUTPUT
            .replacen("rows: 5\n", "rows: 14\n", 1)
            .replacen(
                "-1.2000000000000000e-02 ]",
                "-1.2000000000000000e-02, 0., 0., 0., 0., 0., 0., 0., 0., 0. ]",
                1,
            );
        let e = CameraModel::from_opencv_yaml(&fourteen).expect_err("14 coefficients");
        assert_eq!(e.field_path(), Some("distortion_coefficients"));
        assert!(e.to_string().contains("expected 4, 5 or 8"), "{e}");
    }

    #[test]
    fn export_is_opencv_layout_and_round_trips() {
        let cam = CameraModel {
            cx: 370.987654321,
            distortion: [-0.2, 0.07, 1e-9, -2e-4, 0.0],
            ..CameraModel::nominal()
        };
        let text = cam.to_opencv_yaml().expect("valid");
        assert!(text.starts_with(
            "%YAML:1.0\n---\nimage_width: 752\nimage_height: 480\n\
             camera_matrix: !!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: d\n   data: [ 585.0,"
        ));
        assert!(text.contains(
            "distortion_coefficients: !!opencv-matrix\n   rows: 1\n   cols: 5\n   dt: d\n   \
             data: [ -0.2, 0.07, 1.0e-9, -0.0002, 0.0 ]\n"
        ));
        assert_eq!(
            CameraModel::from_opencv_yaml(&text).expect("reads back"),
            cam
        );
    }

    #[test]
    fn errors_name_the_field_and_keep_file_line_numbers() {
        let bad_rows = CALIBRATE_CAMERA_OUTPUT.replacen("   rows: 3\n", "   rows: x\n", 1);
        let e = CameraModel::from_opencv_yaml(&bad_rows).expect_err("rows: x");
        let message = e.to_string();
        assert!(message.contains("camera_matrix.rows"), "{message}");
        assert!(message.contains("line 12"), "{message}");

        let skewed =
            CALIBRATE_CAMERA_OUTPUT.replacen("5.8500000000000000e+02, 0.,", "5.85e+02, 2.,", 1);
        let e = CameraModel::from_opencv_yaml(&skewed).expect_err("skew");
        assert_eq!(e.field_path(), Some("camera_matrix.data[1]"));

        let far =
            CALIBRATE_CAMERA_OUTPUT.replacen("3.7130000000000001e+02", "3.7130000000000001e+04", 1);
        let e = CameraModel::from_opencv_yaml(&far).expect_err("cx far outside");
        assert_eq!(e.field_path(), Some("camera_matrix.data[2]"));
    }

    #[test]
    fn reads_files_without_the_directive() {
        let plain = CALIBRATE_CAMERA_OUTPUT.replacen("%YAML:1.0\n---\n", "", 1);
        assert_eq!(
            CameraModel::from_opencv_yaml(&plain).expect("no directive"),
            CameraModel::nominal()
        );
    }
}
