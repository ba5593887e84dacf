//! `scanrig dataset pull URL DIR`: copies a dataset from a [`Location`] into a folder.
//!
//! The manifest is read first and every entry checked before anything is written: one that
//! would land outside `DIR` (`..`, an absolute path, a symbolic link on its way) is refused.
//! Each file is downloaded under a temporary name beside its place, hashed as it arrives,
//! and renamed into place only when its size and SHA-256 match the manifest; a file already
//! in place with the right hash is kept. An object that does not match (changed on the
//! server) is reported, and the manifest is then not written, so the folder never looks
//! complete.

use std::path::{Path, PathBuf};
use std::time::Instant;

use futures::{StreamExt, TryStreamExt};
use object_store::ObjectStoreExt;
use serde::Serialize;

use crate::error::{DatasetError, io};
use crate::manifest::{FileEntry, Manifest};
use crate::store::{Location, Store, StoreOptions};
use crate::transfer::{self, FILES_AT_ONCE};
use crate::verify::Changed;
use crate::{MANIFEST, files};

/// What `pull` did.
#[derive(Debug, Clone, Serialize)]
pub struct PullReport {
    pub source: String,
    pub dir: PathBuf,
    pub files: usize,
    /// Every file arrived and matched the manifest, which was written last.
    pub complete: bool,
    pub downloaded: Vec<String>,
    /// Already in place with the right SHA-256.
    pub skipped: Vec<String>,
    /// Objects whose bytes do not match the manifest (not written).
    pub changed: Vec<Changed>,
    pub bytes_downloaded: u64,
    pub elapsed_s: f64,
}

enum Pulled {
    Downloaded(u64),
    Skipped,
    Changed(Changed),
}

/// Pulls the dataset at `source` into `dir`.
pub fn pull(
    source: &Location,
    dir: &Path,
    options: &StoreOptions,
) -> Result<PullReport, DatasetError> {
    let started = Instant::now();
    let store = Store::open(source, options, false)?;
    let runtime = transfer::runtime()?;
    let manifest_bytes = runtime.block_on(async {
        transfer::check_reachable(&store).await?;
        let object = store.object(MANIFEST);
        let got = store.store.get(&object).await;
        match got {
            Ok(result) => result
                .bytes()
                .await
                .map_err(|e| store.error(Some(object.as_ref()), e)),
            Err(object_store::Error::NotFound { .. }) => Err(DatasetError::Store {
                location: source.to_string(),
                message: format!(
                    "no {MANIFEST} there: not a dataset, or its push has not finished"
                ),
            }),
            Err(e) => Err(store.error(Some(object.as_ref()), e)),
        }
    })?;
    let origin = format!("{source}/{MANIFEST}");
    let manifest = Manifest::from_json(&origin, &manifest_bytes)?;
    std::fs::create_dir_all(dir).map_err(io(dir))?;
    let targets: Vec<(&FileEntry, PathBuf)> = manifest
        .files
        .iter()
        .map(|f| Ok((f, files::resolve(dir, &f.path)?)))
        .collect::<Result<_, DatasetError>>()?;
    let pulled: Vec<(String, Pulled)> = runtime.block_on(
        futures::stream::iter(&targets)
            .map(|(entry, target)| pull_one(&store, entry, target))
            .buffer_unordered(FILES_AT_ONCE)
            .try_collect(),
    )?;
    let mut report = PullReport {
        source: source.to_string(),
        dir: dir.to_path_buf(),
        files: manifest.files.len(),
        complete: false,
        downloaded: Vec::new(),
        skipped: Vec::new(),
        changed: Vec::new(),
        bytes_downloaded: 0,
        elapsed_s: 0.0,
    };
    for (path, outcome) in pulled {
        match outcome {
            Pulled::Downloaded(bytes) => {
                report.bytes_downloaded += bytes;
                report.downloaded.push(path);
            }
            Pulled::Skipped => report.skipped.push(path),
            Pulled::Changed(changed) => report.changed.push(changed),
        }
    }
    report.downloaded.sort();
    report.skipped.sort();
    report.changed.sort_by(|a, b| a.path.cmp(&b.path));
    if report.changed.is_empty() {
        let manifest_file = dir.join(MANIFEST);
        std::fs::write(&manifest_file, &manifest_bytes).map_err(io(&manifest_file))?;
        report.complete = true;
    }
    report.elapsed_s = started.elapsed().as_secs_f64();
    Ok(report)
}

async fn pull_one(
    store: &Store,
    entry: &FileEntry,
    target: &Path,
) -> Result<(String, Pulled), DatasetError> {
    let in_place = match std::fs::metadata(target) {
        Ok(meta) if meta.len() == entry.bytes => {
            let (sha256, _) = scanrig_core::digest::sha256_file(target).map_err(io(target))?;
            sha256 == entry.sha256
        }
        _ => false,
    };
    if in_place {
        return Ok((entry.path.clone(), Pulled::Skipped));
    }
    let object = store.object(&entry.path);
    let outcome =
        match transfer::download(store, &object, target, entry.bytes, &entry.sha256).await? {
            Ok(bytes) => Pulled::Downloaded(bytes),
            Err((found_bytes, found_sha256)) => Pulled::Changed(Changed {
                path: entry.path.clone(),
                bytes: entry.bytes,
                sha256: entry.sha256.clone(),
                found_bytes,
                found_sha256,
            }),
        };
    Ok((entry.path.clone(), outcome))
}
