//! The optional `;tag` a host appends to a request so it can match the reply that echoes it.
//!
//! ```text
//!   TM1;sync 0042 LF      → echo "TM1;sync 0042"
//!      └───┬─────┘
//!          tag: ≤ 16 of  A-Z a-z 0-9 space . _ + @
//! ```
//!
//! The sensor refuses a longer tag with status `0G` and other characters with `0H`.

use std::fmt;
use std::str::FromStr;

use thiserror::Error;

/// Longest tag the sensor accepts.
pub const MAX_TAG_LEN: usize = 16;

/// A validated request tag.
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub struct Tag(String);

/// Why a tag is refused.
#[derive(Clone, Copy, Debug, Error, PartialEq, Eq)]
pub enum TagError {
    /// Status `0G`.
    #[error("tag is {len} characters long, more than {MAX_TAG_LEN}")]
    TooLong { len: usize },
    /// Status `0H`.
    #[error(
        "tag character 0x{byte:02X} at {index} is not a letter, digit, space or one of . _ + @"
    )]
    InvalidChar { index: usize, byte: u8 },
}

impl Tag {
    /// Validates `text` as a tag.
    pub fn new(text: &str) -> Result<Self, TagError> {
        Self::from_bytes(text.as_bytes())
    }

    /// Validates raw bytes (as found after the `;` of a request or echo).
    pub fn from_bytes(bytes: &[u8]) -> Result<Self, TagError> {
        if bytes.len() > MAX_TAG_LEN {
            return Err(TagError::TooLong { len: bytes.len() });
        }
        if let Some((index, &byte)) = bytes.iter().enumerate().find(|(_, b)| !allowed(**b)) {
            return Err(TagError::InvalidChar { index, byte });
        }
        // Every allowed byte is ASCII, so byte → char is exact.
        Ok(Tag(bytes.iter().copied().map(char::from).collect()))
    }

    /// The tag text.
    pub fn as_str(&self) -> &str {
        &self.0
    }
}

/// Characters the SCIP 2.0 specification allows in a tag.
fn allowed(byte: u8) -> bool {
    byte.is_ascii_alphanumeric() || matches!(byte, b' ' | b'.' | b'_' | b'+' | b'@')
}

impl FromStr for Tag {
    type Err = TagError;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Self::new(s)
    }
}

impl fmt::Display for Tag {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn accepts_the_spec_alphabet() {
        let tag = Tag::new("Ab9 ._+@").expect("valid");
        assert_eq!(tag.as_str(), "Ab9 ._+@");
        assert!(Tag::new("").is_ok());
        assert!(Tag::new("0123456789abcdef").is_ok());
    }

    #[test]
    fn rejects_long_and_foreign() {
        assert_eq!(
            Tag::new("0123456789abcdefg"),
            Err(TagError::TooLong { len: 17 })
        );
        assert_eq!(
            Tag::new("a;b"),
            Err(TagError::InvalidChar {
                index: 1,
                byte: b';'
            })
        );
        assert_eq!(
            Tag::from_bytes(b"x\xff"),
            Err(TagError::InvalidChar {
                index: 1,
                byte: 0xff
            })
        );
    }
}
