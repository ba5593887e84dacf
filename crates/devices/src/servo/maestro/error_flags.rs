//! The Maestro's error register: the two bytes Get Errors returns.
//!
//! Each error is one bit (Maestro user's guide, "Errors"). The device sets a bit when the error
//! happens and keeps it until Get Errors reads and clears the register, so the host learns of
//! every error since its last poll even though it cannot tell how often each one occurred.

use std::fmt;
use std::ops::{BitOr, BitOrAssign};

/// A set of Maestro error bits, kept as the raw 16-bit register.
///
/// Bits the guide does not name (9–15) are retained rather than dropped, so a reply decoded and
/// re-encoded gives back the same bytes and a firmware that uses more bits is not misreported.
#[derive(Clone, Copy, Default, PartialEq, Eq, Hash)]
pub struct ErrorFlags(u16);

impl ErrorFlags {
    /// No error.
    pub const NONE: Self = Self(0);
    /// Bit 0: a byte's stop bit was not where expected (usually a baud-rate mismatch).
    pub const SERIAL_SIGNAL: Self = Self(1 << 0);
    /// Bit 1: the UART's hardware buffer overflowed.
    pub const SERIAL_OVERRUN: Self = Self(1 << 1);
    /// Bit 2: the firmware's RX buffer was full and a received byte was lost.
    pub const SERIAL_RX_BUFFER_FULL: Self = Self(1 << 2);
    /// Bit 3: CRC mode is on and a packet's CRC byte did not match; the packet was ignored.
    pub const SERIAL_CRC: Self = Self(1 << 3);
    /// Bit 4: a malformed packet: unknown command, unfinished packet interrupted by a command
    /// byte, or a nonsensical argument.
    pub const SERIAL_PROTOCOL: Self = Self(1 << 4);
    /// Bit 5: the serial timeout elapsed without a valid command.
    pub const SERIAL_TIMEOUT: Self = Self(1 << 5);
    /// Bit 6: the user script's data stack overflowed or underflowed.
    pub const SCRIPT_STACK: Self = Self(1 << 6);
    /// Bit 7: the user script's call stack overflowed or underflowed.
    pub const SCRIPT_CALL_STACK: Self = Self(1 << 7);
    /// Bit 8: the user script's program counter left the program.
    pub const SCRIPT_PROGRAM_COUNTER: Self = Self(1 << 8);

    /// Every named bit with the name [`Display`](fmt::Display) prints for it.
    const NAMED: [(Self, &'static str); 9] = [
        (Self::SERIAL_SIGNAL, "serial signal"),
        (Self::SERIAL_OVERRUN, "serial overrun"),
        (Self::SERIAL_RX_BUFFER_FULL, "serial RX buffer full"),
        (Self::SERIAL_CRC, "serial CRC"),
        (Self::SERIAL_PROTOCOL, "serial protocol"),
        (Self::SERIAL_TIMEOUT, "serial timeout"),
        (Self::SCRIPT_STACK, "script stack"),
        (Self::SCRIPT_CALL_STACK, "script call stack"),
        (Self::SCRIPT_PROGRAM_COUNTER, "script program counter"),
    ];

    /// The set holding exactly the bits of a raw register value, named or not.
    pub const fn from_bits(bits: u16) -> Self {
        Self(bits)
    }

    /// The raw register value.
    pub const fn bits(self) -> u16 {
        self.0
    }

    /// True if no bit is set.
    pub const fn is_empty(self) -> bool {
        self.0 == 0
    }

    /// True if every bit of `other` is set in `self`.
    pub const fn contains(self, other: Self) -> bool {
        self.0 & other.0 == other.0
    }
}

impl BitOr for ErrorFlags {
    type Output = Self;

    fn bitor(self, rhs: Self) -> Self {
        Self(self.0 | rhs.0)
    }
}

impl BitOrAssign for ErrorFlags {
    fn bitor_assign(&mut self, rhs: Self) {
        self.0 |= rhs.0;
    }
}

/// Names the set bits, e.g. `serial CRC | serial protocol`; unnamed bits print as hex, and an
/// empty set as `none`.
impl fmt::Display for ErrorFlags {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.is_empty() {
            return f.write_str("none");
        }
        let mut named_bits = 0;
        let mut separator = "";
        for (flag, name) in Self::NAMED {
            if self.contains(flag) {
                write!(f, "{separator}{name}")?;
                named_bits |= flag.0;
                separator = " | ";
            }
        }
        let unnamed_bits = self.0 & !named_bits;
        if unnamed_bits != 0 {
            write!(f, "{separator}{unnamed_bits:#06x}")?;
        }
        Ok(())
    }
}

impl fmt::Debug for ErrorFlags {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "ErrorFlags({:#06x}: {self})", self.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bit_positions_follow_the_guide() {
        let bits: Vec<u16> = ErrorFlags::NAMED.iter().map(|(f, _)| f.bits()).collect();
        let expected: Vec<u16> = (0..9).map(|bit| 1 << bit).collect();
        assert_eq!(bits, expected);
    }

    #[test]
    fn display_names_set_bits_and_keeps_unnamed_ones() {
        assert_eq!(ErrorFlags::NONE.to_string(), "none");
        let flags = ErrorFlags::SERIAL_CRC | ErrorFlags::SERIAL_PROTOCOL;
        assert_eq!(flags.to_string(), "serial CRC | serial protocol");
        assert_eq!(
            ErrorFlags::from_bits(0x8001).to_string(),
            "serial signal | 0x8000"
        );
    }

    #[test]
    fn union_and_contains() {
        let mut flags = ErrorFlags::NONE;
        flags |= ErrorFlags::SERIAL_TIMEOUT;
        assert!(flags.contains(ErrorFlags::SERIAL_TIMEOUT));
        assert!(!flags.contains(ErrorFlags::SERIAL_TIMEOUT | ErrorFlags::SCRIPT_STACK));
        assert_eq!(flags.bits(), 0x0020);
    }
}
