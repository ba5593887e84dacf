//! The sensor: linear light in, the bytes a camera delivers out — exposure and gain (scale,
//! then clip at the 8-bit range), vignetting, read and shot noise, and the pixel format,
//! raw Bayer mosaics included (each photosite keeps only its filter's colour, as the sensor
//! measured it).
//!
//! A noise-free value is S = 255 · exposure · gain · vignetting · L for linear light L of
//! the photosite's colour (luma, Rec. 601 weights, for `mono8`); the byte is S plus noise,
//! rounded and clipped to 0..=255. Every row draws from its own stream keyed by (seed,
//! frame, row), so rows can be exposed in parallel and a frame number names its noise.

use rayon::prelude::*;

use scanrig_core::rig::CameraModel;
use scanrig_devices::camera::PixelEncoding;

use super::noise::{NormalStream, SensorNoise};
use super::{CleanImage, SimCameraError};

/// Exposure, gain and the optional imperfections.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensorConfig {
    /// Relative exposure (time × aperture); 1 maps albedo 1 lit head-on to 255 at unit gain.
    pub exposure: f64,
    /// Analogue gain: amplifies the signal and the read noise alike.
    pub gain: f64,
    pub noise: Option<SensorNoise>,
    pub vignetting: Option<Vignetting>,
}

/// Light falling off towards the image corners: relative illumination
/// 1 − (1 − `corner_illumination`)·(r / r_corner)², r from the principal point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Vignetting {
    /// Relative illumination at the farthest image corner, 0..=1.
    pub corner_illumination: f64,
}

impl Default for Vignetting {
    fn default() -> Self {
        Vignetting {
            corner_illumination: 0.75,
        }
    }
}

impl SensorConfig {
    /// Unit exposure and gain, no noise, no vignetting.
    pub fn ideal() -> Self {
        SensorConfig {
            exposure: 1.0,
            gain: 1.0,
            noise: None,
            vignetting: None,
        }
    }

    pub(crate) fn validate(&self) -> Result<(), SimCameraError> {
        super::config::positive("sensor.exposure", self.exposure)?;
        super::config::positive("sensor.gain", self.gain)?;
        if let Some(noise) = &self.noise {
            noise.validate()?;
        }
        if let Some(v) = &self.vignetting {
            super::config::within(
                "sensor.vignetting.corner_illumination",
                v.corner_illumination,
                0.0,
                1.0,
            )?;
        }
        Ok(())
    }
}

/// Rec. 601 luma weights: what a monochrome sensor's response is taken to be.
const LUMA: [f32; 3] = [0.299, 0.587, 0.114];
/// Names the noise streams among the simulator's others.
const NOISE_STREAM: u64 = 0xC0FF_EE00_0000_0001;

/// What one output byte measures.
#[derive(Debug, Clone, Copy)]
enum Site {
    Channel(usize),
    Luma,
}

/// A configured sensor, ready to expose clean images of one camera.
#[derive(Debug, Clone)]
pub(crate) struct Sensor {
    config: SensorConfig,
    encoding: PixelEncoding,
    principal_point_px: [f32; 2],
    /// (1 − corner illumination) / r_corner², 0 without vignetting.
    falloff_per_px2: f32,
    seed: u64,
}

impl Sensor {
    pub(crate) fn new(
        config: SensorConfig,
        encoding: PixelEncoding,
        model: &CameraModel,
        seed: u64,
    ) -> Self {
        let (w, h) = (f64::from(model.width), f64::from(model.height));
        let corner_r2 = [
            [-0.5, -0.5],
            [w - 0.5, -0.5],
            [-0.5, h - 0.5],
            [w - 0.5, h - 0.5],
        ]
        .map(|[u, v]| (u - model.cx).powi(2) + (v - model.cy).powi(2))
        .into_iter()
        .fold(0.0, f64::max);
        let falloff_per_px2 = config
            .vignetting
            .map_or(0.0, |v| (1.0 - v.corner_illumination) / corner_r2.max(1.0));
        Sensor {
            config,
            encoding,
            principal_point_px: [model.cx as f32, model.cy as f32],
            falloff_per_px2: falloff_per_px2 as f32,
            seed,
        }
    }

