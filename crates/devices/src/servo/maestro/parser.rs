//! Device side: an incremental parser that turns the byte stream a Maestro receives into
//! requests, the way the Maestro reads it.
//!
//! The parser tells the three protocols apart by their first byte, follows each packet to its
//! end and reports every complete request. A Pololu packet for another device number and a
//! Mini SSC packet for another address block are skipped silently, as a chained Maestro does.
//! Anything malformed is reported once as a [`ProtocolError`] whose
//! [`error_flags`](ProtocolError::error_flags) are the bits the Maestro would set; the
//! parser then resynchronises on the next command byte (bit 7 set). The states:
//!
//! ```text
//!            ┌─ 0x80–0xFE cmd ──► payload ──► [crc] ──► report ─┐
//!   idle ────┼─ 0xAA ──► device ──► cmd & 0x7F ──► payload…     ├──► idle
//!            ├─ 0xFF ──► address ──► value ──► report ──────────┘
//!            └─ data byte ──► error, skip data bytes until a command byte
//! ```
//!
//! Inside a Mini SSC packet every byte but 0xFF is data, so a stream stuck there after
//! garbage needs up to two data bytes before it sees commands again; Pololu's advice for
//! clearing a Maestro's state (send `0x00, 0x00` first) works on this parser too.

use std::mem;

use super::command::{InvalidRequest, Opcode, Payload, Request};
use super::crc::crc7;
use super::error_flags::ErrorFlags;
use super::mini_ssc::MiniSscSettings;
use super::protocol::{DeviceNumber, MINI_SSC_START, POLOLU_START, Protocol, is_command_byte};

/// The settings of the emulated Maestro that decide how it reads its input.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Hash)]
pub struct ParserConfig {
    /// Pololu-protocol packets for other numbers are ignored.
    pub device_number: DeviceNumber,
    /// Expect a CRC-7 byte after each compact and Pololu packet and drop packets whose CRC is
    /// wrong.
    pub crc_enabled: bool,
    /// Address block and 8-bit mapping of Mini SSC packets.
    pub mini_ssc: MiniSscSettings,
}

/// A malformed packet: where in the stream, and what was wrong.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("Maestro input byte {offset}: {kind}")]
pub struct ProtocolError {
    /// Index, counted from the first byte the parser was fed, of the byte that revealed the
    /// error.
    pub offset: u64,
    /// What was wrong.
    pub kind: ProtocolErrorKind,
}

/// What was wrong with a packet.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ProtocolErrorKind {
    /// A data byte where a packet should start; it and the data bytes after it are skipped.
    #[error("data byte {byte:#04x} where a command byte was expected")]
    StrayDataByte {
        /// The byte.
        byte: u8,
    },
    /// A command this codec does not know (the real Maestro also has script, PWM and
    /// configuration commands); its data bytes are skipped.
    #[error("unknown command byte {byte:#04x}")]
    UnknownCommand {
        /// The byte as received (bit 7 clear when it came in a Pololu packet).
        byte: u8,
    },
    /// A command byte arrived before the packet in progress was complete; the unfinished
    /// packet is dropped and the byte starts the next one.
    #[error("command byte {byte:#04x} interrupted an unfinished packet")]
    Interrupted {
        /// The interrupting byte.
        byte: u8,
    },
    /// The CRC byte does not match the packet; the packet is ignored.
    #[error("CRC byte {received:#04x} does not match the packet's CRC-7 {expected:#04x}")]
    CrcMismatch {
        /// CRC-7 of the packet as received.
        expected: u8,
        /// The CRC byte received.
        received: u8,
    },
    /// A well-formed packet with an argument no Maestro accepts.
    #[error(transparent)]
    Invalid(#[from] InvalidRequest),
}

impl ProtocolError {
    /// The error-register bits the Maestro sets for this error.
    pub fn error_flags(&self) -> ErrorFlags {
        match self.kind {
            ProtocolErrorKind::CrcMismatch { .. } => ErrorFlags::SERIAL_CRC,
            ProtocolErrorKind::StrayDataByte { .. }
            | ProtocolErrorKind::UnknownCommand { .. }
            | ProtocolErrorKind::Interrupted { .. }
            | ProtocolErrorKind::Invalid(_) => ErrorFlags::SERIAL_PROTOCOL,
        }
    }
}

/// One thing the parser found in the stream: a request and the protocol it came in, or an
/// error.
pub type Parsed = Result<(Request, Protocol), ProtocolError>;

