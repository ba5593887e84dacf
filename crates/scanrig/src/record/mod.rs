//! The recorder: `scanrig record -c rig.toml -o OUT`.
//!
//! One thread per device ([`laser`], [`servo`], camera), bounded queues into one writer thread
//! ([`sink`]), the sweep schedule ([`schedule`]) in the servo thread, and a supervisor loop
//! here that prints the status line ([`status`]), watches free disk, and stops on Ctrl-C /
//! SIGTERM, `--duration`, `--sweeps`, or a disk about to fill — always finishing the file.
//!
//! Every raw byte stream and sample is stamped at arrival on the recording's time base
//! ([`HostClock`]); the config file goes into the recording as metadata and an attachment.

pub mod camera;
pub mod config;
pub mod laser;
#[cfg(feature = "rerun")]
pub mod live;
pub mod presence;
pub mod schedule;
pub mod servo;
pub mod sink;
pub mod status;

use std::collections::BTreeMap;
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU32, AtomicU64, Ordering};
use std::time::{Duration, Instant};

pub use config::{ConfigError, RigConfig, ServoConfig};

use scanrig_core::clock::HostClock;
use scanrig_core::rig::{Calibration, ScannerMechanics};
use scanrig_log::{LogError, LogWriter, Rotation, WriterOptions, metadata};

/// What to record and when to stop.
#[derive(Debug, Clone, Default)]
pub struct RecordOptions {
    pub config: PathBuf,
    pub output: PathBuf,
    pub note: Option<String>,
    pub duration: Option<Duration>,
    pub sweeps: Option<u32>,
    /// Print the live status line on stderr.
    pub status_line: bool,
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
    pub stop_reason: String,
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
    #[error("live view: {0}")]
    Live(String),
    #[error("{0} thread failed: {1}")]
    Thread(&'static str, String),
}

/// Records until a stop condition; see the module docs.
pub fn record(options: &RecordOptions) -> Result<RecordingSummary, RecordError> {
    let (config, config_text) = RigConfig::load(&options.config)?;
    let mechanics = match &config.calibration {
        Some(path) => {
            let path = resolve(&options.config, path);
            Calibration::load(&path)
                .map_err(|source| RecordError::Calibration { path, source })?
                .scanner
        }
        None => ScannerMechanics::nominal(),
    };
    let schedule = schedule::Schedule::new(&config.sweep, mechanics)?;
    let dir = options
        .output
        .parent()
        .filter(|d| !d.as_os_str().is_empty())
        .unwrap_or(Path::new("."))
        .to_path_buf();
    let reserve = config.output.reserve_mib << 20;
    check_disk(&dir, reserve)?;

    let clock = HostClock::start();
    let writer = LogWriter::create(&options.output, writer_options(&config))?;
    writer.write_metadata(
        metadata::RECORDING,
        recording_metadata(options, &config_text, &clock),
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

    let stop = options.stop.clone().unwrap_or_default();
    let counters = Arc::new(sink::Counters::default());
    let camera_storage = (config.camera.source != "none").then(|| camera::storage(&config.camera));
    let (handle, lossless, frames) =
        sink::queues(config.camera.queue_frames, Arc::clone(&counters));
    let mut live = live_view(options.live.as_deref(), mechanics)?;
    let writer_thread = {
        let counters = Arc::clone(&counters);
        std::thread::Builder::new()
            .name("writer".into())
            .spawn(move || {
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
            })
            .map_err(|e| RecordError::Thread("writer", e.to_string()))?
    };

    let scans = Arc::new(AtomicU64::new(0));
    let sweeps_started = Arc::new(AtomicU32::new(0));
    let sweeps_done = Arc::new(AtomicU32::new(0));
    let laser_ctx = laser::LaserContext {
        endpoint: config.urg_endpoint(),
        clock,
        sink: handle.clone(),
        stop: Arc::clone(&stop),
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
        sink: handle.clone(),
        stop: Arc::clone(&stop),
        scans,
        sweeps_started,
        sweeps_done: Arc::clone(&sweeps_done),
    };
    let camera_thread = match camera_storage {
        Some(_) => {
            let ctx = camera::CameraContext {
                config: config.camera.clone(),
                clock,
                sink: handle.clone(),
                stop: Arc::clone(&stop),
            };
            Some(spawn("camera", move || camera::run(ctx))?)
        }
        None => None,
    };
    drop(handle); // the writer ends when the last device thread's handle goes
    let laser_thread = spawn("laser", move || laser::run(laser_ctx))?;
    let servo_thread = spawn("servo", move || servo::run(servo_ctx))?;

    let started = Instant::now();
    let stop_reason = supervise(
        options,
        &config,
        &dir,
        reserve,
        &stop,
        &counters,
        &sweeps_done,
        started,
    );
    stop.store(true, Ordering::Relaxed);

    let laser = laser_thread
        .join()
        .map_err(|_| RecordError::Thread("laser", "panicked".into()))?;
    let servo = servo_thread
        .join()
        .map_err(|_| RecordError::Thread("servo", "panicked".into()))?;
    let camera_report = match camera_thread {
        Some(thread) => Some(
            thread
                .join()
                .map_err(|_| RecordError::Thread("camera", "panicked".into()))?,
        ),
        None => None,
    };
    let writer = writer_thread
        .join()
        .map_err(|_| RecordError::Thread("writer", "panicked".into()))??;

    let mut gaps = laser.gaps;
    gaps.extend(servo.gaps);
    let camera_frames = camera_report.as_ref().map_or(0, |c| c.frames);
    gaps.extend(camera_report.into_iter().flat_map(|c| c.gaps));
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
        writer.write_metadata("scanrig.gaps", entries)?;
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
        sweeps: sweeps_done.load(Ordering::Relaxed),
    })
}

