//! Everything `process` writes, sweep by sweep: `processed.mcap`, `scan.rrd` (and a live
//! viewer), `ply/`, and with their flags `pcd/` and `depth/`.

use std::path::{Path, PathBuf};

use crate::export::{self, DepthView, SweepCloud};
use crate::fuse::DepthMap;
use scanrig_core::contract::{frames, metadata, processed_topics as topics};
use scanrig_core::rig::{Calibration, CameraModel};
use scanrig_log::msg::sensor_msgs::{CameraInfo, Image, PointCloud2};
use scanrig_log::msg::std_msgs::Header;
use scanrig_log::msg::tf2_msgs::TfMessage;
use scanrig_log::{Channel, ChunkCompression, LogWriter, MessageTimes, WriterOptions};
use scanrig_sweep::Sweep;

use super::ProcessError;
use super::provenance::Provenance;

/// The processed file's writer: zstd level 1, not the recorder's 3, for every channel. Its
/// clouds, images and depth maps are made again from the raw file at will, and level 3
/// spends most of the writer's time compressing them (level 1: a few per cent larger, about
/// four times as fast); LZ4, as fast here, leaves them a fifth to a third larger: floats and
/// rendered pixels hold few repeats (measured per channel by `benches/process.rs`).
fn processed_writer_options() -> WriterOptions {
    WriterOptions {
        compression: ChunkCompression::Zstd(1),
        ..WriterOptions::default()
    }
}

/// The processed recording's name inside OUT_DIR.
pub const PROCESSED_FILE: &str = "processed.mcap";

/// Where each output goes inside OUT_DIR.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize)]
pub struct OutputPaths {
    pub processed: PathBuf,
    /// `scan.rrd`; `None` in a build without the `rerun` feature.
    pub rrd: Option<PathBuf>,
    pub ply: PathBuf,
    pub pcd: Option<PathBuf>,
    pub depth: Option<PathBuf>,
}

impl OutputPaths {
    /// The layout of DESIGN.md under `dir`.
    pub fn new(dir: &Path, pcd: bool, depth_png: bool) -> Self {
        OutputPaths {
            processed: dir.join(PROCESSED_FILE),
            rrd: cfg!(feature = "rerun").then(|| dir.join("scan.rrd")),
            ply: dir.join("ply"),
            pcd: pcd.then(|| dir.join("pcd")),
            depth: depth_png.then(|| dir.join("depth")),
        }
    }

    /// Every path this run would write, so none is overwritten by accident.
    fn existing(&self) -> Option<&Path> {
        [Some(&self.processed), self.rrd.as_ref(), Some(&self.ply)]
            .into_iter()
            .flatten()
            .chain(self.pcd.iter())
            .chain(self.depth.iter())
            .map(PathBuf::as_path)
            .find(|p| p.exists())
    }
}

/// One sweep and what fusion made of it, ready to write.
#[derive(Debug)]
pub struct ProcessedSweep {
    pub sweep: Sweep,
    /// Per-cell colours as stored ([`export::stored_colours`]), when fused.
    pub colours: Option<Vec<[u8; 3]>>,
    /// The camera frame used, its capture stamp, rectified (or raw under the paper model).
    pub image: Option<(i64, image::RgbImage)>,
    /// The dense depth map aligned to `image`.
    pub depth: Option<DepthMap>,
}

/// The open outputs.
pub struct Outputs {
    paths: OutputPaths,
    writer: LogWriter,
    points: Channel<PointCloud2>,
    depth: Channel<Image>,
    image: Channel<Image>,
    camera_info: Channel<CameraInfo>,
    tf_static: Channel<TfMessage>,
    tf: Channel<TfMessage>,
    /// The camera model `image` and `depth` follow (rectified: no distortion); `None` under
    /// the paper model, which has no pinhole to describe them.
    image_camera: Option<CameraModel>,
    #[cfg(feature = "rerun")]
    rerun: Vec<export::RerunExporter>,
    tf_static_written: bool,
}

