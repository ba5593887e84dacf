//! The offline smoother for replay: the whole recording at once, split at counter resets.
//!
//! Per epoch the clock line `f` (see [`super::model`]) is continuous and piecewise linear,
//! with knots every `knot_spacing_ms` of device time, so a drift that wanders with temperature
//! over an hour-long recording is followed. Fitted by weighted least squares over
//! * every kept TM1 midpoint (the absolute level),
//! * the envelope points of all scans (the shape: one point per block of scans, thousands of
//!   them, hence a slope good to a fraction of a ppm),
//! * weak priors: drift near 0 (only matters when the data cannot tell) and small slope
//!   changes between segments (bridges gaps without scans).
//!
//! The fit is repeated a few times: each pass re-selects the block minima against the current
//! line, re-estimates the TM1 and envelope noise from the residuals (robustly, by the median
//! absolute deviation) and drops points beyond `outlier_sigmas`, e.g. blocks delayed by a USB
//! stall. An epoch without TM1 samples borrows the envelope delay of the epochs that have
//! them.

use super::ClockError;
use super::model::{
    BlockMin, FitConfig, Frame, Point, Tm1Point, burst_points, drift_ppm, drift_std_dev_ppm,
};
use super::normal::NormalEquations;
use super::quality::{ClockQuality, rms_and_max};
use super::sample::{ClockSample, ScanArrival, burst_ranges};
use super::unwrap::{DeviceTime, Unwrapper};
use crate::numerics::stats::median;

/// More segments than this per epoch and the spacing is widened: the solve is dense.
const MAX_SEGMENTS: usize = 1024;

/// Tuning of the offline smoother.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct OfflineConfig {
    /// What both estimators share.
    pub fit: FitConfig,
    /// Samples whose send times are further apart than this belong to different bursts.
    pub burst_gap_ns: i64,
    /// Device time between knots of the piecewise-linear line. Shorter follows drift changes
    /// faster but rests each slope on less data.
    pub knot_spacing_ms: f64,
    /// Prior spread of the slope change at a knot. Data outweigh it wherever there are scans;
    /// across a gap it makes the line continue straight.
    pub drift_change_sigma_ppm: f64,
    /// Fit passes (the first without outlier rejection).
    pub passes: usize,
    /// Points further than this many robust sigmas from the line are dropped.
    pub outlier_sigmas: f64,
}

impl Default for OfflineConfig {
    fn default() -> Self {
        Self {
            fit: FitConfig::default(),
            burst_gap_ns: 1_000_000_000,
            knot_spacing_ms: 300_000.0,
            drift_change_sigma_ppm: 2.0,
            passes: 3,
            outlier_sigmas: 5.0,
        }
    }
}

/// The smoothed clock of a whole recording.
#[derive(Debug, Clone)]
pub struct OfflineClock {
    epochs: Vec<EpochFit>,
    scan_stamps_ns: Vec<i64>,
}

/// The clock model of one epoch and how well it fits.
#[derive(Debug, Clone)]
pub struct EpochFit {
    /// Epoch number, as in [`DeviceTime::epoch`].
    pub epoch: u32,
    /// Segments of the piecewise-linear line.
    pub segments: usize,
    /// Fitted envelope delay: minimum arrival delay of a scan after its step 0 (plus the
    /// block-minimum bias); `None` without scans.
    pub min_delay_ns: Option<f64>,
    /// False when the epoch had no TM1 sample and its offset rests on another epoch's delay.
    pub anchored_by_tm1: bool,
    /// Fit quality within the epoch.
    pub quality: ClockQuality,
    frame: Frame,
    line: PiecewiseLine,
}

