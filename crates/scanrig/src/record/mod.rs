//! The recorder: `scanrig record -c rig.toml -o OUT`.
//!
//! One thread per device (`laser`, `servo`, `camera`), bounded queues into one writer
//! thread (`sink`), the sweep schedule (`schedule`) in the servo thread, and a supervisor
//! loop on the caller's thread that reports a [`RecordingStatus`] once a second to the
//! caller's [`RecordObserver`], watches free disk (`disk`), and stops on the caller's stop
//! flag (Ctrl-C / SIGTERM in the CLI), `--duration`, `--sweeps`, or a disk about to fill —
//! always finishing the file.
//!
//! Every raw byte stream and sample is stamped at arrival on the recording's time base
//! ([`HostClock`]); the config file (`config`) goes into the recording as metadata and an
//! attachment.

mod camera;
mod config;
mod disk;
mod laser;
#[cfg(feature = "rerun")]
mod live;
mod presence;
mod schedule;
mod servo;
mod sink;
mod status;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU32, AtomicU64, Ordering};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

pub use config::{
    CameraConfig, CameraSourceConfig, Compression, ConfigError, FolderSource, FrameStorage,
    GstreamerSource, OutputConfig, RigConfig, ServoConfig, ServoProtocol, SocketSource,
    SweepConfig, SweepMode, UrgConfig, V4l2Source,
};
pub use status::{RecordObserver, RecordingStatus, StopReason};

use scanrig_core::clock::HostClock;
use scanrig_core::contract::metadata;
use scanrig_core::rig::{Calibration, ScannerMechanics};
use scanrig_log::{LogError, LogWriter, Rotation, WriterOptions};

/// What to record and when to stop.
#[derive(Debug, Clone, Default)]
pub struct RecordOptions {
    pub config: PathBuf,
    pub output: PathBuf,
    pub note: Option<String>,
    pub duration: Option<Duration>,
    pub sweeps: Option<u32>,
    /// Show the recording live in rerun: `spawn`, `HOST:PORT`, or `FILE.rrd`.
    pub live: Option<String>,
    /// Set to stop from outside: the CLI sets it on Ctrl-C and SIGTERM; the demo and tests
    /// set it when they are done.
    pub stop: Option<Arc<AtomicBool>>,
}

/// A device's absence: when it went away, when it came back (or the recording ended).
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize)]
pub struct Gap {
    pub device: &'static str,
    pub from_ns: i64,
    pub to_ns: i64,
    pub reason: String,
}

/// How a recording went.
#[derive(Debug, Clone, serde::Serialize)]
pub struct RecordingSummary {
    pub parts: Vec<PathBuf>,
    pub duration_s: f64,
    pub stop_reason: StopReason,
    /// `topic → (written, dropped)`.
    pub topics: BTreeMap<String, (u64, u64)>,
    pub dropped: u64,
    pub gaps: Vec<Gap>,
    pub laser: scanrig_urg::device::DriverStats,
    pub scan_period_s: Option<f64>,
    pub servo_polls: u64,
    pub camera_frames: u64,
    pub sweeps: u32,
}

