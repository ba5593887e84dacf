//! Requests: the typed servo commands and the layout of their payloads.
//!
//! The payload is what follows the command byte, identical in the compact and Pololu protocols
//! (user's guide, "Serial Servo Commands"). Both directions live here, side by side, so the
//! host encoder and the device parser cannot disagree about a layout:
//!
//! ```text
//! command              byte  payload
//! Set Target           0x84  channel, target lo, target hi            target in ¼ µs, 0 = pulses off
//! Set Multiple Targets 0x9F  count, first channel, (lo, hi) × count
//! Set Speed            0x87  channel, speed lo, speed hi              (¼ µs)/(10 ms), 0 = unlimited
//! Set Acceleration     0x89  channel, accel lo, accel hi              (¼ µs)/(10 ms)/(80 ms), 0–255
//! Get Position         0x90  channel                                  → 2-byte reply
//! Get Moving State     0x93  —                                        → 1-byte reply
//! Get Errors           0xA1  —                                        → 2-byte reply
//! Go Home              0xA2  —
//! ```
//!
//! Every 14-bit value travels as two data bytes, low 7 bits first:
//!
//! ```text
//! value  13 12 11 10  9  8  7 | 6  5  4  3  2  1  0
//! lo      0 [ 6  5  4  3  2  1  0]
//! hi      0 [13 12 11 10  9  8  7]
//! ```

use super::reply::ReplyKind;

/// Channels of the largest Maestro (Mini Maestro 24); channel numbers are `0..CHANNEL_COUNT`.
pub const CHANNEL_COUNT: u8 = 24;
/// Largest value two 7-bit data bytes carry.
pub const MAX_14_BIT: u16 = 0x3FFF;

/// One command to the Maestro.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub enum Request {
    /// Move a channel toward a pulse width (subject to its speed and acceleration limits).
    SetTarget {
        /// Channel, 0–23.
        channel: u8,
        /// Pulse width in ¼ µs (1500 µs = 6000); 0 stops the pulses.
        target_quarter_us: u16,
    },
    /// Set the targets of consecutive channels in one packet (Mini Maestro 12/18/24).
    SetMultipleTargets {
        /// Channel of the first target.
        first_channel: u8,
        /// Targets in ¼ µs for `first_channel`, `first_channel + 1`, …; at least one.
        targets_quarter_us: Vec<u16>,
    },
    /// Limit how fast a channel's output changes.
    SetSpeed {
        /// Channel, 0–23.
        channel: u8,
        /// Speed limit in (¼ µs)/(10 ms); 0 = unlimited.
        speed: u16,
    },
    /// Limit how fast a channel's speed changes.
    SetAcceleration {
        /// Channel, 0–23.
        channel: u8,
        /// Acceleration limit in (¼ µs)/(10 ms)/(80 ms); 0 = unlimited.
        accel: u8,
    },
    /// Read a channel's output after speed/acceleration limiting (not the servo shaft's angle:
    /// hobby servos report nothing back).
    GetPosition {
        /// Channel, 0–23.
        channel: u8,
    },
    /// Ask whether any channel is still moving toward its target.
    GetMovingState,
    /// Read and clear the error register.
    GetErrors,
    /// Send every channel to its configured home position, as after an error.
    GoHome,
}

/// A request that no Maestro would accept.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum InvalidRequest {
    /// A channel number beyond the last channel.
    #[error("channel {channel} is out of range (the Maestro has at most 24 channels, 0-23)")]
    Channel {
        /// The offending channel.
        channel: u8,
    },
    /// A Set Multiple Targets block that runs past the last channel.
    #[error("{count} targets from channel {first_channel} run past channel 23")]
    TargetBlock {
        /// First channel of the block.
        first_channel: u8,
        /// Number of targets.
        count: usize,
    },
    /// A Set Multiple Targets without targets.
    #[error("Set Multiple Targets needs at least one target")]
    NoTargets,
    /// A value that does not fit in two 7-bit data bytes.
    #[error("{field} {value} does not fit in 14 bits (at most 16383)")]
    Value {
        /// Which argument.
        field: &'static str,
        /// The offending value.
        value: u16,
    },
}

