//! The raw inputs of clock estimation: TM1 exchanges and scan arrivals, TM1 burst handling and
//! the tags that match TM1 replies to their requests.
//!
//! A sync burst is what the driver sends while the laser is off: `TM0`, many `TM1;<tag>`, `TM2`.
//! Each TM1 exchange brackets one read of the device counter between the host's send and
//! receive times; the exchanges with the shortest round trip bracket it most tightly, so only
//! those are kept.

use std::ops::Range;

/// One TM1 exchange, as recorded on `/urg/clock`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct ClockSample {
    /// Host time (monotonic base) when the request's last byte was written.
    pub host_send_ns: i64,
    /// Host time when the reply's last byte was read.
    pub host_recv_ns: i64,
    /// The raw 24-bit counter from the reply, exactly as on the wire (not unwrapped).
    pub device_ms: u32,
}

impl ClockSample {
    /// Receive minus send time; `None` when negative, which only corrupt input can give.
    pub fn round_trip_ns(&self) -> Option<i64> {
        self.host_recv_ns
            .checked_sub(self.host_send_ns)
            .filter(|rtt| *rtt >= 0)
    }

    /// Midpoint of send and receive: the host time at which the device most likely read its
    /// counter, assuming request and reply take equally long. The offset sample of the brief
    /// (device − (send + recv)/2) is the residual of this point against the clock line.
    pub fn host_mid_ns(&self) -> i64 {
        let half_ns = (i128::from(self.host_recv_ns) - i128::from(self.host_send_ns)) / 2;
        i64::try_from(i128::from(self.host_send_ns) + half_ns).unwrap_or(self.host_send_ns)
    }
}

/// When one scan's step-0 timestamp was taken (device) and when the scan had fully arrived
/// (host). Their difference is the rest of the sweep plus transfer: positive and variable, with
/// a lower envelope that follows the clock line.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct ScanArrival {
    /// The raw 24-bit timestamp of the scan (the counter at step 0).
    pub device_ms: u32,
    /// Host time when the scan's last byte was read.
    pub host_recv_ns: i64,
}

/// Indices into `burst` of its `keep` valid samples with the lowest round trip, best first
/// (equal round trips keep their burst order). Samples with a negative round trip are skipped.
pub fn best_in_burst(burst: &[ClockSample], keep: usize) -> Vec<usize> {
    let mut ranked: Vec<(i64, usize)> = burst
        .iter()
        .enumerate()
        .filter_map(|(i, s)| s.round_trip_ns().map(|rtt| (rtt, i)))
        .collect();
    ranked.sort_unstable();
    ranked.into_iter().take(keep).map(|(_, i)| i).collect()
}

/// Cuts a recorded sequence of samples into bursts: a new burst starts wherever two
/// consecutive send times are more than `max_gap_ns` apart (in either direction).
pub fn burst_ranges(samples: &[ClockSample], max_gap_ns: i64) -> Vec<Range<usize>> {
    let mut ranges = Vec::new();
    let mut start = 0;
    for (i, pair) in samples.windows(2).enumerate() {
        let gap_ns = pair[1].host_send_ns.saturating_sub(pair[0].host_send_ns);
        if gap_ns.saturating_abs() > max_gap_ns {
            ranges.push(start..i + 1);
            start = i + 1;
        }
    }
    if start < samples.len() {
        ranges.push(start..samples.len());
    }
    ranges
}

/// Source of unique TM1 tags, so each reply can be matched to its request and a stale reply
/// (from an earlier burst or session) is never taken for a fresh one.
///
/// Tags are the counter in upper-case base 36: only digits and letters, at most 13 characters
/// (the SCIP limit is 16). Seed it with something that differs between sessions (e.g. the low
/// bits of the host clock) to keep tags unique across reconnects too.
#[derive(Debug, Clone)]
pub struct TagCounter {
    next: u64,
}

impl TagCounter {
    /// A counter whose first tag encodes `start`.
    pub fn new(start: u64) -> Self {
        Self { next: start }
    }

    /// The next tag; wraps after 2^64 tags.
    pub fn next_tag(&mut self) -> String {
        const DIGITS: &[u8; 36] = b"0123456789ABCDEFGHIJKLMNOPQRSTUVWXYZ";
        let mut value = self.next;
        self.next = self.next.wrapping_add(1);
        let mut reversed = Vec::with_capacity(13);
        loop {
            reversed.push(char::from(DIGITS[(value % 36) as usize]));
            value /= 36;
            if value == 0 {
                break;
            }
        }
        reversed.into_iter().rev().collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use std::collections::HashSet;

    fn sample(send_ns: i64, recv_ns: i64) -> ClockSample {
        ClockSample {
            host_send_ns: send_ns,
            host_recv_ns: recv_ns,
            device_ms: 0,
        }
    }

    #[test]
    fn best_in_burst_ranks_by_round_trip_and_skips_corrupt_samples() {
        let burst = [
            sample(0, 5),
            sample(10, 12),
            sample(20, 19),
            sample(30, 33),
            sample(40, 42),
        ];
        assert_eq!(best_in_burst(&burst, 3), [1, 4, 3]);
        assert_eq!(best_in_burst(&burst, 10).len(), 4);
        assert!(best_in_burst(&[sample(5, 0)], 3).is_empty());
    }

    #[test]
    fn midpoint_survives_extreme_times() {
        assert_eq!(sample(10, 20).host_mid_ns(), 15);
        assert_eq!(sample(i64::MIN, i64::MAX).host_mid_ns(), -1);
        assert_eq!(sample(i64::MIN, i64::MAX).round_trip_ns(), None);
    }

    #[test]
    fn bursts_split_at_gaps() {
        let s = |t| sample(t, t + 1);
        let samples = [s(0), s(3), s(6), s(5_000), s(5_004), s(90_000)];
        assert_eq!(burst_ranges(&samples, 1_000), [0..3, 3..5, 5..6]);
        assert!(burst_ranges(&[], 1_000).is_empty());
    }

    #[test]
    fn tags_are_unique_short_and_alphanumeric() {
        let mut tags = TagCounter::new(u64::MAX - 500);
        let seen: HashSet<String> = (0..1000).map(|_| tags.next_tag()).collect();
        assert_eq!(seen.len(), 1000);
        assert!(seen.contains("0"));
        assert!(seen.contains("3W5E11264SGSF"));
    }

    proptest! {
        #[test]
        fn every_tag_is_valid_scip(start in any::<u64>()) {
            let tag = TagCounter::new(start).next_tag();
            prop_assert!(!tag.is_empty() && tag.len() <= 16);
            prop_assert!(tag.bytes().all(|b| b.is_ascii_digit() || b.is_ascii_uppercase()));
        }
    }
}
