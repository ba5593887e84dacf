//! Where the recordings of a batch come from, and finding them.
//!
//! * a folder or an `s3://` prefix: every loose recording under it and every dataset in it,
//!   as `scanrig catalog` lists them (MCAP summaries and manifests, never the data);
//!   processed results (`processed.mcap`) are not recordings and are left out, so `OUT_ROOT`
//!   may sit inside a source;
//! * a dataset: its folder (a folder source) or its `dataset.json`;
//! * a catalogue file, the output of `scanrig catalog --json`: its recording and dataset rows.
//!
//! A recording is named by its path relative to its source, `.mcap` and any part number
//! dropped (`site/room_0001.mcap` → `site/room`); a catalogue row by its file's stem; a
//! dataset's recording by the dataset's folder and the file's stem.

use std::path::{Path, PathBuf};

use serde::Deserialize;

use scanrig_dataset::catalog::{catalog, manifest_at};
use scanrig_dataset::{Location, MANIFEST, StoreOptions};

use crate::error::{BatchError, io};
use crate::group::{Part, Recording, group};

/// One `SOURCE` argument.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Source {
    /// A folder or an `s3://` prefix, datasets inside it included.
    Root(Location),
    /// A catalogue file (`scanrig catalog --json`).
    Catalogue(PathBuf),
}

impl Source {
    /// Tells the kinds apart: `s3://…`, a folder, a `dataset.json` (its folder), or another
    /// `.json` file (a catalogue).
    pub fn parse(text: &str) -> Result<Source, BatchError> {
        if text.contains("://") {
            return Ok(Source::Root(Location::parse(text)?));
        }
        let path = Path::new(text);
        let unknown = || BatchError::UnknownSource {
            source_text: text.to_owned(),
        };
        if path.is_dir() {
            return Ok(Source::Root(Location::Folder(path.to_path_buf())));
        }
        if !path.is_file() {
            return Err(BatchError::Io {
                path: path.to_path_buf(),
                source: std::io::Error::from(std::io::ErrorKind::NotFound),
            });
        }
        match (path.file_name(), path.extension()) {
            (Some(name), _) if name == MANIFEST => {
                let dir = path.parent().filter(|d| !d.as_os_str().is_empty());
                Ok(Source::Root(Location::Folder(
                    dir.map_or_else(|| PathBuf::from("."), Path::to_path_buf),
                )))
            }
            (_, Some(ext)) if ext == "json" => Ok(Source::Catalogue(path.to_path_buf())),
            _ => Err(unknown()),
        }
    }
}

/// A catalogue row, as much of it as finding recordings needs.
#[derive(Debug, Deserialize)]
struct CatalogueRow {
    kind: String,
    location: String,
    #[serde(default)]
    bytes: u64,
    #[serde(default)]
    sweeps: u64,
}

/// Every recording of `sources`, sorted by name; two with the same name are refused (their
/// results would share a folder).
pub fn discover(sources: &[Source], options: &StoreOptions) -> Result<Vec<Recording>, BatchError> {
    let mut files: Vec<(String, Part)> = Vec::new();
    for source in sources {
        let rows = match source {
            Source::Root(root) => {
                let found = catalog(std::slice::from_ref(root), options, false)?;
                found
                    .rows
                    .into_iter()
                    .map(|r| CatalogueRow {
                        kind: r.kind.to_owned(),
                        location: r.location,
                        bytes: r.bytes,
                        sweeps: r.sweeps,
                    })
                    .collect()
            }
            Source::Catalogue(path) => read_catalogue(path)?,
        };
        for row in rows {
            let name = |location: &str| match source {
                Source::Root(root) => relative_to(&root.to_string(), location),
                Source::Catalogue(_) => file_name(location).to_owned(),
            };
            match row.kind.as_str() {
                "recording" => files.push((
                    name(&row.location),
                    Part {
                        location: row.location,
                        sha256: None,
                        bytes: row.bytes,
                        sweeps: row.sweeps,
                    },
                )),
                "dataset" => {
                    let dataset = name(&row.location);
                    files.extend(dataset_files(&dataset, &row.location, options)?);
                }
                _ => {} // a processed result: an output, not a recording
            }
        }
    }
    let recordings = group(files);
    refuse_shared_names(&recordings)?;
    Ok(recordings)
}

