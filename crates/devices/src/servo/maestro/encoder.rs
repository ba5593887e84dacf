//! Host side: requests to bytes, framed for the compact or Pololu protocol.
//!
//! ```text
//! compact  [cmd]                       [payload…] [crc]
//! Pololu   [0xAA] [device] [cmd & 0x7F] [payload…] [crc]
//!                                                  └ only with CRC enabled: CRC-7 of every
//!                                                    byte before it, 0xAA included
//! ```
//!
//! The host never sends Mini SSC: its 8-bit targets depend on per-channel settings stored in
//! the Maestro, which a host cannot see.

use super::command::{InvalidRequest, Request};
use super::crc::crc7;
use super::protocol::{DeviceNumber, POLOLU_START, Protocol};

/// How a host frames its requests.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Hash)]
pub enum Framing {
    /// Command byte with bit 7 set: the shortest, for a Maestro alone on its line.
    #[default]
    Compact,
    /// `0xAA`, device number, command with bit 7 clear: for a Maestro sharing a line (or in
    /// "UART, detect baud rate" mode, where the first 0xAA also sets the baud rate).
    Pololu {
        /// The Maestro addressed.
        device_number: DeviceNumber,
    },
}

impl From<Framing> for Protocol {
    fn from(framing: Framing) -> Self {
        match framing {
            Framing::Compact => Self::Compact,
            Framing::Pololu { device_number } => Self::Pololu { device_number },
        }
    }
}

/// Turns requests into the bytes to write to the Maestro; pure, so one encoder serves a serial
/// driver, tests and tools alike.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Hash)]
pub struct Encoder {
    /// Compact or Pololu packets.
    pub framing: Framing,
    /// Append a CRC-7 byte to every packet. Must match the Maestro's "Enable CRC" setting:
    /// with CRC on and none sent, every packet waits for its CRC until the next command byte
    /// interrupts it; with CRC off and one sent, the CRC is a data byte outside any packet.
    pub crc_enabled: bool,
}

impl Encoder {
    /// Appends one request's packet to `out`. An invalid request leaves `out` untouched.
    pub fn encode(&self, request: &Request, out: &mut Vec<u8>) -> Result<(), InvalidRequest> {
        request.validate()?;
        let start = out.len();
        let command_byte = request.opcode().command_byte();
        match self.framing {
            Framing::Compact => out.push(command_byte),
            Framing::Pololu { device_number } => {
                out.extend([POLOLU_START, device_number.get(), command_byte & 0x7F]);
            }
        }
        request.write_payload(out);
        if self.crc_enabled {
            let crc = crc7(out.get(start..).unwrap_or_default());
            out.push(crc);
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn encode(encoder: Encoder, request: &Request) -> Vec<u8> {
        let mut out = Vec::new();
        encoder.encode(request, &mut out).expect("valid request");
        out
    }

    const COMPACT: Encoder = Encoder {
        framing: Framing::Compact,
        crc_enabled: false,
    };
    const POLOLU_12: Encoder = Encoder {
        framing: Framing::Pololu {
            device_number: DeviceNumber::DEFAULT,
        },
        crc_enabled: false,
    };

    /// The byte sequences printed in the user's guide ("Command Protocols" and "Serial Servo
    /// Commands").
    #[test]
    fn guide_examples() {
        let set_target = |channel| Request::SetTarget {
            channel,
            target_quarter_us: 6000,
        };
        assert_eq!(encode(COMPACT, &set_target(0)), [0x84, 0x00, 0x70, 0x2E]);
        assert_eq!(encode(COMPACT, &set_target(2)), [0x84, 0x02, 0x70, 0x2E]);
        assert_eq!(
            encode(POLOLU_12, &set_target(0)),
            [0xAA, 0x0C, 0x04, 0x00, 0x70, 0x2E]
        );
        assert_eq!(
            encode(POLOLU_12, &set_target(2)),
            [0xAA, 0x0C, 0x04, 0x02, 0x70, 0x2E]
        );
        let speed_140 = Request::SetSpeed {
            channel: 5,
            speed: 140,
        };
        assert_eq!(encode(COMPACT, &speed_140), [0x87, 0x05, 0x0C, 0x01]);
        let channels_3_and_4 = Request::SetMultipleTargets {
            first_channel: 3,
            targets_quarter_us: vec![0, 6000],
        };
        assert_eq!(
            encode(COMPACT, &channels_3_and_4),
            [0x9F, 0x02, 0x03, 0x00, 0x00, 0x70, 0x2E]
        );
    }

    #[test]
    fn every_command_byte() {
        let cases = [
            (
                Request::SetAcceleration {
                    channel: 1,
                    accel: 255,
                },
                vec![0x89, 0x01, 0x7F, 0x01],
            ),
            (Request::GetPosition { channel: 3 }, vec![0x90, 0x03]),
            (Request::GetMovingState, vec![0x93]),
            (Request::GetErrors, vec![0xA1]),
            (Request::GoHome, vec![0xA2]),
        ];
        for (request, bytes) in cases {
            assert_eq!(encode(COMPACT, &request), bytes, "{request:?}");
        }
        assert_eq!(encode(POLOLU_12, &Request::GetErrors), [0xAA, 0x0C, 0x21]);
    }

    /// Pololu's forum example: Get Position channel 0 on device 1, with CRC, ends in 0x6B.
    #[test]
    fn crc_covers_the_whole_packet() {
        let encoder = Encoder {
            framing: Framing::Pololu {
                device_number: DeviceNumber::new(1).expect("in range"),
            },
            crc_enabled: true,
        };
        assert_eq!(
            encode(encoder, &Request::GetPosition { channel: 0 }),
            [0xAA, 0x01, 0x10, 0x00, 0x6B]
        );
    }

    #[test]
    fn appends_and_leaves_the_buffer_alone_on_error() {
        let mut out = vec![0x55];
        let bad = Request::GetPosition { channel: 24 };
        assert_eq!(
            COMPACT.encode(&bad, &mut out),
            Err(InvalidRequest::Channel { channel: 24 })
        );
        assert_eq!(out, [0x55]);
        let crc = Encoder {
            crc_enabled: true,
            ..COMPACT
        };
        crc.encode(&Request::GetErrors, &mut out).expect("valid");
        assert_eq!(out, [0x55, 0xA1, crc7(&[0xA1])]);
    }
}
