//! The byte stream framed into replies, each with the host times its first and last bytes
//! arrived and a sequence number: what `/urg/scip` stores.
//!
//! Bytes arrive in reads of any size; each read is stamped when it returns. A reply's first
//! byte time is the stamp of the read that delivered it, its last byte time that of the read
//! that completed it. Bytes the decoder could not place in a reply (garbage, torn replies) are
//! counted against the next reply as `discarded_bytes`.

use std::collections::VecDeque;

use super::scip::{DecodeError, Decoder, Event, Reply};

/// One reply's bytes exactly as read, with when they arrived.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RawFrame {
    pub bytes: Vec<u8>,
    /// Host base, ns.
    pub first_byte_ns: i64,
    /// Host base, ns.
    pub last_byte_ns: i64,
    /// Wall clock at the last byte, ns since the Unix epoch.
    pub wall_ns: i64,
    /// Replies read from this sensor so far, from 0.
    pub sequence: u64,
    /// Bytes read since the previous reply that belonged to no reply.
    pub discarded_bytes: u32,
}

/// A decoded reply with its raw frame.
#[derive(Debug, Clone)]
pub struct TimedReply {
    pub reply: Reply,
    pub frame: RawFrame,
}

#[derive(Debug, Clone, Copy)]
struct Arrival {
    /// Stream offset just past the read's last byte.
    end: u64,
    host_ns: i64,
    wall_ns: i64,
}

/// Incremental framing with arrival times; see the module docs.
#[derive(Debug, Default)]
pub struct ReplyReader {
    decoder: Decoder,
    arrivals: VecDeque<Arrival>,
    /// Stream offset of the first byte not yet covered by an event.
    consumed: u64,
    received: u64,
    sequence: u64,
    discarded_since_reply: u64,
}

impl ReplyReader {
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds the bytes of one read, stamped when the read returned.
    pub fn push(&mut self, bytes: &[u8], host_ns: i64, wall_ns: i64) {
        if bytes.is_empty() {
            return;
        }
        self.received += bytes.len() as u64;
        self.arrivals.push_back(Arrival {
            end: self.received,
            host_ns,
            wall_ns,
        });
        self.decoder.push(bytes);
    }

    /// The next reply, or the next stretch of bytes that was not one.
    pub fn next_event(&mut self) -> Option<Result<TimedReply, DecodeError>> {
        match self.decoder.next_event()? {
            Event::Reply(reply) => {
                let start = self.consumed;
                self.consumed += reply.raw.len() as u64;
                let first = self.arrival_covering(start + 1);
                let last = self.arrival_covering(self.consumed);
                let frame = RawFrame {
                    bytes: reply.raw.clone(),
                    first_byte_ns: first.host_ns,
                    last_byte_ns: last.host_ns,
                    wall_ns: last.wall_ns,
                    sequence: self.sequence,
                    discarded_bytes: u32::try_from(self.discarded_since_reply).unwrap_or(u32::MAX),
                };
                self.sequence += 1;
                self.discarded_since_reply = 0;
                self.forget_arrivals_before(self.consumed);
                Some(Ok(TimedReply { reply, frame }))
            }
            Event::Error(error) => {
                self.consumed += error.raw.len() as u64;
                self.discarded_since_reply += error.raw.len() as u64;
                self.forget_arrivals_before(self.consumed);
                Some(Err(error))
            }
        }
    }

    /// Bytes buffered that are not yet a whole reply.
    pub fn buffered(&self) -> usize {
        self.decoder.buffered()
    }

    /// The read that delivered the byte ending at stream offset `end` (1-based end).
    fn arrival_covering(&self, end: u64) -> Arrival {
        self.arrivals
            .iter()
            .find(|a| a.end >= end)
            .or(self.arrivals.back())
            .copied()
            .unwrap_or(Arrival {
                end,
                host_ns: 0,
                wall_ns: 0,
            })
    }

    /// Drops arrivals that end at or before `offset` except the last, which may still be
    /// needed for the bytes after it.
    fn forget_arrivals_before(&mut self, offset: u64) {
        while self.arrivals.len() > 1 && self.arrivals.front().is_some_and(|a| a.end <= offset) {
            self.arrivals.pop_front();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const VV_THEN_QT: &[u8] = b"QT\n00P\n\nQT\n00P\n\n";

    #[test]
    fn replies_carry_the_times_of_their_first_and_last_reads() {
        let mut reader = ReplyReader::new();
        reader.push(&VV_THEN_QT[..3], 100, 1);
        reader.push(&VV_THEN_QT[3..10], 200, 2);
        reader.push(&VV_THEN_QT[10..], 300, 3);
        let a = reader.next_event().unwrap().unwrap();
        assert_eq!(
            (
                a.frame.first_byte_ns,
                a.frame.last_byte_ns,
                a.frame.sequence
            ),
            (100, 200, 0)
        );
        assert_eq!(a.frame.bytes, b"QT\n00P\n\n");
        let b = reader.next_event().unwrap().unwrap();
        assert_eq!(
            (
                b.frame.first_byte_ns,
                b.frame.last_byte_ns,
                b.frame.sequence
            ),
            (200, 300, 1)
        );
        assert!(reader.next_event().is_none());
    }

    #[test]
    fn garbage_is_counted_against_the_next_reply() {
        let mut reader = ReplyReader::new();
        reader.push(b"\xff\xfe\xfd\n", 10, 0);
        reader.push(b"QT\n00P\n\n", 20, 0);
        let mut discarded = 0;
        let reply = loop {
            match reader.next_event().unwrap() {
                Ok(reply) => break reply,
                Err(e) => discarded += e.raw.len(),
            }
        };
        assert_eq!(discarded, 4);
        assert_eq!(reply.frame.discarded_bytes, 4);
        assert_eq!(reply.frame.first_byte_ns, 20);
    }
}
