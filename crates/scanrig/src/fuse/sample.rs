//! Bilinear sampling of an RGB image at a sub-pixel position (pixel centres at integers).
//!
//! A projected point or a rectified pixel rarely lands on a pixel centre; taking the nearest
//! pixel would shift colours by up to half a pixel and make rectified edges jagged.

use image::RgbImage;

use super::round;

/// The colour at (u, v), interpolated between the four nearest pixel centres; positions in
/// the half-pixel border (−0.5 … 0, size − 1 … size − 0.5) repeat the edge pixels. `None`
/// off the image or for non-finite positions.
pub(crate) fn bilinear(image: &RgbImage, [u, v]: [f64; 2]) -> Option<[u8; 3]> {
    let (w, h) = image.dimensions();
    let inside = |x: f64, size: u32| (-0.5..f64::from(size) - 0.5).contains(&x);
    if !(inside(u, w) && inside(v, h)) {
        return None;
    }
    let (x0, y0) = (round::floor(u), round::floor(v));
    let (fx, fy) = ((u - x0) as f32, (v - y0) as f32);
    let clamp = |i: f64, size: u32| i.clamp(0.0, f64::from(size - 1)) as u32;
    let (xa, xb) = (clamp(x0, w), clamp(x0 + 1.0, w));
    let (ya, yb) = (clamp(y0, h), clamp(y0 + 1.0, h));
    let p = |x: u32, y: u32| image.get_pixel(x, y).0.map(f32::from);
    let (p00, p10, p01, p11) = (p(xa, ya), p(xb, ya), p(xa, yb), p(xb, yb));
    Some(std::array::from_fn(|c| {
        let top = p00[c] + (p10[c] - p00[c]) * fx;
        let bottom = p01[c] + (p11[c] - p01[c]) * fx;
        // Float-to-int casts saturate, so this rounds and clips to 0..=255.
        (top + (bottom - top) * fy + 0.5) as u8
    }))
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
}
