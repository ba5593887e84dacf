//! Storage encoding: what the recorder calls per frame to get the message it writes
//! ([`encode`]), and the way back for replay ([`decode_compressed`]).
//!
//! Raw storage keeps the frame as delivered (`bayer_*8` stays a mosaic; `super::debayer`
//! colours it at replay). PNG is lossless, so a PNG recording decodes to the very bytes the
//! camera gave (row padding aside). JPEG is lossy and refuses Bayer frames: it would smear
//! the mosaic's colour sites into each other before they could be debayered.
//!
//! `CompressedImage.format` follows ROS's `compressed_image_transport`:
//! `"<original encoding>; <png|jpeg> compressed [bgr8]"` (e.g. `"bayer_rggb8; png
//! compressed"`, `"rgb8; jpeg compressed bgr8"`), so ROS tools restore the original encoding
//! and Foxglove / rerun show the image. The trailing `bgr8` is ROS's name for the order
//! OpenCV decodes colour into; the payload is an ordinary PNG/JPEG file. Plain `"png"` and
//! `"jpeg"` from other writers are read too.

use image::codecs::jpeg::JpegEncoder;
use image::codecs::png::{CompressionType, FilterType, PngEncoder};
use image::{ExtendedColorType, ImageEncoder, ImageError, ImageFormat};
use thiserror::Error;

use super::frame::{Frame, Layout, LayoutError, PixelEncoding};
use super::pixels;
use scanrig_log::msg::sensor_msgs::{CompressedImage, Image};
use scanrig_log::msg::std_msgs::Header;

use scanrig_core::contract::topics::{CAMERA_COMPRESSED, CAMERA_RAW};

/// How frames are stored, from the rig config.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Storage {
    /// `sensor_msgs/Image`, bytes as delivered.
    Raw,
    /// `sensor_msgs/CompressedImage`, lossless.
    Png,
    /// `sensor_msgs/CompressedImage`, lossy; `quality` 1–100 (libjpeg's scale).
    Jpeg { quality: u8 },
}

impl Storage {
    /// The topic this storage writes to.
    pub fn topic(self) -> &'static str {
        match self {
            Self::Raw => CAMERA_RAW,
            Self::Png | Self::Jpeg { .. } => CAMERA_COMPRESSED,
        }
    }
}

/// A frame as a message, ready for CDR.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum StoredImage {
    Raw(Image),
    Compressed(CompressedImage),
}

/// What went wrong storing or restoring an image; names the frame or message.
#[derive(Debug, Error)]
pub enum EncodeError {
    #[error("frame {sequence}: {source}")]
    Layout {
        sequence: u64,
        #[source]
        source: LayoutError,
    },
    #[error("JPEG quality {quality} is outside 1..=100")]
    JpegQuality { quality: u8 },
    #[error(
        "frame {sequence} is {encoding}: JPEG would smear the mosaic before debayering; \
         store Bayer frames raw or as PNG"
    )]
    LossyBayer {
        sequence: u64,
        encoding: PixelEncoding,
    },
    #[error("frame {sequence}: {codec} encoding failed: {source}")]
    Compress {
        sequence: u64,
        codec: &'static str,
        #[source]
        source: ImageError,
    },
    #[error(
        "image stamped {stamp_ns} ns: format {format:?} is not png or jpeg \
         (nor ROS's \"<encoding>; <png|jpeg> compressed …\")"
    )]
    UnknownFormat { stamp_ns: i64, format: String },
    #[error("image stamped {stamp_ns} ns: encoding {encoding:?} is not one scanrig handles")]
    UnknownEncoding { stamp_ns: i64, encoding: String },
    #[error("image stamped {stamp_ns} ns ({format}): does not decode: {source}")]
    Decompress {
        stamp_ns: i64,
        format: String,
        #[source]
        source: ImageError,
    },
    #[error("image stamped {stamp_ns} ns: decodes as {decoded}, but its format says {original}")]
    ChannelMismatch {
        stamp_ns: i64,
        decoded: PixelEncoding,
        original: PixelEncoding,
    },
    #[error("image stamped {stamp_ns} ns: {source}")]
    ImageLayout {
        stamp_ns: i64,
        #[source]
        source: LayoutError,
    },
    #[error("image stamped {stamp_ns} ns is {encoding}, not a Bayer mosaic")]
    NotBayer {
        stamp_ns: i64,
        encoding: PixelEncoding,
    },
}

