//! The URG driver: start-up, clock bursts, streaming, and surviving a faulty line.
//!
//! Start-up does what field units need: stop a stream left running (`QT`), switch a unit that
//! booted in SCIP 1.1 (`SCIP2.0`), leave a time-adjust mode left on (`TM2`), then read
//! VV/PP/II into a [`SensorInfo`]. Every command carries a unique `;tag`, and its reply is
//! found by echo and tag, so stale stream data or a reply from an earlier command never
//! answers for it.
//!
//! Every reply read — answers, scans, anything — is queued as a [`TimedReply`] for the caller
//! to store ([`UrgDriver::drain`]): the raw stream is the record, the driver only interprets it.

use std::collections::VecDeque;
use std::io::ErrorKind;
use std::time::{Duration, Instant};

use super::UrgError;
use super::framing::{ReplyReader, TimedReply};
use super::port::{Endpoint, Port};
use super::scip::{
    self, Command, CommandCode, DecodeErrorKind, SensorInfo, Status, Success, Tag, TimeMode,
};
use scanrig_core::clock::{ClockSample, HostClock, TagCounter, wall_now_ns};

/// What the driver has seen, for the status line and the recording's metadata.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct DriverStats {
    pub bytes_read: u64,
    pub replies: u64,
    pub scans: u64,
    /// Replies refused by a bad checksum or layout.
    pub bad_replies: u64,
    /// Bytes that belonged to no reply.
    pub garbage_bytes: u64,
    /// Replies cut short by the start of another.
    pub torn_replies: u64,
    /// Commands whose reply did not come in time.
    pub timeouts: u64,
}

impl std::ops::AddAssign for DriverStats {
    fn add_assign(&mut self, more: DriverStats) {
        self.bytes_read += more.bytes_read;
        self.replies += more.replies;
        self.scans += more.scans;
        self.bad_replies += more.bad_replies;
        self.garbage_bytes += more.garbage_bytes;
        self.torn_replies += more.torn_replies;
        self.timeouts += more.timeouts;
    }
}

/// One TM1 exchange of a clock burst.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SyncSample {
    pub sample: ClockSample,
    pub tag: String,
}

/// A URG over any [`Port`]; see the module docs.
pub struct UrgDriver {
    port: Box<dyn Port>,
    endpoint: String,
    clock: HostClock,
    reader: ReplyReader,
    queue: VecDeque<TimedReply>,
    /// Index into `queue` of the first reply not yet searched for an answer.
    searched: usize,
    tags: TagCounter,
    stats: DriverStats,
    reply_timeout: Duration,
    buffer: Vec<u8>,
}

/// How long start-up waits for a stream left running to stop after `QT`.
const QUIET_TIMEOUT: Duration = Duration::from_millis(300);

impl UrgDriver {
    /// Opens `endpoint` and wraps it; nothing is sent yet (see [`UrgDriver::start_up`]).
    pub fn open(endpoint: &Endpoint, clock: HostClock) -> Result<Self, UrgError> {
        let port = endpoint.open(Duration::from_millis(20))?;
        Ok(Self::new(port, endpoint.to_string(), clock))
    }

    /// Wraps an open port (whose reads time out quickly); `endpoint` names it in errors.
    pub fn new(port: Box<dyn Port>, endpoint: String, clock: HostClock) -> Self {
        Self {
            port,
            endpoint,
            clock,
            reader: ReplyReader::new(),
            queue: VecDeque::new(),
            searched: 0,
            // Tags from the host clock, so a restarted driver never reuses a tag a stale reply
            // may still carry.
            tags: TagCounter::new(clock.now_ns().unsigned_abs() / 1_000_000),
            stats: DriverStats::default(),
            reply_timeout: Duration::from_millis(1000),
            buffer: vec![0; 16 * 1024],
        }
    }

    pub fn stats(&self) -> DriverStats {
        self.stats
    }

    pub fn endpoint(&self) -> &str {
        &self.endpoint
    }