impl OfflineClock {
    /// Fits the recorded TM1 samples and scan arrivals (each in recorded order).
    ///
    /// Fails with [`ClockError::NoTm1Samples`] without a valid TM1 sample, and with
    /// [`ClockError::UnanchoredEpoch`] when an epoch has no TM1 sample and no other epoch has
    /// both TM1 samples and scans to lend it the scan delay.
    pub fn fit(
        samples: &[ClockSample],
        scans: &[ScanArrival],
        config: &OfflineConfig,
    ) -> Result<Self, ClockError> {
        let timeline = Timeline::unwrap(samples, scans, config);
        if timeline.epochs.iter().all(|e| e.tm1.is_empty()) {
            return Err(ClockError::NoTm1Samples);
        }
        let mut fits: Vec<Option<EpochFit>> = Vec::with_capacity(timeline.epochs.len());
        for (id, data) in (0u32..).zip(&timeline.epochs) {
            fits.push(if data.tm1.is_empty() {
                None
            } else {
                Some(data.fit(id, None, config)?)
            });
        }
        let lent_delay = pooled_delay(fits.iter().flatten());
        let mut epochs = Vec::with_capacity(fits.len());
        for ((id, data), fit) in (0u32..).zip(&timeline.epochs).zip(fits) {
            epochs.push(match fit {
                Some(fit) => fit,
                None => {
                    let delay = lent_delay.ok_or(ClockError::UnanchoredEpoch { epoch: id })?;
                    data.fit(id, Some(delay), config)?
                }
            });
        }
        let scan_stamps_ns = timeline
            .scan_times
            .iter()
            .map(|t| stamp(&epochs, *t))
            .collect::<Result<_, _>>()?;
        Ok(Self {
            epochs,
            scan_stamps_ns,
        })
    }

    /// Host time of step 0 of each input scan, ns on the host base, in input order.
    pub fn scan_stamps_ns(&self) -> &[i64] {
        &self.scan_stamps_ns
    }

    /// Host time of an unwrapped device time (the centre of its millisecond). The time must be
    /// unwrapped as the fit did: by an [`Unwrapper`] fed the recording's observations in host
    /// order.
    pub fn host_ns(&self, time: DeviceTime) -> Result<i64, ClockError> {
        stamp(&self.epochs, time)
    }

    /// One fit per epoch, in epoch order.
    pub fn epochs(&self) -> &[EpochFit] {
        &self.epochs
    }

    /// The epochs' quality figures pooled (see [`ClockQuality::pooled`]).
    pub fn quality(&self) -> ClockQuality {
        let parts: Vec<ClockQuality> = self.epochs.iter().map(|e| e.quality).collect();
        // `fit` never builds a clock without epochs, since it needs a TM1 sample.
        ClockQuality::pooled(&parts).unwrap_or(ClockQuality {
            tm1_residual_rms_ns: 0.0,
            tm1_residual_max_ns: 0.0,
            drift_ppm: 0.0,
            drift_std_dev_ppm: f64::INFINITY,
            tm1_samples_used: 0,
            envelope_points_used: 0,
        })
    }
}

fn stamp(epochs: &[EpochFit], time: DeviceTime) -> Result<i64, ClockError> {
    let fit = usize::try_from(time.epoch)
        .ok()
        .and_then(|i| epochs.get(i))
        .ok_or(ClockError::UnknownEpoch { epoch: time.epoch })?;
    let x_ms = fit.frame.x_ms(time.ms);
    Ok(fit.frame.host_ns(x_ms, fit.line.at(x_ms)))
}

/// Inverse-variance mean of the envelope delays of the given fits, with its sigma.
fn pooled_delay<'a>(fits: impl Iterator<Item = &'a EpochFit>) -> Option<(f64, f64)> {
    let (sum, weight) = fits
        .filter_map(|f| Some((f.min_delay_ns?, f.line.delay_sigma_ns?)))
        .fold((0.0, 0.0), |(s, w), (d, sigma)| {
            let wi = sigma.max(MIN_ENVELOPE_SIGMA_NS).powi(-2);
            (s + d * wi, w + wi)
        });
    (weight > 0.0).then(|| (sum / weight, weight.sqrt().recip()))
}

/// All observations unwrapped and sorted into epochs, in their own coordinates.
struct Timeline {
    epochs: Vec<EpochData>,
    scan_times: Vec<DeviceTime>,
}

struct EpochData {
    frame: Frame,
    tm1: Vec<Tm1Point>,
    scans: Vec<Point>,
}