/// Waits for a stop condition, printing the status line; returns why it stopped.
#[allow(clippy::too_many_arguments)]
fn supervise(
    options: &RecordOptions,
    config: &RigConfig,
    dir: &Path,
    reserve: u64,
    stop: &AtomicBool,
    counters: &sink::Counters,
    sweeps_done: &AtomicU32,
    started: Instant,
) -> String {
    let tty = std::io::stderr().is_terminal();
    let mut last = (Instant::now(), counters.snapshot(), 0u64);
    let mut tick = 0u64;
    // Bytes written at each of the last ten ticks: the rate is taken over a second, since
    // the writer hands a whole chunk (megabytes) to the disk within one tick.
    let mut written_history: std::collections::VecDeque<u64> = std::collections::VecDeque::new();
    loop {
        std::thread::sleep(Duration::from_millis(100));
        if stop.load(Ordering::Relaxed) {
            return "stopped (signal or request)".into();
        }
        if options.duration.is_some_and(|d| started.elapsed() >= d) {
            return "duration reached".into();
        }
        if options
            .sweeps
            .is_some_and(|n| sweeps_done.load(Ordering::Relaxed) >= n)
        {
            return "sweeps done".into();
        }
        tick += 1;
        // Free disk every tick: at camera rates a second is megabytes. Stop while the reserve,
        // the open chunk (held in memory until it closes) and a second of data still fit.
        let free = status::free_bytes(dir);
        let written = counters.bytes_written.load(Ordering::Relaxed);
        written_history.push_back(written);
        if written_history.len() > 11 {
            written_history.pop_front();
        }
        let oldest = written_history.front().copied().unwrap_or(written);
        let ticks = (written_history.len() - 1).max(1) as u64;
        let rate = written.saturating_sub(oldest) * 10 / ticks;
        let margin = reserve + WriterOptions::default().chunk_size + rate;
        if free.is_some_and(|f| f <= margin) {
            eprintln!(
                "\nscanrig record: free disk at the reserve ({} MiB): stopping and finishing the file",
                config.output.reserve_mib
            );
            return "disk full (reserve reached)".into();
        }
        if !tick.is_multiple_of(10) {
            continue;
        }
        if options.status_line {
            let now = (
                Instant::now(),
                counters.snapshot(),
                counters.bytes_written.load(Ordering::Relaxed),
            );
            let dt = now.0.duration_since(last.0).as_secs_f64().max(1e-3);
            let rates = now
                .1
                .iter()
                .map(|(t, (n, _))| {
                    (
                        t.clone(),
                        n.saturating_sub(last.1.get(t).map_or(0, |p| p.0)) as f64 / dt,
                    )
                })
                .collect();
            let dropped = now.1.values().map(|(_, d)| d).sum();
            let line = status::line(
                started.elapsed(),
                &rates,
                dropped,
                counters.errors.load(Ordering::Relaxed),
                now.2,
                now.2.saturating_sub(last.2) as f64 / dt,
                free,
            );
            if tty {
                eprint!("\r{line}\x1b[K");
            } else if tick.is_multiple_of(50) {
                eprintln!("{line}");
            }
            last = now;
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
) -> Result<std::thread::JoinHandle<T>, RecordError> {
    std::thread::Builder::new()
        .name(name.into())
        .spawn(f)
        .map_err(|e| RecordError::Thread(name, e.to_string()))
}

fn check_disk(dir: &Path, reserve: u64) -> Result<(), RecordError> {
    match status::free_bytes(dir) {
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
        zstd_level: (config.output.compression == "zstd").then_some(config.output.zstd_level),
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
