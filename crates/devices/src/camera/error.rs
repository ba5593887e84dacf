//! What can go wrong with a camera source, each naming the camera (and file) involved.

use std::io;
use std::path::PathBuf;

use thiserror::Error;

use super::socket::WireError;

/// An error from a [`super::CameraSource`]. `camera` is the source's
/// [`super::SourceDescription`] as text, e.g. `socket /run/user/0/scanrig-sim/camera.sock`.
#[derive(Debug, Error)]
pub enum CameraError {
    /// The device went away (socket closed or gone, USB camera unplugged, pipeline resource
    /// lost). Not fatal to a recording: reopen the source with backoff.
    #[error("camera {camera} disconnected: {reason}")]
    Disconnected { camera: String, reason: String },

    /// A finite source (an image folder without repeat, a GStreamer pipeline at end of
    /// stream) has delivered all its frames.
    #[error("camera {camera} has no more frames")]
    Ended { camera: String },

    /// The source's configuration cannot work (a rate of zero, a format the camera refuses…).
    #[error("camera {camera}: {reason}")]
    Config { camera: String, reason: String },

    #[error("camera {camera}: {action}: {source}")]
    Io {
        camera: String,
        action: String,
        #[source]
        source: io::Error,
    },

    /// The socket stream broke the framing; the connection is closed, as it is out of step.
    #[error("camera {camera}: bad frame from the socket after {bytes_read} B: {source}")]
    Wire {
        camera: String,
        bytes_read: u64,
        #[source]
        source: WireError,
    },

    #[error("camera {camera}: {path}: {source}")]
    ImageFile {
        camera: String,
        path: PathBuf,
        #[source]
        source: image::ImageError,
    },

    #[error(
        "camera {camera}: {path} is {width}×{height}, but {first_path} is \
         {first_width}×{first_height}: a camera's frames all have one size"
    )]
    MixedSizes {
        camera: String,
        path: PathBuf,
        width: u32,
        height: u32,
        first_path: PathBuf,
        first_width: u32,
        first_height: u32,
    },

    /// The device or pipeline failed on its own terms (a GStreamer bus error, a V4L2 buffer
    /// that does not hold its format).
    #[error("camera {camera}: {message}")]
    Device { camera: String, message: String },
}