impl Timeline {
    fn unwrap(samples: &[ClockSample], scans: &[ScanArrival], config: &OfflineConfig) -> Self {
        let valid: Vec<ClockSample> = samples
            .iter()
            .filter(|s| s.round_trip_ns().is_some())
            .copied()
            .collect();
        // Feed the unwrapper in host order: samples at their midpoints, scans at arrival.
        let mut order: Vec<(i64, Observed)> = valid
            .iter()
            .enumerate()
            .map(|(i, s)| (s.host_mid_ns(), Observed::Sample(i)))
            .chain(
                (0..scans.len())
                    .zip(scans)
                    .map(|(i, s)| (s.host_recv_ns, Observed::Scan(i))),
            )
            .collect();
        order.sort_by_key(|&(host_ns, _)| host_ns);
        let mut unwrapper = Unwrapper::new(config.fit.unwrap);
        let mut frames: Vec<Frame> = Vec::new();
        let unset = DeviceTime { epoch: 0, ms: 0 };
        let mut sample_times = vec![unset; valid.len()];
        let mut scan_times = vec![unset; scans.len()];
        for (host_ns, observed) in order {
            let (raw_ms, slot) = match observed {
                Observed::Sample(i) => (valid[i].device_ms, &mut sample_times[i]),
                Observed::Scan(i) => (scans[i].device_ms, &mut scan_times[i]),
            };
            let unwrapped = unwrapper.push(raw_ms, host_ns);
            if unwrapped.starts_epoch {
                frames.push(Frame::new(unwrapped.time.ms, host_ns));
            }
            *slot = unwrapped.time;
        }
        let epochs = (0u32..)
            .zip(frames)
            .map(|(id, frame)| {
                let (in_epoch, times): (Vec<ClockSample>, Vec<DeviceTime>) = valid
                    .iter()
                    .zip(&sample_times)
                    .filter(|(_, t)| t.epoch == id)
                    .map(|(s, t)| (*s, *t))
                    .unzip();
                let tm1 = burst_ranges(&in_epoch, config.burst_gap_ns)
                    .into_iter()
                    .flat_map(|range| {
                        burst_points(
                            &in_epoch[range.clone()],
                            &times[range],
                            config.fit.keep_per_burst,
                            &frame,
                        )
                    })
                    .collect();
                let scans = scans
                    .iter()
                    .zip(&scan_times)
                    .filter(|(_, t)| t.epoch == id)
                    .map(|(s, t)| frame.point(frame.x_ms(t.ms), s.host_recv_ns))
                    .collect();
                EpochData { frame, tm1, scans }
            })
            .collect();
        Self { epochs, scan_times }
    }
}

/// Which input an observation came from, by index.
#[derive(Debug, Clone, Copy)]
enum Observed {
    Sample(usize),
    Scan(usize),
}

impl EpochData {
    /// The robust multi-pass fit of one epoch; `lent_delay` (value, sigma) anchors an epoch
    /// without TM1 samples.
    fn fit(
        &self,
        epoch: u32,
        lent_delay: Option<(f64, f64)>,
        config: &OfflineConfig,
    ) -> Result<EpochFit, ClockError> {
        let all_x = self.tm1.iter().map(|p| &p.at).chain(&self.scans);
        let knots = Knots::spanning(all_x, config.knot_spacing_ms);
        let mut noise = Noise {
            tm1_scale: 1.0,
            envelope_ns: config.fit.envelope_sigma_ns,
        };
        let mut fitted: Option<(PiecewiseLine, Vec<Tm1Point>, Vec<Point>)> = None;
        for _ in 0..config.passes.max(1) {
            let line = fitted.as_ref().map(|(line, _, _)| line);
            let envelope = self.envelope(line, config.fit.envelope_block_scans);
            let (tm1, env) = match line {
                None => (self.tm1.clone(), envelope),
                Some(line) => (
                    keep_inliers(&self.tm1, |p| line.tm1_normalised(p, &noise), config),
                    keep_inliers(&envelope, |p| line.env_normalised(p, &noise), config),
                ),
            };
            if tm1.is_empty() && (env.is_empty() || lent_delay.is_none()) {
                return Err(ClockError::UnanchoredEpoch { epoch });
            }
            let problem = Problem {
                knots,
                tm1: &tm1,
                env: &env,
                lent_delay,
            };
            let line = problem.solve(&noise, config)?;
            noise = Noise {
                tm1_scale: robust_sigma(
                    tm1.iter().map(|p| line.tm1_normalised(p, &UNIT_NOISE)),
                    noise.tm1_scale,
                    MIN_TM1_SCALE,
                ),
                envelope_ns: robust_sigma(
                    env.iter().map(|p| line.env_normalised(p, &UNIT_NOISE)),
                    noise.envelope_ns,
                    MIN_ENVELOPE_SIGMA_NS,
                ),
            };
            fitted = Some((line, tm1, env));
        }
        let (line, tm1, env) = fitted.ok_or(ClockError::Singular)?;
        let (rms, max) = rms_and_max(tm1.iter().map(|p| p.at.y_ns - line.at(p.at.x_ms)));
        let (slope, slope_sigma) = line.mean_slope;
        Ok(EpochFit {
            epoch,
            segments: knots.segments,
            min_delay_ns: line.delay_ns,
            anchored_by_tm1: !self.tm1.is_empty(),
            quality: ClockQuality {
                tm1_residual_rms_ns: rms,
                tm1_residual_max_ns: max,
                drift_ppm: drift_ppm(slope),
                drift_std_dev_ppm: drift_std_dev_ppm(slope, slope_sigma),
                tm1_samples_used: tm1.len(),
                envelope_points_used: env.len(),
            },
            frame: self.frame,
            line,
        })
    }

