//! The whole command tree of the data contract, as clap derive types.

use std::path::PathBuf;

use clap::{Args, Parser, Subcommand};

pub use super::batch::BatchCommand;
pub use super::calibrate::CalibrateCommand;
pub use super::catalog::CatalogArgs;
pub use super::dataset::DatasetCommand;

/// Record and reprocess a nodding 2D laser + camera 3D scanning rig.
#[derive(Debug, Parser)]
#[command(name = "scanrig", version, about, propagate_version = true)]
pub struct Cli {
    /// More log output (-v info, -vv debug); RUST_LOG overrides.
    #[arg(short, long, global = true, action = clap::ArgAction::Count)]
    pub verbose: u8,
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Whole pipeline on the virtual rig into recordings/demo/.
    Demo,
    /// Run the virtual rig (URG + Maestro on pseudo-terminals, camera on a socket).
    Sim(SimArgs),
    /// Record the rig into MCAP; Ctrl-C finalises the file.
    Record(RecordArgs),
    /// Topics, counts, rates, gaps, drops, metadata and attachments of recordings.
    Info(InfoArgs),
    /// Salvage a recording cut short (exit 0 nothing lost, 3 something lost, 1 nothing read).
    Recover(RecoverArgs),
    /// Estimate intrinsics, extrinsics or scanner mechanics into a calibration file.
    #[command(subcommand)]
    Calibrate(CalibrateCommand),
    /// Rebuild sweeps, fuse with the camera and write processed outputs.
    Process(ProcessArgs),
    /// Cut and merge recordings: a time window, some topics, rotated parts into one file.
    Filter(FilterArgs),
    /// Dataset folders: create (manifest, card, previews), verify, push, pull.
    #[command(subcommand)]
    Dataset(DatasetCommand),
    /// One row per dataset and loose recording under local folders or s3:// prefixes.
    Catalog(CatalogArgs),
    /// Reprocess many recordings: resumable, idempotent, one failure never stops the rest;
    /// or plan the same work for another scheduler (tools/ray).
    #[command(subcommand)]
    Batch(BatchCommand),
    /// Bring-up of a URG in the field.
    #[command(subcommand)]
    Urg(UrgCommand),
}

#[derive(Debug, Args)]
pub struct SimArgs {
    /// Print the device paths (and, at exit, what each emulator sent) as JSON.
    #[arg(long, global = true)]
    pub json: bool,
    /// The scene: a built-in one, `calibration-area` (the default) or `room-corner` (for
    /// scanner calibration), or a scene file (TOML, see the sim::scene docs).
    #[arg(long)]
    pub scene: Option<PathBuf>,
    /// Seed of every random process (noise, faults).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Switch off every imperfection: noise, quantisation, mixed pixels, servo lag, deadband.
    #[arg(long)]
    pub ideal: bool,
    /// Write the ground truth into this folder: calibration.toml (the true calibration) and
    /// scene_truth.toml (surfaces, box corners, checkerboard corners).
    #[arg(long, value_name = "DIR")]
    pub truth: Option<PathBuf>,
    /// Inject faults on the URG line: flipped, dropped and garbage bytes, delayed replies.
    #[arg(long)]
    pub faults: bool,
    /// Unplug a device (urg or maestro) AT seconds after start FOR seconds; repeatable.
    #[arg(long, value_name = "DEVICE:AT:FOR")]
    pub unplug: Vec<String>,
    #[command(subcommand)]
    pub device: Option<SimDevice>,
}

#[derive(Debug, Subcommand)]
pub enum SimDevice {
    /// The URG emulator alone.
    Urg {
        /// Serve SCIP over TCP (as Ethernet URGs do) instead of a pseudo-terminal.
        #[arg(long, value_name = "HOST:PORT")]
        tcp: Option<String>,
        /// The sensor model to emulate: ubg-04lx-f01 (the rig's), urg-04lx or utm-30lx.
        #[arg(long, default_value = "ubg-04lx-f01", value_name = "MODEL")]
        profile: String,
    },
    /// The servo controller emulator alone.
    Maestro,
    /// One rendered frame (PNG) and one sweep (PLY) of the scene.
    Snapshot {
        /// Folder the PNG and the PLY are written into.
        #[arg(long, default_value = ".", value_name = "DIR")]
        out: PathBuf,
    },
}

