//! The sensor itself: the SCIP state machine, its settings, its clock and motor, producing the
//! replies and scans it would send, each with the host time it is ready.
//!
//! ```text
//!             SCIP2.0                 TM0                      MD/MS/ME
//!   SCIP 1.1 ────────► idle (laser off) ───► time-adjust   idle ─────────► streaming
//!   (URG-04LX,           │  ▲   BM/QT          (laser off;   ▲  QT, RS, TM0,   │ scans at each
//!    optional)           ▼  │                  only TM)      │  count done     │ due scan
//!                     laser on  ◄── TM2 ──────────────────────┘ ◄─────────────┘
//! ```
//!
//! * Requests are checked in the sensor's order: an unknown command or one the model lacks →
//!   `0E`; a malformed one → its [`RequestError::status`](scanrig_urg::scip::RequestError); in
//!   time-adjust mode anything but TM → `0E` (the "stuck in TM" answer to QT); a step range
//!   beyond the model's last step → `04`/`05`; then the command's own statuses.
//! * MD/MS/ME turn the laser on if it is off (and off again after a finite count completes),
//!   answer `00`, then send the first scan whose step 0 follows the request and every
//!   (interval + 1)-th after it; the echo carries the scans still to come. A new MD replaces a
//!   running one.
//! * GD/GS/GE answer with the latest scan completed since the laser came on, or the first one
//!   to complete if none has yet.
//! * The scan timestamp is the device counter at step 0; RS and a reboot restart the counter.
//! * RB: the first answers `01`, a second within 1 s `00`, after which the sensor reboots
//!   (ignores the host for [`REBOOT_NS`], then is as at power-on).
//!
//! Modelling choices where the specification is silent: CR levels 1–10 slow the motor by
//! that many percent; MS ranges that do not fit 12 bits are sent as 0; GD/GS/GE waiting for a
//! scan are answered even after a QT; SCIP 1.1 commands themselves are not emulated (in SCIP
//! 1.1 mode everything but `SCIP2.0` is answered with the 1.1 error status `E`).

use std::collections::VecDeque;

use super::device_clock::{ClockConfig, DeviceClock};
use super::motor::Motor;
use super::profile::{Interface, Profile};
use super::range::{RangeSource, ScanValues, cluster};
use scanrig_urg::scip::{
    Body, Command, CommandCode, Continuous, Digits, EncodeError, InfoLine, Parameters, Request,
    Scan, Sensitivity, Status, StepRange, TimeMode, encode_reply,
};

/// How long a reboot keeps the sensor deaf.
pub const REBOOT_NS: i64 = 1_000_000_000;
/// A second RB within this long reboots.
const REBOOT_CONFIRM_NS: i64 = 1_000_000_000;

/// Statuses the state machine answers beyond the codec's request refusals.
mod status {
    use scanrig_urg::scip::Status;

    pub(super) const OK: Status = Status::OK;
    pub(super) const SCAN_DATA: Status = Status::SCAN_DATA;
    pub(super) const UNDEFINED: Status = Status::Code(*b"0E");
    pub(super) const CANNOT_REPLY: Status = Status::Code(*b"0A");
    /// BM laser already on; TM0 already in time-adjust; HS already in that mode; CR out of
    /// range; SS invalid bit rate.
    pub(super) const CODE_02: Status = Status::Code(*b"02");
    /// TM2 outside time-adjust; CR/SS already at that setting; HS not supported.
    pub(super) const CODE_03: Status = Status::Code(*b"03");
    /// TM1 outside time-adjust; CR/SS not supported.
    pub(super) const CODE_04: Status = Status::Code(*b"04");
    /// GD/GS/GE with the laser off.
    pub(super) const LASER_OFF: Status = Status::Code(*b"10");
    /// RB: armed, send it again within 1 s.
    pub(super) const REBOOT_ARMED: Status = Status::Code(*b"01");
    /// SCIP 1.1: switched to SCIP 2.0.
    pub(super) const SCIP11_OK: Status = Status::Scip11(b'0');
    /// SCIP 1.1: error.
    pub(super) const SCIP11_ERROR: Status = Status::Scip11(b'E');
}

