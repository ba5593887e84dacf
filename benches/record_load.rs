//! The recorder under twice the rig's real rates, against a bare `mcap` writer of the same
//! data in the same run: `cargo bench --no-default-features --bench record_load`.
//!
//! The virtual rig runs with the URG's period halved (12.5 ms) and its camera at 2 × 60 fps,
//! 752×480 rgb8 (the renderer reuses the static scene's frame and adds fresh noise); the real
//! `scanrig record` binary records it raw for `SECONDS`. Reported: what was dropped per topic
//! (the target is nothing), the recorder's CPU use, and its write throughput; then the same
//! messages, read back, are written again by a bare `mcap::Writer` with the same options
//! (uncompressed chunks: zstd cannot keep up with 130 MB/s of noisy raw pixels on this
//! machine), and the time that takes is the baseline.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::process::Command;
use std::time::{Duration, Instant};

use scanrig_log::{Filter, LogReader};
use scanrig_sim::rig::{RigSimConfig, TrueRig, VirtualRig};

const SECONDS: f64 = 6.0;

fn main() {
    // `cargo bench` passes `--bench`; nothing to parse.
    let dir = tempfile::tempdir().unwrap();
    let truth = TrueRig {
        scan_period_ms: 12.5 * (1.0 + 3e-4),
        ..TrueRig::default()
    };
    let rig = VirtualRig::start(RigSimConfig {
        truth,
        camera_rate_hz: 120.0,
        dir: dir.path().to_path_buf(),
        ..RigSimConfig::default()
    })
    .unwrap();
    let paths = rig.paths().clone();
    let config = dir.path().join("rig.toml");
    std::fs::write(
        &config,
        format!(
            "[urg]\nport = {:?}\n[servo]\nport = {:?}\n[camera]\nsource = \"socket\"\npath = {:?}\nstorage = \"raw\"\nqueue_frames = 16\n[output]\ncompression = \"none\"\n",
            paths.urg.display().to_string(),
            paths.maestro.display().to_string(),
            paths.camera.as_ref().unwrap().display().to_string(),
        ),
    )
    .unwrap();
    let out = dir.path().join("load.mcap");
    let usage_before = children_cpu();
    let started = Instant::now();
    let status = Command::new(env!("CARGO_BIN_EXE_scanrig"))
        .args([
            "record",
            "-c",
            config.to_str().unwrap(),
            "-o",
            out.to_str().unwrap(),
        ])
        .args(["--duration", &SECONDS.to_string()])
        .status()
        .unwrap();
    let wall = started.elapsed();
    let cpu = children_cpu() - usage_before;
    let camera = rig.camera().map(|c| c.report());
    rig.stop().unwrap();

    let info = scanrig_log::info(&out).unwrap();
    println!("recorder exit: {status}");
    println!(
        "recorded {:.1} s: {} messages, {:.1} MiB on disk",
        info.duration_s,
        info.messages,
        info.file_bytes as f64 / 1048576.0
    );
    for t in &info.topics {
        println!(
            "  {:32} {:6} msgs {:8.1} Hz {:9.1} MiB",
            t.topic,
            t.count,
            t.rate_hz,
            t.bytes as f64 / 1048576.0
        );
    }
    println!("camera emulator: {camera:?}");
    println!("dropped by the recorder: {:?}", info.drops);
    let payload: u64 = info.topics.iter().map(|t| t.bytes).sum();
    println!(
        "recorder CPU {:.2} s over {:.2} s wall = {:.0} % of one core; payload {:.1} MiB/s",
        cpu.as_secs_f64(),
        wall.as_secs_f64(),
        100.0 * cpu.as_secs_f64() / wall.as_secs_f64(),
        payload as f64 / 1048576.0 / info.duration_s.max(1e-9)
    );

    // Baseline: the same messages through a bare mcap writer, as fast as it goes.
    let reader = LogReader::open(&[&out]).unwrap();
    let messages: Vec<_> = reader
        .messages(&Filter::default())
        .map(Result::unwrap)
        .collect();
    let started = Instant::now();
    let mut writer = mcap::WriteOptions::new()
        .profile("ros2")
        .compression(None)
        .chunk_size(Some(4 << 20))
        .create(BufWriter::new(
            File::create(dir.path().join("bare.mcap")).unwrap(),
        ))
        .unwrap();
    let mut channels = BTreeMap::new();
    for m in &messages {
        let id = *channels.entry(m.channel.topic.clone()).or_insert_with(|| {
            let schema = m.channel.schema.as_ref().unwrap();
            let schema_id = writer
                .add_schema(&schema.name, &schema.encoding, &schema.data)
                .unwrap();
            writer
                .add_channel(schema_id, &m.channel.topic, "cdr", &BTreeMap::new())
                .unwrap()
        });
        let header = mcap::records::MessageHeader {
            channel_id: id,
            sequence: m.sequence,
            log_time: m.log_time_ns,
            publish_time: m.publish_time_ns,
        };
        writer.write_to_known_channel(&header, &m.data).unwrap();
    }
    writer.finish().unwrap();
    let bare = started.elapsed();
    println!(
        "bare mcap writes the same {:.1} MiB in {:.2} s ({:.0} MiB/s); the recorder spent {:.2} CPU-s recording it live: {:.2}× the bare writer's time",
        payload as f64 / 1048576.0,
        bare.as_secs_f64(),
        payload as f64 / 1048576.0 / bare.as_secs_f64(),
        cpu.as_secs_f64(),
        cpu.as_secs_f64() / bare.as_secs_f64()
    );
}

/// CPU time (user + system) of waited-for children.
fn children_cpu() -> Duration {
    let usage =
        nix::sys::resource::getrusage(nix::sys::resource::UsageWho::RUSAGE_CHILDREN).unwrap();
    let tv =
        |t: nix::sys::time::TimeVal| Duration::new(t.tv_sec() as u64, t.tv_usec() as u32 * 1000);
    tv(usage.user_time()) + tv(usage.system_time())
}
