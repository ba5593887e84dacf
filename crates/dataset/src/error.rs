//! Why a dataset operation failed. Every variant names the file, object or location.

use std::path::PathBuf;

/// A dataset operation's failure.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum DatasetError {
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error(transparent)]
    Log(#[from] scanrig_log::LogError),
    #[error("{path}: {source}")]
    Calibration {
        path: PathBuf,
        source: scanrig_core::rig::Error,
    },
    #[error("{path}: not a dataset manifest: {reason}")]
    BadManifest { path: String, reason: String },
    #[error("{path}: already exists and is not empty; a dataset is created in a new folder")]
    NotEmpty { path: PathBuf },
    #[error("{path}: two inputs would both be stored as {name}; rename one")]
    DuplicateName { path: PathBuf, name: String },
    #[error(
        "{processed}: was made from {what} {file} (SHA-256 {sha256}), which is not in the dataset; add it with {flag}"
    )]
    MissingSource {
        processed: PathBuf,
        what: &'static str,
        file: String,
        sha256: String,
        flag: &'static str,
    },
    #[error("{path}: has no scanrig.provenance record: not an output folder of `scanrig process`")]
    NoProvenance { path: PathBuf },
    #[error("manifest entry {entry:?} would be written outside {dir}: {reason}")]
    UnsafePath {
        entry: String,
        dir: PathBuf,
        reason: &'static str,
    },
    #[error("{location}: {url:?} is not a location: {reason}")]
    BadLocation {
        location: String,
        url: String,
        reason: String,
    },
    #[error("{location}: {message}")]
    Store { location: String, message: String },
    #[error(
        "{location}: {object} does not match the manifest: {found_bytes} bytes, SHA-256 {found_sha256} (the manifest says {bytes} bytes, {sha256})"
    )]
    Changed {
        location: String,
        object: String,
        bytes: u64,
        sha256: String,
        found_bytes: u64,
        found_sha256: String,
    },
    #[error("{path}: {reason}")]
    Preview { path: PathBuf, reason: String },
}

/// An I/O error on `path`, for `map_err`.
pub(crate) fn io(path: &std::path::Path) -> impl FnOnce(std::io::Error) -> DatasetError + '_ {
    move |source| DatasetError::Io {
        path: path.to_path_buf(),
        source,
    }
}
