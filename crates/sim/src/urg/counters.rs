//! What the emulator did, for tests and the runner's status: requests taken, replies and scans
//! sent, bytes on the wire, every injected fault, and a log of the scans sent.

use std::collections::VecDeque;

/// Running totals since the emulator started.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Counters {
    /// Request lines answered (including refusals).
    pub requests: u64,
    /// Request lines longer than a request can be, dropped without answer.
    pub overlong_lines: u64,
    /// Requests refused with an error status.
    pub refusals: u64,
    /// Replies sent, scans of a stream included.
    pub replies: u64,
    /// Scans sent (MD/MS/ME stream scans and GD/GS/GE replies).
    pub scans: u64,
    /// Bytes released to the host, faults applied.
    pub bytes: u64,
    /// Bytes the device produced while the link was down (never sent).
    pub lost_bytes: u64,
    pub flipped_bytes: u64,
    pub dropped_bytes: u64,
    pub garbage_bytes: u64,
    pub delayed_replies: u64,
    pub injected_disconnects: u64,
    /// Unplugs (injected or asked for).
    pub unplugs: u64,
}

/// One scan as sent.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ScanRecord {
    /// 0 for the first scan the emulator sent, then 1, 2, …
    pub sequence: u64,
    /// The timestamp the scan carries: the device counter at step 0.
    pub timestamp_ms: u32,
    /// Host time of step 0.
    pub step0_host_ns: i64,
    /// Host time the scan's data was complete (it went on the wire then, or later when paced
    /// or delayed).
    pub ready_ns: i64,
    /// MD/MS/ME: the remaining count its echo carries; `None` for GD/GS/GE.
    pub remaining: Option<u32>,
}

/// The newest scans sent, bounded so soak runs keep constant memory.
#[derive(Clone, Debug)]
pub struct ScanLog {
    records: VecDeque<ScanRecord>,
    capacity: usize,
}

impl ScanLog {
    pub(crate) fn new(capacity: usize) -> Self {
        Self {
            records: VecDeque::with_capacity(capacity.min(4096)),
            capacity,
        }
    }

    pub(crate) fn push(&mut self, record: ScanRecord) {
        if self.capacity == 0 {
            return;
        }
        if self.records.len() == self.capacity {
            self.records.pop_front();
        }
        self.records.push_back(record);
    }

    /// The kept records, oldest first.
    pub fn records(&self) -> impl ExactSizeIterator<Item = &ScanRecord> {
        self.records.iter()
    }
}
