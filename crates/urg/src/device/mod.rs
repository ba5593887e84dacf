//! Driving a URG over any byte stream: a serial port (USB CDC-ACM or RS-232) or TCP (Ethernet
//! models, port 10940).
//!
//! * [`Endpoint`] opens the transport (`port`).
//! * [`ReplyReader`] frames the byte stream into replies with their receive times on the host
//!   base, the exact bytes the recorder stores on `/urg/scip` (`framing`).
//! * [`UrgDriver`] runs the start-up real drivers need, TM1 clock bursts and MD streaming,
//!   counting and surviving checksum errors, garbage, timeouts and torn replies (`driver`).
//! * [`PeriodEstimator`] measures the scan period from the device's own timestamps: the
//!   UBG-04LX-F01 reports 2400 rpm (25 ms) but is sold as 28 ms/scan, so it is never assumed.

mod driver;
mod framing;
mod period;
mod port;

pub use driver::{DriverStats, SyncSample, UrgDriver, is_scan, stream_every_step};
pub use framing::{RawFrame, ReplyReader, TimedReply};
pub use period::PeriodEstimator;
pub use port::{Endpoint, Port};

use super::scip;

/// Why talking to the sensor failed.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum UrgError {
    /// The device went away (unplugged, connection closed, I/O error); reopen it.
    #[error("{endpoint}: device disconnected: {reason}")]
    Disconnected { endpoint: String, reason: String },
    /// Opening the transport failed.
    #[error("{endpoint}: cannot open: {source}")]
    Open {
        endpoint: String,
        source: std::io::Error,
    },
    /// No matching reply came in time.
    #[error("{endpoint}: no reply to {command} within {timeout_ms} ms")]
    Timeout {
        endpoint: String,
        command: String,
        timeout_ms: u128,
    },
    /// The sensor refused a command.
    #[error("{endpoint}: {command} refused: {error}")]
    Refused {
        endpoint: String,
        command: String,
        error: scip::StatusError,
    },
    /// VV/PP/II did not describe a sensor.
    #[error("{endpoint}: sensor description: {source}")]
    Info {
        endpoint: String,
        source: scip::InfoError,
    },
    /// A reply that should carry a value did not.
    #[error("{endpoint}: {command} reply carries no {what}")]
    MissingValue {
        endpoint: String,
        command: String,
        what: &'static str,
    },
}
