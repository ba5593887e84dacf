//! One complete reply, from its echo line through the blank line, as typed values.
//!
//! ```text
//!   line 1   GD0044072501 LF     echo: the request as the sensor received it
//!   line 2   00P LF              status + sum
//!   line 3…  JUGnD LF            data lines, each + sum:  VV/PP/II  KEY:value;sum
//!            068068067…0 LF                               TM1       4-character time
//!            …                                            scans     timestamp, 64-char blocks
//!            LF                  blank line: the reply ends at the first LF LF
//! ```
//!
//! [`Reply::parse`] reads exactly one reply (what the recorder stores in `/urg/scip`, so
//! replay goes through here); [`super::Decoder`] finds replies in a byte stream. Line numbers
//! in errors count from 1 at the echo line.

use thiserror::Error;

use super::checksum::{self, LineFault};
use super::command::{CommandCode, StepRange};
use super::encoding::EncodingError;
use super::request::{Request, RequestError};
use super::scan::{self, Scan};
use super::status::{Status, StatusError, StatusLineFault, Success};

/// Longest line (without LF) a reply may have. Real lines are at most 65 bytes for data and
/// about 60 for VV/PP/II; anything far longer is a torn or garbled stream.
pub const MAX_LINE_LEN: usize = 256;

/// A `KEY:value` line of a VV, PP or II reply.
#[derive(Clone, Debug, PartialEq, Eq, Hash, serde::Serialize)]
pub struct InfoLine {
    pub key: String,
    /// Everything after the first `:`, including any `<-…` comment.
    pub value: String,
}

impl InfoLine {
    pub fn new(key: impl Into<String>, value: impl Into<String>) -> Self {
        InfoLine {
            key: key.into(),
            value: value.into(),
        }
    }

    /// The value without a trailing `<-…` comment (`SBPS:19200[bps]<-Default setting by user`).
    pub fn value_without_comment(&self) -> &str {
        self.value
            .split_once("<-")
            .map_or(self.value.as_str(), |(value, _)| value)
    }
}

/// What a reply carries after its status.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Body {
    /// No data lines (most commands, errors, the first reply of MD/MS/ME).
    Empty,
    /// VV, PP, II.
    Info(Vec<InfoLine>),
    /// TM1: the sensor's ms counter (24 bits).
    Time(u32),
    /// MD/MS/ME/GD/GS/GE.
    Scan(Scan),
}

/// The echo line of a reply.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Echo {
    /// The line as received, without LF.
    pub line: Vec<u8>,
    pub code: CommandCode,
    /// The echoed request (for MD/MS/ME scans with the remaining count); `None` when the
    /// sensor refused a request it could not parse and echoed it verbatim (`0C`, `01`, …).
    pub request: Option<Request>,
}

/// Why an echo line does not fit its reply.
pub(crate) enum EchoFault {
    /// It does not start with a SCIP 2.0 command.
    UnknownCommand,
    /// It does not parse, yet the status says the request was carried out.
    BadRequest(RequestError),
}

impl Echo {
    /// Reads an echo line: a request that does not parse is only accepted in a refusal
    /// (a status other than `00`/`99`), which the sensor echoes verbatim.
    pub(crate) fn read(line: &[u8], status: Status) -> Result<Echo, EchoFault> {
        let command_part = line.split(|&b| b == b';').next().unwrap_or_default();
        let (code, _) = CommandCode::split(command_part).ok_or(EchoFault::UnknownCommand)?;
        let request = match Request::parse(line) {
            Ok(request) => Some(request),
            Err(error) if status.is_ok_or_data() => return Err(EchoFault::BadRequest(error)),
            Err(_) => None,
        };
        Ok(Echo {
            line: line.to_vec(),
            code,
            request,
        })
    }

    /// Steps a scan in reply to this echo carries (0 for commands without a step range).
    pub(crate) fn scan_steps(&self) -> Result<usize, RequestError> {
        let steps = |request: &Request| {
            request
                .command
                .step_range()
                .map_or(0, StepRange::value_count)
        };
        match &self.request {
            Some(request) => Ok(steps(request)),
            None => Request::parse(&self.line).map(|request| steps(&request)),
        }
    }

    /// The bytes after the first `;`, even when they are not a valid tag.
    pub fn tag_bytes(&self) -> Option<&[u8]> {
        let at = self.line.iter().position(|&b| b == b';')?;
        self.line.get(at + 1..)
    }
}

/// A decoded reply and the exact bytes it came from.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Reply {
    pub echo: Echo,
    pub status: Status,
    pub body: Body,
    /// Echo line through the blank line, as received.
    pub raw: Vec<u8>,
}