/// The command byte (compact form) of each request; the Pololu protocol sends it with bit 7
/// cleared.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Opcode {
    SetTarget = 0x84,
    SetSpeed = 0x87,
    SetAcceleration = 0x89,
    GetPosition = 0x90,
    GetMovingState = 0x93,
    SetMultipleTargets = 0x9F,
    GetErrors = 0xA1,
    GoHome = 0xA2,
}

impl Opcode {
    /// The request a compact command byte stands for, if it is one this codec models.
    pub(crate) const fn from_command_byte(byte: u8) -> Option<Self> {
        Some(match byte {
            0x84 => Self::SetTarget,
            0x87 => Self::SetSpeed,
            0x89 => Self::SetAcceleration,
            0x90 => Self::GetPosition,
            0x93 => Self::GetMovingState,
            0x9F => Self::SetMultipleTargets,
            0xA1 => Self::GetErrors,
            0xA2 => Self::GoHome,
            _ => return None,
        })
    }

    /// The compact command byte.
    pub(crate) const fn command_byte(self) -> u8 {
        self as u8
    }
}

/// How far a payload received so far gets.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) enum Payload {
    /// Not all bytes are in yet.
    Incomplete,
    /// The payload is complete and means this (or is nonsense for this reason).
    Complete(Result<Request, InvalidRequest>),
}

impl Request {
    /// The command byte this request is sent with.
    pub(crate) const fn opcode(&self) -> Opcode {
        match self {
            Self::SetTarget { .. } => Opcode::SetTarget,
            Self::SetMultipleTargets { .. } => Opcode::SetMultipleTargets,
            Self::SetSpeed { .. } => Opcode::SetSpeed,
            Self::SetAcceleration { .. } => Opcode::SetAcceleration,
            Self::GetPosition { .. } => Opcode::GetPosition,
            Self::GetMovingState => Opcode::GetMovingState,
            Self::GetErrors => Opcode::GetErrors,
            Self::GoHome => Opcode::GoHome,
        }
    }

    /// Checks every argument against what the wire and the device allow.
    pub fn validate(&self) -> Result<(), InvalidRequest> {
        match self {
            Self::SetTarget {
                channel,
                target_quarter_us,
            } => {
                check_channel(*channel)?;
                check_14_bit("target", *target_quarter_us)
            }
            Self::SetMultipleTargets {
                first_channel,
                targets_quarter_us,
            } => {
                if targets_quarter_us.is_empty() {
                    return Err(InvalidRequest::NoTargets);
                }
                let count = targets_quarter_us.len();
                if usize::from(*first_channel) + count > usize::from(CHANNEL_COUNT) {
                    return Err(InvalidRequest::TargetBlock {
                        first_channel: *first_channel,
                        count,
                    });
                }
                targets_quarter_us
                    .iter()
                    .try_for_each(|&target| check_14_bit("target", target))
            }
            Self::SetSpeed { channel, speed } => {
                check_channel(*channel)?;
                check_14_bit("speed", *speed)
            }
            Self::SetAcceleration { channel, .. } | Self::GetPosition { channel } => {
                check_channel(*channel)
            }
            Self::GetMovingState | Self::GetErrors | Self::GoHome => Ok(()),
        }
    }