impl Outputs {
    /// Creates the folders and files, attaches the calibration, and opens the rerun targets
    /// (`scan.rrd` plus `live`, when given). The provenance is written by
    /// [`Outputs::finish`], once the inputs' hashes are known.
    pub fn create(
        paths: OutputPaths,
        // Only the rerun targets show the calibrated camera.
        #[cfg_attr(not(feature = "rerun"), allow(unused_variables))] calibration: &Calibration,
        calibration_bytes: &[u8],
        image_camera: Option<CameraModel>,
        #[cfg(feature = "rerun")] live: Option<export::RerunTarget>,
    ) -> Result<Self, ProcessError> {
        if let Some(path) = paths.existing() {
            return Err(ProcessError::OutputExists {
                path: path.to_path_buf(),
            });
        }
        for dir in [Some(&paths.ply), paths.pcd.as_ref(), paths.depth.as_ref()]
            .into_iter()
            .flatten()
        {
            std::fs::create_dir_all(dir).map_err(|source| ProcessError::Io {
                path: dir.clone(),
                source,
            })?;
        }
        let writer = LogWriter::create(&paths.processed, processed_writer_options())?;
        writer.attach("calibration.toml", "application/toml", 0, calibration_bytes)?;
        #[cfg(feature = "rerun")]
        let rerun = {
            let mut targets: Vec<export::RerunTarget> = paths
                .rrd
                .iter()
                .cloned()
                .map(export::RerunTarget::File)
                .collect();
            targets.extend(live);
            let mut exporters = Vec::with_capacity(targets.len());
            for target in targets {
                let exporter = export::RerunExporter::open(target)?;
                if let Some(camera) = &image_camera {
                    exporter.log_camera(camera, &calibration.camera_from_rig)?;
                }
                exporters.push(exporter);
            }
            exporters
        };
        Ok(Outputs {
            points: writer.add_channel(topics::POINTS)?,
            depth: writer.add_channel(topics::DEPTH)?,
            image: writer.add_channel(topics::IMAGE_RECT)?,
            camera_info: writer.add_channel(topics::CAMERA_INFO)?,
            tf_static: writer.add_channel(topics::TF_STATIC)?,
            tf: writer.add_channel(topics::TF)?,
            writer,
            paths,
            image_camera,
            #[cfg(feature = "rerun")]
            rerun,
            tf_static_written: false,
        })
    }

    /// What the workers encode each sweep with: where its files go and the images' camera.
    pub fn encoder(&self) -> SweepEncoder {
        SweepEncoder {
            paths: self.paths.clone(),
            image_camera: self.image_camera,
        }
    }

    /// Writes one sweep's messages, `encoded` from `processed` by [`SweepEncoder::encode`],
    /// into `processed.mcap` (and the rerun targets); the first sweep also writes the rig →
    /// camera transform, stamped at its start.
    pub fn write_sweep(
        &mut self,
        #[cfg_attr(not(feature = "rerun"), allow(unused_variables))] processed: &ProcessedSweep,
        encoded: &EncodedSweep,
        camera_from_rig: &scanrig_core::rig::RigToCamera,
    ) -> Result<(), ProcessError> {
        if !self.tf_static_written {
            let msg = TfMessage {
                transforms: vec![scanrig_log::msg::transforms::rig_to_camera(
                    camera_from_rig,
                    encoded.start_ns,
                )],
            };
            self.writer
                .write(self.tf_static, times(encoded.start_ns), &msg)?;
            self.tf_static_written = true;
        }
        for message in &encoded.messages {
            let channel = match message.topic {
                Topic::Tf => self.tf.id(),
                Topic::Points => self.points.id(),
                Topic::CameraInfo => self.camera_info.id(),
                Topic::Image => self.image.id(),
                Topic::Depth => self.depth.id(),
            };
            self.writer
                .write_raw(channel, None, message.times, &message.data)?;
        }
        #[cfg(feature = "rerun")]
        self.log_rerun(processed)?;
        Ok(())
    }

    /// Shows one sweep, its image and depth map in the rerun targets.
    #[cfg(feature = "rerun")]
    fn log_rerun(&self, processed: &ProcessedSweep) -> Result<(), ProcessError> {
        if self.rerun.is_empty() {
            return Ok(());
        }
        let cloud = SweepCloud::new(&processed.sweep.cloud, processed.colours.as_deref())?;
        if let Some((stamp_ns, rgb)) = &processed.image {
            let image = rgb_message(*stamp_ns, rgb);
            for rerun in &self.rerun {
                rerun.log_image(&image)?;
            }
            if let Some(depth) = &processed.depth {
                let view = DepthView::new(depth.width, depth.height, &depth.depth_m)?;
                for rerun in &self.rerun {
                    rerun.log_depth(*stamp_ns, &view)?;
                }
            }
        }
        for rerun in &self.rerun {
            rerun.log_sweep(&cloud)?;
        }
        Ok(())
    }

    /// The time series of the viewer: the servo's tilt and the scan clock's residuals.
    #[cfg_attr(not(feature = "rerun"), allow(unused_variables))]
    pub fn write_series(
        &self,
        tilts: &[(i64, f64)],
        clock_residuals: &[(i64, f64)],
    ) -> Result<(), ProcessError> {
        #[cfg(feature = "rerun")]
        for rerun in &self.rerun {
            for &(stamp_ns, tilt_rad) in tilts {
                rerun.log_tilt(stamp_ns, tilt_rad)?;
            }
            for &(stamp_ns, residual_s) in clock_residuals {
                rerun.log_clock_residual("urg", stamp_ns, residual_s)?;
            }
        }
        Ok(())
    }

    /// Finalises the MCAP (summary, index) and the rerun recordings.
    pub fn finish(self, provenance: &Provenance) -> Result<OutputPaths, ProcessError> {
        self.writer
            .write_metadata(metadata::PROVENANCE, provenance.entries())?;
        self.writer.finish()?;
        #[cfg(feature = "rerun")]
        for rerun in self.rerun {
            rerun.finish()?;
        }
        Ok(self.paths)
    }
}

/// What a sweep's outputs are encoded with; each worker encodes the sweeps it built, so the
/// writer thread is left only the writing.
#[derive(Debug, Clone)]
pub struct SweepEncoder {
    paths: OutputPaths,
    /// As [`Outputs`] holds it.
    image_camera: Option<CameraModel>,
}

