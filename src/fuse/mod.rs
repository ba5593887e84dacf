//! Fusion of a sweep with the camera: colours with an occlusion test, depth maps aligned to
//! the camera, rectified images.
//!
//! * [`fuse_sweep`] → [`Fusion`]: per-cell colours and [`ColourCounts`], the dense and the
//!   sparse [`DepthMap`], and the [`FrameChoice`] made under [`FuseOptions`];
//!   [`dense_depth_map`] and [`sparse_depth_map`] for depth without colour.
//! * [`Projector`]: the full pinhole + plumb_bob [`crate::geometry::RigCamera`], or the
//!   paper's eq. 4–5 model (no rectification; depth = forward distance x_rig).
//! * [`choose_frames`] and [`FramePolicy`]: which frame colours which scan (pure, on stamps).
//! * [`MeshRule`]: when a mesh triangle spans a depth discontinuity and is dropped.
//! * [`OcclusionRule`]: the z-buffer test's range-scaled tolerance and the silhouette guard.
//! * [`Rectifier`]: the raw image remapped to the distortion-free camera with the same K.
//!
//! Geometry comes from `geometry` and `rig`, sweeps from `sweep`; nothing here does I/O.
//! Depth maps are metres along the optical axis, NaN unknown, row-major f32 (32FC1).

mod colour;
mod depth_map;
mod error;
mod frames;
mod fusion;
mod mesh;
mod occlusion;
mod projector;
mod raster;
mod rectify;
mod sample;

pub use colour::ColourCounts;
pub use depth_map::DepthMap;
pub use error::FuseError;
pub use frames::{FrameChoice, FramePolicy, choose_frames, nearest_frame, sweep_middle_ns};
pub use fusion::{FuseOptions, Fusion, TimedFrame, dense_depth_map, fuse_sweep, sparse_depth_map};
pub use mesh::MeshRule;
pub use occlusion::OcclusionRule;
pub use projector::{Projection, Projector, rectified_model};
pub use rectify::Rectifier;
