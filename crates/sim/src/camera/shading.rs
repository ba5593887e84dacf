//! How bright a hit looks: the surface's colour as albedo (8-bit value / 255, taken as
//! linear), lit by an ambient term plus a Lambertian light at the camera's optical centre —
//! a headlight, so every visible point is lit and no shadow is seen. There is no falloff
//! with distance (the exposure is set for the room), so the back wall is as bright as a box.
//!
//! The light keeps a flat face uniformly bright up to a slow cosine, so a checkerboard stays
//! crisply two-toned and its corners are where the geometry puts them.

use crate::scene::Rgb;
use scanrig_core::geometry::{Vec3, vec3};

use super::SimCameraError;

/// The lighting.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Shading {
    /// Fraction of the light that comes from everywhere (0..=1); the rest comes from the
    /// camera and falls off with the cosine of the angle of incidence.
    pub ambient: f64,
}

impl Default for Shading {
    fn default() -> Self {
        Shading { ambient: 0.3 }
    }
}

impl Shading {
    /// Linear RGB of a surface of colour `color` and unit normal `normal` (either side)
    /// seen along the unit `direction`, 1.0 being albedo 1 lit head-on (full scale at unit
    /// exposure).
    pub(crate) fn radiance(&self, color: Rgb, normal: Vec3, direction: Vec3) -> [f32; 3] {
        let cos_incidence = vec3::dot(normal, direction).abs();
        let light = (self.ambient + (1.0 - self.ambient) * cos_incidence) as f32;
        color.map(|c| f32::from(c) / 255.0 * light)
    }

    pub(crate) fn validate(&self) -> Result<(), SimCameraError> {
        super::config::within("shading.ambient", self.ambient, 0.0, 1.0)
    }
}
