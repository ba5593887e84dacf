//! When each scan's step 0 happened, on the host base, and the mirror's period.
//!
//! 1. The offline clock ([`OfflineClock::fit`]) maps each scan's device counter to host time,
//!    from the recording's TM1 samples and the scans' arrivals. Without any TM1 sample the
//!    receive time minus a nominal delay stands in, and [`ClockSource`] says so.
//! 2. The counter ticks in whole milliseconds, so a stamp is only good to ±0.5 ms (at 30°/s a
//!    1 mm error at 3 m). But the mirror turns at a steady rate, so consecutive scans are one
//!    period apart: a line fitted through the stamps of the neighbouring scans against their
//!    scan numbers places each step 0 between the ticks (the fractional part of the counter
//!    drifts through every value as the period is not a whole number of ms), to a few µs.
//!    Its slope is the period, measured, never taken from the sensor's nominal SCAN.
//!
//! A *run* is a stretch of scans one period (or a few) apart; a counter reset, a repeated or
//! jumping timestamp or a pause of more than a second starts a new one, and the fit never
//! crosses runs.

use scanrig_core::clock::{
    self, ClockError, ClockQuality, OfflineClock, OfflineConfig, ScanArrival,
};
use scanrig_core::numerics::stats;
use scanrig_urg::scip::Parameters;

use super::frames::ScanHeader;

/// How the step-0 stamps were obtained.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub enum ClockSource {
    /// The offline clock over the recording's TM1 samples and scan arrivals.
    Offline(ClockQuality),
    /// The recording has no TM1 sample: step 0 was taken as the receive time minus `delay_s`
    /// (absolute times then carry the unknown transfer latency).
    ReceiveTimes { delay_s: f64 },
    /// A LaserScan record: each scan's `header.stamp`, as its driver set it.
    HeaderStamps,
}

/// Step-0 times of every scan.
#[derive(Debug, Clone, PartialEq)]
pub struct ScanTimes {
    /// Host-base ns of each scan's step 0, in input order.
    pub step0_ns: Vec<i64>,
    /// The mirror's period around each scan, host ns.
    pub period_ns: Vec<f64>,
    /// The period over the recording (median of the local ones), s.
    pub period_s: f64,
    /// Each scan's clock stamp minus its stamp on the fitted train, ns: what the mirror's
    /// regularity corrected (the sensor's 1 ms ticks, transfer jitter without TM1).
    pub train_residual_ns: Vec<f64>,
    pub clock: ClockSource,
}

/// One tick of the sensor's counter on the host base (the drift changes it by ppm).
const COUNTER_TICK_NS: f64 = 1e6;
/// Scans further apart than this many periods start a new run.
const MAX_RUN_GAP_PERIODS: f64 = 40.0;
/// A gap this far from a whole number of periods starts a new run.
const MAX_PHASE_SLIP: f64 = 0.25;

/// Stamps every scan; see the module docs. `half_window` is the number of scans either side
/// the train fit uses (0: the clock's stamps as they are).
pub fn scan_times(
    scans: &[ScanHeader],
    samples: &[clock::ClockSample],
    parameters: &Parameters,
    config: &OfflineConfig,
    fallback_delay_s: Option<f64>,
    half_window: usize,
) -> Result<ScanTimes, ClockError> {
    let (raw_ns, source) = if samples.is_empty() {
        let period_s =
            counter_period_s(scans).unwrap_or(60.0 / f64::from(parameters.scan_rpm.max(1)));
        let delay_s = fallback_delay_s
            .unwrap_or(period_s * f64::from(parameters.amax + 1) / f64::from(parameters.ares));
        let delay_ns = (delay_s * 1e9).round() as i64;
        let raw = scans.iter().map(|s| s.received_ns - delay_ns).collect();
        (raw, ClockSource::ReceiveTimes { delay_s })
    } else {
        let arrivals: Vec<ScanArrival> = scans
            .iter()
            .map(|s| ScanArrival {
                device_ms: s.device_ms,
                host_recv_ns: s.received_ns,
            })
            .collect();
        let fit = OfflineClock::fit(samples, &arrivals, config)?;
        (
            fit.scan_stamps_ns().to_vec(),
            ClockSource::Offline(fit.quality()),
        )
    };
    let nominal_ns = 60e9 / f64::from(parameters.scan_rpm.max(1));
    let quantum_ns = match source {
        ClockSource::Offline(_) => Some(COUNTER_TICK_NS),
        ClockSource::ReceiveTimes { .. } | ClockSource::HeaderStamps => None,
    };
    let (step0_ns, period_ns) = smooth_train(&raw_ns, half_window, nominal_ns, quantum_ns);
    let period_s = median(period_ns.clone()).unwrap_or(nominal_ns) * 1e-9;
    let train_residual_ns = raw_ns
        .iter()
        .zip(&step0_ns)
        .map(|(raw, fitted)| (raw - fitted) as f64)
        .collect();
    Ok(ScanTimes {
        train_residual_ns,
        step0_ns,
        period_ns,
        period_s,
        clock: source,
    })
}

