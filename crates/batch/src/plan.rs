//! A batch as independent tasks: for each recording, its inputs hashed, the result it should
//! have, and — unless a finished result already has exactly that provenance — the task that
//! makes it, with the `scanrig process` invocation any scheduler can run.
//!
//! A task's protocol (the local runner and the Ray driver both follow it): remove
//! [`Task::partial`] if a stopped run left it, run [`Task::command`] (it writes into
//! `partial`), then rename `partial` to [`Task::output`]. A result is therefore either
//! absent or complete; a half-written one only ever sits under the temporary name.
//!
//! With an `s3://` OUT_ROOT a task has no `partial`: its command writes the result to
//! [`Task::output`] itself, publishing `processed.mcap` last ([`crate::process_to_store`]),
//! and a result counts as finished when its `processed.mcap` object is there.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use scanrig::jobs::process::{
    HashedFile, INTRINSICS_KEY, PROCESSED_FILE, ProcessOptions, TOOL_VERSION,
};
use scanrig_core::contract::metadata;
use scanrig_core::rig::Calibration;
use scanrig_dataset::{Location, Publisher, StoreOptions};
use scanrig_sweep::{LaserSource, TiltSource};

use crate::error::{BatchError, io};
use crate::group::Recording;

/// Hex digits of the calibration's SHA-256 that name its results' folder.
const CALIBRATION_DIGITS: usize = 12;

/// One recording to process.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Task {
    pub recording: String,
    /// Its parts in order: paths or `s3://` URLs.
    pub inputs: Vec<String>,
    /// SHA-256 of each file read (a rosbag2 folder counts file by file), in order.
    pub input_sha256: Vec<String>,
    pub calibration: PathBuf,
    pub calibration_sha256: String,
    /// `OUT_ROOT/<recording>/<12 hex>`: where the result is once complete (a path, or an
    /// `s3://` URL).
    pub output: PathBuf,
    /// Where it is written: `OUT_ROOT/<recording>/.<12 hex>.partial`; `None` when OUT_ROOT
    /// is an `s3://` prefix (the command publishes to `output` itself).
    pub partial: Option<PathBuf>,
    /// Sweeps the recording's summary announces (a progress estimate).
    pub expected_sweeps: u64,
    /// The invocation, `scanrig` first (a runner puts its binary's path there); it prints
    /// the `ProcessReport` as JSON.
    pub command: Vec<String>,
}

/// A recording that needs no task: skipped (its result is there) or failed (why not).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Settled {
    pub recording: String,
    pub inputs: Vec<String>,
    pub output: Option<PathBuf>,
    pub reason: String,
}

/// The work of a batch.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Plan {
    pub tool_version: String,
    pub calibration: PathBuf,
    pub calibration_sha256: String,
    /// A folder, or an `s3://` prefix.
    pub out_root: PathBuf,
    pub tasks: Vec<Task>,
    pub skipped: Vec<Settled>,
    pub failed: Vec<Settled>,
}

/// What planning made of one recording.
enum Planned {
    Task(Task),
    Skipped(Settled),
    Failed(Settled),
}

/// Plans `recordings` processed with `calibration` into `out_root` (a folder, created, or an
/// `s3://` prefix) with the settings of `template` (its files are ignored). Inputs are hashed
/// in parallel; a recording whose inputs cannot be read, or whose result folder holds a
/// result made otherwise, is failed with its reason. The provenance of a result in object
/// storage is read from there, through the log reader's remote opener.
pub fn plan(
    recordings: &[Recording],
    calibration: &Path,
    out_root: &Path,
    template: &ProcessOptions,
    store: &StoreOptions,
) -> Result<Plan, BatchError> {
    if scanrig_log::source::is_url(calibration) {
        return Err(BatchError::RemoteCalibration {
            url: calibration.to_path_buf(),
        });
    }
    let calibration = std::fs::canonicalize(calibration).map_err(io(calibration))?;
    let (_, calibration_sha256) =
        Calibration::load_with_sha256(&calibration).map_err(|source| BatchError::Calibration {
            path: calibration.clone(),
            source,
        })?;
    let results = Results::open(out_root, store)?;
    let out_root = results.root().to_path_buf();
    let wanted = Wanted {
        calibration: &calibration,
        calibration_sha256: &calibration_sha256,
        results: &results,
        parameters: template.parameters().to_json(),
        flags: process_flags(template),
        store,
    };
    let planned: Vec<Planned> = recordings.par_iter().map(|r| wanted.plan(r)).collect();
    let mut plan = Plan {
        tool_version: TOOL_VERSION.to_owned(),
        calibration: calibration.clone(),
        calibration_sha256: calibration_sha256.clone(),
        out_root: out_root.clone(),
        tasks: Vec::new(),
        skipped: Vec::new(),
        failed: Vec::new(),
    };
    for planned in planned {
        match planned {
            Planned::Task(task) => plan.tasks.push(task),
            Planned::Skipped(settled) => plan.skipped.push(settled),
            Planned::Failed(settled) => plan.failed.push(settled),
        }
    }
    Ok(plan)
}