    /// Appends the payload (everything after the command byte) to `out`. Assumes
    /// [`validate`](Self::validate) passed, so every value fits its bytes.
    pub(crate) fn write_payload(&self, out: &mut Vec<u8>) {
        match self {
            Self::SetTarget {
                channel,
                target_quarter_us: value,
            }
            | Self::SetSpeed {
                channel,
                speed: value,
            } => {
                out.push(*channel);
                push_14_bit(out, *value);
            }
            Self::SetAcceleration { channel, accel } => {
                out.push(*channel);
                push_14_bit(out, u16::from(*accel));
            }
            Self::SetMultipleTargets {
                first_channel,
                targets_quarter_us,
            } => {
                // validate() bounds the count by CHANNEL_COUNT, so it fits a data byte.
                out.push(u8::try_from(targets_quarter_us.len()).unwrap_or(0));
                out.push(*first_channel);
                for &target in targets_quarter_us {
                    push_14_bit(out, target);
                }
            }
            Self::GetPosition { channel } => out.push(*channel),
            Self::GetMovingState | Self::GetErrors | Self::GoHome => {}
        }
    }

    /// Reads the payload of an `opcode` packet from the data bytes received so far (all with
    /// bit 7 clear). Says [`Payload::Incomplete`] until exactly the right number is in.
    ///
    /// The device side of two quirks: an acceleration above 255 is clamped to 255 (as the
    /// Maestro does, per Pololu's forum answer "Speed and Acceleration in Arduino"), and a
    /// Set Multiple Targets count of 0 is nonsense and rejected.
    pub(crate) fn read_payload(opcode: Opcode, payload: &[u8]) -> Payload {
        let request = match (opcode, payload) {
            (Opcode::SetTarget, &[channel, lo, hi]) => Self::SetTarget {
                channel,
                target_quarter_us: join_14_bit(lo, hi),
            },
            (Opcode::SetSpeed, &[channel, lo, hi]) => Self::SetSpeed {
                channel,
                speed: join_14_bit(lo, hi),
            },
            (Opcode::SetAcceleration, &[channel, lo, hi]) => Self::SetAcceleration {
                channel,
                accel: u8::try_from(join_14_bit(lo, hi)).unwrap_or(u8::MAX),
            },
            (Opcode::SetMultipleTargets, &[count, first_channel, ref targets @ ..])
                if targets.len() == 2 * usize::from(count) =>
            {
                Self::SetMultipleTargets {
                    first_channel,
                    targets_quarter_us: targets
                        .as_chunks::<2>()
                        .0
                        .iter()
                        .map(|&[lo, hi]| join_14_bit(lo, hi))
                        .collect(),
                }
            }
            (Opcode::GetPosition, &[channel]) => Self::GetPosition { channel },
            (Opcode::GetMovingState, []) => Self::GetMovingState,
            (Opcode::GetErrors, []) => Self::GetErrors,
            (Opcode::GoHome, []) => Self::GoHome,
            _ => return Payload::Incomplete,
        };
        Payload::Complete(request.validate().map(|()| request))
    }

    /// What the Maestro answers to this request, if anything.
    pub const fn reply_kind(&self) -> Option<ReplyKind> {
        match self {
            Self::GetPosition { .. } => Some(ReplyKind::Position),
            Self::GetMovingState => Some(ReplyKind::MovingState),
            Self::GetErrors => Some(ReplyKind::Errors),
            Self::SetTarget { .. }
            | Self::SetMultipleTargets { .. }
            | Self::SetSpeed { .. }
            | Self::SetAcceleration { .. }
            | Self::GoHome => None,
        }
    }

    /// How many reply bytes a driver must read after sending this request (0 for none).
    pub const fn reply_len_bytes(&self) -> usize {
        match self.reply_kind() {
            Some(kind) => kind.len_bytes(),
            None => 0,
        }
    }
}

fn check_channel(channel: u8) -> Result<(), InvalidRequest> {
    if channel < CHANNEL_COUNT {
        Ok(())
    } else {
        Err(InvalidRequest::Channel { channel })
    }
}

fn check_14_bit(field: &'static str, value: u16) -> Result<(), InvalidRequest> {
    if value <= MAX_14_BIT {
        Ok(())
    } else {
        Err(InvalidRequest::Value { field, value })
    }
}

/// Appends a 14-bit value as two data bytes, low 7 bits first.
fn push_14_bit(out: &mut Vec<u8>, value: u16) {
    let [lo, hi] = [value & 0x7F, (value >> 7) & 0x7F].map(|bits| bits as u8);
    out.extend([lo, hi]);
}

