//! `scanrig record`: runs [`scanrig::record::record_with`], draws its status line on stderr,
//! and reports how it went.

use std::io::IsTerminal;
use std::process::ExitCode;
use std::time::Duration;

use super::EXIT_DATA_LOST;
use super::args::RecordArgs;
use scanrig::record::{self, RecordObserver, RecordOptions, RecordingStatus, StopReason};

pub fn run(args: &RecordArgs) -> anyhow::Result<ExitCode> {
    let options = RecordOptions {
        config: args.config.clone(),
        output: args.output.clone(),
        note: args.note.clone(),
        duration: args.duration.map(Duration::from_secs_f64),
        sweeps: args.sweeps,
        live: args.live.clone(),
        stop: Some(super::stop_on_signals()?),
    };
    let summary = record::record_with(&options, &mut StatusLine::on_stderr())?;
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

/// Statuses between two lines when stderr is not a terminal: a log gets a line every five
/// seconds rather than one a second.
const LOG_EVERY: u64 = 5;

/// The recorder's status on stderr: one line redrawn in place on a terminal, a line every
/// [`LOG_EVERY`] statuses otherwise.
struct StatusLine {
    terminal: bool,
    statuses: u64,
}

impl StatusLine {
    fn on_stderr() -> Self {
        Self {
            terminal: std::io::stderr().is_terminal(),
            statuses: 0,
        }
    }
}

impl RecordObserver for StatusLine {
    fn status(&mut self, status: &RecordingStatus) {
        self.statuses += 1;
        if self.terminal {
            eprint!("\r{}\x1b[K", line(status));
        } else if self.statuses.is_multiple_of(LOG_EVERY) {
            eprintln!("{}", line(status));
        }
    }

    fn stopping(&mut self, reason: StopReason) {
        if let StopReason::DiskReserve { reserve_mib } = reason {
            eprintln!(
                "\nscanrig record: free disk at the reserve ({reserve_mib} MiB): stopping and finishing the file"
            );
        }
    }
}

/// One status line: rates of the topics written over the last interval, drops, errors,
/// bytes written, free disk and the time left at the current write rate.
fn line(status: &RecordingStatus) -> String {
    let topics: Vec<String> = status
        .rates_hz
        .iter()
        .filter(|(_, hz)| **hz > 0.0)
        .map(|(topic, hz)| format!("{} {hz:.0}/s", topic.trim_start_matches('/')))
        .collect();
    let left = match (status.free_bytes, status.time_left()) {
        (Some(free), Some(left)) => format!("{} free, {} left", mib(free), clock(left)),
        (Some(free), None) => format!("{} free", mib(free)),
        (None, _) => "free disk unknown".into(),
    };
    format!(
        "{} | {} | {} dropped, {} errors | {} written | {left}",
        clock(status.elapsed),
        topics.join(" "),
        status.dropped,
        status.errors,
        mib(status.bytes_written)
    )
}

fn mib(bytes: u64) -> String {
    format!("{:.1} MiB", bytes as f64 / (1024.0 * 1024.0))
}

fn clock(duration: Duration) -> String {
    let s = duration.as_secs();
    format!("{}:{:02}:{:02}", s / 3600, s / 60 % 60, s % 60)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::BTreeMap;

    #[test]
    fn the_line_reads_naturally() {
        let status = RecordingStatus {
            elapsed: Duration::from_secs(75),
            rates_hz: BTreeMap::from([("/urg/scip".to_string(), 40.0), ("/tf".to_string(), 0.0)]),
            dropped: 2,
            errors: 1,
            bytes_written: 3 << 20,
            write_rate_bytes_per_s: 1024.0 * 1024.0,
            free_bytes: Some(60 << 20),
        };
        assert_eq!(
            line(&status),
            "0:01:15 | urg/scip 40/s | 2 dropped, 1 errors | 3.0 MiB written | 60.0 MiB free, 0:01:00 left"
        );
        let unknown = RecordingStatus {
            free_bytes: None,
            ..status
        };
        assert!(line(&unknown).ends_with("| free disk unknown"));
    }
}