/// Turns `frame` into the message for `storage`, stamped with its capture stamp, in
/// `frame_id` (the camera's optical frame).
pub fn encode(frame: Frame, frame_id: &str, storage: Storage) -> Result<StoredImage, EncodeError> {
    let layout = frame.check_layout().map_err(|source| EncodeError::Layout {
        sequence: frame.sequence,
        source,
    })?;
    let header = Header::new(frame.capture_stamp_ns, frame_id);
    let codec = match storage {
        Storage::Raw => {
            return Ok(StoredImage::Raw(Image {
                header,
                height: frame.height,
                width: frame.width,
                encoding: frame.encoding.ros_name().to_owned(),
                is_bigendian: 0,
                step: frame.step,
                data: frame.data,
            }));
        }
        Storage::Png => Codec::Png,
        Storage::Jpeg { quality } if (1..=100).contains(&quality) => Codec::Jpeg { quality },
        Storage::Jpeg { quality } => return Err(EncodeError::JpegQuality { quality }),
    };
    if matches!(codec, Codec::Jpeg { .. }) && frame.encoding.bayer_pattern().is_some() {
        return Err(EncodeError::LossyBayer {
            sequence: frame.sequence,
            encoding: frame.encoding,
        });
    }
    let data = compress(&frame, &layout, codec).map_err(|source| EncodeError::Compress {
        sequence: frame.sequence,
        codec: codec.name(),
        source,
    })?;
    Ok(StoredImage::Compressed(CompressedImage {
        header,
        format: format_string(frame.encoding, codec),
        data,
    }))
}

/// Decodes a `CompressedImage` back to packed pixels in its original encoding (a Bayer
/// mosaic stays one), keeping its header. Without an original encoding in `format`, grey
/// images come back `mono8` and the rest `rgb8`.
pub fn decode_compressed(msg: &CompressedImage) -> Result<Image, EncodeError> {
    let stamp_ns = msg.header.stamp.as_nanos();
    let (original, format) = parse_format(&msg.format, stamp_ns)?;
    let mut decoded =
        pixels::decode(&msg.data, Some(format)).map_err(|source| EncodeError::Decompress {
            stamp_ns,
            format: msg.format.clone(),
            source,
        })?;
    let encoding = original.unwrap_or(decoded.encoding);
    if encoding.bytes_per_pixel() != decoded.encoding.bytes_per_pixel() {
        return Err(EncodeError::ChannelMismatch {
            stamp_ns,
            decoded: decoded.encoding,
            original: encoding,
        });
    }
    if encoding == PixelEncoding::Bgr8 {
        pixels::swap_red_blue(&mut decoded.data);
    }
    Ok(Image {
        header: msg.header.clone(),
        height: decoded.height,
        width: decoded.width,
        encoding: encoding.ros_name().to_owned(),
        is_bigendian: 0,
        step: decoded.width * encoding.bytes_per_pixel() as u32,
        data: decoded.data,
    })
}

/// The pixel layout of an `Image` message, checked against its data.
pub(crate) fn image_layout(image: &Image) -> Result<Layout, EncodeError> {
    let stamp_ns = image.header.stamp.as_nanos();
    let encoding = PixelEncoding::from_ros_name(&image.encoding).ok_or_else(|| {
        EncodeError::UnknownEncoding {
            stamp_ns,
            encoding: image.encoding.clone(),
        }
    })?;
    let layout = Layout {
        width: image.width,
        height: image.height,
        encoding,
        step_bytes: image.step as usize,
    };
    layout
        .check(image.data.len())
        .map_err(|source| EncodeError::ImageLayout { stamp_ns, source })?;
    Ok(layout)
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Codec {
    Png,
    Jpeg { quality: u8 },
}

impl Codec {
    fn name(self) -> &'static str {
        match self {
            Self::Png => "png",
            Self::Jpeg { .. } => "jpeg",
        }
    }
}

