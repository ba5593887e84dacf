//! The scan period, measured from the sensor's step-0 timestamps.

use std::collections::VecDeque;

/// The scan period from the sensor's step-0 timestamps (24-bit ms counter, wrap-aware).
///
/// One difference says little: the counter has 1 ms steps, so a 25.0075 ms period reads as
/// 25, 25, …, 26. The estimate is the span since the last discontinuity divided by the number
/// of whole periods in it (each difference divided by the median one, rounded) — so it
/// sharpens as scans accumulate (±1 ms over the whole span), and lost scans or a pause for a
/// clock burst cost nothing. A reset or a gap over 10 s starts a new span.
#[derive(Debug, Clone, Default)]
pub struct PeriodEstimator {
    last_ms: Option<u32>,
    span_ms: u64,
    /// Whole periods in `span_ms`.
    periods: u64,
    recent_ms: VecDeque<u32>,
}

/// Differences kept for the median.
const RECENT: usize = 64;

impl PeriodEstimator {
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds a scan's timestamp.
    pub fn push(&mut self, timestamp_ms: u32) {
        if let Some(last) = self.last_ms {
            let delta = timestamp_ms.wrapping_sub(last) & 0x00FF_FFFF;
            // A reset, a repeated timestamp or a gap of more than 10 s starts a new span; a
            // shorter gap (lost scans, a clock burst's pause) counts its whole periods.
            if (1..10_000).contains(&delta) {
                let median = self.median_ms().unwrap_or(delta).max(1);
                let periods = (f64::from(delta) / f64::from(median)).round().max(1.0) as u64;
                self.span_ms += u64::from(delta);
                self.periods += periods;
                if periods == 1 {
                    if self.recent_ms.len() == RECENT {
                        self.recent_ms.pop_front();
                    }
                    self.recent_ms.push_back(delta);
                }
            } else {
                self.span_ms = 0;
                self.periods = 0;
                self.recent_ms.clear();
            }
        }
        self.last_ms = Some(timestamp_ms);
    }

    fn median_ms(&self) -> Option<u32> {
        let mut sorted: Vec<u32> = self.recent_ms.iter().copied().collect();
        sorted.sort_unstable();
        sorted.get(sorted.len() / 2).copied()
    }

    /// The period in seconds, once three differences have been seen.
    pub fn period_s(&self) -> Option<f64> {
        if self.recent_ms.len() < 3 {
            return None;
        }
        Some(self.span_ms as f64 / self.periods.max(1) as f64 / 1000.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_fractional_period_is_resolved_and_outliers_ignored() {
        let mut estimator = PeriodEstimator::default();
        let mut t = 16_777_000.3_f64; // crosses the 24-bit wrap
        for i in 0..400 {
            estimator.push((t as u64 % (1 << 24)) as u32);
            // Scan 20 is lost: a double period.
            t += if i == 20 { 2.0 * 25.0075 } else { 25.0075 };
        }
        let period = estimator.period_s().unwrap();
        assert!((period - 0.0250075).abs() < 0.000_002, "{period}");
    }

    #[test]
    fn nothing_before_three_differences() {
        let mut estimator = PeriodEstimator::default();
        for t in [0, 25, 50] {
            estimator.push(t);
        }
        assert_eq!(estimator.period_s(), None);
        estimator.push(75);
        assert_eq!(estimator.period_s(), Some(0.025));
    }
}
