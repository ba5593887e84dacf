//! Where a recording's bytes come from: a [`ByteSource`] reads exactly `len` bytes at an
//! offset. The reader asks for the footer, the summary section and the chunks it needs,
//! nothing else, so a file in object storage is read with a few ranged requests.
//!
//! * [`MappedFile`]: a local file, memory-mapped; a read borrows from the map (no copy).
//! * A remote source (object storage) is implemented outside this crate and reached through
//!   the installed [`RemoteOpener`]: scanrig-log has no network code. The program installs
//!   one opener at start ([`set_remote_opener`]), as a TLS library installs its default
//!   crypto provider; [`LogReader::open`](crate::LogReader::open) then accepts its URLs
//!   (`s3://bucket/key`) wherever it accepts a path.

use std::borrow::Cow;
use std::ops::Range;
use std::path::{Path, PathBuf};
use std::sync::{Arc, RwLock};

use crate::LogError;

/// Random access to the bytes of one file.
pub trait ByteSource: Send + Sync {
    /// The file's path or URL, for messages and provenance.
    fn name(&self) -> &Path;

    /// Its size in bytes.
    fn len(&self) -> u64;

    /// Whether it holds no byte.
    fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Exactly `len` bytes at `offset`; an error names the file and says what failed.
    fn read(&self, offset: u64, len: u64) -> Result<Cow<'_, [u8]>, LogError>;

    /// The ranges the reader will read next, in order: a remote source fetches neighbours
    /// together. A hint only; a local file ignores it.
    fn plan(&self, _ranges: &[Range<u64>]) {}

    /// The SHA-256 of the whole content as its storage records it (object metadata), when
    /// known without reading it; None: hash it by reading.
    fn stored_sha256(&self) -> Option<String> {
        None
    }
}

/// A source shared by several readers (a remote object opened by two passes keeps one cache).
impl<S: ByteSource + ?Sized> ByteSource for Arc<S> {
    fn name(&self) -> &Path {
        (**self).name()
    }

    fn len(&self) -> u64 {
        (**self).len()
    }

    fn read(&self, offset: u64, len: u64) -> Result<Cow<'_, [u8]>, LogError> {
        (**self).read(offset, len)
    }

    fn plan(&self, ranges: &[Range<u64>]) {
        (**self).plan(ranges)
    }

    fn stored_sha256(&self) -> Option<String> {
        (**self).stored_sha256()
    }
}

/// Opens the URLs of remote storage as [`ByteSource`]s.
pub trait RemoteOpener: Send + Sync {
    /// The object at `url`.
    fn open(&self, url: &str) -> Result<Box<dyn ByteSource>, LogError>;

    /// The URLs `url` stands for: itself, or for a prefix ending in `/` every `.mcap` object
    /// directly under it, in name order (the parts of a rotated recording).
    fn expand(&self, url: &str) -> Result<Vec<String>, LogError>;
}

static REMOTE: RwLock<Option<Arc<dyn RemoteOpener>>> = RwLock::new(None);

/// Installs the opener of remote URLs (replacing any earlier one).
pub fn set_remote_opener(opener: Arc<dyn RemoteOpener>) {
    let mut slot = REMOTE
        .write()
        .unwrap_or_else(|poisoned| poisoned.into_inner());
    *slot = Some(opener);
}

/// Whether `path` is a URL (`scheme://…`) rather than a local path.
pub fn is_url(path: &Path) -> bool {
    path.to_str()
        .and_then(|p| p.split_once("://"))
        .is_some_and(|(scheme, _)| {
            !scheme.is_empty() && scheme.chars().all(|c| c.is_ascii_alphanumeric())
        })
}

/// The installed opener, or an error naming `url` when there is none.
fn remote(url: &Path) -> Result<Arc<dyn RemoteOpener>, LogError> {
    let slot = REMOTE
        .read()
        .unwrap_or_else(|poisoned| poisoned.into_inner());
    slot.clone().ok_or_else(|| LogError::Io {
        path: url.to_path_buf(),
        source: std::io::Error::other("this program reads no URLs (no remote storage support)"),
    })
}

/// Opens `path`: a local file memory-mapped, or a URL through the installed opener.
pub fn open(path: &Path) -> Result<Box<dyn ByteSource>, LogError> {
    if is_url(path) {
        let url = path.to_str().unwrap_or_default();
        return remote(path)?.open(url);
    }
    Ok(Box::new(MappedFile::open(path)?))
}

