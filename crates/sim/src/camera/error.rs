//! What can go wrong simulating the camera; each error names the setting, the scene instant
//! or the socket involved.

use std::io;

use thiserror::Error;

use crate::scene::SceneError;
use scanrig_devices::camera::socket::ServerError;

/// An error of [`super::SimCamera`] or [`super::CameraRunner`].
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum SimCameraError {
    /// A setting no camera can have; `field` is its path in [`super::SimCameraConfig`]
    /// (`sensor.noise.electrons_per_dn`, `camera.model.fx`).
    #[error("simulated camera: {field}: {reason}")]
    Config { field: String, reason: String },

    /// The scene does not compile at the frame's exposure time.
    #[error("simulated camera: the scene at t = {time_s} s: {source}")]
    Scene {
        time_s: f64,
        #[source]
        source: SceneError,
    },

    /// The frame server failed (not a client leaving, which only drops frames).
    #[error(transparent)]
    Server(#[from] ServerError),

    #[error("simulated camera: cannot start the frame thread: {0}")]
    Thread(#[source] io::Error),

    #[error("simulated camera: the frame thread panicked")]
    Panicked,
}

impl SimCameraError {
    pub(crate) fn config(field: impl Into<String>, reason: impl Into<String>) -> Self {
        SimCameraError::Config {
            field: field.into(),
            reason: reason.into(),
        }
    }
}
