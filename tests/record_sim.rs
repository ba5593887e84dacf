//! The recorder end to end on the virtual rig: `scanrig sim` + `scanrig record -c
//! tools/rig.sim.toml`, then the recording checked against what the emulators say they sent;
//! crash safety under SIGKILL; devices unplugged and replugged; garbage on the line; a full disk.

mod common;

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, SystemTime, UNIX_EPOCH};

use common::*;
use scanrig_log::msg::scanrig_msgs::ScipFrame;
use scanrig_log::{Filter, LogReader};

const BIN: &str = env!("CARGO_BIN_EXE_scanrig");

/// `scanrig sim --json` in its own runtime folder; stdout's first line holds the paths.
struct Sim {
    child: Child,
    runtime: tempfile::TempDir,
    stdout: BufReader<std::process::ChildStdout>,
}

impl Sim {
    fn start(extra: &[&str]) -> Sim {
        let runtime = tempfile::tempdir().unwrap();
        let mut child = Command::new(BIN)
            .args(["sim", "--json"])
            .args(extra)
            .env("XDG_RUNTIME_DIR", runtime.path())
            .stdout(Stdio::piped())
            .spawn()
            .unwrap();
        let mut stdout = BufReader::new(child.stdout.take().unwrap());
        let mut line = String::new();
        stdout.read_line(&mut line).unwrap();
        let paths: serde_json::Value = serde_json::from_str(&line).expect("sim prints its paths");
        assert!(Path::new(paths["urg"].as_str().unwrap()).exists());
        Sim {
            child,
            runtime,
            stdout,
        }
    }

    /// Stops the rig; returns what its emulators sent.
    fn stop(mut self) -> serde_json::Value {
        let pid = self.child.id().to_string();
        assert!(
            Command::new("kill")
                .args(["-TERM", &pid])
                .status()
                .unwrap()
                .success()
        );
        let mut line = String::new();
        self.stdout.read_line(&mut line).unwrap();
        assert!(self.child.wait().unwrap().success());
        serde_json::from_str(&line).expect("sim prints its counters at exit")
    }

    fn record(&self, config: &Path, out: &Path, seconds: f64) -> std::process::Output {
        Command::new(BIN)
            .args([
                "record",
                "-c",
                config.to_str().unwrap(),
                "-o",
                out.to_str().unwrap(),
            ])
            .args(["--duration", &seconds.to_string(), "--note", "test"])
            .env("XDG_RUNTIME_DIR", self.runtime.path())
            .output()
            .unwrap()
    }

    fn spawn_record(&self, config: &Path, out: &Path) -> Child {
        Command::new(BIN)
            .args([
                "record",
                "-c",
                config.to_str().unwrap(),
                "-o",
                out.to_str().unwrap(),
            ])
            .env("XDG_RUNTIME_DIR", self.runtime.path())
            .stderr(Stdio::null())
            .spawn()
            .unwrap()
    }
}

fn sim_config() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tools/rig.sim.toml")
}

/// `tools/rig.sim.toml` with `edit` applied, written into `dir`.
fn edited_config(dir: &Path, edit: impl Fn(String) -> String) -> PathBuf {
    let path = dir.join("rig.toml");
    std::fs::write(&path, edit(std::fs::read_to_string(sim_config()).unwrap())).unwrap();
    path
}

fn scip_frames(path: &Path) -> Vec<(u64, ScipFrame)> {
    let reader = LogReader::open(&[path]).unwrap();
    reader.read_topic::<ScipFrame>("/urg/scip").unwrap()
}

fn count(path: &Path, topic: &str) -> usize {
    LogReader::open(&[path])
        .unwrap()
        .messages(&Filter::topics([topic]))
        .count()
}

fn is_scan(frame: &ScipFrame) -> bool {
    frame.data.starts_with(b"MD") && frame.data.windows(4).any(|w| w == b"\n99b")
}