/// Why recording could not start or finish.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum RecordError {
    #[error(transparent)]
    Config(#[from] ConfigError),
    #[error("{path}: calibration: {source}")]
    Calibration {
        path: PathBuf,
        source: scanrig_core::rig::Error,
    },
    #[error(transparent)]
    Schedule(#[from] schedule::ScheduleError),
    #[error(transparent)]
    Log(#[from] LogError),
    #[error(
        "{dir}: only {free_mib} MiB free, the reserve is {reserve_mib} MiB: free some space or lower output.reserve_mib"
    )]
    DiskFull {
        dir: PathBuf,
        free_mib: u64,
        reserve_mib: u64,
    },
    #[error("camera: {0}")]
    Camera(#[from] scanrig_devices::camera::CameraError),
    #[error("live view: {0}")]
    Live(String),
    #[error("{0} thread failed: {1}")]
    Thread(&'static str, String),
}

/// Records until a stop condition, reporting nothing while it runs; see the module docs.
pub fn record(options: &RecordOptions) -> Result<RecordingSummary, RecordError> {
    record_with(options, &mut ())
}

/// Records until a stop condition, reporting its status to `observer`; see the module docs.
pub fn record_with(
    options: &RecordOptions,
    observer: &mut dyn RecordObserver,
) -> Result<RecordingSummary, RecordError> {
    let (config, config_text) = RigConfig::load(&options.config)?;
    let mechanics = scanner_mechanics(options, &config)?;
    let schedule = schedule::Schedule::new(&config.sweep, mechanics)?;
    if let Some(source) = &config.camera.source {
        camera::check_built(source)?;
    }
    let dir = options
        .output
        .parent()
        .filter(|d| !d.as_os_str().is_empty())
        .unwrap_or(Path::new("."))
        .to_path_buf();
    let reserve = config.output.reserve_mib << 20;
    check_disk(&dir, reserve)?;

    let clock = HostClock::start();
    let writer = create_log(options, &config, &config_text, &clock)?;
    let stop = options.stop.clone().unwrap_or_default();
    let counters = Arc::new(sink::Counters::default());
    let camera_storage = config
        .camera
        .source
        .as_ref()
        .map(|_| config.camera.stored_as());
    let (handle, lossless, frames) =
        sink::queues(config.camera.queue_frames, Arc::clone(&counters));
    let mut live = live_view(options.live.as_deref(), mechanics)?;
    let writer_thread = {
        let counters = Arc::clone(&counters);
        spawn("writer", move || {
            let result = sink::write_all(
                writer,
                camera_storage,
                lossless,
                frames,
                &counters,
                |item| {
                    if let Some(view) = live.as_mut() {
                        view.show(item);
                    }
                },
            );
            if let Some(view) = live {
                view.finish();
            }
            result
        })?
    };
    let devices = Devices::start(&config, schedule, mechanics, clock, handle, &stop)?;

    let started = Instant::now();
    let supervisor = Supervisor {
        options,
        dir: &dir,
        reserve_mib: config.output.reserve_mib,
        stop: &stop,
        counters: &counters,
        sweeps_done: &devices.sweeps_done,
        started,
    };
    let stop_reason = supervisor.run(observer);
    observer.stopping(stop_reason);
    stop.store(true, Ordering::Relaxed);

    let reports = devices.join()?;
    let writer = join("writer", writer_thread)??;
    finish(writer, reports, &counters, started, stop_reason)
}

/// The scanner model sweep angles are converted with: the config's calibration, or nominal.
fn scanner_mechanics(
    options: &RecordOptions,
    config: &RigConfig,
) -> Result<ScannerMechanics, RecordError> {
    match &config.calibration {
        Some(path) => {
            let path = resolve(&options.config, path);
            Ok(Calibration::load(&path)
                .map_err(|source| RecordError::Calibration { path, source })?
                .scanner)
        }
        None => Ok(ScannerMechanics::nominal()),
    }
}

/// Creates the recording with its metadata and the config file attached.
fn create_log(
    options: &RecordOptions,
    config: &RigConfig,
    config_text: &str,
    clock: &HostClock,
) -> Result<LogWriter, RecordError> {
    let writer = LogWriter::create(&options.output, writer_options(config))?;
    writer.write_metadata(
        metadata::RECORDING,
        recording_metadata(options, config_text, clock),
    )?;
    let config_name = options
        .config
        .file_name()
        .map_or("rig.toml".into(), |n| n.to_string_lossy().into_owned());
    writer.attach(
        &config_name,
        "application/toml",
        clock.now_ns().max(0) as u64,
        config_text.as_bytes(),
    )?;
    Ok(writer)
}

/// The device threads, running.
struct Devices {
    laser: JoinHandle<laser::LaserReport>,
    servo: JoinHandle<servo::ServoReport>,
    camera: Option<JoinHandle<camera::CameraReport>>,
    sweeps_done: Arc<AtomicU32>,
}

/// What the device threads did.
struct DeviceReports {
    laser: laser::LaserReport,
    servo: servo::ServoReport,
    camera: Option<camera::CameraReport>,
    /// Sweeps completed.
    sweeps: u32,
}

impl Devices {
    /// Starts a thread per device, each with its own handle on the writer's queues.
    fn start(
        config: &RigConfig,
        schedule: schedule::Schedule,
        mechanics: ScannerMechanics,
        clock: HostClock,
        sink: sink::SinkHandle,
        stop: &Arc<AtomicBool>,
    ) -> Result<Self, RecordError> {
        let scans = Arc::new(AtomicU64::new(0));
        let sweeps_started = Arc::new(AtomicU32::new(0));
        let sweeps_done = Arc::new(AtomicU32::new(0));
        let laser_ctx = laser::LaserContext {
            endpoint: config.urg.endpoint.clone(),
            clock,
            sink: sink.clone(),
            stop: Arc::clone(stop),
            scans: Arc::clone(&scans),
            sweeps: Arc::clone(&sweeps_started),
            burst_samples: config.urg.clock_burst_samples,
            burst_interval: (config.urg.clock_burst_interval_s > 0.0)
                .then(|| Duration::from_secs_f64(config.urg.clock_burst_interval_s)),
        };
        let servo_ctx = servo::ServoContext {
            config: config.servo.clone(),
            schedule,
            mechanics,
            clock,
            sink: sink.clone(),
            stop: Arc::clone(stop),
            scans,
            sweeps_started,
            sweeps_done: Arc::clone(&sweeps_done),
        };
        let camera = match &config.camera.source {
            Some(source) => {
                let ctx = camera::CameraContext {
                    source: source.clone(),
                    storage: config.camera.stored_as(),
                    clock,
                    sink: sink.clone(),
                    stop: Arc::clone(stop),
                };
                Some(spawn("camera", move || camera::run(ctx))?)
            }
            None => None,
        };
        drop(sink); // the writer ends when the last device thread's handle goes
        Ok(Self {
            laser: spawn("laser", move || laser::run(laser_ctx))?,
            servo: spawn("servo", move || servo::run(servo_ctx))?,
            camera,
            sweeps_done,
        })
    }

    /// Waits for every device thread (they stop when the stop flag is set).
    fn join(self) -> Result<DeviceReports, RecordError> {
        Ok(DeviceReports {
            laser: join("laser", self.laser)?,
            servo: join("servo", self.servo)?,
            camera: self.camera.map(|t| join("camera", t)).transpose()?,
            sweeps: self.sweeps_done.load(Ordering::Relaxed),
        })
    }
}

/// Writes the drops and gaps into the recording, closes it, and sums up.
fn finish(
    writer: LogWriter,
    reports: DeviceReports,
    counters: &sink::Counters,
    started: Instant,
    stop_reason: StopReason,
) -> Result<RecordingSummary, RecordError> {
    let DeviceReports {
        laser,
        servo,
        camera,
        sweeps,
    } = reports;
    let mut gaps = laser.gaps;
    gaps.extend(servo.gaps);
    let camera_frames = camera.as_ref().map_or(0, |c| c.frames);
    gaps.extend(camera.into_iter().flat_map(|c| c.gaps));
    let drops = counters.drops();
    writer.write_metadata(
        metadata::DROPS,
        drops
            .iter()
            .map(|(t, n)| (t.clone(), n.to_string()))
            .collect(),
    )?;
    if !gaps.is_empty() {
        let entries = gaps
            .iter()
            .enumerate()
            .map(|(i, g)| {
                (
                    format!("{i:03}.{}", g.device),
                    format!("{} {} {}", g.from_ns, g.to_ns, g.reason),
                )
            })
            .collect();
        writer.write_metadata(metadata::GAPS, entries)?;
    }
    let parts = writer.finish()?;
    Ok(RecordingSummary {
        parts,
        duration_s: started.elapsed().as_secs_f64(),
        stop_reason,
        topics: counters.snapshot(),
        dropped: drops.values().sum(),
        gaps,
        laser: laser.stats,
        scan_period_s: laser.period_s,
        servo_polls: servo.polls,
        camera_frames,
        sweeps,
    })
}

/// Supervisor ticks per second: free disk is checked every tick (at camera rates a second
/// is megabytes), the stop conditions too; the status goes out every second.
const TICKS_PER_S: u64 = 10;

/// What the supervisor loop watches.
struct Supervisor<'a> {
    options: &'a RecordOptions,
    dir: &'a Path,
    reserve_mib: u64,
    stop: &'a AtomicBool,
    counters: &'a sink::Counters,
    sweeps_done: &'a AtomicU32,
    started: Instant,
}

impl Supervisor<'_> {
    /// Waits for a stop condition, reporting the status each second; returns why it stopped.
    fn run(&self, observer: &mut dyn RecordObserver) -> StopReason {
        let mut disk = disk::DiskWatch::new(
            self.reserve_mib << 20,
            WriterOptions::default().chunk_size,
            TICKS_PER_S,
        );
        let mut meter = status::StatusMeter::new(self.counters);
        let mut tick = 0u64;
        loop {
            tick += 1;
            std::thread::sleep(Duration::from_millis(1000 / TICKS_PER_S));
            if let Some(reason) = self.stop_condition() {
                return reason;
            }
            let free = disk::free_bytes(self.dir);
            let written = self.counters.bytes_written.load(Ordering::Relaxed);
            if disk.at_reserve(written, free) {
                return StopReason::DiskReserve {
                    reserve_mib: self.reserve_mib,
                };
            }
            if tick.is_multiple_of(TICKS_PER_S) {
                observer.status(&meter.sample(self.started.elapsed(), self.counters, free));
            }
        }
    }

    fn stop_condition(&self) -> Option<StopReason> {
        if self.stop.load(Ordering::Relaxed) {
            Some(StopReason::Requested)
        } else if self
            .options
            .duration
            .is_some_and(|d| self.started.elapsed() >= d)
        {
            Some(StopReason::DurationReached)
        } else if self
            .options
            .sweeps
            .is_some_and(|n| self.sweeps_done.load(Ordering::Relaxed) >= n)
        {
            Some(StopReason::SweepsDone)
        } else {
            None
        }
    }
}

