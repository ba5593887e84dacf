//! Reprocessing an archive: every recording under some sources processed with one
//! calibration, each result in `OUT_ROOT/<recording>/<first 12 hex of the calibration's
//! SHA-256>/`, resumable, idempotent and isolated (docs/batch.md).
//!
//! * [`source`] finds the recordings: folders and `s3://` prefixes (through
//!   `scanrig-dataset`'s catalogue, datasets inside them included), dataset manifests and
//!   catalogue files; the parts of a rotated recording become one [`Recording`] ([`group`]);
//! * [`plan()`] turns them into independent [`Task`]s — inputs hashed, finished results
//!   recognised by their provenance and skipped — each with the exact `scanrig process`
//!   invocation, for any scheduler;
//! * [`run()`] runs a plan's tasks here, several at once, each written under a temporary
//!   name and renamed when complete — or, with an `s3://` OUT_ROOT, made here and
//!   published with its `processed.mcap` last ([`process_to_store`]);
//! * [`BatchReport`] is what a run did, printed and written to `OUT_ROOT/batch.json`.

mod error;
pub mod group;
mod plan;
mod run;
pub mod source;
mod stored;
mod summary;

pub use error::BatchError;
pub use group::{Part, Recording};
pub use plan::{Plan, Settled, Task, plan, process_flags};
pub use run::{BatchProgress, default_jobs, run};
pub use stored::process_to_store;
pub use summary::{BatchReport, RecordingResult, Status};

/// The summary's file name in `OUT_ROOT`.
pub const SUMMARY: &str = "batch.json";
