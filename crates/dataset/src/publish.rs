//! Result folders published to a [`Location`]: a folder made on this machine copied under a
//! name in an `s3://` prefix (or another folder), one marker file of it uploaded after every
//! other, so whoever sees the marker sees the whole folder.
//!
//! Object storage has no rename, so this stands in for the local "write under a temporary
//! name, rename when complete": a folder whose marker is missing is a stopped publication,
//! cleared and sent again; one whose marker is there is complete and never overwritten.
//! Each object carries its SHA-256 as metadata, as `dataset push` leaves them.

use std::path::{Path, PathBuf};

use futures::{StreamExt, TryStreamExt};
use object_store::ObjectStoreExt;
use object_store::path::Path as ObjectPath;

use crate::error::{DatasetError, io};
use crate::store::{Location, Store, StoreOptions};
use crate::transfer::{self, FILES_AT_ONCE};

/// A location results are published to, opened once for many folders.
pub struct Publisher {
    store: Store,
    runtime: tokio::runtime::Runtime,
}

impl Publisher {
    /// Opens `root` (a missing folder is made) and checks that it can be reached.
    pub fn open(root: &Location, options: &StoreOptions) -> Result<Self, DatasetError> {
        let store = Store::open(root, options, true)?;
        let runtime = transfer::runtime()?;
        runtime.block_on(transfer::check_reachable(&store))?;
        Ok(Publisher { store, runtime })
    }

    /// The object `name` (`/`-separated, relative to the root).
    fn object(&self, name: &str) -> ObjectPath {
        name.split('/')
            .filter(|part| !part.is_empty())
            .fold(self.store.prefix.clone(), |path, part| path.join(part))
    }

    /// Whether the object `name` exists.
    pub fn has(&self, name: &str) -> Result<bool, DatasetError> {
        let object = self.object(name);
        match self.runtime.block_on(self.store.store.head(&object)) {
            Ok(_) => Ok(true),
            Err(object_store::Error::NotFound { .. }) => Ok(false),
            Err(e) => Err(self.store.error(Some(object.as_ref()), e)),
        }
    }

    /// Writes `bytes` as the object `name` in one request: readers see the old object or the
    /// new one, never a part.
    pub fn put(&self, name: &str, bytes: Vec<u8>) -> Result<(), DatasetError> {
        let object = self.object(name);
        self.runtime
            .block_on(self.store.store.put(&object, bytes.into()))
            .map(drop)
            .map_err(|e| self.store.error(Some(object.as_ref()), e))
    }

    /// Publishes every file under `dir` as `under/<its relative path>`, `marker` (a relative
    /// path inside `dir`) last; returns the bytes sent. Refused when `under/marker` exists
    /// (a complete result is never overwritten); objects already under `under/` without it
    /// are a stopped publication's and are removed first, so once the marker is there the
    /// objects under `under/` are exactly `dir`'s files.
    pub fn publish(&self, dir: &Path, under: &str, marker: &str) -> Result<u64, DatasetError> {
        let marker_name = format!("{under}/{marker}");
        if self.has(&marker_name)? {
            return Err(DatasetError::Store {
                location: self.store.location.to_string(),
                message: format!("{marker_name}: exists; a published result is never overwritten"),
            });
        }
        let mut files = files_under(dir)?;
        let Some(last) = files.iter().position(|(name, _)| name == marker) else {
            return Err(DatasetError::Io {
                path: dir.join(marker),
                source: std::io::Error::from(std::io::ErrorKind::NotFound),
            });
        };
        let last = files.remove(last);
        let hashed = |(name, path): &(String, PathBuf)| {
            scanrig_core::digest::sha256_file(path)
                .map(|(sha256, _)| {
                    (
                        self.object(&format!("{under}/{name}")),
                        path.clone(),
                        sha256,
                    )
                })
                .map_err(io(path))
        };
        let others: Vec<_> = files.iter().map(hashed).collect::<Result<_, _>>()?;
        let last = hashed(&last)?;
        self.runtime.block_on(async {
            self.clear(&self.object(under)).await?;
            let sent: Vec<u64> = futures::stream::iter(&others)
                .map(|(object, path, sha256)| transfer::upload(&self.store, object, path, sha256))
                .buffer_unordered(FILES_AT_ONCE)
                .try_collect()
                .await?;
            let (object, path, sha256) = &last;
            let marker_bytes = transfer::upload(&self.store, object, path, sha256).await?;
            Ok(sent.iter().sum::<u64>() + marker_bytes)
        })
    }

    /// Removes every object under `prefix`.
    async fn clear(&self, prefix: &ObjectPath) -> Result<(), DatasetError> {
        let listed: Vec<ObjectPath> = match self
            .store
            .store
            .list(Some(prefix))
            .map_ok(|meta| meta.location)
            .try_collect()
            .await
        {
            Ok(listed) => listed,
            Err(object_store::Error::NotFound { .. }) => Vec::new(),
            Err(e) => return Err(self.store.error(Some(prefix.as_ref()), e)),
        };
        for object in listed {
            self.store
                .store
                .delete(&object)
                .await
                .map_err(|e| self.store.error(Some(object.as_ref()), e))?;
        }
        Ok(())
    }
}

/// Every file under `dir`, as (relative `/`-separated name, path), sorted by name.
fn files_under(dir: &Path) -> Result<Vec<(String, PathBuf)>, DatasetError> {
    let mut found = Vec::new();
    let mut pending = vec![dir.to_path_buf()];
    while let Some(folder) = pending.pop() {
        for entry in std::fs::read_dir(&folder).map_err(io(&folder))? {
            let path = entry.map_err(io(&folder))?.path();
            if path.is_dir() {
                pending.push(path);
            } else if let Some(name) = crate::files::manifest_path(dir, &path) {
                found.push((name, path));
            }
        }
    }
    found.sort();
    Ok(found)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_folder_is_published_marker_last_and_never_over_a_complete_one() {
        let tmp = tempfile::tempdir().expect("temp dir");
        let made = tmp.path().join("made");
        std::fs::create_dir_all(made.join("ply")).expect("folders");
        std::fs::write(made.join("processed.mcap"), b"provenance").expect("written");
        std::fs::write(made.join("ply/sweep_0000.ply"), b"points").expect("written");
        let root = Location::Folder(tmp.path().join("store"));
        let publisher = Publisher::open(&root, &StoreOptions::default()).expect("opened");
        // A stopped publication's leftover, not among the folder's files.
        publisher
            .put("rec/abc/ply/sweep_0009.ply", b"stale".to_vec())
            .expect("put");
        assert!(!publisher.has("rec/abc/processed.mcap").expect("asked"));
        let sent = publisher
            .publish(&made, "rec/abc", "processed.mcap")
            .expect("published");
        assert_eq!(sent, 16);
        let store = tmp.path().join("store/rec/abc");
        assert_eq!(
            files_under(&store)
                .expect("listed")
                .into_iter()
                .map(|(name, _)| name)
                .collect::<Vec<_>>(),
            ["ply/sweep_0000.ply", "processed.mcap"],
            "the leftover is gone"
        );
        let again = publisher.publish(&made, "rec/abc", "processed.mcap");
        assert!(
            again.is_err_and(|e| e.to_string().contains("never overwritten")),
            "a complete result is kept"
        );
    }
}
