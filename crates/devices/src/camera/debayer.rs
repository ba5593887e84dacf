//! Bilinear demosaicing of Bayer frames, for replay (recordings keep the mosaic raw).
//!
//! A photosite keeps its own colour; each missing colour is the rounded mean of the sites of
//! that colour in its 3×3 neighbourhood. On a Bayer grid that is exactly bilinear
//! interpolation — green from the 4 orthogonal neighbours, red/blue on a green site from the
//! 2 neighbours in the row or column that carries them, red on blue (and blue on red) from
//! the 4 diagonals — and at the borders it is the mean of the neighbours that exist.

use super::encode::{EncodeError, image_layout};
use super::frame::{BayerPattern, Layout};
use scanrig_log::msg::sensor_msgs::Image;

/// An `rgb8` image (packed, same header) from a `bayer_*8` one.
pub fn debayer(image: &Image) -> Result<Image, EncodeError> {
    let layout = image_layout(image)?;
    let Some(pattern) = layout.encoding.bayer_pattern() else {
        return Err(EncodeError::NotBayer {
            stamp_ns: image.header.stamp.as_nanos(),
            encoding: layout.encoding,
        });
    };
    Ok(Image {
        header: image.header.clone(),
        height: image.height,
        width: image.width,
        encoding: "rgb8".to_owned(),
        is_bigendian: 0,
        step: image.width * 3,
        data: demosaic(&layout, &image.data, pattern),
    })
}

const RED: usize = 0;
const GREEN: usize = 1;
const BLUE: usize = 2;

/// The colour (channel index) of the photosite at `(y % 2, x % 2)`.
fn tile(pattern: BayerPattern) -> [[usize; 2]; 2] {
    match pattern {
        BayerPattern::Rggb => [[RED, GREEN], [GREEN, BLUE]],
        BayerPattern::Bggr => [[BLUE, GREEN], [GREEN, RED]],
        BayerPattern::Gbrg => [[GREEN, BLUE], [RED, GREEN]],
        BayerPattern::Grbg => [[GREEN, RED], [BLUE, GREEN]],
    }
}

/// Packed rgb8 from a mosaic whose `layout` was checked against `data` (so every index below
/// is in bounds). A colour with no site in reach (only in images 1 px wide or high) is 0.
fn demosaic(layout: &Layout, data: &[u8], pattern: BayerPattern) -> Vec<u8> {
    let tile = tile(pattern);
    let (width, height) = (layout.width as usize, layout.height as usize);
    let site = |x: usize, y: usize| u32::from(data[y * layout.step_bytes + x]);
    let mut rgb = Vec::with_capacity(width * height * 3);
    for y in 0..height {
        for x in 0..width {
            let mut sum = [0u32; 3];
            let mut count = [0u32; 3];
            for ny in y.saturating_sub(1)..=(y + 1).min(height - 1) {
                for nx in x.saturating_sub(1)..=(x + 1).min(width - 1) {
                    let colour = tile[ny % 2][nx % 2];
                    sum[colour] += site(nx, ny);
                    count[colour] += 1;
                }
            }
            let own = tile[y % 2][x % 2];
            for colour in [RED, GREEN, BLUE] {
                let value = if colour == own {
                    site(x, y)
                } else {
                    (sum[colour] + count[colour] / 2)
                        .checked_div(count[colour])
                        .unwrap_or(0)
                };
                rgb.push(value as u8);
            }
        }
    }
    rgb
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::PixelEncoding;
    use scanrig_log::msg::std_msgs::Header;

    const BAYER: [PixelEncoding; 4] = [
        PixelEncoding::BayerRggb8,
        PixelEncoding::BayerBggr8,
        PixelEncoding::BayerGbrg8,
        PixelEncoding::BayerGrbg8,
    ];

    /// The mosaic a sensor with `encoding`'s filter would see of `colour_at(x, y)`, rows
    /// padded by 3 bytes.
    fn mosaic(
        encoding: PixelEncoding,
        width: u32,
        height: u32,
        colour_at: impl Fn(usize, usize) -> [u8; 3],
    ) -> Image {
        let tile = tile(encoding.bayer_pattern().unwrap());
        let step = width as usize + 3;
        let mut data = vec![0u8; step * height as usize];
        for y in 0..height as usize {
            for x in 0..width as usize {
                data[y * step + x] = colour_at(x, y)[tile[y % 2][x % 2]];
            }
        }
        Image {
            header: Header::new(42, "camera_optical"),
            height,
            width,
            encoding: encoding.ros_name().into(),
            is_bigendian: 0,
            step: step as u32,
            data,
        }
    }

    fn pixel(image: &Image, x: usize, y: usize) -> [u8; 3] {
        let at = (y * image.width as usize + x) * 3;
        [image.data[at], image.data[at + 1], image.data[at + 2]]
    }

    #[test]
    fn a_uniform_colour_comes_back_everywhere() {
        for encoding in BAYER {
            let rgb = debayer(&mosaic(encoding, 7, 5, |_, _| [200, 100, 50])).unwrap();
            assert_eq!(rgb.encoding, "rgb8");
            assert_eq!(rgb.step, 21);
            assert_eq!(rgb.header, Header::new(42, "camera_optical"));
            assert!(
                rgb.data.chunks(3).all(|p| p == [200, 100, 50]),
                "{encoding}"
            );
        }
    }

    #[test]
    fn linear_ramps_are_exact_inside() {
        let ramp = |x: usize, y: usize| {
            [
                (10 + 2 * x + 3 * y) as u8,
                (20 + 3 * x + y) as u8,
                (30 + x + 2 * y) as u8,
            ]
        };
        for encoding in BAYER {
            let rgb = debayer(&mosaic(encoding, 12, 9, ramp)).unwrap();
            for y in 1..8 {
                for x in 1..11 {
                    assert_eq!(pixel(&rgb, x, y), ramp(x, y), "{encoding} at ({x}, {y})");
                }
            }
        }
    }

    #[test]
    fn a_2x2_rggb_tile_by_hand() {
        let image = Image {
            header: Header::new(0, "c"),
            height: 2,
            width: 2,
            encoding: "bayer_rggb8".into(),
            is_bigendian: 0,
            step: 2,
            data: vec![10, 20, 30, 40],
        };
        let rgb = debayer(&image).unwrap();
        assert_eq!(
            rgb.data,
            [10, 25, 40, 10, 20, 40, 10, 30, 40, 10, 25, 40].to_vec()
        );
    }

    #[test]
    fn non_bayer_input_is_refused() {
        let mut image = mosaic(PixelEncoding::BayerRggb8, 4, 4, |_, _| [0; 3]);
        image.encoding = "mono8".into();
        let err = debayer(&image).unwrap_err();
        assert!(
            err.to_string().contains("mono8, not a Bayer mosaic"),
            "{err}"
        );
        image.encoding = "bayer_rggb8".into();
        image.data.pop();
        assert!(matches!(
            debayer(&image).unwrap_err(),
            EncodeError::ImageLayout { .. }
        ));
    }
}
