//! `scanrig sim urg`: the URG emulator alone, on a pseudo-terminal behind the stable link
//! `<runtime dir>/urg` (or on TCP), until Ctrl-C or SIGTERM.

use std::net::{SocketAddr, ToSocketAddrs};
use std::process::ExitCode;
use std::sync::atomic::Ordering;
use std::time::Duration;

use anyhow::Context;
use serde::Serialize;

use scanrig_sim::pty::runtime_dir;
use scanrig_sim::scene::Scene;
use scanrig_sim::urg::serve::{DEFAULT_TCP_PORT, Endpoint, HostClock, serve_pty, serve_tcp};
use scanrig_sim::urg::{EmulatorConfig, Model, UrgEmulator};

/// `sim urg --json`: where the emulator listens (`path` or `tcp`).
#[derive(Serialize)]
struct UrgEmulatorStarted {
    device: &'static str,
    model: &'static str,
    #[serde(skip_serializing_if = "Option::is_none")]
    path: Option<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    tcp: Option<String>,
}

/// `sim maestro --json`: where the emulator listens.
#[derive(Serialize)]
struct MaestroEmulatorStarted {
    path: String,
}

/// `sim --json` at exit: what the emulators sent.
#[derive(Serialize)]
struct RigStopped {
    urg: UrgCounters,
    maestro: scanrig_sim::maestro::Counters,
}

#[derive(Serialize)]
struct UrgCounters {
    requests: u64,
    replies: u64,
    scans: u64,
    bytes: u64,
    unplugs: u64,
}

pub fn run_urg(tcp: Option<&str>, profile: &str, json: bool) -> anyhow::Result<ExitCode> {
    let model: Model = profile.parse()?;
    let stop = super::stop_on_signals()?;

    let clock: HostClock = std::sync::Arc::new(scanrig_core::clock::HostClock::start());
    let config = EmulatorConfig {
        model,
        ..EmulatorConfig::default()
    };
    let emulator = UrgEmulator::in_room(config, clock.now_ns())?;
    let runner = match tcp {
        Some(addr) => serve_tcp(emulator, clock, tcp_addr(addr)?)?,
        None => serve_pty(emulator, clock, Some(&runtime_dir().join("urg")))?,
    };
    let endpoint = runner.endpoint();
    if json {
        let (path, tcp) = match &endpoint {
            Endpoint::Pty(path) => (Some(path.display().to_string()), None),
            Endpoint::Tcp(addr) => (None, Some(addr.to_string())),
        };
        let started = UrgEmulatorStarted {
            device: "urg",
            model: model.name(),
            path,
            tcp,
        };
        println!("{}", serde_json::to_string(&started)?);
    } else {
        println!("URG emulator ({model}) on {endpoint}");
    }
    while !stop.load(Ordering::Acquire) {
        std::thread::sleep(Duration::from_millis(50));
    }
    let counters = runner.stop()?;
    eprintln!(
        "URG emulator stopped: {} requests, {} replies, {} scans, {} bytes",
        counters.requests, counters.replies, counters.scans, counters.bytes
    );
    Ok(ExitCode::SUCCESS)
}

/// `HOST:PORT`, or `HOST` for the Ethernet URGs' port 10940.
fn tcp_addr(text: &str) -> anyhow::Result<SocketAddr> {
    let with_port = if text
        .rsplit_once(':')
        .is_some_and(|(_, p)| p.parse::<u16>().is_ok())
    {
        text.to_string()
    } else {
        format!("{text}:{DEFAULT_TCP_PORT}")
    };
    with_port
        .to_socket_addrs()
        .with_context(|| format!("--tcp {text}: not a HOST:PORT address"))?
        .next()
        .with_context(|| format!("--tcp {text}: resolves to no address"))
}

/// `scanrig sim`: the whole virtual rig until Ctrl-C or SIGTERM.
pub fn run_rig(args: &super::args::SimArgs) -> anyhow::Result<ExitCode> {
    use scanrig_sim::rig::{RigSimConfig, VirtualRig};
    let stop = super::stop_on_signals()?;
    let unplugs = args
        .unplug
        .iter()
        .map(|u| parse_unplug(u))
        .collect::<anyhow::Result<Vec<_>>>()?;
    let mut config = RigSimConfig {
        seed: args.seed,
        ideal: args.ideal,
        ..RigSimConfig::default()
    };
    if let Some(arg) = &args.scene {
        config.scene = scene_arg(arg)?;
    }
    if args.faults {
        config.urg_faults = scanrig_sim::urg::FaultConfig {
            seed: args.seed,
            flip_byte_probability: 1e-5,
            drop_byte_probability: 1e-5,
            delay_probability: 0.02,
            max_delay_ns: 5_000_000,
            garbage_probability: 0.01,
            max_garbage_len: 32,
            ..scanrig_sim::urg::FaultConfig::default()
        };
    }
    let scene = config.scene.clone();
    let rig = VirtualRig::start(config)?;
    if let Some(dir) = &args.truth {
        rig.truth().export(&scene, 0.0, dir)?;
    }
    if args.json {
        println!("{}", serde_json::to_string(rig.paths())?);
    } else {
        println!("virtual rig running (Ctrl-C stops it):");
        println!("  urg      {}", rig.paths().urg.display());
        println!("  maestro  {}", rig.paths().maestro.display());
        if let Some(camera) = &rig.paths().camera {
            println!("  camera   {}", camera.display());
        }
        println!("record it with: scanrig record -c tools/rig.sim.toml -o recordings/sim.mcap");
    }
    let started = std::time::Instant::now();
    let mut pending = unplugs;
    while !stop.load(Ordering::Acquire) {
        std::thread::sleep(Duration::from_millis(20));
        let elapsed = started.elapsed();
        pending.retain(|(device, at, down)| {
            if elapsed < *at {
                return true;
            }
            match device.as_str() {
                "urg" => rig.urg().unplug_for(*down),
                _ => {
                    rig.maestro().unplug();
                    std::thread::sleep(*down);
                    let _ = rig.maestro().replug();
                }
            }
            false
        });
    }
    let urg = rig.urg().counters();
    let maestro = rig.maestro().emulator().counters();
    rig.stop()?;
    if args.json {
        let stopped = RigStopped {
            urg: UrgCounters {
                requests: urg.requests,
                replies: urg.replies,
                scans: urg.scans,
                bytes: urg.bytes,
                unplugs: urg.unplugs,
            },
            maestro,
        };
        println!("{}", serde_json::to_string(&stopped)?);
    } else {
        eprintln!(
            "virtual rig stopped: URG sent {} scans in {} replies",
            urg.scans, urg.replies
        );
    }
    Ok(ExitCode::SUCCESS)
}

