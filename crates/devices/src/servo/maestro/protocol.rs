//! The three sub-protocols the Maestro tells apart by their first byte.
//!
//! ```text
//! compact   cmd (bit 7 set) | data… | [crc]
//! Pololu    0xAA | device number | cmd & 0x7F | data… | [crc]
//! Mini SSC  0xFF | address (0–254) | 8-bit target (0–254)
//! ```
//!
//! Data bytes of the compact and Pololu protocols have bit 7 clear, which is what lets a
//! receiver find the start of the next packet after garbage. Mini SSC bytes may be anything but
//! 0xFF. The Maestro accepts all three mixed on one line (user's guide, "Command Protocols").

use std::fmt;

/// First byte of a Pololu-protocol packet (also the UART baud-rate detection byte).
pub(crate) const POLOLU_START: u8 = 0xAA;
/// First byte of a Mini SSC packet.
pub(crate) const MINI_SSC_START: u8 = 0xFF;

/// True for bytes that can only start a compact or Pololu packet, never continue one.
pub(crate) const fn is_command_byte(byte: u8) -> bool {
    byte & 0x80 != 0
}

/// Which sub-protocol a received request arrived in.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Protocol {
    /// Command byte with bit 7 set, then data bytes.
    Compact,
    /// `0xAA`, device number, command with bit 7 clear, data bytes: lets several Pololu devices
    /// share one serial line.
    Pololu {
        /// The addressed device (a receiving Maestro only reports packets for its own number).
        device_number: DeviceNumber,
    },
    /// `0xFF`, address, 8-bit target: the only request it carries is Set Target.
    MiniSsc,
}

/// A Pololu-protocol device number, 0–127 (it travels in a data byte).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct DeviceNumber(u8);

impl DeviceNumber {
    /// The Maestro's factory-default device number.
    pub const DEFAULT: Self = Self(12);

    /// A device number, if it fits in a data byte.
    pub const fn new(number: u8) -> Result<Self, InvalidDeviceNumber> {
        if is_command_byte(number) {
            Err(InvalidDeviceNumber(number))
        } else {
            Ok(Self(number))
        }
    }

    /// The number as sent on the wire.
    pub const fn get(self) -> u8 {
        self.0
    }
}

impl Default for DeviceNumber {
    fn default() -> Self {
        Self::DEFAULT
    }
}

impl fmt::Display for DeviceNumber {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        self.0.fmt(f)
    }
}

/// A device number above 127, which the Pololu protocol cannot carry.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("device number {0} is out of range: the Pololu protocol sends it as a data byte (0-127)")]
pub struct InvalidDeviceNumber(pub u8);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn device_numbers_are_data_bytes() {
        assert_eq!(DeviceNumber::default().get(), 12);
        assert_eq!(DeviceNumber::new(127).map(DeviceNumber::get), Ok(127));
        assert_eq!(DeviceNumber::new(128), Err(InvalidDeviceNumber(128)));
    }
}