/// A typo in a choice stops `scanrig record` before it touches a device or the output, and
/// says where the typo is and what would have been accepted.
#[test]
fn an_unknown_choice_in_the_config_is_refused_with_its_line() {
    let dir = tempfile::tempdir().unwrap();
    let config = edited_config(dir.path(), |c| {
        c.replace("storage = \"png\"", "storage = \"gif\"")
    });
    let text = std::fs::read_to_string(&config).unwrap();
    let line = 1 + text
        .lines()
        .position(|l| l.starts_with("storage = "))
        .unwrap();
    let out = dir.path().join("never.mcap");
    let result = Command::new(BIN)
        .args(["record", "-c", config.to_str().unwrap()])
        .args(["-o", out.to_str().unwrap()])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&result.stderr);
    assert!(!result.status.success(), "{stderr}");
    let expected = format!(
        "{}: line {line}: camera.storage: unknown variant `gif`, expected one of `raw`, `png`, `jpeg`",
        config.display()
    );
    assert!(stderr.contains(&expected), "{stderr}");
    assert!(!out.exists());
}

#[test]
fn a_minute_on_the_virtual_rig_matches_what_the_emulators_sent() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("minute.mcap");
    let sim = Sim::start(&[]);
    let result = sim.record(&sim_config(), &out, 60.0);
    let sent = sim.stop();
    assert!(
        result.status.success(),
        "{}",
        String::from_utf8_lossy(&result.stderr)
    );

    let frames = scip_frames(&out);
    let sequences: Vec<u64> = frames.iter().map(|(_, f)| f.sequence).collect();
    assert_eq!(
        sequences,
        (0..frames.len() as u64).collect::<Vec<_>>(),
        "every reply once, in order"
    );
    let scans = frames.iter().filter(|(_, f)| is_scan(f)).count() as u64;
    assert_eq!(
        scans,
        sent["urg"]["scans"].as_u64().unwrap(),
        "every scan the emulator sent"
    );
    assert_eq!(
        frames.len() as u64,
        sent["urg"]["replies"].as_u64().unwrap(),
        "every reply"
    );
    assert_eq!(count(&out, "/urg/scan") as u64, scans);

    let info = scanrig_log::info(&out).unwrap();
    let rate = |topic: &str| {
        info.topics
            .iter()
            .find(|t| t.topic == topic)
            .map_or(0.0, |t| t.rate_hz)
    };
    assert!(
        (rate("/urg/scan") - 40.0).abs() < 1.0,
        "{}",
        rate("/urg/scan")
    );
    assert!(rate("/servo/state") >= 50.0, "{}", rate("/servo/state"));
    assert!(
        info.topics
            .iter()
            .any(|t| t.topic == "/rig/sweep" && t.count >= 40),
        "30 sweeps a minute, start and end"
    );
    assert!(info.complete && info.drops.is_empty());
    let clock = scanrig::jobs::inspect(&out)
        .unwrap()
        .clock
        .expect("clock samples");
    assert!(clock.bursts >= 2, "a burst at start and every 30 s");

    if let Some(python) = python() {
        let listing = run_python_tool(&python, "count_rosbags.py", &[&out]);
        assert_eq!(
            listing.trim(),
            format!("{} {}", out.display(), info.messages)
        );
    }
}

