//! How a long job tells its caller what it is doing while it works: through a [`Progress`]
//! the caller implements. The command line draws a bar and prints status lines on stderr;
//! the demo and the tests pass [`Quiet`]. The jobs themselves never draw or print.

/// Receives a job's progress. Every method does nothing unless implemented; a job may call
/// them from several threads.
pub trait Progress: Sync {
    /// A line worth showing a user while the job runs: an input skipped and why, a count.
    fn status(&self, message: &str) {
        let _ = message;
    }

    /// `total` units of work begin (the sweeps `process` writes).
    fn start(&self, total: u64) {
        let _ = total;
    }

    /// `done` more units of work are finished.
    fn advance(&self, done: u64) {
        let _ = done;
    }

    /// The units begun by [`Progress::start`] are all done.
    fn finish(&self) {}
}

/// Progress nobody watches.
#[derive(Debug, Clone, Copy, Default)]
pub struct Quiet;

impl Progress for Quiet {}
