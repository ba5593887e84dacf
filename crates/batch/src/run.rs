//! Running a plan's tasks on this machine: `jobs` recordings at once, each with the same
//! code as `scanrig process` (its sweeps in parallel on rayon's one pool, which the
//! concurrent recordings share, so more jobs overlap reading, hashing and writing without
//! oversubscribing the cores), each into its temporary folder, renamed when complete, or
//! published to an `s3://` OUT_ROOT ([`crate::process_to_store`]).

use std::path::Path;
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

use scanrig::jobs::Progress;
use scanrig::jobs::process::{ProcessOptions, process};
use scanrig_dataset::StoreOptions;

use crate::plan::{Plan, Task};
use crate::summary::{BatchReport, RecordingResult};

/// Receives a batch's progress; every method may be called from several threads.
pub trait BatchProgress: Sync {
    /// `recordings` tasks begin, announcing `expected_sweeps` sweeps in all.
    fn begin(&self, recordings: u64, expected_sweeps: u64) {
        let _ = (recordings, expected_sweeps);
    }
    /// A task found `sweeps` sweeps to write where its recording's summary announced
    /// `expected`.
    fn sweeps_found(&self, expected: u64, sweeps: u64) {
        let _ = (expected, sweeps);
    }
    /// `sweeps` more are written.
    fn sweeps_done(&self, sweeps: u64) {
        let _ = sweeps;
    }
    /// A task ended.
    fn finished(&self, result: &RecordingResult) {
        let _ = result;
    }
    fn end(&self) {}
}

/// The default `--jobs`: half the cores (at least one). Each recording's sweeps already run
/// on every core; a second recording at once fills the serial stretches of the first
/// (reading and hashing, preparing the replay, finishing files).
pub fn default_jobs() -> usize {
    std::thread::available_parallelism().map_or(1, |n| (n.get() / 2).max(1))
}

/// Runs `plan`'s tasks, `jobs` at once, with `template`'s settings; one task failing never
/// stops the others. The report covers the plan's skipped and failed recordings too.
/// `store` reaches the object storage of `s3://` inputs and outputs.
pub fn run(
    plan: &Plan,
    template: &ProcessOptions,
    store: &StoreOptions,
    jobs: usize,
    progress: &dyn BatchProgress,
) -> BatchReport {
    let started = Instant::now();
    progress.begin(
        plan.tasks.len() as u64,
        plan.tasks.iter().map(|t| t.expected_sweeps).sum(),
    );
    let next = AtomicUsize::new(0);
    let results = Mutex::new(Vec::with_capacity(plan.tasks.len()));
    std::thread::scope(|scope| {
        for _ in 0..jobs.clamp(1, plan.tasks.len().max(1)) {
            scope.spawn(|| {
                while let Some(task) = plan.tasks.get(next.fetch_add(1, Ordering::Relaxed)) {
                    let result = run_task(task, template, store, progress);
                    progress.finished(&result);
                    results
                        .lock()
                        .unwrap_or_else(std::sync::PoisonError::into_inner)
                        .push(result);
                }
            });
        }
    });
    progress.end();
    let results = results
        .into_inner()
        .unwrap_or_else(std::sync::PoisonError::into_inner);
    BatchReport::new(plan, "local", results, started.elapsed().as_secs_f64())
}

/// One task, following the plan's protocol.
fn run_task(
    task: &Task,
    template: &ProcessOptions,
    store: &StoreOptions,
    progress: &dyn BatchProgress,
) -> RecordingResult {
    let mut options = template.clone();
    options.inputs = task.inputs.iter().map(Into::into).collect();
    options.calibration = task.calibration.clone();
    let counting = TaskProgress {
        expected: task.expected_sweeps,
        batch: progress,
    };
    let Some(partial) = &task.partial else {
        return match crate::process_to_store(&options, &task.output, store, &counting) {
            Ok(report) => RecordingResult::done(task, &report),
            Err(e) => RecordingResult::failed(task, e.to_string()),
        };
    };
    options.output_dir = partial.clone();
    run_into_folder(task, &options, partial, &counting)
}

/// A task into a folder: clear a stopped run's temporary folder, process into it, rename it
/// to the result's name.
fn run_into_folder(
    task: &Task,
    options: &ProcessOptions,
    partial: &Path,
    counting: &TaskProgress,
) -> RecordingResult {
    let failed = |reason: String| RecordingResult::failed(task, reason);
    if partial.exists()
        && let Err(e) = std::fs::remove_dir_all(partial)
    {
        return failed(format!(
            "{}: clearing a stopped run's folder: {e}",
            partial.display()
        ));
    }
    let report = match process(options, counting) {
        Ok(report) => report,
        Err(e) => {
            // Nothing of a failed task is kept; a leftover would be cleared by the next run.
            let _ = std::fs::remove_dir_all(partial);
            return failed(e.to_string());
        }
    };
    if task.output.exists() {
        return failed(format!(
            "{}: appeared while this task ran (another batch into the same OUT_ROOT?); kept, and this run's result left in {}",
            task.output.display(),
            partial.display()
        ));
    }
    match std::fs::rename(partial, &task.output) {
        Ok(()) => RecordingResult::done(task, &report),
        Err(e) => failed(format!(
            "renaming {} to {}: {e}",
            partial.display(),
            task.output.display()
        )),
    }
}

/// One task's `process` progress, counted into the batch's.
struct TaskProgress<'a> {
    expected: u64,
    batch: &'a dyn BatchProgress,
}

impl Progress for TaskProgress<'_> {
    fn start(&self, total: u64) {
        self.batch.sweeps_found(self.expected, total);
    }

    fn advance(&self, done: u64) {
        self.batch.sweeps_done(done);
    }
}
