//! Any GStreamer pipeline that ends in an `appsink` (cargo feature `gstreamer`): GenICam
//! cameras through aravis (`aravissrc`), RTSP, libcamera (`libcamerasrc`), files,
//! `v4l2src`. The user gives a launch string, e.g.
//! `videotestsrc ! video/x-raw,format=RGB,width=320,height=240 ! appsink name=sink`; the
//! caps before the sink must be `video/x-raw` RGB, BGR or GRAY8, or `video/x-bayer` (put a
//! `videoconvert` in front for anything else).
//!
//! Capture stamps: a buffer's PTS is converted to running time by its segment; running time
//! plus the pipeline's base time is the pipeline clock's reading at capture (live sources
//! stamp buffers so). That clock is mapped to the host base by an offset sampled, at the
//! first frame, by reading the clock between two host readings: exact to microseconds for
//! GStreamer's default system clock (`CLOCK_MONOTONIC`, as the host base); a network or
//! audio clock would drift from it over a long recording. `device_stamp_ns` is the running
//! time, raw.
//!
//! Build needs `libgstreamer1.0-dev` and `libgstreamer-plugins-base1.0-dev`; running the
//! tests (and `videotestsrc`, `appsink`) needs `gstreamer1.0-plugins-base`.

use std::sync::Arc;
use std::time::Duration;

use gstreamer as gst;
use gstreamer::prelude::*;
use gstreamer_app::AppSink;
use gstreamer_video::prelude::*;
use gstreamer_video::{VideoFormat, VideoFrameRef, VideoInfo};

use super::frame::{Layout, PixelEncoding};
use super::{CameraError, CameraSource, Frame, SourceDescription};
use scanrig_core::clock::TimeSource;

/// The pipeline to run and the name of its `appsink`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct GstConfig {
    /// A `gst-launch-1.0` description.
    pub launch: String,
    /// The `name=` of the pipeline's `appsink`; `sink` by convention.
    pub sink_name: String,
}

/// Samples the appsink may hold when the recorder is slow: beyond that upstream waits
/// (or a live source drops), so memory stays bounded.
const MAX_QUEUED_SAMPLES: u32 = 8;

/// A running pipeline, stopped on drop.
pub struct GstCamera {
    config: GstConfig,
    pipeline: gst::Pipeline,
    sink: AppSink,
    host: Arc<dyn TimeSource>,
    /// Host base minus pipeline clock, ns; sampled at the first frame.
    clock_to_host_ns: Option<i64>,
    delivered: u64,
}

impl std::fmt::Debug for GstCamera {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("GstCamera")
            .field("config", &self.config)
            .field("delivered", &self.delivered)
            .finish_non_exhaustive()
    }
}

impl GstCamera {
    /// Builds the pipeline and sets it playing.
    pub fn open(config: GstConfig, host: Arc<dyn TimeSource>) -> Result<Self, CameraError> {
        let camera = describe(&config).to_string();
        let config_error = |reason: String| CameraError::Config {
            camera: camera.clone(),
            reason,
        };
        gst::init().map_err(|e| config_error(format!("GStreamer does not start: {e}")))?;
        let pipeline = gst::parse::launch(&config.launch)
            .map_err(|e| config_error(format!("launch string does not parse: {e}")))?
            .downcast::<gst::Pipeline>()
            .map_err(|_| {
                config_error("the launch string is a single element, not a pipeline".into())
            })?;
        let sink = pipeline
            .by_name(&config.sink_name)
            .ok_or_else(|| config_error(format!("no element named {:?}", config.sink_name)))?
            .downcast::<AppSink>()
            .map_err(|_| {
                config_error(format!("element {:?} is not an appsink", config.sink_name))
            })?;
        if sink.max_buffers() == 0 {
            sink.set_max_buffers(MAX_QUEUED_SAMPLES);
        }
        let camera = Self {
            config,
            pipeline,
            sink,
            host,
            clock_to_host_ns: None,
            delivered: 0,
        };
        if camera.pipeline.set_state(gst::State::Playing).is_err() {
            return Err(camera.bus_error().unwrap_or_else(|| CameraError::Device {
                camera: camera.describe().to_string(),
                message: "the pipeline refused to play".into(),
            }));
        }
        Ok(camera)
    }