#[cfg(feature = "rerun")]
type LiveView = live::LiveView;
/// Without rerun there is no live view to have.
#[cfg(not(feature = "rerun"))]
type LiveView = NoLiveView;

/// Opens the live view `spec` asks for.
fn live_view(
    spec: Option<&str>,
    mechanics: ScannerMechanics,
) -> Result<Option<LiveView>, RecordError> {
    #[cfg(feature = "rerun")]
    {
        spec.map(|s| {
            live::LiveView::open(live::target(s), mechanics)
                .map_err(|e| RecordError::Live(e.to_string()))
        })
        .transpose()
    }
    #[cfg(not(feature = "rerun"))]
    {
        let _ = mechanics;
        match spec {
            Some(_) => Err(RecordError::Live(
                "this build has no rerun (build with the default `rerun` feature)".into(),
            )),
            None => Ok(None),
        }
    }
}

#[cfg(not(feature = "rerun"))]
enum NoLiveView {}

#[cfg(not(feature = "rerun"))]
impl NoLiveView {
    fn show(&mut self, _: &sink::Item) {
        match *self {}
    }
    fn finish(self) {
        match self {}
    }
}

fn spawn<T: Send + 'static>(
    name: &'static str,
    f: impl FnOnce() -> T + Send + 'static,
) -> Result<JoinHandle<T>, RecordError> {
    std::thread::Builder::new()
        .name(name.into())
        .spawn(f)
        .map_err(|e| RecordError::Thread(name, e.to_string()))
}