/// Why bytes are not one valid reply.
#[derive(Clone, Debug, Error, PartialEq, Eq)]
pub enum ReplyError {
    #[error("not one reply: a reply ends at its first blank line (LF LF)")]
    NotOneReply,
    #[error("line {line} is {len} bytes long, more than {MAX_LINE_LEN}")]
    LineTooLong { line: usize, len: usize },
    #[error("echo {echo:?} does not start with a SCIP 2.0 command")]
    UnknownCommand { echo: String },
    #[error("echo {echo:?} of a reply with data or success status does not parse: {error}")]
    BadEcho { echo: String, error: RequestError },
    #[error("no status line")]
    MissingStatus,
    #[error("status line is {len} bytes long; expected 3 (or 1 from a SCIP 1.1 sensor)")]
    StatusLength { len: usize },
    #[error(
        "checksum mismatch on line {line}: computed {:?}, received {:?}",
        char::from(*expected),
        char::from(*actual)
    )]
    Checksum {
        line: usize,
        expected: u8,
        actual: u8,
    },
    #[error("line {line}: {reason}")]
    Malformed { line: usize, reason: &'static str },
    #[error("line {line}: {source}")]
    Encoding { line: usize, source: EncodingError },
    #[error("scan has {actual} steps, the echoed command asks for {expected}")]
    ScanLength { expected: usize, actual: usize },
    #[error("{code} replies carry no data lines, found one at line {line}")]
    UnexpectedData { code: CommandCode, line: usize },
}

/// Maps a line-level fault to the reply error for line `line`.
pub(crate) fn line_error(line: usize, fault: LineFault) -> ReplyError {
    match fault {
        LineFault::Mismatch { expected, actual } => ReplyError::Checksum {
            line,
            expected,
            actual,
        },
        LineFault::TooShort => ReplyError::Malformed {
            line,
            reason: "line too short to carry its checksum",
        },
        LineFault::NoSeparator => ReplyError::Malformed {
            line,
            reason: "no ';' before the checksum",
        },
    }
}

/// Line number of the first data line.
const FIRST_DATA_LINE: usize = 3;

impl Reply {
    /// Decodes one complete reply: `raw` must end with its blank line and hold nothing after.
    pub fn parse(raw: &[u8]) -> Result<Reply, ReplyError> {
        if checksum::find(raw, b"\n\n") != Some(raw.len().saturating_sub(2)) {
            return Err(ReplyError::NotOneReply);
        }
        let content = raw.strip_suffix(b"\n\n").unwrap_or_default();
        let lines: Vec<&[u8]> = content.split(|&b| b == b'\n').collect();
        if let Some((i, line)) = lines
            .iter()
            .enumerate()
            .find(|(_, l)| l.len() > MAX_LINE_LEN)
        {
            return Err(ReplyError::LineTooLong {
                line: i + 1,
                len: line.len(),
            });
        }
        let (&echo_line, rest) = lines.split_first().ok_or(ReplyError::MissingStatus)?;
        let (&status_line, data) = rest.split_first().ok_or(ReplyError::MissingStatus)?;
        let status = Status::read(status_line).map_err(|fault| match fault {
            StatusLineFault::Length(len) => ReplyError::StatusLength { len },
            StatusLineFault::Checksum(fault) => line_error(2, fault),
        })?;
        let echo_text = || String::from_utf8_lossy(echo_line).into_owned();
        let bad_echo = |error| ReplyError::BadEcho {
            echo: echo_text(),
            error,
        };
        let echo = Echo::read(echo_line, status).map_err(|fault| match fault {
            EchoFault::UnknownCommand => ReplyError::UnknownCommand { echo: echo_text() },
            EchoFault::BadRequest(error) => bad_echo(error),
        })?;
        let code = echo.code;
        let body = match (code, data) {
            (_, []) => Body::Empty,
            (CommandCode::Vv | CommandCode::Pp | CommandCode::Ii, _) => Body::Info(
                data.iter()
                    .enumerate()
                    .map(|(i, line)| read_info_line(line, FIRST_DATA_LINE + i))
                    .collect::<Result<_, _>>()?,
            ),
            (CommandCode::Tm, [line]) => Body::Time(scan::read_time(line, FIRST_DATA_LINE)?),
            (CommandCode::Tm, _) => {
                return Err(ReplyError::UnexpectedData {
                    code,
                    line: FIRST_DATA_LINE + 1,
                });
            }
            (code, data) => match code.scan_format() {
                Some(format) => {
                    let expected = echo.scan_steps().map_err(bad_echo)?;
                    Body::Scan(scan::read(data, FIRST_DATA_LINE, format, expected)?)
                }
                None => {
                    return Err(ReplyError::UnexpectedData {
                        code,
                        line: FIRST_DATA_LINE,
                    });
                }
            },
        };
        Ok(Reply {
            echo,
            status,
            body,
            raw: raw.to_vec(),
        })
    }

    /// The status interpreted for the echoed command.
    pub fn outcome(&self) -> Result<Success, StatusError> {
        self.status.outcome(self.echo.code)
    }

    /// MD/MS/ME: the scans still to come after this one, as echoed (the requested count in the
    /// first reply; stays 0 for an unlimited stream).
    pub fn remaining_scans(&self) -> Option<u32> {
        self.echo.request.as_ref()?.command.scans().map(|n| n.get())
    }

