//! rosbag2 folders as recordings: a directory holding `metadata.yaml` and the storage files
//! it lists, in either storage plugin — `mcap` (each file an MCAP of the `ros2` profile, read
//! like any other) or `sqlite3` (`.db3`, ROS 2 Humble's default; [`Db3`]).
//!
//! A folder opens wherever a recording does ([`crate::LogReader::open`], [`crate::info()`]), so
//! every command that reads recordings reads bags without code of its own.

mod sqlite;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::Deserialize;

use crate::LogError;
pub use sqlite::Db3;

/// The file that makes a directory a rosbag2 folder.
pub const METADATA_FILE: &str = "metadata.yaml";

/// The storage plugin of a bag.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Storage {
    Mcap,
    Sqlite3,
}

impl Storage {
    /// The plugin's name, as `metadata.yaml` spells it.
    pub fn identifier(self) -> &'static str {
        match self {
            Storage::Mcap => "mcap",
            Storage::Sqlite3 => "sqlite3",
        }
    }
}

/// A rosbag2 folder: its storage plugin and files, from `metadata.yaml`.
#[derive(Debug, Clone)]
pub struct Bag {
    storage: Storage,
    files: Vec<PathBuf>,
    custom_data: BTreeMap<String, String>,
}

/// The parts of `metadata.yaml` scanrig reads; the rest (topics, counts, QoS) the storage
/// files themselves say.
#[derive(Debug, Deserialize)]
struct MetadataFile {
    rosbag2_bagfile_information: BagInformation,
}

#[derive(Debug, Deserialize)]
struct BagInformation {
    storage_identifier: String,
    relative_file_paths: Vec<String>,
    #[serde(default)]
    compression_format: String,
    #[serde(default)]
    compression_mode: String,
    /// rosbag2's free key–value store (ROS 2 Iron and later); absent or null in older bags.
    #[serde(default)]
    custom_data: Option<BTreeMap<String, String>>,
}

impl Bag {
    /// Whether `path` is a rosbag2 folder (a directory with `metadata.yaml`).
    pub fn is_bag(path: &Path) -> bool {
        path.is_dir() && path.join(METADATA_FILE).is_file()
    }

    /// The bag at `path` if it is a folder with `metadata.yaml`, None for any other path.
    pub fn open_if_bag(path: &Path) -> Result<Option<Self>, LogError> {
        if !Self::is_bag(path) {
            return Ok(None);
        }
        Self::open(path).map(Some)
    }

    /// Reads the bag's `metadata.yaml`, checking that every storage file it lists exists.
    pub fn open(dir: &Path) -> Result<Self, LogError> {
        let metadata_path = dir.join(METADATA_FILE);
        let bad = |reason: String| LogError::BadBag {
            path: metadata_path.clone(),
            reason,
        };
        let text = std::fs::read_to_string(&metadata_path).map_err(|source| LogError::Io {
            path: metadata_path.clone(),
            source,
        })?;
        let info = serde_norway::from_str::<MetadataFile>(&text)
            .map_err(|e| bad(format!("not a rosbag2 metadata file: {e}")))?
            .rosbag2_bagfile_information;
        let storage = match info.storage_identifier.as_str() {
            "mcap" => Storage::Mcap,
            "sqlite3" => Storage::Sqlite3,
            other => {
                return Err(bad(format!(
                    "storage_identifier {other:?} is not one scanrig reads (mcap or sqlite3)"
                )));
            }
        };
        if !info.compression_mode.is_empty() && info.compression_mode != "NONE" {
            return Err(bad(format!(
                "the bag is compressed ({} per {}); decompress it first (`ros2 bag convert`)",
                info.compression_format,
                info.compression_mode.to_lowercase()
            )));
        }
        if info.relative_file_paths.is_empty() {
            return Err(bad("relative_file_paths lists no storage file".into()));
        }
        let files: Vec<PathBuf> = info
            .relative_file_paths
            .iter()
            .map(|f| dir.join(f))
            .collect();
        if let Some(missing) = files.iter().find(|f| !f.is_file()) {
            return Err(bad(format!(
                "the storage file {} it lists does not exist",
                missing.display()
            )));
        }
        Ok(Self {
            storage,
            files,
            custom_data: info.custom_data.unwrap_or_default(),
        })
    }

