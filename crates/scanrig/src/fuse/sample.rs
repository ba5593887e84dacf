//! Bilinear sampling of an RGB image at a sub-pixel position (pixel centres at integers).
//!
//! A projected point or a rectified pixel rarely lands on a pixel centre; taking the nearest
//! pixel would shift colours by up to half a pixel and make rectified edges jagged. A
//! position is first turned into a [`Tap`] — where its four pixels lie in the image's bytes
//! and how much each weighs — which the rectification map keeps per pixel, so sampling a
//! frame there is four loads and three lerps.

use image::RgbImage;

use super::round;

/// Where a position reads a packed RGB image: the byte offset of its top-left pixel, the
/// byte steps to the right and lower neighbours (0 at the image's edge, which repeats the
/// edge pixel), and the weights of those neighbours.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Tap {
    offset: u32,
    step_x: u32,
    step_y: u32,
    weight_x: f32,
    weight_y: f32,
}

impl Tap {
    /// A tap that samples nothing: [`Self::sample`] gives `None` on any image.
    pub(crate) const NONE: Tap = Tap {
        offset: u32::MAX,
        step_x: 0,
        step_y: 0,
        weight_x: 0.0,
        weight_y: 0.0,
    };

    /// The tap of (u, v) on a `width` × `height` image; positions in the half-pixel border
    /// (−0.5 … 0, size − 1 … size − 0.5) repeat the edge pixels. `None` off the image, for
    /// non-finite positions, and for an image whose bytes a `u32` cannot count.
    pub(crate) fn at([u, v]: [f64; 2], width: u32, height: u32) -> Option<Tap> {
        let inside = |x: f64, size: u32| (-0.5..f64::from(size) - 0.5).contains(&x);
        if !(inside(u, width) && inside(v, height)) {
            return None;
        }
        let (x0, y0) = (round::floor(u), round::floor(v));
        // Inside the image, the floors are −1 … size − 1: exact as integers.
        let pair = |floor: f64, size: u32| {
            let first = floor as i64;
            (
                first.max(0) as u64,
                (first + 1).min(i64::from(size) - 1) as u64,
            )
        };
        let ((xa, xb), (ya, yb)) = (pair(x0, width), pair(y0, height));
        let width = u64::from(width);
        let bytes = |pixels: u64| u32::try_from(3 * pixels).ok();
        Some(Tap {
            offset: bytes(ya * width + xa)?,
            step_x: bytes(xb - xa)?,
            step_y: bytes(width * (yb - ya))?,
            weight_x: (u - x0) as f32,
            weight_y: (v - y0) as f32,
        })
    }

    /// The interpolated colour from `raw` (packed RGB rows); `None` for [`Tap::NONE`] or a
    /// tap reaching beyond `raw`.
    #[inline]
    pub(crate) fn sample(&self, raw: &[u8]) -> Option<[u8; 3]> {
        let (start, step_x, step_y) = (
            self.offset as usize,
            self.step_x as usize,
            self.step_y as usize,
        );
        // One bounds check for the four pixels: the lower right one ends the slice.
        let pixels = raw.get(start..start.checked_add(step_x + step_y + 3)?)?;
        let at = |k: usize| -> [f32; 3] { std::array::from_fn(|c| f32::from(pixels[k + c])) };
        let (p00, p10, p01, p11) = (at(0), at(step_x), at(step_y), at(step_x + step_y));
        let (fx, fy) = (self.weight_x, self.weight_y);
        Some(std::array::from_fn(|c| {
            let top = p00[c] + (p10[c] - p00[c]) * fx;
            let bottom = p01[c] + (p11[c] - p01[c]) * fx;
            // Float-to-int casts saturate: this rounds and clips to 0..=255.
            (top + (bottom - top) * fy + 0.5) as u8
        }))
    }
}

/// The colour at (u, v), interpolated between the four nearest pixel centres; see
/// [`Tap::at`] for the border. `None` off the image or for non-finite positions.
pub(crate) fn bilinear(image: &RgbImage, position: [f64; 2]) -> Option<[u8; 3]> {
    let (width, height) = image.dimensions();
    Tap::at(position, width, height)?.sample(image.as_raw())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn interpolates_between_centres_and_repeats_the_border() {
        let mut image = RgbImage::new(2, 2);
        image.put_pixel(0, 0, image::Rgb([0, 0, 0]));
        image.put_pixel(1, 0, image::Rgb([100, 200, 40]));
        image.put_pixel(0, 1, image::Rgb([0, 0, 0]));
        image.put_pixel(1, 1, image::Rgb([100, 200, 40]));
        assert_eq!(bilinear(&image, [0.5, 0.5]), Some([50, 100, 20]));
        assert_eq!(bilinear(&image, [1.0, 0.0]), Some([100, 200, 40]));
        assert_eq!(bilinear(&image, [1.4, -0.4]), Some([100, 200, 40]));
        assert_eq!(bilinear(&image, [1.5, 0.0]), None);
        assert_eq!(bilinear(&image, [-0.6, 0.0]), None);
        assert_eq!(bilinear(&image, [f64::NAN, 0.0]), None);
    }

    #[test]
    fn each_corner_weighs_by_its_distance_on_a_larger_image() {
        let image = RgbImage::from_fn(7, 5, |x, y| image::Rgb([(x * 30) as u8, (y * 50) as u8, 7]));
        // Halfway between columns 2 and 3 and a quarter of the way from row 3 to row 4.
        assert_eq!(bilinear(&image, [2.5, 3.25]), Some([75, 163, 7]));
        assert_eq!(bilinear(&image, [6.4, 4.4]), Some([180, 200, 7]));
        assert_eq!(Tap::NONE.sample(image.as_raw()), None);
    }
}
