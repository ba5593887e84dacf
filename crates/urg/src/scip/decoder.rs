//! Finding replies in a byte stream: incremental, resynchronising, bounded.
//!
//! Bytes arrive in arbitrary pieces ([`Decoder::push`]); [`Decoder::next_event`] yields each
//! reply as soon as its blank line is buffered, and a [`DecodeError`] for every run of bytes
//! it had to drop. A reply ends at its first LF LF, so the stream is cut there:
//!
//! ```text
//!   …junk VV LF 00P LF VEND:…;[ LF … LF LF  MD0044072501001 LF 99b LF … LF LF
//!   └─┬──┘└──────────── reply ────────────┘ └───────────── reply ──────────────┘
//!   Garbage: dropped up to the next plausible reply start
//! ```
//!
//! When the bytes up to the next LF LF do not decode, the decoder looks inside them for the
//! earliest later *plausible reply start* — an echo-like line (two capital letters, printable,
//! at most a request long) followed by a valid status line (two characters of 0-9 A-Z and
//! their sum) — and drops what lies before it: garbage, or a reply torn off by the next one
//! (the "II sent during MD" field problem). With no such start, the whole run is reported: as
//! a failed reply (checksum mismatch, …) when it starts like one, else as garbage. Nothing is
//! dropped silently: each error carries the dropped bytes and their stream offset.
//!
//! Memory is bounded: without an LF LF in `max_reply_len` bytes the decoder keeps only the
//! newest half (from its first echo-like line start) and reports the rest as overflow.

use thiserror::Error;

use super::checksum;
use super::request::MAX_REQUEST_LEN;
use super::response::{MAX_LINE_LEN, Reply, ReplyError};

/// Default bound on one reply. The largest real reply, a full ME scan of 1081 steps, is about
/// 6.7 KiB.
pub const DEFAULT_MAX_REPLY_LEN: usize = 32 * 1024;

/// What the decoder found.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Event {
    Reply(Reply),
    Error(DecodeError),
}

/// Bytes the decoder dropped, and why.
#[derive(Clone, Debug, Error, PartialEq, Eq)]
#[error("{kind} (stream offset {offset}, {} bytes dropped)", raw.len())]
pub struct DecodeError {
    /// Stream offset of the first dropped byte (bytes pushed before it).
    pub offset: u64,
    /// The dropped bytes, as received.
    pub raw: Vec<u8>,
    pub kind: DecodeErrorKind,
}

/// Why bytes were dropped.
#[derive(Clone, Debug, Error, PartialEq, Eq)]
pub enum DecodeErrorKind {
    /// A complete reply that does not decode.
    #[error(transparent)]
    Reply(ReplyError),
    /// Bytes that do not start like a reply.
    #[error("bytes that are not a reply")]
    Garbage,
    /// A reply cut short by the start of the next one.
    #[error("reply torn off by the next reply")]
    Torn,
    /// No reply end within the limit.
    #[error("no end of reply within {limit} bytes")]
    Overflow { limit: usize },
    /// The stream ended inside a reply ([`Decoder::finish`]).
    #[error("stream ended inside a reply")]
    Truncated,
}

/// Incremental SCIP 2.0 reply decoder.
#[derive(Debug)]
pub struct Decoder {
    buf: Vec<u8>,
    /// Length of `buf` already searched for LF LF without success.
    searched: usize,
    max_reply_len: usize,
    /// Stream offset of `buf[0]`.
    offset: u64,
    discarded: u64,
}

impl Default for Decoder {
    fn default() -> Self {
        Self::new()
    }
}

impl Decoder {
    /// A decoder with [`DEFAULT_MAX_REPLY_LEN`].
    pub fn new() -> Self {
        Self::with_max_reply_len(DEFAULT_MAX_REPLY_LEN)
    }

    /// A decoder that drops data once `max_reply_len` bytes hold no reply end (at least
    /// `4 * MAX_LINE_LEN`; smaller values are raised to it).
    pub fn with_max_reply_len(max_reply_len: usize) -> Self {
        Decoder {
            buf: Vec::new(),
            searched: 0,
            max_reply_len: max_reply_len.max(4 * MAX_LINE_LEN),
            offset: 0,
            discarded: 0,
        }
    }

    /// Buffers received bytes.
    pub fn push(&mut self, bytes: &[u8]) {
        self.buf.extend_from_slice(bytes);
    }

    /// The next reply or dropped run; `None` when more bytes are needed.
    pub fn next_event(&mut self) -> Option<Event> {
        let Some(end) = self.frame_end() else {
            return self.check_overflow();
        };
        let frame = self.buf.get(..end).unwrap_or_default();
        let error = match Reply::parse(frame) {
            Ok(reply) => {
                self.consume(end);
                return Some(Event::Reply(reply));
            }
            Err(error) => error,
        };
        let head_is_reply = plausible_start(frame);
        let next_start = (1..end).find(|&q| frame.get(q..).is_some_and(plausible_start));
        Some(match next_start {
            Some(start) if head_is_reply => self.discard(start, DecodeErrorKind::Torn),
            Some(start) => self.discard(start, DecodeErrorKind::Garbage),
            None if head_is_reply => self.discard(end, DecodeErrorKind::Reply(error)),
            None => self.discard(end, DecodeErrorKind::Garbage),
        })
    }

