//! UVC webcams (and any V4L2 capture device) on Linux, through the `v4l` crate (cargo
//! feature `v4l2`; building needs `libclang-dev`, as `v4l` generates its kernel bindings).
//!
//! Opens `/dev/videoN`, picks the first of the configured pixel formats the camera offers
//! (YUYV, MJPEG or RGB), and delivers `rgb8` frames. Capture stamps come from the V4L2
//! buffer timestamp: on `CLOCK_MONOTONIC` for every current driver
//! (`V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC`), so they map to the host base exactly by the
//! base's monotonic offset. `uvcvideo` stamps the start of the frame; drivers that stamp
//! its end (`TSTAMP_SRC_EOF`) are late by the readout time, which calibration's
//! `time_offset_s` absorbs. A buffer without a monotonic stamp is stamped at dequeue.
//!
//! Tests: the conversions ([`convert`]) are unit-tested on synthetic buffers; opening and
//! streaming need a real camera, which CI machines do not have (no `/dev/video*`), so that
//! part is checked by compiling only.

pub mod convert;

use std::io;
use std::path::PathBuf;
use std::sync::Arc;
use std::time::Duration;

use nix::poll::PollFlags;
use v4l::buffer::{Flags, Metadata, Type};
use v4l::io::mmap::Stream;
use v4l::io::traits::CaptureStream;
use v4l::video::Capture;
use v4l::video::capture::Parameters;
use v4l::{Device, Format, FourCC};

pub use convert::V4l2Format;

use super::{CameraError, CameraSource, Frame, SourceDescription};
use scanrig_core::clock::TimeSource;

/// Which device, what size and rate, which pixel formats in order of preference.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct V4l2Config {
    /// E.g. `/dev/video0` or a udev symlink such as `/dev/v4l/by-id/…`.
    pub device: PathBuf,
    pub width: u32,
    pub height: u32,
    /// Frames per second to ask for; `None` keeps the driver's.
    pub fps: Option<u32>,
    /// Tried in order; the first the camera offers is used. YUYV first: no compression
    /// artefacts; MJPEG when the size and rate need it.
    pub formats: Vec<V4l2Format>,
}

/// Buffers the driver cycles through; four ride out a consumer's hiccup.
const BUFFER_COUNT: u32 = 4;

/// A V4L2 capture device. Streaming starts at the first [`CameraSource::next_frame`].
pub struct V4l2Camera {
    config: V4l2Config,
    device: Device,
    model: String,
    format: V4l2Format,
    /// The size and stride the driver settled on (it may adjust the request).
    width: u32,
    height: u32,
    stride_bytes: usize,
    host: Arc<dyn TimeSource>,
    /// Host base minus `CLOCK_MONOTONIC`, ns, fixed at open.
    monotonic_to_host_ns: i64,
    /// `None` until streaming starts (and again after a first frame timed out).
    stream: Option<Stream<'static>>,
}

impl std::fmt::Debug for V4l2Camera {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("V4l2Camera")
            .field("config", &self.config)
            .field("model", &self.model)
            .field("format", &self.format)
            .field("size", &(self.width, self.height))
            .finish_non_exhaustive()
    }
}

impl V4l2Camera {
    /// Opens the device and sets its format (and rate, if asked). A missing device is
    /// [`CameraError::Disconnected`], so the recorder retries until it is plugged in.
    pub fn open(config: V4l2Config, host: Arc<dyn TimeSource>) -> Result<Self, CameraError> {
        let camera = describe(&config, None).to_string();
        let failed = |action: &str| {
            let camera = camera.clone();
            let action = action.to_owned();
            move |source| device_error(camera, action, source)
        };
        let device = Device::with_path(&config.device).map_err(failed("open"))?;
        let caps = device.query_caps().map_err(failed("query capabilities"))?;
        let model = format!("{} ({}, {})", caps.card, caps.driver, caps.bus);
        let offered: Vec<FourCC> = device
            .enum_formats()
            .map_err(failed("list pixel formats"))?
            .into_iter()
            .map(|d| d.fourcc)
            .collect();
        let Some(format) = config
            .formats
            .iter()
            .copied()
            .find(|f| offered.contains(&FourCC::new(&f.fourcc())))
        else {
            let offered: Vec<String> = offered.iter().map(ToString::to_string).collect();
            return Err(CameraError::Config {
                camera,
                reason: format!(
                    "offers none of the configured formats {:?}; it offers {}",
                    config.formats,
                    offered.join(", ")
                ),
            });
        };
        let wanted = Format::new(config.width, config.height, FourCC::new(&format.fourcc()));
        let actual = device
            .set_format(&wanted)
            .map_err(failed("set the format"))?;
        if actual.fourcc != wanted.fourcc {
            return Err(CameraError::Config {
                camera,
                reason: format!(
                    "asked for {}, the driver chose {}",
                    wanted.fourcc, actual.fourcc
                ),
            });
        }
        if (actual.width, actual.height) != (config.width, config.height) {
            tracing::warn!(
                %camera,
                "asked for {}×{}, the driver chose {}×{}",
                config.width,
                config.height,
                actual.width,
                actual.height
            );
        }
        if let Some(fps) = config.fps {
            device
                .set_params(&Parameters::with_fps(fps))
                .map_err(failed("set the frame rate"))?;
        }
        let monotonic_to_host_ns = host.offset_from_monotonic_ns();
        Ok(Self {
            config,
            device,
            model,
            format,
            width: actual.width,
            height: actual.height,
            stride_bytes: actual.stride as usize,
            host,
            monotonic_to_host_ns,
            stream: None,
        })
    }

