//! A device's presence: when it went away, when it came back, and how long to wait before
//! trying to reopen it. Every device thread shares this, so a vanished laser, servo or camera
//! is reported, logged as a gap and retried the same way.

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use super::Gap;

const FIRST_BACKOFF: Duration = Duration::from_millis(100);
const MAX_BACKOFF: Duration = Duration::from_secs(2);

/// See the module docs.
#[derive(Debug)]
pub struct Presence {
    device: &'static str,
    backoff: Duration,
    absent_since: Option<(i64, String)>,
    gaps: Vec<Gap>,
    /// The last error that made the device absent.
    pub last_error: Option<String>,
}

impl Presence {
    pub fn new(device: &'static str) -> Self {
        Self {
            device,
            backoff: FIRST_BACKOFF,
            absent_since: None,
            gaps: Vec::new(),
            last_error: None,
        }
    }

    /// The device failed or could not be opened at `now_ns`.
    pub fn lost(&mut self, now_ns: i64, error: &dyn std::fmt::Display) {
        let reason = error.to_string();
        if self.absent_since.is_none() {
            tracing::warn!("{}: {reason}", self.device);
            self.absent_since = Some((now_ns, reason.clone()));
        }
        self.last_error = Some(reason);
    }

    /// The device is back (opened and answering) at `now_ns`.
    pub fn back(&mut self, now_ns: i64) {
        self.backoff = FIRST_BACKOFF;
        self.close_gap(now_ns);
    }

    /// Waits before the next reopen attempt (doubling up to 2 s), waking early on `stop`.
    pub fn wait(&mut self, stop: &AtomicBool) {
        sleep_unless_stopped(stop, self.backoff);
        self.backoff = (self.backoff * 2).min(MAX_BACKOFF);
    }

    /// Runs `attempt` (open the device and use it) until it ends well or `stop` is set: each
    /// failure is counted by `count_error`, marks the device lost at `now_ns()` and waits
    /// before the next attempt. `attempt` says when the device is [back](Self::back).
    pub fn keep_trying<E: std::fmt::Display>(
        &mut self,
        stop: &AtomicBool,
        now_ns: impl Fn() -> i64,
        mut count_error: impl FnMut(),
        mut attempt: impl FnMut(&mut Self) -> Result<(), E>,
    ) {
        while !stop.load(Ordering::Relaxed) {
            match attempt(self) {
                Ok(()) => return,
                Err(error) => {
                    count_error();
                    self.lost(now_ns(), &error);
                    self.wait(stop);
                }
            }
        }
    }

    /// The gaps, the last one closed at `now_ns` if the device was still absent.
    pub fn finish(mut self, now_ns: i64) -> Vec<Gap> {
        self.close_gap(now_ns);
        self.gaps
    }

    fn close_gap(&mut self, now_ns: i64) {
        if let Some((from_ns, reason)) = self.absent_since.take() {
            self.gaps.push(Gap {
                device: self.device,
                from_ns,
                to_ns: now_ns,
                reason,
            });
        }
    }
}

/// Sleeps up to `duration`, waking early when `stop` is set.
pub fn sleep_unless_stopped(stop: &AtomicBool, duration: Duration) {
    let deadline = Instant::now() + duration;
    while !stop.load(Ordering::Relaxed) && Instant::now() < deadline {
        std::thread::sleep(Duration::from_millis(10).min(deadline - Instant::now()));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_gap_per_absence_however_many_failures() {
        let stop = AtomicBool::new(false);
        let mut presence = Presence::new("urg");
        presence.lost(100, &"gone");
        presence.lost(200, &"still gone");
        presence.wait(&stop);
        presence.back(300);
        presence.lost(400, &"gone again");
        let gaps = presence.finish(500);
        assert_eq!(gaps.len(), 2);
        assert_eq!(
            (gaps[0].from_ns, gaps[0].to_ns, gaps[0].reason.as_str()),
            (100, 300, "gone")
        );
        assert_eq!((gaps[1].from_ns, gaps[1].to_ns), (400, 500));
    }

    #[test]
    fn keep_trying_counts_each_failure_and_stops_at_the_first_success() {
        let stop = AtomicBool::new(false);
        let mut presence = Presence::new("servo");
        let (mut attempts, mut errors) = (0, 0);
        presence.keep_trying(
            &stop,
            || 7,
            || errors += 1,
            |presence| {
                attempts += 1;
                if attempts < 3 {
                    return Err("not there");
                }
                presence.back(9);
                Ok(())
            },
        );
        assert_eq!((attempts, errors), (3, 2));
        let gaps = presence.finish(10);
        assert_eq!(
            (gaps.len(), gaps[0].from_ns, gaps[0].to_ns),
            (1, 7, 9),
            "{gaps:?}"
        );
    }
}
