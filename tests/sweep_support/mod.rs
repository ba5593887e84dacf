//! Shared by the sweep tests and bench: a session recorded in-process on the virtual rig, the
//! raw scans it holds, and the distance of reconstructed points to the scene's surfaces.
#![allow(dead_code)] // each test binary uses a different subset

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::time::Duration;

use scanrig::record::{RecordOptions, record};
use scanrig_core::rig::Calibration;
use scanrig_log::msg::RosMessage;
use scanrig_log::msg::scanrig_msgs::{ClockSample, ScipFrame, ServoState, SweepEvent};
use scanrig_log::{LogWriter, MessageTimes, WriterOptions};
use scanrig_sim::rig::{RigSimConfig, TrueRig, VirtualRig};
use scanrig_sim::scene::{CompiledScene, Scene};
use scanrig_sweep::{Reconstruction, Sweep};
use scanrig_urg::scip::Reply;

/// How to record.
#[derive(Debug, Clone)]
pub struct SessionConfig {
    pub ideal: bool,
    pub seconds: f64,
    /// `[servo] poll_hz`.
    pub poll_hz: f64,
    /// Replaces the `[sweep]` table of `tools/rig.sim.toml` when given (its body).
    pub sweep: Option<String>,
    /// The scene (still); `None`: the default scene with its checkerboard parked.
    pub scene: Option<Scene>,
}

/// A recording and what the simulator knew while making it.
pub struct Session {
    pub dir: tempfile::TempDir,
    pub path: PathBuf,
    pub truth: TrueRig,
    /// The scene (still: the checkerboard stays parked), ready for distance queries.
    pub scene: CompiledScene,
}

impl Session {
    /// The truth as a calibration. An ideal rig's servo has no lag and no deadband: the
    /// calibration says so whatever `truth` holds.
    pub fn calibration(&self, ideal: bool) -> Calibration {
        let mut calibration = self.truth.calibration();
        if ideal {
            calibration.scanner.servo_lag_s = 0.0;
            calibration.scanner.servo_deadband_us = 0.0;
        }
        calibration
    }
}

/// Records `config.seconds` of the virtual rig through the real recorder, in-process.
///
/// One session at a time per test binary: the rig and the recorder run in real time (1 kHz
/// servo polls in the ideal tests), and two of them competing for two cores delay polls and
/// commands enough to misplace a servo step (seen: a point 55 mm off in an ideal
/// step-and-scan session while another session recorded beside it).
pub fn record_session(config: &SessionConfig) -> Session {
    static ONE_AT_A_TIME: std::sync::Mutex<()> = std::sync::Mutex::new(());
    let _turn = ONE_AT_A_TIME
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner);
    let dir = tempfile::tempdir().expect("temp dir");
    let scene = config.scene.clone().unwrap_or_else(|| Scene {
        schedule: None,
        ..Scene::calibration_area()
    });
    let rig = VirtualRig::start(RigSimConfig {
        scene: scene.clone(),
        ideal: config.ideal,
        dir: dir.path().to_path_buf(),
        ..RigSimConfig::default()
    })
    .expect("the virtual rig starts");
    let template =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("tools/rig.sim.toml"))
            .expect("tools/rig.sim.toml");
    let mut text = template
        .replace("\"sim:urg\"", &format!("{:?}", rig.paths().urg))
        .replace("\"sim:maestro\"", &format!("{:?}", rig.paths().maestro))
        .replace(
            "poll_hz = 100.0",
            &format!("poll_hz = {:.1}", config.poll_hz),
        )
        // A TM1 burst at every sweep rather than every 30 s: a 9 s session with one burst
        // leaves the clock's drift to the scan arrivals alone, which a loaded test machine
        // delays unevenly (once seen: the period 160 ppm off, points near a step 14 mm off).
        .replace(
            "clock_burst_interval_s = 30.0",
            "clock_burst_interval_s = 2.0",
        );
    if let Some(sweep) = &config.sweep {
        let start = text.find("[sweep]").expect("a [sweep] table");
        let end = text[start..]
            .find("\n[")
            .map_or(text.len(), |e| start + e + 1);
        text.replace_range(start..end, &format!("[sweep]\n{sweep}\n"));
    }
    let config_path = dir.path().join("rig.toml");
    std::fs::write(&config_path, text).expect("config written");
    let path = dir.path().join("session.mcap");
    let summary = record(&RecordOptions {
        config: config_path,
        output: path.clone(),
        duration: Some(Duration::from_secs_f64(config.seconds)),
        ..RecordOptions::default()
    })
    .expect("the recorder records");
    assert_eq!(summary.dropped, 0, "{summary:?}");
    let truth = rig.truth().clone();
    rig.stop().expect("the rig stops");
    Session {
        dir,
        path,
        truth,
        scene: scene.compile_at(0.0).expect("valid scene"),
    }
}

/// The raw range values of every recorded scan, by `/urg/scip` sequence number.
pub fn raw_scans(path: &Path) -> HashMap<u64, Vec<u32>> {
    let reader = scanrig_log::LogReader::open(&[path]).expect("readable");
    reader
        .read_topic::<ScipFrame>("/urg/scip")
        .expect("frames")
        .into_iter()
        .filter_map(|(_, f)| {
            let reply = Reply::parse(&f.data).ok()?;
            Some((f.sequence, reply.scan()?.ranges.clone()))
        })
        .collect()
}