/// A scan's facts, for the emulator's log.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct ScanInfo {
    pub(crate) timestamp_ms: u32,
    pub(crate) step0_host_ns: i64,
    pub(crate) remaining: Option<u32>,
}

/// What a frame is, for the counters.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum FrameKind {
    Reply,
    Refusal,
    Scan(ScanInfo),
}

/// One complete reply and when it is ready to go out.
#[derive(Clone, Debug, PartialEq, Eq)]
pub(crate) struct Frame {
    pub(crate) ready_ns: i64,
    pub(crate) bytes: Vec<u8>,
    pub(crate) kind: FrameKind,
}

/// The sensor's settings that fix it at power-on.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Setup {
    pub(crate) clock: ClockConfig,
    /// One motor turn at the initial speed, device ms.
    pub(crate) scan_period_ms: f64,
    /// Whether the host is on RS-232 (pacing follows the bit rate) rather than USB or TCP.
    pub(crate) serial_link: bool,
    /// The bit rate the serial interface boots at (and RS restores).
    pub(crate) default_bit_rate: Option<u32>,
    pub(crate) boot_in_scip11: bool,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Protocol {
    Scip11,
    Scip2,
}

/// A running MD/MS/ME.
#[derive(Clone, Debug)]
struct Stream {
    request: Request,
    next_k: u64,
    /// Scans still to send; `None` until QT.
    left: Option<u32>,
    /// Scans between two sent ones, plus one.
    stride: u64,
    /// The stream turned the laser on, so it turns it off when its count is done.
    switched_laser_on: bool,
}

/// Something [`Device::due`] does at its time.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Event {
    Rebooted,
    Pending,
    Stream,
}

/// A GD/GS/GE waiting for its scan.
#[derive(Clone, Debug)]
struct Pending {
    request: Request,
    k: u64,
}

/// The settings the host can change, and RS restores.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Settings {
    /// CR level: 0 initial speed, 1–10 slower.
    motor_level: u32,
    bit_rate: Option<u32>,
    high_sensitivity: bool,
}

/// The emulated sensor.
pub(crate) struct Device {
    profile: &'static Profile,
    params: Parameters,
    setup: Setup,
    source: Box<dyn RangeSource>,
    clock: DeviceClock,
    motor: Motor,
    protocol: Protocol,
    time_adjust: bool,
    /// Since when the laser is on.
    laser_on_since_ns: Option<i64>,
    stream: Option<Stream>,
    pending: VecDeque<Pending>,
    settings: Settings,
    reboot_armed_at_ns: Option<i64>,
    booting_until_ns: Option<i64>,
}

impl Device {
    /// The sensor powered on at `now_ns`.
    pub(crate) fn new(
        profile: &'static Profile,
        setup: Setup,
        source: Box<dyn RangeSource>,
        now_ns: i64,
    ) -> Self {
        let clock = DeviceClock::new(setup.clock, now_ns);
        let settings = Settings::initial(&setup);
        let motor = motor(profile, &setup, &clock, 0, now_ns);
        Self {
            profile,
            params: profile.parameters(),
            setup,
            source,
            clock,
            motor,
            protocol: boot_protocol(&setup),
            time_adjust: false,
            laser_on_since_ns: None,
            stream: None,
            pending: VecDeque::new(),
            settings,
            reboot_armed_at_ns: None,
            booting_until_ns: None,
        }
    }

