//! Building replies byte for byte, for the device emulator.
//!
//! [`encode_reply`] writes the same layout [`Reply::parse`](super::Reply::parse) reads
//! (echo, status + sum, data lines + sums, 64-character scan blocks, blank line), through the
//! same checksum, character-encoding and scan-block code, and refuses anything the decoder
//! would refuse, so whatever it builds decodes back to the values it was given.
//!
//! ```text
//!   encode_reply(b"MD0044072501001", Status::SCAN_DATA, &Body::Scan(scan))
//!     → "MD0044072501001\n99b\n<ts>\n<64 chars><sum>\n…<rest><sum>\n\n"
//! ```

use thiserror::Error;

use super::checksum;
use super::command::CommandCode;
use super::encoding::EncodingError;
use super::request::RequestError;
use super::response::{Body, Echo, EchoFault, MAX_LINE_LEN};
use super::scan;
use super::status::Status;

/// Why a reply cannot be built.
#[derive(Clone, Debug, Error, PartialEq, Eq)]
pub enum EncodeError {
    #[error("echo line contains CR or LF")]
    EchoLineBreak,
    #[error("a line of {len} bytes is longer than {MAX_LINE_LEN}")]
    LineTooLong { len: usize },
    #[error("echo {echo:?} does not start with a SCIP 2.0 command")]
    UnknownCommand { echo: String },
    #[error("echo does not parse ({0}); only a refusal may echo an invalid request")]
    BadEcho(RequestError),
    #[error("a {body} body does not belong in a {code} reply")]
    BodyMismatch {
        code: CommandCode,
        body: &'static str,
    },
    #[error("info line {key:?}: {reason}")]
    InfoLine { key: String, reason: &'static str },
    #[error(transparent)]
    Value(#[from] EncodingError),
    #[error("scan has {actual} steps, the echoed command asks for {expected}")]
    ScanLength { expected: usize, actual: usize },
    #[error(
        "scan intensities must be given exactly for ME/GE, one per range (ME/GE here: {expected})"
    )]
    Intensities { expected: bool },
}

/// Builds one complete reply to the request echoed as `echo` (the request line without its
/// terminator; for MD/MS/ME scans, with the remaining count: [`Request::echo`](super::Request::echo)).
pub fn encode_reply(echo: &[u8], status: Status, body: &Body) -> Result<Vec<u8>, EncodeError> {
    if echo.iter().any(|&b| b == b'\n' || b == b'\r') {
        return Err(EncodeError::EchoLineBreak);
    }
    check_len(echo.len())?;
    let echo = Echo::read(echo, status).map_err(|fault| match fault {
        EchoFault::UnknownCommand => EncodeError::UnknownCommand {
            echo: String::from_utf8_lossy(echo).into_owned(),
        },
        EchoFault::BadRequest(error) => EncodeError::BadEcho(error),
    })?;
    let code = echo.code;

    let mut out = Vec::with_capacity(echo.line.len() + 8);
    out.extend_from_slice(&echo.line);
    out.push(b'\n');
    status.write(&mut out);
    let mismatch = |body| EncodeError::BodyMismatch { code, body };
    match body {
        Body::Empty => {}
        Body::Info(lines) => {
            if !matches!(code, CommandCode::Vv | CommandCode::Pp | CommandCode::Ii) {
                return Err(mismatch("info"));
            }
            if lines.is_empty() {
                // It would decode as `Body::Empty`.
                return Err(mismatch("empty info"));
            }
            for line in lines {
                if line.key.contains([':', '\n', '\r']) || line.value.contains(['\n', '\r']) {
                    return Err(EncodeError::InfoLine {
                        key: line.key.clone(),
                        reason: "key must not contain ':' or line breaks, value no line breaks",
                    });
                }
                let data = format!("{}:{}", line.key, line.value);
                check_len(data.len() + 2)?;
                checksum::push_info_line(&mut out, data.as_bytes());
            }
        }
        Body::Time(ms) => {
            if code != CommandCode::Tm {
                return Err(mismatch("time"));
            }
            scan::write_time(*ms, &mut out)?;
        }
        Body::Scan(data) => {
            let format = code.scan_format().ok_or_else(|| mismatch("scan"))?;
            let expected = echo.scan_steps().map_err(EncodeError::BadEcho)?;
            if data.ranges.len() != expected {
                return Err(EncodeError::ScanLength {
                    expected,
                    actual: data.ranges.len(),
                });
            }
            scan::write(data, format, &mut out)?;
        }
    }
    out.push(b'\n');
    Ok(out)
}

