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
use super::sample::Tap;
use scanrig_core::rig::CameraModel;

/// A precomputed rectification map for one camera model.
#[derive(Debug, Clone)]
pub struct Rectifier {
    model: CameraModel,
    /// The bilinear taps of each rectified pixel, row-major; [`Tap::NONE`] where its ray
    /// misses the raw image.
    map: Vec<Tap>,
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
        let mut map = vec![Tap::NONE; n];
        map.par_chunks_mut(w).enumerate().for_each(|(v, row)| {
            for (u, cell) in row.iter_mut().enumerate() {
                let x = (u as f64 - model.cx) / model.fx;
                let y = (v as f64 - model.cy) / model.fy;
                if let Some(tap) = model
                    .project([x, y, 1.0])
                    .and_then(|raw| Tap::at(raw, model.width, model.height))
                {
                    *cell = tap;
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
