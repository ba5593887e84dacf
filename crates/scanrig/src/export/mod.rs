//! The writers of processed outputs: ROS 2 messages for `processed.mcap`, point-cloud and
//! depth files, and the rerun recording.
//!
//! * [`SweepCloud`]: an [`OrganizedSweep`](scanrig_sweep::OrganizedSweep) with the colours
//!   fusion gave it, checked once; every cloud writer takes it.
//! * [`pointcloud2`]: `/sweep/points` (`sensor_msgs/PointCloud2`, organized, NaN holes) and
//!   its decoder.
//! * [`write_ply`], [`write_pcd`]: PLY (returns only) and PCD v0.7 (organized) binary files.
//! * [`DepthView`]: a depth map in metres; its `/camera/depth` `32FC1` message, and
//!   [`write_depth_png`], the 16-bit millimetre PNG.
//! * [`camera_info()`]: `/camera/camera_info` (the `/tf_static`, `/tf` entries are built by
//!   `scanrig_log::msg::transforms`).
//! * `rerun` (feature `rerun`, on by default): `rerun::RerunExporter`, the .rrd file or live
//!   viewer.
//!
//! Encoders are pure (values in, bytes or messages out); the `write_*` functions add only the
//! file, and their errors name it.

mod camera_info;
mod cloud;
mod depth;
mod depth_png;
mod error;
mod pcd;
mod ply;
pub mod pointcloud2;
#[cfg(feature = "rerun")]
pub mod rerun;

pub use camera_info::camera_info;
pub use cloud::{LIFTED_BLACK, NO_COLOUR, SweepCloud, stored_colours};
pub use depth::DepthView;
pub use depth_png::write_depth_png;
pub use error::ExportError;
pub use pcd::write_pcd;
pub use ply::write_ply;
#[cfg(feature = "rerun")]
pub use rerun::{RerunExporter, RerunTarget};
