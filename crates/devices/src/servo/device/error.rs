//! What can go wrong talking to a Maestro, and which failures mean "the device is gone".

use std::io;
use std::time::Duration;

use nix::errno::Errno;

use crate::servo::maestro::{InvalidRequest, Reply, ReplyError};

/// A failed exchange with the Maestro.
///
/// [`DeviceError::Disconnected`] is the one to retry: the port vanished (USB unplugged, path
/// gone, hang-up, EIO), and reopening it later with backoff may succeed. Every other error
/// leaves the port usable.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum DeviceError {
    /// The device is gone: its path does not exist, or the open port hung up or failed with
    /// EIO/ENXIO/ENODEV.
    #[error("the Maestro is disconnected: {source}")]
    Disconnected {
        /// What the operating system said.
        #[source]
        source: io::Error,
    },
    /// The port exists but cannot be opened (permissions, locked by another program, not a
    /// serial port).
    #[error("cannot open the Maestro port {path}: {source}")]
    Open {
        /// The port's path.
        path: String,
        /// Why.
        #[source]
        source: serialport::Error,
    },
    /// No byte of the reply came in time (wrong baud rate, CRC or device number setting, or a
    /// request the Maestro rejected).
    #[error("no reply to {command} within {timeout:?}")]
    Timeout {
        /// The request sent.
        command: &'static str,
        /// How long the driver waited.
        timeout: Duration,
    },
    /// Part of the reply came, then nothing.
    #[error(
        "{command}: only {} of {expected_bytes} reply bytes ({received:02x?}) within {timeout:?}",
        received.len()
    )]
    ShortReply {
        /// The request sent.
        command: &'static str,
        /// Bytes the reply should have.
        expected_bytes: usize,
        /// Bytes that did come.
        received: Vec<u8>,
        /// How long the driver waited.
        timeout: Duration,
    },
    /// The reply bytes make no sense for the request.
    #[error("{command}: {source}")]
    BadReply {
        /// The request sent.
        command: &'static str,
        /// What is wrong with the bytes.
        #[source]
        source: ReplyError,
    },
    /// A reply of another kind than the request calls for; the codec decodes each kind into
    /// its own variant, so this cannot happen, but no path of the driver panics.
    #[error("{command}: unexpected reply {reply:?}")]
    UnexpectedReply {
        /// The request sent.
        command: &'static str,
        /// What was decoded.
        reply: Reply,
    },
    /// The request cannot be sent (channel or value out of range); nothing was written.
    #[error(transparent)]
    InvalidRequest(#[from] InvalidRequest),
    /// Any other I/O failure; the port may still work.
    #[error("{command}: serial I/O failed: {source}")]
    Io {
        /// The request being sent or answered.
        command: &'static str,
        /// What the operating system said.
        #[source]
        source: io::Error,
    },
}

impl DeviceError {
    /// True if the device is gone and the port should be reopened.
    pub fn is_disconnected(&self) -> bool {
        matches!(self, Self::Disconnected { .. })
    }

    /// Classifies an I/O error of the port during `command`.
    pub(super) fn from_io(command: &'static str, source: io::Error) -> Self {
        if means_device_gone(&source) {
            Self::Disconnected { source }
        } else {
            Self::Io { command, source }
        }
    }
}

/// Error numbers a serial device gives once it has been unplugged.
const GONE: [Errno; 3] = [Errno::EIO, Errno::ENXIO, Errno::ENODEV];

/// True for the errors of a port whose device has gone away.
fn means_device_gone(error: &io::Error) -> bool {
    use io::ErrorKind as K;
    if matches!(
        error.kind(),
        K::BrokenPipe
            | K::NotFound
            | K::NotConnected
            | K::ConnectionReset
            | K::ConnectionAborted
            | K::UnexpectedEof
    ) {
        return true;
    }
    match error.raw_os_error() {
        Some(code) => GONE.iter().any(|&errno| errno as i32 == code),
        // serialport reports errno values it has no kind for as `Other` carrying only the
        // errno's description, so that is what identifies them.
        None => {
            error.kind() == K::Other && {
                let message = error.to_string();
                GONE.iter().any(|errno| message == errno.desc())
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unplug_errors_are_disconnections() {
        let gone = [
            io::Error::from(io::ErrorKind::BrokenPipe),
            io::Error::from(io::ErrorKind::UnexpectedEof),
            io::Error::from_raw_os_error(Errno::EIO as i32),
            io::Error::from_raw_os_error(Errno::ENXIO as i32),
            io::Error::other(Errno::EIO.desc()),
        ];
        for error in gone {
            let shown = error.to_string();
            assert!(
                DeviceError::from_io("Get Errors", error).is_disconnected(),
                "{shown}"
            );
        }
        let not_gone = [
            io::Error::from(io::ErrorKind::PermissionDenied),
            io::Error::from_raw_os_error(Errno::EINVAL as i32),
            io::Error::other("something else"),
        ];
        for error in not_gone {
            let shown = error.to_string();
            assert!(
                !DeviceError::from_io("Get Errors", error).is_disconnected(),
                "{shown}"
            );
        }
    }
}
