//! The calibration file: TOML, version 1, laid out as `docs/formats.md` describes ("Calibration file").
//!
//! ```toml
//! version = 1
//! [camera]            # optional (the recording's CameraInfo then stands in): width, height,
//!                     # model, fx, fy, cx, cy, distortion, time_offset_s
//! [camera_from_rig]   # rotation_xyzw, translation_m
//! [scanner]           # dx_m, dz_m, servo_zero_rad, servo_gain_rad_per_us, servo_lag_s,
//!                     # servo_deadband_us (optional, default 0: files from before it load)
//! [paper_model]       # optional: cx, cy
//! [estimation.camera] # method, date, notes, inputs = [{ file, sha256 }],
//!                     # residuals = { mean, rms, max, unit }, std_dev = { name = σ }
//! ```
//!
//! Reading is strict: unknown fields, missing fields and nonsense values are errors naming
//! the field, because a silently ignored typo in a calibration spoils every later output.

use std::collections::BTreeMap;
use std::path::Path;

use serde::{Deserialize, Serialize};

use super::error::line_at;
use super::io::{parse_bytes, parse_file, read_bytes, write_file_atomic};
use super::{
    Calibration, CameraModel, Error, ErrorKind, Estimation, PaperModel, PartialCalibration,
    RigToCamera, ScannerMechanics, Section,
};
use crate::digest::sha256_hex;

/// The calibration file version this build reads and writes.
pub const FORMAT_VERSION: u32 = 1;

/// The file's records, version 1. Kept apart from [`PartialCalibration`] so the version
/// number lives only in the file.
#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct FileV1 {
    version: u32,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    camera: Option<CameraModel>,
    camera_from_rig: RigToCamera,
    scanner: ScannerMechanics,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    paper_model: Option<PaperModel>,
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    estimation: BTreeMap<Section, Estimation>,
}

impl PartialCalibration {
    /// Parses and validates calibration TOML, `[camera]` optional.
    pub fn from_toml_str(text: &str) -> Result<Self, Error> {
        check_version(text)?;
        let deserializer = toml::Deserializer::parse(text).map_err(|e| syntax_error(text, &e))?;
        let file: FileV1 =
            serde_path_to_error::deserialize(deserializer).map_err(|e| field_error(text, e))?;
        let calibration = PartialCalibration {
            camera: file.camera,
            camera_from_rig: file.camera_from_rig,
            scanner: file.scanner,
            paper_model: file.paper_model,
            estimation: file.estimation,
        };
        calibration.validate()?;
        Ok(calibration)
    }

    /// Validates and writes calibration TOML, with a header comment saying which sections
    /// are nominal, and where the intrinsics come from when `[camera]` is absent.
    pub fn to_toml_string(&self) -> Result<String, Error> {
        self.validate()?;
        let file = FileV1 {
            version: FORMAT_VERSION,
            camera: self.camera,
            camera_from_rig: self.camera_from_rig,
            scanner: self.scanner,
            paper_model: self.paper_model,
            estimation: self.estimation.clone(),
        };
        let body = toml::to_string(&file).map_err(ErrorKind::TomlWrite)?;
        let nominal: Vec<&str> = self.nominal_sections().iter().map(|s| s.name()).collect();
        let no_camera = if self.camera.is_none() {
            "# No [camera]: the intrinsics come from the recording's sensor_msgs/CameraInfo.\n"
        } else {
            ""
        };
        Ok(format!(
            "# scanrig calibration. Units: metres, radians, seconds; camera intrinsics in pixels;\n\
             # paper_model in mm and px.\n\
             # Nominal (not estimated) sections: {}.\n{no_camera}{body}",
            if nominal.is_empty() {
                "none".to_string()
            } else {
                nominal.join(", ")
            }
        ))
    }

    /// Reads and validates a calibration file; errors carry the path.
    pub fn load(path: &Path) -> Result<Self, Error> {
        parse_file(path, PartialCalibration::from_toml_str)
    }

    /// [`Self::load`], also returning the SHA-256 of the exact bytes parsed, for provenance.
    pub fn load_with_sha256(path: &Path) -> Result<(Self, String), Error> {
        let bytes = read_bytes(path)?;
        Ok((Self::from_file_bytes(path, &bytes)?, sha256_hex(&bytes)))
    }

    /// Parses and validates `bytes` read from `path` (errors carry the path): for a caller
    /// that keeps the bytes too — to hash and embed exactly what was parsed.
    pub fn from_file_bytes(path: &Path, bytes: &[u8]) -> Result<Self, Error> {
        parse_bytes(path, bytes, PartialCalibration::from_toml_str)
    }