    /// Takes every reply read so far, in order.
    pub fn drain(&mut self) -> impl Iterator<Item = TimedReply> + '_ {
        self.searched = 0;
        self.queue.drain(..)
    }

    /// Brings the sensor to a known state and reads its description.
    pub fn start_up(&mut self) -> Result<SensorInfo, UrgError> {
        self.quiet()?;
        let vv = self.command(Command::Vv)?;
        let pp = self.command(Command::Pp)?;
        let ii = self.command(Command::Ii)?;
        SensorInfo::from_replies(&vv.reply, &pp.reply, &ii.reply).map_err(|source| UrgError::Info {
            endpoint: self.endpoint.clone(),
            source,
        })
    }

    /// Stops any stream and leaves SCIP 1.1 or time-adjust mode.
    fn quiet(&mut self) -> Result<(), UrgError> {
        let qt = match self.exchange(Command::Qt, QUIET_TIMEOUT.max(self.reply_timeout)) {
            Ok(reply) => Some(reply),
            Err(UrgError::Timeout { .. }) => None,
            Err(e) => return Err(e),
        };
        match qt.as_ref().map(|r| (r.reply.status, r.reply.outcome())) {
            Some((_, Ok(_))) => Ok(()),
            // A unit that booted in SCIP 1.1 answers with a one-character status, or (with
            // the tag it does not understand) not at all.
            Some((Status::Scip11(_), _)) | None => {
                self.send_untagged(Command::Scip2)?;
                self.command(Command::Qt).map(|_| ())
            }
            // Refused: most often a time-adjust mode left on by a crashed client.
            Some((_, Err(_))) => {
                self.exchange(Command::Tm(TimeMode::Leave), self.reply_timeout)?;
                self.command(Command::Qt).map(|_| ())
            }
        }
    }

    /// One TM0, `samples` × TM1, TM2 burst; the laser must not be streaming.
    pub fn sync_burst(&mut self, samples: usize) -> Result<Vec<SyncSample>, UrgError> {
        self.command(Command::Tm(TimeMode::Enter))?;
        let mut out = Vec::with_capacity(samples);
        let result = (|| {
            for _ in 0..samples {
                let tag = self.next_tag();
                let host_send_ns = self.send(&Command::Tm(TimeMode::Read), &tag)?;
                let reply = self.await_reply(CommandCode::Tm, &tag, self.reply_timeout)?;
                self.check(&reply, "TM1")?;
                let device_ms = reply
                    .reply
                    .time_ms()
                    .ok_or_else(|| UrgError::MissingValue {
                        endpoint: self.endpoint.clone(),
                        command: "TM1".into(),
                        what: "time",
                    })?;
                let sample = ClockSample {
                    host_send_ns,
                    host_recv_ns: reply.frame.last_byte_ns,
                    device_ms,
                };
                out.push(SyncSample {
                    sample,
                    tag: tag.as_str().to_owned(),
                });
            }
            Ok(())
        })();
        // Always try to leave time-adjust mode, even after an error inside the burst.
        let leave = self.command(Command::Tm(TimeMode::Leave));
        result.and(leave.map(|_| out))
    }

    /// Starts a continuous stream (MD/MS/ME); its scans then arrive through [`Self::poll`].
    pub fn start_stream(&mut self, command: Command) -> Result<(), UrgError> {
        debug_assert!(matches!(
            command,
            Command::Md(_) | Command::Ms(_) | Command::Me(_)
        ));
        self.command(command).map(|_| ())
    }

    /// Stops streaming (QT).
    pub fn stop(&mut self) -> Result<(), UrgError> {
        self.command(Command::Qt).map(|_| ())
    }

    /// Reads what has arrived, waiting at most about one port timeout; returns how many
    /// replies were added to the queue.
    pub fn poll(&mut self) -> Result<usize, UrgError> {
        let before = self.queue.len();
        self.read_once()?;
        Ok(self.queue.len() - before)
    }

    /// Sends `command` and waits for its successful reply.
    pub fn command(&mut self, command: Command) -> Result<TimedReply, UrgError> {
        let reply = self.exchange(command, self.reply_timeout)?;
        self.check(&reply, command.code().mnemonic())?;
        Ok(reply)
    }

    /// Sends `command` with a fresh tag and waits for the reply carrying it.
    fn exchange(&mut self, command: Command, timeout: Duration) -> Result<TimedReply, UrgError> {
        let tag = self.next_tag();
        self.send(&command, &tag)?;
        self.await_reply(command.code(), &tag, timeout)
    }

    fn check(&self, reply: &TimedReply, command: &str) -> Result<(), UrgError> {
        match reply.reply.outcome() {
            Ok(_) => Ok(()),
            Err(error) if error.is_no_op() => Ok(()),
            Err(error) => Err(UrgError::Refused {
                endpoint: self.endpoint.clone(),
                command: command.into(),
                error,
            }),
        }
    }

    fn next_tag(&mut self) -> Tag {
        let text = self.tags.next_tag();
        Tag::new(&text).unwrap_or_else(|_| unreachable!("TagCounter makes valid tags: {text}"))
    }

    /// Writes a command; returns the host time its last byte was handed to the OS.
    fn send(&mut self, command: &Command, tag: &Tag) -> Result<i64, UrgError> {
        self.write(&command.encode(Some(tag)))
    }

    fn send_untagged(&mut self, command: Command) -> Result<(), UrgError> {
        self.write(&command.encode(None))?;
        let deadline = Instant::now() + self.reply_timeout;
        while Instant::now() < deadline {
            self.read_once()?;
            let answered = self
                .queue
                .iter()
                .any(|r| r.reply.echo.code == command.code());
            if answered {
                return Ok(());
            }
        }
        self.stats.timeouts += 1;
        Err(self.timeout(command.code(), self.reply_timeout))
    }

    fn write(&mut self, bytes: &[u8]) -> Result<i64, UrgError> {
        let result = self.port.write_all(bytes).and_then(|()| self.port.flush());
        result.map_err(|e| self.disconnected(e.to_string()))?;
        Ok(self.clock.now_ns())
    }

    /// Waits for the reply to `code` with `tag`, queueing everything read meanwhile.
    fn await_reply(
        &mut self,
        code: CommandCode,
        tag: &Tag,
        timeout: Duration,
    ) -> Result<TimedReply, UrgError> {
        let deadline = Instant::now() + timeout;
        loop {
            if let Some(found) = self.find_answer(code, tag) {
                return Ok(found);
            }
            if Instant::now() >= deadline {
                self.stats.timeouts += 1;
                return Err(self.timeout(code, timeout));
            }
            self.read_once()?;
        }
    }

    fn find_answer(&mut self, code: CommandCode, tag: &Tag) -> Option<TimedReply> {
        let start = self.searched;
        self.searched = self.queue.len();
        self.queue
            .iter()
            .skip(start)
            .find(|r| {
                r.reply.echo.code == code
                    && r.reply.echo.tag_bytes() == Some(tag.as_str().as_bytes())
            })
            .cloned()
    }

    fn read_once(&mut self) -> Result<(), UrgError> {
        match self.port.read(&mut self.buffer) {
            Ok(0) => return Err(self.disconnected("the connection was closed".into())),
            Ok(n) => {
                let host_ns = self.clock.now_ns();
                self.stats.bytes_read += n as u64;
                self.reader.push(&self.buffer[..n], host_ns, wall_now_ns());
            }
            Err(e)
                if matches!(
                    e.kind(),
                    ErrorKind::TimedOut | ErrorKind::WouldBlock | ErrorKind::Interrupted
                ) => {}
            Err(e) => return Err(self.disconnected(e.to_string())),
        }
        while let Some(event) = self.reader.next_event() {
            match event {
                Ok(reply) => {
                    self.stats.replies += 1;
                    if reply.reply.scan().is_some() {
                        self.stats.scans += 1;
                    }
                    self.queue.push_back(reply);
                }
                Err(error) => self.count(&error.kind, error.raw.len()),
            }
        }
        Ok(())
    }

    fn count(&mut self, kind: &DecodeErrorKind, bytes: usize) {
        match kind {
            DecodeErrorKind::Reply(_) => self.stats.bad_replies += 1,
            DecodeErrorKind::Torn => self.stats.torn_replies += 1,
            _ => self.stats.garbage_bytes += bytes as u64,
        }
    }

    fn disconnected(&self, reason: String) -> UrgError {
        UrgError::Disconnected {
            endpoint: self.endpoint.clone(),
            reason,
        }
    }

    fn timeout(&self, code: CommandCode, timeout: Duration) -> UrgError {
        UrgError::Timeout {
            endpoint: self.endpoint.clone(),
            command: code.mnemonic().into(),
            timeout_ms: timeout.as_millis(),
        }
    }
}

/// Whether a reply is one of a stream's scans (status 99 with data).
pub fn is_scan(reply: &scip::Reply) -> bool {
    matches!(reply.outcome(), Ok(Success::ScanData)) && reply.scan().is_some()
}

/// The MD command streaming every measurable step (AMIN..AMAX, no clustering, every scan,
/// until QT), or None if PP's steps do not fit the command's fields.
pub fn stream_every_step(params: &scip::Parameters) -> Option<Command> {
    use scip::{ClusterCount, Continuous, ScanCount, ScanInterval, Step, StepRange};
    Some(Command::Md(Continuous {
        range: StepRange {
            start: Step::new(params.amin)?,
            end: Step::new(params.amax)?,
            cluster: ClusterCount::new(1)?,
        },
        interval: ScanInterval::new(0)?,
        scans: ScanCount::new(0)?,
    }))
}