/// `compressed_image_transport`'s format string (see the module docs).
fn format_string(encoding: PixelEncoding, codec: Codec) -> String {
    let codec = codec.name();
    if encoding.bytes_per_pixel() == 3 {
        format!("{encoding}; {codec} compressed bgr8")
    } else {
        format!("{encoding}; {codec} compressed")
    }
}

/// The original encoding (if the format names one) and the codec of a `format` string.
fn parse_format(
    format: &str,
    stamp_ns: i64,
) -> Result<(Option<PixelEncoding>, ImageFormat), EncodeError> {
    let (original, rest) = match format.split_once(';') {
        Some((original, rest)) => (Some(original.trim()), rest),
        None => (None, format),
    };
    let codec = match rest.split_whitespace().next().map(str::to_ascii_lowercase) {
        Some(word) if word == "png" => ImageFormat::Png,
        Some(word) if word == "jpeg" || word == "jpg" => ImageFormat::Jpeg,
        _ => {
            return Err(EncodeError::UnknownFormat {
                stamp_ns,
                format: format.to_owned(),
            });
        }
    };
    let original = original
        .map(|name| {
            PixelEncoding::from_ros_name(name).ok_or_else(|| EncodeError::UnknownEncoding {
                stamp_ns,
                encoding: name.to_owned(),
            })
        })
        .transpose()?;
    Ok((original, codec))
}

