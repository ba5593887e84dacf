//! `[camera]`: where frames come from — each source with its own fields — and how they are
//! stored and queued.

use std::path::PathBuf;

use serde::Deserialize;

use super::ConfigError;
use scanrig_devices::camera::encode::Storage;

/// `[camera]`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(try_from = "CameraTable")]
pub struct CameraConfig {
    /// `None`: no camera (`source = "none"`, or no `[camera]` table).
    pub source: Option<CameraSourceConfig>,
    /// Required with a camera; `raw` (unused) without one.
    pub storage: FrameStorage,
    /// 1 to 100 (libjpeg's scale), for `storage = "jpeg"`.
    pub jpeg_quality: u8,
    /// Frames that may wait for the writer; beyond it frames are dropped (and counted).
    pub queue_frames: usize,
}

/// `camera.source` with the fields that source takes.
#[derive(Debug, Clone, PartialEq)]
pub enum CameraSourceConfig {
    /// `socket`: the virtual rig's camera.
    Socket(SocketSource),
    /// `folder`: still images, one after the other.
    Folder(FolderSource),
    /// `v4l2`: a Video4Linux device (builds with the `v4l2` feature).
    V4l2(V4l2Source),
    /// `gstreamer`: a GStreamer pipeline (builds with the `gstreamer` feature).
    Gstreamer(GstreamerSource),
}

/// `source = "socket"`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SocketSource {
    /// The frame server's Unix socket.
    pub path: PathBuf,
    /// The camera's clock minus the host's, s, applied while recording.
    #[serde(default)]
    pub clock_offset_s: f64,
}

/// `source = "folder"`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FolderSource {
    /// The folder of `.png` / `.jpg` images, delivered in name order.
    pub path: PathBuf,
    /// Frames per second.
    #[serde(default = "default_rate")]
    pub rate_hz: f64,
}

/// `source = "v4l2"`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct V4l2Source {
    /// The device, `/dev/videoN` or a udev link.
    pub path: PathBuf,
    /// The frame size to ask for.
    #[serde(default = "default_width")]
    pub width: u32,
    #[serde(default = "default_height")]
    pub height: u32,
    /// The frame rate to ask for; `None` keeps the driver's.
    #[serde(default)]
    pub fps: Option<u32>,
}

/// `source = "gstreamer"`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GstreamerSource {
    /// A `gst-launch-1.0` line ending in `appsink name=sink`.
    pub pipeline: String,
}

/// `camera.storage`: how frames are written.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum FrameStorage {
    /// As delivered (Bayer stays raw), `sensor_msgs/Image`.
    #[default]
    Raw,
    /// Lossless, `sensor_msgs/CompressedImage`.
    Png,
    /// Lossy at `jpeg_quality`, `sensor_msgs/CompressedImage`.
    Jpeg,
}

/// `camera.source` as written, before the source's own fields are read.
#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(rename_all = "lowercase")]
enum SourceName {
    None,
    Socket,
    Folder,
    V4l2,
    Gstreamer,
}

/// `[camera]` as written. `source` is read as a field of its own, so an unknown source is
/// reported at its line; the fields left over are the source's, read once it is known.
#[derive(Deserialize)]
struct CameraTable {
    source: SourceName,
    /// Required with a camera: raw frames fill a disk fast, so the choice is the user's.
    #[serde(default)]
    storage: Option<FrameStorage>,
    #[serde(default = "default_jpeg_quality")]
    jpeg_quality: u8,
    #[serde(default = "default_queue")]
    queue_frames: usize,
    #[serde(flatten)]
    source_fields: toml::Table,
}

/// What `source = "none"` takes: nothing.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct NoFields {}

impl TryFrom<CameraTable> for CameraConfig {
    type Error = String;

    fn try_from(table: CameraTable) -> Result<Self, String> {
        let fields = toml::Value::Table(table.source_fields);
        let source = match table.source {
            SourceName::None => NoFields::deserialize(fields)
                .map(|_| None)
                .map_err(in_source("none"))?,
            SourceName::Socket => Some(CameraSourceConfig::Socket(
                SocketSource::deserialize(fields).map_err(in_source("socket"))?,
            )),
            SourceName::Folder => Some(CameraSourceConfig::Folder(
                FolderSource::deserialize(fields).map_err(in_source("folder"))?,
            )),
            SourceName::V4l2 => Some(CameraSourceConfig::V4l2(
                V4l2Source::deserialize(fields).map_err(in_source("v4l2"))?,
            )),
            SourceName::Gstreamer => Some(CameraSourceConfig::Gstreamer(
                GstreamerSource::deserialize(fields).map_err(in_source("gstreamer"))?,
            )),
        };
        let storage = match (&source, table.storage) {
            (_, Some(storage)) => storage,
            (None, None) => FrameStorage::default(),
            (Some(_), None) => return Err("missing field `storage`".into()),
        };
        Ok(Self {
            source,
            storage,
            jpeg_quality: table.jpeg_quality,
            queue_frames: table.queue_frames,
        })
    }
}

/// An error in a source's own fields, naming the source.
fn in_source(name: &'static str) -> impl Fn(toml::de::Error) -> String {
    move |error| format!("source {name:?}: {}", error.message())
}

impl Default for CameraConfig {
    fn default() -> Self {
        Self {
            source: None,
            storage: FrameStorage::default(),
            jpeg_quality: default_jpeg_quality(),
            queue_frames: default_queue(),
        }
    }
}

impl CameraConfig {
    /// How frames are encoded for the recording.
    pub fn stored_as(&self) -> Storage {
        match self.storage {
            FrameStorage::Raw => Storage::Raw,
            FrameStorage::Png => Storage::Png,
            FrameStorage::Jpeg => Storage::Jpeg {
                quality: self.jpeg_quality,
            },
        }
    }

    pub(super) fn check(&self) -> Result<(), ConfigError> {
        let field = |name: &str, why: &str| Err(ConfigError::field(name, why));
        if !(1..=100).contains(&self.jpeg_quality) {
            return field("camera.jpeg_quality", "must be 1 to 100");
        }
        if self.queue_frames == 0 {
            return field("camera.queue_frames", "must be at least 1");
        }
        if let Some(CameraSourceConfig::Folder(folder)) = &self.source
            && !(folder.rate_hz > 0.0 && folder.rate_hz.is_finite())
        {
            return field("camera.rate_hz", "must be positive");
        }
        Ok(())
    }
}

impl CameraSourceConfig {
    /// The device, socket or folder the source reads, for sources that read one.
    pub fn path_mut(&mut self) -> Option<&mut PathBuf> {
        match self {
            Self::Socket(SocketSource { path, .. })
            | Self::Folder(FolderSource { path, .. })
            | Self::V4l2(V4l2Source { path, .. }) => Some(path),
            Self::Gstreamer(_) => None,
        }
    }
}

fn default_rate() -> f64 {
    10.0
}
fn default_width() -> u32 {
    752
}
fn default_height() -> u32 {
    480
}
fn default_jpeg_quality() -> u8 {
    90
}
fn default_queue() -> usize {
    8
}