    /// All events available now.
    pub fn events(&mut self) -> impl Iterator<Item = Event> + '_ {
        std::iter::from_fn(|| self.next_event())
    }

    /// For the end of a stream (a file replayed to its end, a closed port): like
    /// [`next_event`](Self::next_event), but once no reply is left, the incomplete rest is
    /// returned as [`DecodeErrorKind::Truncated`].
    pub fn finish(&mut self) -> Option<Event> {
        self.next_event().or_else(|| {
            (!self.buf.is_empty()).then(|| self.discard(self.buf.len(), DecodeErrorKind::Truncated))
        })
    }

    /// Bytes buffered, waiting for the end of a reply.
    pub fn buffered(&self) -> usize {
        self.buf.len()
    }

    /// Total bytes dropped so far (the sum of every [`DecodeError`]'s `raw` length).
    pub fn discarded_bytes(&self) -> u64 {
        self.discarded
    }

    /// One past the first LF LF, if buffered.
    fn frame_end(&mut self) -> Option<usize> {
        let from = self.searched.saturating_sub(1);
        let found = self
            .buf
            .get(from..)
            .and_then(|rest| checksum::find(rest, b"\n\n"));
        match found {
            Some(at) => Some(from + at + 2),
            None => {
                self.searched = self.buf.len();
                None
            }
        }
    }

    /// Drops all but the newest half of the limit once the buffer exceeds it without a reply end.
    fn check_overflow(&mut self) -> Option<Event> {
        let len = self.buf.len();
        if len <= self.max_reply_len {
            return None;
        }
        let window = len - self.max_reply_len / 2;
        let keep_from = (window..len)
            .find(|&q| {
                self.buf.get(q - 1) == Some(&b'\n')
                    && self.buf.get(q..).is_some_and(starts_like_echo)
            })
            .unwrap_or(len - MAX_REQUEST_LEN);
        let limit = self.max_reply_len;
        Some(self.discard(keep_from, DecodeErrorKind::Overflow { limit }))
    }

    fn consume(&mut self, n: usize) {
        self.buf.drain(..n);
        self.offset += n as u64;
        self.searched = 0;
    }

    fn discard(&mut self, n: usize, kind: DecodeErrorKind) -> Event {
        let raw: Vec<u8> = self.buf.drain(..n).collect();
        let offset = self.offset;
        self.offset += n as u64;
        self.discarded += n as u64;
        self.searched = 0;
        Event::Error(DecodeError { offset, raw, kind })
    }
}

/// Two capital letters, as every command (and `SCIP2.0`) starts.
fn starts_like_echo(bytes: &[u8]) -> bool {
    matches!(bytes, [a, b, ..] if a.is_ascii_uppercase() && b.is_ascii_uppercase())
}

/// Whether `bytes` start with an echo-like line and a valid status line.
fn plausible_start(bytes: &[u8]) -> bool {
    if !starts_like_echo(bytes) {
        return false;
    }
    let head = bytes.get(..=MAX_REQUEST_LEN).unwrap_or(bytes);
    let Some(echo_len) = head.iter().position(|&b| b == b'\n') else {
        return false;
    };
    let printable = bytes
        .get(..echo_len)
        .is_some_and(|echo| echo.iter().all(|b| (0x20..=0x7E).contains(b)));
    let status_ok = match bytes.get(echo_len + 1..echo_len + 5) {
        Some([a, b, sum, b'\n']) => {
            let code = |c: &u8| c.is_ascii_digit() || c.is_ascii_uppercase();
            code(a) && code(b) && checksum::check_line(&[*a, *b, *sum]).is_ok()
        }
        _ => false,
    };
    printable && status_ok
}

#[cfg(test)]
mod tests {
    use super::*;

    const VV: &[u8] = b"VV\n00P\nPROT:SCIP 2.0;N\n\n";
    const BM: &[u8] = b"BM\n02R\n\n";

    fn drain(decoder: &mut Decoder) -> Vec<Event> {
        decoder.events().collect()
    }

    fn replies(events: &[Event]) -> Vec<&[u8]> {
        events
            .iter()
            .filter_map(|e| match e {
                Event::Reply(r) => Some(r.raw.as_slice()),
                Event::Error(_) => None,
            })
            .collect()
    }

    fn errors(events: &[Event]) -> Vec<&DecodeError> {
        events
            .iter()
            .filter_map(|e| match e {
                Event::Error(e) => Some(e),
                Event::Reply(_) => None,
            })
            .collect()
    }

