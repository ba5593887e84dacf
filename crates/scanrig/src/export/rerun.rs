//! The rerun recording (`scan.rrd`, or a live viewer with `--spawn` / `--connect`).
//!
//! rerun places entities by their path: a transform logged on `a/b` is the pose of `b` in
//! `a` (parent←child, like a `/tf` entry), and everything below `a/b` is drawn in `b`'s frame.
//! The layout mirrors the rig's frames:
//!
//! ```text
//! rig                     static  ViewCoordinates FLU (x forward, y left, z up: REP 103)
//! ├── points              sweep   Points3D, rig frame, coloured when fused
//! └── camera              static  Transform3D T_rig←cam; Pinhole K, resolution, RDF (optical)
//!     ├── image           frame   Image (rgb8 / mono8), the rectified image
//!     └── depth           sweep   DepthImage, metres (meter = 1), 0 where unknown
//! plots
//! ├── servo/tilt_rad      sample  Scalars: the servo's tilt angle
//! └── clock/DEVICE/residual_ms    Scalars: device→host clock fit residuals
//! ```
//!
//! Time-varying data sits on one timeline, `sensor`, a timestamp taken from the host-base
//! nanoseconds the data carries (`header.stamp`), so the viewer's clock shows the recording's
//! wall time. Static entries (`rig`, `rig/camera`) hold for all times. rerun's automatic
//! `log_time` (when the SDK was called) is switched off: it would be the processing time.

use std::path::PathBuf;

use rerun::{RecordingStream, RecordingStreamBuilder};

use super::cloud::NO_COLOUR;
use super::{DepthView, ExportError, SweepCloud};
use scanrig_core::rig::{CameraModel, RigToCamera};
use scanrig_log::msg::sensor_msgs::Image;

/// The one timeline of a scanrig recording.
pub const TIMELINE: &str = "sensor";
/// The application id viewers group scanrig recordings by.
pub const APPLICATION_ID: &str = "scanrig";

/// Where the recording goes.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum RerunTarget {
    /// An .rrd file (its footer is written by [`RerunExporter::finish`]).
    File(PathBuf),
    /// A viewer started from the `rerun` executable on `PATH` (`--spawn`).
    Spawn,
    /// A running viewer (`--connect ADDR`): `HOST:PORT`, or a full
    /// `rerun+http://HOST:PORT/proxy` URL.
    Connect(String),
}

impl RerunTarget {
    /// The gRPC proxy URL of a [`RerunTarget::Connect`] address.
    fn connect_url(addr: &str) -> String {
        if addr.contains("://") {
            addr.to_string()
        } else {
            format!("rerun+http://{addr}/proxy")
        }
    }
}

impl std::fmt::Display for RerunTarget {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            RerunTarget::File(path) => write!(f, "{}", path.display()),
            RerunTarget::Spawn => f.write_str("spawned viewer"),
            RerunTarget::Connect(addr) => f.write_str(&RerunTarget::connect_url(addr)),
        }
    }
}

/// How the viewer draws returns without colour.
const UNCOLOURED_GREY: [u8; 3] = [128, 128, 128];

/// Entity paths; see the module docs.
pub mod entity {
    pub const RIG: &str = "rig";
    pub const POINTS: &str = "rig/points";
    pub const CAMERA: &str = "rig/camera";
    pub const IMAGE: &str = "rig/camera/image";
    pub const DEPTH: &str = "rig/camera/depth";
    pub const TILT: &str = "plots/servo/tilt_rad";

    /// The residual series of one device's clock fit (`urg`, `camera`).
    pub fn clock_residual(device: &str) -> String {
        format!("plots/clock/{device}/residual_ms")
    }
}

/// Writes scanrig's processed data into a rerun recording; see the module docs.
///
/// Times are set per call on the calling thread (rerun keeps the current time per thread),
/// so one exporter is used from one thread.
pub struct RerunExporter {
    stream: RecordingStream,
    target: RerunTarget,
}