#[test]
fn a_killed_recorder_loses_at_most_its_last_second() {
    let dir = tempfile::tempdir().unwrap();
    let sim = Sim::start(&[]);
    for (trial, after_ms) in [2300u64, 3700, 5100].into_iter().enumerate() {
        let out = dir.path().join(format!("killed_{trial}.mcap"));
        let mut recorder = sim.spawn_record(&sim_config(), &out);
        std::thread::sleep(Duration::from_millis(after_ms));
        let killed_ns = SystemTime::now()
            .duration_since(UNIX_EPOCH)
            .unwrap()
            .as_nanos() as u64;
        recorder.kill().unwrap(); // SIGKILL: no chance to finish the file
        recorder.wait().unwrap();
        let recovered = dir.path().join(format!("recovered_{trial}.mcap"));
        let result = scanrig(&[
            "recover",
            out.to_str().unwrap(),
            "-o",
            recovered.to_str().unwrap(),
        ]);
        assert!(matches!(result.status.code(), Some(0 | 3)), "{result:?}");
        let frames = scip_frames(&recovered);
        let sequences: Vec<u64> = frames.iter().map(|(_, f)| f.sequence).collect();
        assert_eq!(
            sequences,
            (0..frames.len() as u64).collect::<Vec<_>>(),
            "trial {trial}: no hole"
        );
        let last_ns = frames.last().map_or(0, |(t, _)| *t);
        assert!(
            last_ns + 1_000_000_000 >= killed_ns,
            "trial {trial}: the last message kept is {} ms before the kill",
            (killed_ns - last_ns) / 1_000_000
        );
    }
    sim.stop();
}

#[test]
fn unplugged_devices_come_back_and_garbage_is_survived() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("faults.mcap");
    let sim = Sim::start(&[
        "--faults",
        "--unplug",
        "urg:3:1.5",
        "--unplug",
        "maestro:6:1.5",
    ]);
    let result = sim.record(&sim_config(), &out, 11.0);
    sim.stop();
    let text = String::from_utf8_lossy(&result.stdout);
    assert!(
        result.status.success(),
        "{text}\n{}",
        String::from_utf8_lossy(&result.stderr)
    );
    assert!(
        text.contains("GAP: urg absent") && text.contains("GAP: servo absent"),
        "{text}"
    );
    let info = scanrig_log::info(&out).unwrap();
    let gaps = info
        .metadata
        .iter()
        .find(|m| m.name == "scanrig.gaps")
        .expect("gaps are stored");
    assert!(gaps.entries.len() >= 2, "{gaps:?}");
    // Both devices recorded after their gap.
    let frames = scip_frames(&out);
    let last_scan = frames.iter().rev().find(|(_, f)| is_scan(f)).unwrap().0;
    assert!(
        last_scan >= info.end_ns.unwrap() - 500_000_000,
        "the laser recorded to the end"
    );
    let servo = info
        .topics
        .iter()
        .find(|t| t.topic == "/servo/state")
        .unwrap();
    assert!(
        servo.last_ns.unwrap() >= info.end_ns.unwrap() - 500_000_000,
        "the servo recorded to the end"
    );
    assert!(servo.largest_gap_s >= 1.0, "the servo's gap shows");
}

#[test]
fn a_full_disk_stops_the_recording_cleanly() {
    let mount = tempfile::tempdir().unwrap();
    let mounted = Command::new("mount")
        .args([
            "-t",
            "tmpfs",
            "-o",
            "size=32m",
            "tmpfs",
            mount.path().to_str().unwrap(),
        ])
        .status()
        .is_ok_and(|s| s.success());
    if !mounted {
        eprintln!("SKIPPED: cannot mount a tmpfs here (needs root)");
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let config = edited_config(dir.path(), |c| {
        c.replace("reserve_mib = 64", "reserve_mib = 1")
    });
    let out = mount.path().join("full.mcap");
    let sim = Sim::start(&[]);
    let result = sim.record(&config, &out, 120.0);
    sim.stop();
    let _ = Command::new("cp").arg(&out).arg(dir.path()).status();
    let _ = Command::new("umount").arg(mount.path()).status();
    let copy = dir.path().join("full.mcap");
    let stdout = String::from_utf8_lossy(&result.stdout);
    assert!(
        result.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&result.stderr)
    );
    assert!(stdout.contains("disk full"), "{stdout}");
    let info = scanrig_log::info(&copy).unwrap();
    assert!(info.complete, "the file was finished: {:?}", info.damage);
    assert!(
        info.duration_s < 100.0 && info.messages > 1000,
        "{} s, {} messages",
        info.duration_s,
        info.messages
    );
}