    pub fn storage(&self) -> Storage {
        self.storage
    }

    /// The storage files, in the order `metadata.yaml` lists them.
    pub fn storage_files(&self) -> Vec<PathBuf> {
        self.files.clone()
    }

    /// `custom_data` as MCAP-style metadata records: an entry whose value is a JSON object of
    /// strings is the record of that name (how an MCAP recording's metadata travels in a
    /// bag); the other entries together form the record [`CUSTOM_DATA_RECORD`].
    pub fn metadata_records(&self) -> Vec<mcap::records::Metadata> {
        let mut records = Vec::new();
        let mut plain = BTreeMap::new();
        for (key, value) in &self.custom_data {
            match serde_json::from_str::<BTreeMap<String, String>>(value) {
                Ok(entries) => records.push(mcap::records::Metadata {
                    name: key.clone(),
                    metadata: entries,
                }),
                Err(_) => {
                    plain.insert(key.clone(), value.clone());
                }
            }
        }
        if !plain.is_empty() {
            records.push(mcap::records::Metadata {
                name: CUSTOM_DATA_RECORD.to_owned(),
                metadata: plain,
            });
        }
        records
    }
}

/// The metadata record holding a bag's plain `custom_data` entries.
pub const CUSTOM_DATA_RECORD: &str = "rosbag2.custom_data";

#[cfg(test)]
mod tests {
    use super::*;

    fn bag_with(metadata: &str, files: &[&str]) -> tempfile::TempDir {
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(dir.path().join(METADATA_FILE), metadata).unwrap();
        for f in files {
            std::fs::write(dir.path().join(f), b"").unwrap();
        }
        dir
    }

    const SQLITE_BAG: &str = "rosbag2_bagfile_information:
  version: 5
  storage_identifier: sqlite3
  relative_file_paths:
  - rec_0.db3
  compression_format: ''
  compression_mode: ''
";

    #[test]
    fn a_folder_with_metadata_yaml_is_a_bag_and_lists_its_files() {
        let dir = bag_with(SQLITE_BAG, &["rec_0.db3"]);
        let bag = Bag::open_if_bag(dir.path()).unwrap().unwrap();
        assert_eq!(bag.storage(), Storage::Sqlite3);
        assert_eq!(bag.storage_files(), vec![dir.path().join("rec_0.db3")]);
        assert!(
            Bag::open_if_bag(&dir.path().join("rec_0.db3"))
                .unwrap()
                .is_none()
        );
    }

    #[test]
    fn custom_data_json_objects_become_metadata_records() {
        let with_custom = format!(
            "{SQLITE_BAG}  custom_data:\n    scanrig.urg: '{{\"model\": \"UBG\"}}'\n    operator: ana\n"
        );
        let dir = bag_with(&with_custom, &["rec_0.db3"]);
        let records = Bag::open(dir.path()).unwrap().metadata_records();
        let names: Vec<&str> = records.iter().map(|r| r.name.as_str()).collect();
        assert_eq!(names, ["scanrig.urg", CUSTOM_DATA_RECORD]);
        assert_eq!(records[0].metadata["model"], "UBG");
        assert_eq!(records[1].metadata["operator"], "ana");
    }

    #[test]
    fn a_missing_storage_file_is_named() {
        let dir = bag_with(SQLITE_BAG, &[]);
        let e = Bag::open(dir.path()).unwrap_err().to_string();
        assert!(
            e.contains("metadata.yaml") && e.contains("rec_0.db3"),
            "{e}"
        );
    }

    #[test]
    fn compressed_and_unknown_storages_are_refused_with_the_reason() {
        let compressed = SQLITE_BAG.replace("compression_mode: ''", "compression_mode: FILE");
        let dir = bag_with(&compressed, &["rec_0.db3"]);
        let e = Bag::open(dir.path()).unwrap_err().to_string();
        assert!(e.contains("compressed"), "{e}");
        let other = SQLITE_BAG.replace("sqlite3", "hdf5");
        let dir = bag_with(&other, &["rec_0.db3"]);
        let e = Bag::open(dir.path()).unwrap_err().to_string();
        assert!(e.contains("\"hdf5\""), "{e}");
    }
}
