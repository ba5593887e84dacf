//! What ROS `camera_info` YAML and OpenCV `FileStorage` YAML share: both name the intrinsics
//! `image_width`, `image_height`, `camera_matrix` and `distortion_coefficients`, and both
//! store a matrix as `rows`, `cols` and row-major `data`. Reading and writing those parts
//! lives here once; the two format modules add their own framing.

use serde::Deserialize;

use super::{CameraModel, DistortionModel, Error};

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

/// Tolerance for entries of K that must be exactly 0 or 1.
const K_STRUCTURE_TOLERANCE: f64 = 1e-9;

/// Parses the shared intrinsics fields from YAML text into a camera (time offset 0).
pub(crate) fn parse_camera(text: &str) -> Result<CameraModel, Error> {
    let yaml: Intrinsics = serde_norway::from_str(text)?;
    // rational_polynomial is plumb_bob plus k4..k6; it reads if those are zero (checked with
    // the coefficients).
    if let Some(model) = &yaml.distortion_model
        && model != DistortionModel::PlumbBob.name()
        && model != "rational_polynomial"
    {
        return Err(Error::field(
            "distortion_model",
            format!(
                "only plumb_bob (or rational_polynomial with k4..k6 = 0) is supported, got {model:?}"
            ),
        ));
    }
    let k = matrix_data("camera_matrix", &yaml.camera_matrix, |r, c| {
        (r, c) == (3, 3)
    })?;
    for (i, expected) in [(1, 0.0), (3, 0.0), (6, 0.0), (7, 0.0), (8, 1.0)] {
        let off = (k[i] - expected).abs();
        if off.is_nan() || off > K_STRUCTURE_TOLERANCE {
            return Err(Error::field(
                format!("camera_matrix.data[{i}]"),
                format!(
                    "must be {expected} in an intrinsic matrix [fx 0 cx; 0 fy cy; 0 0 1] \
                     (no skew), got {}",
                    k[i]
                ),
            ));
        }
    }
    let camera = CameraModel {
        width: yaml.image_width,
        height: yaml.image_height,
        model: DistortionModel::PlumbBob,
        fx: k[0],
        fy: k[4],
        cx: k[2],
        cy: k[5],
        distortion: plumb_bob_coefficients(&yaml.distortion_coefficients)?,
        time_offset_s: 0.0,
    };
    camera.validate().map_err(|e| e.rename_field(yaml_field))?;
    Ok(camera)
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

/// k1, k2, p1, p2, k3 from a 1×n or n×1 vector. OpenCV writes 4, 5, 8 (rational model) or
/// more; 4 means k3 = 0, and longer vectors are plumb_bob only if the extra terms are 0.
fn plumb_bob_coefficients(m: &Matrix) -> Result<[f64; 5], Error> {
    let field = "distortion_coefficients";
    let d = matrix_data(field, m, |r, c| r == 1 || c == 1)?;
    let mut out = [0.0; 5];
    match d.len() {
        4 => out[..4].copy_from_slice(d),
        5 | 8 => out.copy_from_slice(&d[..5]),
        n => {
            return Err(Error::field(
                field,
                format!("expected 4, 5 or 8 coefficients (plumb_bob), got {n}"),
            ));
        }
    }
    if let Some(i) = (5..d.len()).find(|&i| d[i] != 0.0) {
        return Err(Error::field(
            format!("{field}.data[{i}]"),
            format!(
                "k4..k6 of the rational model must be 0 to read as plumb_bob, got {}",
                d[i]
            ),
        ));
    }
    Ok(out)
}

/// Where a [`CameraModel`] field sits in the YAML formats, for validation errors.
fn yaml_field(camera_field: &str) -> String {
    match camera_field {
        "width" => "image_width".into(),
        "height" => "image_height".into(),
        "fx" => "camera_matrix.data[0]".into(),
        "cx" => "camera_matrix.data[2]".into(),
        "fy" => "camera_matrix.data[4]".into(),
        "cy" => "camera_matrix.data[5]".into(),
        other => other.replacen("distortion", "distortion_coefficients.data", 1),
    }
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

    #[test]
    fn field_names_follow_the_yaml_layout() {
        assert_eq!(yaml_field("fy"), "camera_matrix.data[4]");
        assert_eq!(
            yaml_field("distortion[3]"),
            "distortion_coefficients.data[3]"
        );
        assert_eq!(yaml_field("height"), "image_height");
    }
}
