//! `scanrig dataset push DIR URL`: copies a dataset folder to a [`Location`].
//!
//! Files go up in parallel, large ones as multipart uploads with their parts in parallel,
//! each hashed as it is read; on S3 each object carries its SHA-256 as metadata
//! (`x-amz-meta-sha256`). A re-run skips every object whose size and SHA-256 already match
//! the manifest, so a push that was stopped resumes with what is missing. The manifest goes
//! up last: a half-pushed dataset has no `dataset.json`, and is never seen as complete.

use std::path::{Path, PathBuf};
use std::time::Instant;

use futures::{StreamExt, TryStreamExt};
use object_store::ObjectStoreExt;
use serde::Serialize;

use crate::error::{DatasetError, io};
use crate::manifest::{FileEntry, Manifest};
use crate::store::{Location, Store, StoreOptions};
use crate::transfer::{self, FILES_AT_ONCE};
use crate::{MANIFEST, files};

/// What `push` did.
#[derive(Debug, Clone, Serialize)]
pub struct PushReport {
    pub dir: PathBuf,
    pub target: String,
    pub files: usize,
    /// Manifest paths uploaded by this run, sorted.
    pub uploaded: Vec<String>,
    /// Manifest paths already there with the right size and SHA-256, sorted.
    pub skipped: Vec<String>,
    pub bytes_uploaded: u64,
    pub bytes_total: u64,
    pub elapsed_s: f64,
}

/// Pushes the dataset in `dir` to `target`.
pub fn push(
    dir: &Path,
    target: &Location,
    options: &StoreOptions,
) -> Result<PushReport, DatasetError> {
    let started = Instant::now();
    let manifest_path = dir.join(MANIFEST);
    let manifest_bytes = std::fs::read(&manifest_path).map_err(io(&manifest_path))?;
    let manifest = Manifest::from_json(&manifest_path.display().to_string(), &manifest_bytes)?;
    let sources: Vec<(&FileEntry, PathBuf)> = manifest
        .files
        .iter()
        .map(|f| Ok((f, files::resolve(dir, &f.path)?)))
        .collect::<Result<_, DatasetError>>()?;
    let store = Store::open(target, options, true)?;
    let outcomes = transfer::runtime()?.block_on(async {
        transfer::check_reachable(&store).await?;
        let outcomes: Vec<(String, Option<u64>)> = futures::stream::iter(&sources)
            .map(|(entry, path)| push_one(&store, entry, path))
            .buffer_unordered(FILES_AT_ONCE)
            .try_collect()
            .await?;
        let object = store.object(MANIFEST);
        store
            .store
            .put(&object, manifest_bytes.into())
            .await
            .map_err(|e| store.error(Some(object.as_ref()), e))?;
        Ok::<_, DatasetError>(outcomes)
    })?;
    let mut report = PushReport {
        dir: dir.to_path_buf(),
        target: target.to_string(),
        files: manifest.files.len(),
        uploaded: Vec::new(),
        skipped: Vec::new(),
        bytes_uploaded: 0,
        bytes_total: manifest.bytes(),
        elapsed_s: 0.0,
    };
    for (path, sent) in outcomes {
        match sent {
            Some(bytes) => {
                report.bytes_uploaded += bytes;
                report.uploaded.push(path);
            }
            None => report.skipped.push(path),
        }
    }
    report.uploaded.sort();
    report.skipped.sort();
    report.elapsed_s = started.elapsed().as_secs_f64();
    Ok(report)
}

/// Uploads one file unless the object already matches: (manifest path, bytes sent or None).
async fn push_one(
    store: &Store,
    entry: &FileEntry,
    path: &Path,
) -> Result<(String, Option<u64>), DatasetError> {
    let object = store.object(&entry.path);
    if let Some((size, sha256)) = transfer::remote_identity(store, &object).await?
        && size == entry.bytes
        && sha256.as_deref() == Some(entry.sha256.as_str())
    {
        return Ok((entry.path.clone(), None));
    }
    let sent = transfer::upload(store, &object, path, &entry.sha256).await?;
    Ok((entry.path.clone(), Some(sent)))
}
