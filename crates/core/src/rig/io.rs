//! File access for rig parameter files: reading with the path in every error, atomic
//! replacement, and the input files an estimate names, with their hashes.

use std::fs::{self, File};
use std::io::{self, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

use super::error::line_at;
use super::{Error, ErrorKind, InputFile};

fn io_error(path: &Path, e: io::Error) -> Error {
    Error::from(ErrorKind::Io(e)).in_file(path)
}

/// Reads a whole file; errors carry the path.
pub(crate) fn read_bytes(path: &Path) -> Result<Vec<u8>, Error> {
    fs::read(path).map_err(|e| io_error(path, e))
}

/// Parses a UTF-8 file with `parse`, attaching the path to any error.
pub(crate) fn parse_file<T>(
    path: &Path,
    parse: impl FnOnce(&str) -> Result<T, Error>,
) -> Result<T, Error> {
    parse_bytes(path, &read_bytes(path)?, parse)
}

/// Parses bytes already read from `path` as UTF-8 text with `parse`, attaching the path to
/// any error.
pub(crate) fn parse_bytes<T>(
    path: &Path,
    bytes: &[u8],
    parse: impl FnOnce(&str) -> Result<T, Error>,
) -> Result<T, Error> {
    let text = std::str::from_utf8(bytes).map_err(|e| {
        Error::from(ErrorKind::Syntax {
            line: Some(line_at(bytes, e.valid_up_to())),
            message: format!("not UTF-8 text: {e}"),
        })
    });
    text.and_then(parse).map_err(|e| e.in_file(path))
}

/// Replaces `path` with `bytes` so that a reader sees the old file or the new one, never a
/// torn one: write a temporary file beside it, flush it to disk, rename it over the target.
pub fn write_file_atomic(path: &Path, bytes: &[u8]) -> Result<(), Error> {
    static COUNTER: AtomicU64 = AtomicU64::new(0);
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let name = path.file_name().ok_or_else(|| {
        io_error(
            path,
            io::Error::new(io::ErrorKind::InvalidInput, "not a file name"),
        )
    })?;
    let tmp = dir.join(format!(
        ".{}.{}.{}.tmp",
        name.to_string_lossy(),
        std::process::id(),
        COUNTER.fetch_add(1, Ordering::Relaxed)
    ));
    let written = File::create(&tmp)
        .and_then(|mut f| f.write_all(bytes).and_then(|()| f.sync_all()))
        .and_then(|()| fs::rename(&tmp, path));
    if let Err(e) = written {
        let _ = fs::remove_file(&tmp); // best effort: the write error is what matters
        return Err(io_error(path, e));
    }
    // Make the rename itself durable.
    #[cfg(unix)]
    File::open(&dir)
        .and_then(|d| d.sync_all())
        .map_err(|e| io_error(&dir, e))?;
    Ok(())
}

impl InputFile {
    /// Hashes a file ([`sha256_file`](crate::digest::sha256_file)) and records its file name.
    pub fn from_path(path: &Path) -> Result<InputFile, Error> {
        let (sha256, _) = crate::digest::sha256_file(path).map_err(|e| io_error(path, e))?;
        let name = path.file_name().unwrap_or(path.as_os_str());
        Ok(InputFile {
            file: name.to_string_lossy().into_owned(),
            sha256,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn atomic_write_replaces_and_leaves_no_temporary() {
        let dir = tempfile::tempdir().expect("tempdir");
        let path = dir.path().join("c.toml");
        write_file_atomic(&path, b"old").expect("first write");
        write_file_atomic(&path, b"new").expect("second write");
        assert_eq!(fs::read(&path).expect("read"), b"new");
        let names: Vec<_> = fs::read_dir(dir.path()).expect("ls").collect();
        assert_eq!(names.len(), 1);
    }

    #[test]
    fn write_error_names_the_path() {
        let dir = tempfile::tempdir().expect("tempdir");
        let path = dir.path().join("missing-dir").join("c.toml");
        let e = write_file_atomic(&path, b"x").expect_err("no such dir");
        assert_eq!(e.path(), Some(path.as_path()));
    }

    #[test]
    fn input_file_hash_matches_in_memory_hash() {
        let dir = tempfile::tempdir().expect("tempdir");
        let path = dir.path().join("raw.mcap");
        let bytes: Vec<u8> = (0..200_000u32).map(|i| (i % 251) as u8).collect();
        fs::write(&path, &bytes).expect("write");
        let input = InputFile::from_path(&path).expect("hash");
        assert_eq!(input.file, "raw.mcap");
        assert_eq!(input.sha256, crate::digest::sha256_hex(&bytes));
    }
}
