//! [`Rectifier`]: the raw image resampled as a distortion-free camera with the same K and
//! size would have seen it (`/camera/image_rect`, the image depth maps align to).
//!
//! For every rectified pixel the map holds where its ray lands in the raw image — the
//! forward lens model applied to the pixel's normalized coordinates, so no iterative
//! inverse is needed — computed once per camera model; each frame is then one bilinear
//! lookup per pixel. Rectified pixels whose ray leaves the raw image (or passes the lens
//! model's fold) are black.

use image::RgbImage;
use rayon::prelude::*;

use super::FuseError;
use super::depth_map::pixel_count;
use super::projector::rectified_model;
use super::sample::bilinear;
use crate::rig::CameraModel;

/// A precomputed rectification map for one camera model.
#[derive(Debug, Clone)]
pub struct Rectifier {
    model: CameraModel,
    /// Raw-image position of each rectified pixel, row-major; NaN where there is none.
    map: Vec<[f32; 2]>,
}

impl Rectifier {
    /// Builds the map for `model` (rows in parallel). Errors when the model's image size is
    /// empty or too large to index.
    pub fn new(model: &CameraModel) -> Result<Self, FuseError> {
        let n = pixel_count(model.width, model.height)?;
        let w = model.width as usize;
        let mut map = vec![[f32::NAN; 2]; n];
        map.par_chunks_mut(w).enumerate().for_each(|(v, row)| {
            for (u, cell) in row.iter_mut().enumerate() {
                let x = (u as f64 - model.cx) / model.fx;
                let y = (v as f64 - model.cy) / model.fy;
                if let Some(raw) = model.project([x, y, 1.0])
                    && inside(raw, model)
                {
                    *cell = raw.map(|c| c as f32);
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
        rectified_model(&self.model)
    }

    /// The rectified image of `raw`; errors if `raw` is not the model's size.
    pub fn rectify(&self, raw: &RgbImage) -> Result<RgbImage, FuseError> {
        let (width, height) = raw.dimensions();
        if (width, height) != (self.model.width, self.model.height) {
            return Err(FuseError::ImageSize {
                frame: 0,
                width,
                height,
                expected_width: self.model.width,
                expected_height: self.model.height,
            });
        }
        let w = width as usize;
        let mut out = RgbImage::new(width, height);
        out.par_chunks_mut(w * 3)
            .zip(self.map.par_chunks(w))
            .for_each(|(row, sources)| {
                for (pixel, &[u, v]) in row.chunks_exact_mut(3).zip(sources) {
                    if let Some(rgb) = bilinear(raw, [f64::from(u), f64::from(v)]) {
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
        let model = rectified_model(&CameraModel::nominal());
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
