//! `scanrig record`: runs [`scanrig::record::record`] and reports how it went.

use std::process::ExitCode;
use std::time::Duration;

use super::EXIT_DATA_LOST;
use super::args::RecordArgs;
use scanrig::record::{self, RecordOptions};

pub fn run(args: &RecordArgs) -> anyhow::Result<ExitCode> {
    let options = RecordOptions {
        config: args.config.clone(),
        output: args.output.clone(),
        note: args.note.clone(),
        duration: args.duration.map(Duration::from_secs_f64),
        sweeps: args.sweeps,
        status_line: true,
        live: args.live.clone(),
        stop: Some(super::stop_on_signals()?),
    };
    let summary = record::record(&options)?;
    eprintln!();
    let parts: Vec<String> = summary
        .parts
        .iter()
        .map(|p| p.display().to_string())
        .collect();
    println!(
        "recorded {:.1} s into {} ({})",
        summary.duration_s,
        parts.join(", "),
        summary.stop_reason
    );
    for (topic, (written, dropped)) in &summary.topics {
        let dropped = if *dropped > 0 {
            format!(", {dropped} DROPPED")
        } else {
            String::new()
        };
        println!("  {topic}: {written}{dropped}");
    }
    if let Some(period) = summary.scan_period_s {
        println!(
            "  laser: measured scan period {:.2} ms; {:?}",
            period * 1e3,
            summary.laser
        );
    }
    println!(
        "  servo: {} polls, {} sweeps",
        summary.servo_polls, summary.sweeps
    );
    for gap in &summary.gaps {
        println!(
            "  GAP: {} absent for {:.2} s ({})",
            gap.device,
            (gap.to_ns - gap.from_ns) as f64 * 1e-9,
            gap.reason
        );
    }
    if summary.dropped > 0 {
        eprintln!(
            "scanrig record: {} camera frames were dropped (the writer fell behind)",
            summary.dropped
        );
        return Ok(ExitCode::from(EXIT_DATA_LOST));
    }
    Ok(ExitCode::SUCCESS)
}
