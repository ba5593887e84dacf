//! CRC-7 as the Maestro computes it for its optional packet check.
//!
//! With CRC enabled the Maestro expects one extra byte after every compact or Pololu packet
//! (Mini SSC packets excepted): the 7-bit CRC of the whole packet, `0xAA` and device number
//! included, with bit 7 clear. Replies carry no CRC. The polynomial is 0x91, processed LSB first
//! because that is the order the UART sends bits (Maestro user's guide, "Cyclic Redundancy
//! Check (CRC) Error Detection"); the register starts at zero and is not inverted.

/// The CRC-7 polynomial 0x91 in the LSB-first orientation the Maestro uses.
const POLYNOMIAL: u8 = 0x91;

/// The CRC byte to append to `packet` (bit 7 is always clear, so it is a data byte).
pub(crate) fn crc7(packet: &[u8]) -> u8 {
    packet.iter().fold(0, |mut crc, &byte| {
        crc ^= byte;
        for _ in 0..8 {
            if crc & 1 != 0 {
                crc ^= POLYNOMIAL;
            }
            crc >>= 1;
        }
        crc
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The worked example of the user's guide: the packet 0x83, 0x01 gets CRC 0x17.
    #[test]
    fn guide_example() {
        assert_eq!(crc7(&[0x83, 0x01]), 0x17);
    }

    /// Pololu's answer on their forum (thread "CRC-7 usage on Maestro and Python 2.x"): the CRC
    /// covers the whole Pololu-protocol packet, so Get Position channel 0 to device 1 ends 0x6B.
    #[test]
    fn covers_the_whole_pololu_packet() {
        assert_eq!(crc7(&[0xAA, 0x01, 0x10, 0x00]), 0x6B);
    }

    #[test]
    fn is_always_a_data_byte() {
        for a in 0..=u8::MAX {
            for b in [0x00, 0x7F, 0x80, 0xFF] {
                assert!(crc7(&[a, b]) < 0x80);
            }
        }
    }
}
