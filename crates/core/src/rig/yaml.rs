//! What ROS `camera_info` YAML and OpenCV `FileStorage` YAML share: both name the intrinsics
//! `image_width`, `image_height`, `camera_matrix` and `distortion_coefficients`, and both
//! store a matrix as `rows`, `cols` and row-major `data`. Reading and writing those parts
//! lives here once; the two format modules add their own framing.

use serde::Deserialize;

use super::ros_intrinsics::{FieldNames, RosIntrinsics};
use super::{CameraModel, Error};

/// A matrix as both formats hold it (OpenCV's `dt` is ignored: values are read as f64).
#[derive(Debug, Deserialize)]
struct Matrix {
    rows: usize,
    cols: usize,
    data: Vec<f64>,
}

/// The intrinsics fields of either format. Other keys (`camera_name`, `rectification_matrix`,
/// `projection_matrix`, OpenCV's `calibration_time`, `avg_reprojection_error`, …) are
/// ignored: they do not describe the raw image.
#[derive(Debug, Deserialize)]
struct Intrinsics {
    image_width: u32,
    image_height: u32,
    camera_matrix: Matrix,
    /// ROS only; camera_calibration_parsers assumes plumb_bob when it is absent.
    distortion_model: Option<String>,
    distortion_coefficients: Matrix,
}

/// What the YAML formats call the parts, for errors.
const YAML_FIELDS: FieldNames = FieldNames {
    width: "image_width",
    height: "image_height",
    k: "camera_matrix.data",
    d: "distortion_coefficients",
    d_entries: "distortion_coefficients.data",
};

/// Parses the shared intrinsics fields from YAML text into a camera (time offset 0).
pub(crate) fn parse_camera(text: &str) -> Result<CameraModel, Error> {
    let yaml: Intrinsics = serde_norway::from_str(text)?;
    let k = matrix_data("camera_matrix", &yaml.camera_matrix, |r, c| {
        (r, c) == (3, 3)
    })?;
    let d = matrix_data(YAML_FIELDS.d, &yaml.distortion_coefficients, |r, c| {
        r == 1 || c == 1
    })?;
    RosIntrinsics {
        width: yaml.image_width,
        height: yaml.image_height,
        distortion_model: yaml.distortion_model.as_deref(),
        k,
        d,
    }
    .camera(&YAML_FIELDS)
}

/// The data of a matrix whose shape `shape_ok` accepts, checked against rows × cols.
fn matrix_data<'a>(
    field: &str,
    m: &'a Matrix,
    shape_ok: impl Fn(usize, usize) -> bool,
) -> Result<&'a [f64], Error> {
    if !shape_ok(m.rows, m.cols) {
        return Err(Error::field(
            field,
            format!("unexpected shape {}×{}", m.rows, m.cols),
        ));
    }
    // checked: rows and cols come from the file and may be absurd.
    let expected = m.rows.checked_mul(m.cols);
    if expected != Some(m.data.len()) {
        return Err(Error::field(
            format!("{field}.data"),
            format!(
                "expected {}×{} values, got {}",
                m.rows,
                m.cols,
                m.data.len()
            ),
        ));
    }
    Ok(&m.data)
}

/// How a format lays out a matrix.
pub(crate) struct MatrixStyle {
    /// Written after `key:`, e.g. ` !!opencv-matrix`.
    pub tag: &'static str,
    pub indent: &'static str,
    /// Whether to write OpenCV's element type line (`dt: d`).
    pub element_type: bool,
}

/// Appends `key:` and a rows/cols/data matrix in `style`, data as one flow sequence.
pub(crate) fn write_matrix(
    out: &mut String,
    key: &str,
    style: &MatrixStyle,
    rows: usize,
    cols: usize,
    data: &[f64],
) {
    let indent = style.indent;
    let values: Vec<String> = data.iter().map(|&x| float(x)).collect();
    out.push_str(&format!("{key}:{}\n", style.tag));
    out.push_str(&format!("{indent}rows: {rows}\n{indent}cols: {cols}\n"));
    if style.element_type {
        out.push_str(&format!("{indent}dt: d\n"));
    }
    out.push_str(&format!("{indent}data: [ {} ]\n", values.join(", ")));
}

/// A float that every reader involved parses as the same f64: Rust's shortest round-trip
/// digits, with a `.` in the mantissa and a signed exponent (`1.0e-7`, not `1e-7`), because
/// YAML 1.1 readers (PyYAML, used by ROS Python tools) take `1e-7` for a string.
pub(crate) fn float(x: f64) -> String {
    let s = format!("{x:?}");
    match s.split_once('e') {
        None => s,
        Some((mantissa, exponent)) => {
            let dot = if mantissa.contains('.') { "" } else { ".0" };
            let sign = if exponent.starts_with('-') { "" } else { "+" };
            format!("{mantissa}{dot}e{sign}{exponent}")
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn floats_are_yaml_1_1_safe_and_exact() {
        for (x, text) in [
            (585.0, "585.0"),
            (-0.0004, "-0.0004"),
            (1e-7, "1.0e-7"),
            (1.5e20, "1.5e+20"),
            (0.0, "0.0"),
        ] {
            assert_eq!(float(x), text);
            assert_eq!(text.parse::<f64>(), Ok(x));
        }
    }
}
