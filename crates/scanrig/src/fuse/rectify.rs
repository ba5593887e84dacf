//! [`Rectifier`]: the raw image resampled as a distortion-free camera with the same K and
//! size would have seen it (`/camera/image_rect`, the image depth maps align to).
//!
//! For every rectified pixel the map holds where its ray lands in the raw image — the
//! forward lens model applied to the pixel's normalized coordinates, so no iterative
//! inverse is needed — computed once per camera model, and stored as the bilinear taps
//! (byte offsets of the four raw pixels, edge-clamped, and the two weights) so each frame is
//! four loads and three lerps per pixel. Rectified pixels whose ray leaves the raw image (or
//! passes the lens model's fold) are black.

use image::RgbImage;
use rayon::prelude::*;

use super::FuseError;
use super::depth_map::pixel_count;
use scanrig_core::rig::CameraModel;

/// A precomputed rectification map for one camera model.
#[derive(Debug, Clone)]
pub struct Rectifier {
    model: CameraModel,
    /// The bilinear taps of each rectified pixel, row-major.
    map: Vec<Tap>,
}

/// Where a rectified pixel reads the raw image: the byte offset of its top-left raw pixel,
/// the byte steps to the right and lower neighbours (0 at the image's edge, which repeats
/// the edge pixel), and the weights of those neighbours.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Tap {
    offset: u32,
    step_x: u32,
    step_y: u32,
    weight_x: f32,
    weight_y: f32,
}

/// The tap of a pixel whose ray misses the raw image.
const NO_TAP: Tap = Tap {
    offset: u32::MAX,
    step_x: 0,
    step_y: 0,
    weight_x: 0.0,
    weight_y: 0.0,
};

impl Tap {
    /// The taps for raw position (u, v), which lies within −0.5 … size − 0.5.
    fn at([u, v]: [f64; 2], width: u32, height: u32) -> Tap {
        let (x0, y0) = (u.floor(), v.floor());
        let clamp = |i: f64, size: u32| i.clamp(0.0, f64::from(size - 1)) as u32;
        let (xa, xb) = (clamp(x0, width), clamp(x0 + 1.0, width));
        let (ya, yb) = (clamp(y0, height), clamp(y0 + 1.0, height));
        Tap {
            offset: 3 * (ya * width + xa),
            step_x: 3 * (xb - xa),
            step_y: 3 * width * (yb - ya),
            weight_x: (u - x0) as f32,
            weight_y: (v - y0) as f32,
        }
    }

    /// The interpolated colour from `raw` (packed RGB rows); `None` for [`NO_TAP`] or an
    /// offset outside `raw`.
    fn sample(&self, raw: &[u8]) -> Option<[u8; 3]> {
        let at = |offset: u32| -> Option<[f32; 3]> {
            let i = offset as usize;
            let p = raw.get(i..i + 3)?;
            Some([f32::from(p[0]), f32::from(p[1]), f32::from(p[2])])
        };
        let p00 = at(self.offset)?;
        let p10 = at(self.offset + self.step_x)?;
        let p01 = at(self.offset + self.step_y)?;
        let p11 = at(self.offset + self.step_y + self.step_x)?;
        let (fx, fy) = (self.weight_x, self.weight_y);
        Some(std::array::from_fn(|c| {
            let top = p00[c] + (p10[c] - p00[c]) * fx;
            let bottom = p01[c] + (p11[c] - p01[c]) * fx;
            // Float-to-int casts saturate: this rounds and clips to 0..=255.
            (top + (bottom - top) * fy + 0.5) as u8
        }))
    }
}

