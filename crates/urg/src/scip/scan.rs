//! Scan data: the timestamp line and the 64-character data blocks of MD/MS/ME/GD/GS/GE replies.
//!
//! ```text
//!   JUGn D              timestamp: 4 characters (24-bit ms counter at step 0) + sum
//!   068068067061…05P 0  block: 64 characters + sum   ┐ blocks are cut every 64 characters
//!   5P05P05K05G…05> k   block: 64 characters + sum   │ regardless of value boundaries:
//!   …                                                │ "…05P" | "5P0…" is the value "05P"
//!   06e06e06f06j m      last block: ≤ 64 characters  ┘ join them before decoding
//! ```
//!
//! Values are 3 characters (MD/GD/ME/GE) or 2 (MS/GS); ME/GE send range, intensity pairs.
//! Range values below the sensor's DMIN are error codes, not distances: the codec keeps the
//! raw values and [`Range::classify`] tells them apart given DMIN (from PP).

use super::checksum;
use super::encoding::{self, EncodingError, Width};
use super::reply::EncodeError;
use super::response::{ReplyError, line_error};

/// Data characters per block line.
pub const BLOCK_LEN: usize = 64;

/// How a scan command's reply encodes its values.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct ScanFormat {
    /// Characters per value.
    pub width: Width,
    /// Each step is a range, intensity pair (ME/GE).
    pub intensity: bool,
}

/// One decoded scan.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Scan {
    /// Sensor time of step 0 in ms (24-bit counter: wraps every 2^24 ms ≈ 4.66 h; RS resets it).
    pub timestamp_ms: u32,
    /// Raw range values, one per (cluster of) step(s) from the requested start step: mm at or
    /// above DMIN, error codes below it ([`Range::classify`]).
    pub ranges: Vec<u32>,
    /// ME/GE only: one intensity per range.
    pub intensities: Option<Vec<u32>>,
}

/// A range value classified against the sensor's DMIN.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Range {
    /// A measured distance in mm.
    Distance(u32),
    /// A value below DMIN: an error code (URG-04LX family: 0 = possibly beyond 22 m, 1–2 = low
    /// intensity, 6 = other, 7 = neighbour errors, 8–19 intensity or measurement errors).
    Error(u32),
}

impl Range {
    /// Classifies a raw range value given DMIN in mm.
    pub fn classify(raw: u32, dmin_mm: u32) -> Range {
        if raw < dmin_mm {
            Range::Error(raw)
        } else {
            Range::Distance(raw)
        }
    }
}

impl Scan {
    /// The ranges classified against DMIN.
    pub fn classified(&self, dmin_mm: u32) -> impl Iterator<Item = Range> + '_ {
        self.ranges
            .iter()
            .map(move |&raw| Range::classify(raw, dmin_mm))
    }
}

/// Reads a 4-character time line (a scan's timestamp, TM1's time); `number` is its line number.
pub(crate) fn read_time(line: &[u8], number: usize) -> Result<u32, ReplyError> {
    let chars = checksum::check_line(line).map_err(|f| line_error(number, f))?;
    encoding::decode_value(chars, Width::Four).map_err(|source| ReplyError::Encoding {
        line: number,
        source,
    })
}

/// Appends a 4-character time line.
pub(crate) fn write_time(ms: u32, out: &mut Vec<u8>) -> Result<(), EncodingError> {
    let mut chars = Vec::with_capacity(Width::Four.chars());
    encoding::encode_value(ms, Width::Four, &mut chars)?;
    checksum::push_line(out, &chars);
    Ok(())
}

/// Decodes the data lines of a scan reply; `first` is the line number of the timestamp and
/// `expected` the number of steps the echoed command asks for.
pub(crate) fn read(
    lines: &[&[u8]],
    first: usize,
    format: ScanFormat,
    expected: usize,
) -> Result<Scan, ReplyError> {
    let Some((timestamp, blocks)) = lines.split_first() else {
        return Err(ReplyError::Malformed {
            line: first,
            reason: "no timestamp line",
        });
    };
    let timestamp_ms = read_time(timestamp, first)?;

    let mut data = Vec::with_capacity(blocks.len() * BLOCK_LEN);
    let last = blocks.len().saturating_sub(1);
    for (i, block) in blocks.iter().enumerate() {
        let line = first + 1 + i;
        let chars = checksum::check_line(block).map_err(|f| line_error(line, f))?;
        let full = chars.len() == BLOCK_LEN;
        if chars.is_empty() || chars.len() > BLOCK_LEN || (i < last && !full) {
            return Err(ReplyError::Malformed {
                line,
                reason: "scan data block is not 64 characters (or 1–64 for the last block)",
            });
        }
        data.extend_from_slice(chars);
    }
    let values = encoding::decode_values(&data, format.width).map_err(|e| match e {
        EncodingError::InvalidChar { index, byte } => ReplyError::Encoding {
            line: first + 1 + index / BLOCK_LEN,
            source: EncodingError::InvalidChar {
                index: index % BLOCK_LEN,
                byte,
            },
        },
        other => ReplyError::Encoding {
            line: first + blocks.len(),
            source: other,
        },
    })?;

    let per_step = if format.intensity { 2 } else { 1 };
    let actual = values.len() / per_step;
    if !values.len().is_multiple_of(per_step) || actual != expected {
        return Err(ReplyError::ScanLength { expected, actual });
    }
    let (ranges, intensities) = if format.intensity {
        let ranges = values.iter().step_by(2).copied().collect();
        let intensities = values.iter().skip(1).step_by(2).copied().collect();
        (ranges, Some(intensities))
    } else {
        (values, None)
    };
    Ok(Scan {
        timestamp_ms,
        ranges,
        intensities,
    })
}