#[test]
fn a_camera_that_stalls_costs_only_its_frames() {
    use scanrig_devices::camera::socket::{Delivery, FrameServer};
    use scanrig_devices::camera::{Frame, PixelEncoding};
    let dir = tempfile::tempdir().unwrap();
    let socket = dir.path().join("stalling.sock");
    let mut server = FrameServer::bind(&socket).unwrap();
    let config = edited_config(dir.path(), |c| {
        c.replace(
            "path = \"sim:camera.sock\"",
            &format!("path = {:?}", socket.display().to_string()),
        )
        .replace("storage = \"png\"", "storage = \"raw\"")
    });
    let sim = Sim::start(&[]);
    let out = dir.path().join("stall.mcap");
    let recorder = sim.spawn_record(&config, &out);
    // Five frames, a 3 s stall with the connection open, five more.
    let feeder = std::thread::spawn(move || {
        let mut sent = 0;
        let mut sequence = 0;
        let clock = scanrig_core::clock::HostClock::start();
        let deadline = std::time::Instant::now() + Duration::from_secs(8);
        while sent < 10 && std::time::Instant::now() < deadline {
            if sent == 5 {
                std::thread::sleep(Duration::from_secs(3));
            }
            let frame = Frame {
                width: 64,
                height: 48,
                encoding: PixelEncoding::Rgb8,
                step: 64 * 3,
                data: vec![sequence as u8; 64 * 48 * 3],
                capture_stamp_ns: clock.now_ns(),
                device_stamp_ns: None,
                sequence,
            };
            sequence += 1;
            if server.send(&frame).unwrap() == Delivery::Sent {
                sent += 1;
            }
            std::thread::sleep(Duration::from_millis(100));
        }
        sent
    });
    let sent = feeder.join().unwrap();
    std::thread::sleep(Duration::from_millis(500));
    let pid = recorder.id().to_string();
    assert!(
        Command::new("kill")
            .args(["-TERM", &pid])
            .status()
            .unwrap()
            .success()
    );
    let mut recorder = recorder;
    assert!(recorder.wait().unwrap().success());
    sim.stop();
    assert_eq!(sent, 10);
    assert_eq!(
        count(&out, "/camera/image_raw"),
        10,
        "every frame sent was recorded"
    );
    let info = scanrig_log::info(&out).unwrap();
    let topic = |name: &str| {
        info.topics
            .iter()
            .find(|t| t.topic == name)
            .unwrap()
            .clone()
    };
    assert!(
        topic("/camera/image_raw").largest_gap_s >= 2.5,
        "the stall shows in the camera topic"
    );
    assert!(
        topic("/urg/scan").largest_gap_s < 0.2,
        "the laser kept recording through the stall"
    );
    assert!(
        topic("/servo/state").largest_gap_s < 0.2,
        "so did the servo"
    );
}

#[cfg(feature = "rerun")]
#[test]
fn the_live_view_shows_the_recording_in_rerun() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("live.mcap");
    let rrd = dir.path().join("live.rrd");
    let sim = Sim::start(&[]);
    let result = Command::new(BIN)
        .args([
            "record",
            "-c",
            sim_config().to_str().unwrap(),
            "-o",
            out.to_str().unwrap(),
        ])
        .args(["--duration", "3", "--live", rrd.to_str().unwrap()])
        .env("XDG_RUNTIME_DIR", sim.runtime.path())
        .output()
        .unwrap();
    sim.stop();
    assert!(
        result.status.success(),
        "{}",
        String::from_utf8_lossy(&result.stderr)
    );
    assert!(
        std::fs::metadata(&rrd).unwrap().len() > 10_000,
        "scans and frames were logged"
    );
    if let Some(python) = python() {
        let report = run_python_tool(&python, "check_rrd.py", &[&rrd]);
        assert!(!report.is_empty());
    }
}