/// Where the parser is within a packet.
#[derive(Debug, Clone, PartialEq, Eq)]
enum State {
    /// Between packets: the next byte should be a command byte.
    Idle,
    /// After an error or a packet for another device: data bytes are dropped until the next
    /// command byte.
    Skip,
    /// After `0xAA`: the device number comes next.
    PololuDevice,
    /// After `0xAA` and this device's number: the command byte (bit 7 clear) comes next.
    PololuCommand,
    /// Collecting the payload of `opcode`; it starts at `payload_start` in the packet buffer.
    Payload {
        opcode: Opcode,
        protocol: Protocol,
        payload_start: usize,
    },
    /// The packet is complete; its CRC byte comes next, then `result` is reported.
    Crc {
        result: Result<Request, InvalidRequest>,
        protocol: Protocol,
    },
    /// After `0xFF`: the Mini SSC address comes next.
    MiniSscAddress,
    /// After `0xFF` and an address: the 8-bit target comes next.
    MiniSscValue { address: u8 },
}

/// Incremental request parser; feed it bytes as they arrive, in chunks of any size.
#[derive(Debug, Clone)]
pub struct RequestParser {
    config: ParserConfig,
    state: State,
    /// Every byte of the compact or Pololu packet in progress, for the payload and the CRC.
    packet: Vec<u8>,
    /// Stream offset of the next byte.
    offset: u64,
}

impl RequestParser {
    /// A parser for a Maestro configured as `config`, at the start of a stream.
    pub fn new(config: ParserConfig) -> Self {
        Self {
            config,
            state: State::Idle,
            packet: Vec::new(),
            offset: 0,
        }
    }

    /// Parses `bytes` and returns everything they completed, in stream order. A packet split
    /// across calls is completed by a later call.
    pub fn feed(&mut self, bytes: &[u8]) -> Vec<Parsed> {
        let mut found = Vec::new();
        for &byte in bytes {
            self.push(byte, &mut found);
            self.offset += 1;
        }
        found
    }

    /// Takes one byte. Usually reports nothing or one item; a command byte that interrupts a
    /// packet reports the interruption and then whatever the byte itself completes.
    fn push(&mut self, byte: u8, found: &mut Vec<Parsed>) {
        let state = mem::replace(&mut self.state, State::Idle);
        let starts_packet = match state {
            State::MiniSscAddress | State::MiniSscValue { .. } => byte == MINI_SSC_START,
            _ => is_command_byte(byte),
        };
        if starts_packet {
            if !matches!(state, State::Idle | State::Skip) {
                found.push(Err(self.error(ProtocolErrorKind::Interrupted { byte })));
            }
            self.state = self.start(byte, found);
            return;
        }
        self.state = match state {
            State::Idle => {
                found.push(Err(self.error(ProtocolErrorKind::StrayDataByte { byte })));
                State::Skip
            }
            State::Skip => State::Skip,
            State::PololuDevice if byte == self.config.device_number.get() => {
                self.packet.push(byte);
                State::PololuCommand
            }
            State::PololuDevice => State::Skip,
            State::PololuCommand => {
                let protocol = Protocol::Pololu {
                    device_number: self.config.device_number,
                };
                self.begin_payload(byte, byte | 0x80, protocol, found)
            }
            State::Payload {
                opcode,
                protocol,
                payload_start,
            } => {
                self.packet.push(byte);
                self.continue_payload(opcode, protocol, payload_start, found)
            }
            State::Crc { result, protocol } => {
                let expected = crc7(&self.packet);
                found.push(if byte == expected {
                    self.report(result, protocol)
                } else {
                    Err(self.error(ProtocolErrorKind::CrcMismatch {
                        expected,
                        received: byte,
                    }))
                });
                State::Idle
            }
            State::MiniSscAddress => State::MiniSscValue { address: byte },
            State::MiniSscValue { address } => {
                let settings = self.config.mini_ssc;
                if let Some(channel) = settings.channel(address) {
                    let request = Request::SetTarget {
                        channel,
                        target_quarter_us: settings.target_quarter_us(byte),
                    };
                    found.push(Ok((request, Protocol::MiniSsc)));
                }
                State::Idle
            }
        };
    }

    /// Starts a packet with a command byte.
    fn start(&mut self, byte: u8, found: &mut Vec<Parsed>) -> State {
        self.packet.clear();
        match byte {
            POLOLU_START => {
                self.packet.push(byte);
                State::PololuDevice
            }
            MINI_SSC_START => State::MiniSscAddress,
            _ => self.begin_payload(byte, byte, Protocol::Compact, found),
        }
    }