/// The period from consecutive counter values, s (for the fallback's delay).
fn counter_period_s(scans: &[ScanHeader]) -> Option<f64> {
    let diffs: Vec<f64> = scans
        .windows(2)
        .map(|w| f64::from(w[1].device_ms.wrapping_sub(w[0].device_ms) & 0xFF_FFFF))
        .filter(|&d| d > 0.0)
        .collect();
    median(diffs).map(|ms| ms * 1e-3)
}

/// The median of the finite `values`.
fn median(mut values: Vec<f64>) -> Option<f64> {
    values.retain(|v| v.is_finite());
    stats::median(&mut values)
}

/// The stamps on the fitted train and the local period of each, ns. Falls back to
/// `nominal_ns` only where no two scans tell a period. `quantum_ns`: the stamps are ticks of
/// this size (each true time within half a tick of its stamp).
fn smooth_train(
    raw_ns: &[i64],
    half_window: usize,
    nominal_ns: f64,
    quantum_ns: Option<f64>,
) -> (Vec<i64>, Vec<f64>) {
    let diffs: Vec<f64> = raw_ns.windows(2).map(|w| (w[1] - w[0]) as f64).collect();
    let rough = median(diffs.iter().copied().filter(|&d| d > 0.0).collect()).unwrap_or(nominal_ns);
    // Refine on consecutive scans: the median of counter-quantised gaps is a whole ms.
    let single: Vec<f64> = diffs
        .iter()
        .copied()
        .filter(|d| (d / rough - 1.0).abs() < MAX_PHASE_SLIP)
        .collect();
    let period = if single.is_empty() {
        rough
    } else {
        single.iter().sum::<f64>() / single.len() as f64
    };
    let mut stamps = raw_ns.to_vec();
    let mut periods = vec![period; raw_ns.len()];
    for run in runs(raw_ns, period) {
        fit_run(
            raw_ns,
            &run,
            half_window,
            quantum_ns,
            &mut stamps,
            &mut periods,
        );
    }
    (stamps, periods)
}

/// A run: the indices of its scans and their scan numbers from its first.
struct Run {
    start: usize,
    numbers: Vec<i64>,
}

fn runs(raw_ns: &[i64], period_ns: f64) -> Vec<Run> {
    let mut runs: Vec<Run> = Vec::new();
    for (i, &stamp_ns) in raw_ns.iter().enumerate() {
        let previous = i.checked_sub(1).and_then(|j| raw_ns.get(j));
        let step = previous.and_then(|&p| whole_periods(stamp_ns - p, period_ns));
        match (runs.last_mut(), step) {
            (Some(run), Some(periods)) => {
                let last = run.numbers.last().copied().unwrap_or(0);
                run.numbers.push(last + periods);
            }
            _ => runs.push(Run {
                start: i,
                numbers: vec![0],
            }),
        }
    }
    runs
}

/// The whole number of periods in `gap_ns`, if it is one (within the phase slip) and not a
/// pause that ends the run.
fn whole_periods(gap_ns: i64, period_ns: f64) -> Option<i64> {
    let periods = gap_ns as f64 / period_ns;
    let whole = periods.round();
    ((1.0..=MAX_RUN_GAP_PERIODS).contains(&whole) && (periods - whole).abs() <= MAX_PHASE_SLIP)
        .then_some(whole as i64)
}

/// Scans between the centres of the windows that are fitted; the scans in between take the
/// line of the nearest centre (a line holds across its whole window, so this costs nothing
/// in accuracy and saves most of the fitting).
const FIT_STRIDE: usize = 16;