    /// The first error posted on the pipeline's bus, if any. A lost resource (device
    /// unplugged, stream gone) is [`CameraError::Disconnected`].
    fn bus_error(&self) -> Option<CameraError> {
        let bus = self.pipeline.bus()?;
        let message = bus.pop_filtered(&[gst::MessageType::Error])?;
        let gst::MessageView::Error(err) = message.view() else {
            return None;
        };
        let camera = self.describe().to_string();
        let from = err
            .src()
            .map(|s| s.path_string().to_string())
            .unwrap_or_default();
        let text = match err.debug() {
            Some(debug) => format!("{from}: {} ({debug})", err.error()),
            None => format!("{from}: {}", err.error()),
        };
        let lost = matches!(
            err.error().kind::<gst::ResourceError>(),
            Some(
                gst::ResourceError::NotFound
                    | gst::ResourceError::Read
                    | gst::ResourceError::OpenRead
                    | gst::ResourceError::OpenReadWrite
                    | gst::ResourceError::Busy
            )
        );
        Some(if lost {
            CameraError::Disconnected {
                camera,
                reason: text,
            }
        } else {
            CameraError::Device {
                camera,
                message: text,
            }
        })
    }

    /// Pipeline clock reading → host base, sampling the offset on first use.
    fn host_stamp_ns(&mut self, clock_ns: u64) -> Option<i64> {
        let offset_ns = match self.clock_to_host_ns {
            Some(offset_ns) => offset_ns,
            None => {
                let clock = self.pipeline.clock()?;
                let before_ns = self.host.now_ns();
                let clock_now_ns = i64::try_from(clock.time().nseconds()).ok()?;
                let after_ns = self.host.now_ns();
                let offset_ns = before_ns + (after_ns - before_ns) / 2 - clock_now_ns;
                self.clock_to_host_ns = Some(offset_ns);
                offset_ns
            }
        };
        Some(i64::try_from(clock_ns).ok()? + offset_ns)
    }

    fn frame_from_sample(&mut self, sample: &gst::Sample) -> Result<Frame, CameraError> {
        let camera = self.describe().to_string();
        let device_error = |message: String| CameraError::Device {
            camera: camera.clone(),
            message: format!("sample {}: {message}", self.delivered),
        };
        let caps = sample
            .caps()
            .ok_or_else(|| device_error("no caps".into()))?;
        let buffer = sample
            .buffer()
            .ok_or_else(|| device_error("no buffer".into()))?;
        let (layout, data) = pixels(caps, buffer).map_err(device_error)?;
        let running = sample
            .segment()
            .and_then(|s| s.downcast_ref::<gst::ClockTime>())
            .zip(buffer.pts())
            .and_then(|(segment, pts)| segment.to_running_time(pts));
        let clock_ns = running
            .zip(self.pipeline.base_time())
            .map(|(running, base)| (running + base).nseconds());
        let capture_stamp_ns = clock_ns
            .and_then(|ns| self.host_stamp_ns(ns))
            .unwrap_or_else(|| self.host.now_ns());
        let sequence = match buffer.offset() {
            gst::format::Buffers::OFFSET_NONE => self.delivered,
            offset => offset,
        };
        self.delivered += 1;
        Ok(Frame {
            width: layout.width,
            height: layout.height,
            encoding: layout.encoding,
            step: layout.row_bytes() as u32,
            data,
            capture_stamp_ns,
            device_stamp_ns: running.and_then(|r| i64::try_from(r.nseconds()).ok()),
            sequence,
        })
    }
}

