//! `dataset.json`: the versioned manifest of a dataset folder (docs/formats.md, "Dataset
//! manifest"). Every file with its role, size, SHA-256 and media type, and what the files
//! are: recordings, calibrations and processed results, tied together by hash.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

/// The `format` field of every manifest.
pub const FORMAT: &str = "scanrig-dataset";
/// The manifest version this build writes and reads.
pub const VERSION: u32 = 1;

/// A whole manifest.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Manifest {
    /// Always [`FORMAT`].
    pub format: String,
    /// [`VERSION`]; a reader refuses versions it does not know.
    pub version: u32,
    pub title: String,
    pub author: Option<String>,
    /// An SPDX licence expression.
    pub license: Option<String>,
    pub description: Option<String>,
    /// RFC 3339, UTC.
    pub created_at: String,
    /// The scanrig version that wrote the manifest.
    pub tool_version: String,
    /// Every file of the dataset except the manifest, sorted by path.
    pub files: Vec<FileEntry>,
    pub recordings: Vec<Recording>,
    pub calibrations: Vec<CalibrationFile>,
    pub processed: Vec<Processed>,
}

/// One file of the dataset.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FileEntry {
    /// Relative to the dataset folder, `/`-separated.
    pub path: String,
    pub role: Role,
    pub bytes: u64,
    /// 64 lowercase hex digits.
    pub sha256: String,
    pub media_type: String,
}

/// What a file is for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Role {
    /// A raw recording (`raw/`).
    Raw,
    /// A calibration file (`calibration/`).
    Calibration,
    /// An output of `scanrig process` (`processed/NAME/`).
    Processed,
    /// The dataset card (`README.md`).
    Card,
    /// A picture of the card (`preview/`).
    Preview,
}

/// One raw recording file and what it holds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Recording {
    /// The file's manifest path.
    pub path: String,
    pub sha256: String,
    /// RFC 3339, UTC, of the first message; None in a file without messages.
    pub start: Option<String>,
    pub start_ns: Option<u64>,
    pub duration_s: f64,
    pub messages: u64,
    pub topics: Vec<Topic>,
    /// Sweeps started (`/rig/sweep` START events).
    pub sweeps: u64,
    pub devices: Vec<Device>,
    /// The operator's note (`scanrig.recording`).
    pub note: Option<String>,
    /// Messages the recorder dropped, per topic.
    pub drops: BTreeMap<String, u64>,
    /// Stretches when a device fell silent (`scanrig.gaps`).
    pub gaps: Vec<Gap>,
    /// The file was closed properly and has no damage.
    pub complete: bool,
}

/// One topic of a recording.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Topic {
    pub topic: String,
    pub schema: String,
    pub count: u64,
    pub rate_hz: f64,
    pub largest_gap_s: f64,
}

/// A device of the rig, as its recording identifies it.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Device {
    /// `laser`.
    pub kind: String,
    pub model: String,
    pub serial: String,
    pub firmware: String,
}

/// A stretch when a device fell silent.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Gap {
    pub device: String,
    pub from_ns: u64,
    pub to_ns: u64,
    pub reason: String,
}

/// One calibration file and what was estimated in it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CalibrationFile {
    pub path: String,
    pub sha256: String,
    pub estimated: Vec<Estimated>,
}

/// One estimated section of a calibration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Estimated {
    /// `camera`, `extrinsics`, `scanner`, …
    pub section: String,
    pub method: String,
    /// RFC 3339.
    pub date: String,
    pub residual_rms: f64,
    pub residual_max: f64,
    /// `px`, `m`, …
    pub residual_unit: String,
    /// The inputs' SHA-256, as the calibration names them.
    pub inputs: Vec<String>,
}

/// One output folder of `scanrig process` and what it came from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Processed {
    /// The folder's manifest path (`processed/NAME`).
    pub path: String,
    /// Its `processed.mcap`'s manifest path.
    pub processed_mcap: String,
    pub sweeps: u64,
    /// RFC 3339, from its provenance.
    pub processed_at: String,
    pub tool_version: String,
    /// The raw recordings it was made from: manifest paths, matched by SHA-256.
    pub raw: Vec<String>,
    /// The calibration it was made with: manifest path, matched by SHA-256.
    pub calibration: String,
    pub calibration_sha256: String,
    /// The processing parameters (JSON text, as the provenance has them).
    pub parameters: String,
}

impl Manifest {
    /// Parses and checks a manifest's format and version; `origin` names it in errors.
    pub fn from_json(origin: &str, bytes: &[u8]) -> Result<Manifest, crate::DatasetError> {
        let bad = |reason: String| crate::DatasetError::BadManifest {
            path: origin.to_owned(),
            reason,
        };
        let value: serde_json::Value =
            serde_json::from_slice(bytes).map_err(|e| bad(e.to_string()))?;
        match (value.get("format"), value.get("version")) {
            (Some(serde_json::Value::String(f)), _) if f != FORMAT => {
                return Err(bad(format!("format {f:?}, not {FORMAT:?}")));
            }
            (_, Some(v)) if v.as_u64() != Some(u64::from(VERSION)) => {
                return Err(bad(format!(
                    "version {v}; this scanrig reads version {VERSION}"
                )));
            }
            _ => {}
        }
        serde_json::from_value(value).map_err(|e| bad(e.to_string()))
    }

    /// The manifest as written to `dataset.json`: pretty JSON and a final newline.
    pub fn to_json(&self) -> Vec<u8> {
        // Plain data (strings, integers, finite floats) always serialises.
        let mut bytes = serde_json::to_vec_pretty(self).unwrap_or_default();
        bytes.push(b'\n');
        bytes
    }

    /// The file entry at `path`.
    pub fn file(&self, path: &str) -> Option<&FileEntry> {
        self.files.iter().find(|f| f.path == path)
    }

    /// Total bytes of every file.
    pub fn bytes(&self) -> u64 {
        self.files.iter().map(|f| f.bytes).sum()
    }
}