/// A line through the stamps of each scan's neighbours in `run` against their scan numbers
/// (relative to the window's centre, so the numbers stay small and exact), evaluated at the
/// scan.
///
/// When the stamps are ticks of `quantum_ns`, each true time lies within half a tick of its
/// stamp, so the true line lies inside a band one tick wide around all of them. The line
/// through the middle of the lines that fit such a band closes in on it as 1/n, where least
/// squares closes in as 1/√n and is biased by the slow sawtooth the ticks leave when the
/// period is nearly a whole number of ms. Where no band of one tick holds the stamps (a
/// motor that jitters, receive-time stamps), least squares is used.
fn fit_run(
    raw_ns: &[i64],
    run: &Run,
    half_window: usize,
    quantum_ns: Option<f64>,
    stamps: &mut [i64],
    periods: &mut [f64],
) {
    let n = run.numbers.len();
    if n < 3 || half_window == 0 {
        return;
    }
    let window_len = (2 * half_window + 1).min(n);
    let mut window: Vec<(f64, f64)> = Vec::with_capacity(window_len);
    let mut fitted: Option<(usize, Line)> = None;
    for p in 0..n {
        let centre = (p + FIT_STRIDE / 2) / FIT_STRIDE * FIT_STRIDE;
        let centre = centre.min(n - 1);
        if fitted.is_none_or(|(c, _)| c != centre) {
            // A full window wherever the run is long enough, shifted inward at its ends: a
            // line resting on points on one side only is poorly tied down.
            let lo = centre.saturating_sub(half_window).min(n - window_len);
            let (centre_k, centre_ns) = (run.numbers[centre], raw_ns[run.start + centre]);
            window.clear();
            window.extend((lo..lo + window_len).map(|q| {
                (
                    (run.numbers[q] - centre_k) as f64,
                    (raw_ns[run.start + q] - centre_ns) as f64,
                )
            }));
            fitted = least_squares(&window).map(|ls| {
                let line = quantum_ns
                    .and_then(|quantum| minimax(&window, ls, quantum))
                    .unwrap_or(ls);
                (centre, line)
            });
        }
        let Some((c, line)) = fitted else {
            continue;
        };
        let k = (run.numbers[p] - run.numbers[c]) as f64;
        let offset_ns = line.level_ns + line.slope_ns * k;
        stamps[run.start + p] = raw_ns[run.start + c] + offset_ns.round() as i64;
        periods[run.start + p] = line.slope_ns;
    }
}

/// A line `level + slope·k` through (scan number, stamp) points.
#[derive(Debug, Clone, Copy)]
struct Line {
    level_ns: f64,
    slope_ns: f64,
}

fn least_squares(points: &[(f64, f64)]) -> Option<Line> {
    let m = points.len() as f64;
    let (sk, ss, skk, sks) = points.iter().fold((0.0, 0.0, 0.0, 0.0), |acc, &(k, s)| {
        (acc.0 + k, acc.1 + s, acc.2 + k * k, acc.3 + k * s)
    });
    let det = m * skk - sk * sk;
    if det <= 0.0 {
        return None;
    }
    let slope_ns = (m * sks - sk * ss) / det;
    Some(Line {
        level_ns: (ss - slope_ns * sk) / m,
        slope_ns,
    })
}

/// The centre of the lines that keep every point within half a `quantum` (the true line is
/// one of them), if there are any: the middle of their slopes, then the middle of the levels
/// that slope allows. The band needed to hold the points is convex in the slope, so its
/// narrowest slope and the two slopes where it is one quantum wide are found by
/// golden-section search and bisection around the least-squares slope.
fn minimax(points: &[(f64, f64)], start: Line, quantum: f64) -> Option<Line> {
    let band = |slope: f64| {
        points
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &(k, s)| {
                let level = s - slope * k;
                (lo.min(level), hi.max(level))
            })
    };
    let fits = |slope: f64| {
        let (lo, hi) = band(slope);
        hi - lo <= quantum
    };
    let (k_min, k_max) = points
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| {
            (lo.min(p.0), hi.max(p.0))
        });
    let reach = 4.0 * quantum / (k_max - k_min).max(1.0);
    let narrowest = golden_section_min(
        |slope| {
            let (lo, hi) = band(slope);
            hi - lo
        },
        start.slope_ns - reach,
        start.slope_ns + reach,
    );
    if !fits(narrowest) {
        return None;
    }
    let lowest = bisect_edge(fits, narrowest, narrowest - reach);
    let highest = bisect_edge(fits, narrowest, narrowest + reach);
    let slope_ns = (lowest + highest) / 2.0;
    let (lo, hi) = band(slope_ns);
    Some(Line {
        level_ns: (lo + hi) / 2.0,
        slope_ns,
    })
}

