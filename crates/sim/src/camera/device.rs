//! [`SimCamera`]: the virtual camera as a whole — frame i is the scene at frame i's true
//! exposure time, rendered (or taken from the [`StaticFrameCache`]), exposed by the sensor
//! with frame i's noise, and stamped on the camera's clock. Pure: no I/O, no wall clock;
//! [`super::CameraRunner`] serves it in real time.

use std::sync::Arc;

use crate::scene::Scene;
use scanrig_devices::camera::Frame;

use super::sensor::Sensor;
use super::{CleanImage, FrameClock, Renderer, SimCameraConfig, SimCameraError, StaticFrameCache};

/// A configured virtual camera looking at one scene.
#[derive(Debug, Clone)]
pub struct SimCamera {
    cache: StaticFrameCache,
    sensor: Sensor,
    clock: FrameClock,
    width: u32,
    height: u32,
}

impl SimCamera {
    /// Checks `config` and `scene` and builds the renderer (its ray table: ~0.1 s for
    /// 752×480).
    pub fn new(config: &SimCameraConfig, scene: Scene) -> Result<Self, SimCameraError> {
        config.validate()?;
        scene
            .compile_at(0.0)
            .map_err(|source| SimCameraError::Scene {
                time_s: 0.0,
                source,
            })?;
        let model = config.camera.model;
        let renderer = Renderer::new(
            &config.camera,
            config.rays,
            config.antialias,
            config.shading,
        );
        Ok(SimCamera {
            cache: StaticFrameCache::new(scene, renderer),
            sensor: Sensor::new(config.sensor, config.encoding, &model, config.seed),
            clock: FrameClock::new(config.timing, model.time_offset_s, config.seed),
            width: model.width,
            height: model.height,
        })
    }

    pub fn clock(&self) -> &FrameClock {
        &self.clock
    }

    /// Render and reuse counts.
    pub fn cache(&self) -> &StaticFrameCache {
        &self.cache
    }

    /// The clean image (before the sensor) at scene time `t_s`.
    pub fn clean_at(&mut self, t_s: f64) -> Result<Arc<CleanImage>, SimCameraError> {
        self.cache.clean_at(t_s)
    }

    /// Frame `index`: exposed at [`FrameClock::exposure_time_s`], its `capture_stamp_ns` the
    /// camera-clock stamp [`FrameClock::stamp_ns`] (what [`scanrig_devices::camera::socket::FrameServer`]
    /// expects), `device_stamp_ns` `None`, `sequence` = `index`. The same configuration,
    /// scene and index give the same bytes.
    pub fn frame(&mut self, index: u64) -> Result<Frame, SimCameraError> {
        let clean = self.cache.clean_at(self.clock.exposure_time_s(index))?;
        let encoding = self.sensor.encoding();
        let step = self.width as usize * encoding.bytes_per_pixel();
        Ok(Frame {
            width: self.width,
            height: self.height,
            encoding,
            step: u32::try_from(step).map_err(|_| {
                SimCameraError::config("camera.model.width", "a row does not fit in 4 GiB")
            })?,
            data: self.sensor.expose(&clean, index),
            capture_stamp_ns: self.clock.stamp_ns(index),
            device_stamp_ns: None,
            sequence: index,
        })
    }
}
