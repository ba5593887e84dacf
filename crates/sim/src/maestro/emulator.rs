//! The Maestro as a sans-IO state machine: request bytes and the time in, reply bytes out.
//!
//! What it models, following the user's guide:
//!
//! * the serial input read by [`RequestParser`] (compact, Pololu for its own device number,
//!   Mini SSC; CRC-7 when enabled);
//! * each channel's output under its speed and acceleration limits ([`ChannelLimiter`]),
//!   updated every [`UPDATE_PERIOD`] on a fixed 10 ms grid from the emulator's epoch; an
//!   unlimited target, or one given to a channel that is off, takes effect at once;
//! * Get Position reports the output (the commanded, limited pulse), never the shaft;
//! * the error register: a malformed packet sets its bit, and — as on the real device — any
//!   error sends every channel to its home setting; Get Errors returns and clears the bits;
//! * Go Home and start-up apply the [`Home`] setting.
//!
//! Requests naming a channel the device lacks are protocol errors (Mini SSC addresses beyond
//! the last channel belong to the next controller on the line and are ignored). Set Multiple
//! Targets is accepted whatever the channel count, though the real Micro Maestro lacks it.
//!
//! Servo models ([`ServoModel`]) attached to channels follow the outputs; their true angles
//! are kept as [`ShaftHistory`] for the virtual laser. Time is passed in explicitly as the
//! time since the emulator's epoch, so tests run it on a virtual clock.

use std::time::Duration;

use crate::servo::ServoModel;
use scanrig_core::rig::quarter_us_to_us;
use scanrig_devices::servo::maestro::{
    CHANNEL_COUNT, ChannelLimiter, DeviceNumber, ErrorFlags, MAX_14_BIT, ParserConfig, Protocol,
    Reply, Request, RequestParser, UPDATE_PERIOD,
};

use super::truth::{ShaftHistory, ShaftSample};

/// What a channel does at start-up, on Go Home and after an error ("On startup or error").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Home {
    /// Stop sending pulses (the servo goes limp).
    Off,
    /// Leave the channel as it is.
    Ignore,
    /// Move to this target, in ¼ µs, under the channel's limits (at once at start-up).
    GoTo {
        /// The home pulse width in ¼ µs.
        target_quarter_us: u16,
    },
}

impl Home {
    /// Neutral, 1500 µs.
    pub const NEUTRAL: Self = Self::GoTo {
        target_quarter_us: 6000,
    };
}

/// How the emulated Maestro is set up.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct MaestroConfig {
    /// Number of channels, 1–24 (6 for a Micro Maestro).
    pub channel_count: u8,
    /// Pololu-protocol device number.
    pub device_number: DeviceNumber,
    /// Require a CRC-7 byte after every compact and Pololu packet.
    pub crc_enabled: bool,
    /// Home setting of every channel.
    pub home: Home,
    /// Grid of the ground-truth shaft samples.
    pub truth_sample_period: Duration,
    /// Number of ground-truth samples kept per servo.
    pub truth_capacity: usize,
}

impl Default for MaestroConfig {
    /// A Micro Maestro 6 with factory serial settings (device 12, no CRC), every channel
    /// homed to neutral, truth sampled every 1 ms for the last 60 s.
    fn default() -> Self {
        Self {
            channel_count: 6,
            device_number: DeviceNumber::DEFAULT,
            crc_enabled: false,
            home: Home::NEUTRAL,
            truth_sample_period: Duration::from_millis(1),
            truth_capacity: 60_000,
        }
    }
}

/// A configuration the emulator cannot run, or a channel it does not have.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum EmulatorError {
    /// Channel count outside 1–24.
    #[error("a Maestro has 1 to 24 channels, not {0}")]
    ChannelCount(u8),
    /// A home target beyond 14 bits.
    #[error("home target {0} does not fit in 14 bits (at most 16383)")]
    HomeTarget(u16),
    /// A zero truth sample period.
    #[error("the ground-truth sample period must be positive")]
    TruthSamplePeriod,
    /// A channel number beyond the last channel.
    #[error("channel {channel} does not exist (the emulator has {channel_count})")]
    NoSuchChannel {
        /// The channel asked for.
        channel: u8,
        /// Channels the emulator has.
        channel_count: u8,
    },
}