    /// Writes the file atomically (a reader never sees a half-written calibration).
    pub fn save(&self, path: &Path) -> Result<(), Error> {
        let text = self.to_toml_string().map_err(|e| e.in_file(path))?;
        write_file_atomic(path, text.as_bytes())
    }
}

impl Calibration {
    /// Parses and validates calibration TOML; `[camera]` is required.
    pub fn from_toml_str(text: &str) -> Result<Self, Error> {
        PartialCalibration::from_toml_str(text)?.complete()
    }

    /// Validates and writes calibration TOML, with a header comment saying which sections
    /// are nominal.
    pub fn to_toml_string(&self) -> Result<String, Error> {
        PartialCalibration::from(self.clone()).to_toml_string()
    }

    /// Reads and validates a calibration file; errors carry the path.
    pub fn load(path: &Path) -> Result<Self, Error> {
        parse_file(path, Calibration::from_toml_str)
    }

    /// [`Self::load`], also returning the SHA-256 of the exact bytes parsed, for provenance.
    pub fn load_with_sha256(path: &Path) -> Result<(Self, String), Error> {
        let bytes = read_bytes(path)?;
        let calibration = parse_bytes(path, &bytes, Calibration::from_toml_str)?;
        Ok((calibration, sha256_hex(&bytes)))
    }

    /// Writes the file atomically (a reader never sees a half-written calibration).
    pub fn save(&self, path: &Path) -> Result<(), Error> {
        PartialCalibration::from(self.clone()).save(path)
    }
}

/// Looks at `version` before anything else, so a file from a newer build is reported as such
/// rather than as a list of unknown fields.
fn check_version(text: &str) -> Result<(), Error> {
    let table: toml::Table = toml::from_str(text).map_err(|e| syntax_error(text, &e))?;
    let message = match table.get("version") {
        None => "missing field".to_string(),
        Some(toml::Value::Integer(v)) if *v == i64::from(FORMAT_VERSION) => return Ok(()),
        Some(toml::Value::Integer(v)) => format!(
            "unsupported calibration file version {v}; this build reads version {FORMAT_VERSION}"
        ),
        Some(other) => format!("must be an integer, got {other}"),
    };
    Err(Error::field("version", message))
}

fn line_of(text: &str, span: Option<std::ops::Range<usize>>) -> Option<usize> {
    Some(line_at(text.as_bytes(), span?.start))
}

fn syntax_error(text: &str, e: &toml::de::Error) -> Error {
    ErrorKind::Syntax {
        line: line_of(text, e.span()),
        message: e.message().to_string(),
    }
    .into()
}

