//! Dataset folders a team can share: raw recordings, the calibrations they were processed
//! with and the processed results, tied together by SHA-256 in one manifest.
//!
//! * [`create()`] lays out a folder and writes its [`Manifest`] (`dataset.json`), a dataset
//!   card (`README.md`, [`card`]) and pictures ([`preview`]);
//! * [`verify()`] re-hashes every file and walks every MCAP file's chunks into a
//!   [`VerifyReport`];
//! * [`push()`] and [`pull()`] copy a dataset to and from a [`Location`]: an `s3://` bucket
//!   (AWS or any S3-compatible server) or a folder, resuming where a copy stopped;
//! * [`Publisher`] copies result folders there, a marker file last (`scanrig batch`'s
//!   `s3://` outputs);
//! * [`catalog()`] lists every dataset and loose recording under some roots, reading only
//!   manifests and MCAP summaries (through `scanrig_log::info_from_summary`, with ranged
//!   requests).

pub mod card;
pub mod catalog;
mod create;
mod describe;
mod error;
mod files;
pub mod manifest;
pub mod preview;
pub mod publish;
mod pull;
mod push;
pub mod remote;
pub mod store;
mod transfer;
pub mod verify;

pub use catalog::{CatalogRow, catalog};
pub use create::{CreateOptions, create};
pub use error::DatasetError;
pub use manifest::Manifest;
pub use publish::Publisher;
pub use pull::{PullReport, pull};
pub use push::{PushReport, push};
pub use store::{Location, StoreOptions};
pub use verify::{VerifyReport, verify};

/// The manifest's file name inside a dataset folder.
pub const MANIFEST: &str = "dataset.json";
/// The dataset card's file name.
pub const CARD: &str = "README.md";
