//! SCIP's character encoding of numbers: 6-bit groups, most significant first, each + 0x30.
//!
//! Every numeric field a sensor sends (ranges, intensities, timestamps) is written this way so
//! that it stays printable ASCII (0x30 `0` … 0x6F `o`) and never collides with LF:
//!
//! ```text
//!   value 5432 = 0b000001_010100_111000        3-char encoding
//!                  │      │      └ 56 + 0x30 = 'h'
//!                  │      └─────── 20 + 0x30 = 'D'
//!                  └────────────── 1  + 0x30 = '1'      → "1Dh"
//! ```
//!
//! 2 characters carry 12 bits (MS/GS ranges), 3 carry 18 bits (MD/GD/ME/GE ranges and
//! intensities), 4 carry 24 bits (timestamps).

use thiserror::Error;

/// Offset added to each 6-bit group.
const OFFSET: u8 = 0x30;
/// Bits per character.
const BITS: u32 = 6;
/// Mask of one 6-bit group.
const MASK: u32 = 0x3F;

/// How many characters encode one value.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Width {
    /// 12 bits: MS/GS range values.
    Two,
    /// 18 bits: MD/GD/ME/GE range and intensity values.
    Three,
    /// 24 bits: timestamps.
    Four,
}

impl Width {
    /// Characters per value.
    pub const fn chars(self) -> usize {
        match self {
            Width::Two => 2,
            Width::Three => 3,
            Width::Four => 4,
        }
    }

    /// Largest value this width can carry.
    pub const fn max(self) -> u32 {
        (1 << (BITS * self.chars() as u32)) - 1
    }
}

/// Why a value could not be encoded or decoded.
#[derive(Clone, Debug, Error, PartialEq, Eq)]
pub enum EncodingError {
    /// The value needs more bits than the width holds.
    #[error("value {value} does not fit in {chars} characters (max {max})")]
    TooLarge { value: u32, chars: usize, max: u32 },
    /// A byte outside 0x30..=0x6F, which no encoder produces.
    #[error("byte 0x{byte:02X} at character {index} is not a SCIP-encoded character (0x30..=0x6F)")]
    InvalidChar { index: usize, byte: u8 },
    /// The data does not split into whole values.
    #[error("{len} characters are not a whole number of {chars}-character values")]
    Length { len: usize, chars: usize },
}

/// Appends `value` encoded in `width` characters.
pub fn encode_value(value: u32, width: Width, out: &mut Vec<u8>) -> Result<(), EncodingError> {
    if value > width.max() {
        return Err(EncodingError::TooLarge {
            value,
            chars: width.chars(),
            max: width.max(),
        });
    }
    for group in (0..width.chars() as u32).rev() {
        // The mask keeps the group below 64, so the cast cannot truncate.
        out.push(((value >> (BITS * group)) & MASK) as u8 + OFFSET);
    }
    Ok(())
}

/// Decodes exactly one value of `width` characters.
pub fn decode_value(chars: &[u8], width: Width) -> Result<u32, EncodingError> {
    if chars.len() != width.chars() {
        return Err(EncodingError::Length {
            len: chars.len(),
            chars: width.chars(),
        });
    }
    decode_group(chars, 0)
}

/// Decodes a run of values of `width` characters each (a scan's joined data blocks).
pub fn decode_values(data: &[u8], width: Width) -> Result<Vec<u32>, EncodingError> {
    let chars = width.chars();
    if !data.len().is_multiple_of(chars) {
        return Err(EncodingError::Length {
            len: data.len(),
            chars,
        });
    }
    data.chunks_exact(chars)
        .enumerate()
        .map(|(i, group)| decode_group(group, i * chars))
        .collect()
}

/// Decodes one value; `first_index` places errors within the caller's data.
fn decode_group(chars: &[u8], first_index: usize) -> Result<u32, EncodingError> {
    chars.iter().enumerate().try_fold(0u32, |acc, (i, &byte)| {
        let digit = byte.wrapping_sub(OFFSET);
        if u32::from(digit) > MASK {
            return Err(EncodingError::InvalidChar {
                index: first_index + i,
                byte,
            });
        }
        Ok((acc << BITS) | u32::from(digit))
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn encoded(value: u32, width: Width) -> Vec<u8> {
        let mut out = Vec::new();
        encode_value(value, width, &mut out).expect("value fits");
        out
    }

    #[test]
    fn spec_examples() {
        assert_eq!(encoded(1234, Width::Two), b"CB");
        assert_eq!(encoded(5432, Width::Three), b"1Dh");
        assert_eq!(encoded(16_000_000, Width::Four), b"m2@0");
        assert_eq!(decode_value(b"CB", Width::Two), Ok(1234));
        assert_eq!(decode_value(b"1Dh", Width::Three), Ok(5432));
        assert_eq!(decode_value(b"m2@0", Width::Four), Ok(16_000_000));
    }

    #[test]
    fn fixture_timestamp() {
        assert_eq!(decode_value(b"JUGn", Width::Four), Ok(6_968_830));
    }

    #[test]
    fn limits() {
        assert_eq!(Width::Two.max(), 4095);
        assert_eq!(encoded(4095, Width::Two), b"oo");
        assert_eq!(
            encode_value(4096, Width::Two, &mut Vec::new()),
            Err(EncodingError::TooLarge {
                value: 4096,
                chars: 2,
                max: 4095
            })
        );
    }

    #[test]
    fn rejects_foreign_bytes_and_lengths() {
        assert_eq!(
            decode_values(b"05m0p5", Width::Three),
            Err(EncodingError::InvalidChar {
                index: 4,
                byte: b'p'
            })
        );
        assert_eq!(
            decode_value(b"/0", Width::Two),
            Err(EncodingError::InvalidChar {
                index: 0,
                byte: b'/'
            })
        );
        assert_eq!(
            decode_values(b"0000", Width::Three),
            Err(EncodingError::Length { len: 4, chars: 3 })
        );
    }

    #[test]
    fn values_in_order() {
        assert_eq!(
            decode_values(b"068068067", Width::Three),
            Ok(vec![392, 392, 391])
        );
    }
}
