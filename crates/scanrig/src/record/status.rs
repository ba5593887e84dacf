//! What the recorder reports while it runs: a [`RecordingStatus`] once a second and the
//! [`StopReason`] when it stops, handed to the caller's [`RecordObserver`]. Showing them
//! (a status line, a log, nothing) is the caller's business.

use std::collections::BTreeMap;
use std::fmt;
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

use super::sink::Counters;

/// The recording over the last interval.
#[derive(Debug, Clone, PartialEq)]
pub struct RecordingStatus {
    /// Since the devices started.
    pub elapsed: Duration,
    /// Messages written per second, by topic (every topic written so far, idle ones at 0).
    pub rates_hz: BTreeMap<String, f64>,
    /// Camera frames dropped so far (the writer fell behind).
    pub dropped: u64,
    /// Device errors so far (each one retried or reconnected).
    pub errors: u64,
    pub bytes_written: u64,
    pub write_rate_bytes_per_s: f64,
    /// Free disk where the recording goes, if the filesystem says.
    pub free_bytes: Option<u64>,
}

impl RecordingStatus {
    /// How long the free disk lasts at the current write rate (unknown while nothing is
    /// being written).
    pub fn time_left(&self) -> Option<Duration> {
        let free = self.free_bytes?;
        (self.write_rate_bytes_per_s > 1.0)
            .then(|| Duration::from_secs_f64(free as f64 / self.write_rate_bytes_per_s))
    }
}

/// Why a recording stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StopReason {
    /// The caller's stop flag was set (Ctrl-C, SIGTERM, a test or the demo being done).
    Requested,
    /// `--duration` elapsed.
    DurationReached,
    /// `--sweeps` sweeps were completed.
    SweepsDone,
    /// Free disk fell to `output.reserve_mib`.
    DiskReserve { reserve_mib: u64 },
}

impl fmt::Display for StopReason {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Self::Requested => "stopped (signal or request)",
            Self::DurationReached => "duration reached",
            Self::SweepsDone => "sweeps done",
            Self::DiskReserve { .. } => "disk full (reserve reached)",
        })
    }
}

impl serde::Serialize for StopReason {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        serializer.collect_str(self)
    }
}

/// Receives what the recorder reports, on the thread that called
/// [`record_with`](super::record_with).
pub trait RecordObserver {
    /// Once a second while recording.
    fn status(&mut self, status: &RecordingStatus);
    /// The recorder stopped taking data and is finishing the file.
    fn stopping(&mut self, reason: StopReason);
}

/// Reports nothing.
impl RecordObserver for () {
    fn status(&mut self, _: &RecordingStatus) {}
    fn stopping(&mut self, _: StopReason) {}
}

/// Turns the writer's running counts into rates over the time since the last status.
#[derive(Debug)]
pub(super) struct StatusMeter {
    at: Instant,
    topics: BTreeMap<String, (u64, u64)>,
    bytes_written: u64,
}

impl StatusMeter {
    pub fn new(counters: &Counters) -> Self {
        Self {
            at: Instant::now(),
            topics: counters.snapshot(),
            bytes_written: counters.bytes_written.load(Ordering::Relaxed),
        }
    }

    /// The status now, with rates since the last call.
    pub fn sample(
        &mut self,
        elapsed: Duration,
        counters: &Counters,
        free_bytes: Option<u64>,
    ) -> RecordingStatus {
        let now = Self::new(counters);
        let dt_s = now.at.duration_since(self.at).as_secs_f64().max(1e-3);
        let rates_hz = now
            .topics
            .iter()
            .map(|(topic, (written, _))| {
                let before = self.topics.get(topic).map_or(0, |(n, _)| *n);
                (topic.clone(), written.saturating_sub(before) as f64 / dt_s)
            })
            .collect();
        let status = RecordingStatus {
            elapsed,
            rates_hz,
            dropped: now.topics.values().map(|(_, dropped)| dropped).sum(),
            errors: counters.errors.load(Ordering::Relaxed),
            bytes_written: now.bytes_written,
            write_rate_bytes_per_s: now.bytes_written.saturating_sub(self.bytes_written) as f64
                / dt_s,
            free_bytes,
        };
        *self = now;
        status
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_time_left_is_the_free_disk_at_the_write_rate() {
        let status = RecordingStatus {
            elapsed: Duration::from_secs(75),
            rates_hz: BTreeMap::new(),
            dropped: 0,
            errors: 0,
            bytes_written: 3 << 20,
            write_rate_bytes_per_s: 1024.0 * 1024.0,
            free_bytes: Some(60 << 20),
        };
        assert_eq!(status.time_left(), Some(Duration::from_secs(60)));
        let idle = RecordingStatus {
            write_rate_bytes_per_s: 0.0,
            ..status
        };
        assert_eq!(idle.time_left(), None);
    }

    #[test]
    fn stop_reasons_read_as_the_summary_prints_them() {
        assert_eq!(StopReason::DurationReached.to_string(), "duration reached");
        assert_eq!(
            serde_json::to_string(&StopReason::DiskReserve { reserve_mib: 64 }).unwrap(),
            "\"disk full (reserve reached)\""
        );
    }
}
