//! Request lines: a [`Command`] plus optional [`Tag`], parsed the way the sensor does.
//!
//! The emulator reads what the host wrote, and the decoder reads echo lines, with the same
//! parser. Each refusal maps to the status the sensor answers with ([`RequestError::status`]):
//!
//! ```text
//!   "MD0044072501000;scan 7\r\n"
//!    └┬┘└─────┬─────┘ └─┬──┘└┬─┘
//!     │    params       tag   terminator: LF, CR or CRLF
//!     code: unknown → 0E       too long → 0G, bad character → 0H
//!           wrong parameter length → 0C, non-numeric field → 01 02 03 06 07
//! ```

use thiserror::Error;

use super::command::{Command, CommandCode};
use super::status::{
    BitRateError, GenericError, MotorSpeedError, ScanError, SensitivityError, Status, StatusError,
    TimeError,
};
use super::tag::{Tag, TagError};

/// A command as sent, with its tag.
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub struct Request {
    pub command: Command,
    pub tag: Option<Tag>,
}

/// Why a request line is refused; [`refusal`](Self::refusal) is what the sensor answers.
#[derive(Clone, Copy, Debug, Error, PartialEq, Eq)]
pub enum RequestError {
    /// Answered `0E` (`0D` means the same in the specification).
    #[error("undefined command")]
    UndefinedCommand,
    /// Answered `0C` ("insufficient parameters"; used for any wrong length).
    #[error("{code} takes {expected} parameter characters, got {actual}")]
    ParameterLength {
        code: CommandCode,
        expected: usize,
        actual: usize,
    },
    /// Answered `0G` or `0H`.
    #[error("invalid tag: {0}")]
    Tag(#[from] TagError),
    /// A non-numeric MD/MS/ME/GD/GS/GE field (`01`, `02`, `03`, `06`, `07`).
    #[error(transparent)]
    Scan(ScanError),
    /// Answered `04`; from [`Command::check_steps`].
    #[error("end step {end} is beyond the sensor's last step {max}")]
    EndOutOfRange { end: u32, max: u32 },
    /// Answered `05`; from [`Command::check_steps`].
    #[error("end step {end} is before start step {start}")]
    EndBeforeStart { start: u32, end: u32 },
    /// A TM control code other than 0, 1, 2 (`01`).
    #[error(transparent)]
    Time(TimeError),
    /// An HS parameter other than 0, 1 (`01`).
    #[error(transparent)]
    Sensitivity(SensitivityError),
    /// A non-numeric CR parameter (`01`).
    #[error(transparent)]
    MotorSpeed(MotorSpeedError),
    /// A non-numeric SS parameter (`01`).
    #[error(transparent)]
    BitRate(BitRateError),
}

impl RequestError {
    /// The refusal a sensor answers this request with.
    pub fn refusal(&self) -> StatusError {
        match *self {
            RequestError::UndefinedCommand => StatusError::Generic(GenericError::UndefinedCommand),
            RequestError::ParameterLength { .. } => {
                StatusError::Generic(GenericError::InsufficientParameters)
            }
            RequestError::Tag(TagError::TooLong { .. }) => {
                StatusError::Generic(GenericError::TagTooLong)
            }
            RequestError::Tag(TagError::InvalidChar { .. }) => {
                StatusError::Generic(GenericError::InvalidTag)
            }
            RequestError::Scan(e) => StatusError::Scan(e),
            RequestError::EndOutOfRange { .. } => StatusError::Scan(ScanError::EndOutOfRange),
            RequestError::EndBeforeStart { .. } => StatusError::Scan(ScanError::EndBeforeStart),
            RequestError::Time(e) => StatusError::Time(e),
            RequestError::Sensitivity(e) => StatusError::Sensitivity(e),
            RequestError::MotorSpeed(e) => StatusError::MotorSpeed(e),
            RequestError::BitRate(e) => StatusError::BitRate(e),
        }
    }

    /// The status line of that refusal.
    pub fn status(&self) -> Status {
        self.refusal().status()
    }
}

impl Request {
    /// A request without tag.
    pub fn new(command: Command) -> Self {
        Request { command, tag: None }
    }

    /// Parses one request (or echo) line; one trailing LF, CR or CRLF is ignored.
    pub fn parse(line: &[u8]) -> Result<Request, RequestError> {
        let line = strip_terminator(line);
        let mut parts = line.splitn(2, |&b| b == b';');
        let body = parts.next().unwrap_or_default();
        let tag = parts.next().map(Tag::from_bytes).transpose()?;
        let (code, params) = CommandCode::split(body).ok_or(RequestError::UndefinedCommand)?;
        Ok(Request {
            command: Command::from_parts(code, params)?,
            tag,
        })
    }

    /// The bytes to send (LF terminated).
    pub fn encode(&self) -> Vec<u8> {
        self.command.encode(self.tag.as_ref())
    }

