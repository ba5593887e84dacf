//! Fusion of a sweep with the camera: colours with an occlusion test, depth maps aligned to
//! the camera, rectified images.
//!
//! * [`fuse_sweep`] → [`Fusion`]: per-cell colours and [`ColourCounts`], the dense and the
//!   sparse [`DepthMap`], and the [`FrameChoice`] made under [`FuseOptions`];
//!   [`dense_depth_map`] and [`sparse_depth_map`] for depth without colour.
//! * [`Projector`]: the full pinhole + plumb_bob [`scanrig_core::geometry::RigCamera`], or the
//!   paper's eq. 4–5 model (no rectification; depth = forward distance x_rig).
//! * [`choose_frames`] and [`FramePolicy`]: which frame colours which scan (pure, on stamps).
//! * [`MeshRule`]: when a mesh triangle spans a depth discontinuity and is dropped.
//! * [`OcclusionRule`]: the z-buffer test's range-scaled tolerance and the silhouette guard.
//! * [`Rectifier`]: the raw image remapped to the distortion-free camera with the same K.
//!
//! How a return gets its colour, in order: its row needs a frame near enough in time; it
//! must project into the raw image; and the camera must see it — its depth may not exceed
//! the dense mesh's z-buffer at its pixel by more than a range-scaled tolerance, and no pixel
//! within about one laser sample spacing may hold a clearly nearer surface (the *silhouette
//! guard*: the mesh stops at an occluder's outermost return, short of its true edge, and
//! without the guard the wall behind that border strip shows through — a fifth of the hidden
//! points of the test scene). The z-buffer is drawn on a canvas a margin wider than the
//! rectified image, because the raw image's barrel distortion sees ~37 px beyond it on each
//! side. Then the raw image is sampled bilinearly at the projection.
//!
//! Geometry comes from `geometry` and `rig`, sweeps from `sweep`; nothing here does I/O.
//! Depth maps are metres along the optical axis, NaN unknown, row-major f32 (32FC1); the
//! dense one leaves NaN where the mesh spans a discontinuity and within the guard's radius
//! of a nearer silhouette.

mod canvas;
mod cells;
mod colour;
mod depth_map;
mod error;
mod frames;
mod fusion;
mod lengths;
mod mesh;
mod occlusion;
mod order;
mod projector;
mod raster;
mod rectify;
mod reuse;
mod round;
mod sample;

pub use colour::ColourCounts;
pub use depth_map::DepthMap;
pub use error::FuseError;
pub use frames::{FrameChoice, FramePolicy, choose_frames, nearest_frame, sweep_middle_ns};
pub use fusion::{FuseOptions, Fusion, TimedFrame, dense_depth_map, fuse_sweep, sparse_depth_map};
pub use mesh::MeshRule;
pub use occlusion::OcclusionRule;
pub use projector::{Projection, Projector};
pub use rectify::Rectifier;
