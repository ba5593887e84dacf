//! The laser thread: start-up, clock bursts, the MD stream, and reconnecting.
//!
//! Every reply goes to `/urg/scip` exactly as read; scans are also decoded to `/urg/scan`,
//! stamped by the online clock estimate (stamp = first ray, step AMIN). A vanished device is
//! logged as a gap and reopened with backoff while the other devices keep recording.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU32, AtomicU64, Ordering};
use std::time::{Duration, Instant};

use super::Gap;
use super::presence::Presence;
use super::sink::{Item, SinkHandle};
use scanrig_core::clock::{ClockSample as Tm1, HostClock, OnlineClock, OnlineConfig, ScanArrival};
use scanrig_log::msg::builtin_interfaces::Time;
use scanrig_log::msg::scanrig_msgs::{ClockSample, ScipFrame};
use scanrig_log::msg::sensor_msgs::LaserScan;
use scanrig_log::msg::std_msgs::Header;
use scanrig_urg::device::{
    DriverStats, Endpoint, PeriodEstimator, TimedReply, UrgDriver, UrgError, stream_every_step,
};
use scanrig_urg::scip::{Parameters, Range, Scan, SensorInfo};

/// What the laser thread needs.
pub struct LaserContext {
    pub endpoint: Endpoint,
    pub clock: HostClock,
    pub sink: SinkHandle,
    pub stop: Arc<AtomicBool>,
    /// Scans delivered (the step schedule waits on it).
    pub scans: Arc<AtomicU64>,
    /// Sweeps started (clock bursts wait for a sweep boundary).
    pub sweeps: Arc<AtomicU32>,
    pub burst_samples: usize,
    pub burst_interval: Option<Duration>,
}

/// What the laser thread did.
#[derive(Debug, Default)]
pub struct LaserReport {
    pub info: Option<SensorInfo>,
    pub stats: DriverStats,
    pub gaps: Vec<Gap>,
    pub period_s: Option<f64>,
    /// The last error that ended a connection, if any.
    pub last_error: Option<String>,
}

/// Runs until `stop` is set.
pub fn run(ctx: LaserContext) -> LaserReport {
    let mut report = LaserReport::default();
    let mut online = OnlineClock::new(OnlineConfig::default());
    let mut period = PeriodEstimator::default();
    let mut sequence_base = 0;
    let mut burst_index = 0;
    let mut presence = Presence::new("urg");
    presence.keep_trying(
        &ctx.stop,
        || ctx.clock.now_ns(),
        || ctx.sink.count_errors(1),
        |presence| {
            let mut session = Session {
                ctx: &ctx,
                online: &mut online,
                period: &mut period,
                sequence_base,
                burst_index: &mut burst_index,
                stats: DriverStats::default(),
                params: None,
            };
            let result = session.connect_and_stream(&mut report, presence);
            sequence_base += session.stats.replies;
            report.stats += session.stats;
            result
        },
    );
    report.last_error = presence.last_error.clone();
    report.gaps = presence.finish(ctx.clock.now_ns());
    report.period_s = period.period_s();
    report
}

struct Session<'a> {
    ctx: &'a LaserContext,
    online: &'a mut OnlineClock,
    period: &'a mut PeriodEstimator,
    /// Replies of earlier connections, so `/urg/scip` sequence numbers keep counting.
    sequence_base: u64,
    burst_index: &'a mut u32,
    stats: DriverStats,
    /// PP of this connection once read: scans are decoded for `/urg/scan` from then on,
    /// including the last ones drained after the stream stops.
    params: Option<Parameters>,
}