fn parse_unplug(text: &str) -> anyhow::Result<(String, Duration, Duration)> {
    let parts: Vec<&str> = text.split(':').collect();
    let [device, at, down] = parts.as_slice() else {
        anyhow::bail!("--unplug {text}: expected DEVICE:AT:FOR, e.g. urg:10:2");
    };
    anyhow::ensure!(
        matches!(*device, "urg" | "maestro"),
        "--unplug {text}: the device is urg or maestro"
    );
    let seconds = |s: &str| -> anyhow::Result<Duration> {
        let v: f64 = s
            .parse()
            .with_context(|| format!("--unplug {text}: {s} is not a number of seconds"))?;
        anyhow::ensure!(
            v >= 0.0 && v.is_finite(),
            "--unplug {text}: {s} must be a positive number of seconds"
        );
        Ok(Duration::from_secs_f64(v))
    };
    Ok(((*device).to_string(), seconds(at)?, seconds(down)?))
}

/// `scanrig sim maestro`: the servo controller emulator alone (an HS-422 on channel 0) on a
/// pseudo-terminal behind `<runtime dir>/maestro`, until Ctrl-C or SIGTERM.
pub fn run_maestro(json: bool) -> anyhow::Result<ExitCode> {
    use scanrig_sim::maestro::{MaestroConfig, MaestroEmulator, MaestroRunner};
    use scanrig_sim::servo::{ServoModel, ServoParams};
    let stop = super::stop_on_signals()?;
    let mut emulator = MaestroEmulator::new(MaestroConfig::default())?;
    emulator.attach_servo(0, ServoModel::new(ServoParams::hs422())?)?;
    let link = runtime_dir().join("maestro");
    let runner = MaestroRunner::spawn(emulator, Some(&link), std::time::Instant::now())
        .with_context(|| format!("serving the Maestro emulator at {}", link.display()))?;
    if json {
        let started = MaestroEmulatorStarted {
            path: link.display().to_string(),
        };
        println!("{}", serde_json::to_string(&started)?);
    } else {
        println!(
            "Maestro emulator (6 channels, HS-422 on channel 0) on {}",
            link.display()
        );
    }
    while !stop.load(Ordering::Acquire) {
        std::thread::sleep(Duration::from_millis(50));
    }
    let counters = runner.emulator().counters();
    runner.stop()?;
    eprintln!("Maestro emulator stopped: {counters:?}");
    Ok(ExitCode::SUCCESS)
}

/// `--scene`: a built-in scene's name, else a scene file.
fn scene_arg(arg: &std::path::Path) -> anyhow::Result<Scene> {
    if let Some(scene) = arg.to_str().and_then(Scene::builtin) {
        return Ok(scene);
    }
    if !arg.exists() {
        anyhow::bail!(
            "--scene {}: neither a built-in scene (calibration-area, room-corner) nor a file",
            arg.display()
        );
    }
    Ok(Scene::load(arg)?)
}

/// `scanrig sim snapshot [--out DIR]`: one rendered frame and one sweep of the scene.
pub fn run_snapshot(
    args: &super::args::SimArgs,
    out: &std::path::Path,
) -> anyhow::Result<ExitCode> {
    let mut config = scanrig_sim::rig::RigSimConfig {
        seed: args.seed,
        ideal: args.ideal,
        ..Default::default()
    };
    if let Some(arg) = &args.scene {
        config.scene = scene_arg(arg)?;
    }
    let snapshot = crate::snapshot::snapshot(&config, out)?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&snapshot)?);
        return Ok(ExitCode::SUCCESS);
    }
    println!(
        "{}: the camera's view (752×480, through the true lens)",
        snapshot.frame.display()
    );
    println!(
        "{}: one sweep, {} points (open with CloudCompare or Open3D)",
        snapshot.sweep.display(),
        snapshot.points
    );
    Ok(ExitCode::SUCCESS)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tcp_addresses() {
        assert_eq!(
            tcp_addr("127.0.0.1:5000").expect("valid"),
            "127.0.0.1:5000".parse::<SocketAddr>().expect("addr")
        );
        assert_eq!(
            tcp_addr("127.0.0.1").expect("valid").port(),
            DEFAULT_TCP_PORT
        );
        assert!(tcp_addr("no such host name.invalid:1").is_err());
    }
}