/// The `scanrig process` flags that give `options`' settings (what the command line can
/// set: time range, outputs, laser, tilt and camera sources).
pub fn process_flags(options: &ProcessOptions) -> Vec<String> {
    let mut flags = Vec::new();
    let mut flag = |name: &str, value: Option<String>| {
        flags.push(name.to_owned());
        flags.extend(value);
    };
    if let Some(start) = options.start_s {
        flag("--start", Some(start.to_string()));
    }
    if let Some(end) = options.end_s {
        flag("--end", Some(end.to_string()));
    }
    if options.pcd {
        flag("--pcd", None);
    }
    if options.depth_png {
        flag("--depth-png", None);
    }
    if options.sweep.laser != LaserSource::Scip {
        flag("--laser", Some(options.sweep.laser.to_string()));
    }
    if options.sweep.tilt != TiltSource::Servo {
        flag("--tilt", Some(options.sweep.tilt.to_string()));
    }
    if let Some(camera) = &options.camera_topic {
        flag("--camera", Some(camera.clone()));
    }
    flags
}

/// Where a batch's results go.
enum Results {
    /// A folder: each result written under a temporary name and renamed.
    Folder(PathBuf),
    /// An `s3://` prefix: each result published, `processed.mcap` last.
    Store { url: PathBuf, publisher: Publisher },
}

impl Results {
    fn open(out_root: &Path, store: &StoreOptions) -> Result<Results, BatchError> {
        if scanrig_log::source::is_url(out_root) {
            let location = Location::parse(&out_root.display().to_string())?;
            let publisher = Publisher::open(&location, store)?;
            return Ok(Results::Store {
                url: PathBuf::from(location.to_string()),
                publisher,
            });
        }
        std::fs::create_dir_all(out_root).map_err(io(out_root))?;
        Ok(Results::Folder(
            std::fs::canonicalize(out_root).map_err(io(out_root))?,
        ))
    }

    fn root(&self) -> &Path {
        match self {
            Results::Folder(root) => root,
            Results::Store { url, .. } => url,
        }
    }

    /// Whether the result `name` (`<recording>/<12 hex>`) is there: a folder (complete,
    /// since it was renamed into place) or a published `processed.mcap`.
    fn finished(&self, name: &str) -> Result<bool, String> {
        match self {
            Results::Folder(root) => Ok(root.join(name).exists()),
            Results::Store { publisher, .. } => publisher
                .has(&format!("{name}/{PROCESSED_FILE}"))
                .map_err(|e| e.to_string()),
        }
    }

    /// Where the result `digits` of `recording` is written before it is complete.
    fn partial(&self, recording: &str, digits: &str) -> Option<PathBuf> {
        match self {
            Results::Folder(root) => Some(root.join(recording).join(format!(".{digits}.partial"))),
            Results::Store { .. } => None,
        }
    }
}

/// What every result of the batch must be made from.
struct Wanted<'a> {
    calibration: &'a Path,
    calibration_sha256: &'a str,
    results: &'a Results,
    parameters: serde_json::Value,
    flags: Vec<String>,
    store: &'a StoreOptions,
}

