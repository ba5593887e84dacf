//! Fixed-width decimal request parameters (`MD0044072501000`: 4 + 4 + 2 + 1 + 2 digits).
//!
//! Requests carry their numbers as zero-padded ASCII decimal of a fixed width. [`Digits`]
//! holds a value that is guaranteed to fit its width, so encoding a command cannot fail and a
//! parsed parameter is always re-encoded to the same bytes.

use std::fmt;

/// A number of at most `N` decimal digits, written zero-padded to exactly `N` digits.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct Digits<const N: usize>(u32);

impl<const N: usize> Digits<N> {
    /// Largest value that fits (`10^N - 1`); `N` must be 1..=9 so it fits a `u32`.
    pub const MAX: u32 = {
        assert!(N >= 1 && N <= 9, "Digits<N> needs 1 <= N <= 9");
        10u32.pow(N as u32) - 1
    };

    /// `None` if `value` needs more than `N` digits.
    pub const fn new(value: u32) -> Option<Self> {
        if value <= Self::MAX {
            Some(Self(value))
        } else {
            None
        }
    }

    /// The value.
    pub const fn get(self) -> u32 {
        self.0
    }

    /// Parses exactly `N` ASCII digits.
    pub(crate) fn parse(bytes: &[u8]) -> Option<Self> {
        if bytes.len() != N || !bytes.iter().all(u8::is_ascii_digit) {
            return None;
        }
        let value = bytes
            .iter()
            .fold(0u32, |acc, &b| acc * 10 + u32::from(b - b'0'));
        Some(Self(value))
    }

    /// Appends the value as exactly `N` digits.
    pub(crate) fn write(self, out: &mut Vec<u8>) {
        out.extend_from_slice(self.to_string().as_bytes());
    }
}

impl<const N: usize> fmt::Display for Digits<N> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{:0width$}", self.0, width = N)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn writes_zero_padded() {
        let mut out = Vec::new();
        Digits::<4>::new(44).expect("fits").write(&mut out);
        Digits::<2>::new(1).expect("fits").write(&mut out);
        assert_eq!(out, b"004401");
    }

    #[test]
    fn bounds() {
        assert_eq!(Digits::<1>::MAX, 9);
        assert_eq!(Digits::<6>::MAX, 999_999);
        assert!(Digits::<2>::new(100).is_none());
    }

    #[test]
    fn parses_exact_width_only() {
        assert_eq!(Digits::<4>::parse(b"0725").map(Digits::get), Some(725));
        assert!(Digits::<4>::parse(b"725").is_none());
        assert!(Digits::<4>::parse(b"07 5").is_none());
        assert!(Digits::<2>::parse(b"+1").is_none());
    }
}