/// Search steps: each narrows the interval by 0.618 (golden section) or 0.5 (bisection);
/// 40 take the slope to far below a nanosecond per scan.
const SEARCH_STEPS: usize = 40;

/// The minimum of a convex function on [a, b].
fn golden_section_min(f: impl Fn(f64) -> f64, mut a: f64, mut b: f64) -> f64 {
    const INVERSE_PHI: f64 = 0.618_033_988_749_895;
    for _ in 0..SEARCH_STEPS {
        let (c, d) = (b - INVERSE_PHI * (b - a), a + INVERSE_PHI * (b - a));
        if f(c) <= f(d) {
            b = d;
        } else {
            a = c;
        }
    }
    (a + b) / 2.0
}

/// The last point from `inside` (where `fits`) toward `outside` that still fits.
fn bisect_edge(fits: impl Fn(f64) -> bool, mut inside: f64, mut outside: f64) -> f64 {
    if fits(outside) {
        return outside;
    }
    for _ in 0..SEARCH_STEPS {
        let mid = (inside + outside) / 2.0;
        if fits(mid) {
            inside = mid;
        } else {
            outside = mid;
        }
    }
    inside
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Stamps of a train with period 25.0075 ms quantised to whole ms (as counter-derived
    /// stamps are), with a reset (a jump to a new phase) after `reset_at` scans.
    fn quantised_train(n: usize, reset_at: usize) -> (Vec<i64>, Vec<f64>) {
        let period_ns = 25.0075e6;
        let truth: Vec<f64> = (0..n)
            .map(|k| {
                let phase = if k >= reset_at {
                    7.3e9 + 0.4e6
                } else {
                    1e9 + 0.123e6
                };
                phase + k as f64 * period_ns
            })
            .collect();
        let quantised = truth
            .iter()
            .map(|t| ((t / 1e6).floor() * 1e6 + 0.5e6) as i64)
            .collect();
        (quantised, truth)
    }

    #[test]
    fn the_train_fit_places_stamps_between_counter_ticks() {
        let (raw, truth) = quantised_train(600, 300);
        let (stamps, periods) = smooth_train(&raw, 200, 25e6, Some(1e6));
        let worst_raw = raw
            .iter()
            .zip(&truth)
            .map(|(r, t)| (*r as f64 - t).abs())
            .fold(0.0, f64::max);
        let worst = stamps
            .iter()
            .zip(&truth)
            .map(|(s, t)| (*s as f64 - t).abs())
            .fold(0.0, f64::max);
        assert!(worst_raw > 0.45e6, "the input is quantised: {worst_raw}");
        assert!(worst < 15e3, "smoothed stamps off by {worst} ns");
        for p in periods {
            assert!((p - 25.0075e6).abs() < 2e3, "{p}");
        }
    }

    #[test]
    fn runs_break_at_resets_and_long_pauses() {
        let (raw, _) = quantised_train(10, 5);
        let r = runs(&raw, 25.0075e6);
        assert_eq!(r.len(), 2);
        assert_eq!((r[0].start, r[0].numbers.len()), (0, 5));
        assert_eq!((r[1].start, r[1].numbers.len()), (5, 5));
        // A one-scan hole keeps the run, and numbers skip it.
        let holed = [0, 25_000_000, 75_000_000, 100_000_000];
        let r = runs(&holed, 25e6);
        assert_eq!(r.len(), 1);
        assert_eq!(r[0].numbers, [0, 1, 3, 4]);
        assert_eq!(runs(&[5], 25e6).len(), 1);
        assert!(runs(&[], 25e6).is_empty());
    }

    #[test]
    fn too_few_scans_keep_their_stamps() {
        let (stamps, periods) = smooth_train(&[100, 25_000_100], 200, 25e6, Some(1e6));
        assert_eq!(stamps, [100, 25_000_100]);
        assert_eq!(periods, [25e6, 25e6]);
    }
}