    /// Handles the byte that names the command (`byte` as received, `command_byte` its
    /// compact form).
    fn begin_payload(
        &mut self,
        byte: u8,
        command_byte: u8,
        protocol: Protocol,
        found: &mut Vec<Parsed>,
    ) -> State {
        let Some(opcode) = Opcode::from_command_byte(command_byte) else {
            found.push(Err(self.error(ProtocolErrorKind::UnknownCommand { byte })));
            return State::Skip;
        };
        self.packet.push(byte);
        let payload_start = self.packet.len();
        self.continue_payload(opcode, protocol, payload_start, found)
    }

    /// Checks whether the payload is complete, and if so moves on to the CRC or reports.
    fn continue_payload(
        &mut self,
        opcode: Opcode,
        protocol: Protocol,
        payload_start: usize,
        found: &mut Vec<Parsed>,
    ) -> State {
        let payload = self.packet.get(payload_start..).unwrap_or_default();
        match Request::read_payload(opcode, payload) {
            Payload::Incomplete => State::Payload {
                opcode,
                protocol,
                payload_start,
            },
            Payload::Complete(result) if self.config.crc_enabled => State::Crc { result, protocol },
            Payload::Complete(result) => {
                found.push(self.report(result, protocol));
                State::Idle
            }
        }
    }

    fn report(&self, result: Result<Request, InvalidRequest>, protocol: Protocol) -> Parsed {
        result
            .map(|request| (request, protocol))
            .map_err(|invalid| self.error(ProtocolErrorKind::Invalid(invalid)))
    }