impl RerunExporter {
    /// Opens the recording: creates the file, spawns a viewer, or connects to one.
    pub fn open(target: RerunTarget) -> Result<Self, ExportError> {
        let builder = RecordingStreamBuilder::new(APPLICATION_ID);
        let stream = match &target {
            RerunTarget::File(path) => builder.save(path),
            RerunTarget::Spawn => builder.spawn(),
            RerunTarget::Connect(addr) => builder.connect_grpc_opts(RerunTarget::connect_url(addr)),
        };
        let stream = stream.map_err(|e| rerun_error(&target, e))?;
        // rerun adds a `log_time` timeline (when the SDK was called) by default; for offline
        // processing that is the time the job ran, a second clock that would only mislead.
        stream.set_log_time_enabled(false);
        let exporter = RerunExporter { stream, target };
        exporter.log_static(entity::RIG, &rerun::ViewCoordinates::FLU())?;
        Ok(exporter)
    }

    /// The camera's static entries: its pose in the rig (T_rig←cam, from the extrinsics
    /// T_cam←rig) and its pinhole (K, resolution, optical axes). The images logged later are
    /// rectified, so K without distortion describes them.
    pub fn log_camera(
        &self,
        model: &CameraModel,
        camera_from_rig: &RigToCamera,
    ) -> Result<(), ExportError> {
        let rig_from_camera = camera_from_rig.inverse();
        let transform = rerun::Transform3D::from_translation_rotation(
            rig_from_camera.translation_m.map(|v| v as f32),
            rerun::Quaternion::from_xyzw(rig_from_camera.rotation_xyzw.map(|v| v as f32)),
        );
        self.log_static(entity::CAMERA, &transform)?;
        let projection =
            rerun::components::PinholeProjection::from_focal_length_and_principal_point(
                [model.fx as f32, model.fy as f32],
                [model.cx as f32, model.cy as f32],
            );
        let pinhole = rerun::Pinhole::new(projection)
            .with_resolution([model.width as f32, model.height as f32])
            .with_camera_xyz(rerun::components::ViewCoordinates::RDF);
        self.log_static(entity::CAMERA, &pinhole)
    }

    /// One rectified camera image (`rgb8` or `mono8`) at its `header.stamp`.
    pub fn log_image(&self, image: &Image) -> Result<(), ExportError> {
        let channels = match image.encoding.as_str() {
            "rgb8" => 3,
            "mono8" => 1,
            other => {
                return Err(ExportError::ImageEncoding {
                    encoding: other.to_string(),
                    expected: "rgb8, mono8",
                });
            }
        };
        let pixels = packed_rows(image, channels)?;
        let resolution = [image.width, image.height];
        let archetype = if channels == 3 {
            rerun::Image::from_rgb24(pixels, resolution)
        } else {
            rerun::Image::from_l8(pixels, resolution)
        };
        self.set_time(image.header.stamp.as_nanos());
        self.log(entity::IMAGE, &archetype)
    }

    /// A depth map aligned to the image, at `stamp_ns`. NaN becomes 0, rerun's "no depth".
    pub fn log_depth(&self, stamp_ns: i64, depth: &DepthView) -> Result<(), ExportError> {
        let bytes: Vec<u8> = depth
            .depth_m()
            .iter()
            .flat_map(|&d| if d.is_finite() { d } else { 0.0 }.to_le_bytes())
            .collect();
        let image = rerun::DepthImage::from_data_type_and_bytes(
            bytes,
            [depth.width(), depth.height()],
            rerun::ChannelDatatype::F32,
        )
        .with_meter(1.0);
        self.set_time(stamp_ns);
        self.log(entity::DEPTH, &image)
    }

    /// A sweep's returns in the rig frame, at the sweep's first ray; coloured when fused.
    /// Returns without colour ([`NO_COLOUR`]) are drawn grey: black would vanish against the
    /// viewer's dark background.
    pub fn log_sweep(&self, cloud: &SweepCloud) -> Result<(), ExportError> {
        let mut points = rerun::Points3D::new(cloud.returns().map(|c| c.point_m));
        if cloud.rgb().is_some() {
            points = points.with_colors(cloud.returns().filter_map(|c| c.rgb).map(|rgb| {
                let [r, g, b] = if rgb == NO_COLOUR {
                    UNCOLOURED_GREY
                } else {
                    rgb
                };
                rerun::Color::from_rgb(r, g, b)
            }));
        }
        self.set_time(cloud.sweep().start_ns().unwrap_or_default());
        self.log(entity::POINTS, &points)
    }