/// What the emulator has received and sent, for tests and `scanrig sim --json`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct Counters {
    /// Bytes fed in.
    pub bytes_received: u64,
    /// Reply bytes returned.
    pub bytes_sent: u64,
    /// Requests for this device that were carried out.
    pub requests: u64,
    /// Replies sent (one per query).
    pub replies: u64,
    /// Malformed packets and requests naming a missing channel.
    pub protocol_errors: u64,
    /// 10 ms output updates applied.
    pub updates: u64,
}

/// A servo model on a channel, with its own clock and truth record.
#[derive(Debug, Clone)]
struct AttachedServo {
    model: ServoModel,
    history: ShaftHistory,
    /// The time the model has been stepped to.
    time: Duration,
    /// The next grid time to sample at.
    next_sample: Duration,
}

impl AttachedServo {
    /// Steps the model to `time`, sampling every grid point passed on the way.
    fn step_to(&mut self, time: Duration, period: Duration) {
        while self.next_sample <= time {
            self.model.step(self.next_sample - self.time);
            self.time = self.next_sample;
            self.record();
            self.next_sample += period;
        }
        self.model.step(time.saturating_sub(self.time));
        self.time = self.time.max(time);
    }

    /// Gives the servo the channel's output; a jump of the shaft is recorded as a step.
    fn command(&mut self, position_quarter_us: u16) {
        let pulse_us = (position_quarter_us != 0).then(|| quarter_us_to_us(position_quarter_us));
        let before_rad = self.model.shaft_angle_rad();
        self.model.command(pulse_us);
        if self.model.shaft_angle_rad() != before_rad {
            self.history.push(ShaftSample {
                time: self.time,
                angle_rad: before_rad,
            });
            self.record();
        }
    }

    /// Samples the shaft at the model's time.
    fn record(&mut self) {
        self.history.push(ShaftSample {
            time: self.time,
            angle_rad: self.model.shaft_angle_rad(),
        });
    }
}

#[derive(Debug, Clone)]
struct Channel {
    limiter: ChannelLimiter,
    servo: Option<AttachedServo>,
}

impl Channel {
    fn drive_servo(&mut self) {
        let position_quarter_us = self.limiter.position_quarter_us();
        if let Some(servo) = &mut self.servo {
            servo.command(position_quarter_us);
        }
    }
}

/// An emulated Pololu Maestro.
#[derive(Debug, Clone)]
pub struct MaestroEmulator {
    config: MaestroConfig,
    parser: RequestParser,
    errors: ErrorFlags,
    channels: Vec<Channel>,
    /// The latest time seen; time never runs backwards.
    now: Duration,
    next_update: Duration,
    counters: Counters,
}

impl MaestroEmulator {
    /// A Maestro just powered up at time zero: channels at their home setting, no errors.
    pub fn new(config: MaestroConfig) -> Result<Self, EmulatorError> {
        if !(1..=CHANNEL_COUNT).contains(&config.channel_count) {
            return Err(EmulatorError::ChannelCount(config.channel_count));
        }
        if let Home::GoTo { target_quarter_us } = config.home
            && target_quarter_us > MAX_14_BIT
        {
            return Err(EmulatorError::HomeTarget(target_quarter_us));
        }
        if config.truth_sample_period.is_zero() {
            return Err(EmulatorError::TruthSamplePeriod);
        }
        let channel = Channel {
            limiter: ChannelLimiter::new(),
            servo: None,
        };
        let mut emulator = Self {
            parser: RequestParser::new(Self::parser_config(&config)),
            config,
            errors: ErrorFlags::NONE,
            channels: vec![channel; usize::from(config.channel_count)],
            now: Duration::ZERO,
            next_update: UPDATE_PERIOD,
            counters: Counters::default(),
        };
        // On start-up there are no limits yet, so home targets apply at once.
        emulator.go_home();
        Ok(emulator)
    }

