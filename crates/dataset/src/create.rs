//! `scanrig dataset create`: lays out a dataset folder from recordings, calibrations and
//! processed results, and writes its manifest, card and previews.
//!
//! ```text
//! DIR/raw/NAME.mcap              each --recording
//! DIR/calibration/NAME.toml      each --calibration
//! DIR/processed/NAME/…           what `process` wrote into each --processed folder
//! DIR/preview/NAME.png           a rendered sweep of each processed result beside its frame
//! DIR/preview/NAME.timeline.svg  each recording's topic rates, drops and gaps
//! DIR/README.md                  the card
//! DIR/dataset.json               the manifest, written last
//! ```
//!
//! Inputs are hard-linked where the file system allows, else copied; never moved. Everything
//! is checked before the folder is touched: a processed result whose provenance names a raw
//! file or calibration that is not among the inputs (by SHA-256) is refused.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

use rayon::prelude::*;

use crate::error::{DatasetError, io};
use crate::files::{self, link_or_copy, manifest_path};
use crate::manifest::{FORMAT, FileEntry, Manifest, Processed, Role, VERSION};
use crate::{CARD, MANIFEST, card, describe, preview};

/// The processed file of an output folder of `scanrig process`.
const PROCESSED_MCAP: &str = "processed.mcap";

/// What goes into a dataset.
#[derive(Debug, Clone, Default)]
pub struct CreateOptions {
    pub dir: PathBuf,
    pub recordings: Vec<PathBuf>,
    pub calibrations: Vec<PathBuf>,
    /// Output folders of `scanrig process`.
    pub processed: Vec<PathBuf>,
    /// Defaults to the folder's name.
    pub title: Option<String>,
    pub author: Option<String>,
    /// An SPDX licence expression.
    pub license: Option<String>,
    pub description: Option<String>,
}

/// An input file and where it goes.
struct Placed {
    source: PathBuf,
    entry: String,
    role: Role,
    sha256: String,
    bytes: u64,
}

/// Creates the dataset; returns its manifest.
pub fn create(options: &CreateOptions) -> Result<Manifest, DatasetError> {
    let dir = &options.dir;
    refuse_non_empty(dir)?;
    let placed = plan(options)?;
    let mut manifest = Manifest {
        format: FORMAT.into(),
        version: VERSION,
        title: options.title.clone().unwrap_or_else(|| {
            dir.file_name()
                .map_or("dataset".into(), |n| n.to_string_lossy().into_owned())
        }),
        author: options.author.clone(),
        license: options.license.clone(),
        description: options.description.clone(),
        created_at: scanrig_core::rig::rfc3339_utc(std::time::SystemTime::now()),
        tool_version: env!("CARGO_PKG_VERSION").into(),
        files: Vec::new(),
        recordings: Vec::new(),
        calibrations: Vec::new(),
        processed: Vec::new(),
    };
    for p in placed.iter().filter(|p| p.role == Role::Raw) {
        manifest
            .recordings
            .push(describe::recording(&p.source, &p.entry, &p.sha256)?);
    }
    for p in placed.iter().filter(|p| p.role == Role::Calibration) {
        manifest
            .calibrations
            .push(describe::calibration(&p.source, &p.entry, &p.sha256)?);
    }
    for folder in &options.processed {
        manifest.processed.push(processed(folder, &placed)?);
    }

    std::fs::create_dir_all(dir).map_err(io(dir))?;
    for p in &placed {
        link_or_copy(&p.source, &files::resolve(dir, &p.entry)?)?;
    }
    manifest.files = placed
        .iter()
        .map(|p| FileEntry {
            path: p.entry.clone(),
            role: p.role,
            bytes: p.bytes,
            sha256: p.sha256.clone(),
            media_type: files::media_type(&p.entry).into(),
        })
        .collect();
    let mut written = preview::write_all(dir, &manifest)?;
    let card_path = dir.join(CARD);
    std::fs::write(&card_path, card::render(&manifest, &written)).map_err(io(&card_path))?;
    written.push((CARD.to_owned(), Role::Card));
    for (entry, role) in written {
        let path = files::resolve(dir, &entry)?;
        let (sha256, bytes) = scanrig_core::digest::sha256_file(&path).map_err(io(&path))?;
        manifest.files.push(FileEntry {
            media_type: files::media_type(&entry).into(),
            path: entry,
            role,
            bytes,
            sha256,
        });
    }
    manifest.files.sort_by(|a, b| a.path.cmp(&b.path));
    let manifest_file = dir.join(MANIFEST);
    std::fs::write(&manifest_file, manifest.to_json()).map_err(io(&manifest_file))?;
    Ok(manifest)
}

