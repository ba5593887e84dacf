//! Camera sources behind one trait, yielding frames stamped on the host time base.
//!
//! A [`CameraSource`] hands out [`Frame`]s: pixels as the camera delivers them (`rgb8`,
//! `bgr8`, `mono8`, `bayer_*8`), a capture stamp on the recorder's host base (the convention
//! is in [`scanrig_core::clock::host`]) and the source's own raw stamp. Sources:
//!
//! * [`socket`]: the virtual rig's camera over a Unix socket (and the server the simulator
//!   serves frames with);
//! * [`folder`]: stills from a folder, replayed at a rate;
//! * `v4l2` (cargo feature `v4l2`): UVC webcams on Linux;
//! * `gstreamer` (cargo feature `gstreamer`): any GStreamer pipeline ending in an `appsink`
//!   (GenICam through aravis, RTSP, libcamera, files).
//!
//! [`encode`] turns frames into the `sensor_msgs` messages the recorder writes and back;
//! `debayer` colours Bayer mosaics at replay.

mod debayer;
pub mod encode;
mod error;
pub mod folder;
mod frame;
#[cfg(feature = "gstreamer")]
pub mod gstreamer;
mod pixels;
pub mod rgb;
pub mod socket;
#[cfg(feature = "v4l2")]
pub mod v4l2;

use std::time::Duration;

use serde::Serialize;

pub use error::CameraError;
pub use frame::{BayerPattern, Frame, Layout, LayoutError, PixelEncoding};
pub use scanrig_core::clock::TimeSource;

/// A camera, as the recorder sees it: one thread per source calls [`CameraSource::next_frame`]
/// in a loop.
pub trait CameraSource: Send {
    /// The next frame, waiting at most `timeout`; `Ok(None)` when none came in time.
    ///
    /// [`CameraError::Disconnected`] means the device went away: drop the source and open it
    /// again with backoff. [`CameraError::Ended`] means a finite source is done.
    fn next_frame(&mut self, timeout: Duration) -> Result<Option<Frame>, CameraError>;

    /// What this source is, for the recording's metadata and for error messages.
    fn describe(&self) -> SourceDescription;
}

/// A source's identity.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct SourceDescription {
    /// The back end: `socket`, `folder`, `v4l2` or `gstreamer`.
    pub kind: &'static str,
    /// Where it reads from: socket path, folder, device node or launch string.
    pub location: String,
    /// What the device says it is (V4L2 card and driver), when it says.
    pub model: Option<String>,
}

impl std::fmt::Display for SourceDescription {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{} {}", self.kind, self.location)
    }
}