    pub(crate) fn profile(&self) -> &'static Profile {
        self.profile
    }

    /// The bit rate replies are paced at: the serial rate on an RS-232 link, else none.
    pub(crate) fn paced_bit_rate(&self) -> Option<u32> {
        self.settings.bit_rate.filter(|_| self.setup.serial_link)
    }

    /// The device counter now.
    pub(crate) fn counter_ms(&self, now_ns: i64) -> u32 {
        self.clock.counter_ms(now_ns)
    }

    /// Stops any stream, as when the host's connection goes away (Ethernet models).
    pub(crate) fn stop_stream(&mut self) {
        self.stream = None;
    }

    /// Answers one request line (without its terminator) received at `now_ns`.
    pub(crate) fn handle_line(&mut self, line: &[u8], now_ns: i64) -> Vec<Frame> {
        if self.booting_until_ns.is_some() {
            return Vec::new();
        }
        if self.protocol == Protocol::Scip11 {
            let status = if line == CommandCode::Scip2.mnemonic().as_bytes() {
                self.protocol = Protocol::Scip2;
                status::SCIP11_OK
            } else {
                status::SCIP11_ERROR
            };
            return vec![reply_now(line, status, &Body::Empty, now_ns)];
        }
        let command_part = line.split(|&b| b == b';').next().unwrap_or_default();
        if let Some((code, _)) = CommandCode::split(command_part)
            && !self.profile.supports(code)
        {
            return vec![reply_now(line, status::UNDEFINED, &Body::Empty, now_ns)];
        }
        let request = match Request::parse(line) {
            Ok(request) => request,
            Err(error) => return vec![reply_now(line, error.status(), &Body::Empty, now_ns)],
        };
        if self.time_adjust && request.command.code() != CommandCode::Tm {
            return vec![reply_now(line, status::UNDEFINED, &Body::Empty, now_ns)];
        }
        if let Err(error) = request.command.check_steps(self.profile.last_step) {
            return vec![reply_now(line, error.status(), &Body::Empty, now_ns)];
        }
        self.dispatch(line, request, now_ns)
    }

    fn dispatch(&mut self, line: &[u8], request: Request, now_ns: i64) -> Vec<Frame> {
        let simple = |status| vec![reply_now(line, status, &Body::Empty, now_ns)];
        match request.command {
            // Already speaking SCIP 2.0: the sensor does not know the command.
            Command::Scip2 => simple(status::UNDEFINED),
            Command::Vv => self.info(line, self.profile.version_lines(), now_ns),
            Command::Pp => self.info(line, self.profile.parameter_lines(), now_ns),
            Command::Ii => self.info(line, self.status_lines(now_ns), now_ns),
            Command::Bm => {
                if self.laser_on_since_ns.is_some() {
                    simple(status::CODE_02)
                } else {
                    self.laser_on_since_ns = Some(now_ns);
                    simple(status::OK)
                }
            }
            Command::Qt => {
                self.stream = None;
                self.laser_on_since_ns = None;
                simple(status::OK)
            }
            Command::Rs => {
                self.stream = None;
                self.laser_on_since_ns = None;
                self.clock.reset(now_ns);
                self.apply_settings(Settings::initial(&self.setup), now_ns);
                simple(status::OK)
            }
            Command::Tm(mode) => self.time(line, mode, now_ns),
            Command::Md(c) | Command::Ms(c) | Command::Me(c) => {
                self.start_stream(request, c, now_ns);
                simple(status::OK)
            }
            Command::Gd(_) | Command::Gs(_) | Command::Ge(_) => self.single(request, now_ns),
            Command::Cr(speed) => simple(self.motor_speed(speed.get(), now_ns)),
            Command::Ss(rate) => simple(self.bit_rate(rate.get())),
            Command::Hs(mode) => simple(self.sensitivity(mode)),
            Command::Rb => simple(self.reboot_request(now_ns)),
        }
    }

    fn info(&self, line: &[u8], lines: Vec<InfoLine>, now_ns: i64) -> Vec<Frame> {
        vec![reply_now(line, status::OK, &Body::Info(lines), now_ns)]
    }

    /// II's lines, modelled on the URG-04LX and UTM-30LX captures (TIME in hex, as there).
    fn status_lines(&self, now_ns: i64) -> Vec<InfoLine> {
        let rpm = self.rpm();
        let speed = match self.settings.motor_level {
            0 => format!("Initial({rpm}[rpm])<-Default setting by user"),
            level => format!("{level:02}%Down({rpm}[rpm])"),
        };
        let bit_rate = match (self.profile.interface, self.settings.bit_rate) {
            (Interface::UsbOnly { description }, _) => description.to_string(),
            (Interface::Serial { .. }, Some(rate)) if Some(rate) == self.setup.default_bit_rate => {
                format!("{rate}[bps]<-Default setting by user")
            }
            (Interface::Serial { .. }, rate) => format!("{}[bps]", rate.unwrap_or_default()),
        };
        let laser = if self.laser_on_since_ns.is_some() {
            "ON"
        } else {
            "OFF"
        };
        vec![
            InfoLine::new("MODL", self.profile.model_string),
            InfoLine::new("LASR", laser),
            InfoLine::new("SCSP", speed),
            InfoLine::new("MESM", self.profile.measurement_mode),
            InfoLine::new("SBPS", bit_rate),
            InfoLine::new("TIME", format!("{:06X}", self.clock.counter_ms(now_ns))),
            InfoLine::new("STAT", "Sensor works well."),
        ]
    }

    fn time(&mut self, line: &[u8], mode: TimeMode, now_ns: i64) -> Vec<Frame> {
        let (status, body) = match (mode, self.time_adjust) {
            (TimeMode::Enter, true) => (status::CODE_02, Body::Empty),
            (TimeMode::Enter, false) => {
                self.time_adjust = true;
                self.stream = None;
                self.laser_on_since_ns = None;
                (status::OK, Body::Empty)
            }
            (TimeMode::Read, true) => (status::OK, Body::Time(self.clock.counter_ms(now_ns))),
            (TimeMode::Read, false) => (status::CODE_04, Body::Empty),
            (TimeMode::Leave, true) => {
                self.time_adjust = false;
                (status::OK, Body::Empty)
            }
            (TimeMode::Leave, false) => (status::CODE_03, Body::Empty),
        };
        vec![reply_now(line, status, &body, now_ns)]
    }

    fn start_stream(&mut self, request: Request, params: Continuous, now_ns: i64) {
        let switched_laser_on = self.laser_on_since_ns.is_none();
        if switched_laser_on {
            self.laser_on_since_ns = Some(now_ns);
        }
        self.stream = Some(Stream {
            request,
            next_k: self.motor.first_at_or_after(now_ns.saturating_add(1)),
            left: (params.scans.get() > 0).then(|| params.scans.get()),
            stride: u64::from(params.interval.get()) + 1,
            switched_laser_on,
        });
    }

    fn single(&mut self, request: Request, now_ns: i64) -> Vec<Frame> {
        let Some(since_ns) = self.laser_on_since_ns else {
            return vec![reply_now(
                &request.echo(),
                status::LASER_OFF,
                &Body::Empty,
                now_ns,
            )];
        };
        match self.motor.latest_complete(since_ns, now_ns) {
            Some(k) => {
                let mut frame = self.scan_frame(&request, status::OK, k, None);
                frame.ready_ns = now_ns;
                vec![frame]
            }
            None => {
                let k = self.motor.first_at_or_after(since_ns);
                self.pending.push_back(Pending { request, k });
                Vec::new()
            }
        }
    }

    fn motor_speed(&mut self, speed: u32, now_ns: i64) -> Status {
        if !self.profile.motor_speed_control {
            return status::CODE_04;
        }
        let level = match speed {
            0 | 99 => 0,
            1..=10 => speed,
            _ => return status::CODE_02,
        };
        if level == self.settings.motor_level {
            return status::CODE_03;
        }
        self.apply_settings(
            Settings {
                motor_level: level,
                ..self.settings
            },
            now_ns,
        );
        status::OK
    }

    fn bit_rate(&mut self, rate: u32) -> Status {
        let Interface::Serial { bit_rates } = self.profile.interface else {
            return status::CODE_04;
        };
        if !bit_rates.contains(&rate) {
            return status::CODE_02;
        }
        if self.settings.bit_rate == Some(rate) {
            return status::CODE_03;
        }
        self.settings.bit_rate = Some(rate);
        status::OK
    }

    fn sensitivity(&mut self, mode: Sensitivity) -> Status {
        if !self.profile.high_sensitivity {
            return status::CODE_03;
        }
        let high = mode == Sensitivity::High;
        if high == self.settings.high_sensitivity {
            return status::CODE_02;
        }
        self.settings.high_sensitivity = high;
        status::OK
    }

    fn reboot_request(&mut self, now_ns: i64) -> Status {
        match self.reboot_armed_at_ns {
            Some(armed) if now_ns.saturating_sub(armed) <= REBOOT_CONFIRM_NS => {
                self.reboot_armed_at_ns = None;
                self.booting_until_ns = Some(now_ns.saturating_add(REBOOT_NS));
                self.stream = None;
                self.pending.clear();
                self.laser_on_since_ns = None;
                status::OK
            }
            _ => {
                self.reboot_armed_at_ns = Some(now_ns);
                status::REBOOT_ARMED
            }
        }
    }

    /// Applies new settings; a new motor speed restarts the scan schedule.
    fn apply_settings(&mut self, settings: Settings, now_ns: i64) {
        let motor_changed = settings.motor_level != self.settings.motor_level;
        self.settings = settings;
        if motor_changed {
            self.motor = motor(
                self.profile,
                &self.setup,
                &self.clock,
                settings.motor_level,
                now_ns,
            );
            if let Some(stream) = self.stream.as_mut() {
                stream.next_k = self.motor.first_at_or_after(now_ns);
            }
            for pending in &mut self.pending {
                pending.k = self.motor.first_at_or_after(now_ns);
            }
        }
    }

    fn rpm(&self) -> u32 {
        self.profile.scan_rpm * (100 - self.settings.motor_level) / 100
    }

    /// What happens next, and when: a reboot ends, a waiting GD's scan or the stream's next
    /// scan completes (in that order when simultaneous).
    fn next_event(&self) -> Option<(i64, Event)> {
        let reboot = self.booting_until_ns.map(|t| (t, Event::Rebooted));
        let pending = self
            .pending
            .front()
            .map(|p| (self.motor.ready_ns(p.k), Event::Pending));
        let stream = self
            .stream
            .as_ref()
            .map(|s| (self.motor.ready_ns(s.next_k), Event::Stream));
        [reboot, pending, stream]
            .into_iter()
            .flatten()
            .min_by_key(|(t, _)| *t)
    }

    /// When [`due`](Self::due) next has something.
    pub(crate) fn next_due_ns(&self) -> Option<i64> {
        self.next_event().map(|(t, _)| t)
    }

    /// The scans (and a reboot's end) due by `now_ns`, in time order.
    pub(crate) fn due(&mut self, now_ns: i64) -> Vec<Frame> {
        let mut frames = Vec::new();
        while let Some((at_ns, event)) = self.next_event().filter(|(t, _)| *t <= now_ns) {
            match event {
                Event::Rebooted => self.reboot_done(at_ns),
                Event::Pending => {
                    if let Some(p) = self.pending.pop_front() {
                        frames.push(self.scan_frame(&p.request, status::OK, p.k, None));
                    }
                }
                Event::Stream => frames.extend(self.next_stream_scan()),
            }
        }
        frames
    }

    /// The power-on state, `at_ns` being the moment the reboot ends.
    fn reboot_done(&mut self, at_ns: i64) {
        self.booting_until_ns = None;
        self.time_adjust = false;
        self.clock.reset(at_ns);
        self.settings = Settings::initial(&self.setup);
        self.motor = motor(self.profile, &self.setup, &self.clock, 0, at_ns);
        self.protocol = boot_protocol(&self.setup);
    }

    fn next_stream_scan(&mut self) -> Option<Frame> {
        let stream = self.stream.take()?;
        let remaining = stream.left.map(|left| left.saturating_sub(1));
        let echoed = Request {
            command: stream
                .request
                .command
                .with_scans(Digits::new(remaining.unwrap_or(0)).unwrap_or_default()),
            tag: stream.request.tag.clone(),
        };
        let frame = self.scan_frame(&echoed, status::SCAN_DATA, stream.next_k, remaining);
        if remaining == Some(0) {
            if stream.switched_laser_on {
                self.laser_on_since_ns = None;
            }
        } else {
            self.stream = Some(Stream {
                next_k: stream.next_k + stream.stride,
                left: remaining,
                ..stream
            });
        }
        Some(frame)
    }

    /// Scan `k` measured for `request`, sent with `status` once its sweep is done.
    fn scan_frame(
        &mut self,
        request: &Request,
        status: Status,
        k: u64,
        remaining: Option<u32>,
    ) -> Frame {
        let step0_host_ns = self.motor.step0_ns(k);
        let timestamp_ms = self.clock.counter_ms(step0_host_ns);
        let echo = request.echo();
        let body = match (
            request.command.step_range(),
            request.command.code().scan_format(),
        ) {
            (Some(range), Some(format)) => {
                let values = self.measure(range, step0_host_ns);
                let max = format.width.max();
                let ranges = values
                    .ranges_mm
                    .iter()
                    .map(|&r| if r > max { 0 } else { r })
                    .collect::<Vec<_>>();
                let intensities = format.intensity.then(|| match values.intensities {
                    Some(i) => i.into_iter().map(|v| v.min(max)).collect(),
                    None => vec![0; ranges.len()],
                });
                Body::Scan(Scan {
                    timestamp_ms,
                    ranges,
                    intensities,
                })
            }
            // Only scan commands reach here.
            _ => Body::Empty,
        };
        Frame {
            ready_ns: self.motor.ready_ns(k),
            bytes: reply_bytes(&echo, status, &body),
            kind: FrameKind::Scan(ScanInfo {
                timestamp_ms,
                step0_host_ns,
                remaining,
            }),
        }
    }

    /// The source's measurements of `range`, grouped by its cluster count.
    fn measure(&mut self, range: &StepRange, step0_host_ns: i64) -> ScanValues {
        let (first, last) = (range.start.get(), range.end.get());
        let mut values = self.source.scan(step0_host_ns, &self.params, first, last);
        let steps = (last - first + 1) as usize;
        if values.ranges_mm.len() != steps
            || values
                .intensities
                .as_ref()
                .is_some_and(|i| i.len() != steps)
        {
            tracing::warn!(
                expected = steps,
                got = values.ranges_mm.len(),
                "range source returned the wrong number of steps; padding with error code 0"
            );
            values.ranges_mm.resize(steps, 0);
            if let Some(i) = values.intensities.as_mut() {
                i.resize(steps, 0);
            }
        }
        cluster(&values, range.cluster.get(), self.params.dmin_mm)
    }
}

