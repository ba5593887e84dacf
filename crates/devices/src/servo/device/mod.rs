//! The Maestro driver the recorder uses: typed commands over any `Read + Write` port.
//!
//! [`MaestroDevice`] frames each [`Request`] with the pure codec (compact or Pololu, optional
//! CRC-7), writes it, and for queries reads exactly the reply the request calls for. Every
//! call returns host time stamps from an injectable [`TimeSource`]: [`Sent`] for commands,
//! [`Answer`] for queries, whose `request_time_ns`..`reply_time_ns` brackets the moment the
//! Maestro sampled its answer (what `/servo/state` records as `request_time` and `stamp`).
//!
//! Failures are [`DeviceError`]s, never panics: a silent device is a timeout, a partial reply
//! a short reply, and a vanished one [`DeviceError::Disconnected`], which the recorder answers
//! by reopening the port ([`open_serial`]) with backoff.

mod error;
mod serial;

use std::io::{self, Read, Write};
use std::thread;
use std::time::{Duration, Instant};

use crate::servo::maestro::{Encoder, ErrorFlags, Reply, ReplyKind, Request};

pub use error::DeviceError;
use scanrig_core::clock::HostClock;
pub use scanrig_core::clock::TimeSource;
pub use serial::open_serial;

/// How the driver talks to its Maestro.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct DeviceConfig {
    /// Framing and CRC; must match the Maestro's serial settings.
    pub encoder: Encoder,
    /// How long to wait for a reply to complete.
    pub reply_timeout: Duration,
}

impl Default for DeviceConfig {
    /// Compact protocol without CRC (the factory setting), 100 ms reply timeout.
    fn default() -> Self {
        Self {
            encoder: Encoder::default(),
            reply_timeout: Duration::from_millis(100),
        }
    }
}

/// A command was written.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Sent {
    /// Host time just before the request was written, ns.
    pub request_time_ns: i64,
}

/// A query's answer and when it was asked and answered.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Answer<T> {
    /// The decoded reply.
    pub value: T,
    /// Host time just before the request was written, ns.
    pub request_time_ns: i64,
    /// Host time just after the last reply byte was read, ns.
    pub reply_time_ns: i64,
}

/// A Pololu Maestro on a serial port.
///
/// `P` is any byte port whose reads return within a bounded time, reporting "nothing yet"
/// as `TimedOut` or `WouldBlock` (as `serialport` ports do): the driver enforces its reply
/// timeout between reads.
pub struct MaestroDevice<P, C = HostClock> {
    port: P,
    config: DeviceConfig,
    clock: C,
    /// The request being written, reused between calls.
    packet: Vec<u8>,
    /// A reply timed out, so late bytes may still arrive: drop them before the next query.
    stale_input: bool,
}

impl<P: Read + Write> MaestroDevice<P> {
    /// A driver stamping times on a [`HostClock`] started now.
    pub fn new(port: P, config: DeviceConfig) -> Self {
        Self::with_clock(port, config, HostClock::start())
    }
}

impl<P: Read + Write, C: TimeSource> MaestroDevice<P, C> {
    /// A driver stamping times with `clock` (the recorder's time base).
    pub fn with_clock(port: P, config: DeviceConfig, clock: C) -> Self {
        Self {
            port,
            config,
            clock,
            packet: Vec::new(),
            stale_input: false,
        }
    }

    /// Moves `channel` toward `target_quarter_us` (0 stops its pulses).
    pub fn set_target(&mut self, channel: u8, target_quarter_us: u16) -> Result<Sent, DeviceError> {
        self.send(&Request::SetTarget {
            channel,
            target_quarter_us,
        })
    }

    /// Sets the targets of `first_channel` and the channels after it in one packet.
    pub fn set_multiple_targets(
        &mut self,
        first_channel: u8,
        targets_quarter_us: &[u16],
    ) -> Result<Sent, DeviceError> {
        self.send(&Request::SetMultipleTargets {
            first_channel,
            targets_quarter_us: targets_quarter_us.to_vec(),
        })
    }

    /// Limits `channel`'s speed to `speed` (¼ µs)/(10 ms); 0 = unlimited.
    pub fn set_speed(&mut self, channel: u8, speed: u16) -> Result<Sent, DeviceError> {
        self.send(&Request::SetSpeed { channel, speed })
    }

    /// Limits `channel`'s acceleration to `accel` (¼ µs)/(10 ms)/(80 ms); 0 = unlimited.
    pub fn set_acceleration(&mut self, channel: u8, accel: u8) -> Result<Sent, DeviceError> {
        self.send(&Request::SetAcceleration { channel, accel })
    }