/// The 14-bit value of two data bytes, low 7 bits first.
fn join_14_bit(lo: u8, hi: u8) -> u16 {
    u16::from(lo & 0x7F) | u16::from(hi & 0x7F) << 7
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn validation_names_the_bad_argument() {
        let cases = [
            (
                Request::SetTarget {
                    channel: 24,
                    target_quarter_us: 6000,
                },
                InvalidRequest::Channel { channel: 24 },
            ),
            (
                Request::SetSpeed {
                    channel: 0,
                    speed: 0x4000,
                },
                InvalidRequest::Value {
                    field: "speed",
                    value: 0x4000,
                },
            ),
            (
                Request::SetMultipleTargets {
                    first_channel: 20,
                    targets_quarter_us: vec![6000; 5],
                },
                InvalidRequest::TargetBlock {
                    first_channel: 20,
                    count: 5,
                },
            ),
            (
                Request::SetMultipleTargets {
                    first_channel: 0,
                    targets_quarter_us: vec![],
                },
                InvalidRequest::NoTargets,
            ),
            (
                Request::GetPosition { channel: 200 },
                InvalidRequest::Channel { channel: 200 },
            ),
        ];
        for (request, error) in cases {
            assert_eq!(request.validate(), Err(error), "{request:?}");
        }
        let last_block = Request::SetMultipleTargets {
            first_channel: 20,
            targets_quarter_us: vec![MAX_14_BIT; 4],
        };
        assert_eq!(last_block.validate(), Ok(()));
    }

    #[test]
    fn fourteen_bit_values_split_low_bits_first() {
        let mut out = Vec::new();
        push_14_bit(&mut out, 6000);
        assert_eq!(out, [0x70, 0x2E]);
        assert_eq!(join_14_bit(0x70, 0x2E), 6000);
        for value in [0, 1, 0x7F, 0x80, MAX_14_BIT] {
            out.clear();
            push_14_bit(&mut out, value);
            assert_eq!(join_14_bit(out[0], out[1]), value);
        }
    }

    #[test]
    fn payload_is_incomplete_until_the_last_byte() {
        let full = [0x02, 0x03, 0x00, 0x00, 0x70, 0x2E];
        for len in 0..full.len() {
            assert_eq!(
                Request::read_payload(Opcode::SetMultipleTargets, &full[..len]),
                Payload::Incomplete
            );
        }
        assert_eq!(
            Request::read_payload(Opcode::SetMultipleTargets, &full),
            Payload::Complete(Ok(Request::SetMultipleTargets {
                first_channel: 3,
                targets_quarter_us: vec![0, 6000],
            }))
        );
    }

    #[test]
    fn device_side_quirks() {
        assert_eq!(
            Request::read_payload(Opcode::SetAcceleration, &[1, 0x7F, 0x7F]),
            Payload::Complete(Ok(Request::SetAcceleration {
                channel: 1,
                accel: 255
            }))
        );
        assert_eq!(
            Request::read_payload(Opcode::SetMultipleTargets, &[0, 5]),
            Payload::Complete(Err(InvalidRequest::NoTargets))
        );
        assert_eq!(
            Request::read_payload(Opcode::GetPosition, &[24]),
            Payload::Complete(Err(InvalidRequest::Channel { channel: 24 }))
        );
    }

    #[test]
    fn reply_lengths() {
        assert_eq!(Request::GetPosition { channel: 0 }.reply_len_bytes(), 2);
        assert_eq!(Request::GetMovingState.reply_len_bytes(), 1);
        assert_eq!(Request::GetErrors.reply_len_bytes(), 2);
        assert_eq!(Request::GoHome.reply_len_bytes(), 0);
        assert_eq!(
            Request::SetTarget {
                channel: 0,
                target_quarter_us: 0
            }
            .reply_len_bytes(),
            0
        );
    }
}