fn check_len(len: usize) -> Result<(), EncodeError> {
    if len > MAX_LINE_LEN {
        Err(EncodeError::LineTooLong { len })
    } else {
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scip::response::{InfoLine, Reply};
    use crate::scip::scan::Scan;

    #[test]
    fn builds_the_fixture_replies() {
        assert_eq!(
            encode_reply(b"BM", Status::Code(*b"02"), &Body::Empty),
            Ok(b"BM\n02R\n\n".to_vec())
        );
        let info = Body::Info(vec![
            InfoLine::new("DMIN", "20"),
            InfoLine::new("DMAX", "5600"),
        ]);
        assert_eq!(
            encode_reply(b"PP", Status::OK, &info),
            Ok(b"PP\n00P\nDMIN:20;4\nDMAX:5600;_\n\n".to_vec())
        );
        assert_eq!(
            encode_reply(b"TM1", Status::OK, &Body::Time(3_292_603)),
            Ok(b"TM1\n00P\n<SfkP\n\n".to_vec())
        );
        assert_eq!(
            encode_reply(b"SCIP2.0", Status::Scip11(b'0'), &Body::Empty),
            Ok(b"SCIP2.0\n0\n\n".to_vec())
        );
    }

    #[test]
    fn refusals_echo_the_request_verbatim() {
        let bytes = encode_reply(b"MD00x0", Status::Code(*b"0C"), &Body::Empty).expect("ok");
        assert_eq!(bytes, b"MD00x0\n0Cc\n\n");
        assert_eq!(
            encode_reply(b"MD00x0", Status::OK, &Body::Empty),
            Err(EncodeError::BadEcho(RequestError::ParameterLength {
                code: CommandCode::Md,
                expected: 13,
                actual: 4
            }))
        );
    }

    #[test]
    fn refuses_what_the_decoder_refuses() {
        assert_eq!(
            encode_reply(b"BM", Status::OK, &Body::Time(1)),
            Err(EncodeError::BodyMismatch {
                code: CommandCode::Bm,
                body: "time"
            })
        );
        assert_eq!(
            encode_reply(b"VV\n", Status::OK, &Body::Empty),
            Err(EncodeError::EchoLineBreak)
        );
        assert!(matches!(
            encode_reply(b"XX", Status::OK, &Body::Empty),
            Err(EncodeError::UnknownCommand { .. })
        ));
        let bad_key = Body::Info(vec![InfoLine::new("A:B", "c")]);
        assert!(matches!(
            encode_reply(b"VV", Status::OK, &bad_key),
            Err(EncodeError::InfoLine { .. })
        ));
        let scan = Body::Scan(Scan {
            timestamp_ms: 0,
            ranges: vec![1, 2],
            intensities: None,
        });
        assert_eq!(
            encode_reply(b"GD0000000201", Status::OK, &scan),
            Err(EncodeError::ScanLength {
                expected: 3,
                actual: 2
            })
        );
        let too_far = Body::Scan(Scan {
            timestamp_ms: 0,
            ranges: vec![4096],
            intensities: None,
        });
        assert!(matches!(
            encode_reply(b"GS0000000001", Status::OK, &too_far),
            Err(EncodeError::Value(EncodingError::TooLarge { .. }))
        ));
    }

    #[test]
    fn decodes_back() {
        let scan = Scan {
            timestamp_ms: 16_000_000,
            ranges: (0..100).collect(),
            intensities: Some((1000..1100).collect()),
        };
        let body = Body::Scan(scan);
        let bytes = encode_reply(b"GE0000009901;x", Status::OK, &body).expect("encodes");
        let reply = Reply::parse(&bytes).expect("decodes");
        assert_eq!(reply.body, body);
        assert_eq!(reply.raw, bytes);
    }
}
