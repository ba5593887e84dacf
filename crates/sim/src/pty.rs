//! Pseudo-terminals for the device emulators.
//!
//! The emulator holds the master side; the driver opens the slave's path as a serial port,
//! exactly as it opens `/dev/ttyACM0` in the field. A stable symlink (e.g.
//! `$XDG_RUNTIME_DIR/scanrig-sim/urg`) can point at the slave, like a udev rule's name; removing
//! it and closing the pty is an unplug, opening a new one behind the same link a replug.

use std::fs::File;
use std::io::{self, Read, Write};
use std::os::fd::{AsFd, OwnedFd};
use std::path::{Path, PathBuf};
use std::time::Duration;

use nix::poll::{PollFd, PollFlags, PollTimeout};
use nix::sys::termios::{self, SetArg};

/// One pseudo-terminal; the device side of an emulated serial port.
pub struct Pty {
    master: File,
    /// Held open so that reads on the master block, instead of failing with EIO, while no
    /// driver has the port open (between a driver's close and its reopen, for instance).
    _slave: OwnedFd,
    slave_path: PathBuf,
    link: Option<PathBuf>,
}

impl Pty {
    /// Opens a pseudo-terminal in raw mode (no echo, no line-ending translation: the bytes on
    /// the wire are the bytes the emulator writes).
    pub fn open() -> io::Result<Self> {
        let pair = nix::pty::openpty(None, None).map_err(io::Error::from)?;
        let mut attrs = termios::tcgetattr(&pair.slave).map_err(io::Error::from)?;
        termios::cfmakeraw(&mut attrs);
        termios::tcsetattr(&pair.slave, SetArg::TCSANOW, &attrs).map_err(io::Error::from)?;
        let slave_path = nix::unistd::ttyname(pair.slave.as_fd()).map_err(io::Error::from)?;
        Ok(Self {
            master: File::from(pair.master),
            _slave: pair.slave,
            slave_path,
            link: None,
        })
    }

    /// Opens a pseudo-terminal reachable through a symlink at `link` (replacing a stale one).
    pub fn open_linked(link: &Path) -> io::Result<Self> {
        let mut pty = Self::open()?;
        if let Some(dir) = link.parent() {
            std::fs::create_dir_all(dir)?;
        }
        match std::fs::remove_file(link) {
            Err(e) if e.kind() != io::ErrorKind::NotFound => return Err(e),
            _ => {}
        }
        std::os::unix::fs::symlink(&pty.slave_path, link)?;
        pty.link = Some(link.to_path_buf());
        Ok(pty)
    }

    /// The path a driver opens: the symlink if there is one, else the slave device.
    pub fn path(&self) -> &Path {
        self.link.as_deref().unwrap_or(&self.slave_path)
    }

    /// The slave device itself (`/dev/pts/N`).
    pub fn slave_path(&self) -> &Path {
        &self.slave_path
    }

    /// Waits up to `timeout` for bytes from the driver; returns 0 if none came.
    pub fn read_timeout(&mut self, buf: &mut [u8], timeout: Duration) -> io::Result<usize> {
        let millis = u16::try_from(timeout.as_millis()).unwrap_or(u16::MAX);
        let mut fds = [PollFd::new(self.master.as_fd(), PollFlags::POLLIN)];
        let ready =
            nix::poll::poll(&mut fds, PollTimeout::from(millis)).map_err(io::Error::from)?;
        if ready == 0 {
            return Ok(0);
        }
        self.master.read(buf)
    }

    /// Writes every byte to the driver.
    pub fn write_all(&mut self, bytes: &[u8]) -> io::Result<()> {
        self.master.write_all(bytes)?;
        self.master.flush()
    }
}

impl Drop for Pty {
    /// The device goes away with its path, as a USB device's node does on unplug.
    fn drop(&mut self) {
        if let Some(link) = &self.link {
            let _ = std::fs::remove_file(link);
        }
    }
}

pub use scanrig_core::contract::virtual_rig_dir as runtime_dir;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bytes_cross_a_serial_port_unchanged() {
        let mut pty = Pty::open().unwrap();
        let mut port = serialport::new(pty.path().to_string_lossy(), 115_200)
            .timeout(Duration::from_secs(2))
            .open()
            .unwrap();
        // CR, LF and bytes with bit 7 set must pass untranslated both ways.
        let request = b"MD0044072501000;a\r\n\x84\x02\x70\x2e";
        port.write_all(request).unwrap();
        let mut got = vec![0; request.len()];
        let mut filled = 0;
        while filled < got.len() {
            filled += pty
                .read_timeout(&mut got[filled..], Duration::from_secs(2))
                .unwrap();
        }
        assert_eq!(got, request);
        pty.write_all(b"\n\n\xff\r").unwrap();
        let mut reply = [0; 4];
        port.read_exact(&mut reply).unwrap();
        assert_eq!(&reply, b"\n\n\xff\r");
    }

    #[test]
    fn the_link_appears_and_vanishes_with_the_device() {
        let dir = tempfile::tempdir().unwrap();
        let link = dir.path().join("urg");
        let pty = Pty::open_linked(&link).unwrap();
        assert_eq!(std::fs::read_link(&link).unwrap(), pty.slave_path());
        assert!(serialport::new(link.to_string_lossy(), 9600).open().is_ok());
        drop(pty);
        assert!(!link.exists());
        assert!(std::fs::symlink_metadata(&link).is_err());
    }

    #[test]
    fn no_bytes_means_a_timeout_not_an_error() {
        let mut pty = Pty::open().unwrap();
        let mut buf = [0; 8];
        assert_eq!(
            pty.read_timeout(&mut buf, Duration::from_millis(20))
                .unwrap(),
            0
        );
    }
}