    /// The scan, if this reply carries one.
    pub fn scan(&self) -> Option<&Scan> {
        match &self.body {
            Body::Scan(scan) => Some(scan),
            _ => None,
        }
    }

    /// The VV/PP/II lines, if this reply carries them.
    pub fn info(&self) -> Option<&[InfoLine]> {
        match &self.body {
            Body::Info(lines) => Some(lines),
            _ => None,
        }
    }

    /// The TM1 time, if this reply carries one.
    pub fn time_ms(&self) -> Option<u32> {
        match self.body {
            Body::Time(ms) => Some(ms),
            _ => None,
        }
    }
}

fn read_info_line(line: &[u8], number: usize) -> Result<InfoLine, ReplyError> {
    let data = checksum::check_info_line(line).map_err(|fault| line_error(number, fault))?;
    let text = std::str::from_utf8(data).map_err(|_| ReplyError::Malformed {
        line: number,
        reason: "info line is not text",
    })?;
    let (key, value) = text.split_once(':').ok_or(ReplyError::Malformed {
        line: number,
        reason: "info line has no ':' after its key",
    })?;
    Ok(InfoLine::new(key, value))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scip::command::Command;

    #[test]
    fn parses_an_info_reply() {
        let raw = b"PP\n00P\nDMIN:20;4\nAMAX:725;o\n\n";
        let reply = Reply::parse(raw).expect("valid");
        assert_eq!(reply.echo.code, CommandCode::Pp);
        assert_eq!(reply.outcome(), Ok(Success::Ok));
        assert_eq!(
            reply.info(),
            Some(&[InfoLine::new("DMIN", "20"), InfoLine::new("AMAX", "725")][..])
        );
        assert_eq!(reply.raw, raw);
    }

    #[test]
    fn parses_time_and_status_only_replies() {
        let reply = Reply::parse(b"TM1;t1\n00P\n<SfkP\n\n").expect("valid");
        assert_eq!(reply.time_ms(), Some(3_292_603));
        assert_eq!(reply.echo.tag_bytes(), Some(&b"t1"[..]));
        let reply = Reply::parse(b"BM\n02R\n\n").expect("valid");
        assert_eq!(reply.body, Body::Empty);
        assert!(reply.outcome().is_err_and(|e| e.is_no_op()));
    }

    #[test]
    fn keeps_refused_requests_verbatim() {
        let reply = Reply::parse(b"MD00x0072501000\n01Q\n\n").expect("valid");
        assert_eq!(reply.echo.request, None);
        assert_eq!(reply.echo.line, b"MD00x0072501000");
        let error = Reply::parse(b"MD00x0072501000\n00P\n\n").expect_err("bad echo");
        assert!(matches!(error, ReplyError::BadEcho { .. }));
    }

    #[test]
    fn remaining_scans_from_the_echo() {
        let reply = Reply::parse(b"MD0044072501003\n00P\n\n").expect("valid");
        assert_eq!(reply.remaining_scans(), Some(3));
        assert!(matches!(
            reply.echo.request.map(|r| r.command),
            Some(Command::Md(_))
        ));
    }

    #[test]
    fn typed_errors_with_line_numbers() {
        assert_eq!(
            Reply::parse(b"PP\n00P\nDMIN:20;5\n\n"),
            Err(ReplyError::Checksum {
                line: 3,
                expected: b'4',
                actual: b'5'
            })
        );
        assert_eq!(
            Reply::parse(b"XX\n00P\n\n"),
            Err(ReplyError::UnknownCommand { echo: "XX".into() })
        );
        assert_eq!(Reply::parse(b"VV\n00P\n"), Err(ReplyError::NotOneReply));
        assert_eq!(Reply::parse(b"VV\n\n\n"), Err(ReplyError::NotOneReply));
        assert_eq!(Reply::parse(b"VV\n\n"), Err(ReplyError::MissingStatus));
        assert_eq!(
            Reply::parse(b"VV\n00\n\n"),
            Err(ReplyError::StatusLength { len: 2 })
        );
        assert_eq!(
            Reply::parse(b"BM\n00P\nx\n\n"),
            Err(ReplyError::UnexpectedData {
                code: CommandCode::Bm,
                line: 3
            })
        );
        let mut long = b"VV\n00P\n".to_vec();
        long.extend_from_slice(&[b'A'; MAX_LINE_LEN + 1]);
        long.extend_from_slice(b"\n\n");
        assert_eq!(
            Reply::parse(&long),
            Err(ReplyError::LineTooLong {
                line: 3,
                len: MAX_LINE_LEN + 1
            })
        );
    }

    #[test]
    fn comments_are_kept_but_separable() {
        let line = InfoLine::new("SBPS", "19200[bps]<-Default setting by user");
        assert_eq!(line.value_without_comment(), "19200[bps]");
        assert_eq!(InfoLine::new("LASR", "ON").value_without_comment(), "ON");
    }
}
