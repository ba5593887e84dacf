//! How a calibration section was obtained: the `[estimation.<section>]` tables.
//!
//! A section without one holds nominal values. A table records what a user needs to judge
//! and reproduce the estimate: the method, when, from which files (by SHA-256), how well the
//! model fits (residuals) and how certain each parameter is (standard deviations).

use std::collections::BTreeMap;
use std::fmt;
use std::time::{SystemTime, UNIX_EPOCH};

use serde::{Deserialize, Deserializer, Serialize, Serializer, de};

use super::{Error, check};

/// A section of the calibration file that a method can estimate.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Section {
    Camera,
    CameraFromRig,
    Scanner,
    PaperModel,
}

impl Section {
    /// Every section, in file order.
    pub const ALL: [Section; 4] = [
        Section::Camera,
        Section::CameraFromRig,
        Section::Scanner,
        Section::PaperModel,
    ];
    const NAMES: [&'static str; 4] = ["camera", "camera_from_rig", "scanner", "paper_model"];

    /// The table name in the file (`camera_from_rig`, …).
    pub fn name(self) -> &'static str {
        Self::NAMES[self as usize]
    }

    /// The section with this table name.
    pub fn from_name(name: &str) -> Option<Section> {
        Self::ALL.into_iter().find(|s| s.name() == name)
    }
}

impl fmt::Display for Section {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl Serialize for Section {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        serializer.serialize_str(self.name())
    }
}

/// Deserialised from a plain string (not serde's enum protocol) so that an unknown table
/// such as `[estimation.lens]` is reported with its name in the field path.
impl<'de> Deserialize<'de> for Section {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        struct Name;
        impl de::Visitor<'_> for Name {
            type Value = Section;
            fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str("a calibration section name")
            }
            fn visit_str<E: de::Error>(self, name: &str) -> Result<Section, E> {
                Section::from_name(name).ok_or_else(|| E::unknown_variant(name, &Section::NAMES))
            }
        }
        deserializer.deserialize_str(Name)
    }
}

/// Provenance and quality of one estimated section.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Estimation {
    /// What produced the values, e.g. `"zhang+lm"`, `"pnp-ransac+lm"`, `"paper-eq4-5"`.
    pub method: String,
    /// When, as an RFC 3339 date-time (see [`rfc3339_utc`]).
    pub date: String,
    /// Anything a reader should know (data set, operator remarks).
    #[serde(default)]
    pub notes: String,
    /// The files the estimate was computed from.
    pub inputs: Vec<InputFile>,
    pub residuals: Residuals,
    /// One standard deviation of each estimated parameter, by parameter name (e.g. `fx`),
    /// in that parameter's unit.
    #[serde(default)]
    pub std_dev: BTreeMap<String, f64>,
}

/// An input file, identified by content.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InputFile {
    /// File name as the user knows it (not necessarily a path on this machine).
    pub file: String,
    /// SHA-256 of the file's bytes, 64 lowercase hex digits.
    pub sha256: String,
}

/// Statistics of the fit's residual magnitudes (all ≥ 0, in `unit`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Residuals {
    pub mean: f64,
    pub rms: f64,
    pub max: f64,
    /// `"px"` for reprojection errors, `"m"` for point-to-plane distances, …
    pub unit: String,
}

/// The standard deviations of a rigid pose by the names the file uses:
/// `rotation_{x,y,z}_deg` and `translation_{x,y,z}_m`.
pub fn pose_std_dev(rotation_deg: [f64; 3], translation_m: [f64; 3]) -> BTreeMap<String, f64> {
    let mut std_dev = BTreeMap::new();
    for (i, axis) in ["x", "y", "z"].into_iter().enumerate() {
        std_dev.insert(format!("rotation_{axis}_deg"), rotation_deg[i]);
        std_dev.insert(format!("translation_{axis}_m"), translation_m[i]);
    }
    std_dev
}

