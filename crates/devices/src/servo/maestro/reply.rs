//! Replies: what the Maestro sends back to the three query commands.
//!
//! Replies are plain bytes (no command byte, no CRC even in CRC mode), so a host can only make
//! sense of them by knowing what it asked; [`Request::reply_kind`](super::Request::reply_kind)
//! says which kind to expect. Both directions of the layout are here: the host decodes with
//! [`ReplyKind::decode`], the emulator encodes with [`Reply::encode`].
//!
//! ```text
//! Get Position      position lo (bits 0–7), position hi (bits 8–15)   ¼ µs, little-endian
//! Get Moving State  0x00 not moving | 0x01 moving
//! Get Errors        error bits 0–7, error bits 8–15                  little-endian
//! ```
//!
//! Unlike request arguments these are full 8-bit bytes: replies travel alone in their direction,
//! so they need no bit 7 to mark where a packet starts.

use super::error_flags::ErrorFlags;

/// Which reply a request gets, and so how many bytes to read.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ReplyKind {
    /// Answer to Get Position: 2 bytes.
    Position,
    /// Answer to Get Moving State: 1 byte.
    MovingState,
    /// Answer to Get Errors: 2 bytes.
    Errors,
}

/// A decoded reply.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Reply {
    /// The channel's output after speed/acceleration limiting (what the Maestro is sending to
    /// the servo, not where the shaft is).
    Position {
        /// Pulse width in ¼ µs; 0 when the channel is off.
        position_quarter_us: u16,
    },
    /// Whether any channel has not yet reached its target.
    MovingState {
        /// True while some channel is still moving.
        moving: bool,
    },
    /// The error register, which the Maestro clears by sending it.
    Errors(ErrorFlags),
}

/// Bytes that are not a reply of the expected kind.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ReplyError {
    /// Too few or too many bytes for the kind.
    #[error("a {kind:?} reply is {expected} bytes, got {actual}")]
    Length {
        /// The expected kind.
        kind: ReplyKind,
        /// Its length.
        expected: usize,
        /// The number of bytes given.
        actual: usize,
    },
    /// A moving-state byte other than 0 or 1.
    #[error("moving-state reply byte {byte:#04x} is neither 0x00 nor 0x01")]
    MovingState {
        /// The byte received.
        byte: u8,
    },
}

impl ReplyKind {
    /// Number of bytes the Maestro sends for this kind.
    pub const fn len_bytes(self) -> usize {
        match self {
            Self::Position | Self::Errors => 2,
            Self::MovingState => 1,
        }
    }

    /// Decodes exactly one reply of this kind.
    pub fn decode(self, bytes: &[u8]) -> Result<Reply, ReplyError> {
        match (self, bytes) {
            (Self::Position, &[lo, hi]) => Ok(Reply::Position {
                position_quarter_us: u16::from_le_bytes([lo, hi]),
            }),
            (Self::MovingState, &[byte]) => match byte {
                0 | 1 => Ok(Reply::MovingState { moving: byte == 1 }),
                _ => Err(ReplyError::MovingState { byte }),
            },
            (Self::Errors, &[lo, hi]) => {
                Ok(Reply::Errors(ErrorFlags::from_bits(u16::from_le_bytes([
                    lo, hi,
                ]))))
            }
            _ => Err(ReplyError::Length {
                kind: self,
                expected: self.len_bytes(),
                actual: bytes.len(),
            }),
        }
    }
}

impl Reply {
    /// The kind of this reply.
    pub const fn kind(&self) -> ReplyKind {
        match self {
            Self::Position { .. } => ReplyKind::Position,
            Self::MovingState { .. } => ReplyKind::MovingState,
            Self::Errors(_) => ReplyKind::Errors,
        }
    }

    /// Appends the reply's bytes to `out`, as the Maestro sends them.
    pub fn encode(&self, out: &mut Vec<u8>) {
        match *self {
            Self::Position {
                position_quarter_us,
            } => out.extend(position_quarter_us.to_le_bytes()),
            Self::MovingState { moving } => out.push(u8::from(moving)),
            Self::Errors(flags) => out.extend(flags.bits().to_le_bytes()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn position_is_little_endian_quarter_microseconds() {
        assert_eq!(
            ReplyKind::Position.decode(&[0x70, 0x17]),
            Ok(Reply::Position {
                position_quarter_us: 6000
            })
        );
    }

    #[test]
    fn moving_state_is_zero_or_one() {
        assert_eq!(
            ReplyKind::MovingState.decode(&[1]),
            Ok(Reply::MovingState { moving: true })
        );
        assert_eq!(
            ReplyKind::MovingState.decode(&[2]),
            Err(ReplyError::MovingState { byte: 2 })
        );
    }

    #[test]
    fn errors_low_byte_first() {
        let Ok(Reply::Errors(flags)) = ReplyKind::Errors.decode(&[0x18, 0x01]) else {
            panic!("not an errors reply");
        };
        assert_eq!(
            flags,
            ErrorFlags::SERIAL_CRC
                | ErrorFlags::SERIAL_PROTOCOL
                | ErrorFlags::SCRIPT_PROGRAM_COUNTER
        );
    }

    #[test]
    fn wrong_length_is_an_error() {
        assert_eq!(
            ReplyKind::Position.decode(&[0x70]),
            Err(ReplyError::Length {
                kind: ReplyKind::Position,
                expected: 2,
                actual: 1
            })
        );
        assert!(ReplyKind::MovingState.decode(&[]).is_err());
        assert!(ReplyKind::Errors.decode(&[0, 0, 0]).is_err());
    }

    fn any_reply() -> impl Strategy<Value = Reply> {
        prop_oneof![
            any::<u16>().prop_map(|position_quarter_us| Reply::Position {
                position_quarter_us
            }),
            any::<bool>().prop_map(|moving| Reply::MovingState { moving }),
            any::<u16>().prop_map(|bits| Reply::Errors(ErrorFlags::from_bits(bits))),
        ]
    }

    proptest! {
        #[test]
        fn encode_then_decode_round_trips(reply in any_reply()) {
            let mut bytes = Vec::new();
            reply.encode(&mut bytes);
            prop_assert_eq!(bytes.len(), reply.kind().len_bytes());
            prop_assert_eq!(reply.kind().decode(&bytes), Ok(reply));
        }

        #[test]
        fn decode_never_panics(bytes in proptest::collection::vec(any::<u8>(), 0..4)) {
            for kind in [ReplyKind::Position, ReplyKind::MovingState, ReplyKind::Errors] {
                let _ = kind.decode(&bytes);
            }
        }
    }
}