    /// The earliest-arriving scan of each block, judged against `line` (or the nominal rate
    /// before the first pass). An epoch too short for one full block still gives its single
    /// earliest scan, so it can be anchored.
    fn envelope(&self, line: Option<&PiecewiseLine>, block_scans: usize) -> Vec<Point> {
        let key = |p: &Point| line.map_or(p.y_ns, |l| p.y_ns - l.at(p.x_ms));
        let mut blocks = BlockMin::new(block_scans);
        let mut points: Vec<Point> = self
            .scans
            .iter()
            .filter_map(|p| blocks.push(*p, key(p)))
            .collect();
        if points.is_empty() {
            points.extend(self.scans.iter().min_by(|a, b| key(a).total_cmp(&key(b))));
        }
        points
    }
}

/// The noise levels a pass weights with, re-estimated from the residuals after each pass.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Noise {
    /// Factor on each TM1 point's own σ (1 when the delay model is right).
    tm1_scale: f64,
    /// σ of an envelope point.
    envelope_ns: f64,
}

/// Noise that leaves residuals as they are (TM1 in units of their own σ, envelope in ns).
const UNIT_NOISE: Noise = Noise {
    tm1_scale: 1.0,
    envelope_ns: 1.0,
};

/// Estimates never go below these: with a 1 ms counter, tighter is self-deception.
const MIN_TM1_SCALE: f64 = 0.2;
const MIN_ENVELOPE_SIGMA_NS: f64 = 0.1e6;

/// The items whose normalised residual is within `outlier_sigmas`; all of them if none is.
fn keep_inliers<T: Clone>(
    items: &[T],
    normalised: impl Fn(&T) -> f64,
    config: &OfflineConfig,
) -> Vec<T> {
    let inliers: Vec<T> = items
        .iter()
        .filter(|p| normalised(p).abs() <= config.outlier_sigmas)
        .cloned()
        .collect();
    if inliers.is_empty() {
        items.to_vec()
    } else {
        inliers
    }
}

/// 1.4826 × median absolute deviation (σ of a normal distribution), not below `floor`;
/// `fallback` when there are too few residuals to tell.
fn robust_sigma(residuals: impl Iterator<Item = f64>, fallback: f64, floor: f64) -> f64 {
    const MIN_COUNT: usize = 5;
    let mut r: Vec<f64> = residuals.collect();
    if r.len() < MIN_COUNT {
        return fallback;
    }
    let centre = median(&mut r).unwrap_or(0.0);
    let mut deviations: Vec<f64> = r.iter().map(|v| (v - centre).abs()).collect();
    (1.4826 * median(&mut deviations).unwrap_or(0.0)).max(floor)
}

/// Evenly spaced knots over an epoch's device time.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Knots {
    start_ms: f64,
    step_ms: f64,
    segments: usize,
}

impl Knots {
    fn spanning<'a>(points: impl Iterator<Item = &'a Point>, spacing_ms: f64) -> Self {
        let (lo, hi) = points.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| {
            (lo.min(p.x_ms), hi.max(p.x_ms))
        });
        let (lo, span_ms) = if lo <= hi { (lo, hi - lo) } else { (0.0, 0.0) };
        let wanted = (span_ms / spacing_ms).ceil();
        let segments = if wanted.is_finite() && wanted >= 1.0 {
            (wanted as usize).min(MAX_SEGMENTS)
        } else {
            1
        };
        Self {
            start_ms: lo,
            step_ms: (span_ms / segments as f64).max(1.0),
            segments,
        }
    }

    fn values(&self) -> usize {
        self.segments + 1
    }

    /// The two knot values `f(x)` interpolates (or extrapolates) between, with their weights.
    fn basis(&self, x_ms: f64) -> [(usize, f64); 2] {
        let u = (x_ms - self.start_ms) / self.step_ms;
        let last_segment = (self.segments - 1) as f64;
        // `as` maps NaN to 0; clamping makes x outside the knots extrapolate the end segments.
        let i = u.floor().clamp(0.0, last_segment) as usize;
        let t = u - i as f64;
        [(i, 1.0 - t), (i + 1, t)]
    }
}

