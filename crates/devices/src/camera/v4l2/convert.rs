//! V4L2 buffers to packed pixels: pure functions, tested without a device.

use image::{ImageError, ImageFormat};
use thiserror::Error;

use crate::camera::frame::{Layout, PixelEncoding};
use crate::camera::pixels::{self, Decoded};

/// The pixel formats scanrig captures, with their V4L2 fourcc.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum V4l2Format {
    /// `YUYV` (YUV 4:2:2 packed): what every UVC webcam offers; converted to `rgb8`.
    Yuyv,
    /// `MJPG`: for sizes and rates USB 2 bandwidth cannot carry raw; decoded to `rgb8`.
    Mjpeg,
    /// `RGB3`: packed `rgb8`, row padding removed.
    Rgb,
}

impl V4l2Format {
    pub fn fourcc(self) -> [u8; 4] {
        match self {
            Self::Yuyv => *b"YUYV",
            Self::Mjpeg => *b"MJPG",
            Self::Rgb => *b"RGB3",
        }
    }

    fn name(self) -> &'static str {
        match self {
            Self::Yuyv => "YUYV",
            Self::Mjpeg => "MJPG",
            Self::Rgb => "RGB3",
        }
    }
}

/// A buffer that does not hold the image its format says.
#[derive(Debug, Error)]
pub(crate) enum ConvertError {
    #[error("{format} stride {stride_bytes} B is shorter than a row of {width} px")]
    ShortStride {
        format: &'static str,
        stride_bytes: usize,
        width: u32,
    },
    #[error("{format} buffer holds {got_bytes} B, {height} rows of {stride_bytes} B need more")]
    ShortBuffer {
        format: &'static str,
        got_bytes: usize,
        height: u32,
        stride_bytes: usize,
    },
    #[error("MJPG frame does not decode: {0}")]
    Jpeg(#[from] ImageError),
}

/// The frame a `format` buffer of `bytes` (the driver's `bytesused`) holds: `rgb8` (or `mono8`
/// for a grey MJPEG), packed.
pub(crate) fn to_pixels(
    format: V4l2Format,
    bytes: &[u8],
    width: u32,
    height: u32,
    stride_bytes: usize,
) -> Result<Decoded, ConvertError> {
    let (encoding, data) = match format {
        V4l2Format::Mjpeg => return Ok(pixels::decode(bytes, Some(ImageFormat::Jpeg))?),
        V4l2Format::Yuyv => {
            let rows = rows(format, bytes, width, height, stride_bytes, 2)?;
            (PixelEncoding::Rgb8, yuyv_to_rgb(rows, width, stride_bytes))
        }
        V4l2Format::Rgb => {
            let rows = rows(format, bytes, width, height, stride_bytes, 3)?;
            let layout = Layout {
                width,
                height,
                encoding: PixelEncoding::Rgb8,
                step_bytes: stride_bytes,
            };
            (PixelEncoding::Rgb8, layout.packed_data(rows).into_owned())
        }
    };
    Ok(Decoded {
        width,
        height,
        encoding,
        data,
    })
}

/// The `height × stride` bytes of a raw buffer, checked.
fn rows(
    format: V4l2Format,
    bytes: &[u8],
    width: u32,
    height: u32,
    stride_bytes: usize,
    bytes_per_pixel: usize,
) -> Result<&[u8], ConvertError> {
    if stride_bytes < width as usize * bytes_per_pixel {
        return Err(ConvertError::ShortStride {
            format: format.name(),
            stride_bytes,
            width,
        });
    }
    stride_bytes
        .checked_mul(height as usize)
        .and_then(|needed| bytes.get(..needed))
        .ok_or(ConvertError::ShortBuffer {
            format: format.name(),
            got_bytes: bytes.len(),
            height,
            stride_bytes,
        })
}

/// YUYV rows (`Y0 U Y1 V` per two pixels, rows `stride_bytes` apart, `width` even) to packed
/// `rgb8`, by BT.601 with limited ("studio") range — what UVC webcams send: Y 16–235 and
/// U, V 16–240 around 128. Integer arithmetic, rounded, clamped.
pub fn yuyv_to_rgb(rows: &[u8], width: u32, stride_bytes: usize) -> Vec<u8> {
    let row_bytes = width as usize * 2;
    let mut rgb = Vec::with_capacity(rows.len() / 2 * 3);
    for row in rows.chunks(stride_bytes.max(1)) {
        for quad in row.get(..row_bytes).unwrap_or(row).chunks_exact(4) {
            let (u, v) = (quad[1], quad[3]);
            rgb.extend(bt601_limited(quad[0], u, v));
            rgb.extend(bt601_limited(quad[2], u, v));
        }
    }
    rgb
}

/// One pixel: `R = 1.164 (Y − 16) + 1.596 (V − 128)`, `G = 1.164 (Y − 16) − 0.392 (U − 128) −
/// 0.813 (V − 128)`, `B = 1.164 (Y − 16) + 2.017 (U − 128)`, in 8.8 fixed point.
fn bt601_limited(y: u8, u: u8, v: u8) -> [u8; 3] {
    let c = 298 * (i32::from(y) - 16);
    let d = i32::from(u) - 128;
    let e = i32::from(v) - 128;
    let clamp = |x: i32| ((x + 128) >> 8).clamp(0, 255) as u8;
    [
        clamp(c + 409 * e),
        clamp(c - 100 * d - 208 * e),
        clamp(c + 516 * d),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn yuyv_reference_colours() {
        // Black, white, and the BT.601 limited-range codes of pure red, green and blue
        // (Y, U, V from the standard's matrix), two pixels each.
        let cases: [([u8; 3], [u8; 3]); 5] = [
            ([16, 128, 128], [0, 0, 0]),
            ([235, 128, 128], [255, 255, 255]),
            ([81, 90, 240], [255, 0, 0]),
            ([145, 54, 34], [0, 255, 0]),
            ([41, 240, 110], [0, 0, 255]),
        ];
        for ([y, u, v], expected) in cases {
            let rgb = yuyv_to_rgb(&[y, u, y, v], 2, 4);
            for pixel in rgb.chunks(3) {
                for (got, want) in pixel.iter().zip(expected) {
                    assert!(
                        got.abs_diff(want) <= 2,
                        "YUV {y},{u},{v}: {pixel:?} vs {expected:?}"
                    );
                }
            }
        }
    }

    #[test]
    fn yuyv_rows_skip_padding_and_keep_each_pixels_luma() {
        // 2×2 pixels, stride 6 (2 bytes padding), grey with different Y per pixel.
        let buffer = [16, 128, 235, 128, 0xAA, 0xAA, 126, 128, 16, 128, 0xAA, 0xAA];
        let frame = to_pixels(V4l2Format::Yuyv, &buffer, 2, 2, 6).unwrap();
        assert_eq!(frame.encoding, PixelEncoding::Rgb8);
        let grey: Vec<u8> = frame.data.chunks(3).map(|p| p[0]).collect();
        assert_eq!(grey, [0, 255, 128, 0]);
        assert!(frame.data.chunks(3).all(|p| p[0] == p[1] && p[1] == p[2]));
    }

    #[test]
    fn rgb3_drops_padding() {
        let buffer = [1, 2, 3, 4, 5, 6, 0, 7, 8, 9, 10, 11, 12, 0];
        let frame = to_pixels(V4l2Format::Rgb, &buffer, 2, 2, 7).unwrap();
        assert_eq!(frame.data, [1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12]);
    }

    #[test]
    fn short_buffers_and_strides_are_errors() {
        let err = to_pixels(V4l2Format::Yuyv, &[0; 10], 2, 2, 6).unwrap_err();
        assert!(
            err.to_string().contains("holds 10 B, 2 rows of 6 B"),
            "{err}"
        );
        let err = to_pixels(V4l2Format::Rgb, &[0; 100], 4, 2, 10).unwrap_err();
        assert!(err.to_string().contains("stride 10 B"), "{err}");
        let err = to_pixels(V4l2Format::Mjpeg, b"not a jpeg", 4, 2, 0).unwrap_err();
        assert!(
            err.to_string().starts_with("MJPG frame does not decode"),
            "{err}"
        );
    }

    #[test]
    fn mjpeg_decodes_to_rgb() {
        let image = image::RgbImage::from_pixel(16, 8, image::Rgb([200, 40, 40]));
        let mut jpeg = Vec::new();
        image::codecs::jpeg::JpegEncoder::new_with_quality(&mut jpeg, 90)
            .encode_image(&image)
            .unwrap();
        let frame = to_pixels(V4l2Format::Mjpeg, &jpeg, 16, 8, 0).unwrap();
        assert_eq!((frame.width, frame.height), (16, 8));
        assert_eq!(frame.encoding, PixelEncoding::Rgb8);
        assert!(frame.data[0].abs_diff(200) < 8);
    }
}