impl Wanted<'_> {
    fn plan(&self, recording: &Recording) -> Planned {
        let inputs: Vec<String> = recording
            .parts
            .iter()
            .map(|p| absolute(&p.location))
            .collect();
        let digits = self
            .calibration_sha256
            .get(..CALIBRATION_DIGITS)
            .unwrap_or(self.calibration_sha256);
        let output = self.results.root().join(&recording.name).join(digits);
        let settled = |output: Option<PathBuf>, reason: String| Settled {
            recording: recording.name.clone(),
            inputs: inputs.clone(),
            output,
            reason,
        };
        let input_sha256 = match self.hash(recording) {
            Ok(hashes) => hashes,
            Err(reason) => return Planned::Failed(settled(None, reason)),
        };
        let finished = self
            .results
            .finished(&format!("{}/{digits}", recording.name));
        let finished = match finished {
            Ok(finished) => finished,
            Err(reason) => return Planned::Failed(settled(Some(output), reason)),
        };
        if finished {
            return match self.differences(&output, &input_sha256) {
                Ok(()) => Planned::Skipped(settled(
                    Some(output),
                    "done already: same inputs, calibration, parameters and scanrig version".into(),
                )),
                Err(reason) => Planned::Failed(settled(
                    Some(output.clone()),
                    format!(
                        "{}: {reason}; results are never overwritten: move it away to reprocess",
                        output.display()
                    ),
                )),
            };
        }
        let partial = self.results.partial(&recording.name, digits);
        let mut command = vec!["scanrig".to_owned(), "process".to_owned()];
        command.extend(inputs.iter().cloned());
        command.extend([
            "-c".to_owned(),
            self.calibration.display().to_string(),
            "-o".to_owned(),
            partial.as_ref().unwrap_or(&output).display().to_string(),
        ]);
        command.extend(self.flags.iter().cloned());
        if let Some(endpoint) = &self.store.endpoint {
            command.extend(["--endpoint".to_owned(), endpoint.clone()]);
        }
        command.push("--json".to_owned());
        Planned::Task(Task {
            recording: recording.name.clone(),
            inputs,
            input_sha256,
            calibration: self.calibration.to_path_buf(),
            calibration_sha256: self.calibration_sha256.to_owned(),
            output,
            partial,
            expected_sweeps: recording.parts.iter().map(|p| p.sweeps).sum(),
            command,
        })
    }

    /// The SHA-256 of every file the recording's processing reads, in the order `process`
    /// hashes them (an `s3://` object through the installed remote opener); a reason when
    /// one cannot be read.
    fn hash(&self, recording: &Recording) -> Result<Vec<String>, String> {
        let mut hashes = Vec::new();
        for part in &recording.parts {
            if let Some(sha256) = &part.sha256 {
                hashes.push(sha256.clone());
            } else {
                let files = scanrig_log::recording_files(Path::new(&part.location))
                    .map_err(|e| e.to_string())?;
                for file in files {
                    let hashed =
                        HashedFile::read(&file).map_err(|e| format!("{}: {e}", file.display()))?;
                    hashes.push(hashed.sha256);
                }
            }
        }
        Ok(hashes)
    }

    /// Ok when the result in `output` was made from these inputs, this calibration, these
    /// parameters and this scanrig version; otherwise what differs.
    fn differences(&self, output: &Path, input_sha256: &[String]) -> Result<(), String> {
        let processed = output.join(PROCESSED_FILE);
        let reader = scanrig_log::LogReader::open(&[&processed])
            .map_err(|e| format!("not a finished result ({e})"))?;
        let records = reader
            .metadata()
            .map_err(|e| format!("not a finished result ({e})"))?;
        let Some(record) = records.into_iter().find(|m| m.name == metadata::PROVENANCE) else {
            return Err(format!("{PROCESSED_FILE} has no provenance record"));
        };
        let entries: &BTreeMap<String, String> = &record.metadata;
        let entry = |key: &str| entries.get(key).map(String::as_str).unwrap_or("");
        #[derive(Deserialize)]
        struct Hashed {
            sha256: String,
        }
        let made_from: Vec<String> = serde_json::from_str::<Vec<Hashed>>(entry("inputs"))
            .map_err(|e| format!("its provenance's inputs are not readable: {e}"))?
            .into_iter()
            .map(|h| h.sha256)
            .collect();
        let mut parameters: serde_json::Value =
            serde_json::from_str(entry("parameters")).unwrap_or_default();
        // Where the intrinsics came from follows from the inputs and the calibration.
        if let Some(object) = parameters.as_object_mut() {
            object.remove(INTRINSICS_KEY);
        }
        if made_from != input_sha256 {
            return Err("holds a result made from other inputs".into());
        }
        if entry("calibration_sha256") != self.calibration_sha256 {
            return Err("holds a result made with another calibration".into());
        }
        if parameters != self.parameters {
            return Err("holds a result made with other parameters".into());
        }
        if entry("tool_version") != TOOL_VERSION {
            return Err(format!(
                "holds a result made by scanrig {}, not {TOOL_VERSION}",
                entry("tool_version")
            ));
        }
        Ok(())
    }
}

/// A local path made absolute (so a task runs from any folder); URLs as they are.
fn absolute(location: &str) -> String {
    if location.contains("://") {
        return location.to_owned();
    }
    std::path::absolute(location).map_or_else(|_| location.to_owned(), |p| p.display().to_string())
}
