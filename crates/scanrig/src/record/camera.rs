//! The camera thread: frames from the configured source, stored as delivered or compressed,
//! queued for the writer — the only data the recorder may drop when the disk falls behind.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use super::Gap;
use super::config::CameraSourceConfig;
use super::presence::Presence;
use super::sink::{Item, SinkHandle};
use scanrig_core::clock::HostClock;
use scanrig_core::contract::frames;
use scanrig_devices::camera::encode::{self, Storage, StoredImage};
use scanrig_devices::camera::folder::{FolderCamera, FolderConfig};
use scanrig_devices::camera::socket::{SocketCamera, SocketCameraConfig};
use scanrig_devices::camera::{CameraError, CameraSource};

/// What the camera thread needs.
pub struct CameraContext {
    pub source: CameraSourceConfig,
    pub storage: Storage,
    pub clock: HostClock,
    pub sink: SinkHandle,
    pub stop: Arc<AtomicBool>,
}

/// What the camera thread did.
#[derive(Debug, Default)]
pub struct CameraReport {
    pub frames: u64,
    pub source: Option<String>,
    pub gaps: Vec<Gap>,
    pub errors: u64,
    pub last_error: Option<String>,
}

/// Opens the configured source.
pub fn open(
    source: &CameraSourceConfig,
    clock: HostClock,
) -> Result<Box<dyn CameraSource>, CameraError> {
    match source {
        CameraSourceConfig::Socket(socket) => {
            Ok(Box::new(SocketCamera::connect(SocketCameraConfig {
                path: socket.path.clone(),
                camera_minus_host_ns: (socket.clock_offset_s * 1e9) as i64,
            })?))
        }
        CameraSourceConfig::Folder(folder) => Ok(Box::new(FolderCamera::open(
            FolderConfig {
                dir: folder.path.clone(),
                rate_hz: folder.rate_hz,
                repeat: false,
            },
            Arc::new(clock),
        )?)),
        #[cfg(feature = "gstreamer")]
        CameraSourceConfig::Gstreamer(gst) => {
            use scanrig_devices::camera::gstreamer::{GstCamera, GstConfig};
            Ok(Box::new(GstCamera::open(
                GstConfig {
                    launch: gst.pipeline.clone(),
                    sink_name: "sink".into(),
                },
                Arc::new(clock),
            )?))
        }
        #[cfg(feature = "v4l2")]
        CameraSourceConfig::V4l2(v4l2) => {
            use scanrig_devices::camera::v4l2::{V4l2Camera, V4l2Config, V4l2Format};
            let config = V4l2Config {
                device: v4l2.path.clone(),
                width: v4l2.width,
                height: v4l2.height,
                fps: v4l2.fps,
                formats: vec![V4l2Format::Yuyv, V4l2Format::Mjpeg, V4l2Format::Rgb],
            };
            Ok(Box::new(V4l2Camera::open(config, Arc::new(clock))?))
        }
        #[cfg(not(feature = "gstreamer"))]
        CameraSourceConfig::Gstreamer(_) => Err(not_built("gstreamer")),
        #[cfg(not(feature = "v4l2"))]
        CameraSourceConfig::V4l2(_) => Err(not_built("v4l2")),
    }
}

/// Refuses a source this build was compiled without, so the recording does not start
/// without its camera.
pub fn check_built(source: &CameraSourceConfig) -> Result<(), CameraError> {
    match source {
        CameraSourceConfig::V4l2(_) if !cfg!(feature = "v4l2") => Err(not_built("v4l2")),
        CameraSourceConfig::Gstreamer(_) if !cfg!(feature = "gstreamer") => {
            Err(not_built("gstreamer"))
        }
        _ => Ok(()),
    }
}

fn not_built(feature: &str) -> CameraError {
    CameraError::Config {
        camera: feature.into(),
        reason: format!(
            "this build has no {feature:?} camera source (build with `--features {feature}`)"
        ),
    }
}

/// Runs until `stop` is set or a finite source ends.
pub fn run(ctx: CameraContext) -> CameraReport {
    let mut report = CameraReport::default();
    let mut presence = Presence::new("camera");
    presence.keep_trying(
        &ctx.stop,
        || ctx.clock.now_ns(),
        || ctx.sink.count_errors(1),
        |presence| {
            let mut source = open(&ctx.source, ctx.clock)?;
            presence.back(ctx.clock.now_ns());
            report.source = Some(source.describe().to_string());
            stream(&ctx, source.as_mut(), &mut report)
        },
    );
    report.gaps = presence.finish(ctx.clock.now_ns());
    report
}

/// Stores the frames of an open source until `stop` is set or the source ends (`Ok`), or it
/// disconnects (the error, to reopen it).
fn stream(
    ctx: &CameraContext,
    source: &mut dyn CameraSource,
    report: &mut CameraReport,
) -> Result<(), CameraError> {
    while !ctx.stop.load(Ordering::Relaxed) {
        match source.next_frame(Duration::from_millis(100)) {
            Ok(Some(frame)) => {
                let received_ns = ctx.clock.now_ns();
                let item = match encode::encode(frame, frames::CAMERA_OPTICAL, ctx.storage) {
                    Ok(StoredImage::Raw(image)) => Item::Image(image),
                    Ok(StoredImage::Compressed(image)) => Item::CompressedImage(image),
                    Err(error) => {
                        report.errors += 1;
                        report.last_error = Some(error.to_string());
                        continue;
                    }
                };
                ctx.sink.send_frame(received_ns, item);
                report.frames += 1;
            }
            Ok(None) => {}
            Err(CameraError::Ended { .. }) => return Ok(()),
            Err(error @ CameraError::Disconnected { .. }) => return Err(error),
            Err(error) => {
                report.errors += 1;
                tracing::warn!("camera: {error}");
                report.last_error = Some(error.to_string());
            }
        }
    }
    Ok(())
}