impl Rectifier {
    /// Builds the map for `model` (rows in parallel). Errors when the model's image size is
    /// empty or too large to index.
    pub fn new(model: &CameraModel) -> Result<Self, FuseError> {
        let n = pixel_count(model.width, model.height)?;
        let w = model.width as usize;
        if n.checked_mul(3)
            .is_none_or(|bytes| bytes >= u32::MAX as usize)
        {
            return Err(FuseError::ImageGeometry {
                width: model.width,
                height: model.height,
                reason: "more than 4 GiB of RGB",
            });
        }
        let mut map = vec![NO_TAP; n];
        map.par_chunks_mut(w).enumerate().for_each(|(v, row)| {
            for (u, cell) in row.iter_mut().enumerate() {
                let x = (u as f64 - model.cx) / model.fx;
                let y = (v as f64 - model.cy) / model.fy;
                if let Some(raw) = model.project([x, y, 1.0])
                    && inside(raw, model)
                {
                    *cell = Tap::at(raw, model.width, model.height);
                }
            }
        });
        Ok(Rectifier { model: *model, map })
    }

    /// The raw camera model this map was built for.
    pub fn raw_model(&self) -> &CameraModel {
        &self.model
    }

    /// The rectified image's camera model: same K and size, zero distortion.
    pub fn rectified_model(&self) -> CameraModel {
        self.model.rectified()
    }

    /// The rectified image of `raw`; errors if `raw` is not the model's size.
    pub fn rectify(&self, raw: &RgbImage) -> Result<RgbImage, FuseError> {
        let (width, height) = raw.dimensions();
        if (width, height) != (self.model.width, self.model.height) {
            return Err(FuseError::RawImageSize {
                width,
                height,
                expected_width: self.model.width,
                expected_height: self.model.height,
            });
        }
        let w = width as usize;
        let bytes = raw.as_raw().as_slice();
        let mut out = RgbImage::new(width, height);
        out.par_chunks_mut(w * 3)
            .zip(self.map.par_chunks(w))
            .for_each(|(row, taps)| {
                for (pixel, tap) in row.chunks_exact_mut(3).zip(taps) {
                    if let Some(rgb) = tap.sample(bytes) {
                        pixel.copy_from_slice(&rgb);
                    }
                }
            });
        Ok(out)
    }
}

fn inside([u, v]: [f64; 2], model: &CameraModel) -> bool {
    let within = |x: f64, size: u32| (-0.5..f64::from(size) - 0.5).contains(&x);
    within(u, model.width) && within(v, model.height)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn without_distortion_rectification_is_the_identity() {
        let model = CameraModel::nominal().rectified();
        let rectifier = Rectifier::new(&model).expect("map");
        let raw = RgbImage::from_fn(model.width, model.height, |x, y| {
            image::Rgb([(x % 256) as u8, (y % 256) as u8, ((x * y) % 251) as u8])
        });
        assert_eq!(rectifier.rectify(&raw).expect("same size"), raw);
    }

    #[test]
    fn taps_interpolate_like_the_bilinear_sampler() {
        let raw = RgbImage::from_fn(7, 5, |x, y| image::Rgb([(x * 30) as u8, (y * 50) as u8, 7]));
        for uv in [
            [0.0, 0.0],
            [2.25, 3.5],
            [6.4, 4.4],
            [-0.4, 1.7],
            [5.99, -0.2],
        ] {
            let tap = Tap::at(uv, 7, 5);
            assert_eq!(
                tap.sample(raw.as_raw()),
                super::super::sample::bilinear(&raw, uv)
            );
        }
        assert_eq!(NO_TAP.sample(raw.as_raw()), None);
    }

    #[test]
    fn a_frame_of_another_size_is_refused_naming_both_sizes() {
        let rectifier = Rectifier::new(&CameraModel::nominal()).expect("map");
        let e = rectifier
            .rectify(&RgbImage::new(640, 480))
            .expect_err("size");
        let text = e.to_string();
        assert!(
            text.contains("640×480") && text.contains("752×480"),
            "{text}"
        );
        let mut empty = CameraModel::nominal();
        empty.width = 0;
        assert!(Rectifier::new(&empty).is_err());
    }
}