#[derive(Debug, Args)]
pub struct RecordArgs {
    /// Rig configuration (see tools/rig.example.toml).
    #[arg(short, long)]
    pub config: PathBuf,
    /// Output file; with rotation, OUT_0001.mcap, OUT_0002.mcap, …
    #[arg(short, long)]
    pub output: PathBuf,
    /// Operator note stored in the recording's metadata.
    #[arg(long)]
    pub note: Option<String>,
    /// Stop after this many seconds.
    #[arg(long)]
    pub duration: Option<f64>,
    /// Stop after this many sweeps.
    #[arg(long)]
    pub sweeps: Option<u32>,
    /// Show the recording live in rerun: `spawn` (start a viewer), `HOST:PORT` (a running
    /// viewer), or `FILE.rrd`.
    #[arg(long, value_name = "spawn|HOST:PORT|FILE.rrd")]
    pub live: Option<String>,
}

#[derive(Debug, Args)]
pub struct InfoArgs {
    /// Recordings: MCAP files, rosbag2 folders (a directory with metadata.yaml), or
    /// s3://BUCKET/KEY URLs (reported from their summary alone).
    #[arg(required = true)]
    pub files: Vec<PathBuf>,
    #[command(flatten)]
    pub endpoint: crate::cli::dataset::EndpointArgs,
    /// Print a JSON array, one object per file.
    #[arg(long)]
    pub json: bool,
}

#[derive(Debug, Args)]
pub struct RecoverArgs {
    /// The damaged recording (never modified).
    pub input: PathBuf,
    /// The new file (must not exist).
    #[arg(short, long)]
    pub output: PathBuf,
    /// Print the report as JSON.
    #[arg(long)]
    pub json: bool,
}

#[derive(Debug, Args)]
pub struct ProcessArgs {
    /// Raw recording(s): the parts of one recording (OUT_0001.mcap OUT_0002.mcap …), files or
    /// s3://BUCKET/KEY URLs (one ending in / stands for the .mcap objects under it). Only read.
    #[arg(required = true)]
    pub inputs: Vec<PathBuf>,
    #[command(flatten)]
    pub endpoint: crate::cli::dataset::EndpointArgs,
    /// Calibration file (TOML) the sweeps, colours and depth maps are computed with: a path,
    /// or an s3://BUCKET/KEY URL.
    #[arg(short, long)]
    pub calibration: PathBuf,
    /// Output folder: processed.mcap, scan.rrd, ply/ (and pcd/, depth/). Existing results in it
    /// are never overwritten. An s3://BUCKET/PREFIX URL: made in a temporary folder here and
    /// uploaded, processed.mcap last.
    #[arg(short, long)]
    pub output: PathBuf,
    /// Only sweeps starting at least this many seconds after the first scan.
    #[arg(long, value_name = "SECONDS")]
    pub start: Option<f64>,
    /// Only sweeps starting less than this many seconds after the first scan.
    #[arg(long, value_name = "SECONDS")]
    pub end: Option<f64>,
    #[command(flatten)]
    pub sources: SourceArgs,
    #[command(flatten)]
    pub camera: CameraArg,
    /// Also write pcd/sweep_NNNN.pcd (PCD v0.7, organized, binary).
    #[arg(long)]
    pub pcd: bool,
    /// Also write depth/sweep_NNNN.png (16-bit, millimetres, 0 unknown).
    #[arg(long)]
    pub depth_png: bool,
    /// Also show the results live in a rerun viewer started from PATH.
    #[arg(long, conflicts_with = "connect")]
    pub spawn: bool,
    /// Also stream the results to a running rerun viewer (HOST:PORT or a rerun+http:// URL).
    #[arg(long, value_name = "ADDR")]
    pub connect: Option<String>,
    /// Print the report as JSON.
    #[arg(long)]
    pub json: bool,
}

