//! Opening a real (or pseudo-) serial port for the driver.

use std::io;
use std::path::Path;
use std::time::Duration;

use serialport::{ClearBuffer, SerialPort};

use super::error::DeviceError;

/// How long one read of the port waits: short, so the driver's own reply timeout decides
/// when to give up.
const READ_POLL: Duration = Duration::from_millis(5);

/// Opens the Maestro's serial port (`/dev/ttyACM0`, a udev link, an emulator's pty) at `baud`
/// bits per second, 8N1, and discards stale input. In USB modes the baud rate is ignored; in
/// UART mode it must match the Maestro's.
///
/// A path that does not exist is [`DeviceError::Disconnected`], so a recorder waiting for the
/// device to be plugged in retries it like a lost connection.
pub fn open_serial(path: &Path, baud: u32) -> Result<Box<dyn SerialPort>, DeviceError> {
    let shown = path.display().to_string();
    let open_error = |source: serialport::Error| match source.kind() {
        serialport::ErrorKind::Io(io::ErrorKind::NotFound) => DeviceError::Disconnected {
            source: io::Error::new(io::ErrorKind::NotFound, format!("{shown}: {source}")),
        },
        _ => DeviceError::Open {
            path: shown.clone(),
            source,
        },
    };
    let port = serialport::new(path.to_string_lossy(), baud)
        .timeout(READ_POLL)
        .open()
        .map_err(open_error)?;
    port.clear(ClearBuffer::Input).map_err(open_error)?;
    Ok(port)
}
