//! ROS `camera_info` YAML, as `camera_calibration_parsers` (and so `camera_info_manager`)
//! reads and writes it.
//!
//! Export writes every key that reader requires: `image_width`, `image_height`,
//! `camera_name`, `camera_matrix`, `distortion_model`, `distortion_coefficients`,
//! `rectification_matrix` (identity: a monocular camera) and `projection_matrix`
//! ([`CameraModel::projection_matrix`], P = [K | 0]). Import reads the raw-image intrinsics
//! and ignores R and P, which describe a rectified image.

use std::path::Path;

use super::io::parse_file;
use super::yaml::{self, MatrixStyle};
use super::{CameraModel, Error};

/// camera_calibration_parsers' layout (yaml-cpp block map, two-space indent, no tag).
const ROS_MATRIX: MatrixStyle = MatrixStyle {
    tag: "",
    indent: "  ",
    element_type: false,
};

impl CameraModel {
    /// Reads ROS `camera_info` YAML text (time offset 0).
    pub fn from_ros_yaml(text: &str) -> Result<Self, Error> {
        yaml::parse_camera(text)
    }

    /// Reads a ROS `camera_info` YAML file; errors carry the path.
    pub fn load_ros_yaml(path: &Path) -> Result<Self, Error> {
        parse_file(path, Self::from_ros_yaml)
    }

    /// Writes ROS `camera_info` YAML for a validated camera.
    pub fn to_ros_yaml(&self, camera_name: &str) -> Result<String, Error> {
        self.validate()?;
        let mut out = format!(
            "image_width: {}\nimage_height: {}\ncamera_name: {}\n",
            self.width,
            self.height,
            quoted(camera_name)?
        );
        yaml::write_matrix(
            &mut out,
            "camera_matrix",
            &ROS_MATRIX,
            3,
            3,
            &self.k_matrix().concat(),
        );
        out.push_str(&format!("distortion_model: {}\n", self.model.name()));
        yaml::write_matrix(
            &mut out,
            "distortion_coefficients",
            &ROS_MATRIX,
            1,
            5,
            &self.distortion,
        );
        let identity = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
        yaml::write_matrix(
            &mut out,
            "rectification_matrix",
            &ROS_MATRIX,
            3,
            3,
            &identity.concat(),
        );
        yaml::write_matrix(
            &mut out,
            "projection_matrix",
            &ROS_MATRIX,
            3,
            4,
            &self.projection_matrix().concat(),
        );
        Ok(out)
    }
}

