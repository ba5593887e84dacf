//! [`UrgEmulator`]: the sensor ([`Device`]) behind its wire (faults, then pacing), with the
//! counters, as one sans-IO object the runners and tests drive with explicit host times.
//!
//! ```text
//!   host bytes ─feed─► RequestSplitter ─lines─► Device ─frames (ready at t)─► Faults ─► Wire ─► bytes due by now
//!                                               ▲ poll: scans that completed
//! ```

use super::counters::{Counters, ScanLog, ScanRecord};
use super::device_clock::ClockConfig;
use super::faults::{FaultConfig, Faulted, Faults};
use super::profile::{Interface, Model, Profile};
use super::range::{CircularRoom, RangeSource};
use super::state::{Device, Frame, FrameKind, Setup};
use super::wire::Wire;
use scanrig_urg::scip::RequestSplitter;

/// How the host is connected, which decides whether replies are paced.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Link {
    /// USB CDC-ACM, or TCP for Ethernet use: replies go out whole as soon as they are ready.
    #[default]
    Usb,
    /// RS-232C at this bit rate (`None`: the model's default, 19 200 bit/s on the URG
    /// family): each byte takes 10 bit times; SS changes the rate.
    Serial { bit_rate: Option<u32> },
}

/// Everything that fixes an emulator's behaviour.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EmulatorConfig {
    pub model: Model,
    pub clock: ClockConfig,
    /// One scan at the initial motor speed, ms of device time; `None`: 60 000 / SCAN (25 ms on
    /// the UBG-04LX-F01, which is sold as 28 ms: set 28.0 to emulate that unit).
    pub scan_period_ms: Option<f64>,
    pub link: Link,
    /// Boot in SCIP 1.1 (URG-04LX only): every request but `SCIP2.0` is answered `E`.
    pub boot_in_scip11: bool,
    pub faults: FaultConfig,
    /// How many of the newest scans [`UrgEmulator::scan_log`] keeps.
    pub scan_log_capacity: usize,
}

impl Default for EmulatorConfig {
    fn default() -> Self {
        Self {
            model: Model::default(),
            clock: ClockConfig::default(),
            scan_period_ms: None,
            link: Link::default(),
            boot_in_scip11: false,
            faults: FaultConfig::default(),
            scan_log_capacity: 100_000,
        }
    }
}

/// Why a configuration cannot be emulated.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ConfigError {
    #[error("clock offset {offset_ms} ms and drift {drift} must be finite, drift above -1")]
    Clock { offset_ms: f64, drift: f64 },
    #[error("scan period {0} ms must be positive and finite")]
    ScanPeriod(f64),
    #[error("the {0} is USB-only: it has no RS-232 link to pace")]
    NoSerial(Model),
    #[error("the {model} does not support {bit_rate} bit/s")]
    BitRate { model: Model, bit_rate: u32 },
    #[error("the {0} cannot boot in SCIP 1.1 (only the URG-04LX can)")]
    NoScip11(Model),
    #[error("fault setting {0} is out of range")]
    Fault(&'static str),
}

/// Whether the device is connected.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LinkState {
    Up,
    /// Unplugged: nothing goes out, requests are not heard. Back by itself at `until_ns`, or
    /// on [`UrgEmulator::replug`] when `None`.
    Down {
        until_ns: Option<i64>,
    },
}

/// A virtual URG: SCIP bytes in, SCIP bytes out, on an explicit host clock (ns).
pub struct UrgEmulator {
    device: Device,
    splitter: RequestSplitter,
    faults: Faults,
    wire: Wire,
    counters: Counters,
    scan_log: ScanLog,
    next_sequence: u64,
    link: LinkState,
}

