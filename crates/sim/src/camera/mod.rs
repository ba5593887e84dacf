//! The virtual rig's camera: renders the scene through the *true* intrinsics, distortion and
//! T_cam←rig, degrades it as a sensor does, and serves it in real time on the camera socket.
//!
//! * [`SimCameraConfig`]: the true camera and each imperfection; [`SimCameraConfig::ideal`]
//!   switches them all off for exact geometry tests.
//! * [`Renderer`] → [`CleanImage`]: every pixel of the *raw* (distorted) image
//!   back-projected through the lens (a per-corner ray table, [`RayMode`]), ray-cast at the
//!   frame's instant ([`crate::scene::Scene::compile_at`]) and shaded
//!   ([`Shading`]: ambient + a Lambertian light at the camera). Edges are anti-aliased with
//!   an adaptive 3×3 sub-pixel pattern ([`Antialias`]); rows render in parallel (rayon).
//! * The sensor ([`SensorConfig`]): exposure and gain, [`Vignetting`], read and shot
//!   [`SensorNoise`] seeded per frame, and the pixel format (`rgb8`, `bgr8`, `mono8`,
//!   raw `bayer_*8`).
//! * [`FrameClock`]: frame i's true exposure time (rate, [`FrameTiming`] jitter) and the
//!   stamp it carries on the camera's clock (offset = the model's `time_offset_s`).
//! * [`StaticFrameCache`]: the scene is re-rendered only when the target schedule moves it;
//!   otherwise the last clean image gets fresh noise.
//! * [`SimCamera`]: all of the above, frame by frame, with no I/O; [`CameraRunner`] serves
//!   it through [`scanrig_devices::camera::socket::FrameServer`] at its rate, with ground truth.

mod cache;
mod config;
mod device;
mod error;
mod noise;
mod rays;
mod render;
mod runner;
mod sampling;
mod sensor;
mod shading;
mod timing;

#[cfg(test)]
mod tests;

pub use cache::StaticFrameCache;
pub use config::SimCameraConfig;
pub use device::SimCamera;
pub use error::SimCameraError;
pub use noise::SensorNoise;
pub use rays::RayMode;
pub use render::{CleanImage, RenderStats, Renderer};
pub use runner::{CameraRunner, RunnerReport};
pub use sampling::Antialias;
pub use sensor::{SensorConfig, Vignetting};
pub use shading::Shading;
pub use timing::{FrameClock, FrameTiming};
