//! What push and pull share: the async runtime they run on, the connection check that turns
//! a wrong endpoint, bucket or key into one clear error, and streaming one file up or down
//! while hashing it.

use std::path::Path;

use bytes::Bytes;
use futures::StreamExt;
use object_store::buffered::BufWriter;
use object_store::path::Path as ObjectPath;
use object_store::{Attribute, Attributes, GetOptions, ObjectStoreExt};
use scanrig_core::digest::Sha256;
use tokio::io::{AsyncReadExt, AsyncWriteExt};

use crate::error::{DatasetError, io};
use crate::store::{Location, Store};

/// Files copied at once; each large one also sends its parts in parallel.
pub const FILES_AT_ONCE: usize = 4;
/// Parts of one multipart upload in flight at once.
const PARTS_AT_ONCE: usize = 8;
/// Bytes per part (S3 wants at least 5 MiB); a smaller file goes up in one request.
const PART_BYTES: usize = 16 << 20;
/// The object metadata key carrying a file's SHA-256 on S3.
const SHA256_KEY: &str = "sha256";

/// A runtime for one command.
pub fn runtime() -> Result<tokio::runtime::Runtime, DatasetError> {
    tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()
        .map_err(|source| DatasetError::Io {
            path: "tokio runtime".into(),
            source,
        })
}

/// Lists the prefix once, so a wrong endpoint, credentials or bucket fail here with one
/// message instead of once per file.
pub async fn check_reachable(store: &Store) -> Result<(), DatasetError> {
    match store.store.list_with_delimiter(Some(&store.prefix)).await {
        Ok(_) => Ok(()),
        // A folder that does not exist yet lists as not found; push creates it.
        Err(object_store::Error::NotFound { .. })
            if matches!(store.location, Location::Folder(_)) =>
        {
            Ok(())
        }
        Err(e) => Err(store.error(None, e)),
    }
}

/// The size and SHA-256 of an object, if it exists: on S3 from its metadata (None when it
/// carries none), in a folder by hashing it.
pub async fn remote_identity(
    store: &Store,
    object: &ObjectPath,
) -> Result<Option<(u64, Option<String>)>, DatasetError> {
    let head = GetOptions {
        head: true,
        ..Default::default()
    };
    let result = match store.store.get_opts(object, head).await {
        Ok(result) => result,
        Err(object_store::Error::NotFound { .. }) => return Ok(None),
        Err(e) => return Err(store.error(Some(object.as_ref()), e)),
    };
    let size = result.meta.size;
    match store.location {
        Location::S3 { .. } => Ok(Some((
            size,
            result
                .attributes
                .get(&Attribute::Metadata(SHA256_KEY.into()))
                .map(|v| v.to_string()),
        ))),
        Location::Folder(_) => {
            let (_, sha256) = hash_object(store, object).await?;
            Ok(Some((size, Some(sha256))))
        }
    }
}

/// The SHA-256 of an existing object: on S3 the one its metadata records (push stores it),
/// else by streaming the object through the hash.
pub async fn sha256_of(store: &Store, object: &ObjectPath) -> Result<String, DatasetError> {
    match remote_identity(store, object).await? {
        Some((_, Some(sha256))) => Ok(sha256),
        _ => Ok(hash_object(store, object).await?.1),
    }
}

/// Streams an object through SHA-256: (bytes, hex digest).
async fn hash_object(store: &Store, object: &ObjectPath) -> Result<(u64, String), DatasetError> {
    let mut stream = store
        .store
        .get(object)
        .await
        .map_err(|e| store.error(Some(object.as_ref()), e))?
        .into_stream();
    let mut hasher = Sha256::new();
    let mut bytes = 0u64;
    while let Some(chunk) = stream.next().await {
        let chunk = chunk.map_err(|e| store.error(Some(object.as_ref()), e))?;
        bytes += chunk.len() as u64;
        hasher.update(&chunk);
    }
    Ok((bytes, hasher.finish_hex()))
}

