//! The outgoing wire: a FIFO of replies, each released at its ready time, or byte by byte at
//! the serial byte time when an RS-232 bit rate is set (8N1: 10 bits per byte). USB and TCP
//! are not paced: a reply goes out whole when it is ready.
//!
//! ```text
//!   19 200 bit/s: byte n of a reply leaves at start + n · 520 833 ns,
//!                 start = max(ready, end of the previous reply)
//! ```

use std::collections::VecDeque;

const BITS_PER_BYTE: i64 = 10;
const NS_PER_S: i64 = 1_000_000_000;

#[derive(Debug)]
struct Chunk {
    /// When its first byte starts (paced) or when it goes out whole (unpaced).
    start_ns: i64,
    /// The bit rate it is paced at: a change of rate (SS) applies from the next reply on.
    bit_rate: Option<u32>,
    bytes: Vec<u8>,
    /// Bytes already released.
    sent: usize,
}

/// Replies waiting to go out, in order.
#[derive(Debug, Default)]
pub(crate) struct Wire {
    bit_rate: Option<u32>,
    queue: VecDeque<Chunk>,
    /// When the last queued byte has left.
    busy_until_ns: i64,
}

impl Wire {
    pub(crate) fn new(bit_rate: Option<u32>) -> Self {
        Self {
            bit_rate: bit_rate.filter(|&r| r > 0),
            queue: VecDeque::new(),
            busy_until_ns: i64::MIN,
        }
    }

    /// Paces at `bit_rate` from the next reply on (`None`: unpaced).
    pub(crate) fn set_bit_rate(&mut self, bit_rate: Option<u32>) {
        self.bit_rate = bit_rate.filter(|&r| r > 0);
    }

    /// Queues a reply that is ready at `ready_ns`.
    pub(crate) fn push(&mut self, ready_ns: i64, bytes: Vec<u8>) {
        if bytes.is_empty() {
            return;
        }
        let start_ns = ready_ns.max(self.busy_until_ns);
        self.busy_until_ns = start_ns.saturating_add(duration_ns(self.bit_rate, bytes.len()));
        self.queue.push_back(Chunk {
            start_ns,
            bit_rate: self.bit_rate,
            bytes,
            sent: 0,
        });
    }

    /// Appends to `out` every byte that has left by `now_ns`.
    pub(crate) fn release(&mut self, now_ns: i64, out: &mut Vec<u8>) {
        while let Some(chunk) = self.queue.front_mut() {
            if chunk.start_ns > now_ns {
                return;
            }
            let due = match chunk.bit_rate {
                None => chunk.bytes.len(),
                Some(rate) => {
                    // Bytes n with duration_ns(n) <= elapsed, i.e. n·10^10 < (elapsed + 1)·rate.
                    let elapsed = i128::from(now_ns.saturating_sub(chunk.start_ns));
                    let n = ((elapsed + 1) * i128::from(rate) - 1)
                        / i128::from(BITS_PER_BYTE * NS_PER_S);
                    usize::try_from(n)
                        .unwrap_or(usize::MAX)
                        .min(chunk.bytes.len())
                }
            };
            out.extend_from_slice(chunk.bytes.get(chunk.sent..due).unwrap_or_default());
            chunk.sent = chunk.sent.max(due);
            if chunk.sent < chunk.bytes.len() {
                return;
            }
            self.queue.pop_front();
        }
    }

    /// When the next byte leaves, if any is queued.
    pub(crate) fn next_release_ns(&self) -> Option<i64> {
        let chunk = self.queue.front()?;
        Some(
            chunk
                .start_ns
                .saturating_add(duration_ns(chunk.bit_rate, chunk.sent + 1)),
        )
    }

    /// Drops everything queued (the link went down); returns how many bytes were lost.
    pub(crate) fn clear(&mut self) -> usize {
        let lost = self.queue.iter().map(|c| c.bytes.len() - c.sent).sum();
        self.queue.clear();
        self.busy_until_ns = i64::MIN;
        lost
    }
}

/// Time the first `n` bytes of a reply take on the wire at `bit_rate`.
fn duration_ns(bit_rate: Option<u32>, n: usize) -> i64 {
    match bit_rate {
        Some(rate) => (n as i64).saturating_mul(BITS_PER_BYTE * NS_PER_S) / i64::from(rate),
        None => 0,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unpaced_replies_leave_whole_when_ready() {
        let mut wire = Wire::new(None);
        wire.push(10, b"VV\n".to_vec());
        wire.push(5, b"PP\n".to_vec());
        let mut out = Vec::new();
        wire.release(9, &mut out);
        assert!(out.is_empty());
        assert_eq!(wire.next_release_ns(), Some(10));
        // FIFO: the second reply never overtakes the first.
        wire.release(10, &mut out);
        assert_eq!(out, b"VV\nPP\n");
        assert_eq!(wire.next_release_ns(), None);
    }

    #[test]
    fn paced_at_19200_a_byte_takes_520833_ns() {
        let mut wire = Wire::new(Some(19_200));
        wire.push(0, vec![b'x'; 96]);
        let mut out = Vec::new();
        wire.release(520_832, &mut out);
        assert_eq!(out.len(), 0);
        assert_eq!(wire.next_release_ns(), Some(520_833));
        wire.release(520_833, &mut out);
        assert_eq!(out.len(), 1);
        // 96 bytes · 10 bits / 19 200 bit/s = 50 ms.
        wire.release(49_999_999, &mut out);
        assert_eq!(out.len(), 95);
        wire.release(50_000_000, &mut out);
        assert_eq!(out.len(), 96);
        // A reply ready while the wire is busy waits for it.
        wire.push(10_000_000, vec![b'y'; 2]);
        wire.push(60_000_000, vec![b'z'; 1]);
        assert_eq!(wire.next_release_ns(), Some(50_520_833));
        assert_eq!(wire.clear(), 3);
    }
}