fn refuse_non_empty(dir: &Path) -> Result<(), DatasetError> {
    match std::fs::read_dir(dir) {
        Ok(entries) => match entries.count() {
            0 => Ok(()),
            _ => Err(DatasetError::NotEmpty {
                path: dir.to_path_buf(),
            }),
        },
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(()),
        Err(e) => Err(io(dir)(e)),
    }
}

/// Every input file with its manifest path and hash (hashed in parallel).
fn plan(options: &CreateOptions) -> Result<Vec<Placed>, DatasetError> {
    let mut wanted: Vec<(PathBuf, String, Role)> = Vec::new();
    let name = |path: &Path| {
        path.file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default()
    };
    for path in &options.recordings {
        wanted.push((path.clone(), format!("raw/{}", name(path)), Role::Raw));
    }
    for path in &options.calibrations {
        wanted.push((
            path.clone(),
            format!("calibration/{}", name(path)),
            Role::Calibration,
        ));
    }
    for folder in &options.processed {
        let base = format!("processed/{}", name(&canonical(folder)?));
        for file in process_outputs(folder)? {
            let Some(relative) = manifest_path(folder, &file) else {
                continue;
            };
            wanted.push((file, format!("{base}/{relative}"), Role::Processed));
        }
    }
    let mut seen = BTreeSet::new();
    for (path, entry, _) in &wanted {
        if !seen.insert(entry.clone()) {
            return Err(DatasetError::DuplicateName {
                path: path.clone(),
                name: entry.clone(),
            });
        }
    }
    wanted
        .into_par_iter()
        .map(|(source, entry, role)| {
            let (sha256, bytes) =
                scanrig_core::digest::sha256_file(&source).map_err(io(&source))?;
            Ok(Placed {
                source,
                entry,
                role,
                sha256,
                bytes,
            })
        })
        .collect()
}

/// The files `scanrig process` wrote into `folder` (`processed.mcap`, `scan.rrd`, `ply/`,
/// `pcd/`, `depth/`); anything else there (the demo keeps its raw recording and
/// calibration beside them) is not part of the result.
fn process_outputs(folder: &Path) -> Result<Vec<PathBuf>, DatasetError> {
    let processed = folder.join(PROCESSED_MCAP);
    if !processed.is_file() {
        return Err(DatasetError::NoProvenance { path: processed });
    }
    let mut found = vec![processed];
    let rrd = folder.join("scan.rrd");
    if rrd.is_file() {
        found.push(rrd);
    }
    for sub in ["ply", "pcd", "depth"] {
        let dir = folder.join(sub);
        if dir.is_dir() {
            found.extend(files::walk(&dir)?);
        }
    }
    Ok(found)
}

fn canonical(path: &Path) -> Result<PathBuf, DatasetError> {
    std::fs::canonicalize(path).map_err(io(path))
}

/// A processed folder, its provenance matched against the placed raw files and calibrations.
fn processed(folder: &Path, placed: &[Placed]) -> Result<Processed, DatasetError> {
    let processed_mcap = folder.join(PROCESSED_MCAP);
    let provenance = describe::provenance(&processed_mcap)?;
    let find = |role: Role, sha256: &str| {
        placed
            .iter()
            .find(|p| p.role == role && p.sha256 == sha256)
            .map(|p| p.entry.clone())
    };
    let mut raw = Vec::new();
    for (file, sha256) in &provenance.inputs {
        raw.push(
            find(Role::Raw, sha256).ok_or_else(|| DatasetError::MissingSource {
                processed: folder.to_path_buf(),
                what: "the raw recording",
                file: file.clone(),
                sha256: sha256.clone(),
                flag: "--recording",
            })?,
        );
    }
    let entry = |key: &str| provenance.entries.get(key).cloned().unwrap_or_default();
    let calibration_sha256 = entry("calibration_sha256");
    let calibration = find(Role::Calibration, &calibration_sha256).ok_or_else(|| {
        DatasetError::MissingSource {
            processed: folder.to_path_buf(),
            what: "the calibration",
            file: entry("calibration"),
            sha256: calibration_sha256.clone(),
            flag: "--calibration",
        }
    })?;
    let base = format!(
        "processed/{}",
        canonical(folder)?
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default()
    );
    Ok(Processed {
        processed_mcap: format!("{base}/{PROCESSED_MCAP}"),
        path: base,
        sweeps: provenance.sweeps,
        processed_at: entry("processed_at"),
        tool_version: entry("tool_version"),
        raw,
        calibration,
        calibration_sha256,
        parameters: entry("parameters"),
    })
}