    fn parser_config(config: &MaestroConfig) -> ParserConfig {
        ParserConfig {
            device_number: config.device_number,
            crc_enabled: config.crc_enabled,
            ..ParserConfig::default()
        }
    }

    /// Puts a servo on `channel`; from now on it follows the channel's output and its true
    /// angle is recorded.
    pub fn attach_servo(&mut self, channel: u8, model: ServoModel) -> Result<(), EmulatorError> {
        let now = self.now;
        let period = self.config.truth_sample_period;
        let history = ShaftHistory::new(self.config.truth_capacity);
        let channel = self.channel_mut(channel)?;
        let mut servo = AttachedServo {
            model,
            history,
            time: now,
            next_sample: next_grid_time(now, period),
        };
        servo.record();
        channel.servo = Some(servo);
        channel.drive_servo();
        Ok(())
    }

    /// Takes bytes received at `now` and returns the reply bytes they call for, in order.
    /// Output updates due up to `now` are applied first.
    pub fn feed(&mut self, bytes: &[u8], now: Duration) -> Vec<u8> {
        self.advance(now);
        self.counters.bytes_received += bytes.len() as u64;
        let mut reply = Vec::new();
        for parsed in self.parser.feed(bytes) {
            match parsed {
                Ok((request, protocol)) => self.execute(request, protocol, &mut reply),
                Err(error) => self.fail(error.error_flags()),
            }
        }
        self.counters.bytes_sent += reply.len() as u64;
        reply
    }

    /// Runs time forward to `now`: applies every 10 ms output update due and steps the servos.
    /// An earlier time than already seen changes nothing.
    pub fn advance(&mut self, now: Duration) {
        if now <= self.now {
            return;
        }
        while self.next_update <= now {
            let update_time = self.next_update;
            self.step_servos_to(update_time);
            for channel in &mut self.channels {
                channel.limiter.update();
                channel.drive_servo();
            }
            self.counters.updates += 1;
            self.next_update += UPDATE_PERIOD;
        }
        self.step_servos_to(now);
        self.now = now;
    }

    /// Forgets a partly received packet, as when the host reopens the port after an unplug.
    pub fn reset_line(&mut self) {
        self.parser = RequestParser::new(Self::parser_config(&self.config));
    }

    /// The configuration.
    pub fn config(&self) -> &MaestroConfig {
        &self.config
    }

    /// The latest time the emulator has run to.
    pub fn now(&self) -> Duration {
        self.now
    }

    /// What has been received and sent so far.
    pub fn counters(&self) -> Counters {
        self.counters
    }

    /// The error register, without clearing it.
    pub fn errors(&self) -> ErrorFlags {
        self.errors
    }

    /// A channel's output in ¼ µs (what Get Position would report); `None` if it does not
    /// exist.
    pub fn position_quarter_us(&self, channel: u8) -> Option<u16> {
        self.channel(channel)
            .map(|channel| channel.limiter.position_quarter_us())
    }

    /// The true shaft angle of the servo on `channel` now; `None` without a servo.
    pub fn shaft_angle_rad(&self, channel: u8) -> Option<f64> {
        self.servo(channel)
            .map(|servo| servo.model.shaft_angle_rad())
    }

    /// The true shaft angle of the servo on `channel` at `time` since the epoch, from its
    /// history; `None` without a servo or outside the span the history holds (older than its
    /// capacity, or later than [`now`](Self::now)).
    pub fn shaft_angle_rad_at(&self, channel: u8, time: Duration) -> Option<f64> {
        let servo = self.servo(channel)?;
        let current = ShaftSample {
            time: servo.time,
            angle_rad: servo.model.shaft_angle_rad(),
        };
        servo.history.angle_rad_at(time, current)
    }