/// The packed pixels of a buffer with `caps`, or why not.
fn pixels(caps: &gst::CapsRef, buffer: &gst::BufferRef) -> Result<(Layout, Vec<u8>), String> {
    let structure = caps.structure(0).ok_or("empty caps")?;
    if structure.name() == "video/x-bayer" {
        return bayer_pixels(structure, buffer);
    }
    let info = VideoInfo::from_caps(caps).map_err(|e| format!("caps {caps}: {e}"))?;
    let encoding = match info.format() {
        VideoFormat::Rgb => PixelEncoding::Rgb8,
        VideoFormat::Bgr => PixelEncoding::Bgr8,
        VideoFormat::Gray8 => PixelEncoding::Mono8,
        other => {
            return Err(format!(
                "format {other:?} is not RGB, BGR or GRAY8: put \
                 `videoconvert ! video/x-raw,format=RGB` before the appsink"
            ));
        }
    };
    let frame = VideoFrameRef::from_buffer_ref_readable(buffer, &info)
        .map_err(|e| format!("buffer does not map as {caps}: {e}"))?;
    let stride = frame.plane_stride().first().copied().unwrap_or(0);
    let layout = Layout {
        width: info.width(),
        height: info.height(),
        encoding,
        step_bytes: usize::try_from(stride).map_err(|_| format!("negative stride {stride}"))?,
    };
    let data = frame.plane_data(0).map_err(|e| e.to_string())?;
    let data = data
        .get(..layout.total_bytes().map_err(|e| e.to_string())?)
        .unwrap_or(data);
    layout.check(data.len()).map_err(|e| e.to_string())?;
    Ok((layout, layout.packed_data(data).into_owned()))
}

/// `video/x-bayer` buffers: one byte per photosite, rows padded to the buffer's size.
fn bayer_pixels(
    structure: &gst::StructureRef,
    buffer: &gst::BufferRef,
) -> Result<(Layout, Vec<u8>), String> {
    let field = |name: &str| {
        structure
            .get::<i32>(name)
            .ok()
            .and_then(|v| u32::try_from(v).ok())
            .ok_or(format!("bayer caps without a valid {name}"))
    };
    let (width, height) = (field("width")?, field("height")?);
    let pattern = structure.get::<&str>("format").map_err(|e| e.to_string())?;
    let encoding = PixelEncoding::from_ros_name(&format!("bayer_{pattern}8")).ok_or(format!(
        "bayer format {pattern:?} is not rggb, bggr, gbrg or grbg"
    ))?;
    let map = buffer.map_readable().map_err(|e| e.to_string())?;
    let step_bytes = map
        .len()
        .checked_div(height as usize)
        .ok_or("bayer caps with height 0")?;
    let layout = Layout {
        width,
        height,
        encoding,
        step_bytes,
    };
    let data = map
        .get(..layout.total_bytes().map_err(|e| e.to_string())?)
        .unwrap_or(&map);
    layout.check(data.len()).map_err(|e| e.to_string())?;
    Ok((layout, layout.packed_data(data).into_owned()))
}

impl CameraSource for GstCamera {
    fn next_frame(&mut self, timeout: Duration) -> Result<Option<Frame>, CameraError> {
        let timeout_ns = u64::try_from(timeout.as_nanos()).unwrap_or(u64::MAX);
        match self
            .sink
            .try_pull_sample(gst::ClockTime::from_nseconds(timeout_ns))
        {
            Some(sample) => self.frame_from_sample(&sample).map(Some),
            None => {
                if let Some(err) = self.bus_error() {
                    return Err(err);
                }
                if self.sink.is_eos() {
                    return Err(CameraError::Ended {
                        camera: self.describe().to_string(),
                    });
                }
                Ok(None)
            }
        }
    }

    fn describe(&self) -> SourceDescription {
        describe(&self.config)
    }
}

impl Drop for GstCamera {
    fn drop(&mut self) {
        // Stopping releases the devices; a failure here has nobody left to tell.
        let _ = self.pipeline.set_state(gst::State::Null);
    }
}