/// Uploads `path` to `object` (multipart, parts in parallel, when large), hashing as it
/// reads; if the bytes read do not hash to `sha256`, the upload is aborted and the error
/// says the file changed since the manifest was written.
pub async fn upload(
    store: &Store,
    object: &ObjectPath,
    path: &Path,
    sha256: &str,
) -> Result<u64, DatasetError> {
    let mut writer = BufWriter::with_capacity(store.store.clone(), object.clone(), PART_BYTES)
        .with_max_concurrency(PARTS_AT_ONCE);
    if let Location::S3 { .. } = store.location {
        let mut attributes = Attributes::new();
        attributes.insert(
            Attribute::Metadata(SHA256_KEY.into()),
            sha256.to_owned().into(),
        );
        writer = writer.with_attributes(attributes);
    }
    let mut file = tokio::fs::File::open(path).await.map_err(io(path))?;
    let mut hasher = Sha256::new();
    let mut sent = 0u64;
    loop {
        let mut buffer = vec![0u8; PART_BYTES];
        let mut filled = 0;
        while filled < buffer.len() {
            let n = file.read(&mut buffer[filled..]).await.map_err(io(path))?;
            if n == 0 {
                break;
            }
            filled += n;
        }
        if filled == 0 {
            break;
        }
        buffer.truncate(filled);
        hasher.update(&buffer);
        sent += filled as u64;
        writer
            .put(Bytes::from(buffer))
            .await
            .map_err(|e| store.error(Some(object.as_ref()), e))?;
    }
    let found = hasher.finish_hex();
    if found != sha256 {
        let _ = writer.abort().await;
        return Err(DatasetError::Changed {
            location: path.display().to_string(),
            object: "the local file".into(),
            bytes: 0,
            sha256: sha256.to_owned(),
            found_bytes: sent,
            found_sha256: found,
        });
    }
    if let Err(e) = writer.shutdown().await {
        return Err(writer_error(store, object, e));
    }
    Ok(sent)
}

/// An error of the object-store writer (an `io::Error` around the store's own), in a user's
/// words.
fn writer_error(store: &Store, object: &ObjectPath, error: std::io::Error) -> DatasetError {
    let text = error.to_string();
    match error
        .into_inner()
        .map(|e| e.downcast::<object_store::Error>())
    {
        Some(Ok(inner)) => store.error(Some(object.as_ref()), *inner),
        _ => DatasetError::Store {
            location: store.location.to_string(),
            message: format!("{object}: {text}"),
        },
    }
}

/// Downloads `object` into `target` through a temporary file beside it, which is renamed
/// into place only when its size and SHA-256 are `bytes` and `sha256`; returns what was
/// found when they are not (the temporary file is removed).
pub async fn download(
    store: &Store,
    object: &ObjectPath,
    target: &Path,
    bytes: u64,
    sha256: &str,
) -> Result<Result<u64, (u64, String)>, DatasetError> {
    let parent = target.parent().unwrap_or(Path::new("."));
    tokio::fs::create_dir_all(parent)
        .await
        .map_err(io(parent))?;
    let name = target
        .file_name()
        .map_or("file".into(), |n| n.to_string_lossy().into_owned());
    let partial = parent.join(format!(".{name}.partial"));
    let result = fetch_into(store, object, &partial).await;
    let (found_bytes, found_sha256) = match result {
        Ok(found) => found,
        Err(e) => {
            let _ = tokio::fs::remove_file(&partial).await;
            return Err(e);
        }
    };
    if found_bytes != bytes || found_sha256 != sha256 {
        let _ = tokio::fs::remove_file(&partial).await;
        return Ok(Err((found_bytes, found_sha256)));
    }
    tokio::fs::rename(&partial, target)
        .await
        .map_err(io(target))?;
    Ok(Ok(found_bytes))
}

async fn fetch_into(
    store: &Store,
    object: &ObjectPath,
    partial: &Path,
) -> Result<(u64, String), DatasetError> {
    let mut stream = store
        .store
        .get(object)
        .await
        .map_err(|e| store.error(Some(object.as_ref()), e))?
        .into_stream();
    let mut file = tokio::fs::File::create(partial)
        .await
        .map_err(io(partial))?;
    let mut hasher = Sha256::new();
    let mut received = 0u64;
    while let Some(chunk) = stream.next().await {
        let chunk = chunk.map_err(|e| store.error(Some(object.as_ref()), e))?;
        hasher.update(&chunk);
        received += chunk.len() as u64;
        file.write_all(&chunk).await.map_err(io(partial))?;
    }
    file.sync_all().await.map_err(io(partial))?;
    Ok((received, hasher.finish_hex()))
}