impl Estimation {
    /// Rejects empty names, malformed dates and hashes, and nonsense statistics.
    pub fn validate(&self) -> Result<(), Error> {
        non_empty("method", &self.method)?;
        if !is_rfc3339(&self.date) {
            return Err(Error::field(
                "date",
                format!(
                    "must be an RFC 3339 date-time such as 2024-05-01T12:00:00Z, got {:?}",
                    self.date
                ),
            ));
        }
        for (i, input) in self.inputs.iter().enumerate() {
            input
                .validate()
                .map_err(|e| e.within(&format!("inputs[{i}]")))?;
        }
        self.residuals
            .validate()
            .map_err(|e| e.within("residuals"))?;
        for (name, &sigma) in &self.std_dev {
            check::non_negative(name, "standard deviation", sigma)
                .map_err(|e| e.within("std_dev"))?;
        }
        Ok(())
    }
}

impl InputFile {
    fn validate(&self) -> Result<(), Error> {
        non_empty("file", &self.file)?;
        let is_hex = |c: char| c.is_ascii_digit() || ('a'..='f').contains(&c);
        if self.sha256.len() == 64 && self.sha256.chars().all(is_hex) {
            Ok(())
        } else {
            Err(Error::field(
                "sha256",
                format!("must be 64 lowercase hex digits, got {:?}", self.sha256),
            ))
        }
    }
}

impl Residuals {
    fn validate(&self) -> Result<(), Error> {
        check::non_negative("mean", "residual", self.mean)?;
        check::non_negative("rms", "residual", self.rms)?;
        check::non_negative("max", "residual", self.max)?;
        non_empty("unit", &self.unit)
    }
}

fn non_empty(field: &str, value: &str) -> Result<(), Error> {
    if value.trim().is_empty() {
        Err(Error::field(field, "must not be empty"))
    } else {
        Ok(())
    }
}

/// Whether `s` is an RFC 3339 date-time: `YYYY-MM-DDTHH:MM:SS[.frac](Z|±HH:MM)`.
fn is_rfc3339(s: &str) -> bool {
    let b = s.as_bytes();
    let num = |range: std::ops::Range<usize>, max: u32| -> Option<u32> {
        let digits = b.get(range)?;
        let v = digits.iter().try_fold(0u32, |acc, &d| {
            d.is_ascii_digit().then(|| acc * 10 + u32::from(d - b'0'))
        })?;
        (v <= max).then_some(v)
    };
    let at = |i: usize, allowed: &[u8]| b.get(i).is_some_and(|c| allowed.contains(c));
    let date_time_ok = num(0..4, 9999).is_some()
        && at(4, b"-")
        && num(5..7, 12).is_some_and(|m| m >= 1)
        && at(7, b"-")
        && num(8..10, 31).is_some_and(|d| d >= 1)
        && at(10, b"Tt ")
        && num(11..13, 23).is_some()
        && at(13, b":")
        && num(14..16, 59).is_some()
        && at(16, b":")
        && num(17..19, 60).is_some();
    if !date_time_ok {
        return false;
    }
    let mut i = 19;
    if at(i, b".") {
        let digits = b[i + 1..].iter().take_while(|c| c.is_ascii_digit()).count();
        if digits == 0 {
            return false;
        }
        i += 1 + digits;
    }
    match b.get(i) {
        Some(b'Z' | b'z') => i + 1 == b.len(),
        Some(b'+' | b'-') => {
            num(i + 1..i + 3, 23).is_some()
                && at(i + 3, b":")
                && num(i + 4..i + 6, 59).is_some()
                && i + 6 == b.len()
        }
        _ => false,
    }
}

