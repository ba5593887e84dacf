//! MCAP recording files: writing ([`LogWriter`]), reading ([`LogReader`]), the `info` report
//! ([`info()`]) and salvaging files cut short ([`recover()`]).
//!
//! Every file scanrig writes is an MCAP of the `ros2` profile: schema encoding `ros2msg` with
//! the texts of `schemas/`, message encoding `cdr`, zstd chunks. Times are `u64` nanoseconds
//! on the host base (the recording's monotonic clock mapped to the Unix epoch, see the data
//! contract). It reads every valid MCAP file (any compression, with or without summary and
//! indexes) and rosbag2 folders ([`rosbag2`]) in either storage.
//!
//! [`walk`] is the damage-tolerant record walk under `info`, `recover` and the reader's
//! fallback for files without a summary; `chunk` the chunk codec they share.

mod chunk;
pub mod image_stamps;
pub mod info;
pub mod msg;
mod reader;
pub mod recover;
pub mod rosbag2;
pub mod source;
pub mod walk;
mod writer;

use std::path::PathBuf;

pub use info::{FileInfo, info, info_from_summary};
pub use reader::{Filter, LogReader, LoggedMessage, MessageCursor, MessageView, Messages};
pub use recover::{RecoveryReport, recover};
pub use source::{ByteSource, MappedFile, RemoteOpener, set_remote_opener};
pub use walk::Damage;
pub use writer::{
    AttachmentTimes, Channel, ChannelId, ChunkCompression, FileHeader, LogWriter, MessageTimes,
    Rotation, WriterOptions,
};

/// The MCAP profile of every file scanrig writes.
pub const PROFILE: &str = "ros2";
/// Schema encoding of the `ros2` profile.
pub const SCHEMA_ENCODING: &str = "ros2msg";
/// Message encoding of the `ros2` profile.
pub const MESSAGE_ENCODING: &str = "cdr";

/// Why reading or writing a recording failed. Every variant names the file.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum LogError {
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path}: {reason}")]
    NotMcap {
        path: PathBuf,
        reason: walk::NotMcap,
    },
    #[error("{path}: already exists; scanrig does not overwrite recordings (choose another name)")]
    Exists { path: PathBuf },
    #[error("{path}: {source}")]
    Mcap {
        path: PathBuf,
        source: mcap::McapError,
    },
    #[error("{path}: {damage} (try `scanrig recover`)")]
    Damaged { path: PathBuf, damage: Damage },
    #[error(
        "{path}: message on {topic} at log time {log_time_ns} ns has schema {found:?}, not {expected}"
    )]
    SchemaMismatch {
        path: PathBuf,
        topic: String,
        log_time_ns: u64,
        expected: &'static str,
        found: String,
    },
    #[error("{path}: message on {topic} at log time {log_time_ns} ns: {source}")]
    Decode {
        path: PathBuf,
        topic: String,
        log_time_ns: u64,
        source: crate::msg::CdrError,
    },
    #[error("{path}: {reason}")]
    BadBag { path: PathBuf, reason: String },
    #[error("{path}: not a readable rosbag2 SQLite file: {source}")]
    Sqlite {
        path: PathBuf,
        source: rusqlite::Error,
    },
    #[error(transparent)]
    Schema(#[from] crate::msg::SchemaError),
    #[error(
        "{path}: writing stopped after an earlier error ({reason}); what was flushed before it is on disk"
    )]
    Poisoned { path: PathBuf, reason: String },
}

/// Every file a recording at `path` is made of, for hashing or copying it: the file itself,
/// a rosbag2 folder's `metadata.yaml` and storage files, or the objects a URL stands for (a
/// prefix ending in `/`: its parts, [`source::expand`]).
pub fn recording_files(path: &std::path::Path) -> Result<Vec<PathBuf>, LogError> {
    if source::is_url(path) {
        return source::expand(&[path.to_path_buf()]);
    }
    Ok(match rosbag2::Bag::open_if_bag(path)? {
        Some(bag) => std::iter::once(path.join(rosbag2::METADATA_FILE))
            .chain(bag.storage_files())
            .collect(),
        None => vec![path.to_path_buf()],
    })
}

/// Maps a whole file read-only. Recordings can be far larger than memory; the map lets the
/// OS page them in as they are read.
pub(crate) fn map_file(path: &std::path::Path) -> Result<memmap2::Mmap, LogError> {
    let io_error = |source| LogError::Io {
        path: path.to_path_buf(),
        source,
    };
    if path.is_dir() {
        return Err(LogError::NotMcap {
            path: path.to_path_buf(),
            reason: walk::NotMcap::Directory,
        });
    }
    let file = std::fs::File::open(path).map_err(io_error)?;
    // SAFETY: the map is only read. A file changed underneath (a recording still being
    // written) changes bytes we read, never memory safety: nothing holds references into it
    // across a change, and every length read from it is bounds-checked.
    unsafe { memmap2::Mmap::map(&file) }.map_err(io_error)
}
