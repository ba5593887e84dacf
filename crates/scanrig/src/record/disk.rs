//! The free-disk watch: the recorder stops, with a finished file, before the disk fills.

use std::collections::VecDeque;
use std::path::Path;

/// Free bytes for unprivileged users on the filesystem holding `dir`.
pub fn free_bytes(dir: &Path) -> Option<u64> {
    let stat = nix::sys::statvfs::statvfs(dir).ok()?;
    Some(stat.blocks_available().saturating_mul(stat.fragment_size()))
}

/// Ticks the write rate is averaged over: the writer hands a whole chunk (megabytes) to the
/// disk within one tick, so one tick's difference says little.
const RATE_WINDOW_TICKS: usize = 10;

/// Decides, tick by tick, whether the disk still holds what the recording needs to finish:
/// the reserve, the open chunk (held in memory until it closes) and a second more of data.
#[derive(Debug)]
pub struct DiskWatch {
    reserve_bytes: u64,
    chunk_bytes: u64,
    ticks_per_s: u64,
    /// Bytes written at each of the last ticks, oldest first.
    written: VecDeque<u64>,
}

impl DiskWatch {
    pub fn new(reserve_bytes: u64, chunk_bytes: u64, ticks_per_s: u64) -> Self {
        Self {
            reserve_bytes,
            chunk_bytes,
            ticks_per_s,
            written: VecDeque::with_capacity(RATE_WINDOW_TICKS + 1),
        }
    }

    /// One tick: `written` bytes so far, `free` bytes on the disk (if known). True when the
    /// recording must stop now to finish within the reserve.
    pub fn at_reserve(&mut self, written: u64, free: Option<u64>) -> bool {
        self.written.push_back(written);
        if self.written.len() > RATE_WINDOW_TICKS + 1 {
            self.written.pop_front();
        }
        let oldest = self.written.front().copied().unwrap_or(written);
        let ticks = (self.written.len() as u64 - 1).max(1);
        let bytes_per_s = written.saturating_sub(oldest) * self.ticks_per_s / ticks;
        let margin = self.reserve_bytes + self.chunk_bytes + bytes_per_s;
        free.is_some_and(|f| f <= margin)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn free_space_is_readable_here() {
        assert!(free_bytes(Path::new(".")).is_some_and(|b| b > 0));
    }

    #[test]
    fn the_watch_keeps_the_reserve_the_chunk_and_a_second_of_data() {
        let mut watch = DiskWatch::new(100, 50, 10);
        // 10 bytes a tick at 10 ticks a second: 100 B/s, so the margin is 250 bytes.
        for tick in 0..=10 {
            assert!(!watch.at_reserve(tick * 10, Some(251)));
        }
        assert!(watch.at_reserve(110, Some(250)));
        assert!(
            !watch.at_reserve(120, None),
            "unknown free space never stops"
        );
    }
}