    fn error(&self, kind: ProtocolErrorKind) -> ProtocolError {
        ProtocolError {
            offset: self.offset,
            kind,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::servo::maestro::command::{CHANNEL_COUNT, MAX_14_BIT};
    use crate::servo::maestro::encoder::{Encoder, Framing};
    use proptest::prelude::*;

    fn parse(config: ParserConfig, bytes: &[u8]) -> Vec<Parsed> {
        RequestParser::new(config).feed(bytes)
    }

    fn with_crc() -> ParserConfig {
        ParserConfig {
            crc_enabled: true,
            ..ParserConfig::default()
        }
    }

    fn error(offset: u64, kind: ProtocolErrorKind) -> Parsed {
        Err(ProtocolError { offset, kind })
    }

    const POLOLU_12: Protocol = Protocol::Pololu {
        device_number: DeviceNumber::DEFAULT,
    };

    fn set_target(channel: u8, target_quarter_us: u16) -> Request {
        Request::SetTarget {
            channel,
            target_quarter_us,
        }
    }

    /// The byte sequences of the user's guide, read back.
    #[test]
    fn guide_examples() {
        let config = ParserConfig::default();
        let cases: [(&[u8], Request, Protocol); 5] = [
            (
                &[0x84, 0x02, 0x70, 0x2E],
                set_target(2, 6000),
                Protocol::Compact,
            ),
            (
                &[0xAA, 0x0C, 0x04, 0x00, 0x70, 0x2E],
                set_target(0, 6000),
                POLOLU_12,
            ),
            (&[0xFF, 0x00, 0x7F], set_target(0, 6000), Protocol::MiniSsc),
            (
                &[0x9F, 0x02, 0x03, 0x00, 0x00, 0x70, 0x2E],
                Request::SetMultipleTargets {
                    first_channel: 3,
                    targets_quarter_us: vec![0, 6000],
                },
                Protocol::Compact,
            ),
            (
                &[0x87, 0x05, 0x0C, 0x01],
                Request::SetSpeed {
                    channel: 5,
                    speed: 140,
                },
                Protocol::Compact,
            ),
        ];
        for (bytes, request, protocol) in cases {
            assert_eq!(
                parse(config, bytes),
                [Ok((request, protocol))],
                "{bytes:02x?}"
            );
        }
    }

    #[test]
    fn pololu_packets_for_other_devices_are_ignored() {
        let bytes = [
            0xAA, 0x0D, 0x04, 0x00, 0x70, 0x2E, // Set Target for device 13
            0xAA, 0x0C, 0x21, // Get Errors for device 12
        ];
        assert_eq!(
            parse(ParserConfig::default(), &bytes),
            [Ok((Request::GetErrors, POLOLU_12))]
        );
    }

    /// Pololu's forum example: the CRC covers 0xAA and the device number too.
    #[test]
    fn crc_is_checked_over_the_whole_packet() {
        let device_number = DeviceNumber::new(1).expect("in range");
        let config = ParserConfig {
            device_number,
            ..with_crc()
        };
        assert_eq!(
            parse(config, &[0xAA, 0x01, 0x10, 0x00, 0x6B]),
            [Ok((
                Request::GetPosition { channel: 0 },
                Protocol::Pololu { device_number }
            ))]
        );
    }

    #[test]
    fn bad_crc_drops_the_packet_and_sets_the_crc_bit() {
        let found = parse(with_crc(), &[0x93, 0x01, 0x00, 0xA1, crc7(&[0xA1])]);
        assert_eq!(
            found,
            [
                error(
                    1,
                    ProtocolErrorKind::CrcMismatch {
                        expected: crc7(&[0x93]),
                        received: 0x01,
                    }
                ),
                error(2, ProtocolErrorKind::StrayDataByte { byte: 0x00 }),
                Ok((Request::GetErrors, Protocol::Compact)),
            ]
        );
        let Err(crc_error) = &found[0] else {
            panic!("expected an error first");
        };
        assert_eq!(crc_error.error_flags(), ErrorFlags::SERIAL_CRC);
    }

    #[test]
    fn missing_crc_is_an_interrupted_packet() {
        assert_eq!(
            parse(with_crc(), &[0x93, 0xA1, crc7(&[0xA1])]),
            [
                error(1, ProtocolErrorKind::Interrupted { byte: 0xA1 }),
                Ok((Request::GetErrors, Protocol::Compact)),
            ]
        );
    }

    /// An unfinished packet cut off by a command byte is a protocol error, and the command
    /// byte is not lost: here it is a complete Get Errors.
    #[test]
    fn interrupted_packet_then_resync() {
        let found = parse(ParserConfig::default(), &[0x84, 0x02, 0xA1]);
        assert_eq!(
            found,
            [
                error(2, ProtocolErrorKind::Interrupted { byte: 0xA1 }),
                Ok((Request::GetErrors, Protocol::Compact)),
            ]
        );
        let Err(interrupted) = &found[0] else {
            panic!("expected an error first");
        };
        assert_eq!(interrupted.error_flags(), ErrorFlags::SERIAL_PROTOCOL);
    }

    #[test]
    fn a_run_of_stray_data_bytes_is_one_error() {
        assert_eq!(
            parse(ParserConfig::default(), &[0x00, 0x01, 0x02, 0x93]),
            [
                error(0, ProtocolErrorKind::StrayDataByte { byte: 0x00 }),
                Ok((Request::GetMovingState, Protocol::Compact)),
            ]
        );
    }

    #[test]
    fn unknown_commands_are_skipped_with_their_data() {
        let config = ParserConfig::default();
        assert_eq!(
            parse(config, &[0x85, 0x01, 0x02, 0x93]),
            [
                error(0, ProtocolErrorKind::UnknownCommand { byte: 0x85 }),
                Ok((Request::GetMovingState, Protocol::Compact)),
            ]
        );
        assert_eq!(
            parse(config, &[0xAA, 0x0C, 0x2A, 0x01, 0x93]),
            [
                error(2, ProtocolErrorKind::UnknownCommand { byte: 0x2A }),
                Ok((Request::GetMovingState, Protocol::Compact)),
            ]
        );
    }

    #[test]
    fn nonsensical_arguments_are_protocol_errors() {
        let found = parse(ParserConfig::default(), &[0x90, CHANNEL_COUNT]);
        assert_eq!(
            found,
            [error(
                1,
                ProtocolErrorKind::Invalid(InvalidRequest::Channel {
                    channel: CHANNEL_COUNT
                })
            )]
        );
        let Err(invalid) = &found[0] else {
            panic!("expected an error");
        };
        assert_eq!(invalid.error_flags(), ErrorFlags::SERIAL_PROTOCOL);
    }

    #[test]
    fn mini_ssc_data_may_have_bit_7_set_and_no_crc() {
        let config = ParserConfig {
            mini_ssc: MiniSscSettings {
                offset: 0x80,
                ..MiniSscSettings::default()
            },
            ..with_crc()
        };
        assert_eq!(
            parse(config, &[0xFF, 0x85, 0xFE, 0xFF, 0x05, 0x00]),
            [
                Ok((set_target(5, 6000 + 1905), Protocol::MiniSsc)),
                // Address 5 is below this device's block: another controller's servo.
            ]
        );
        assert_eq!(
            parse(config, &[0xFF, 0x81, 0xFF, 0x81, 0x80]),
            [
                error(2, ProtocolErrorKind::Interrupted { byte: 0xFF }),
                Ok((set_target(1, 6015), Protocol::MiniSsc)),
            ]
        );
    }

    /// Pololu's forum advice to get a Maestro out of an unfinished Mini SSC packet.
    #[test]
    fn two_zero_bytes_end_an_unfinished_mini_ssc_packet() {
        assert_eq!(
            parse(ParserConfig::default(), &[0xFF, 0x00, 0x00, 0xA1]),
            [
                Ok((set_target(0, 6000 - 1905), Protocol::MiniSsc)),
                Ok((Request::GetErrors, Protocol::Compact)),
            ]
        );
    }

    fn any_channel() -> impl Strategy<Value = u8> {
        0..CHANNEL_COUNT
    }

    fn any_value() -> impl Strategy<Value = u16> {
        0..=MAX_14_BIT
    }

    fn any_request() -> impl Strategy<Value = Request> {
        let multiple_targets = any_channel().prop_flat_map(|first_channel| {
            let room = usize::from(CHANNEL_COUNT - first_channel);
            proptest::collection::vec(any_value(), 1..=room).prop_map(move |targets_quarter_us| {
                Request::SetMultipleTargets {
                    first_channel,
                    targets_quarter_us,
                }
            })
        });
        prop_oneof![
            (any_channel(), any_value()).prop_map(|(channel, target)| set_target(channel, target)),
            multiple_targets,
            (any_channel(), any_value())
                .prop_map(|(channel, speed)| Request::SetSpeed { channel, speed }),
            (any_channel(), any::<u8>())
                .prop_map(|(channel, accel)| Request::SetAcceleration { channel, accel }),
            any_channel().prop_map(|channel| Request::GetPosition { channel }),
            Just(Request::GetMovingState),
            Just(Request::GetErrors),
            Just(Request::GoHome),
        ]
    }

    fn any_framing() -> impl Strategy<Value = Framing> {
        prop_oneof![
            Just(Framing::Compact),
            (0u8..0x80).prop_map(|number| Framing::Pololu {
                device_number: DeviceNumber::new(number).expect("below 128"),
            }),
        ]
    }

    /// A parser configured like the Maestro that `encoder` talks to.
    fn parser_for(encoder: Encoder) -> RequestParser {
        let device_number = match encoder.framing {
            Framing::Compact => DeviceNumber::DEFAULT,
            Framing::Pololu { device_number } => device_number,
        };
        RequestParser::new(ParserConfig {
            device_number,
            crc_enabled: encoder.crc_enabled,
            mini_ssc: MiniSscSettings::default(),
        })
    }

    /// Largest packet buffer: `0xAA`, device, command, count, first channel, 127 targets.
    const MAX_PACKET_LEN: usize = 5 + 2 * 127;

    proptest! {
        /// Every request in every protocol, with and without CRC, reads back as itself, however
        /// the stream is cut into chunks.
        #[test]
        fn encode_then_parse_round_trips(
            requests in proptest::collection::vec(any_request(), 1..8),
            framing in any_framing(),
            crc_enabled in any::<bool>(),
            chunk_len in 1usize..16,
        ) {
            let encoder = Encoder { framing, crc_enabled };
            let mut bytes = Vec::new();
            for request in &requests {
                encoder.encode(request, &mut bytes).expect("valid request");
            }
            let mut parser = parser_for(encoder);
            let found: Vec<Parsed> = bytes.chunks(chunk_len).flat_map(|chunk| parser.feed(chunk)).collect();
            let expected: Vec<Parsed> = requests
                .into_iter()
                .map(|request| Ok((request, Protocol::from(framing))))
                .collect();
            prop_assert_eq!(found, expected);
        }

        /// Arbitrary bytes never panic nor grow the buffer past one packet, and after them
        /// two zero bytes and a packet are enough to be understood again.
        #[test]
        fn garbage_never_panics_and_resyncs(
            garbage in proptest::collection::vec(any::<u8>(), 0..600),
            crc_enabled in any::<bool>(),
            request in any_request(),
        ) {
            let encoder = Encoder { framing: Framing::Compact, crc_enabled };
            let mut parser = parser_for(encoder);
            for &byte in &garbage {
                let _ = parser.feed(&[byte]);
                prop_assert!(parser.packet.len() <= MAX_PACKET_LEN);
            }
            let mut bytes = vec![0x00, 0x00];
            encoder.encode(&request, &mut bytes).expect("valid request");
            let found = parser.feed(&bytes);
            prop_assert_eq!(found.last(), Some(&Ok((request, Protocol::Compact))));
        }
    }
}