fn describe(config: &GstConfig) -> SourceDescription {
    SourceDescription {
        kind: "gstreamer",
        location: config.launch.clone(),
        model: None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use scanrig_core::clock::HostClock;

    fn open(launch: &str) -> Result<GstCamera, CameraError> {
        GstCamera::open(
            GstConfig {
                launch: launch.into(),
                sink_name: "sink".into(),
            },
            Arc::new(HostClock::start()),
        )
    }

    /// All frames until the end of stream.
    fn drain(camera: &mut GstCamera) -> Vec<Frame> {
        let mut frames = Vec::new();
        loop {
            match camera.next_frame(Duration::from_secs(5)) {
                Ok(Some(frame)) => frames.push(frame),
                Ok(None) => panic!("no frame within 5 s"),
                Err(CameraError::Ended { .. }) => return frames,
                Err(e) => panic!("{e}"),
            }
        }
    }

    #[test]
    fn videotestsrc_gives_the_frames_it_was_asked_for() {
        let mut camera = open(
            "videotestsrc num-buffers=30 ! \
             video/x-raw,format=RGB,width=320,height=240,framerate=60/1 ! appsink name=sink",
        )
        .unwrap();
        let host_before_ns = HostClock::start().now_ns();
        let frames = drain(&mut camera);
        assert_eq!(frames.len(), 30);
        for (i, frame) in frames.iter().enumerate() {
            assert_eq!((frame.width, frame.height), (320, 240));
            assert_eq!(frame.encoding, PixelEncoding::Rgb8);
            assert_eq!(frame.step, 960);
            frame.check_layout().unwrap();
            assert_eq!(frame.sequence, i as u64);
            // 60 fps: running time i/60 s.
            assert_eq!(frame.device_stamp_ns, Some(i as i64 * 1_000_000_000 / 60));
        }
        for pair in frames.windows(2) {
            assert!(pair[1].capture_stamp_ns > pair[0].capture_stamp_ns);
        }
        // On the host base: near now, not near zero.
        let first_ns = frames[0].capture_stamp_ns;
        assert!(
            (first_ns - host_before_ns).abs() < 5_000_000_000,
            "{first_ns}"
        );
    }

    #[test]
    fn grey_and_bayer_caps_keep_their_encoding() {
        let cases = [
            (
                "video/x-raw,format=GRAY8,width=33,height=8",
                PixelEncoding::Mono8,
                33,
            ),
            (
                "video/x-raw,format=BGR,width=33,height=8",
                PixelEncoding::Bgr8,
                99,
            ),
            (
                "video/x-bayer,format=grbg,width=32,height=8",
                PixelEncoding::BayerGrbg8,
                32,
            ),
        ];
        for (caps, encoding, step) in cases {
            let launch = format!("videotestsrc num-buffers=2 ! {caps} ! appsink name=sink");
            let frames = drain(&mut open(&launch).unwrap());
            assert_eq!(frames.len(), 2, "{caps}");
            assert_eq!(frames[0].encoding, encoding, "{caps}");
            assert_eq!(frames[0].step, step, "{caps}");
            frames[0].check_layout().unwrap();
        }
    }

    #[test]
    fn bad_pipelines_are_refused_clearly() {
        let err = open("videotestsrc ! ! appsink name=sink").unwrap_err();
        assert!(err.to_string().contains("does not parse"), "{err}");
        let err = open("videotestsrc ! appsink name=other").unwrap_err();
        assert!(
            err.to_string().contains("no element named \"sink\""),
            "{err}"
        );
        let err = open("videotestsrc ! fakesink name=sink").unwrap_err();
        assert!(err.to_string().contains("not an appsink"), "{err}");
        let mut camera =
            open("videotestsrc num-buffers=1 ! video/x-raw,format=I420 ! appsink name=sink")
                .unwrap();
        let err = camera.next_frame(Duration::from_secs(5)).unwrap_err();
        assert!(err.to_string().contains("videoconvert"), "{err}");
    }
}