/// The raw recordings of the dataset at `location`, named `DATASET/STEM`.
fn dataset_files(
    dataset: &str,
    location: &str,
    options: &StoreOptions,
) -> Result<Vec<(String, Part)>, BatchError> {
    let manifest = manifest_at(&Location::parse(location)?, options)?;
    let sizes: std::collections::BTreeMap<&str, u64> = manifest
        .files
        .iter()
        .map(|f| (f.path.as_str(), f.bytes))
        .collect();
    let dataset = if dataset.is_empty() {
        file_name(location)
    } else {
        dataset
    };
    Ok(manifest
        .recordings
        .iter()
        .map(|r| {
            (
                format!("{dataset}/{}", file_name(&r.path)),
                Part {
                    location: join(location, &r.path),
                    sha256: Some(r.sha256.clone()),
                    bytes: sizes.get(r.path.as_str()).copied().unwrap_or(0),
                    sweeps: r.sweeps,
                },
            )
        })
        .collect())
}

fn read_catalogue(path: &Path) -> Result<Vec<CatalogueRow>, BatchError> {
    let text = std::fs::read(path).map_err(io(path))?;
    serde_json::from_slice(&text).map_err(|e| BatchError::BadCatalogue {
        path: path.to_path_buf(),
        reason: e.to_string(),
    })
}

/// `location` relative to `root` (both as the catalogue spells them), `/`-separated.
fn relative_to(root: &str, location: &str) -> String {
    let root = root.trim_end_matches('/');
    location
        .strip_prefix(root)
        .map_or(location, |rest| rest.trim_start_matches('/'))
        .to_owned()
}

/// The last `/`-separated component.
fn file_name(location: &str) -> &str {
    let trimmed = location.trim_end_matches('/');
    trimmed.rsplit('/').next().unwrap_or(trimmed)
}

/// `relative` (a manifest path) inside the folder or prefix `location`.
fn join(location: &str, relative: &str) -> String {
    if location.contains("://") {
        format!("{}/{relative}", location.trim_end_matches('/'))
    } else {
        Path::new(location).join(relative).display().to_string()
    }
}

fn refuse_shared_names(recordings: &[Recording]) -> Result<(), BatchError> {
    for recording in recordings {
        // Parts are in part order, an unnumbered file first: an unnumbered file beside
        // others, or one number twice, means two places gave files of one name.
        let numbers: Vec<Option<u32>> = recording
            .parts
            .iter()
            .map(|p| crate::group::part_of(file_name(&p.location)).1)
            .collect();
        let shared = numbers
            .windows(2)
            .position(|pair| pair[0].is_none() || pair[0] == pair[1]);
        if let Some(i) = shared
            && let (Some(first), Some(second)) =
                (recording.parts.get(i), recording.parts.get(i + 1))
        {
            return Err(duplicate(recording, first, second));
        }
    }
    Ok(())
}

fn duplicate(recording: &Recording, first: &Part, second: &Part) -> BatchError {
    BatchError::DuplicateRecording {
        name: recording.name.clone(),
        first: first.location.clone(),
        second: second.location.clone(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_are_relative_to_the_source() {
        assert_eq!(relative_to("/a/b", "/a/b/site/x.mcap"), "site/x.mcap");
        assert_eq!(
            relative_to("s3://bk/p/", "s3://bk/p/x_0001.mcap"),
            "x_0001.mcap"
        );
        assert_eq!(join("s3://bk/ds", "raw/x.mcap"), "s3://bk/ds/raw/x.mcap");
        assert_eq!(file_name("s3://bk/ds/"), "ds");
    }
}