/// One reconstructed point with what the test needs to judge it.
#[derive(Debug, Clone, Copy)]
pub struct Judged {
    pub point_m: [f32; 3],
    /// The range the sensor reported for it, m.
    pub range_m: f64,
    /// Distance to the nearest surface of the scene, m.
    pub distance_m: f64,
}

/// Every point of `reconstruction` with its reported range and distance to the scene.
pub fn judge(
    reconstruction: &Reconstruction,
    raw: &HashMap<u64, Vec<u32>>,
    scene: &CompiledScene,
) -> Vec<Judged> {
    let mut out = Vec::new();
    for sweep in &reconstruction.sweeps {
        let cloud = &sweep.cloud;
        for (row, sequence) in sweep.frame_sequences.iter().enumerate() {
            for (column, &range_mm) in raw[sequence].iter().enumerate() {
                let Some(p) = cloud.point(row, column) else {
                    continue;
                };
                let p64 = p.map(f64::from);
                let (_, distance_m) = scene.closest_surface(p64).expect("a scene");
                out.push(Judged {
                    point_m: p,
                    range_m: f64::from(range_mm) / 1000.0,
                    distance_m,
                });
            }
        }
    }
    out
}

/// Whether two sweeps are the same bit for bit (NaN cells included, which `==` never finds
/// equal); on a difference, says where.
pub fn same_sweep(a: &Sweep, b: &Sweep) -> Result<(), String> {
    let bits =
        |v: &[[f32; 3]]| -> Vec<[u32; 3]> { v.iter().map(|p| p.map(f32::to_bits)).collect() };
    let scalar_bits = |v: &[f32]| -> Vec<u32> { v.iter().map(|x| x.to_bits()).collect() };
    let (ca, cb) = (&a.cloud, &b.cloud);
    let checks = [
        ("index", ca.index == cb.index),
        (
            "width",
            ca.width == cb.width && ca.first_step == cb.first_step,
        ),
        ("stamps", ca.scan_stamps_ns == cb.scan_stamps_ns),
        ("points", bits(&ca.points_m) == bits(&cb.points_m)),
        ("times", scalar_bits(&ca.time_s) == scalar_bits(&cb.time_s)),
        (
            "intensity",
            ca.intensity.as_deref().map(scalar_bits) == cb.intensity.as_deref().map(scalar_bits),
        ),
        ("complete", a.complete == b.complete),
        ("frames", a.frame_sequences == b.frame_sequences),
        ("counts", a.counts == b.counts),
    ];
    match checks.iter().find(|(_, same)| !same) {
        Some((what, _)) => Err(format!("sweep {}: {what} differ", ca.index)),
        None => Ok(()),
    }
}

/// Copies the messages of `topic` that `keep` accepts (decoded as `T`) from `from` into
/// `writer`, with their log times.
pub fn copy_topic<T: RosMessage>(
    from: &Path,
    writer: &LogWriter,
    topic: &str,
    keep: impl Fn(&T) -> bool,
) {
    let reader = scanrig_log::LogReader::open(&[from]).expect("readable");
    let messages = reader.read_topic::<T>(topic).expect("decodes");
    let channel = writer.add_channel::<T>(topic).expect("channel");
    for (log_time_ns, message) in messages.into_iter().filter(|(_, m)| keep(m)) {
        let times = MessageTimes {
            log_time_ns,
            publish_time_ns: log_time_ns,
        };
        writer.write(channel, times, &message).expect("written");
    }
}

/// Which topics of a session to copy into a derived recording.
#[derive(Debug, Clone, Copy)]
pub struct Keep {
    pub scip: bool,
    /// Copy the PP reply among the `/urg/scip` frames.
    pub pp_reply: bool,
    pub clock: bool,
    pub servo: bool,
    pub sweep_events: bool,
}

impl Keep {
    pub const ALL: Keep = Keep {
        scip: true,
        pp_reply: true,
        clock: true,
        servo: true,
        sweep_events: true,
    };
}

/// A copy of the session's replay topics, without what `keep` leaves out (and without any
/// metadata record: the sensor's PP is then only in a PP reply).
pub fn derived(session: &Session, name: &str, keep: Keep) -> PathBuf {
    let path = session.dir.path().join(format!("{name}.mcap"));
    let writer = LogWriter::create(&path, WriterOptions::default()).expect("created");
    let from = &session.path;
    if keep.scip {
        copy_topic::<ScipFrame>(from, &writer, "/urg/scip", |f| {
            keep.pp_reply || !f.data.starts_with(b"PP")
        });
    }
    if keep.clock {
        copy_topic::<ClockSample>(from, &writer, "/urg/clock", |_| true);
    }
    if keep.servo {
        copy_topic::<ServoState>(from, &writer, "/servo/state", |_| true);
    }
    if keep.sweep_events {
        copy_topic::<SweepEvent>(from, &writer, "/rig/sweep", |_| true);
    }
    writer.finish().expect("finished");
    path
}
