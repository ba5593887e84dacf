//! Any recorded image as packed RGB, the form fusion samples colours from.

use super::debayer::debayer;
use super::encode::{EncodeError, decode_compressed, image_layout};
use super::frame::PixelEncoding;
use scanrig_core::contract::topics::{CAMERA_COMPRESSED, CAMERA_RAW};
use scanrig_log::msg::sensor_msgs::{CompressedImage, Image};

/// A recorded camera message of either image topic.
#[derive(Debug, Clone)]
pub enum RecordedImage {
    /// `/camera/image_raw`.
    Raw(Image),
    /// `/camera/image_raw/compressed`.
    Compressed(CompressedImage),
}

impl RecordedImage {
    /// The topic such a message is recorded on.
    pub fn topic(&self) -> &'static str {
        match self {
            RecordedImage::Raw(_) => CAMERA_RAW,
            RecordedImage::Compressed(_) => CAMERA_COMPRESSED,
        }
    }

    /// The capture stamp (`header.stamp`), host-base ns.
    pub fn stamp_ns(&self) -> i64 {
        match self {
            RecordedImage::Raw(m) => m.header.stamp.as_nanos(),
            RecordedImage::Compressed(m) => m.header.stamp.as_nanos(),
        }
    }

    /// Decoded (PNG/JPEG), debayered (`bayer_*8`) and converted to packed RGB.
    pub fn to_rgb(&self) -> Result<image::RgbImage, EncodeError> {
        match self {
            RecordedImage::Raw(image) => to_rgb(image),
            RecordedImage::Compressed(msg) => to_rgb(&decode_compressed(msg)?),
        }
    }
}

/// `image` (rgb8, bgr8, mono8 or a Bayer mosaic, any row padding) as packed RGB.
pub fn to_rgb(image: &Image) -> Result<image::RgbImage, EncodeError> {
    let layout = image_layout(image)?;
    let debayered;
    let (layout, data) = if layout.encoding.bayer_pattern().is_some() {
        debayered = debayer(image)?;
        (image_layout(&debayered)?, &debayered.data)
    } else {
        (layout, &image.data)
    };
    let packed = layout.packed_data(data);
    let rgb: Vec<u8> = match layout.encoding {
        PixelEncoding::Rgb8 => packed.into_owned(),
        PixelEncoding::Bgr8 => packed
            .chunks_exact(3)
            .flat_map(|p| [p[2], p[1], p[0]])
            .collect(),
        // Bayer mosaics were debayered above, so only grey remains.
        _ => packed.iter().flat_map(|&v| [v, v, v]).collect(),
    };
    image::RgbImage::from_raw(layout.width, layout.height, rgb).ok_or(
        EncodeError::UnknownEncoding {
            stamp_ns: image.header.stamp.as_nanos(),
            encoding: image.encoding.clone(),
        },
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use scanrig_log::msg::std_msgs::Header;

    fn image(encoding: &str, width: u32, step: u32, data: Vec<u8>) -> Image {
        Image {
            header: Header::new(5, "camera_optical"),
            height: data.len() as u32 / step,
            width,
            encoding: encoding.into(),
            is_bigendian: 0,
            step,
            data,
        }
    }

    #[test]
    fn every_encoding_becomes_the_same_rgb() {
        let rgb = to_rgb(&image("rgb8", 2, 7, vec![1, 2, 3, 4, 5, 6, 0])).expect("rgb8");
        assert_eq!(rgb.as_raw(), &[1, 2, 3, 4, 5, 6]);
        let bgr = to_rgb(&image("bgr8", 2, 6, vec![3, 2, 1, 6, 5, 4])).expect("bgr8");
        assert_eq!(bgr.as_raw(), &[1, 2, 3, 4, 5, 6]);
        let mono = to_rgb(&image("mono8", 2, 2, vec![7, 9])).expect("mono8");
        assert_eq!(mono.as_raw(), &[7, 7, 7, 9, 9, 9]);
    }

    #[test]
    fn a_bayer_mosaic_of_one_colour_debayers_to_that_colour() {
        // RGGB tiles of (200, 100, 50): every site of a colour holds that colour's value.
        let tile = |x: usize, y: usize| match (x % 2, y % 2) {
            (0, 0) => 200,
            (1, 1) => 50,
            _ => 100,
        };
        let data = (0..16).map(|i| tile(i % 4, i / 4)).collect();
        let rgb = to_rgb(&image("bayer_rggb8", 4, 4, data)).expect("bayer");
        assert!(
            rgb.pixels().all(|p| p.0 == [200, 100, 50]),
            "{:?}",
            rgb.as_raw()
        );
    }

    #[test]
    fn a_short_buffer_is_an_error_not_a_panic() {
        let mut bad = image("rgb8", 2, 6, vec![1, 2, 3, 4, 5, 6]);
        bad.data.pop();
        assert!(to_rgb(&bad).is_err());
    }
}
