//! One captured image and its pixel layout.

use std::borrow::Cow;

use thiserror::Error;

/// How the bytes of a [`Frame`] encode pixels, named as ROS names them
/// (`sensor_msgs/image_encodings.hpp`), so a frame becomes a `sensor_msgs/Image` unchanged.
///
/// Bayer mosaics are kept as delivered (one byte per photosite) and debayered at replay:
/// recording never throws away what the sensor measured.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[cfg_attr(test, derive(proptest_derive::Arbitrary))]
pub enum PixelEncoding {
    Rgb8,
    Bgr8,
    Mono8,
    BayerRggb8,
    BayerBggr8,
    BayerGbrg8,
    BayerGrbg8,
}

/// The 2×2 colour filter tile of a Bayer sensor, read row by row from the top-left photosite.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum BayerPattern {
    Rggb,
    Bggr,
    Gbrg,
    Grbg,
}

impl PixelEncoding {
    pub const ALL: [Self; 7] = [
        Self::Rgb8,
        Self::Bgr8,
        Self::Mono8,
        Self::BayerRggb8,
        Self::BayerBggr8,
        Self::BayerGbrg8,
        Self::BayerGrbg8,
    ];

    /// The ROS `encoding` string.
    pub fn ros_name(self) -> &'static str {
        match self {
            Self::Rgb8 => "rgb8",
            Self::Bgr8 => "bgr8",
            Self::Mono8 => "mono8",
            Self::BayerRggb8 => "bayer_rggb8",
            Self::BayerBggr8 => "bayer_bggr8",
            Self::BayerGbrg8 => "bayer_gbrg8",
            Self::BayerGrbg8 => "bayer_grbg8",
        }
    }

    /// The encoding whose ROS name is `name`, if scanrig handles it.
    pub fn from_ros_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|e| e.ros_name() == name)
    }

    /// Bytes per pixel (per photosite for Bayer).
    pub fn bytes_per_pixel(self) -> usize {
        match self {
            Self::Rgb8 | Self::Bgr8 => 3,
            _ => 1,
        }
    }

    /// The filter tile for Bayer encodings, `None` for the others.
    pub fn bayer_pattern(self) -> Option<BayerPattern> {
        match self {
            Self::BayerRggb8 => Some(BayerPattern::Rggb),
            Self::BayerBggr8 => Some(BayerPattern::Bggr),
            Self::BayerGbrg8 => Some(BayerPattern::Gbrg),
            Self::BayerGrbg8 => Some(BayerPattern::Grbg),
            Self::Rgb8 | Self::Bgr8 | Self::Mono8 => None,
        }
    }
}

impl std::fmt::Display for PixelEncoding {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.ros_name())
    }
}

/// A frame whose sizes do not add up; names the numbers so the source can be found.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
pub enum LayoutError {
    #[error("step {step_bytes} B is shorter than a row of {width} {encoding} pixels")]
    StepTooShort {
        step_bytes: usize,
        width: u32,
        encoding: PixelEncoding,
    },
    #[error("data holds {data_bytes} B, but {height} rows of {step_bytes} B need {needed_bytes} B")]
    DataLength {
        data_bytes: usize,
        height: u32,
        step_bytes: usize,
        needed_bytes: usize,
    },
    #[error("a {width}×{height} image is too large for this machine's address space")]
    TooLarge { width: u32, height: u32 },
}

/// The pixel layout shared by [`Frame`] and `sensor_msgs/Image`: `height` rows of `step`
/// bytes, the first `width × bytes_per_pixel` of each row being pixels (the rest padding).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Layout {
    pub width: u32,
    pub height: u32,
    pub encoding: PixelEncoding,
    pub step_bytes: usize,
}

impl Layout {
    /// Bytes of pixels in one row, without padding (a `u32` width times at most 3 cannot
    /// overflow a 64-bit `usize`).
    pub fn row_bytes(&self) -> usize {
        self.width as usize * self.encoding.bytes_per_pixel()
    }

    /// Bytes the whole image takes: `step × height`.
    pub fn total_bytes(&self) -> Result<usize, LayoutError> {
        self.step_bytes
            .checked_mul(self.height as usize)
            .ok_or(LayoutError::TooLarge {
                width: self.width,
                height: self.height,
            })
    }

