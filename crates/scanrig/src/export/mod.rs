//! The writers of processed outputs: ROS 2 messages for `processed.mcap`, point-cloud and
//! depth files, and the rerun recording.
//!
//! * [`SweepCloud`]: an [`OrganizedSweep`](scanrig_sweep::OrganizedSweep) with the colours
//!   fusion gave it, checked once; every cloud writer takes it.
//! * [`pointcloud2`]: `/sweep/points` (`sensor_msgs/PointCloud2`, organized, NaN holes) and
//!   its decoder.
//! * [`ply`], [`pcd`]: PLY (returns only) and PCD v0.7 (organized) binary files.
//! * [`DepthView`]: a depth map in metres; its `/camera/depth` `32FC1` message, and
//!   [`depth_png`], the 16-bit millimetre PNG.
//! * [`camera_info`], [`tf`]: `/camera/camera_info` and the `/tf_static`, `/tf` entries.
//! * `rerun` (feature `rerun`, on by default): `rerun::RerunExporter`, the .rrd file or live
//!   viewer.
//!
//! Encoders are pure (values in, bytes or messages out); the `write_*` functions add only the
//! file, and their errors name it.

pub mod camera_info;
pub mod cloud;
pub mod depth;
pub mod depth_png;
mod error;
pub mod pcd;
pub mod ply;
pub mod pointcloud2;
#[cfg(feature = "rerun")]
pub mod rerun;
pub mod tf;

pub use cloud::SweepCloud;
pub use depth::DepthView;
pub use error::ExportError;
#[cfg(feature = "rerun")]
pub use rerun::{RerunExporter, RerunTarget};