/// Turns serde's error plus the path where it happened into a field error. serde reports a
/// missing field at its parent (`camera: missing field `fx``); it is moved to the field
/// itself (`camera.fx: missing field`) so every error starts with the offending field.
fn field_error(text: &str, e: serde_path_to_error::Error<toml::de::Error>) -> Error {
    let parent = e.path().to_string();
    let inner = e.into_inner();
    let message = inner.message();
    let missing = message
        .strip_prefix("missing field `")
        .and_then(|rest| rest.strip_suffix('`'));
    let (field, message) = match (missing, parent.as_str()) {
        (Some(name), "." | "") => (name.to_string(), "missing field".to_string()),
        (Some(name), _) => (format!("{parent}.{name}"), "missing field".to_string()),
        (None, _) => (parent, message.to_string()),
    };
    ErrorKind::Field {
        field,
        message,
        line: line_of(text, inner.span()),
    }
    .into()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rig::camera::tests::arb_camera;
    use crate::rig::estimation::tests::example as estimation_example;
    use crate::rig::{InputFile, Residuals, RigidTransform};
    use proptest::prelude::*;

    /// The example of `docs/formats.md` ("Calibration file", "Example"): the nominal pose and
    /// one estimation table. Read from the document so the two cannot drift apart.
    fn documented_example() -> &'static str {
        const DOC: &str = include_str!("../../../../docs/formats.md");
        let section = &DOC[DOC
            .find("## Calibration file")
            .expect("the calibration file section")..];
        let example = &section[section.find("### Example").expect("its example")..];
        let start = example.find("```toml\n").expect("a toml block") + "```toml\n".len();
        let len = example[start..].find("```").expect("the block's end");
        &example[start..start + len]
    }

    fn documented_calibration() -> Calibration {
        let mut c = Calibration::nominal();
        c.paper_model = Some(PaperModel {
            cx: [111.2, 479.1, 254.7, 39.0],
            cy: [175.8, 550.4, 235.3, 19.8],
        });
        c.estimation.insert(Section::Camera, estimation_example());
        c
    }

    /// The error for the documented example with `from` replaced by `to`.
    fn error_for_edit(from: &str, to: &str) -> Error {
        assert!(documented_example().contains(from), "{from}");
        let text = documented_example().replacen(from, to, 1);
        Calibration::from_toml_str(&text).expect_err(to)
    }

    #[test]
    fn documented_example_parses() {
        let c = Calibration::from_toml_str(documented_example()).expect("the documented example");
        assert_eq!(c, documented_calibration());
        assert_eq!(
            c.nominal_sections(),
            [
                Section::CameraFromRig,
                Section::Scanner,
                Section::PaperModel
            ]
        );
    }

    #[test]
    fn a_file_without_the_servo_deadband_loads_with_none_and_one_with_it_keeps_it() {
        // The documented example leaves the optional deadband out.
        let c = Calibration::from_toml_str(documented_example()).expect("without the deadband");
        assert_eq!(c.scanner.servo_deadband_us, 0.0);
        let text = documented_example().replacen(
            "servo_lag_s = 0.0",
            "servo_lag_s = 0.0\nservo_deadband_us = 3.25",
            1,
        );
        let c = Calibration::from_toml_str(&text).expect("with the deadband");
        assert_eq!(c.scanner.servo_deadband_us, 3.25);
        let written = c.to_toml_string().expect("valid");
        assert!(
            written.contains("\nservo_deadband_us = 3.25\n"),
            "{written}"
        );
        assert_eq!(Calibration::from_toml_str(&written).expect("reads back"), c);
    }

    #[test]
    fn a_file_without_camera_reads_as_partial_and_is_refused_as_complete() {
        let start = documented_example().find("[camera]").expect("camera");
        let end = documented_example()
            .find("[camera_from_rig]")
            .expect("next");
        let text = format!(
            "{}{}",
            &documented_example()[..start],
            &documented_example()[end..]
        )
        .replace("[estimation.camera]", "[estimation.scanner]");
        let partial = PartialCalibration::from_toml_str(&text).expect("partial");
        assert_eq!(partial.camera, None);
        assert_eq!(partial.scanner, ScannerMechanics::nominal());
        let e = Calibration::from_toml_str(&text).expect_err("no camera");
        assert_eq!(e.field_path(), Some("camera"));
        assert_eq!(
            e.to_string(),
            "camera: missing section: the raw-image intrinsics"
        );
        let written = partial.to_toml_string().expect("writes");
        assert!(!written.contains("\n[camera]\n"), "{written}");
        assert!(written.contains("# No [camera]"), "{written}");
        assert_eq!(
            PartialCalibration::from_toml_str(&written).expect("reads back"),
            partial
        );
    }

    #[test]
    fn written_file_has_the_documented_layout_and_reads_back() {
        let c = documented_calibration();
        let text = c.to_toml_string().expect("valid");
        for header in [
            "version = 1\n",
            "\n[camera]\n",
            "\n[camera_from_rig]\n",
            "\n[scanner]\n",
            "\n[paper_model]\n",
            "\n[estimation.camera]\n",
            "distortion = [-0.21, 0.08, 0.0007, -0.0004, -0.012]\n",
            "# Nominal (not estimated) sections: camera_from_rig, scanner, paper_model.\n",
        ] {
            assert!(text.contains(header), "{header:?} in\n{text}");
        }
        assert_eq!(Calibration::from_toml_str(&text).expect("reads back"), c);
    }

    #[test]
    fn every_toml_error_names_its_field() {
        let cases = [
            ("fx = 585.0", "fx = -3.0", "camera.fx"),
            ("fx = 585.0", "fx = nan", "camera.fx"),
            ("fy = 583.2", "fy = 0.0", "camera.fy"),
            ("width = 752", "width = 0", "camera.width"),
            ("height = 480", "height = -1", "camera.height"),
            ("cx = 371.3", "cx = 7000.0", "camera.cx"),
            ("cy = 244.9", "cy = inf", "camera.cy"),
            ("fx = 585.0\n", "", "camera.fx"),
            ("fx = 585.0", "fx = 585.0\nfocal = 1.0", "camera.focal"),
            ("fx = 585.0", "fx = \"585\"", "camera.fx"),
            ("\"plumb_bob\"", "\"fisheye\"", "camera.model"),
            ("-0.0004, -0.012]", "-0.0004]", "camera.distortion"),
            ("0.08, 0.0007", "nan, 0.0007", "camera.distortion[1]"),
            (
                "time_offset_s = 0.0",
                "time_offset_s = nan",
                "camera.time_offset_s",
            ),
            (
                "[0.5, -0.5, 0.5, 0.5]",
                "[0.5, -0.5, 0.5, 0.6]",
                "camera_from_rig.rotation_xyzw",
            ),
            (
                "[0.0, 0.1, 0.0]",
                "[0.0, 0.1]",
                "camera_from_rig.translation_m",
            ),
            (
                "servo_gain_rad_per_us = 0.001745",
                "servo_gain_rad_per_us = 0.0",
                "scanner.servo_gain_rad_per_us",
            ),
            ("dx_m = 0.090\n", "", "scanner.dx_m"),
            (
                "servo_lag_s = 0.0",
                "servo_lag_s = -0.5",
                "scanner.servo_lag_s",
            ),
            (
                "servo_lag_s = 0.0",
                "servo_lag_s = 0.0\nservo_deadband_us = -1.0",
                "scanner.servo_deadband_us",
            ),
            (
                "servo_lag_s = 0.0",
                "servo_lag_s = 0.0\nservo_deadband_us = nan",
                "scanner.servo_deadband_us",
            ),
            (
                "servo_lag_s = 0.0",
                "servo_lag_s = 0.0\nservo_deadband = 3.0",
                "scanner.servo_deadband",
            ),
            (
                "cy = [175.8, 550.4,",
                "cy = [175.8, 0.0,",
                "paper_model.cy[1]",
            ),
            ("version = 1\n", "", "version"),
            ("version = 1", "version = 2", "version"),
            ("version = 1", "version = \"1\"", "version"),
            (
                "[estimation.camera]",
                "[estimation.lens]",
                "estimation.lens",
            ),
            (
                "method = \"zhang+lm\"",
                "method = \"zhang+lm\"\nmethd = 1",
                "estimation.camera.methd",
            ),
            (
                "date = \"2024-05-01T12:00:00Z\"",
                "date = \"May 1st\"",
                "estimation.camera.date",
            ),
            (
                "sha256 = \"abab",
                "sha256 = \"zzab",
                "estimation.camera.inputs[0].sha256",
            ),
            ("rms = 0.15", "rms = nan", "estimation.camera.residuals.rms"),
            (", unit = \"px\"", "", "estimation.camera.residuals.unit"),
            ("fx = 0.4", "fx = -0.4", "estimation.camera.std_dev.fx"),
            ("[paper_model]", "[extra_section]", "extra_section"),
        ];
        for (from, to, field) in cases {
            let e = error_for_edit(from, to);
            assert_eq!(e.field_path(), Some(field), "{to:?} gave {e}");
            assert!(e.to_string().contains(field), "{e}");
        }
    }

    #[test]
    fn error_messages_read_well() {
        let e = error_for_edit("fx = 585.0", "fx = -3");
        assert_eq!(
            e.to_string(),
            "camera.fx: focal length must be positive, got -3"
        );
        let e = error_for_edit("fx = 585.0\n", "");
        assert_eq!(e.to_string(), "line 2: camera.fx: missing field");
        let e = error_for_edit("version = 1", "version = 2");
        assert_eq!(
            e.to_string(),
            "version: unsupported calibration file version 2; this build reads version 1"
        );
    }

    #[test]
    fn syntax_errors_give_the_line() {
        let e = error_for_edit("[scanner]", "[scanner");
        match e.kind() {
            ErrorKind::Syntax { line, .. } => assert_eq!(*line, Some(15)),
            other => panic!("expected a syntax error, got {other:?}"),
        }
    }

    #[test]
    fn load_errors_carry_the_path() {
        let dir = tempfile::tempdir().expect("tempdir");
        let path = dir.path().join("calibration.toml");
        std::fs::write(
            &path,
            documented_example().replacen("fx = 585.0", "fx = -3", 1),
        )
        .expect("write");
        let e = Calibration::load(&path).expect_err("bad fx");
        assert_eq!(e.path(), Some(path.as_path()));
        assert_eq!(
            e.to_string(),
            format!(
                "{}: camera.fx: focal length must be positive, got -3",
                path.display()
            )
        );
        let missing = dir.path().join("absent.toml");
        let e = Calibration::load(&missing).expect_err("absent");
        assert!(
            e.to_string().starts_with(&missing.display().to_string()),
            "{e}"
        );
        std::fs::write(&path, [0xff, 0xfe]).expect("write");
        let e = Calibration::load_with_sha256(&path).expect_err("binary");
        assert_eq!(e.path(), Some(path.as_path()));
    }

    #[test]
    fn save_then_load_with_sha256() {
        let dir = tempfile::tempdir().expect("tempdir");
        let path = dir.path().join("calibration.toml");
        let c = documented_calibration();
        c.save(&path).expect("save");
        let (back, sha) = Calibration::load_with_sha256(&path).expect("load");
        assert_eq!(back, c);
        assert_eq!(sha, sha256_hex(&std::fs::read(&path).expect("read")));
    }

    #[test]
    fn bytes_read_once_parse_as_the_file_loads_and_errors_name_the_file() {
        let dir = tempfile::tempdir().expect("tempdir");
        let path = dir.path().join("calibration.toml");
        documented_calibration().save(&path).expect("save");
        let bytes = std::fs::read(&path).expect("read");
        let parsed = PartialCalibration::from_file_bytes(&path, &bytes).expect("parses");
        assert_eq!(parsed, PartialCalibration::load(&path).expect("loads"));
        let e = PartialCalibration::from_file_bytes(&path, b"version = \"x\"").expect_err("bad");
        assert_eq!(e.path(), Some(path.as_path()));
    }

    #[test]
    fn invalid_values_are_not_saved() {
        let dir = tempfile::tempdir().expect("tempdir");
        let path = dir.path().join("calibration.toml");
        let mut c = Calibration::nominal();
        c.camera.fx = f64::NAN;
        let e = c.save(&path).expect_err("nan");
        assert_eq!(e.field_path(), Some("camera.fx"));
        assert_eq!(e.path(), Some(path.as_path()));
        assert!(!path.exists());
    }

    prop_compose! {
        fn arb_estimation()(
            method in "[a-z+-]{1,12}", notes in "[ -~]{0,30}",
            files in prop::collection::vec(("[a-z_./]{1,20}", prop::array::uniform32(any::<u8>())), 0..3),
            mean in 0.0f64..10.0, rms in 0.0f64..10.0, max in 0.0f64..10.0,
            std_dev in prop::collection::btree_map("[a-z_]{1,10}", 0.0f64..1.0, 0..4),
        ) -> Estimation {
            Estimation {
                method, notes,
                date: "2025-01-31T23:59:59.5+01:00".into(),
                inputs: files.into_iter().map(|(file, bytes)| InputFile { file, sha256: sha256_hex(&bytes) }).collect(),
                residuals: Residuals { mean, rms, max, unit: "px".into() },
                std_dev,
            }
        }
    }

    prop_compose! {
        fn arb_calibration()(
            camera in arb_camera(),
            q in prop::array::uniform4(-1.0f64..1.0).prop_filter("non-zero", |q| q.iter().map(|c| c * c).sum::<f64>() > 0.01),
            translation_m in prop::array::uniform3(-2.0f64..2.0),
            mechanics in (-0.5f64..0.5, -0.5f64..0.5, -1.0f64..1.0, prop_oneof![-0.01f64..-1e-5, 1e-5f64..0.01], 0.0f64..0.5, 0.0f64..20.0),
            paper_model in proptest::option::of((prop::array::uniform4(-500.0f64..500.0), prop::array::uniform4(-500.0f64..500.0))),
            estimated in prop::collection::btree_map(0usize..4, arb_estimation(), 0..4),
        ) -> Calibration {
            let (dx_m, dz_m, servo_zero_rad, servo_gain_rad_per_us, servo_lag_s, servo_deadband_us) = mechanics;
            let paper_model = paper_model.map(|(mut cx, mut cy)| {
                cx[1] = cx[1].abs() + 1.0;
                cy[1] = cy[1].abs() + 1.0;
                PaperModel { cx, cy }
            });
            let estimation = estimated
                .into_iter()
                .map(|(i, e)| (Section::ALL[i], e))
                .filter(|(s, _)| *s != Section::PaperModel || paper_model.is_some())
                .collect();
            let norm = q.iter().map(|c| c * c).sum::<f64>().sqrt();
            Calibration {
                camera,
                camera_from_rig: RigidTransform { rotation_xyzw: q.map(|c| c / norm), translation_m },
                scanner: ScannerMechanics { dx_m, dz_m, servo_zero_rad, servo_gain_rad_per_us, servo_lag_s, servo_deadband_us },
                paper_model,
                estimation,
            }
        }
    }

    proptest! {
        #[test]
        fn toml_round_trip(c in arb_calibration()) {
            let text = c.to_toml_string().expect("valid calibration writes");
            let back = Calibration::from_toml_str(&text).expect("written calibration reads");
            prop_assert_eq!(back, c);
        }
    }
}
