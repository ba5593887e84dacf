//! `scanrig demo`: the pipeline on the virtual rig, into `recordings/demo/`.
//!
//! It starts the whole virtual rig in a private runtime folder (so it never disturbs a
//! `scanrig sim` already running), records a few sweeps through the real recorder into
//! `raw.mcap`, writes the rig's ground-truth calibration beside it, processes the recording
//! into the outputs of `scanrig process` in the same folder, and measures them against the
//! ground truth ([`accuracy`]).

pub mod accuracy;
pub mod calibrate;

use std::path::{Path, PathBuf};
use std::time::Duration;

use crate::pipeline::inspect::{Inspection, inspect};
use crate::pipeline::process::{self, ProcessOptions, ProcessReport};
use crate::record::{self, RecordOptions, RecordingSummary};
use crate::sim::rig::{RigSimConfig, VirtualRig};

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
    Rig(#[from] crate::sim::rig::RigSimError),
    #[error(transparent)]
    Record(#[from] record::RecordError),
    #[error(transparent)]
    Log(#[from] crate::log::LogError),
    #[error("writing the ground-truth calibration: {0}")]
    Calibration(#[from] crate::rig::Error),
    #[error("processing the recording: {0}")]
    Process(#[from] process::ProcessError),
    #[error("calibrating from the recording: {0}")]
    Calibrate(#[from] calibrate::DemoCalibrationError),
}

/// Seconds the demo records: the checkerboard's whole schedule and a second more.
pub fn record_seconds(scene: &crate::sim::scene::Scene) -> f64 {
    scene.schedule.as_ref().map_or(10.0, |s| s.end_s()) + 1.0
}

/// Runs the demo into `dir` (replacing an earlier demo's files there).
pub fn run(dir: &Path) -> Result<DemoReport, DemoError> {
    let io = |path: &Path| {
        let path = path.to_path_buf();
        move |source| DemoError::Io { path, source }
    };
    std::fs::create_dir_all(dir).map_err(io(dir))?;
    let raw = dir.join("raw.mcap");
    let calibration = dir.join("calibration.toml");
    let ground_truth = dir.join("ground_truth.toml");
    let outputs = process::OutputPaths::new(dir, true, true);
    // The demo owns these files: an earlier demo's are replaced (`process` itself never
    // overwrites anything).
    let old_files = [&raw, &calibration, &ground_truth, &outputs.processed]
        .into_iter()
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
        ..RigSimConfig::default()
    };
    let rig = VirtualRig::start(rig_config)?;
    rig.truth().calibration().save(&ground_truth)?;
    let config = runtime.path().join("rig.toml");
    std::fs::write(&config, demo_config(rig.paths())).map_err(io(&config))?;
    let options = RecordOptions {
        config,
        output: raw.clone(),
        note: Some("scanrig demo on the virtual rig".into()),
        duration: Some(Duration::from_secs_f64(record_seconds(&scene))),
        sweeps: None,
        status_line: false,
        live: None,
        stop: None,
    };
    let recording = record::record(&options);
    let epoch_host_ns = rig.epoch_host_ns();
    let truth = rig.truth().calibration();
    rig.stop()?;
    let recording = recording?;
    let inspection = inspect(&raw)?;
    let input = crate::rig::InputFile::from_path(&raw)?;
    let calibrated = calibrate::calibrate(
        &crate::log::LogReader::open(&[&raw])?,
        &scene,
        &truth,
        input,
    )?;
    calibrated.calibration.save(&calibration)?;

    let mut process_options =
        ProcessOptions::new(vec![raw.clone()], calibration.clone(), dir.into());
    process_options.pcd = true;
    process_options.depth_png = true;
    let processing = process::process(&process_options)?;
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

/// The recorder config for the rig's devices.
fn demo_config(paths: &crate::sim::rig::RigPaths) -> String {
    format!(
        "# Written by scanrig demo for its private virtual rig.\n\
         [urg]\nport = {:?}\nclock_burst_samples = 10\nclock_burst_interval_s = 4.0\n\n\
         [servo]\nport = {:?}\nchannel = {}\npoll_hz = 100.0\n\n\
         [sweep]\nmode = \"nodding\"\nstart_deg = -30.0\nend_deg = 30.0\nspeed_deg_per_s = 30.0\n\
         step_deg = 2.0\nsettle_s = 0.2\nscans_per_step = 4\n\n\
         [camera]\nsource = \"{}\"\npath = {:?}\nstorage = \"png\"\n\n\
         [output]\nreserve_mib = 64\n",
        paths.urg.display().to_string(),
        paths.maestro.display().to_string(),
        crate::sim::rig::TILT_CHANNEL,
        if paths.camera.is_some() {
            "socket"
        } else {
            "none"
        },
        paths
            .camera
            .as_ref()
            .map(|p| p.display().to_string())
            .unwrap_or_default(),
    )
}