/// The whole content of `path`, a local file or a URL (through the installed opener): for
/// the small files a job reads before any recording, such as its calibration. A local file
/// is read, not mapped like a recording: it is a few kilobytes a user may rewrite in an
/// editor while the job runs, and a copy is what gets parsed and hashed.
pub fn read_all(path: &Path) -> Result<Vec<u8>, LogError> {
    if !is_url(path) {
        return std::fs::read(path).map_err(|source| LogError::Io {
            path: path.to_path_buf(),
            source,
        });
    }
    let source = open(path)?;
    Ok(source.read(0, source.len())?.into_owned())
}

/// `paths` with every URL prefix expanded into its parts ([`RemoteOpener::expand`]).
pub fn expand(paths: &[PathBuf]) -> Result<Vec<PathBuf>, LogError> {
    let mut expanded = Vec::with_capacity(paths.len());
    for path in paths {
        match path.to_str().filter(|_| is_url(path)) {
            Some(url) => expanded.extend(remote(path)?.expand(url)?.into_iter().map(PathBuf::from)),
            None => expanded.push(path.clone()),
        }
    }
    Ok(expanded)
}

/// The SHA-256 (hex) and size of the file or object at `path`: for a remote object the digest
/// its storage records ([`ByteSource::stored_sha256`]) when there is one, else hashed as read.
pub fn sha256(path: &Path) -> Result<(String, u64), LogError> {
    if !is_url(path) {
        return scanrig_core::digest::sha256_file(path).map_err(|source| LogError::Io {
            path: path.to_path_buf(),
            source,
        });
    }
    let object = open(path)?;
    if let Some(stored) = object.stored_sha256() {
        return Ok((stored, object.len()));
    }
    const PIECE_BYTES: u64 = 8 << 20;
    let mut hasher = scanrig_core::digest::Sha256::new();
    let mut at = 0;
    while at < object.len() {
        let len = PIECE_BYTES.min(object.len() - at);
        hasher.update(&object.read(at, len)?);
        at += len;
    }
    Ok((hasher.finish_hex(), object.len()))
}

/// A local file, memory-mapped read-only ([`crate::map_file`]).
pub struct MappedFile {
    path: PathBuf,
    map: memmap2::Mmap,
}

impl MappedFile {
    pub fn open(path: &Path) -> Result<Self, LogError> {
        Ok(MappedFile {
            path: path.to_path_buf(),
            map: crate::map_file(path)?,
        })
    }

    /// The whole file.
    pub fn bytes(&self) -> &[u8] {
        &self.map
    }
}

impl ByteSource for MappedFile {
    fn name(&self) -> &Path {
        &self.path
    }

    fn len(&self) -> u64 {
        self.map.len() as u64
    }

    fn read(&self, offset: u64, len: u64) -> Result<Cow<'_, [u8]>, LogError> {
        let range = usize::try_from(offset)
            .ok()
            .zip(usize::try_from(len).ok())
            .and_then(|(start, len)| self.map.get(start..start.checked_add(len)?));
        range.map(Cow::Borrowed).ok_or_else(|| LogError::Io {
            path: self.path.clone(),
            source: std::io::Error::new(
                std::io::ErrorKind::UnexpectedEof,
                format!(
                    "{len} bytes at offset {offset} lie beyond its {} bytes",
                    self.map.len()
                ),
            ),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn urls_are_told_from_paths() {
        assert!(is_url(Path::new("s3://bucket/a.mcap")));
        assert!(is_url(Path::new("gs://b/x")));
        assert!(!is_url(Path::new("/data/a.mcap")));
        assert!(!is_url(Path::new("odd name://x")));
        assert!(!is_url(Path::new("://x")));
    }

    #[test]
    fn a_read_beyond_the_file_names_it_and_the_range() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("f.bin");
        std::fs::write(&path, b"0123456789").unwrap();
        let file = MappedFile::open(&path).unwrap();
        assert_eq!(&*file.read(2, 3).unwrap(), b"234");
        let e = file.read(8, 3).unwrap_err().to_string();
        assert!(
            e.contains("f.bin") && e.contains("3 bytes at offset 8"),
            "{e}"
        );
    }

    #[test]
    fn a_url_without_an_opener_is_an_error_naming_it() {
        let url = Path::new("s3://b/k.mcap");
        if REMOTE.read().unwrap().is_none() {
            let e = open(url).err().unwrap().to_string();
            assert!(e.contains("s3://b/k.mcap"), "{e}");
        }
    }
}
