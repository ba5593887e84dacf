//! The clock-sync figures `scanrig info` prints, from the recorded `/urg/clock` samples alone.

use super::ClockError;
use super::offline::{OfflineClock, OfflineConfig};
use super::quality::ClockQuality;
use super::sample::{ClockSample, burst_ranges};

/// Clock-sync quality of a recording, from its TM1 samples.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct ClockSummary {
    /// TM1 samples recorded.
    pub samples: usize,
    /// Samples whose receive time precedes their send time (corrupt), ignored.
    pub invalid_samples: usize,
    /// Sync bursts.
    pub bursts: usize,
    /// Device clock epochs (1 + detected counter resets).
    pub epochs: usize,
    /// Shortest round trip of the valid samples.
    pub round_trip_min_ns: i64,
    /// Median round trip of the valid samples.
    pub round_trip_median_ns: i64,
    /// Longest round trip of the valid samples.
    pub round_trip_max_ns: i64,
    /// The TM1-only fit, pooled over epochs: residuals of the kept midpoints, drift.
    pub quality: ClockQuality,
}

/// Summarises the recorded TM1 samples: a TM1-only offline fit (a few hundred samples, so
/// cheap) plus round-trip statistics.
///
/// Fails with [`ClockError::NoTm1Samples`] when no sample is valid.
pub fn summarize(
    samples: &[ClockSample],
    config: &OfflineConfig,
) -> Result<ClockSummary, ClockError> {
    let mut round_trips: Vec<i64> = samples
        .iter()
        .filter_map(ClockSample::round_trip_ns)
        .collect();
    round_trips.sort_unstable();
    let (Some(&min), Some(&median), Some(&max)) = (
        round_trips.first(),
        round_trips.get(round_trips.len() / 2),
        round_trips.last(),
    ) else {
        return Err(ClockError::NoTm1Samples);
    };
    let fit = OfflineClock::fit(samples, &[], config)?;
    Ok(ClockSummary {
        samples: samples.len(),
        invalid_samples: samples.len() - round_trips.len(),
        bursts: burst_ranges(samples, config.burst_gap_ns).len(),
        epochs: fit.epochs().len(),
        round_trip_min_ns: min,
        round_trip_median_ns: median,
        round_trip_max_ns: max,
        quality: fit.quality(),
    })
}