    fn kinds(events: &[Event]) -> Vec<&DecodeErrorKind> {
        errors(events).into_iter().map(|e| &e.kind).collect()
    }

    #[test]
    fn byte_by_byte() {
        let mut decoder = Decoder::new();
        let mut events = Vec::new();
        for &byte in [VV, BM].concat().iter() {
            decoder.push(&[byte]);
            events.extend(drain(&mut decoder));
        }
        assert_eq!(replies(&events), vec![VV, BM]);
        assert_eq!(decoder.buffered(), 0);
        assert_eq!(decoder.discarded_bytes(), 0);
    }

    #[test]
    fn garbage_without_line_break_before_a_reply() {
        let mut decoder = Decoder::new();
        decoder.push(b"\x00\xffjunk");
        decoder.push(VV);
        let events = drain(&mut decoder);
        assert_eq!(replies(&events), vec![VV]);
        assert_eq!(kinds(&events), vec![&DecodeErrorKind::Garbage]);
        let dropped = errors(&events);
        assert_eq!(
            dropped.first().map(|e| (e.offset, e.raw.as_slice())),
            Some((0, &b"\x00\xffjunk"[..]))
        );
        assert_eq!(decoder.discarded_bytes(), 6);
    }

    #[test]
    fn torn_reply_then_intact_reply() {
        let mut decoder = Decoder::new();
        decoder.push(b"MD0044072501001\n99b\nJUGnD\n0680680");
        decoder.push(VV);
        let events = drain(&mut decoder);
        assert_eq!(replies(&events), vec![VV]);
        assert_eq!(kinds(&events), vec![&DecodeErrorKind::Torn]);
    }

    #[test]
    fn reply_interleaved_into_a_scan() {
        // II sent during MD: the II reply lands between two data blocks.
        let mut decoder = Decoder::new();
        decoder.push(b"MD0044072501001\n99b\nJUGnD\n");
        decoder.push(VV);
        decoder.push(b"068068067L\n\n");
        decoder.push(BM);
        let events = drain(&mut decoder);
        assert_eq!(replies(&events), vec![VV, BM]);
        assert_eq!(
            kinds(&events),
            vec![&DecodeErrorKind::Torn, &DecodeErrorKind::Garbage]
        );
    }

    #[test]
    fn bad_checksum_is_reported_and_decoding_goes_on() {
        let mut decoder = Decoder::new();
        decoder.push(b"PP\n00P\nDMIN:20;5\n\n");
        decoder.push(BM);
        let events = drain(&mut decoder);
        assert_eq!(replies(&events), vec![BM]);
        assert_eq!(
            kinds(&events),
            vec![&DecodeErrorKind::Reply(ReplyError::Checksum {
                line: 3,
                expected: b'4',
                actual: b'5'
            })]
        );
    }

    #[test]
    fn unknown_command_echo_is_a_reply_error() {
        let mut decoder = Decoder::new();
        decoder.push(b"XX\n0Ee\n\n");
        let events = drain(&mut decoder);
        assert_eq!(
            kinds(&events),
            vec![&DecodeErrorKind::Reply(ReplyError::UnknownCommand {
                echo: "XX".into()
            })]
        );
    }

    #[test]
    fn memory_stays_bounded_and_the_next_reply_survives() {
        let mut decoder = Decoder::with_max_reply_len(0);
        let limit = 4 * MAX_LINE_LEN;
        let mut events = Vec::new();
        for _ in 0..100 {
            decoder.push(&[b'x'; 97]);
            events.extend(drain(&mut decoder));
            assert!(decoder.buffered() <= limit);
        }
        decoder.push(b"\n");
        decoder.push(VV);
        events.extend(drain(&mut decoder));
        assert_eq!(replies(&events), vec![VV]);
        assert!(kinds(&events).contains(&&DecodeErrorKind::Overflow { limit }));
        let dropped: usize = errors(&events).iter().map(|e| e.raw.len()).sum();
        assert_eq!(dropped as u64, decoder.discarded_bytes());
        assert_eq!(dropped, 9701);
    }

    #[test]
    fn finish_reports_the_incomplete_rest() {
        let mut decoder = Decoder::new();
        decoder.push(BM);
        decoder.push(b"VV\n00P\n");
        let events: Vec<_> = std::iter::from_fn(|| decoder.finish()).collect();
        assert_eq!(replies(&events), vec![BM]);
        assert_eq!(kinds(&events), vec![&DecodeErrorKind::Truncated]);
        assert_eq!(decoder.buffered(), 0);
    }

    #[test]
    fn plausibility() {
        assert!(plausible_start(b"VV\n00P\n"));
        assert!(plausible_start(b"SCIP2.0\n0Ee\n"));
        assert!(!plausible_start(b"VV\n00Q\n"));
        assert!(!plausible_start(b"VV\n00P"));
        assert!(!plausible_start(b"vv\n00P\n"));
        assert!(!plausible_start(b"V\n00P\n"));
    }
}
