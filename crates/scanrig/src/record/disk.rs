//! The live status line and the free-disk watch.

use std::collections::BTreeMap;
use std::path::Path;
use std::time::Duration;

/// Free bytes for unprivileged users on the filesystem holding `dir`.
pub fn free_bytes(dir: &Path) -> Option<u64> {
    let stat = nix::sys::statvfs::statvfs(dir).ok()?;
    Some(stat.blocks_available().saturating_mul(stat.fragment_size()))
}

/// One status line: rates per topic over the last interval, drops, errors, bytes written,
/// free disk and the time left at the current write rate.
pub fn line(
    elapsed: Duration,
    rates: &BTreeMap<String, f64>,
    drops: u64,
    errors: u64,
    bytes_written: u64,
    write_rate_bytes_per_s: f64,
    free: Option<u64>,
) -> String {
    let topics: Vec<String> = rates
        .iter()
        .filter(|(_, hz)| **hz > 0.0)
        .map(|(topic, hz)| format!("{} {hz:.0}/s", short(topic)))
        .collect();
    let left = match free {
        Some(free) if write_rate_bytes_per_s > 1.0 => {
            let s = free as f64 / write_rate_bytes_per_s;
            format!("{} free, {} left", mib(free), clock(s))
        }
        Some(free) => format!("{} free", mib(free)),
        None => "free disk unknown".into(),
    };
    format!(
        "{} | {} | {drops} dropped, {errors} errors | {} written | {left}",
        clock(elapsed.as_secs_f64()),
        topics.join(" "),
        mib(bytes_written)
    )
}

fn short(topic: &str) -> &str {
    topic.trim_start_matches('/')
}

fn mib(bytes: u64) -> String {
    format!("{:.1} MiB", bytes as f64 / (1024.0 * 1024.0))
}

fn clock(seconds: f64) -> String {
    let s = seconds.max(0.0) as u64;
    format!("{}:{:02}:{:02}", s / 3600, s / 60 % 60, s % 60)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_line_reads_naturally() {
        let rates = BTreeMap::from([("/urg/scip".to_string(), 40.0), ("/tf".to_string(), 0.0)]);
        let text = line(
            Duration::from_secs(75),
            &rates,
            2,
            1,
            3 << 20,
            1024.0 * 1024.0,
            Some(60 << 20),
        );
        assert_eq!(
            text,
            "0:01:15 | urg/scip 40/s | 2 dropped, 1 errors | 3.0 MiB written | 60.0 MiB free, 0:01:00 left"
        );
    }

    #[test]
    fn free_space_is_readable_here() {
        assert!(free_bytes(Path::new(".")).is_some_and(|b| b > 0));
    }
}
