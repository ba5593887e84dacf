//! Pololu Maestro serial protocols, as a pure codec: bytes in, typed values out, no I/O, no
//! threads, no clocks, so the recorder's driver, the virtual rig's emulator, replay and tests
//! share one implementation.
//!
//! * Requests: [`Request`] is every servo command scanrig uses; [`Encoder`] frames one for the
//!   compact or Pololu protocol, with or without CRC-7.
//! * Replies: [`Request::reply_kind`] tells a driver how many bytes to read back,
//!   [`ReplyKind::decode`] turns them into a [`Reply`], and the emulator writes them with
//!   [`Reply::encode`]. [`ErrorFlags`] is the error register.
//! * Device side: [`RequestParser`] reads a byte stream the way a Maestro does (compact,
//!   Pololu for its own device number, Mini SSC), reporting malformed input as
//!   [`ProtocolError`]s that map onto the error bits the Maestro would set.
//! * Motion: [`ChannelLimiter`] models the speed and acceleration limits applied every
//!   [`UPDATE_PERIOD`]; [`move_updates`] says how long a move takes.
//!
//! Facts follow the Pololu Maestro Servo Controller User's Guide, section 5 "Serial
//! Interface", and Pololu's forum answers where the guide is silent (cited where used).

mod command;
mod crc;
mod encoder;
mod error_flags;
mod limiter;
mod mini_ssc;
mod parser;
mod protocol;
mod reply;

pub use command::{CHANNEL_COUNT, InvalidRequest, MAX_14_BIT, Request};
pub use encoder::{Encoder, Framing};
pub use error_flags::ErrorFlags;
pub use limiter::{ChannelLimiter, UPDATE_PERIOD, move_updates};
pub use mini_ssc::MiniSscSettings;
pub use parser::{Parsed, ParserConfig, ProtocolError, ProtocolErrorKind, RequestParser};
pub use protocol::{DeviceNumber, InvalidDeviceNumber, Protocol};
pub use reply::{Reply, ReplyError, ReplyKind};
