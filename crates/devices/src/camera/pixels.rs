//! Pixel plumbing shared by the sources and the storage codecs: compressed bytes to `rgb8` /
//! `mono8` pixels, and red–blue swaps.

use image::{DynamicImage, ImageError, ImageFormat};

use super::frame::PixelEncoding;

/// Packed pixels as decoded from a PNG or JPEG: `mono8` for grey images, `rgb8` otherwise.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) struct Decoded {
    pub width: u32,
    pub height: u32,
    pub encoding: PixelEncoding,
    pub data: Vec<u8>,
}

impl From<DynamicImage> for Decoded {
    /// Grey stays grey (deeper or with alpha, it is cut to 8-bit grey); everything else becomes
    /// 8-bit RGB, alpha dropped: a camera frame has no transparency.
    fn from(image: DynamicImage) -> Self {
        let (width, height) = (image.width(), image.height());
        let (encoding, data) = match image {
            DynamicImage::ImageLuma8(grey) => (PixelEncoding::Mono8, grey.into_raw()),
            grey @ (DynamicImage::ImageLuma16(_)
            | DynamicImage::ImageLumaA8(_)
            | DynamicImage::ImageLumaA16(_)) => (PixelEncoding::Mono8, grey.to_luma8().into_raw()),
            DynamicImage::ImageRgb8(rgb) => (PixelEncoding::Rgb8, rgb.into_raw()),
            colour => (PixelEncoding::Rgb8, colour.to_rgb8().into_raw()),
        };
        Self {
            width,
            height,
            encoding,
            data,
        }
    }
}

/// Decodes PNG or JPEG `bytes` (`format` `None`: guessed from the bytes).
pub(crate) fn decode(bytes: &[u8], format: Option<ImageFormat>) -> Result<Decoded, ImageError> {
    let image = match format {
        Some(format) => image::load_from_memory_with_format(bytes, format)?,
        None => image::load_from_memory(bytes)?,
    };
    Ok(image.into())
}

/// Swaps the first and third byte of each 3-byte pixel: `rgb8` ↔ `bgr8`, in place.
pub(crate) fn swap_red_blue(data: &mut [u8]) {
    for pixel in data.chunks_exact_mut(3) {
        pixel.swap(0, 2);
    }
}