    /// Sends every channel to its home setting.
    pub fn go_home(&mut self) -> Result<Sent, DeviceError> {
        self.send(&Request::GoHome)
    }

    /// The pulse width `channel` is sending, in ¼ µs, after speed and acceleration limits
    /// (not the shaft's position: the servo reports nothing).
    pub fn get_position(&mut self, channel: u8) -> Result<Answer<u16>, DeviceError> {
        self.query(
            &Request::GetPosition { channel },
            ReplyKind::Position,
            |reply| match reply {
                Reply::Position {
                    position_quarter_us,
                } => Some(position_quarter_us),
                _ => None,
            },
        )
    }

    /// Whether any channel is still moving toward its target.
    pub fn get_moving_state(&mut self) -> Result<Answer<bool>, DeviceError> {
        self.query(
            &Request::GetMovingState,
            ReplyKind::MovingState,
            |reply| match reply {
                Reply::MovingState { moving } => Some(moving),
                _ => None,
            },
        )
    }

    /// The error register; reading it clears it on the Maestro.
    pub fn get_errors(&mut self) -> Result<Answer<ErrorFlags>, DeviceError> {
        self.query(
            &Request::GetErrors,
            ReplyKind::Errors,
            |reply| match reply {
                Reply::Errors(flags) => Some(flags),
                _ => None,
            },
        )
    }

    /// Writes one request; returns the time just before the write.
    fn send(&mut self, request: &Request) -> Result<Sent, DeviceError> {
        self.packet.clear();
        self.config.encoder.encode(request, &mut self.packet)?;
        let request_time_ns = self.clock.now_ns();
        let written = self.port.write_all(&self.packet);
        written
            .and_then(|()| self.port.flush())
            .map_err(|source| DeviceError::from_io(command_name(request), source))?;
        Ok(Sent { request_time_ns })
    }

    /// Writes a query, then reads and decodes its reply of `kind`; `value` picks the reply's
    /// content.
    fn query<T>(
        &mut self,
        request: &Request,
        kind: ReplyKind,
        value: impl FnOnce(Reply) -> Option<T>,
    ) -> Result<Answer<T>, DeviceError> {
        let command = command_name(request);
        if self.stale_input {
            self.discard_input(command)?;
        }
        let Sent { request_time_ns } = self.send(request)?;
        let bytes = self.read_reply(command, kind)?;
        let reply_time_ns = self.clock.now_ns();
        let reply = kind
            .decode(&bytes)
            .map_err(|source| DeviceError::BadReply { command, source })?;
        let value = value(reply).ok_or(DeviceError::UnexpectedReply { command, reply })?;
        Ok(Answer {
            value,
            request_time_ns,
            reply_time_ns,
        })
    }

    /// Reads exactly the reply of `kind`, waiting at most the reply timeout.
    fn read_reply(
        &mut self,
        command: &'static str,
        kind: ReplyKind,
    ) -> Result<Vec<u8>, DeviceError> {
        let timeout = self.config.reply_timeout;
        let deadline = Instant::now() + timeout;
        let mut reply = vec![0; kind.len_bytes()];
        let mut filled = 0;
        while let Some(rest) = reply.get_mut(filled..).filter(|rest| !rest.is_empty()) {
            match self.port.read(rest) {
                Ok(0) => {
                    let source = io::Error::new(io::ErrorKind::UnexpectedEof, "the port closed");
                    return Err(DeviceError::Disconnected { source });
                }
                Ok(count) => filled += count,
                Err(error) => pause_unless_failed(command, error)?,
            }
            if filled < reply.len() && Instant::now() >= deadline {
                self.stale_input = true;
                reply.truncate(filled);
                return Err(if reply.is_empty() {
                    DeviceError::Timeout { command, timeout }
                } else {
                    DeviceError::ShortReply {
                        command,
                        expected_bytes: kind.len_bytes(),
                        received: reply,
                        timeout,
                    }
                });
            }
        }
        Ok(reply)
    }

    /// Reads and drops whatever is waiting (a late reply), for at most one reply timeout.
    fn discard_input(&mut self, command: &'static str) -> Result<(), DeviceError> {
        let deadline = Instant::now() + self.config.reply_timeout;
        let mut scratch = [0; 64];
        while Instant::now() < deadline {
            match self.port.read(&mut scratch) {
                Ok(0) => break,
                Ok(_) => {}
                Err(error) => {
                    pause_unless_failed(command, error)?;
                    break;
                }
            }
        }
        self.stale_input = false;
        Ok(())
    }
}