/// The frame's pixels as a PNG / JPEG file: colour as RGB, grey and Bayer as 8-bit grey.
fn compress(frame: &Frame, layout: &Layout, codec: Codec) -> Result<Vec<u8>, ImageError> {
    let mut packed = layout.packed_data(&frame.data);
    let colour = match frame.encoding {
        PixelEncoding::Rgb8 => ExtendedColorType::Rgb8,
        PixelEncoding::Bgr8 => {
            pixels::swap_red_blue(packed.to_mut());
            ExtendedColorType::Rgb8
        }
        _ => ExtendedColorType::L8,
    };
    let mut out = Vec::new();
    let (width, height) = (frame.width, frame.height);
    match codec {
        // Fast: the recorder compresses every frame live on a small machine; PNG stays
        // lossless at any level, only the size changes.
        Codec::Png => {
            PngEncoder::new_with_quality(&mut out, CompressionType::Fast, FilterType::Adaptive)
                .write_image(&packed, width, height, colour)?
        }
        Codec::Jpeg { quality } => JpegEncoder::new_with_quality(&mut out, quality)
            .write_image(&packed, width, height, colour)?,
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A smooth test card (JPEG-friendly: no value wraps), `step` padded by 2 bytes per row.
    fn frame(encoding: PixelEncoding) -> Frame {
        let (width, height) = (40u32, 30u32);
        let bpp = encoding.bytes_per_pixel();
        let step = width as usize * bpp + 2;
        let mut data = vec![0u8; step * height as usize];
        for y in 0..height as usize {
            for x in 0..width as usize {
                for c in 0..bpp {
                    data[y * step + x * bpp + c] = (40 + 2 * x + 2 * y + 30 * c) as u8;
                }
            }
        }
        Frame {
            width,
            height,
            encoding,
            step: step as u32,
            data,
            capture_stamp_ns: 1_700_000_000_123_456_789,
            device_stamp_ns: None,
            sequence: 12,
        }
    }

    fn compressed(frame: Frame, storage: Storage) -> CompressedImage {
        match encode(frame, "camera_optical", storage).unwrap() {
            StoredImage::Compressed(msg) => msg,
            StoredImage::Raw(_) => panic!("raw for {storage:?}"),
        }
    }

    #[test]
    fn raw_keeps_the_frame_as_delivered() {
        let sent = frame(PixelEncoding::BayerGrbg8);
        let StoredImage::Raw(image) = encode(sent.clone(), "camera_optical", Storage::Raw).unwrap()
        else {
            panic!("not raw");
        };
        assert_eq!(image.encoding, "bayer_grbg8");
        assert_eq!((image.width, image.height, image.step), (40, 30, 42));
        assert_eq!(image.data, sent.data);
        assert_eq!(image.header.stamp.as_nanos(), sent.capture_stamp_ns);
        assert_eq!(image.header.frame_id, "camera_optical");
        assert_eq!(Storage::Raw.topic(), "/camera/image_raw");
    }

    #[test]
    fn png_round_trips_exactly_for_every_encoding() {
        for encoding in PixelEncoding::ALL {
            let sent = frame(encoding);
            let msg = compressed(sent.clone(), Storage::Png);
            assert!(
                msg.format
                    .starts_with(&format!("{encoding}; png compressed"))
            );
            let image = decode_compressed(&msg).unwrap();
            assert_eq!(image.encoding, encoding.ros_name());
            assert_eq!(image.header, msg.header);
            let layout = sent.check_layout().unwrap();
            assert_eq!(image.data, &*layout.packed_data(&sent.data), "{encoding}");
        }
    }

    #[test]
    fn jpeg_round_trips_within_tolerance() {
        for encoding in [
            PixelEncoding::Rgb8,
            PixelEncoding::Bgr8,
            PixelEncoding::Mono8,
        ] {
            let sent = frame(encoding);
            let msg = compressed(sent.clone(), Storage::Jpeg { quality: 95 });
            assert_eq!(Storage::Jpeg { quality: 95 }.topic(), CAMERA_COMPRESSED);
            let image = decode_compressed(&msg).unwrap();
            assert_eq!(image.encoding, encoding.ros_name());
            let packed = sent
                .check_layout()
                .unwrap()
                .packed_data(&sent.data)
                .into_owned();
            let worst = packed
                .iter()
                .zip(&image.data)
                .map(|(a, b)| a.abs_diff(*b))
                .max()
                .unwrap();
            assert!(worst <= 8, "{encoding}: worst error {worst}");
        }
    }

    #[test]
    fn jpeg_refuses_bayer_and_bad_quality() {
        let err = encode(
            frame(PixelEncoding::BayerRggb8),
            "c",
            Storage::Jpeg { quality: 90 },
        )
        .unwrap_err();
        assert!(err.to_string().contains("frame 12 is bayer_rggb8"), "{err}");
        let err = encode(
            frame(PixelEncoding::Rgb8),
            "c",
            Storage::Jpeg { quality: 0 },
        )
        .unwrap_err();
        assert!(
            matches!(err, EncodeError::JpegQuality { quality: 0 }),
            "{err}"
        );
    }

    #[test]
    fn a_frame_with_short_data_is_refused() {
        let mut bad = frame(PixelEncoding::Mono8);
        bad.data.truncate(10);
        let err = encode(bad, "c", Storage::Png).unwrap_err();
        assert!(err.to_string().starts_with("frame 12:"), "{err}");
    }

    #[test]
    fn plain_formats_decode_as_found() {
        let mut msg = compressed(frame(PixelEncoding::Mono8), Storage::Png);
        msg.format = "png".into();
        assert_eq!(decode_compressed(&msg).unwrap().encoding, "mono8");
        let mut msg = compressed(frame(PixelEncoding::Rgb8), Storage::Jpeg { quality: 80 });
        msg.format = "JPEG".into();
        assert_eq!(decode_compressed(&msg).unwrap().encoding, "rgb8");
    }

    #[test]
    fn bad_messages_give_clear_errors() {
        let good = compressed(frame(PixelEncoding::Rgb8), Storage::Png);
        let with = |format: &str, data: &[u8]| CompressedImage {
            format: format.into(),
            data: data.to_vec(),
            ..good.clone()
        };
        let cases = [
            (with("tiff", &good.data), "\"tiff\" is not png or jpeg"),
            (with("rgba16; png compressed", &good.data), "\"rgba16\""),
            (with("png", b"not a png"), "does not decode"),
            (
                with("mono8; png compressed", &good.data),
                "decodes as rgb8, but its format says mono8",
            ),
        ];
        for (msg, expected) in cases {
            let err = decode_compressed(&msg).unwrap_err();
            let text = err.to_string();
            assert!(text.contains(expected), "{text} vs {expected}");
            assert!(text.contains("1700000000123456789 ns"), "{text}");
        }
    }
}
