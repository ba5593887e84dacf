//! `scanrig info`: prints [`scanrig_log::info`] reports; exits 3 when a file is damaged.

use std::fmt::Write as _;
use std::process::ExitCode;
use std::time::{Duration, SystemTime};

use super::args::InfoArgs;
use scanrig::jobs::{self, Inspection};
use scanrig_log::FileInfo;

pub fn run(args: &InfoArgs) -> anyhow::Result<ExitCode> {
    let remote = super::remote::open_urls(&args.files, &args.endpoint)?;
    let mut reports = Vec::with_capacity(args.files.len());
    // Bytes fetched from object storage for each file (None for local files).
    let mut fetched = Vec::with_capacity(args.files.len());
    for file in &args.files {
        let before = remote.as_ref().map(|r| r.fetched_bytes());
        reports.push(jobs::inspect(file)?);
        fetched.push(
            before
                .zip(remote.as_ref())
                .map(|(b, r)| r.fetched_bytes() - b),
        );
    }
    if args.json {
        let mut json = Vec::with_capacity(reports.len());
        for (report, fetched) in reports.iter().zip(&fetched) {
            let mut value = serde_json::to_value(report)?;
            if let (Some(bytes), Some(fields)) = (fetched, value.as_object_mut()) {
                fields.insert("fetched_bytes".into(), (*bytes).into());
            }
            json.push(value);
        }
        println!("{}", serde_json::to_string_pretty(&json)?);
    } else {
        for report in &reports {
            print!("{}", render(report));
        }
    }
    if reports.iter().any(|r| !r.file.damage.is_empty()) {
        return Ok(ExitCode::from(super::EXIT_DATA_LOST));
    }
    Ok(ExitCode::SUCCESS)
}

/// The human-readable report of one file.
pub fn render(inspection: &Inspection) -> String {
    let info: &FileInfo = &inspection.file;
    let mut out = String::new();
    let _ = writeln!(
        out,
        "{}: {} {} ({}), profile {:?}, written by {:?}",
        info.path.display(),
        info.storage,
        human_bytes(info.file_bytes),
        if info.complete {
            "complete"
        } else {
            "INCOMPLETE"
        },
        info.profile,
        info.library,
    );
    if info.from_summary {
        let _ = writeln!(
            out,
            "  from the summary alone: payload bytes and gaps not known, rates over the whole span"
        );
    }
    if !info.has_summary {
        let _ = writeln!(
            out,
            "  no summary: the file was not closed (read linearly; `scanrig recover` makes an indexed copy)"
        );
    }
    match (info.start_ns, info.end_ns) {
        (Some(start), Some(end)) => {
            let _ = writeln!(
                out,
                "  {} messages over {:.3} s, {} → {}",
                info.messages,
                info.duration_s,
                utc(start),
                utc(end)
            );
        }
        _ => {
            let _ = writeln!(out, "  no messages");
        }
    }
    if !info.topics.is_empty() {
        let width = info
            .topics
            .iter()
            .map(|t| t.topic.len())
            .max()
            .unwrap_or(5)
            .max(5);
        let schema_width = info
            .topics
            .iter()
            .map(|t| t.schema.len())
            .max()
            .unwrap_or(4)
            .max(4);
        let _ = writeln!(
            out,
            "  {:width$}  {:schema_width$}  {:>8}  {:>9}  {:>10}  {:>11}",
            "topic", "type", "count", "rate Hz", "bytes", "largest gap"
        );
        for t in &info.topics {
            let _ = writeln!(
                out,
                "  {:width$}  {:schema_width$}  {:>8}  {:>9.2}  {:>10}  {:>9.3} s",
                t.topic,
                t.schema,
                t.count,
                t.rate_hz,
                human_bytes(t.bytes),
                t.largest_gap_s
            );
        }
    }
    if let Some(flags) = scanrig_sweep::suggested_flags(info) {
        let _ = writeln!(out, "  recorded by ROS drivers: process it with {flags}");
    }
    for m in &info.metadata {
        let entries: Vec<String> = m
            .entries
            .iter()
            .map(|(k, v)| format!("{k}={}", one_line(v)))
            .collect();
        let _ = writeln!(out, "  metadata {}: {}", m.name, entries.join(", "));
    }
    for a in &info.attachments {
        let _ = writeln!(
            out,
            "  attachment {} ({}, {})",
            a.name,
            a.media_type,
            human_bytes(a.bytes)
        );
    }
    if !info.drops.is_empty() {
        let drops: Vec<String> = info
            .drops
            .iter()
            .map(|(t, n)| format!("{t}: {n}"))
            .collect();
        let _ = writeln!(out, "  DROPPED by the recorder: {}", drops.join(", "));
    }
    if let Some(c) = &inspection.clock {
        let q = &c.quality;
        let _ = writeln!(
            out,
            "  clock sync: {} TM1 samples in {} bursts, {} epoch(s); round trip {:.2}/{:.2}/{:.2} ms (min/median/max); residual RMS {:.3} ms, max {:.3} ms; drift {:+.1} ± {:.1} ppm",
            c.samples,
            c.bursts,
            c.epochs,
            c.round_trip_min_ns as f64 * 1e-6,
            c.round_trip_median_ns as f64 * 1e-6,
            c.round_trip_max_ns as f64 * 1e-6,
            q.tm1_residual_rms_ns * 1e-6,
            q.tm1_residual_max_ns * 1e-6,
            q.drift_ppm,
            q.drift_std_dev_ppm,
        );
    }
    if let Some(problem) = &inspection.clock_problem {
        let _ = writeln!(out, "  clock sync: cannot estimate: {problem}");
    }
    for d in &info.damage {
        let _ = writeln!(out, "  DAMAGE: {d}");
    }
    out
}

fn utc(ns: u64) -> String {
    let time = SystemTime::UNIX_EPOCH + Duration::from_nanos(ns);
    humantime::format_rfc3339_millis(time).to_string()
}

fn human_bytes(bytes: u64) -> String {
    const UNITS: [&str; 5] = ["B", "KiB", "MiB", "GiB", "TiB"];
    let mut value = bytes as f64;
    let mut unit = 0;
    while value >= 1024.0 && unit < UNITS.len() - 1 {
        value /= 1024.0;
        unit += 1;
    }
    if unit == 0 {
        format!("{bytes} B")
    } else {
        format!("{value:.1} {}", UNITS[unit])
    }
}

/// Long or multi-line metadata values (a whole config) shortened to one line.
fn one_line(value: &str) -> String {
    let flat = value.replace('\n', "⏎");
    match flat.char_indices().nth(60) {
        Some((cut, _)) => format!("{}… ({} bytes)", &flat[..cut], value.len()),
        None => flat,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sizes_read_naturally() {
        assert_eq!(human_bytes(512), "512 B");
        assert_eq!(human_bytes(3 << 20), "3.0 MiB");
    }

    #[test]
    fn long_values_are_shortened_on_a_char_boundary() {
        let long = "é".repeat(100);
        assert!(one_line(&long).ends_with("(200 bytes)"));
        assert_eq!(one_line("a\nb"), "a⏎b");
    }
}
