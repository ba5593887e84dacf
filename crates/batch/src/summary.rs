//! What a batch did: one row per recording, the totals, and `OUT_ROOT/batch.json`
//! (docs/formats.md, "Batch summary"), written the same by the local runner and the Ray
//! driver.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use scanrig::jobs::process::ProcessReport;
use scanrig_dataset::{Location, Publisher, StoreOptions};

use crate::error::{BatchError, io};
use crate::plan::{Plan, Settled, Task};

/// What became of one recording.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Status {
    /// Processed in this run.
    Done,
    /// Its result was there, made exactly as asked.
    Skipped,
    /// Not processed; `reason` says why.
    Failed,
}

/// One recording of the batch.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RecordingResult {
    pub recording: String,
    pub status: Status,
    pub inputs: Vec<String>,
    /// The result's folder (a failed recording: the one it would have had, if known).
    pub output: Option<PathBuf>,
    /// Why it was skipped or failed.
    pub reason: Option<String>,
    /// For a recording processed in this run: its report's figures.
    pub sweeps: Option<usize>,
    pub points: Option<usize>,
    pub coloured_fraction: Option<f64>,
    pub elapsed_s: Option<f64>,
}

impl RecordingResult {
    /// A task that completed with `report`.
    pub fn done(task: &Task, report: &ProcessReport) -> Self {
        RecordingResult {
            recording: task.recording.clone(),
            status: Status::Done,
            inputs: task.inputs.clone(),
            output: Some(task.output.clone()),
            reason: None,
            sweeps: Some(report.sweeps),
            points: Some(report.points),
            coloured_fraction: Some(report.coloured_fraction()),
            elapsed_s: Some(report.elapsed_s),
        }
    }

    /// A task that failed, and why.
    pub fn failed(task: &Task, reason: String) -> Self {
        RecordingResult {
            recording: task.recording.clone(),
            status: Status::Failed,
            inputs: task.inputs.clone(),
            output: None,
            reason: Some(reason),
            sweeps: None,
            points: None,
            coloured_fraction: None,
            elapsed_s: None,
        }
    }

    fn settled(settled: &Settled, status: Status) -> Self {
        RecordingResult {
            recording: settled.recording.clone(),
            status,
            inputs: settled.inputs.clone(),
            output: settled.output.clone(),
            reason: Some(settled.reason.clone()),
            sweeps: None,
            points: None,
            coloured_fraction: None,
            elapsed_s: None,
        }
    }
}

/// A whole batch.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BatchReport {
    pub tool_version: String,
    /// `local` (`scanrig batch process`) or `ray` (`python -m scanrig_ray`).
    pub runner: String,
    pub calibration: PathBuf,
    pub calibration_sha256: String,
    pub out_root: PathBuf,
    pub done: usize,
    pub skipped: usize,
    pub failed: usize,
    /// Returns written by this run.
    pub points: usize,
    /// Wall time of the run, s.
    pub elapsed_s: f64,
    /// Sorted by recording.
    pub recordings: Vec<RecordingResult>,
}

impl BatchReport {
    /// The report of `plan` whose tasks ended as `results`.
    pub fn new(plan: &Plan, runner: &str, results: Vec<RecordingResult>, elapsed_s: f64) -> Self {
        let mut recordings = results;
        recordings.extend(
            plan.skipped
                .iter()
                .map(|s| RecordingResult::settled(s, Status::Skipped)),
        );
        recordings.extend(
            plan.failed
                .iter()
                .map(|s| RecordingResult::settled(s, Status::Failed)),
        );
        recordings.sort_by(|a, b| a.recording.cmp(&b.recording));
        let count = |status| recordings.iter().filter(|r| r.status == status).count();
        BatchReport {
            tool_version: plan.tool_version.clone(),
            runner: runner.to_owned(),
            calibration: plan.calibration.clone(),
            calibration_sha256: plan.calibration_sha256.clone(),
            out_root: plan.out_root.clone(),
            done: count(Status::Done),
            skipped: count(Status::Skipped),
            failed: count(Status::Failed),
            points: recordings.iter().filter_map(|r| r.points).sum(),
            elapsed_s,
            recordings,
        }
    }

    /// Writes `OUT_ROOT/batch.json` under a temporary name, then renames it, or into an
    /// `s3://` OUT_ROOT in one request (reached with `store`): a reader never sees half a
    /// summary.
    pub fn write(&self, store: &StoreOptions) -> Result<PathBuf, BatchError> {
        let path = self.out_root.join(crate::SUMMARY);
        let mut text = serde_json::to_vec_pretty(self).unwrap_or_default();
        text.push(b'\n');
        if scanrig_log::source::is_url(&self.out_root) {
            let root = Location::parse(&self.out_root.display().to_string())?;
            Publisher::open(&root, store)?.put(crate::SUMMARY, text)?;
            return Ok(path);
        }
        let partial = self.out_root.join(format!(".{}.partial", crate::SUMMARY));
        std::fs::write(&partial, text).map_err(io(&partial))?;
        std::fs::rename(&partial, &path).map_err(io(&path))?;
        Ok(path)
    }

    /// Reads a `batch.json`.
    pub fn read(path: &Path) -> Result<Self, BatchError> {
        let text = std::fs::read(path).map_err(io(path))?;
        serde_json::from_slice(&text).map_err(|e| BatchError::Io {
            path: path.to_path_buf(),
            source: std::io::Error::new(std::io::ErrorKind::InvalidData, e),
        })
    }
}
