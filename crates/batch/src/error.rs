//! Why a batch could not start. A recording that fails is not an error of the batch: it is
//! a [`crate::Status::Failed`] row with its reason, and the others go on. (`process` into
//! object storage, [`crate::process_to_store`], fails with one of these too.)

use std::path::PathBuf;

/// A failure that stops the whole batch: a source or the calibration unusable.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum BatchError {
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error(transparent)]
    Dataset(#[from] scanrig_dataset::DatasetError),
    /// Boxed: a process error is large, and every `Result` of the batch would carry it.
    #[error(transparent)]
    Process(Box<scanrig::jobs::process::ProcessError>),
    #[error(
        "{target}: exists; a published result is never overwritten: choose another output or remove it"
    )]
    Published { target: PathBuf },
    #[error("{path}: {source}")]
    Calibration {
        path: PathBuf,
        source: scanrig_core::rig::Error,
    },
    #[error(
        "{url}: a batch's calibration must be a local file (its path goes to every task); fetch it first, e.g. with scanrig dataset pull"
    )]
    RemoteCalibration { url: PathBuf },
    #[error(
        "{source_text}: not a folder, a dataset (its folder or dataset.json), a catalogue file (scanrig catalog --json) or an s3:// prefix"
    )]
    UnknownSource { source_text: String },
    #[error("{path}: not a catalogue file (scanrig catalog --json): {reason}")]
    BadCatalogue { path: PathBuf, reason: String },
    #[error(
        "two recordings would both be written to OUT_ROOT/{name}/: {first} and {second}; give them separate runs or rename one"
    )]
    DuplicateRecording {
        name: String,
        first: String,
        second: String,
    },
}

impl From<scanrig::jobs::process::ProcessError> for BatchError {
    fn from(error: scanrig::jobs::process::ProcessError) -> Self {
        BatchError::Process(Box::new(error))
    }
}

/// An I/O error on `path`, for `map_err`.
pub(crate) fn io(path: &std::path::Path) -> impl FnOnce(std::io::Error) -> BatchError {
    let path = path.to_path_buf();
    move |source| BatchError::Io { path, source }
}
