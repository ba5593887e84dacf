//! `scanrig demo`: the pipeline on the virtual rig, into `recordings/demo/`.
//!
//! It starts the whole virtual rig in a private runtime folder (so it never disturbs a
//! `scanrig sim` already running), records a few sweeps with the checkerboard's poses
//! through the real recorder into `raw.mcap`, then, with the rig carried into a room's
//! corner, the still corner nodding at two speeds (`scanner_30dps.mcap`,
//! `scanner_60dps.mcap`), writes the rig's ground-truth calibration beside them, calibrates
//! from the recordings ([`calibrate`]), processes `raw.mcap` with that calibration into the
//! outputs of `scanrig process` in the same folder, and measures them against the ground
//! truth ([`accuracy`]).

pub mod accuracy;
pub mod calibrate;

use std::path::{Path, PathBuf};
use std::time::Duration;

use scanrig::jobs::calibrate::{CalibrateError, CalibrationFile};
use scanrig::jobs::inspect::{Inspection, inspect};
use scanrig::jobs::process::{self, ProcessOptions, ProcessReport};
use scanrig::record::{self, RecordOptions, RecordingSummary};
use scanrig_core::rig::Calibration;
use scanrig_sim::rig::{RigSimConfig, TrueRig, VirtualRig};
use scanrig_sim::scene::Scene;

/// What the demo made.
#[derive(Debug)]
pub struct DemoReport {
    pub dir: PathBuf,
    pub raw: PathBuf,
    pub calibration: PathBuf,
    pub recording: RecordingSummary,
    pub inspection: Inspection,
    /// The rig's true calibration, written beside the outputs for comparison.
    pub ground_truth: PathBuf,
    pub calibrated: calibrate::DemoCalibration,
    pub processing: ProcessReport,
    pub accuracy: accuracy::Accuracy,
    pub calibration_errors: accuracy::CalibrationErrors,
}

