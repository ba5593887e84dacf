//! SCIP 2.0, the protocol of Hokuyo URG laser range finders, as a pure codec: bytes in, typed
//! values out, and back. No I/O, threads or clocks, so the driver, the device emulator, replay
//! of recorded frames, tests and fuzzing all run the same code.
//!
//! ```text
//!   host → sensor   Request / Command ──encode──► "MD0044072501000;t\n"
//!                   (emulator side)   ◄──Request::parse── (CR, LF or CRLF)
//!   sensor → host   encode_reply ──► "MD…\n99b\nJUGnD\n<blocks>\n\n" ──Decoder──► Event::Reply(Reply)
//!                                                                            └──► Event::Error(DecodeError)
//! ```
//!
//! * [`Command`] / [`Request`]: every SCIP 2.0 command with typed parameters and an optional
//!   [`Tag`]; [`Command::encode`] writes it, [`Request::parse`] reads it back with the refusal
//!   the sensor would answer ([`RequestError::status`]); [`RequestSplitter`] cuts the host's
//!   byte stream into request lines for the emulator.
//! * [`Decoder`]: incremental reply framing that resynchronises after garbage and torn or
//!   interleaved replies, with bounded memory. [`Reply::parse`] decodes one stored reply.
//! * [`Reply`]: echo, [`Status`] (interpreted per command by [`Status::outcome`]), [`Body`]
//!   (info lines, TM1 time, [`Scan`]) and the exact raw bytes.
//! * [`SensorInfo`]: VV/PP/II as [`VersionInfo`], [`Parameters`], [`StatusInfo`].
//! * [`encode_reply`]: the emulator's side, through the same checksum and encoding code.
//!
//! Specification: Hokuyo "Communication Protocol Specification for SCIP2.0" (C-42-03320B).

mod checksum;
mod command;
mod decoder;
mod digits;
mod encoding;
mod reply;
mod request;
mod response;
mod scan;
mod sensor_info;
mod status;
mod tag;

#[cfg(test)]
mod fixture_tests;
#[cfg(test)]
mod proptests;

pub use checksum::sum as checksum_char;
pub use command::{
    BitRate, ClusterCount, Command, CommandCode, Continuous, MotorSpeed, ScanCount, ScanInterval,
    Sensitivity, Step, StepRange, TimeMode,
};
pub use decoder::{DEFAULT_MAX_REPLY_LEN, DecodeError, DecodeErrorKind, Decoder, Event};
pub use digits::Digits;
pub use encoding::{EncodingError, Width, decode_value, decode_values, encode_value};
pub use reply::{EncodeError, encode_reply};
pub use request::{MAX_REQUEST_LEN, Request, RequestError, RequestSplitter};
pub use response::{Body, Echo, InfoLine, MAX_LINE_LEN, Reply, ReplyError};
pub use scan::{BLOCK_LEN, Range, Scan, ScanFormat};
pub use sensor_info::{InfoError, Parameters, SensorInfo, StatusInfo, VersionInfo};
pub use status::{
    BitRateError, GenericError, LaserError, MotorSpeedError, ScanError, SensitivityError, Status,
    StatusError, Success, TimeError,
};
pub use tag::{MAX_TAG_LEN, Tag, TagError};