    fn failed(&self, action: &str, source: io::Error) -> CameraError {
        device_error(self.describe().to_string(), action.to_owned(), source)
    }

    /// The frame in a dequeued buffer.
    fn to_frame(&self, bytes: &[u8], meta: &Metadata) -> Result<Frame, CameraError> {
        let used = bytes.get(..meta.bytesused as usize).unwrap_or(bytes);
        let sequence = u64::from(meta.sequence);
        let pixels = convert::to_pixels(
            self.format,
            used,
            self.width,
            self.height,
            self.stride_bytes,
        )
        .map_err(|e| CameraError::Device {
            camera: self.describe().to_string(),
            message: format!("frame {sequence}: {e}"),
        })?;
        let device_stamp_ns = meta.timestamp.sec * 1_000_000_000 + meta.timestamp.usec * 1_000;
        let monotonic = (meta.flags & Flags::TIMESTAMP_MASK) == Flags::TIMESTAMP_MONOTONIC;
        let capture_stamp_ns = if monotonic {
            device_stamp_ns + self.monotonic_to_host_ns
        } else {
            self.host.now_ns()
        };
        Ok(Frame {
            width: pixels.width,
            height: pixels.height,
            encoding: pixels.encoding,
            step: pixels.width * pixels.encoding.bytes_per_pixel() as u32,
            data: pixels.data,
            capture_stamp_ns,
            device_stamp_ns: Some(device_stamp_ns),
            sequence,
        })
    }
}

impl CameraSource for V4l2Camera {
    fn next_frame(&mut self, timeout: Duration) -> Result<Option<Frame>, CameraError> {
        // `v4l` takes the timeout in ms as an i32.
        let timeout = timeout.min(Duration::from_millis(i32::MAX as u64));
        let timeout_ms = timeout.as_millis() as i32;
        let mut stream = match self.stream.take() {
            Some(stream) => {
                // Streaming: wait here, not in `next()`, which cannot resume after its own
                // timeout (it would queue the held buffer twice).
                match stream.handle().poll(PollFlags::POLLIN.bits(), timeout_ms) {
                    Ok(0) => {
                        self.stream = Some(stream);
                        return Ok(None);
                    }
                    Ok(_) => stream,
                    Err(e) if e.kind() == io::ErrorKind::Interrupted => {
                        self.stream = Some(stream);
                        return Ok(None);
                    }
                    Err(e) => return Err(self.failed("wait for a frame", e)),
                }
            }
            None => {
                let mut stream =
                    Stream::with_buffers(&self.device, Type::VideoCapture, BUFFER_COUNT)
                        .map_err(|e| self.failed("map buffers", e))?;
                stream.set_timeout(timeout);
                stream
            }
        };
        let frame = match stream.next() {
            Ok((bytes, meta)) => self.to_frame(bytes, meta),
            // Only the first frame can time out here (see above); dropping the stream stops
            // it, and the next call starts afresh.
            Err(e) if e.kind() == io::ErrorKind::TimedOut => return Ok(None),
            Err(e) => return Err(self.failed("dequeue a frame", e)),
        };
        self.stream = Some(stream);
        frame.map(Some)
    }

    fn describe(&self) -> SourceDescription {
        describe(&self.config, Some(&self.model))
    }
}

fn describe(config: &V4l2Config, model: Option<&str>) -> SourceDescription {
    SourceDescription {
        kind: "v4l2",
        location: config.device.display().to_string(),
        model: model.map(str::to_owned),
    }
}

/// `ENODEV` / `ENOENT` / `ENXIO` mean the camera is not there (unplugged, not yet
/// enumerated): [`CameraError::Disconnected`]. Anything else is an I/O error.
fn device_error(camera: String, action: String, source: io::Error) -> CameraError {
    let gone = source.kind() == io::ErrorKind::NotFound
        || matches!(
            source.raw_os_error(),
            Some(code) if code == nix::errno::Errno::ENODEV as i32
                || code == nix::errno::Errno::ENXIO as i32
        );
    if gone {
        CameraError::Disconnected {
            camera,
            reason: format!("{action}: {source}"),
        }
    } else {
        CameraError::Io {
            camera,
            action,
            source,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_missing_device_is_disconnected() {
        let config = V4l2Config {
            device: "/dev/video-scanrig-absent".into(),
            width: 640,
            height: 480,
            fps: None,
            formats: vec![V4l2Format::Yuyv],
        };
        let host: Arc<dyn TimeSource> = Arc::new(|| 0);
        let err = V4l2Camera::open(config, host).unwrap_err();
        assert!(matches!(err, CameraError::Disconnected { .. }), "{err}");
        assert!(
            err.to_string().contains("/dev/video-scanrig-absent"),
            "{err}"
        );
    }
}