/// Why the demo failed.
#[derive(Debug, thiserror::Error)]
pub enum DemoError {
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error(transparent)]
    Rig(#[from] scanrig_sim::rig::RigSimError),
    #[error(transparent)]
    Record(#[from] record::RecordError),
    #[error(transparent)]
    Log(#[from] scanrig_log::LogError),
    #[error("writing the ground-truth calibration: {0}")]
    Calibration(#[from] scanrig_core::rig::Error),
    #[error("processing the recording: {0}")]
    Process(#[from] process::ProcessError),
    #[error("calibrating from the recording: {0}")]
    Calibrate(#[from] calibrate::DemoCalibrationError),
    #[error(transparent)]
    SaveCalibration(Box<CalibrateError>),
}

/// How far the virtual camera's clock runs ahead of the host's, s: a latency nobody told
/// the recorder about (its rig.toml says 0), which the calibration finds from the moving
/// board.
pub const CAMERA_CLOCK_OFFSET_S: f64 = 0.012;

/// Seconds the demo records: the checkerboard's whole schedule and a second more.
pub fn record_seconds(scene: &scanrig_sim::scene::Scene) -> f64 {
    scene.schedule.as_ref().map_or(10.0, |s| s.end_s()) + 1.0
}

/// Runs the demo into `dir` (replacing the files a demo run left there).
pub fn run(dir: &Path) -> Result<DemoReport, DemoError> {
    std::fs::create_dir_all(dir).map_err(io(dir))?;
    let raw = dir.join("raw.mcap");
    let scanner_raw = SCANNER_SPEEDS_DEG_PER_S.map(|speed| scanner_session_path(dir, speed));
    let calibration = dir.join("calibration.toml");
    let ground_truth = dir.join("ground_truth.toml");
    let outputs = process::OutputPaths::new(dir, true, true);
    // The demo owns these files: any already there are replaced (`process` itself never
    // overwrites anything).
    let old_files = [&raw, &calibration, &ground_truth, &outputs.processed]
        .into_iter()
        .chain(&scanner_raw)
        .chain(outputs.rrd.as_ref());
    for old in old_files {
        match std::fs::remove_file(old) {
            Err(e) if e.kind() != std::io::ErrorKind::NotFound => return Err(io(old)(e)),
            _ => {}
        }
    }
    for old in [
        Some(&outputs.ply),
        outputs.pcd.as_ref(),
        outputs.depth.as_ref(),
    ]
    .into_iter()
    .flatten()
    {
        match std::fs::remove_dir_all(old) {
            Err(e) if e.kind() != std::io::ErrorKind::NotFound => return Err(io(old)(e)),
            _ => {}
        }
    }
    let runtime = tempfile::Builder::new()
        .prefix("scanrig-demo-")
        .tempdir()
        .map_err(io(dir))?;
    let scene = calibrate::demo_scene();
    let rig_config = RigSimConfig {
        dir: runtime.path().to_path_buf(),
        scene: scene.clone(),
        truth: TrueRig {
            camera_clock_offset_s: CAMERA_CLOCK_OFFSET_S,
            ..TrueRig::default()
        },
        ..RigSimConfig::default()
    };
    let rig = VirtualRig::start(rig_config)?;
    rig.truth().calibration().save(&ground_truth)?;
    let config = runtime.path().join("rig.toml");
    std::fs::write(&config, demo_config(rig.paths(), &RigConfig::TARGET)).map_err(io(&config))?;
    let options = RecordOptions {
        config,
        output: raw.clone(),
        note: Some("scanrig demo on the virtual rig".into()),
        duration: Some(Duration::from_secs_f64(record_seconds(&scene))),
        sweeps: None,
        live: None,
        stop: None,
    };
    let recording = record::record(&options);
    let epoch_host_ns = rig.epoch_host_ns();
    let true_rig = rig.truth().clone();
    let truth = true_rig.calibration();
    rig.stop()?;
    let recording = recording?;
    let scanner_paths = record_scanner_sessions(&true_rig, runtime.path(), dir)?;
    let inspection = inspect(&raw)?;
    let recordings = calibrate::Recordings {
        target: raw.clone(),
        scanner: scanner_paths,
    };
    let mut file = CalibrationFile::new(calibration.clone(), Calibration::nominal());
    let calibrated = calibrate::calibrate(&recordings, &scene, &mut file)?;
    file.save()
        .map_err(|e| DemoError::SaveCalibration(Box::new(e)))?;

    let mut process_options =
        ProcessOptions::new(vec![raw.clone()], calibration.clone(), dir.into());
    process_options.pcd = true;
    process_options.depth_png = true;
    let processing = process::process(&process_options, &scanrig::jobs::Quiet)?;
    let accuracy = accuracy::measure(&processing.outputs.processed, &scene, epoch_host_ns, &truth)?;
    Ok(DemoReport {
        dir: dir.to_path_buf(),
        raw,
        calibration,
        recording,
        inspection,
        ground_truth,
        calibration_errors: accuracy::calibration_errors(&calibrated.calibration, &truth),
        calibrated,
        processing,
        accuracy,
    })
}

/// An I/O error on `path`, for `map_err`.
fn io(path: &Path) -> impl FnOnce(std::io::Error) -> DemoError {
    let path = path.to_path_buf();
    move |source| DemoError::Io { path, source }
}

/// The nodding speeds of the scanner sessions, °/s: two, so lag and deadband separate.
const SCANNER_SPEEDS_DEG_PER_S: [f64; 2] = [30.0, 60.0];
/// Seconds of each scanner session: four sweeps and more at the slow speed (10 s sessions
/// leave dx up to 1.75 mm off the truth).
const SCANNER_SESSION_S: f64 = 12.0;

fn scanner_session_path(dir: &Path, speed_deg_per_s: f64) -> PathBuf {
    dir.join(format!("scanner_{speed_deg_per_s:.0}dps.mcap"))
}

/// Records a room's corner ([`Scene::room_corner`]) nodding at each of
/// [`SCANNER_SPEEDS_DEG_PER_S`] as the calibration guide (`docs/calibration.md`) asks (±40°, the servo
/// polled at 1 kHz, no camera), into `dir`, on a virtual rig of the same unit as `truth`
/// carried into that corner.
fn record_scanner_sessions(
    truth: &TrueRig,
    runtime: &Path,
    dir: &Path,
) -> Result<Vec<PathBuf>, DemoError> {
    let links = runtime.join("corner");
    std::fs::create_dir_all(&links).map_err(io(&links))?;
    let rig = VirtualRig::start(RigSimConfig {
        dir: links,
        scene: Scene::room_corner(),
        truth: truth.clone(),
        camera_rate_hz: 0.0,
        ..RigSimConfig::default()
    })?;
    let sessions = record_nodding(rig.paths(), runtime, dir);
    rig.stop()?;
    sessions
}

/// Records the rig at `paths` nodding at each of [`SCANNER_SPEEDS_DEG_PER_S`] for
/// [`SCANNER_SESSION_S`], into `dir`.
fn record_nodding(
    paths: &scanrig_sim::rig::RigPaths,
    runtime: &Path,
    dir: &Path,
) -> Result<Vec<PathBuf>, DemoError> {
    SCANNER_SPEEDS_DEG_PER_S
        .into_iter()
        .map(|speed| {
            let config = runtime.join(format!("scanner_{speed:.0}.toml"));
            let session = RigConfig {
                amplitude_deg: 40.0,
                speed_deg_per_s: speed,
                camera: false,
            };
            std::fs::write(&config, demo_config(paths, &session)).map_err(io(&config))?;
            let output = scanner_session_path(dir, speed);
            record::record(&RecordOptions {
                config,
                output: output.clone(),
                note: Some(format!(
                    "scanrig demo: a room's corner nodding at {speed:.0}°/s"
                )),
                duration: Some(Duration::from_secs_f64(SCANNER_SESSION_S)),
                sweeps: None,
                live: None,
                stop: None,
            })?;
            Ok(output)
        })
        .collect()
}

/// How one demo session drives the rig.
struct RigConfig {
    amplitude_deg: f64,
    speed_deg_per_s: f64,
    camera: bool,
}

impl RigConfig {
    /// The board session: nodding ±30° at 30°/s, the camera on.
    const TARGET: RigConfig = RigConfig {
        amplitude_deg: 30.0,
        speed_deg_per_s: 30.0,
        camera: true,
    };
}

/// Servo polls per second in every demo session, as the calibration guide asks of
/// calibration sessions: at 100 Hz the polls' unknown phase against the Maestro's 10 ms steps
/// put each sweep's board points ±1 mm off the board, by the sweep's direction (`docs/decisions.md`).
const POLL_HZ: f64 = 1000.0;

/// The recorder config for the rig's devices.
fn demo_config(paths: &scanrig_sim::rig::RigPaths, session: &RigConfig) -> String {
    let camera = paths.camera.as_ref().filter(|_| session.camera);
    format!(
        "# Written by scanrig demo for its private virtual rig.\n\
         [urg]\nport = {:?}\nclock_burst_samples = 10\nclock_burst_interval_s = 4.0\n\n\
         [servo]\nport = {:?}\nchannel = {}\npoll_hz = {:.1}\n\n\
         [sweep]\nmode = \"nodding\"\nstart_deg = -{amplitude:.1}\nend_deg = {amplitude:.1}\n\
         speed_deg_per_s = {:.1}\nstep_deg = 2.0\nsettle_s = 0.2\nscans_per_step = 4\n\n\
         [camera]\n{}\n\n\
         [output]\nreserve_mib = 64\n",
        paths.urg.display().to_string(),
        paths.maestro.display().to_string(),
        scanrig_sim::rig::TILT_CHANNEL,
        POLL_HZ,
        session.speed_deg_per_s,
        match camera {
            Some(path) => format!(
                "source = \"socket\"\npath = {:?}\nstorage = \"png\"",
                path.display().to_string()
            ),
            None => "source = \"none\"".into(),
        },
        amplitude = session.amplitude_deg,
    )
}