/// The `processed.mcap` channels a sweep writes to.
#[derive(Debug, Clone, Copy)]
enum Topic {
    Tf,
    Points,
    CameraInfo,
    Image,
    Depth,
}

impl Topic {
    /// Its name in `processed.mcap`.
    fn name(self) -> &'static str {
        match self {
            Topic::Tf => topics::TF,
            Topic::Points => topics::POINTS,
            Topic::CameraInfo => topics::CAMERA_INFO,
            Topic::Image => topics::IMAGE_RECT,
            Topic::Depth => topics::DEPTH,
        }
    }
}

/// One message, encoded.
#[derive(Debug)]
struct EncodedMessage {
    topic: Topic,
    times: MessageTimes,
    data: Vec<u8>,
}

impl EncodedMessage {
    /// `msg` on `topic` at `stamp_ns` as CDR, or what could not be encoded on which topic.
    fn new<T: scanrig_log::msg::RosMessage>(
        topic: Topic,
        stamp_ns: i64,
        msg: &T,
    ) -> Result<Self, ProcessError> {
        let data = scanrig_log::msg::encode(msg).map_err(|source| ProcessError::Encode {
            topic: topic.name(),
            source,
        })?;
        Ok(EncodedMessage {
            topic,
            times: times(stamp_ns),
            data,
        })
    }
}

/// One sweep's `processed.mcap` messages, encoded, in the order they are written.
#[derive(Debug)]
pub struct EncodedSweep {
    /// The sweep's first ray (host-base ns).
    start_ns: i64,
    messages: Vec<EncodedMessage>,
}

impl SweepEncoder {
    /// Encodes `processed`'s messages — `/tf` at each row, the cloud, and with a frame its
    /// camera info, rectified image and depth map — and writes the sweep's own files (PLY,
    /// and with their flags PCD and the depth PNG), which no other sweep's order concerns.
    pub fn encode(&self, processed: &ProcessedSweep) -> Result<EncodedSweep, ProcessError> {
        let sweep = &processed.sweep;
        let cloud = SweepCloud::new(&sweep.cloud, processed.colours.as_deref())?;
        let start_ns = sweep.cloud.start_ns().unwrap_or_default();
        let mut messages = Vec::with_capacity(sweep.scan_poses.len() + 4);
        for (&stamp_ns, pose) in sweep.cloud.scan_stamps_ns.iter().zip(&sweep.scan_poses) {
            if let Some(rig_from_laser) = pose {
                let msg = TfMessage {
                    transforms: vec![scanrig_log::msg::transforms::transform_stamped(
                        rig_from_laser,
                        stamp_ns,
                        frames::RIG,
                        frames::LASER,
                    )],
                };
                messages.push(EncodedMessage::new(Topic::Tf, stamp_ns, &msg)?);
            }
        }
        let points = export::pointcloud2::to_point_cloud2(&cloud)?;
        messages.push(EncodedMessage::new(Topic::Points, start_ns, &points)?);
        let name = format!("sweep_{:04}", sweep.cloud.index);
        export::write_ply(&self.paths.ply.join(format!("{name}.ply")), &cloud)?;
        if let Some(dir) = &self.paths.pcd {
            export::write_pcd(&dir.join(format!("{name}.pcd")), &cloud)?;
        }
        if let Some((stamp_ns, rgb)) = &processed.image {
            let stamp_ns = *stamp_ns;
            if let Some(camera) = &self.image_camera {
                let info = export::camera_info(camera, stamp_ns);
                messages.push(EncodedMessage::new(Topic::CameraInfo, stamp_ns, &info)?);
            }
            let image = rgb_message(stamp_ns, rgb);
            messages.push(EncodedMessage::new(Topic::Image, stamp_ns, &image)?);
            if let Some(depth) = &processed.depth {
                let view = DepthView::new(depth.width, depth.height, &depth.depth_m)?;
                let msg = view.to_image_msg(stamp_ns);
                messages.push(EncodedMessage::new(Topic::Depth, stamp_ns, &msg)?);
                if let Some(dir) = &self.paths.depth {
                    export::write_depth_png(&dir.join(format!("{name}.png")), &view)?;
                }
            }
        }
        Ok(EncodedSweep { start_ns, messages })
    }
}

fn times(stamp_ns: i64) -> MessageTimes {
    let ns = stamp_ns.max(0) as u64;
    MessageTimes {
        log_time_ns: ns,
        publish_time_ns: ns,
    }
}

/// `sensor_msgs/Image` `rgb8` of a packed RGB image, frame `camera_optical`.
fn rgb_message(stamp_ns: i64, rgb: &image::RgbImage) -> Image {
    Image {
        header: Header::new(stamp_ns, scanrig_core::contract::frames::CAMERA_OPTICAL),
        height: rgb.height(),
        width: rgb.width(),
        encoding: "rgb8".into(),
        is_bigendian: 0,
        step: 3 * rgb.width(),
        data: rgb.as_raw().clone(),
    }
}