/// One least-squares problem: the data of a pass and the priors.
struct Problem<'a> {
    knots: Knots,
    tm1: &'a [Tm1Point],
    env: &'a [Point],
    lent_delay: Option<(f64, f64)>,
}

impl Problem<'_> {
    fn solve(&self, noise: &Noise, config: &OfflineConfig) -> Result<PiecewiseLine, ClockError> {
        let knots = self.knots;
        let values = knots.values();
        let delay = (!self.env.is_empty()).then_some(values);
        let mut normal = NormalEquations::new(values + usize::from(delay.is_some()));
        for p in self.tm1 {
            let sigma_ns = p.sigma_ns * noise.tm1_scale;
            normal.add(&knots.basis(p.at.x_ms), p.at.y_ns, sigma_ns.powi(-2));
        }
        if let Some(d) = delay {
            for p in self.env {
                let [v0, v1] = knots.basis(p.x_ms);
                normal.add(&[v0, v1, (d, 1.0)], p.y_ns, noise.envelope_ns.powi(-2));
            }
            if let (true, Some((delay_ns, sigma_ns))) = (self.tm1.is_empty(), self.lent_delay) {
                normal.add(&[(d, 1.0)], delay_ns, sigma_ns.powi(-2));
            }
        }
        let per_step = knots.step_ms.recip();
        for i in 0..knots.segments {
            let slope = [(i, -per_step), (i + 1, per_step)];
            normal.add(&slope, 0.0, config.fit.drift_prior_sigma_ppm.powi(-2));
        }
        for i in 1..knots.segments {
            let change = [(i - 1, per_step), (i, -2.0 * per_step), (i + 1, per_step)];
            normal.add(&change, 0.0, config.drift_change_sigma_ppm.powi(-2));
        }
        let solution = normal.solve()?;
        let mut mean_slope = vec![0.0; values + usize::from(delay.is_some())];
        let span_ms = knots.step_ms * knots.segments as f64;
        mean_slope[0] = -span_ms.recip();
        mean_slope[values - 1] += span_ms.recip();
        let slope: f64 = mean_slope
            .iter()
            .zip(solution.params())
            .map(|(c, v)| c * v)
            .sum();
        Ok(PiecewiseLine {
            knots,
            values: solution.params()[..values].to_vec(),
            delay_ns: delay.map(|d| solution.params()[d]),
            delay_sigma_ns: delay.map(|d| solution.variance(&unit(mean_slope.len(), d)).sqrt()),
            mean_slope: (slope, solution.variance(&mean_slope).sqrt()),
        })
    }
}

fn unit(n: usize, index: usize) -> Vec<f64> {
    let mut c = vec![0.0; n];
    c[index] = 1.0;
    c
}

/// A fitted clock line of one epoch.
#[derive(Debug, Clone, PartialEq)]
struct PiecewiseLine {
    knots: Knots,
    values: Vec<f64>,
    delay_ns: Option<f64>,
    delay_sigma_ns: Option<f64>,
    /// Slope from first to last knot, ns per ms, and its standard error.
    mean_slope: (f64, f64),
}

impl PiecewiseLine {
    fn at(&self, x_ms: f64) -> f64 {
        self.knots
            .basis(x_ms)
            .iter()
            .map(|&(i, w)| w * self.values.get(i).copied().unwrap_or(0.0))
            .sum()
    }

    /// A TM1 residual in units of the point's σ under `noise`.
    fn tm1_normalised(&self, p: &Tm1Point, noise: &Noise) -> f64 {
        (p.at.y_ns - self.at(p.at.x_ms)) / (p.sigma_ns * noise.tm1_scale)
    }

    /// An envelope residual (above the fitted envelope) in units of `noise.envelope_ns`.
    fn env_normalised(&self, p: &Point, noise: &Noise) -> f64 {
        (p.y_ns - self.at(p.x_ms) - self.delay_ns.unwrap_or(0.0)) / noise.envelope_ns
    }
}