/// The name as a single-quoted YAML scalar, so no reader takes it for a number or a YAML 1.1
/// boolean (`1`, `yes`, `on`).
fn quoted(camera_name: &str) -> Result<String, Error> {
    if camera_name.chars().any(char::is_control) {
        return Err(Error::field(
            "camera_name",
            format!("must not contain control characters, got {camera_name:?}"),
        ));
    }
    Ok(format!("'{}'", camera_name.replace('\'', "''")))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rig::camera::tests::arb_camera;
    use proptest::prelude::*;

    proptest! {
        #[test]
        fn any_camera_round_trips(cam in arb_camera(), name in "[ -~]{0,20}") {
            let text = cam.to_ros_yaml(&name).expect("valid camera writes");
            let back = CameraModel::from_ros_yaml(&text).expect("written YAML reads");
            prop_assert_eq!(back, CameraModel { time_offset_s: 0.0, ..cam });
            let v: serde_norway::Value = serde_norway::from_str(&text).expect("YAML");
            prop_assert_eq!(v["camera_name"].as_str(), Some(name.as_str()));
        }
    }

    /// The layout ROS's Python calibrator (camera_calibration) writes: padded `%.5f`
    /// numbers in flow sequences wrapped per row.
    const ROS_CALIBRATOR_SAMPLE: &str = "\
image_width: 752
image_height: 480
camera_name: firefly_mv
camera_matrix:
  rows: 3
  cols: 3
  data: [ 585.00000,    0.     ,  371.30000,
            0.     ,  583.20000,  244.90000,
            0.     ,    0.     ,    1.     ]
distortion_model: plumb_bob
distortion_coefficients:
  rows: 1
  cols: 5
  data: [-0.210000, 0.080000, 0.000700, -0.000400, -0.012000]
rectification_matrix:
  rows: 3
  cols: 3
  data: [ 1.,  0.,  0.,
          0.,  1.,  0.,
          0.,  0.,  1.]
projection_matrix:
  rows: 3
  cols: 4
  data: [ 585.00000,    0.     ,  371.30000,    0.     ,
            0.     ,  583.20000,  244.90000,    0.     ,
            0.     ,    0.     ,    1.     ,    0.     ]
";

    /// The layout camera_calibration_parsers (yaml-cpp) writes: integers where the value is
    /// whole, no distortion_model in older files.
    const YAML_CPP_SAMPLE: &str = "\
image_width: 752
image_height: 480
camera_name: 00b09d0100a1b2c3
camera_matrix:
  rows: 3
  cols: 3
  data: [585, 0, 371.3, 0, 583.2, 244.9, 0, 0, 1]
distortion_coefficients:
  rows: 1
  cols: 5
  data: [-0.21, 0.08, 0.0007, -0.0004, -0.012]
rectification_matrix:
  rows: 3
  cols: 3
  data: [1, 0, 0, 0, 1, 0, 0, 0, 1]
projection_matrix:
  rows: 3
  cols: 4
  data: [585, 0, 371.3, 0, 0, 583.2, 244.9, 0, 0, 0, 1, 0]
";

    #[test]
    fn reads_real_ros_layouts() {
        for text in [ROS_CALIBRATOR_SAMPLE, YAML_CPP_SAMPLE] {
            let cam = CameraModel::from_ros_yaml(text).expect("ROS sample");
            assert_eq!(cam, CameraModel::nominal());
        }
    }

    #[test]
    fn round_trip_is_exact() {
        let cam = CameraModel {
            fx: 585.123456789012,
            distortion: [-0.2, 1e-7, -3.5e-5, 0.0, 1.25e-12],
            ..CameraModel::nominal()
        };
        let text = cam.to_ros_yaml("firefly_mv").expect("valid");
        assert_eq!(CameraModel::from_ros_yaml(&text).expect("reads back"), cam);
    }

    #[test]
    fn export_has_every_key_camera_calibration_parsers_reads() {
        let text = CameraModel::nominal().to_ros_yaml("yes").expect("valid");
        assert!(text.starts_with("image_width: 752\nimage_height: 480\ncamera_name: 'yes'\n"));
        assert!(text.contains(
            "camera_matrix:\n  rows: 3\n  cols: 3\n  \
             data: [ 585.0, 0.0, 371.3, 0.0, 583.2, 244.9, 0.0, 0.0, 1.0 ]\n"
        ));
        assert!(text.contains(
            "distortion_model: plumb_bob\ndistortion_coefficients:\n  rows: 1\n  cols: 5\n"
        ));
        assert!(text.contains(
            "rectification_matrix:\n  rows: 3\n  cols: 3\n  data: [ 1.0, 0.0, 0.0, 0.0, 1.0,"
        ));
        assert!(text.contains("projection_matrix:\n  rows: 3\n  cols: 4\n  data: [ 585.0, 0.0, 371.3, 0.0, 0.0, 583.2,"));
        // It is plain YAML, and names survive quoting.
        for name in ["yes", "it's", "1", "a: b"] {
            let text = CameraModel::nominal().to_ros_yaml(name).expect("valid");
            let v: serde_norway::Value = serde_norway::from_str(&text).expect("YAML");
            assert_eq!(v["camera_name"].as_str(), Some(name));
        }
        let e = CameraModel::nominal()
            .to_ros_yaml("a\nb")
            .expect_err("newline");
        assert_eq!(e.field_path(), Some("camera_name"));
    }

    #[test]
    fn bad_ros_files_name_the_field() {
        let cases = [
            (
                "distortion_coefficients:",
                "distortion_model: equidistant\ndistortion_coefficients:",
                "distortion_model",
            ),
            ("data: [585, 0,", "data: [-585, 0,", "camera_matrix.data[0]"),
            (
                "data: [585, 0,",
                "data: [585, 0.5,",
                "camera_matrix.data[1]",
            ),
            (
                "data: [585, 0, 371.3, 0, 583.2, 244.9, 0, 0, 1]",
                "data: [585, 0, 371.3, 0, 583.2, 244.9, 0, 0]",
                "camera_matrix.data",
            ),
            ("  cols: 5\n", "  cols: 3\n", "distortion_coefficients.data"),
            ("image_width: 752", "image_width: 0", "image_width"),
            (
                "data: [585, 0,",
                "data: [585, .nan,",
                "camera_matrix.data[1]",
            ),
            (
                "rows: 1\n  cols: 5",
                "rows: 18446744073709551615\n  cols: 5",
                "distortion_coefficients",
            ),
            (
                "  rows: 3\n  cols: 3\n  data: [585",
                "  rows: 4294967296\n  cols: 4294967296\n  data: [585",
                "camera_matrix",
            ),
        ];
        for (from, to, field) in cases {
            assert!(YAML_CPP_SAMPLE.contains(from), "{from}");
            let text = YAML_CPP_SAMPLE.replacen(from, to, 1);
            let e = CameraModel::from_ros_yaml(&text).expect_err(to);
            assert_eq!(e.field_path(), Some(field), "{e}");
        }
        let e = CameraModel::from_ros_yaml(&YAML_CPP_SAMPLE.replacen("image_height: 480\n", "", 1))
            .expect_err("missing height");
        assert!(e.to_string().contains("image_height"), "{e}");
    }

    #[test]
    fn load_errors_carry_the_path() {
        let dir = tempfile::tempdir().expect("tempdir");
        let path = dir.path().join("camera.yaml");
        std::fs::write(&path, "image_width: [").expect("write");
        let e = CameraModel::load_ros_yaml(&path).expect_err("broken");
        assert!(
            e.to_string().starts_with(&path.display().to_string()),
            "{e}"
        );
    }
}
