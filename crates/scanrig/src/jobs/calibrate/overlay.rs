//! Reprojection overlays: marks drawn on a camera image to compare where a point was
//! detected or picked with where the calibrated model puts it.

use image::{Rgb, RgbImage};

/// Sets one pixel, ignoring positions outside the image.
fn put(img: &mut RgbImage, x: i64, y: i64, colour: Rgb<u8>) {
    if let (Ok(x), Ok(y)) = (u32::try_from(x), u32::try_from(y))
        && x < img.width()
        && y < img.height()
    {
        img.put_pixel(x, y, colour);
    }
}

/// A cross of arms `arm` px long centred on `[u, v]`.
pub(super) fn draw_cross(img: &mut RgbImage, [u, v]: [f64; 2], arm: i64, colour: Rgb<u8>) {
    if !(u.is_finite() && v.is_finite()) {
        return;
    }
    let (x, y) = (u.round() as i64, v.round() as i64);
    for d in -arm..=arm {
        put(img, x + d, y, colour);
        put(img, x, y + d, colour);
    }
}

/// A circle of `radius` px around `[u, v]`, 32 dots.
pub(super) fn draw_circle(img: &mut RgbImage, [u, v]: [f64; 2], radius: f64, colour: Rgb<u8>) {
    if !(u.is_finite() && v.is_finite()) {
        return;
    }
    for k in 0..32 {
        let a = f64::from(k) * std::f64::consts::TAU / 32.0;
        put(
            img,
            (u + radius * a.cos()).round() as i64,
            (v + radius * a.sin()).round() as i64,
            colour,
        );
    }
}
