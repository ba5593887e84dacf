//! [`SimCameraConfig`]: the true camera and every imperfection, with the two presets —
//! [`SimCameraConfig::new`] (a realistic Firefly-MV-like camera) and
//! [`SimCameraConfig::ideal`] (exact geometry, nothing random) — and the checks that keep
//! nonsense out before anything is rendered.

use scanrig_core::geometry::RigCamera;
use scanrig_core::rig::Calibration;
use scanrig_devices::camera::PixelEncoding;

use super::SimCameraError;
use super::noise::SensorNoise;
use super::rays::RayMode;
use super::sampling::Antialias;
use super::sensor::{SensorConfig, Vignetting};
use super::shading::Shading;
use super::timing::FrameTiming;

/// Everything the virtual camera is: what it sees through (the *true* intrinsics, distortion
/// and T_cam←rig, i.e. the ground truth a calibration should recover) and how it degrades it.
#[derive(Debug, Clone, PartialEq)]
pub struct SimCameraConfig {
    /// The true camera. Its `model.time_offset_s` is the true camera-clock offset that
    /// stamps carry (see [`super::FrameClock`]).
    pub camera: RigCamera,
    /// What the frames carry: `rgb8`, `bgr8`, `mono8` or a raw `bayer_*8` mosaic.
    pub encoding: PixelEncoding,
    pub antialias: Antialias,
    pub rays: RayMode,
    pub shading: Shading,
    pub sensor: SensorConfig,
    pub timing: FrameTiming,
    /// Names every random stream (noise per frame, jitter per frame): same seed, same frames.
    pub seed: u64,
}

impl SimCameraConfig {
    /// A realistic camera looking through `camera`: `rgb8` at 30 fps with 0.5 ms jitter,
    /// read and shot noise, mild vignetting, exposure a little under full scale.
    pub fn new(camera: RigCamera) -> Self {
        SimCameraConfig {
            camera,
            encoding: PixelEncoding::Rgb8,
            antialias: Antialias::default(),
            rays: RayMode::Table,
            shading: Shading::default(),
            sensor: SensorConfig {
                exposure: 0.9,
                gain: 1.0,
                noise: Some(SensorNoise::default()),
                vignetting: Some(Vignetting::default()),
            },
            timing: FrameTiming::default(),
            seed: 0,
        }
    }

    /// The same camera with every imperfection off: unit exposure and gain, no noise, no
    /// vignetting, no jitter and no delivery latency. Anti-aliasing stays on: it is what
    /// makes edges land where the geometry says, not an imperfection.
    pub fn ideal(camera: RigCamera) -> Self {
        SimCameraConfig {
            sensor: SensorConfig::ideal(),
            timing: FrameTiming {
                jitter_sigma_s: 0.0,
                delivery_latency_s: 0.0,
                ..FrameTiming::default()
            },
            ..SimCameraConfig::new(camera)
        }
    }

    /// [`Self::new`] through the nominal calibration's camera (752×480, the paper's Firefly MV).
    pub fn nominal() -> Self {
        SimCameraConfig::new(RigCamera::from_calibration(&Calibration::nominal()))
    }

    /// Checks every value; errors name the field (`timing.rate_hz`, `camera.model.fx`).
    pub fn validate(&self) -> Result<(), SimCameraError> {
        self.camera
            .model
            .validate()
            .map_err(|e| SimCameraError::config("camera.model", e.to_string()))?;
        self.camera
            .camera_from_rig
            .validate()
            .map_err(|e| SimCameraError::config("camera.camera_from_rig", e.to_string()))?;
        self.antialias.validate()?;
        self.shading.validate()?;
        self.sensor.validate()?;
        self.timing.validate()
    }
}

/// `value` must be finite and > 0.
pub(super) fn positive(field: &str, value: f64) -> Result<(), SimCameraError> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(SimCameraError::config(
            field,
            format!("must be a positive number, got {value}"),
        ))
    }
}

/// `value` must be finite and within `low..=high`.
pub(super) fn within(field: &str, value: f64, low: f64, high: f64) -> Result<(), SimCameraError> {
    if value.is_finite() && (low..=high).contains(&value) {
        Ok(())
    } else {
        Err(SimCameraError::config(
            field,
            format!("must be within {low}..={high}, got {value}"),
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn presets_are_valid_and_ideal_turns_everything_off() {
        let real = SimCameraConfig::nominal();
        assert!(real.validate().is_ok());
        let ideal = SimCameraConfig::ideal(real.camera);
        assert!(ideal.validate().is_ok());
        assert_eq!(ideal.sensor, SensorConfig::ideal());
        assert_eq!(ideal.timing.jitter_sigma_s, 0.0);
        assert_eq!(ideal.antialias, real.antialias);
    }

    #[test]
    fn errors_name_the_field() {
        let mut c = SimCameraConfig::nominal();
        c.timing.rate_hz = 0.0;
        let e = c.validate().expect_err("zero rate");
        assert!(e.to_string().contains("timing.rate_hz"), "{e}");
        let mut c = SimCameraConfig::nominal();
        c.camera.model.fx = -1.0;
        let e = c.validate().expect_err("negative focal length");
        assert!(e.to_string().contains("camera.model: fx"), "{e}");
        let mut c = SimCameraConfig::nominal();
        c.antialias.samples_per_axis = 0;
        let e = c.validate().expect_err("no samples");
        assert!(e.to_string().contains("antialias.samples_per_axis"), "{e}");
    }
}