/// `time` as an RFC 3339 UTC date-time with whole seconds, e.g. `2024-05-01T12:00:00Z`, for
/// [`Estimation::date`].
pub fn rfc3339_utc(time: SystemTime) -> String {
    let secs = match time.duration_since(UNIX_EPOCH) {
        Ok(after) => after.as_secs() as i64,
        Err(before) => -(before.duration().as_secs_f64().ceil() as i64),
    };
    let (days, secs_of_day) = (secs.div_euclid(86_400), secs.rem_euclid(86_400));
    // Civil date from days since 1970-01-01 (H. Hinnant's algorithm, proleptic Gregorian).
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let day = doy - (153 * mp + 2) / 5 + 1;
    let month = if mp < 10 { mp + 3 } else { mp - 9 };
    let year = yoe + era * 400 + i64::from(month <= 2);
    format!(
        "{year:04}-{month:02}-{day:02}T{:02}:{:02}:{:02}Z",
        secs_of_day / 3600,
        secs_of_day / 60 % 60,
        secs_of_day % 60
    )
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use std::time::Duration;

    /// A valid estimation table, for tests of the types that hold one.
    pub(crate) fn example() -> Estimation {
        Estimation {
            method: "zhang+lm".into(),
            date: "2024-05-01T12:00:00Z".into(),
            notes: "24 views".into(),
            inputs: vec![InputFile {
                file: "board.mcap".into(),
                sha256: "ab".repeat(32),
            }],
            residuals: Residuals {
                mean: 0.12,
                rms: 0.15,
                max: 0.6,
                unit: "px".into(),
            },
            std_dev: BTreeMap::from([("fx".into(), 0.4), ("cx".into(), 0.3)]),
        }
    }

    #[test]
    fn rfc3339_dates_are_recognised() {
        for ok in [
            "2024-05-01T12:00:00Z",
            "2024-05-01t12:00:00.125z",
            "2024-05-01 12:00:00+02:00",
            "1999-12-31T23:59:60-11:30",
        ] {
            assert!(is_rfc3339(ok), "{ok}");
        }
        for bad in [
            "",
            "2024-05-01",
            "2024-13-01T12:00:00Z",
            "2024-05-01T12:00:00",
            "2024-05-01T12:00:00.Z",
            "2024-05-01T24:00:00Z",
            "2024-05-01T12:00:00+0200",
            "2024-05-01T12:00:00Zjunk",
            "yesterday",
        ] {
            assert!(!is_rfc3339(bad), "{bad}");
        }
    }

    #[test]
    fn rfc3339_utc_formats_known_instants() {
        assert_eq!(rfc3339_utc(UNIX_EPOCH), "1970-01-01T00:00:00Z");
        let t = UNIX_EPOCH + Duration::from_secs(1_709_210_096); // leap day
        assert_eq!(rfc3339_utc(t), "2024-02-29T12:34:56Z");
        let before = UNIX_EPOCH - Duration::from_secs(1);
        assert_eq!(rfc3339_utc(before), "1969-12-31T23:59:59Z");
        assert!(is_rfc3339(&rfc3339_utc(SystemTime::now())));
    }

    #[test]
    fn validation_names_each_field() {
        let mut cases: Vec<(&str, Estimation)> = Vec::new();
        let mut e = example();
        e.method.clear();
        cases.push(("method", e));
        let mut e = example();
        e.date = "May 1st".into();
        cases.push(("date", e));
        let mut e = example();
        e.inputs[0].sha256 = "AB".repeat(32);
        cases.push(("inputs[0].sha256", e));
        let mut e = example();
        e.inputs[0].file = " ".into();
        cases.push(("inputs[0].file", e));
        let mut e = example();
        e.residuals.rms = f64::NAN;
        cases.push(("residuals.rms", e));
        let mut e = example();
        e.residuals.unit.clear();
        cases.push(("residuals.unit", e));
        let mut e = example();
        e.std_dev.insert("fy".into(), -1.0);
        cases.push(("std_dev.fy", e));
        for (field, e) in cases {
            assert_eq!(e.validate().expect_err(field).field_path(), Some(field));
        }
        assert!(example().validate().is_ok());
    }

    #[test]
    fn section_names_round_trip() {
        for s in Section::ALL {
            assert_eq!(Section::from_name(s.name()), Some(s));
        }
        assert_eq!(Section::from_name("lens"), None);
    }
}