fn join<T>(name: &'static str, thread: JoinHandle<T>) -> Result<T, RecordError> {
    thread
        .join()
        .map_err(|_| RecordError::Thread(name, "panicked".into()))
}

fn check_disk(dir: &Path, reserve: u64) -> Result<(), RecordError> {
    match disk::free_bytes(dir) {
        Some(free) if free <= reserve.saturating_mul(2) => Err(RecordError::DiskFull {
            dir: dir.to_path_buf(),
            free_mib: free >> 20,
            reserve_mib: reserve >> 20,
        }),
        _ => Ok(()),
    }
}

fn writer_options(config: &RigConfig) -> WriterOptions {
    let rotation =
        (config.output.rotate_mib > 0 || config.output.rotate_s > 0.0).then(|| Rotation {
            max_bytes: (config.output.rotate_mib > 0).then_some(config.output.rotate_mib << 20),
            max_duration_ns: (config.output.rotate_s > 0.0)
                .then_some((config.output.rotate_s * 1e9) as u64),
        });
    WriterOptions {
        rotation,
        compression: config.output.chunk_compression(),
        ..WriterOptions::default()
    }
}

fn recording_metadata(
    options: &RecordOptions,
    config_text: &str,
    clock: &HostClock,
) -> BTreeMap<String, String> {
    let start = std::time::UNIX_EPOCH + Duration::from_nanos(clock.now_ns().max(0) as u64);
    let mut map = BTreeMap::new();
    map.insert(
        "tool_version".into(),
        concat!("scanrig ", env!("CARGO_PKG_VERSION")).into(),
    );
    map.insert(
        "start_time".into(),
        humantime::format_rfc3339_millis(start).to_string(),
    );
    map.insert(
        "clock_base".into(),
        "CLOCK_MONOTONIC + epoch_offset_ns".into(),
    );
    map.insert("epoch_offset_ns".into(), clock.epoch_offset_ns.to_string());
    map.insert(
        "host".into(),
        nix::unistd::gethostname()
            .map(|h| h.to_string_lossy().into_owned())
            .unwrap_or_default(),
    );
    map.insert("config".into(), config_text.into());
    map.insert("note".into(), options.note.clone().unwrap_or_default());
    map
}

/// A path in the config is relative to the config file's folder.
fn resolve(config: &Path, path: &Path) -> PathBuf {
    if path.is_absolute() {
        path.to_path_buf()
    } else {
        config.parent().unwrap_or(Path::new(".")).join(path)
    }
}