    /// The recorded true angles of the servo on `channel`; `None` without a servo.
    pub fn shaft_history(&self, channel: u8) -> Option<&ShaftHistory> {
        self.servo(channel).map(|servo| &servo.history)
    }

    fn channel(&self, channel: u8) -> Option<&Channel> {
        self.channels.get(usize::from(channel))
    }

    fn channel_mut(&mut self, channel: u8) -> Result<&mut Channel, EmulatorError> {
        let channel_count = self.config.channel_count;
        self.channels
            .get_mut(usize::from(channel))
            .ok_or(EmulatorError::NoSuchChannel {
                channel,
                channel_count,
            })
    }

    fn servo(&self, channel: u8) -> Option<&AttachedServo> {
        self.channel(channel)?.servo.as_ref()
    }

    fn step_servos_to(&mut self, time: Duration) {
        let period = self.config.truth_sample_period;
        for servo in self.channels.iter_mut().filter_map(|c| c.servo.as_mut()) {
            servo.step_to(time, period);
        }
    }

    /// Carries out one well-formed request, appending its reply (if any) to `reply`.
    fn execute(&mut self, request: Request, protocol: Protocol, reply: &mut Vec<u8>) {
        let Some((first, count)) = channels_named(&request) else {
            return self.answer(request, reply);
        };
        let last = usize::from(first) + count;
        if last > self.channels.len() {
            // Mini SSC addresses past this device are the next controller's.
            if protocol != Protocol::MiniSsc {
                self.fail(ErrorFlags::SERIAL_PROTOCOL);
            }
            return;
        }
        self.answer(request, reply);
    }

    /// Carries out a request whose channels exist.
    fn answer(&mut self, request: Request, reply: &mut Vec<u8>) {
        self.counters.requests += 1;
        let answer = match request {
            Request::SetTarget {
                channel,
                target_quarter_us,
            } => {
                self.set_targets(channel, &[target_quarter_us]);
                None
            }
            Request::SetMultipleTargets {
                first_channel,
                targets_quarter_us,
            } => {
                self.set_targets(first_channel, &targets_quarter_us);
                None
            }
            Request::SetSpeed { channel, speed } => {
                self.with_channel(channel, |limiter| limiter.set_speed(speed));
                None
            }
            Request::SetAcceleration { channel, accel } => {
                self.with_channel(channel, |limiter| limiter.set_acceleration(accel));
                None
            }
            Request::GetPosition { channel } => {
                self.position_quarter_us(channel)
                    .map(|position_quarter_us| Reply::Position {
                        position_quarter_us,
                    })
            }
            Request::GetMovingState => Some(Reply::MovingState {
                moving: self.channels.iter().any(|c| c.limiter.is_moving()),
            }),
            Request::GetErrors => Some(Reply::Errors(std::mem::take(&mut self.errors))),
            Request::GoHome => {
                self.go_home();
                None
            }
        };
        if let Some(answer) = answer {
            answer.encode(reply);
            self.counters.replies += 1;
        }
    }

    fn with_channel(&mut self, channel: u8, change: impl FnOnce(&mut ChannelLimiter)) {
        if let Some(channel) = self.channels.get_mut(usize::from(channel)) {
            change(&mut channel.limiter);
        }
    }

    fn set_targets(&mut self, first_channel: u8, targets_quarter_us: &[u16]) {
        let channels = self.channels.iter_mut().skip(usize::from(first_channel));
        for (channel, &target) in channels.zip(targets_quarter_us) {
            channel.limiter.set_target(target);
            channel.drive_servo();
        }
    }

    /// Records an error as the Maestro does: set its bits and send every channel home.
    fn fail(&mut self, flags: ErrorFlags) {
        self.errors |= flags;
        self.counters.protocol_errors += 1;
        self.go_home();
    }

