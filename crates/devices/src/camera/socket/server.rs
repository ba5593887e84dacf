//! The writer side: serves frames on a Unix socket, one client at a time (the simulator's
//! camera emulator uses it).

use std::io::{self, Write};
use std::os::unix::fs::FileTypeExt;
use std::os::unix::net::{UnixListener, UnixStream};
use std::path::{Path, PathBuf};
use std::time::Duration;

use thiserror::Error;

use super::wire::{FrameHeader, WireError};
use crate::camera::frame::Frame;

/// Why the server could not start or send.
#[derive(Debug, Error)]
pub enum ServerError {
    #[error("camera socket {path}: another server is listening there")]
    InUse { path: PathBuf },
    #[error("camera socket {path}: exists and is not a socket; not replacing it")]
    NotASocket { path: PathBuf },
    #[error("camera socket {path}: {action}: {source}")]
    Io {
        path: PathBuf,
        action: &'static str,
        #[source]
        source: io::Error,
    },
    #[error("camera socket {path}: frame {sequence} cannot be sent: {source}")]
    Frame {
        path: PathBuf,
        sequence: u64,
        #[source]
        source: WireError,
    },
}

/// What became of one [`FrameServer::send`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Delivery {
    /// The frame went to the connected client.
    Sent,
    /// No client is connected; the frame was dropped (a camera with nobody reading).
    NoClient,
    /// The client went away (or stalled past the write timeout) during this frame; it was
    /// dropped and the next client will be accepted.
    ClientLeft,
}

/// Listens on a socket path and writes frames to one client at a time. Clients that
/// disconnect are dropped quietly and the next one is accepted; a client that connects while
/// another is served waits in the backlog. The socket file is removed on drop.
///
/// Writes block for at most the write timeout, so a stalled client cannot stall the
/// simulator. A closed peer reports `EPIPE`: Rust programs ignore `SIGPIPE`, so this needs no
/// signal handling (a C host embedding this library must ignore `SIGPIPE` itself).
#[derive(Debug)]
pub struct FrameServer {
    listener: UnixListener,
    path: PathBuf,
    client: Option<UnixStream>,
    write_timeout: Duration,
}

impl FrameServer {
    /// Default bound on one frame's write.
    pub const DEFAULT_WRITE_TIMEOUT: Duration = Duration::from_secs(1);

    /// Listens on `path`, replacing a stale socket file left by a server that died (but never
    /// a live server's socket or a file that is not a socket).
    pub fn bind(path: impl Into<PathBuf>) -> Result<Self, ServerError> {
        let path = path.into();
        remove_stale_socket(&path)?;
        let io_err = |action| {
            let path = path.clone();
            move |source| ServerError::Io {
                path,
                action,
                source,
            }
        };
        let listener = UnixListener::bind(&path).map_err(io_err("listen"))?;
        listener
            .set_nonblocking(true)
            .map_err(io_err("make the listener non-blocking"))?;
        Ok(Self {
            listener,
            path,
            client: None,
            write_timeout: Self::DEFAULT_WRITE_TIMEOUT,
        })
    }

    /// Sets how long one frame's write may block before the client is dropped.
    pub fn with_write_timeout(mut self, write_timeout: Duration) -> Self {
        self.write_timeout = write_timeout;
        self
    }

    /// The socket's path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Sends `frame` (its `capture_stamp_ns` is the emulator's clock) to the client, first
    /// accepting one if none is connected.
    pub fn send(&mut self, frame: &Frame) -> Result<Delivery, ServerError> {
        let header = FrameHeader::for_frame(frame).map_err(|source| ServerError::Frame {
            path: self.path.clone(),
            sequence: frame.sequence,
            source,
        })?;
        let Some(client) = self.client()? else {
            return Ok(Delivery::NoClient);
        };
        let written = client
            .write_all(&header.encode())
            .and_then(|()| client.write_all(&frame.data));
        match written {
            Ok(()) => Ok(Delivery::Sent),
            Err(e) if is_client_gone(&e) => {
                self.client = None;
                Ok(Delivery::ClientLeft)
            }
            Err(source) => Err(ServerError::Io {
                path: self.path.clone(),
                action: "write a frame",
                source,
            }),
        }
    }

    /// The connected client, or one accepted now, or `None` when nobody is waiting.
    fn client(&mut self) -> Result<Option<&mut UnixStream>, ServerError> {
        if self.client.is_none() {
            match self.listener.accept() {
                Ok((stream, _)) => {
                    let setup = stream
                        .set_nonblocking(false)
                        .and_then(|()| stream.set_write_timeout(Some(self.write_timeout)));
                    match setup {
                        Ok(()) => self.client = Some(stream),
                        // Gone before it could be set up: as if it never came.
                        Err(e) if is_client_gone(&e) => return Ok(None),
                        Err(source) => {
                            return Err(ServerError::Io {
                                path: self.path.clone(),
                                action: "set up a client",
                                source,
                            });
                        }
                    }
                }
                Err(e) if e.kind() == io::ErrorKind::WouldBlock => return Ok(None),
                Err(source) => {
                    return Err(ServerError::Io {
                        path: self.path.clone(),
                        action: "accept a client",
                        source,
                    });
                }
            }
        }
        Ok(self.client.as_mut())
    }
}

impl Drop for FrameServer {
    fn drop(&mut self) {
        // Best effort: a leftover file is replaced by the next `bind` anyway.
        let _ = std::fs::remove_file(&self.path);
    }
}

/// Errors that mean "this client is gone", not "the server is broken". A timed-out write
/// counts: the frame is half-written and the stream cannot be resumed.
fn is_client_gone(e: &io::Error) -> bool {
    matches!(
        e.kind(),
        io::ErrorKind::BrokenPipe
            | io::ErrorKind::ConnectionReset
            | io::ErrorKind::ConnectionAborted
            | io::ErrorKind::NotConnected
            | io::ErrorKind::WouldBlock
            | io::ErrorKind::TimedOut
    )
}

/// Removes `path` if it is a socket nobody listens on.
fn remove_stale_socket(path: &Path) -> Result<(), ServerError> {
    let meta = match std::fs::symlink_metadata(path) {
        Ok(meta) => meta,
        Err(e) if e.kind() == io::ErrorKind::NotFound => return Ok(()),
        Err(source) => {
            return Err(ServerError::Io {
                path: path.to_owned(),
                action: "inspect the path",
                source,
            });
        }
    };
    if !meta.file_type().is_socket() {
        return Err(ServerError::NotASocket {
            path: path.to_owned(),
        });
    }
    if UnixStream::connect(path).is_ok() {
        return Err(ServerError::InUse {
            path: path.to_owned(),
        });
    }
    std::fs::remove_file(path).map_err(|source| ServerError::Io {
        path: path.to_owned(),
        action: "remove the stale socket",
        source,
    })
}