    pub(crate) fn encoding(&self) -> PixelEncoding {
        self.encoding
    }

    /// Frame `frame`'s bytes from `clean`: packed rows of `width × bytes per pixel`.
    pub(crate) fn expose(&self, clean: &CleanImage, frame: u64) -> Vec<u8> {
        let width = clean.width() as usize;
        let row_bytes = width * self.encoding.bytes_per_pixel();
        let mut data = vec![0u8; row_bytes * clean.height() as usize];
        data.par_chunks_mut(row_bytes.max(1))
            .zip(clean.pixels().par_chunks(width.max(1)))
            .enumerate()
            .for_each(|(y, (out, row))| self.expose_row(row, y, frame, out));
        data
    }

    fn expose_row(&self, row: &[[f32; 3]], y: usize, frame: u64, out: &mut [u8]) {
        let sites = self.sites(y);
        let scale = (255.0 * self.config.exposure * self.config.gain) as f32;
        let dy = y as f32 - self.principal_point_px[1];
        let noise = self.config.noise.map(|n| {
            let gain = self.config.gain;
            let read = (gain * n.read_sigma_dn) as f32;
            (read * read, (gain / n.electrons_per_dn) as f32)
        });
        let mut normals = NormalStream::new(&[self.seed, NOISE_STREAM, frame, y as u64]);
        let bytes_per_pixel = self.encoding.bytes_per_pixel();
        for (x, (rgb, pixel)) in row
            .iter()
            .zip(out.chunks_exact_mut(bytes_per_pixel))
            .enumerate()
        {
            let dx = x as f32 - self.principal_point_px[0];
            let k = scale * (1.0 - self.falloff_per_px2 * (dx * dx + dy * dy));
            for (byte, site) in pixel.iter_mut().zip(&sites[x & 1]) {
                let linear = match *site {
                    Site::Channel(c) => rgb[c],
                    Site::Luma => LUMA[0] * rgb[0] + LUMA[1] * rgb[1] + LUMA[2] * rgb[2],
                };
                let signal = (k * linear).max(0.0);
                let value = match noise {
                    Some((read_var, shot_per_dn)) => {
                        signal + (read_var + shot_per_dn * signal).sqrt() * normals.next_normal()
                    }
                    None => signal,
                };
                // Float-to-int casts saturate: this rounds and clips to 0..=255.
                *byte = (value + 0.5) as u8;
            }
        }
    }

    /// What each byte of a pixel in row `y` measures, for even and odd columns (one-byte
    /// formats read only the first entry).
    fn sites(&self, y: usize) -> [[Site; 3]; 2] {
        use Site::{Channel, Luma};
        const R: usize = 0;
        const G: usize = 1;
        const B: usize = 2;
        let same = |bytes: [Site; 3]| [bytes, bytes];
        let mosaic = |even_row: [usize; 2], odd_row: [usize; 2]| {
            let colours = if y.is_multiple_of(2) {
                even_row
            } else {
                odd_row
            };
            colours.map(|c| [Channel(c), Luma, Luma])
        };
        match self.encoding {
            PixelEncoding::Rgb8 => same([Channel(R), Channel(G), Channel(B)]),
            PixelEncoding::Bgr8 => same([Channel(B), Channel(G), Channel(R)]),
            PixelEncoding::Mono8 => same([Luma, Luma, Luma]),
            PixelEncoding::BayerRggb8 => mosaic([R, G], [G, B]),
            PixelEncoding::BayerBggr8 => mosaic([B, G], [G, R]),
            PixelEncoding::BayerGbrg8 => mosaic([G, B], [R, G]),
            PixelEncoding::BayerGrbg8 => mosaic([G, R], [B, G]),
        }
    }
}