impl Settings {
    fn initial(setup: &Setup) -> Self {
        Self {
            motor_level: 0,
            bit_rate: setup.default_bit_rate,
            high_sensitivity: false,
        }
    }
}

fn boot_protocol(setup: &Setup) -> Protocol {
    if setup.boot_in_scip11 {
        Protocol::Scip11
    } else {
        Protocol::Scip2
    }
}

/// The scan schedule at CR level `level`, starting now.
fn motor(profile: &Profile, setup: &Setup, clock: &DeviceClock, level: u32, now_ns: i64) -> Motor {
    let period_ms = setup.scan_period_ms * 100.0 / f64::from(100 - level);
    let ready_fraction = f64::from(profile.amax) / f64::from(profile.ares);
    Motor::new(now_ns, period_ms, clock.rate(), ready_fraction)
}

/// A reply to go out at `now_ns`.
fn reply_now(echo: &[u8], status: Status, body: &Body, now_ns: i64) -> Frame {
    let refused = CommandCode::split(echo.split(|&b| b == b';').next().unwrap_or_default())
        .is_none_or(|(code, _)| status.outcome(code).is_err());
    Frame {
        ready_ns: now_ns,
        bytes: reply_bytes(echo, status, body),
        kind: if refused {
            FrameKind::Refusal
        } else {
            FrameKind::Reply
        },
    }
}

/// The reply's bytes, through the codec. An echo the codec does not know (`XX`, `%ST`, SCIP
/// 1.1 commands) gets the same layout by hand: echo, status line, blank line. A reply the codec
/// refuses to build is a bug here; the sensor then answers `0A` ("cannot create reply").
fn reply_bytes(echo: &[u8], status: Status, body: &Body) -> Vec<u8> {
    match encode_reply(echo, status, body) {
        Ok(bytes) => bytes,
        Err(EncodeError::UnknownCommand { .. }) => status_only(echo, status),
        Err(error) => {
            tracing::error!(%error, "the emulator built a reply the codec refuses; answering 0A");
            status_only(echo, status::CANNOT_REPLY)
        }
    }
}

/// Echo, status line, blank line.
fn status_only(echo: &[u8], status: Status) -> Vec<u8> {
    let mut out = Vec::with_capacity(echo.len() + 6);
    out.extend_from_slice(echo);
    out.push(b'\n');
    status.write(&mut out);
    out.push(b'\n');
    out
}
