//! `scanrig dataset verify`: is a dataset folder exactly what its manifest says?
//!
//! Every listed file is re-hashed (in parallel, streaming) and every MCAP file's records are
//! walked with its chunks decompressed and CRC-checked ([`scanrig_log::walk`]). The report
//! lists missing, changed (size or SHA-256), damaged (an MCAP file whose records or chunks do
//! not check) and unexpected (on disk, not in the manifest) files.

use std::path::{Path, PathBuf};
use std::time::Instant;

use rayon::prelude::*;
use serde::Serialize;

use crate::MANIFEST;
use crate::error::{DatasetError, io};
use crate::files;
use crate::manifest::{FileEntry, Manifest};

/// What `verify` found.
#[derive(Debug, Clone, Serialize)]
pub struct VerifyReport {
    pub dir: PathBuf,
    /// Every listed file is present, unchanged and undamaged, and nothing else is there.
    pub intact: bool,
    /// Files the manifest lists.
    pub files: usize,
    /// Bytes hashed.
    pub bytes: u64,
    pub missing: Vec<String>,
    pub changed: Vec<Changed>,
    pub damaged: Vec<Damaged>,
    pub unexpected: Vec<String>,
    pub elapsed_s: f64,
}

/// A file whose bytes differ from the manifest's.
#[derive(Debug, Clone, Serialize)]
pub struct Changed {
    pub path: String,
    pub bytes: u64,
    pub sha256: String,
    pub found_bytes: u64,
    pub found_sha256: String,
}

/// An MCAP file whose records do not check.
#[derive(Debug, Clone, Serialize)]
pub struct Damaged {
    pub path: String,
    pub damage: Vec<String>,
}

enum Checked {
    Missing,
    Found {
        bytes: u64,
        sha256: String,
        damage: Vec<String>,
    },
}

/// Verifies the dataset in `dir`.
pub fn verify(dir: &Path) -> Result<VerifyReport, DatasetError> {
    let started = Instant::now();
    let manifest_path = dir.join(MANIFEST);
    let text = std::fs::read(&manifest_path).map_err(io(&manifest_path))?;
    let manifest = Manifest::from_json(&manifest_path.display().to_string(), &text)?;
    let checked: Vec<(&FileEntry, Checked)> = manifest
        .files
        .par_iter()
        .map(|entry| Ok((entry, check(dir, entry)?)))
        .collect::<Result<_, DatasetError>>()?;
    let mut report = VerifyReport {
        dir: dir.to_path_buf(),
        intact: false,
        files: manifest.files.len(),
        bytes: 0,
        missing: Vec::new(),
        changed: Vec::new(),
        damaged: Vec::new(),
        unexpected: unexpected(dir, &manifest)?,
        elapsed_s: 0.0,
    };
    for (entry, checked) in checked {
        let Checked::Found {
            bytes,
            sha256,
            damage,
        } = checked
        else {
            report.missing.push(entry.path.clone());
            continue;
        };
        report.bytes += bytes;
        if bytes != entry.bytes || sha256 != entry.sha256 {
            report.changed.push(Changed {
                path: entry.path.clone(),
                bytes: entry.bytes,
                sha256: entry.sha256.clone(),
                found_bytes: bytes,
                found_sha256: sha256,
            });
        }
        if !damage.is_empty() {
            report.damaged.push(Damaged {
                path: entry.path.clone(),
                damage,
            });
        }
    }
    report.intact = report.missing.is_empty()
        && report.changed.is_empty()
        && report.damaged.is_empty()
        && report.unexpected.is_empty();
    report.elapsed_s = started.elapsed().as_secs_f64();
    Ok(report)
}

/// Hashes one file and, for MCAP, walks its records; the two run side by side.
fn check(dir: &Path, entry: &FileEntry) -> Result<Checked, DatasetError> {
    let path = files::resolve(dir, &entry.path)?;
    if !path.exists() {
        return Ok(Checked::Missing);
    }
    let (hashed, damage) = rayon::join(
        || scanrig_core::digest::sha256_file(&path).map_err(io(&path)),
        || match entry.path.ends_with(".mcap") {
            true => mcap_damage(&path),
            false => Ok(Vec::new()),
        },
    );
    let ((sha256, bytes), damage) = (hashed?, damage?);
    Ok(Checked::Found {
        bytes,
        sha256,
        damage,
    })
}

/// Every damaged stretch of an MCAP file, and a missing end, described.
fn mcap_damage(path: &Path) -> Result<Vec<String>, DatasetError> {
    match scanrig_log::info(path) {
        Ok(info) => {
            let mut damage = info.damage;
            if damage.is_empty() && !info.complete {
                damage.push("the file ends without its footer: it was cut short".into());
            }
            Ok(damage)
        }
        Err(scanrig_log::LogError::NotMcap { reason, .. }) => Ok(vec![reason.to_string()]),
        Err(e) => Err(e.into()),
    }
}

/// Files on disk the manifest does not list (the manifest itself aside).
fn unexpected(dir: &Path, manifest: &Manifest) -> Result<Vec<String>, DatasetError> {
    let listed: std::collections::HashSet<&str> =
        manifest.files.iter().map(|f| f.path.as_str()).collect();
    Ok(files::walk(dir)?
        .iter()
        .filter_map(|path| files::manifest_path(dir, path))
        .filter(|entry| entry != MANIFEST && !listed.contains(entry.as_str()))
        .collect())
}