/// Lets a read error pass that only means "no byte yet" (pausing briefly for a non-blocking
/// port) or an interruption; anything else is a failure.
fn pause_unless_failed(command: &'static str, error: io::Error) -> Result<(), DeviceError> {
    match error.kind() {
        io::ErrorKind::WouldBlock => {
            thread::sleep(Duration::from_millis(1));
            Ok(())
        }
        io::ErrorKind::TimedOut | io::ErrorKind::Interrupted => Ok(()),
        _ => Err(DeviceError::from_io(command, error)),
    }
}

/// The user's guide name of a request, for error messages.
fn command_name(request: &Request) -> &'static str {
    match request {
        Request::SetTarget { .. } => "Set Target",
        Request::SetMultipleTargets { .. } => "Set Multiple Targets",
        Request::SetSpeed { .. } => "Set Speed",
        Request::SetAcceleration { .. } => "Set Acceleration",
        Request::GetPosition { .. } => "Get Position",
        Request::GetMovingState => "Get Moving State",
        Request::GetErrors => "Get Errors",
        Request::GoHome => "Go Home",
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::servo::maestro::{DeviceNumber, Framing, InvalidRequest};
    use std::collections::VecDeque;

    /// A port that answers each write with the next scripted reply, and otherwise has nothing
    /// to read (a read times out, as a serial port's does).
    #[derive(Default)]
    struct ScriptedPort {
        written: Vec<u8>,
        input: VecDeque<u8>,
        replies: VecDeque<Vec<u8>>,
        read_error: Option<fn() -> io::Error>,
        write_error: Option<fn() -> io::Error>,
    }

    impl ScriptedPort {
        fn answering(replies: &[&[u8]]) -> Self {
            Self {
                replies: replies.iter().map(|reply| reply.to_vec()).collect(),
                ..Self::default()
            }
        }
    }

    impl Read for ScriptedPort {
        fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
            if let Some(error) = self.read_error {
                return Err(error());
            }
            if self.input.is_empty() {
                return Err(io::ErrorKind::TimedOut.into());
            }
            let count = buf.len().min(self.input.len());
            for (slot, byte) in buf.iter_mut().zip(self.input.drain(..count)) {
                *slot = byte;
            }
            Ok(count)
        }
    }

    impl Write for ScriptedPort {
        fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
            if let Some(error) = self.write_error {
                return Err(error());
            }
            self.written.extend_from_slice(buf);
            self.input
                .extend(self.replies.pop_front().unwrap_or_default());
            Ok(buf.len())
        }

        fn flush(&mut self) -> io::Result<()> {
            Ok(())
        }
    }

    const FAST: DeviceConfig = DeviceConfig {
        encoder: Encoder {
            framing: Framing::Compact,
            crc_enabled: false,
        },
        reply_timeout: Duration::from_millis(20),
    };

    /// A driver whose clock reads 100, 101, 102, … ns.
    fn device(
        port: ScriptedPort,
        config: DeviceConfig,
    ) -> MaestroDevice<ScriptedPort, impl TimeSource> {
        let ticks = std::sync::atomic::AtomicI64::new(100);
        let clock = move || ticks.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        MaestroDevice::with_clock(port, config, clock)
    }

    #[test]
    fn every_command_goes_out_as_the_guide_writes_it() {
        let replies: [&[u8]; 8] = [
            &[],
            &[],
            &[],
            &[],
            &[0x70, 0x17],
            &[0x01],
            &[0x10, 0x00],
            &[],
        ];
        let mut maestro = device(ScriptedPort::answering(&replies), FAST);
        assert_eq!(
            maestro.set_target(0, 6000).ok(),
            Some(Sent {
                request_time_ns: 100
            })
        );
        maestro.set_multiple_targets(3, &[0, 6000]).expect("sent");
        maestro.set_speed(5, 140).expect("sent");
        maestro.set_acceleration(1, 255).expect("sent");
        let position = maestro.get_position(3).expect("answered");
        assert_eq!(
            position,
            Answer {
                value: 6000,
                request_time_ns: 104,
                reply_time_ns: 105
            }
        );
        assert!(maestro.get_moving_state().expect("answered").value);
        let errors = maestro.get_errors().expect("answered").value;
        assert_eq!(errors, ErrorFlags::SERIAL_PROTOCOL);
        maestro.go_home().expect("sent");
        let expected: &[&[u8]] = &[
            &[0x84, 0x00, 0x70, 0x2E],
            &[0x9F, 0x02, 0x03, 0x00, 0x00, 0x70, 0x2E],
            &[0x87, 0x05, 0x0C, 0x01],
            &[0x89, 0x01, 0x7F, 0x01],
            &[0x90, 0x03],
            &[0x93],
            &[0xA1],
            &[0xA2],
        ];
        assert_eq!(maestro.port.written, expected.concat());
    }

    /// Pololu's forum example: Get Position channel 0 on device 1 with CRC ends in 0x6B.
    #[test]
    fn pololu_framing_with_crc() {
        let config = DeviceConfig {
            encoder: Encoder {
                framing: Framing::Pololu {
                    device_number: DeviceNumber::new(1).expect("in range"),
                },
                crc_enabled: true,
            },
            ..FAST
        };
        let mut maestro = device(ScriptedPort::answering(&[&[0x00, 0x10]]), config);
        assert_eq!(maestro.get_position(0).expect("answered").value, 0x1000);
        assert_eq!(maestro.port.written, [0xAA, 0x01, 0x10, 0x00, 0x6B]);
    }

    #[test]
    fn silence_is_a_timeout_and_a_partial_reply_a_short_one() {
        let mut maestro = device(ScriptedPort::answering(&[&[], &[0x70]]), FAST);
        assert!(matches!(
            maestro.get_errors(),
            Err(DeviceError::Timeout {
                command: "Get Errors",
                ..
            })
        ));
        match maestro.get_position(0) {
            Err(DeviceError::ShortReply {
                expected_bytes: 2,
                received,
                ..
            }) => assert_eq!(received, [0x70]),
            other => panic!("expected a short reply, got {other:?}"),
        }
    }

    /// The rest of a reply that came too late is dropped, not taken for the next answer.
    #[test]
    fn late_bytes_are_dropped_before_the_next_query() {
        let mut maestro = device(ScriptedPort::answering(&[&[0x70]]), FAST);
        assert!(maestro.get_position(0).is_err());
        maestro.port.input.push_back(0x17);
        maestro.port.replies.push_back(vec![0x00, 0x00]);
        let errors = maestro.get_errors().expect("answered");
        assert_eq!(errors.value, ErrorFlags::NONE);
    }

    #[test]
    fn nonsense_reply_is_a_bad_reply() {
        let mut maestro = device(ScriptedPort::answering(&[&[0x02]]), FAST);
        assert!(matches!(
            maestro.get_moving_state(),
            Err(DeviceError::BadReply {
                command: "Get Moving State",
                ..
            })
        ));
    }

    #[test]
    fn invalid_requests_write_nothing() {
        let mut maestro = device(ScriptedPort::default(), FAST);
        assert!(matches!(
            maestro.set_target(24, 6000),
            Err(DeviceError::InvalidRequest(InvalidRequest::Channel {
                channel: 24
            }))
        ));
        assert!(maestro.set_multiple_targets(0, &[]).is_err());
        assert!(maestro.port.written.is_empty());
    }

    #[test]
    fn a_vanished_port_is_a_disconnection() {
        let eio = || io::Error::from_raw_os_error(nix::errno::Errno::EIO as i32);
        let mut reads_eio = device(
            ScriptedPort {
                read_error: Some(eio),
                ..ScriptedPort::default()
            },
            FAST,
        );
        assert!(
            reads_eio
                .get_position(0)
                .is_err_and(|e| e.is_disconnected())
        );
        let mut hung_up = device(
            ScriptedPort {
                write_error: Some(|| io::ErrorKind::BrokenPipe.into()),
                ..ScriptedPort::default()
            },
            FAST,
        );
        assert!(
            hung_up
                .set_target(0, 6000)
                .is_err_and(|e| e.is_disconnected())
        );
        let mut denied = device(
            ScriptedPort {
                read_error: Some(|| io::ErrorKind::PermissionDenied.into()),
                ..ScriptedPort::default()
            },
            FAST,
        );
        assert!(matches!(
            denied.get_errors(),
            Err(DeviceError::Io {
                command: "Get Errors",
                ..
            })
        ));
    }

    #[test]
    fn end_of_file_is_a_disconnection() {
        let mut closed = MaestroDevice::with_clock(io::Cursor::new(Vec::new()), FAST, || 0);
        assert!(closed.get_errors().is_err_and(|e| e.is_disconnected()));
    }

    #[test]
    fn a_missing_path_is_a_disconnection() {
        let dir = tempfile::tempdir().expect("temp dir");
        let result = open_serial(&dir.path().join("ttyACM9"), 115_200);
        assert!(result.is_err_and(|e| e.is_disconnected()));
    }
}