    fn go_home(&mut self) {
        let target = match self.config.home {
            Home::Ignore => return,
            Home::Off => 0,
            Home::GoTo { target_quarter_us } => target_quarter_us,
        };
        for channel in &mut self.channels {
            channel.limiter.set_target(target);
            channel.drive_servo();
        }
    }
}

/// The block of channels a request names: first channel and count.
fn channels_named(request: &Request) -> Option<(u8, usize)> {
    match request {
        Request::SetTarget { channel, .. }
        | Request::SetSpeed { channel, .. }
        | Request::SetAcceleration { channel, .. }
        | Request::GetPosition { channel } => Some((*channel, 1)),
        Request::SetMultipleTargets {
            first_channel,
            targets_quarter_us,
        } => Some((*first_channel, targets_quarter_us.len())),
        Request::GetMovingState | Request::GetErrors | Request::GoHome => None,
    }
}

/// The first multiple of `period` at or after `time`.
fn next_grid_time(time: Duration, period: Duration) -> Duration {
    let period_ns = period.as_nanos();
    let grid_ns = time.as_nanos().div_ceil(period_ns) * period_ns;
    Duration::from_nanos(u64::try_from(grid_ns).unwrap_or(u64::MAX))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::servo::ServoParams;
    use proptest::prelude::*;
    use scanrig_devices::servo::maestro::{Encoder, Framing, move_updates};

    const COMPACT: Encoder = Encoder {
        framing: Framing::Compact,
        crc_enabled: false,
    };

    fn ms(millis: u64) -> Duration {
        Duration::from_millis(millis)
    }

    fn bytes(encoder: Encoder, requests: &[Request]) -> Vec<u8> {
        let mut out = Vec::new();
        for request in requests {
            encoder.encode(request, &mut out).expect("valid request");
        }
        out
    }

    fn maestro() -> MaestroEmulator {
        MaestroEmulator::new(MaestroConfig::default()).expect("valid config")
    }

    fn set_target(channel: u8, target_quarter_us: u16) -> Request {
        Request::SetTarget {
            channel,
            target_quarter_us,
        }
    }

    fn get_position(maestro: &mut MaestroEmulator, channel: u8, now: Duration) -> Vec<u8> {
        maestro.feed(&bytes(COMPACT, &[Request::GetPosition { channel }]), now)
    }

    fn moving(maestro: &mut MaestroEmulator, now: Duration) -> Vec<u8> {
        maestro.feed(&bytes(COMPACT, &[Request::GetMovingState]), now)
    }

    fn errors(maestro: &mut MaestroEmulator, encoder: Encoder, now: Duration) -> Vec<u8> {
        maestro.feed(&bytes(encoder, &[Request::GetErrors]), now)
    }

    #[test]
    fn starts_at_home_and_unlimited_targets_apply_at_once() {
        let mut maestro = maestro();
        assert_eq!(get_position(&mut maestro, 0, ms(0)), [0x70, 0x17]); // 6000
        assert!(
            maestro
                .feed(&bytes(COMPACT, &[set_target(0, 7000)]), ms(3))
                .is_empty()
        );
        assert_eq!(get_position(&mut maestro, 0, ms(3)), 7000u16.to_le_bytes());
    }

    /// Speed 10 means 10 ¼ µs per 10 ms update, and the output changes only on updates.
    #[test]
    fn speed_limited_position_advances_per_update() {
        let mut maestro = maestro();
        let request = [
            Request::SetSpeed {
                channel: 2,
                speed: 10,
            },
            set_target(2, 8000),
        ];
        maestro.feed(&bytes(COMPACT, &request), ms(0));
        for k in 0..50u16 {
            let between_updates = ms(u64::from(k) * 10 + 5);
            let expected = 6000 + 10 * k;
            assert_eq!(
                get_position(&mut maestro, 2, between_updates),
                expected.to_le_bytes()
            );
        }
        assert_eq!(get_position(&mut maestro, 2, ms(500)), [0x64, 0x19]); // 6500
    }

    /// The guide's example: speed 10 takes 1000 µs → 2000 µs in 4 s, on the virtual clock.
    #[test]
    fn a_speed_limited_move_takes_what_the_units_say() {
        let mut maestro = maestro();
        let request = [
            set_target(0, 4000),
            Request::SetSpeed {
                channel: 0,
                speed: 10,
            },
            set_target(0, 8000),
        ];
        maestro.feed(&bytes(COMPACT, &request), ms(0));
        let duration = UPDATE_PERIOD * move_updates(4000, 8000, 10, 0);
        assert_eq!(duration, Duration::from_secs(4));
        let just_before = duration - Duration::from_nanos(1);
        assert_eq!(moving(&mut maestro, just_before), [0x01]);
        assert_eq!(
            get_position(&mut maestro, 0, just_before),
            7990u16.to_le_bytes()
        );
        assert_eq!(moving(&mut maestro, duration), [0x00]);
        assert_eq!(
            get_position(&mut maestro, 0, duration),
            8000u16.to_le_bytes()
        );
        assert_eq!(maestro.counters().updates, 400);
    }

    #[test]
    fn get_errors_reports_and_clears_a_protocol_error_and_sends_home() {
        let mut maestro = maestro();
        maestro.feed(&bytes(COMPACT, &[set_target(1, 7000)]), ms(0));
        // An unfinished Set Target interrupted by Get Errors: protocol error, bit 4.
        assert_eq!(maestro.feed(&[0x84, 0x01, 0xA1], ms(1)), [0x10, 0x00]);
        assert_eq!(errors(&mut maestro, COMPACT, ms(2)), [0x00, 0x00]);
        assert_eq!(maestro.position_quarter_us(1), Some(6000));
        assert_eq!(maestro.counters().protocol_errors, 1);
    }

    #[test]
    fn get_errors_reports_and_clears_a_crc_error() {
        let config = MaestroConfig {
            crc_enabled: true,
            ..MaestroConfig::default()
        };
        let mut maestro = MaestroEmulator::new(config).expect("valid config");
        let with_crc = Encoder {
            crc_enabled: true,
            ..COMPACT
        };
        let mut bad = bytes(with_crc, &[set_target(0, 7000)]);
        if let Some(crc) = bad.last_mut() {
            *crc ^= 0x01;
        }
        assert!(maestro.feed(&bad, ms(0)).is_empty());
        assert_eq!(maestro.position_quarter_us(0), Some(6000));
        assert_eq!(errors(&mut maestro, with_crc, ms(1)), [0x08, 0x00]);
        assert_eq!(errors(&mut maestro, with_crc, ms(2)), [0x00, 0x00]);
        // Without its CRC byte a request waits for it, and the next command interrupts it.
        assert!(errors(&mut maestro, COMPACT, ms(3)).is_empty());
        assert_eq!(errors(&mut maestro, with_crc, ms(4)), [0x10, 0x00]);
    }

    #[test]
    fn go_home_follows_the_home_setting() {
        let cases = [
            (Home::NEUTRAL, [6000, 6000]),
            (Home::Off, [0, 0]),
            (Home::Ignore, [7000, 5000]),
        ];
        for (home, expected) in cases {
            let config = MaestroConfig {
                home,
                ..MaestroConfig::default()
            };
            let mut maestro = MaestroEmulator::new(config).expect("valid config");
            let request = [set_target(0, 7000), set_target(1, 5000), Request::GoHome];
            assert!(maestro.feed(&bytes(COMPACT, &request), ms(0)).is_empty());
            let positions = [0, 1].map(|channel| maestro.position_quarter_us(channel));
            assert_eq!(positions, expected.map(Some), "{home:?}");
        }
    }

    #[test]
    fn go_home_obeys_the_speed_limit() {
        let mut maestro = maestro();
        let request = [
            set_target(0, 7000),
            Request::SetSpeed {
                channel: 0,
                speed: 20,
            },
            Request::GoHome,
        ];
        maestro.feed(&bytes(COMPACT, &request), ms(0));
        assert_eq!(get_position(&mut maestro, 0, ms(25)), 6960u16.to_le_bytes());
        assert_eq!(moving(&mut maestro, ms(25)), [0x01]);
    }

    #[test]
    fn pololu_framing_answers_only_its_own_device_number() {
        let mut maestro = maestro();
        let own = Encoder {
            framing: Framing::Pololu {
                device_number: DeviceNumber::DEFAULT,
            },
            crc_enabled: false,
        };
        let other = Encoder {
            framing: Framing::Pololu {
                device_number: DeviceNumber::new(13).expect("in range"),
            },
            crc_enabled: false,
        };
        let query = [Request::GetPosition { channel: 0 }];
        assert!(maestro.feed(&bytes(other, &query), ms(0)).is_empty());
        assert_eq!(maestro.feed(&bytes(own, &query), ms(0)), [0x70, 0x17]);
        assert_eq!(
            maestro.counters(),
            Counters {
                bytes_received: 8,
                bytes_sent: 2,
                requests: 1,
                replies: 1,
                protocol_errors: 0,
                updates: 0,
            }
        );
    }

    #[test]
    fn missing_channels_are_protocol_errors_except_for_mini_ssc() {
        let mut maestro = maestro();
        assert!(get_position(&mut maestro, 6, ms(0)).is_empty());
        assert_eq!(maestro.errors(), ErrorFlags::SERIAL_PROTOCOL);
        let past_the_end = Request::SetMultipleTargets {
            first_channel: 4,
            targets_quarter_us: vec![7000; 3],
        };
        maestro.feed(&bytes(COMPACT, &[Request::GetErrors, past_the_end]), ms(0));
        assert_eq!(maestro.errors(), ErrorFlags::SERIAL_PROTOCOL);
        assert_eq!(maestro.position_quarter_us(4), Some(6000));
        maestro.feed(&bytes(COMPACT, &[Request::GetErrors]), ms(0));
        // Mini SSC address 7 is the next controller's servo.
        maestro.feed(&[0xFF, 0x07, 0xFE, 0xFF, 0x00, 0xFE], ms(0));
        assert_eq!(maestro.errors(), ErrorFlags::NONE);
        assert_eq!(maestro.position_quarter_us(0), Some(6000 + 1905));
    }

    #[test]
    fn bad_configurations_are_refused() {
        let refused = |config| MaestroEmulator::new(config).map(|_| ()).err();
        let default = MaestroConfig::default();
        assert_eq!(
            refused(MaestroConfig {
                channel_count: 0,
                ..default
            }),
            Some(EmulatorError::ChannelCount(0))
        );
        assert_eq!(
            refused(MaestroConfig {
                channel_count: 25,
                ..default
            }),
            Some(EmulatorError::ChannelCount(25))
        );
        assert_eq!(
            refused(MaestroConfig {
                home: Home::GoTo {
                    target_quarter_us: 0x4000
                },
                ..default
            }),
            Some(EmulatorError::HomeTarget(0x4000))
        );
        assert_eq!(
            refused(MaestroConfig {
                truth_sample_period: Duration::ZERO,
                ..default
            }),
            Some(EmulatorError::TruthSamplePeriod)
        );
        let servo = ServoModel::new(ServoParams::hs422()).expect("valid");
        assert_eq!(
            maestro().attach_servo(6, servo),
            Err(EmulatorError::NoSuchChannel {
                channel: 6,
                channel_count: 6
            })
        );
    }

    /// An ideal servo's true angle is the model of the reported position at every instant.
    #[test]
    fn ideal_servo_truth_is_the_model_of_the_output() {
        let params = ServoParams::ideal(0.0015, 0.02);
        let mut maestro = maestro();
        let servo = ServoModel::new(params).expect("valid");
        maestro.attach_servo(0, servo).expect("channel exists");
        let request = [
            Request::SetSpeed {
                channel: 0,
                speed: 37,
            },
            set_target(0, 7000),
        ];
        maestro.feed(&bytes(COMPACT, &request), ms(4));
        let mut outputs = Vec::new();
        for step in 0..400u64 {
            let now = Duration::from_micros(4000 + 250 * step);
            maestro.advance(now);
            outputs.push((now, maestro.position_quarter_us(0).expect("channel 0")));
        }
        for (time, position_quarter_us) in outputs {
            let expected = params.angle_rad(quarter_us_to_us(position_quarter_us));
            assert_eq!(
                maestro.shaft_angle_rad_at(0, time),
                Some(expected),
                "{time:?}"
            );
        }
        assert_eq!(maestro.shaft_angle_rad_at(0, ms(200)), None, "the future");
    }

    /// A real servo trails a sweep and settles within its deadband of the target once the
    /// output stops.
    #[test]
    fn hs422_truth_lags_the_output_then_settles() {
        let params = ServoParams::hs422();
        let mut maestro = maestro();
        let servo = ServoModel::new(params).expect("valid");
        maestro.attach_servo(0, servo).expect("channel exists");
        let request = [
            Request::SetSpeed {
                channel: 0,
                speed: 40,
            },
            set_target(0, 7000),
        ];
        maestro.feed(&bytes(COMPACT, &request), ms(0));
        maestro.advance(ms(105));
        let commanded = params.angle_rad(quarter_us_to_us(6400));
        let shaft = maestro.shaft_angle_rad(0).expect("servo");
        assert!(
            shaft < commanded - 0.01,
            "shaft {shaft} commanded {commanded}"
        );
        maestro.advance(ms(1000));
        // At the near edge of its deadband around the target, where it stops driving.
        let target = params.angle_rad(1750.0 - params.deadband_us);
        let shaft = maestro.shaft_angle_rad(0).expect("servo");
        assert!(
            (shaft - target).abs() < 1e-9,
            "settled at {shaft}, target {target}"
        );
        let at_500_ms = maestro
            .shaft_angle_rad_at(0, ms(500))
            .expect("in the history");
        assert!((at_500_ms - shaft).abs() < 1e-6);
        let history = maestro.shaft_history(0).expect("servo");
        assert!(history.samples().len() >= 1000);
    }

    proptest! {
        /// Any bytes, in any chunks, at any times: no panic, and afterwards the device answers
        /// again: two zero bytes end any unfinished packet, Get Errors clears the register,
        /// and a second Get Errors reports nothing.
        #[test]
        fn garbage_never_panics_and_the_device_recovers(
            chunks in proptest::collection::vec(proptest::collection::vec(any::<u8>(), 0..40), 0..20),
            steps_us in proptest::collection::vec(0u64..30_000, 20),
            crc_enabled in any::<bool>(),
        ) {
            let config = MaestroConfig { crc_enabled, ..MaestroConfig::default() };
            let mut maestro = MaestroEmulator::new(config).expect("valid config");
            let servo = ServoModel::new(ServoParams::hs422()).expect("valid");
            maestro.attach_servo(0, servo).expect("channel exists");
            let mut now = Duration::ZERO;
            for (chunk, step_us) in chunks.iter().zip(&steps_us) {
                now += Duration::from_micros(*step_us);
                let _ = maestro.feed(chunk, now);
            }
            let encoder = Encoder { crc_enabled, ..COMPACT };
            let mut recover = vec![0x00, 0x00];
            recover.extend(bytes(encoder, &[Request::GetErrors]));
            let reply = maestro.feed(&recover, now);
            prop_assert!(reply.len() >= 2);
            prop_assert_eq!(errors(&mut maestro, encoder, now), [0x00, 0x00]);
            prop_assert!(maestro.shaft_angle_rad(0).is_some_and(f64::is_finite));
        }
    }
}