    /// The line the sensor echoes for this request.
    pub fn echo(&self) -> Vec<u8> {
        self.command.echo(self.tag.as_ref())
    }
}

/// `line` without one trailing CRLF, LF or CR.
fn strip_terminator(line: &[u8]) -> &[u8] {
    line.strip_suffix(b"\r\n")
        .or_else(|| line.strip_suffix(b"\n"))
        .or_else(|| line.strip_suffix(b"\r"))
        .unwrap_or(line)
}

/// Longest request line [`RequestSplitter`] buffers; the longest valid one is 32 bytes
/// (`MD` + 13 parameter digits + `;` + 16 tag characters).
pub const MAX_REQUEST_LEN: usize = 64;

/// Cuts the bytes a host writes into request lines, for the emulator's side of the link.
///
/// CR, LF and CRLF all end a line; empty lines (the LF of a CRLF, stray terminators) are
/// skipped. A line longer than [`MAX_REQUEST_LEN`] is dropped and reported by its length, so a
/// host writing garbage cannot grow the buffer.
#[derive(Debug, Default)]
pub struct RequestSplitter {
    line: Vec<u8>,
    /// Bytes of the current line seen beyond the cap.
    overflow: usize,
    lines: std::collections::VecDeque<Result<Vec<u8>, usize>>,
}

impl RequestSplitter {
    /// A splitter with nothing buffered.
    pub fn new() -> Self {
        Self::default()
    }

    /// Buffers written bytes.
    pub fn push(&mut self, bytes: &[u8]) {
        for &byte in bytes {
            if byte == b'\n' || byte == b'\r' {
                self.end_line();
            } else if self.line.len() < MAX_REQUEST_LEN {
                self.line.push(byte);
            } else {
                self.overflow += 1;
            }
        }
    }

    /// The next complete line without its terminator, or `Err(length)` for a line that was
    /// too long and dropped.
    pub fn next_line(&mut self) -> Option<Result<Vec<u8>, usize>> {
        self.lines.pop_front()
    }

    fn end_line(&mut self) {
        let line = std::mem::take(&mut self.line);
        if self.overflow > 0 {
            self.lines.push_back(Err(line.len() + self.overflow));
            self.overflow = 0;
        } else if !line.is_empty() {
            self.lines.push_back(Ok(line));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scip::command::TimeMode;

    #[test]
    fn parses_terminators_and_tags() {
        for line in [&b"TM1;ab\n"[..], b"TM1;ab\r", b"TM1;ab\r\n", b"TM1;ab"] {
            let request = Request::parse(line).expect("valid");
            assert_eq!(request.command, Command::Tm(TimeMode::Read));
            assert_eq!(request.tag.as_ref().map(Tag::as_str), Some("ab"));
        }
        assert_eq!(
            Request::parse(b"VV;").map(|r| r.tag),
            Ok(Some(Tag::new("").expect("empty")))
        );
    }

    #[test]
    fn round_trips_the_fixture_requests() {
        for line in [
            &b"GD0044072501"[..],
            b"ME0000108001101",
            b"CR00",
            b"SCIP2.0",
            b"TM2",
        ] {
            assert_eq!(Request::parse(line).expect("valid").echo(), line);
        }
    }

    fn status_of(line: &[u8]) -> [u8; 2] {
        match Request::parse(line).map_err(|e| e.status()) {
            Err(Status::Code(code)) => code,
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn refusals_carry_the_spec_status() {
        assert_eq!(&status_of(b"MDx044072501000"), b"01");
        assert_eq!(&status_of(b"MD00440x2501000"), b"02");
        assert_eq!(&status_of(b"MD004407250x000"), b"03");
        assert_eq!(&status_of(b"MD0044072501x00"), b"06");
        assert_eq!(&status_of(b"MD00440725010x0"), b"07");
        assert_eq!(&status_of(b"GD004407250"), b"0C");
        assert_eq!(&status_of(b"BM0"), b"0C");
        assert_eq!(&status_of(b"XX"), b"0E");
        assert_eq!(&status_of(b""), b"0E");
        assert_eq!(&status_of(b"VV;0123456789abcdefg"), b"0G");
        assert_eq!(&status_of(b"VV;a-b"), b"0H");
        assert_eq!(&status_of(b"TM3"), b"01");
        assert_eq!(&status_of(b"SS11520x"), b"01");
        assert_eq!(&status_of(b"CRx0"), b"01");
        assert_eq!(&status_of(b"HS2"), b"01");
    }

    #[test]
    fn step_refusals_need_the_sensor_geometry() {
        let request = Request::parse(b"GD0100009001").expect("syntax is fine");
        let error = request.command.check_steps(768).expect_err("end < start");
        assert_eq!(error.status(), Status::Code(*b"05"));
        let request = Request::parse(b"GD0000099901").expect("syntax is fine");
        let error = request
            .command
            .check_steps(768)
            .expect_err("beyond the last step");
        assert_eq!(error.status(), Status::Code(*b"04"));
    }

    #[test]
    fn splitter_accepts_cr_lf_crlf() {
        let mut splitter = RequestSplitter::new();
        splitter.push(b"VV\nPP\rII\r\nBM");
        splitter.push(b"\n\n");
        let lines: Vec<_> = std::iter::from_fn(|| splitter.next_line()).collect();
        assert_eq!(
            lines,
            vec![
                Ok(b"VV".to_vec()),
                Ok(b"PP".to_vec()),
                Ok(b"II".to_vec()),
                Ok(b"BM".to_vec())
            ]
        );
    }

    #[test]
    fn splitter_drops_overlong_lines() {
        let mut splitter = RequestSplitter::new();
        splitter.push(&[b'A'; 100]);
        splitter.push(b"\nQT\n");
        assert_eq!(splitter.next_line(), Some(Err(100)));
        assert_eq!(splitter.next_line(), Some(Ok(b"QT".to_vec())));
        assert_eq!(splitter.next_line(), None);
    }
}