impl Session<'_> {
    fn connect_and_stream(
        &mut self,
        report: &mut LaserReport,
        presence: &mut Presence,
    ) -> Result<(), UrgError> {
        let ctx = self.ctx;
        let mut driver = UrgDriver::open(&ctx.endpoint, ctx.clock)?;
        let result = self.stream(&mut driver, report, presence);
        self.forward(&mut driver);
        self.stats = driver.stats();
        if ctx.stop.load(Ordering::Relaxed) {
            // Leave the sensor quiet; it may already be gone.
            let _ = driver.stop();
            self.forward(&mut driver);
        }
        result
    }

    fn stream(
        &mut self,
        driver: &mut UrgDriver,
        report: &mut LaserReport,
        presence: &mut Presence,
    ) -> Result<(), UrgError> {
        let ctx = self.ctx;
        let info = driver.start_up()?;
        presence.back(ctx.clock.now_ns());
        if report.info.is_none() {
            ctx.sink.send(
                ctx.clock.now_ns(),
                Item::Metadata(
                    scanrig_core::contract::metadata::URG.into(),
                    urg_metadata(&info),
                ),
            );
        }
        report.info = Some(info.clone());
        let params = info.parameters;
        self.params = Some(params.clone());
        let stream = stream_every_step(&params).ok_or_else(|| UrgError::MissingValue {
            endpoint: ctx.endpoint.to_string(),
            command: "PP".into(),
            what: "steps that fit an MD command",
        })?;
        self.burst(driver)?;
        driver.start_stream(stream)?;
        let mut next_burst = ctx.burst_interval.map(|i| Instant::now() + i);
        let mut sweeps_at_due = None;
        let mut errors_seen = 0;
        while !ctx.stop.load(Ordering::Relaxed) {
            driver.poll()?;
            let stats = driver.stats();
            let errors = stats.bad_replies + stats.torn_replies + stats.timeouts;
            ctx.sink.count_errors(errors.saturating_sub(errors_seen));
            errors_seen = errors;
            self.forward(driver);
            if next_burst.is_some_and(|due| Instant::now() >= due) {
                let sweeps = ctx.sweeps.load(Ordering::Relaxed);
                match sweeps_at_due {
                    None => sweeps_at_due = Some(sweeps),
                    // A new sweep began: the servo is at an end, a pause costs least now.
                    Some(seen) if seen != sweeps => {
                        driver.stop()?;
                        self.forward(driver);
                        self.burst(driver)?;
                        driver.start_stream(stream)?;
                        next_burst = ctx.burst_interval.map(|i| Instant::now() + i);
                        sweeps_at_due = None;
                    }
                    Some(_) => {}
                }
            }
        }
        Ok(())
    }

    fn burst(&mut self, driver: &mut UrgDriver) -> Result<(), UrgError> {
        let samples = driver.sync_burst(self.ctx.burst_samples)?;
        self.forward(driver);
        let tm1: Vec<Tm1> = samples.iter().map(|s| s.sample).collect();
        if let Err(e) = self.online.add_burst(&tm1) {
            tracing::warn!("laser: clock burst unusable: {e}");
        }
        for s in &samples {
            let msg = ClockSample {
                header: Header::new(s.sample.host_recv_ns, "laser"),
                send_time: Time::from_nanos(s.sample.host_send_ns),
                receive_time: Time::from_nanos(s.sample.host_recv_ns),
                device_ms: s.sample.device_ms,
                burst: *self.burst_index,
                tag: s.tag.clone(),
            };
            self.ctx.sink.send(s.sample.host_recv_ns, Item::Clock(msg));
        }
        *self.burst_index += 1;
        Ok(())
    }

    /// Sends every reply read so far to the writer; decodes scans once PP is known.
    fn forward(&mut self, driver: &mut UrgDriver) {
        let replies: Vec<TimedReply> = driver.drain().collect();
        for timed in replies {
            let frame = &timed.frame;
            let msg = ScipFrame {
                header: Header::new(frame.last_byte_ns, "laser"),
                sequence: self.sequence_base + frame.sequence,
                first_byte_time: Time::from_nanos(frame.first_byte_ns),
                wall_time_ns: frame.wall_ns,
                discarded_bytes: frame.discarded_bytes,
                data: timed.frame.bytes.clone(),
            };
            self.ctx.sink.send(frame.last_byte_ns, Item::Scip(msg));
            let (Some(params), Some(scan)) = (&self.params, timed.reply.scan()) else {
                continue;
            };
            self.period.push(scan.timestamp_ms);
            let period_s = self
                .period
                .period_s()
                .unwrap_or(60.0 / f64::from(params.scan_rpm.max(1)));
            let arrival = ScanArrival {
                device_ms: scan.timestamp_ms,
                host_recv_ns: frame.last_byte_ns,
            };
            // Before the first burst is usable, the arrival minus one period is the best guess.
            let step0_ns = self
                .online
                .on_scan(arrival)
                .unwrap_or(frame.last_byte_ns - (period_s * 1e9) as i64);
            let msg = laser_scan(scan, params, step0_ns, period_s);
            self.ctx.sink.send(frame.last_byte_ns, Item::Scan(msg));
            self.ctx.scans.fetch_add(1, Ordering::Relaxed);
        }
    }
}

/// A decoded full-range scan as a LaserScan: stamp = first ray (step AMIN), ranges in metres,
/// error codes (values below DMIN) as NaN — the raw codes stay on `/urg/scip`.
pub fn laser_scan(scan: &Scan, params: &Parameters, step0_ns: i64, period_s: f64) -> LaserScan {
    let ares = f64::from(params.ares.max(1));
    let step_time_s = period_s / ares;
    let first = params.amin;
    let last = first + scan.ranges.len().saturating_sub(1) as u32;
    LaserScan {
        header: Header::new(
            step0_ns + (f64::from(first) * step_time_s * 1e9) as i64,
            "laser",
        ),
        angle_min: params.angle_rad(first) as f32,
        angle_max: params.angle_rad(last) as f32,
        angle_increment: (std::f64::consts::TAU / ares) as f32,
        time_increment: step_time_s as f32,
        scan_time: period_s as f32,
        range_min: params.dmin_mm as f32 / 1000.0,
        range_max: params.dmax_mm as f32 / 1000.0,
        ranges: scan
            .classified(params.dmin_mm)
            .map(|r| match r {
                Range::Distance(mm) => mm as f32 / 1000.0,
                Range::Error(_) => f32::NAN,
            })
            .collect(),
        intensities: scan
            .intensities
            .as_ref()
            .map(|i| i.iter().map(|&v| v as f32).collect())
            .unwrap_or_default(),
    }
}

/// VV/PP/II as the `scanrig.urg` metadata record.
fn urg_metadata(info: &SensorInfo) -> std::collections::BTreeMap<String, String> {
    let mut map = std::collections::BTreeMap::new();
    if let Ok(serde_json::Value::Object(sections)) = serde_json::to_value(info) {
        for (section, fields) in sections {
            let serde_json::Value::Object(fields) = fields else {
                continue;
            };
            for (key, value) in fields {
                let text = match value {
                    serde_json::Value::String(s) => s,
                    other => other.to_string(),
                };
                map.insert(format!("{section}.{key}"), text);
            }
        }
    }
    map
}