    /// Checks that `data_len` bytes hold exactly this layout and rows are long enough.
    pub fn check(&self, data_len: usize) -> Result<(), LayoutError> {
        if self.step_bytes < self.row_bytes() {
            return Err(LayoutError::StepTooShort {
                step_bytes: self.step_bytes,
                width: self.width,
                encoding: self.encoding,
            });
        }
        let needed_bytes = self.total_bytes()?;
        if data_len != needed_bytes {
            return Err(LayoutError::DataLength {
                data_bytes: data_len,
                height: self.height,
                step_bytes: self.step_bytes,
                needed_bytes,
            });
        }
        Ok(())
    }

    /// The pixel bytes of each row of `data` (padding cut off). Call after [`Layout::check`].
    pub fn rows<'a>(&self, data: &'a [u8]) -> impl Iterator<Item = &'a [u8]> {
        let row_bytes = self.row_bytes();
        data.chunks(self.step_bytes.max(1))
            .take(self.height as usize)
            .map(move |row| row.get(..row_bytes).unwrap_or(row))
    }

    /// The pixels of `data` with row padding removed (borrowed when there is none). Call
    /// after [`Layout::check`].
    pub fn packed_data<'a>(&self, data: &'a [u8]) -> Cow<'a, [u8]> {
        if self.step_bytes == self.row_bytes() {
            return Cow::Borrowed(data);
        }
        Cow::Owned(self.rows(data).flatten().copied().collect())
    }
}

/// One image from a camera source, with when it was taken.
///
/// `capture_stamp_ns` is the source's best estimate of the middle of the exposure (or the
/// closest instant the source knows, see each source's docs) on the recorder's host time base
/// (see [`scanrig_core::clock::TimeSource`]); it becomes `header.stamp`. `device_stamp_ns` is the source's own
/// clock reading, raw and unconverted, kept so replay can re-estimate the mapping with
/// `clock` when the source has a clock of its own.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Frame {
    pub width: u32,
    pub height: u32,
    pub encoding: PixelEncoding,
    /// Bytes per row, `≥ width × bytes_per_pixel`.
    pub step: u32,
    /// `height × step` bytes.
    pub data: Vec<u8>,
    pub capture_stamp_ns: i64,
    pub device_stamp_ns: Option<i64>,
    /// Counts frames delivered by this source since it was opened; gaps mean dropped frames
    /// where the source reports its own sequence.
    pub sequence: u64,
}

impl Frame {
    /// The frame's pixel layout (not yet checked against `data`).
    pub fn layout(&self) -> Layout {
        Layout {
            width: self.width,
            height: self.height,
            encoding: self.encoding,
            step_bytes: self.step as usize,
        }
    }

    /// Checks that `step` and `data` agree with the size and encoding.
    pub fn check_layout(&self) -> Result<Layout, LayoutError> {
        let layout = self.layout();
        layout.check(self.data.len())?;
        Ok(layout)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ros_names_round_trip() {
        for encoding in PixelEncoding::ALL {
            assert_eq!(
                PixelEncoding::from_ros_name(encoding.ros_name()),
                Some(encoding)
            );
        }
        assert_eq!(PixelEncoding::from_ros_name("yuv422"), None);
    }

    #[test]
    fn layout_check_names_the_mismatch() {
        let layout = Layout {
            width: 4,
            height: 2,
            encoding: PixelEncoding::Rgb8,
            step_bytes: 10,
        };
        assert_eq!(
            layout.check(20),
            Err(LayoutError::StepTooShort {
                step_bytes: 10,
                width: 4,
                encoding: PixelEncoding::Rgb8
            })
        );
        let padded = Layout {
            step_bytes: 14,
            ..layout
        };
        assert!(padded.check(28).is_ok());
        let err = padded.check(27).unwrap_err();
        assert!(err.to_string().contains("27 B"), "{err}");
    }

    #[test]
    fn packed_data_drops_row_padding() {
        let layout = Layout {
            width: 2,
            height: 2,
            encoding: PixelEncoding::Mono8,
            step_bytes: 3,
        };
        assert_eq!(&*layout.packed_data(&[1, 2, 0, 3, 4, 0]), &[1, 2, 3, 4]);
    }
}
