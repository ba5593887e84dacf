//! Device clocks onto the host time base: unwrapping the URG's 24-bit millisecond counter and
//! estimating its offset and drift against the host's monotonic clock, online for the
//! recorder and offline for replay. Pure computation: times come in as integers (host ns on
//! the monotonic base, raw device counters); only [`HostClock`], the recording time base the
//! drivers stamp with through [`TimeSource`], reads an OS clock.
//!
//! * [`Unwrapper`] / [`unwrap_near`]: counter values into [`DeviceTime`]s, with wraps, small
//!   backward jitter and resets (new *epochs*) told apart by the host clock.
//! * [`ClockSample`] (one TM1 exchange), [`ScanArrival`] (a scan's step-0 stamp and arrival),
//!   [`best_in_burst`], [`burst_ranges`], [`TagCounter`]: the inputs and burst handling.
//! * [`OnlineClock`]: causal estimator, bounded memory, a stamp per scan from the first burst on.
//! * [`OfflineClock`]: piecewise-linear smoother over a whole recording, split at resets.
//! * [`summarize`]: the figures `scanrig info` shows, from the TM1 samples alone.
//!
//! Model (what the emulator must match): true device time in ms is
//! `offset + (1 + drift)·host time`, the counter reads `floor(device time) mod 2^24`, so a
//! counter value stands for the centre of its millisecond; TM1 requests and replies take equally
//! long on average; a scan arrives after a positive delay whose minimum is constant within an
//! epoch. Both estimators return host = f(device) for step 0 of a scan; see `model.rs`.

pub mod host;
mod model;
mod normal;
mod offline;
mod online;
mod quality;
mod sample;
mod summary;
mod unwrap;

#[cfg(test)]
mod scenario_tests;
#[cfg(test)]
mod sim;

pub use host::{HostClock, TimeSource, monotonic_now_ns, wall_now_ns};
pub use model::FitConfig;
pub use offline::{EpochFit, OfflineClock, OfflineConfig};
pub use online::{OnlineClock, OnlineConfig};
pub use quality::ClockQuality;
pub use sample::{ClockSample, ScanArrival, TagCounter, best_in_burst, burst_ranges};
pub use summary::{ClockSummary, summarize};
pub use unwrap::{COUNTER_MODULUS_MS, DeviceTime, UnwrapConfig, Unwrapped, Unwrapper, unwrap_near};

/// What can go wrong estimating a clock.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum ClockError {
    /// Nothing to anchor the device clock's absolute offset.
    #[error("no valid TM1 sample (none recorded, or every receive time precedes its send time)")]
    NoTm1Samples,
    /// An epoch has scans but no TM1 sample, and no other epoch can lend it the scan delay.
    #[error(
        "device clock epoch {epoch} has no TM1 sample, and no other epoch has both TM1 samples and scans to anchor it"
    )]
    UnanchoredEpoch {
        /// The epoch without anchor.
        epoch: u32,
    },
    /// A burst handed to the online estimator held no sample with a valid round trip.
    #[error(
        "TM1 burst holds no valid sample (empty, or every receive time precedes its send time)"
    )]
    EmptyBurst,
    /// The online estimator has no anchor yet: no burst since start (or since a reset with no
    /// scan delay known).
    #[error("device clock not synchronised yet: no TM1 burst has been taken")]
    NotSynchronised,
    /// A device time from an epoch the model does not have.
    #[error("device time belongs to epoch {epoch}, which the clock model does not cover")]
    UnknownEpoch {
        /// The epoch asked for.
        epoch: u32,
    },
    /// The least-squares problem is degenerate (only reachable with absurd inputs or tuning).
    #[error("clock fit is degenerate: a parameter is not determined by the data")]
    Singular,
}
