//! Transports a URG is reached over.

use std::fmt;
use std::io::{Read, Write};
use std::net::TcpStream;
use std::path::PathBuf;
use std::time::Duration;

use super::UrgError;

/// A byte stream to a sensor. Reads return within the read timeout set when it was opened
/// (`TimedOut`/`WouldBlock` then means "no bytes yet").
pub trait Port: Read + Write + Send {}
impl<T: Read + Write + Send> Port for T {}

/// Where a sensor is.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Endpoint {
    /// A serial device (`/dev/ttyACM0`, a udev link). USB models ignore the bit rate.
    Serial { path: PathBuf, baud: u32 },
    /// An Ethernet model, `host:port` (port 10940 by default).
    Tcp { address: String },
}

impl Endpoint {
    /// Opens the transport with a short read timeout, so the driver can poll.
    pub fn open(&self, read_timeout: Duration) -> Result<Box<dyn Port>, UrgError> {
        let open_error = |source| UrgError::Open {
            endpoint: self.to_string(),
            source,
        };
        match self {
            Endpoint::Serial { path, baud } => {
                let port = serialport::new(path.to_string_lossy(), *baud)
                    .timeout(read_timeout)
                    .open()
                    .map_err(|e| open_error(std::io::Error::other(e)))?;
                Ok(Box::new(port))
            }
            Endpoint::Tcp { address } => {
                let stream = TcpStream::connect(address).map_err(open_error)?;
                stream
                    .set_read_timeout(Some(read_timeout))
                    .map_err(open_error)?;
                stream.set_nodelay(true).map_err(open_error)?;
                Ok(Box::new(stream))
            }
        }
    }
}

impl fmt::Display for Endpoint {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Endpoint::Serial { path, .. } => write!(f, "{}", path.display()),
            Endpoint::Tcp { address } => write!(f, "tcp://{address}"),
        }
    }
}