/// Appends the timestamp line and data blocks of `scan`.
pub(crate) fn write(scan: &Scan, format: ScanFormat, out: &mut Vec<u8>) -> Result<(), EncodeError> {
    write_time(scan.timestamp_ms, out)?;

    let mut data = Vec::new();
    match (&scan.intensities, format.intensity) {
        (None, false) => {
            for &range in &scan.ranges {
                encoding::encode_value(range, format.width, &mut data)?;
            }
        }
        (Some(intensities), true) if intensities.len() == scan.ranges.len() => {
            for (&range, &intensity) in scan.ranges.iter().zip(intensities) {
                encoding::encode_value(range, format.width, &mut data)?;
                encoding::encode_value(intensity, format.width, &mut data)?;
            }
        }
        _ => {
            return Err(EncodeError::Intensities {
                expected: format.intensity,
            });
        }
    }
    for block in data.chunks(BLOCK_LEN) {
        checksum::push_line(out, block);
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    const MD: ScanFormat = ScanFormat {
        width: Width::Three,
        intensity: false,
    };
    const ME: ScanFormat = ScanFormat {
        width: Width::Three,
        intensity: true,
    };

    fn lines(bytes: &[u8]) -> Vec<&[u8]> {
        bytes
            .strip_suffix(b"\n")
            .unwrap_or(bytes)
            .split(|&b| b == b'\n')
            .collect()
    }

    #[test]
    fn values_straddle_block_boundaries() {
        // 22 three-character values = 66 characters: the 22nd value is cut after 1 character.
        let scan = Scan {
            timestamp_ms: 6_968_830,
            ranges: (0..22).map(|i| 392 + i).collect(),
            intensities: None,
        };
        let mut out = Vec::new();
        write(&scan, MD, &mut out).expect("encodes");
        let text = lines(&out);
        assert_eq!(text.len(), 3);
        assert_eq!(text.first().copied(), Some(&b"JUGnD"[..]));
        assert_eq!(text.get(1).map(|l| l.len()), Some(BLOCK_LEN + 1));
        assert_eq!(text.get(2).map(|l| l.len()), Some(2 + 1));
        assert_eq!(read(&text, 3, MD, 22), Ok(scan));
    }

    #[test]
    fn pairs_for_intensity() {
        let scan = Scan {
            timestamp_ms: 1,
            ranges: vec![45, 46],
            intensities: Some(vec![1809, 1700]),
        };
        let mut out = Vec::new();
        write(&scan, ME, &mut out).expect("encodes");
        assert_eq!(read(&lines(&out), 3, ME, 2), Ok(scan));
    }

    #[test]
    fn rejects_wrong_counts_and_short_inner_blocks() {
        let mut out = Vec::new();
        let scan = Scan {
            timestamp_ms: 1,
            ranges: vec![1; 30],
            intensities: None,
        };
        write(&scan, MD, &mut out).expect("encodes");
        let text = lines(&out);
        assert_eq!(
            read(&text, 3, MD, 31),
            Err(ReplyError::ScanLength {
                expected: 31,
                actual: 30
            })
        );
        // Swap the blocks: the short one is no longer last.
        let swapped = [text[0], text[2], text[1]];
        assert!(matches!(
            read(&swapped, 3, MD, 30),
            Err(ReplyError::Malformed { line: 4, .. })
        ));
        assert_eq!(
            read(&[], 3, MD, 0),
            Err(ReplyError::Malformed {
                line: 3,
                reason: "no timestamp line"
            })
        );
    }

    #[test]
    fn encoder_refuses_mismatched_intensities() {
        let scan = Scan {
            timestamp_ms: 0,
            ranges: vec![1, 2],
            intensities: Some(vec![1]),
        };
        assert!(matches!(
            write(&scan, ME, &mut Vec::new()),
            Err(EncodeError::Intensities { expected: true })
        ));
        assert!(matches!(
            write(&scan, MD, &mut Vec::new()),
            Err(EncodeError::Intensities { expected: false })
        ));
    }

    #[test]
    fn classification() {
        assert_eq!(Range::classify(19, 20), Range::Error(19));
        assert_eq!(Range::classify(20, 20), Range::Distance(20));
        let scan = Scan {
            timestamp_ms: 0,
            ranges: vec![0, 392],
            intensities: None,
        };
        assert_eq!(
            scan.classified(20).collect::<Vec<_>>(),
            vec![Range::Error(0), Range::Distance(392)]
        );
    }
}