impl UrgEmulator {
    /// A sensor powered on at `now_ns`, measuring with `source`.
    pub fn new(
        config: EmulatorConfig,
        source: Box<dyn RangeSource>,
        now_ns: i64,
    ) -> Result<Self, ConfigError> {
        let profile = config.model.profile();
        let setup = setup(&config, profile)?;
        let device = Device::new(profile, setup, source, now_ns);
        let wire = Wire::new(device.paced_bit_rate());
        Ok(Self {
            device,
            splitter: RequestSplitter::new(),
            faults: Faults::new(config.faults),
            wire,
            counters: Counters::default(),
            scan_log: ScanLog::new(config.scan_log_capacity),
            next_sequence: 0,
            link: LinkState::Up,
        })
    }

    /// A sensor in the built-in [`CircularRoom`].
    pub fn in_room(config: EmulatorConfig, now_ns: i64) -> Result<Self, ConfigError> {
        Self::new(config, Box::new(CircularRoom::default()), now_ns)
    }

    /// Takes bytes the host wrote at `now_ns`; returns every byte due by then: scans that
    /// completed and the replies to complete request lines (unless paced or delayed).
    pub fn feed(&mut self, bytes: &[u8], now_ns: i64) -> Vec<u8> {
        self.advance(now_ns);
        if self.link == LinkState::Up {
            self.splitter.push(bytes);
            while let Some(line) = self.splitter.next_line() {
                match line {
                    Ok(line) => {
                        self.counters.requests += 1;
                        for frame in self.device.handle_line(&line, now_ns) {
                            self.send(frame);
                        }
                        // SS takes effect after its own reply.
                        self.wire.set_bit_rate(self.device.paced_bit_rate());
                    }
                    Err(_) => self.counters.overlong_lines += 1,
                }
            }
        }
        self.release(now_ns)
    }

    /// The bytes due by `now_ns` without new input: completed scans, paced or delayed bytes.
    pub fn poll(&mut self, now_ns: i64) -> Vec<u8> {
        self.advance(now_ns);
        self.release(now_ns)
    }

    /// When [`poll`](Self::poll) next has something to do (a scan completes, a paced byte
    /// leaves, the link comes back); the runner sleeps until then or until input arrives.
    pub fn next_due_ns(&self) -> Option<i64> {
        let link = match self.link {
            LinkState::Down { until_ns } => until_ns,
            LinkState::Up => None,
        };
        [self.device.next_due_ns(), self.wire.next_release_ns(), link]
            .into_iter()
            .flatten()
            .min()
    }

    /// The link goes down at `now_ns` (unplugged), by itself back at `until_ns` if given. The
    /// device keeps running (its clock, a stream); what it sends meanwhile is lost.
    pub fn unplug(&mut self, now_ns: i64, until_ns: Option<i64>) {
        self.advance(now_ns);
        self.go_down(until_ns);
    }

    /// The link is back.
    pub fn replug(&mut self) {
        self.link = LinkState::Up;
    }

    /// The host closed its connection (TCP): an Ethernet sensor stops streaming and forgets
    /// the half-received request.
    pub fn host_disconnected(&mut self) {
        self.device.stop_stream();
        self.splitter = RequestSplitter::new();
        self.counters.lost_bytes += self.wire.clear() as u64;
    }

    pub fn link(&self) -> LinkState {
        self.link
    }

