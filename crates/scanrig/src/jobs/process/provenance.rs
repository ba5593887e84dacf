//! What a processed file was made from: the `scanrig.provenance` metadata record.
//!
//! Inputs and calibration are identified by SHA-256 of their bytes, so a processed file can be
//! traced to the exact raw recording and calibration that made it, even after renames.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::Serialize;

use scanrig_core::rig::rfc3339_utc;
use scanrig_sweep::SweepOptions;

use crate::fuse::FuseOptions;

/// A file identified by content.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct HashedFile {
    pub file: PathBuf,
    pub sha256: String,
    pub bytes: u64,
}

impl HashedFile {
    /// Hashes `path`, a file or a URL of remote storage ([`scanrig_log::source::sha256`]).
    pub fn read(path: &Path) -> Result<Self, scanrig_log::LogError> {
        let (sha256, bytes) = scanrig_log::source::sha256(path)?;
        Ok(HashedFile {
            file: path.to_path_buf(),
            sha256,
            bytes,
        })
    }

    /// Hashes every file the recording at `path` is made of: the file, a rosbag2 folder's
    /// metadata and storage files, or the objects a URL stands for
    /// ([`scanrig_log::recording_files`]).
    pub fn recording(path: &Path) -> Result<Vec<Self>, scanrig_log::LogError> {
        scanrig_log::recording_files(path)?
            .iter()
            .map(|file| Self::read(file))
            .collect()
    }

    /// [`Self::recording`] of each of `inputs`, in order: the parts of one recording.
    pub fn recordings(inputs: &[PathBuf]) -> Result<Vec<Self>, scanrig_log::LogError> {
        let mut hashed = Vec::new();
        for input in inputs {
            hashed.extend(Self::recording(input)?);
        }
        Ok(hashed)
    }
}

/// The version every provenance record names (`tool_version`).
pub const TOOL_VERSION: &str = env!("CARGO_PKG_VERSION");

/// Every setting of `process` that shapes its outputs, in the provenance's `parameters`
/// (docs/formats.md, "Provenance"). Serialised by serde, field by field, so two results were
/// made with the same parameters exactly when their `parameters` JSON values are equal —
/// the comparison `batch` makes before skipping a finished result.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ProcessParameters {
    /// The laser's record (`scip`, or a LaserScan topic).
    pub laser: String,
    /// The tilt's record (`servo`, a JointState joint, or `tf:FIXED:LASER`).
    pub tilt: String,
    /// The image topic colours come from; `None`: scanrig's own image topics.
    pub camera: Option<String>,
    /// Seconds after the first scan.
    pub start_s: Option<f64>,
    pub end_s: Option<f64>,
    /// `pcd/` and `depth/` written besides the default outputs.
    pub pcd: bool,
    pub depth_png: bool,
    pub sweep: SweepOptions,
    pub fuse: FuseOptions,
}

/// The key of `parameters` that says where the camera intrinsics came from. It follows from
/// the inputs and the calibration (the file's `[camera]`, else the recording's CameraInfo),
/// so a comparison of parameters that has compared those by hash leaves it out.
pub const INTRINSICS_KEY: &str = "intrinsics";

impl ProcessParameters {
    /// The parameters as JSON.
    pub fn to_json(&self) -> serde_json::Value {
        // Strings, numbers, booleans and options of them: serialising cannot fail.
        serde_json::to_value(self).unwrap_or_default()
    }

    /// The provenance's `parameters`: these, and where the intrinsics came from.
    pub fn with_intrinsics(&self, intrinsics: impl std::fmt::Display) -> serde_json::Value {
        let mut json = self.to_json();
        if let Some(object) = json.as_object_mut() {
            object.insert(INTRINSICS_KEY.into(), intrinsics.to_string().into());
        }
        json
    }
}

/// The `scanrig.provenance` record's content.
#[derive(Debug, Clone, Serialize)]
pub struct Provenance {
    pub inputs: Vec<HashedFile>,
    pub calibration: PathBuf,
    pub calibration_sha256: String,
    /// The processing parameters ([`ProcessParameters::to_json`]).
    pub parameters: serde_json::Value,
    /// How points were projected into the camera (pinhole model, or the paper's eq. 4–5).
    pub projection: String,
}

impl Provenance {
    /// The metadata entries: every value is text (MCAP metadata is a string map); lists and
    /// parameters are JSON.
    pub fn entries(&self) -> BTreeMap<String, String> {
        BTreeMap::from([
            ("tool".into(), "scanrig".into()),
            ("tool_version".into(), TOOL_VERSION.into()),
            (
                "processed_at".into(),
                rfc3339_utc(std::time::SystemTime::now()),
            ),
            // Plain data (paths, strings, integers) always serialises.
            (
                "inputs".into(),
                serde_json::to_string(&self.inputs).unwrap_or_default(),
            ),
            ("calibration".into(), self.calibration.display().to_string()),
            ("calibration_sha256".into(), self.calibration_sha256.clone()),
            ("parameters".into(), self.parameters.to_string()),
            ("projection".into(), self.projection.clone()),
        ])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hashes_by_content() {
        let dir = tempfile::tempdir().expect("temp dir");
        let path = dir.path().join("a.bin");
        std::fs::write(&path, b"abc").expect("written");
        let hashed = HashedFile::read(&path).expect("hashed");
        assert_eq!(
            hashed.sha256,
            "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad"
        );
        assert_eq!(hashed.bytes, 3);
    }
}
