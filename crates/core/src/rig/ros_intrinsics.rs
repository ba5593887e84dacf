//! The raw-image intrinsics as ROS states them — the image size, K (row-major 3×3), D and the
//! distortion model's name — checked into a [`CameraModel`]. Both of ROS's spellings come
//! here: `camera_info` YAML files (and OpenCV's, which share the layout; see `yaml`) and
//! `sensor_msgs/CameraInfo` messages ([`CameraModel::from_camera_info`]); only the field
//! names in the errors differ.

use super::{CameraModel, DistortionModel, Error};

/// Tolerance for entries of K that must be exactly 0 or 1.
const K_STRUCTURE_TOLERANCE: f64 = 1e-9;

/// What a format calls the parts, for errors.
pub(crate) struct FieldNames {
    pub width: &'static str,
    pub height: &'static str,
    /// K's entries are `{k}[i]`.
    pub k: &'static str,
    /// D as a whole; its entries are `{d_entries}[i]`.
    pub d: &'static str,
    pub d_entries: &'static str,
}

/// `sensor_msgs/msg/CameraInfo`'s field names.
const CAMERA_INFO: FieldNames = FieldNames {
    width: "width",
    height: "height",
    k: "k",
    d: "d",
    d_entries: "d",
};

/// The parts as a format holds them.
pub(crate) struct RosIntrinsics<'a> {
    pub width: u32,
    pub height: u32,
    /// `None` or empty: plumb_bob, as `camera_calibration_parsers` assumes.
    pub distortion_model: Option<&'a str>,
    pub k: &'a [f64],
    pub d: &'a [f64],
}

impl RosIntrinsics<'_> {
    /// The camera (time offset 0), every error named by `names`.
    pub(crate) fn camera(&self, names: &FieldNames) -> Result<CameraModel, Error> {
        // rational_polynomial is plumb_bob plus k4..k6; it reads if those are zero (checked
        // with the coefficients).
        if let Some(model) = self.distortion_model
            && !model.is_empty()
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
        let k = self.k;
        if k.len() != 9 {
            return Err(Error::field(
                names.k,
                format!("expected 9 values, got {}", k.len()),
            ));
        }
        for (i, expected) in [(1, 0.0), (3, 0.0), (6, 0.0), (7, 0.0), (8, 1.0)] {
            let off = (k[i] - expected).abs();
            if off.is_nan() || off > K_STRUCTURE_TOLERANCE {
                return Err(Error::field(
                    format!("{}[{i}]", names.k),
                    format!(
                        "must be {expected} in an intrinsic matrix [fx 0 cx; 0 fy cy; 0 0 1] \
                         (no skew), got {}",
                        k[i]
                    ),
                ));
            }
        }
        let camera = CameraModel {
            width: self.width,
            height: self.height,
            model: DistortionModel::PlumbBob,
            fx: k[0],
            fy: k[4],
            cx: k[2],
            cy: k[5],
            distortion: plumb_bob_coefficients(self.d, names)?,
            time_offset_s: 0.0,
        };
        camera.validate().map_err(|e| {
            e.rename_field(|field| match field {
                "width" => names.width.into(),
                "height" => names.height.into(),
                "fx" => format!("{}[0]", names.k),
                "cx" => format!("{}[2]", names.k),
                "fy" => format!("{}[4]", names.k),
                "cy" => format!("{}[5]", names.k),
                other => other.replacen("distortion", names.d_entries, 1),
            })
        })?;
        Ok(camera)
    }
}

/// k1, k2, p1, p2, k3 from D. OpenCV writes 4, 5, 8 (rational model) or more; 4 means
/// k3 = 0, and longer vectors are plumb_bob only if the extra terms are 0.
fn plumb_bob_coefficients(d: &[f64], names: &FieldNames) -> Result<[f64; 5], Error> {
    let mut out = [0.0; 5];
    match d.len() {
        4 => out[..4].copy_from_slice(d),
        5 | 8 => out.copy_from_slice(&d[..5]),
        n => {
            return Err(Error::field(
                names.d,
                format!("expected 4, 5 or 8 coefficients (plumb_bob), got {n}"),
            ));
        }
    }
    if let Some(i) = (5..d.len()).find(|&i| d[i] != 0.0) {
        return Err(Error::field(
            format!("{}[{i}]", names.d_entries),
            format!(
                "k4..k6 of the rational model must be 0 to read as plumb_bob, got {}",
                d[i]
            ),
        ));
    }
    Ok(out)
}

impl CameraModel {
    /// The intrinsics of a `sensor_msgs/msg/CameraInfo` (time offset 0): the raw image's
    /// size, K and D; R and P describe a rectified image and are not read. A driver without
    /// a calibration sends K all zero, which is refused (`k[0]`: focal length).
    pub fn from_camera_info(
        width: u32,
        height: u32,
        distortion_model: &str,
        k: &[f64; 9],
        d: &[f64],
    ) -> Result<Self, Error> {
        RosIntrinsics {
            width,
            height,
            distortion_model: Some(distortion_model),
            k,
            d,
        }
        .camera(&CAMERA_INFO)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn camera_info_parts_read_as_the_yaml_does() {
        let nominal = CameraModel::nominal();
        let k = nominal.k_matrix().concat();
        let k: [f64; 9] = k.try_into().expect("3x3");
        let read = CameraModel::from_camera_info(752, 480, "plumb_bob", &k, &nominal.distortion)
            .expect("nominal");
        assert_eq!(read, nominal);
        let four = CameraModel::from_camera_info(752, 480, "", &k, &nominal.distortion[..4])
            .expect("4 coefficients, no model name");
        assert_eq!(four.distortion[4], 0.0);
    }

    #[test]
    fn bad_camera_info_is_refused_by_field() {
        let nominal = CameraModel::nominal();
        let k: [f64; 9] = nominal.k_matrix().concat().try_into().expect("3x3");
        let d = nominal.distortion;
        let field =
            |r: Result<CameraModel, Error>| r.expect_err("refused").field_path().map(str::to_owned);
        assert_eq!(
            field(CameraModel::from_camera_info(
                752,
                480,
                "plumb_bob",
                &[0.0; 9],
                &d
            )),
            Some("k[8]".into())
        );
        let mut zero_f = [0.0; 9];
        zero_f[8] = 1.0;
        assert_eq!(
            field(CameraModel::from_camera_info(
                752,
                480,
                "plumb_bob",
                &zero_f,
                &d
            )),
            Some("k[0]".into())
        );
        assert_eq!(
            field(CameraModel::from_camera_info(
                752,
                480,
                "plumb_bob",
                &k,
                &[]
            )),
            Some("d".into())
        );
        assert_eq!(
            field(CameraModel::from_camera_info(
                752,
                480,
                "equidistant",
                &k,
                &d
            )),
            Some("distortion_model".into())
        );
        assert_eq!(
            field(CameraModel::from_camera_info(0, 480, "plumb_bob", &k, &d)),
            Some("width".into())
        );
        let mut nan = d;
        nan[1] = f64::NAN;
        assert_eq!(
            field(CameraModel::from_camera_info(
                752,
                480,
                "plumb_bob",
                &k,
                &nan
            )),
            Some("d[1]".into())
        );
    }
}