    /// The servo's tilt angle at `stamp_ns`.
    pub fn log_tilt(&self, stamp_ns: i64, tilt_rad: f64) -> Result<(), ExportError> {
        self.set_time(stamp_ns);
        self.log(entity::TILT, &rerun::Scalars::single(tilt_rad))
    }

    /// A clock fit residual of `device` (`urg`, `camera`) at `stamp_ns`, plotted in ms.
    pub fn log_clock_residual(
        &self,
        device: &str,
        stamp_ns: i64,
        residual_s: f64,
    ) -> Result<(), ExportError> {
        self.set_time(stamp_ns);
        self.log(
            entity::clock_residual(device),
            &rerun::Scalars::single(residual_s * 1e3),
        )
    }

    /// Flushes everything to the file or viewer and closes the stream (an .rrd file gets its
    /// footer here). Dropping the exporter without this also closes it, but hides errors.
    pub fn finish(self) -> Result<(), ExportError> {
        self.stream
            .flush_blocking()
            .map_err(|e| rerun_error(&self.target, e))
    }

    fn set_time(&self, stamp_ns: i64) {
        self.stream
            .set_timestamp_nanos_since_epoch(TIMELINE, stamp_ns);
    }

    fn log(
        &self,
        path: impl Into<rerun::EntityPath>,
        archetype: &impl rerun::AsComponents,
    ) -> Result<(), ExportError> {
        self.stream
            .log(path, archetype)
            .map_err(|e| rerun_error(&self.target, e))
    }

    fn log_static(
        &self,
        path: &str,
        archetype: &impl rerun::AsComponents,
    ) -> Result<(), ExportError> {
        self.stream
            .log_static(path, archetype)
            .map_err(|e| rerun_error(&self.target, e))
    }
}

fn rerun_error(
    target: &RerunTarget,
    source: impl std::error::Error + Send + Sync + 'static,
) -> ExportError {
    ExportError::Rerun {
        target: target.to_string(),
        source: Box::new(source),
    }
}

/// The image's pixels without row padding (`step` may exceed `width × channels`).
fn packed_rows(image: &Image, channels: usize) -> Result<Vec<u8>, ExportError> {
    let row = image.width as usize * channels;
    let step = image.step as usize;
    let height = image.height as usize;
    let what = || {
        format!(
            "{}x{} {} image (step {step})",
            image.width, image.height, image.encoding
        )
    };
    if step < row {
        return Err(ExportError::Shape {
            what: what(),
            unit: "bytes per row",
            expected: row,
            found: step,
        });
    }
    let needed = step * height.saturating_sub(1) + row;
    if height > 0 && image.data.len() < needed {
        return Err(ExportError::Shape {
            what: what(),
            unit: "bytes",
            expected: needed,
            found: image.data.len(),
        });
    }
    Ok(image
        .data
        .chunks(step.max(1))
        .take(height)
        .flat_map(|r| &r[..row.min(r.len())])
        .copied()
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;
    use scanrig_log::msg::std_msgs::Header;

    fn image(encoding: &str, width: u32, height: u32, step: u32, data: Vec<u8>) -> Image {
        Image {
            header: Header::new(0, "camera_optical"),
            height,
            width,
            encoding: encoding.into(),
            is_bigendian: 0,
            step,
            data,
        }
    }

    #[test]
    fn row_padding_is_dropped() {
        let padded = image("rgb8", 1, 2, 4, vec![1, 2, 3, 0, 4, 5, 6]);
        assert_eq!(packed_rows(&padded, 3).unwrap(), [1, 2, 3, 4, 5, 6]);
    }

    #[test]
    fn short_images_are_refused() {
        let short = image("mono8", 2, 2, 2, vec![1, 2, 3]);
        let e = packed_rows(&short, 1).expect_err("short");
        assert_eq!(
            e.to_string(),
            "2x2 mono8 image (step 2): 3 bytes, expected 4"
        );
        let narrow = image("rgb8", 2, 1, 5, vec![0; 6]);
        assert!(packed_rows(&narrow, 3).is_err());
    }

    #[test]
    fn connect_addresses_become_proxy_urls() {
        let t = RerunTarget::Connect("10.0.0.2:9876".into());
        assert_eq!(t.to_string(), "rerun+http://10.0.0.2:9876/proxy");
        let t = RerunTarget::Connect("rerun+http://h:1/proxy".into());
        assert_eq!(t.to_string(), "rerun+http://h:1/proxy");
    }
}