/// Where the laser and the tilt come from: scanrig's raw record, or a ROS driver's topics.
#[derive(Debug, Clone, Args)]
pub struct SourceArgs {
    /// Take the laser from sensor_msgs/LaserScan on TOPIC (default /scan, urg_node's) instead
    /// of scanrig's raw /urg/scip: each ray at header.stamp + index × time_increment, values
    /// outside [range_min, range_max] dropped.
    #[arg(long, value_name = "TOPIC", num_args = 0..=1, default_missing_value = "/scan")]
    pub laser: Option<scanrig_sweep::LaserSource>,
    /// Take the tilt from a sensor_msgs/JointState joint (JOINT_STATES_TOPIC:JOINT, or JOINT
    /// on /joint_states; servo_zero_rad, servo_lag_s and the lever arm apply, the gain does
    /// not), or from /tf + /tf_static (tf:FIXED_FRAME:LASER_FRAME; default tf:base_link:laser),
    /// instead of scanrig's /servo/state.
    #[arg(long, value_name = "SOURCE")]
    pub tilt: Option<scanrig_sweep::TiltSource>,
}

/// Where the camera's frames are: scanrig's image topics, or a ROS camera driver's.
#[derive(Debug, Clone, Args)]
pub struct CameraArg {
    /// Take the frames from this image topic (sensor_msgs/Image rgb8, bgr8, mono8, bayer_*8,
    /// or CompressedImage JPEG/PNG), e.g. a ROS camera driver's /usb_cam/image_raw, and,
    /// where the calibration file has no [camera], the intrinsics from the CameraInfo beside
    /// it (/usb_cam/camera_info). Default: scanrig's own image topics and /camera/camera_info.
    #[arg(long = "camera", value_name = "TOPIC")]
    pub topic: Option<String>,
}

impl SourceArgs {
    /// Sets the replay's sources to the ones given (the others stay scanrig's own).
    pub fn apply(&self, sweep: &mut scanrig_sweep::SweepOptions) {
        if let Some(laser) = &self.laser {
            sweep.laser = laser.clone();
        }
        if let Some(tilt) = &self.tilt {
            sweep.tilt = tilt.clone();
        }
    }
}

#[derive(Debug, Args)]
pub struct FilterArgs {
    /// Recording(s): one file, the parts of a rotated recording, or several recordings, merged
    /// in log-time order; files, rosbag2 folders or s3://BUCKET/KEY URLs (one ending in /
    /// stands for the .mcap objects under it). Only read.
    #[arg(required = true)]
    pub inputs: Vec<PathBuf>,
    #[command(flatten)]
    pub endpoint: crate::cli::dataset::EndpointArgs,
    /// The new recording (must not exist).
    #[arg(short, long)]
    pub output: PathBuf,
    /// Only messages logged at least this many seconds after the first scan.
    #[arg(long, value_name = "SECONDS")]
    pub start: Option<f64>,
    /// Only messages logged less than this many seconds after the first scan.
    #[arg(long, value_name = "SECONDS")]
    pub end: Option<f64>,
    /// Keep only this topic (repeatable; default: every topic).
    #[arg(long, value_name = "TOPIC")]
    pub topic: Vec<String>,
    /// Drop this topic (repeatable).
    #[arg(long, value_name = "TOPIC")]
    pub exclude_topic: Vec<String>,
    /// Drop every /camera/… topic.
    #[arg(long)]
    pub no_camera: bool,
    /// Chunk compression of the output.
    #[arg(long, value_enum, default_value_t = Compression::Zstd)]
    pub compression: Compression,
    /// Print the report as JSON.
    #[arg(long)]
    pub json: bool,
}

/// How `filter` compresses the chunks it writes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Compression {
    /// zstd level 3, as the recorder writes.
    Zstd,
    /// LZ4: faster to write and read, larger.
    Lz4,
    /// Uncompressed chunks.
    None,
}

#[derive(Debug, Subcommand)]
pub enum UrgCommand {
    /// Print the sensor's identity and parameters.
    Info(UrgArgs),
    /// Print decoded scans.
    Scan {
        #[command(flatten)]
        device: UrgArgs,
        /// How many scans to read and print.
        #[arg(long, default_value_t = 1, value_name = "N")]
        scans: u32,
    },
}

#[derive(Debug, Args)]
pub struct UrgArgs {
    /// Serial device (e.g. /dev/ttyACM0).
    #[arg(long, conflicts_with = "tcp", required_unless_present = "tcp")]
    pub port: Option<PathBuf>,
    /// Serial speed, bit/s (USB URGs ignore it).
    #[arg(long, default_value_t = 115_200, value_name = "N")]
    pub baud: u32,
    /// Ethernet URG address (HOST:PORT, usually port 10940).
    #[arg(long)]
    pub tcp: Option<String>,
    /// Print the report as JSON.
    #[arg(long)]
    pub json: bool,
}