    pub fn profile(&self) -> &'static Profile {
        self.device.profile()
    }

    /// The device's millisecond counter at `now_ns` (what TM1 would answer).
    pub fn device_counter_ms(&self, now_ns: i64) -> u32 {
        self.device.counter_ms(now_ns)
    }

    pub fn counters(&self) -> Counters {
        self.counters
    }

    /// The newest scans sent, with their sequence numbers and timestamps.
    pub fn scan_log(&self) -> &ScanLog {
        &self.scan_log
    }

    /// Scans due by `now_ns` into the wire; the link comes back if its time has come.
    fn advance(&mut self, now_ns: i64) {
        for frame in self.device.due(now_ns) {
            self.send(frame);
        }
        if let LinkState::Down {
            until_ns: Some(until),
        } = self.link
            && until <= now_ns
        {
            self.link = LinkState::Up;
        }
    }

    fn go_down(&mut self, until_ns: Option<i64>) {
        self.counters.unplugs += 1;
        self.counters.lost_bytes += self.wire.clear() as u64;
        self.splitter = RequestSplitter::new();
        self.link = LinkState::Down { until_ns };
    }

    /// One frame through the faults into the wire, or lost if the link is down at its time.
    fn send(&mut self, frame: Frame) {
        if let LinkState::Down { until_ns } = self.link {
            match until_ns {
                Some(until) if until <= frame.ready_ns => self.link = LinkState::Up,
                _ => {
                    self.counters.lost_bytes += frame.bytes.len() as u64;
                    return;
                }
            }
        }
        let len = frame.bytes.len() as u64;
        match self.faults.apply(frame.bytes, &mut self.counters) {
            Faulted::Disconnect { down_ns } => {
                self.counters.lost_bytes += len;
                self.go_down(Some(frame.ready_ns.saturating_add(down_ns)));
            }
            Faulted::Send { bytes, delay_ns } => {
                self.counters.replies += 1;
                match frame.kind {
                    FrameKind::Reply => {}
                    FrameKind::Refusal => self.counters.refusals += 1,
                    FrameKind::Scan(info) => {
                        self.counters.scans += 1;
                        self.scan_log.push(ScanRecord {
                            sequence: self.next_sequence,
                            timestamp_ms: info.timestamp_ms,
                            step0_host_ns: info.step0_host_ns,
                            ready_ns: frame.ready_ns,
                            remaining: info.remaining,
                        });
                        self.next_sequence += 1;
                    }
                }
                self.wire
                    .push(frame.ready_ns.saturating_add(delay_ns), bytes);
            }
        }
    }

    fn release(&mut self, now_ns: i64) -> Vec<u8> {
        let mut out = Vec::new();
        self.wire.release(now_ns, &mut out);
        self.counters.bytes += out.len() as u64;
        out
    }
}

/// Checks `config` against the model and derives the device's power-on setup.
fn setup(config: &EmulatorConfig, profile: &'static Profile) -> Result<Setup, ConfigError> {
    if !config.clock.is_valid() {
        return Err(ConfigError::Clock {
            offset_ms: config.clock.offset_ms,
            drift: config.clock.drift,
        });
    }
    let scan_period_ms = config
        .scan_period_ms
        .unwrap_or(60_000.0 / f64::from(profile.scan_rpm));
    if !(scan_period_ms.is_finite() && scan_period_ms > 0.0) {
        return Err(ConfigError::ScanPeriod(scan_period_ms));
    }
    if config.boot_in_scip11 && !profile.scip11_capable {
        return Err(ConfigError::NoScip11(config.model));
    }
    if let Some(field) = config.faults.invalid_field() {
        return Err(ConfigError::Fault(field));
    }
    let (serial_link, default_bit_rate) = match (config.link, profile.interface) {
        (Link::Usb, _) => (false, profile.default_bit_rate()),
        (Link::Serial { .. }, Interface::UsbOnly { .. }) => {
            return Err(ConfigError::NoSerial(config.model));
        }
        (Link::Serial { bit_rate: None }, Interface::Serial { .. }) => {
            (true, profile.default_bit_rate())
        }
        (
            Link::Serial {
                bit_rate: Some(rate),
            },
            Interface::Serial { bit_rates },
        ) => {
            if !bit_rates.contains(&rate) {
                return Err(ConfigError::BitRate {
                    model: config.model,
                    bit_rate: rate,
                });
            }
            (true, Some(rate))
        }
    };
    Ok(Setup {
        clock: config.clock,
        scan_period_ms,
        serial_link,
        default_bit_rate,
        boot_in_scip11: config.boot_in_scip11,
    })
}
