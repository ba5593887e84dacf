//! The reader side: a [`CameraSource`] over the virtual rig's camera socket.

use std::io::{self, Read};
use std::os::unix::net::UnixStream;
use std::path::PathBuf;
use std::time::{Duration, Instant};

use super::wire::{FrameDecoder, WireFrame};
use crate::camera::{CameraError, CameraSource, Frame, SourceDescription};

/// Where to connect and how the emulator's clock relates to the host base.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SocketCameraConfig {
    pub path: PathBuf,
    /// Camera clock minus host base, ns (the calibration's `camera.time_offset_s`): a wire
    /// stamp `t` is `t − camera_minus_host_ns` on the host base.
    pub camera_minus_host_ns: i64,
}

/// Reads frames from a [`super::FrameServer`]. The socket closing or vanishing is
/// [`CameraError::Disconnected`] (connect again); a broken stream is [`CameraError::Wire`],
/// after which the connection is closed and later calls report `Disconnected`.
#[derive(Debug)]
pub struct SocketCamera {
    config: SocketCameraConfig,
    /// `None` once the stream broke.
    stream: Option<UnixStream>,
    decoder: FrameDecoder,
    bytes_read: u64,
}

/// The shortest read timeout: `set_read_timeout` refuses zero.
const MIN_READ_TIMEOUT: Duration = Duration::from_millis(1);

impl SocketCamera {
    /// Connects to the server at `config.path`. No server there (no file, nobody listening)
    /// is [`CameraError::Disconnected`], so the recorder retries it like a lost connection.
    ///
    /// The host clock is not needed: the stamps come from the emulator and map by the
    /// configured offset alone.
    pub fn connect(config: SocketCameraConfig) -> Result<Self, CameraError> {
        let camera = describe(&config).to_string();
        let stream = UnixStream::connect(&config.path).map_err(|source| {
            if is_gone(&source) || source.kind() == io::ErrorKind::ConnectionRefused {
                CameraError::Disconnected {
                    camera,
                    reason: format!("cannot connect: {source}"),
                }
            } else {
                CameraError::Io {
                    camera,
                    action: "connect".into(),
                    source,
                }
            }
        })?;
        Ok(Self {
            config,
            stream: Some(stream),
            decoder: FrameDecoder::default(),
            bytes_read: 0,
        })
    }

    fn disconnected(&mut self, reason: impl Into<String>) -> CameraError {
        self.stream = None;
        let mut reason = reason.into();
        if !self.decoder.is_between_frames() {
            reason.push_str(" in the middle of a frame");
        }
        CameraError::Disconnected {
            camera: self.describe().to_string(),
            reason,
        }
    }

    fn to_frame(&self, wire: WireFrame) -> Frame {
        let h = wire.header;
        Frame {
            width: h.width,
            height: h.height,
            encoding: h.encoding,
            step: h.step,
            data: wire.payload,
            capture_stamp_ns: h
                .capture_stamp_ns
                .saturating_sub(self.config.camera_minus_host_ns),
            device_stamp_ns: Some(h.capture_stamp_ns),
            sequence: h.sequence,
        }
    }
}

impl CameraSource for SocketCamera {
    fn next_frame(&mut self, timeout: Duration) -> Result<Option<Frame>, CameraError> {
        let deadline = Instant::now() + timeout;
        loop {
            let Some(stream) = self.stream.as_mut() else {
                return Err(self.disconnected("the connection was closed earlier"));
            };
            let wait = deadline.saturating_duration_since(Instant::now());
            if let Err(source) = stream.set_read_timeout(Some(wait.max(MIN_READ_TIMEOUT))) {
                return Err(CameraError::Io {
                    camera: self.describe().to_string(),
                    action: "set the read timeout".into(),
                    source,
                });
            }
            match stream.read(self.decoder.unfilled()) {
                Ok(0) => return Err(self.disconnected("the server closed the socket")),
                Ok(n) => {
                    self.bytes_read += n as u64;
                    match self.decoder.advance(n) {
                        Ok(Some(wire)) => return Ok(Some(self.to_frame(wire))),
                        Ok(None) => {}
                        Err(source) => {
                            self.stream = None;
                            return Err(CameraError::Wire {
                                camera: self.describe().to_string(),
                                bytes_read: self.bytes_read,
                                source,
                            });
                        }
                    }
                }
                Err(e)
                    if matches!(
                        e.kind(),
                        io::ErrorKind::WouldBlock | io::ErrorKind::TimedOut
                    ) =>
                {
                    return Ok(None);
                }
                Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
                Err(e) if is_gone(&e) => return Err(self.disconnected(e.to_string())),
                Err(source) => {
                    return Err(CameraError::Io {
                        camera: self.describe().to_string(),
                        action: "read".into(),
                        source,
                    });
                }
            }
        }
    }

    fn describe(&self) -> SourceDescription {
        describe(&self.config)
    }
}

fn describe(config: &SocketCameraConfig) -> SourceDescription {
    SourceDescription {
        kind: "socket",
        location: config.path.display().to_string(),
        model: None,
    }
}

/// Errors that mean the server or its socket is gone.
fn is_gone(e: &io::Error) -> bool {
    matches!(
        e.kind(),
        io::ErrorKind::NotFound
            | io::ErrorKind::ConnectionReset
            | io::ErrorKind::ConnectionAborted
            | io::ErrorKind::BrokenPipe
            | io::ErrorKind::NotConnected
    )
}
