//! The online estimator the recorder stamps `/urg/scan` with: causal, bounded memory, O(1)
//! per scan.
//!
//! Per epoch it fits one line `y = a + b·x` (see [`super::model`]) plus the envelope delay
//! `D`, by weighted least squares over
//! * the kept TM1 points of the last few bursts (the only absolute anchor),
//! * envelope points (earliest arrival of each block of scans), accumulated with exponential
//!   forgetting so memory stays constant while drift is tracked over minutes,
//! * a prior on the slope, so the first burst alone gives an estimate (drift 0).
//!
//! The fit is redone after each burst and each completed block (a 3×3 solve); a scan is
//! stamped from the current fit. Envelope points far above the line (a USB stall delaying a
//! whole block) are gated out. After a counter reset the new epoch starts with the old slope
//! and delay as priors, so scans keep being stamped (from the envelope alone) until the next
//! burst re-anchors the offset.

use std::collections::VecDeque;

use super::ClockError;
use super::model::{
    BlockMin, FitConfig, Frame, Point, Tm1Point, burst_points, drift_ppm, drift_std_dev_ppm,
};
use super::normal::{NormalEquations, Solution};
use super::quality::{ClockQuality, rms_and_max};
use super::sample::{ClockSample, ScanArrival};
use super::unwrap::{DeviceTime, Unwrapped, Unwrapper};

/// Parameter indices of the line fit.
const A: usize = 0;
const B: usize = 1;
const D: usize = 2;
const PARAMS: usize = 3;

/// Weight of the placeholder prior that keeps `D` determined before any envelope point
/// exists (σ = 1 s); it never influences a stamp, which does not use `D`.
const UNOBSERVED_DELAY_WEIGHT: f64 = 1e-18;

/// Tuning of the online estimator.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OnlineConfig {
    /// What both estimators share.
    pub fit: FitConfig,
    /// Bursts whose TM1 points stay in the fit. More bursts pin the slope better from TM1
    /// alone; fewer follow a changing drift faster.
    pub bursts_remembered: usize,
    /// Effective number of envelope points remembered (forgetting factor 1 − 1/N). At 40 scans/s
    /// and 32-scan blocks, 256 points ≈ 200 s: long enough for a sub-ppm slope, short enough
    /// to follow temperature drift.
    pub envelope_memory_points: f64,
    /// An envelope point more than this above the fitted envelope is taken for a stalled
    /// transfer and ignored.
    pub envelope_gate_ns: f64,
    /// After this many gated points in a row, the next one is accepted anyway, so a real
    /// change of the clock cannot lock the estimator out.
    pub max_gated_in_a_row: usize,
}

impl Default for OnlineConfig {
    fn default() -> Self {
        Self {
            fit: FitConfig::default(),
            bursts_remembered: 8,
            envelope_memory_points: 256.0,
            envelope_gate_ns: 5e6,
            max_gated_in_a_row: 8,
        }
    }
}

/// Causal device→host clock estimator for one URG.
///
/// Feed it every TM1 burst ([`Self::add_burst`]) and every scan ([`Self::on_scan`]) in the
/// order they arrive.
#[derive(Debug, Clone)]
pub struct OnlineClock {
    config: OnlineConfig,
    unwrapper: Unwrapper,
    epoch: Option<Epoch>,
    last_innovation_ns: Option<f64>,
}

/// What an epoch inherits from its predecessor.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Prior {
    slope_ns_per_ms: f64,
    delay_ns: Option<f64>,
}

#[derive(Debug, Clone)]
struct Epoch {
    id: u32,
    frame: Frame,
    prior: Prior,
    bursts: VecDeque<Vec<Tm1Point>>,
    envelope: NormalEquations,
    block: BlockMin,
    gated_in_a_row: usize,
    fit: Option<Solution>,
}

impl OnlineClock {
    /// An estimator that has seen nothing.
    pub fn new(config: OnlineConfig) -> Self {
        Self {
            unwrapper: Unwrapper::new(config.fit.unwrap),
            config,
            epoch: None,
            last_innovation_ns: None,
        }
    }

    /// Takes one sync burst (all its TM1 exchanges, in send order) and refits.
    ///
    /// Fails with [`ClockError::EmptyBurst`] when no sample has a valid round trip.
    pub fn add_burst(&mut self, burst: &[ClockSample]) -> Result<(), ClockError> {
        let mut samples = Vec::with_capacity(burst.len());
        let mut times = Vec::with_capacity(burst.len());
        for sample in burst.iter().filter(|s| s.round_trip_ns().is_some()) {
            let unwrapped = self.observe(sample.device_ms, sample.host_mid_ns());
            if unwrapped.starts_epoch {
                samples.clear();
                times.clear();
            }
            samples.push(*sample);
            times.push(unwrapped.time);
        }
        let config = self.config;
        let Some(epoch) = self.epoch.as_mut().filter(|_| !samples.is_empty()) else {
            return Err(ClockError::EmptyBurst);
        };
        let points = burst_points(&samples, &times, config.fit.keep_per_burst, &epoch.frame);
        if let Some(fit) = &epoch.fit {
            let (sum, weight) = points.iter().fold((0.0, 0.0), |(s, w), p| {
                let wi = p.sigma_ns.powi(-2);
                (s + wi * (p.at.y_ns - line_at(fit, p.at.x_ms)), w + wi)
            });
            self.last_innovation_ns = (weight > 0.0).then(|| sum / weight);
        }
        epoch.bursts.push_back(points);
        while epoch.bursts.len() > config.bursts_remembered.max(1) {
            epoch.bursts.pop_front();
        }
        epoch.refit(&config);
        Ok(())
    }

    /// Takes one scan and returns the host time of its step 0, in ns on the host base.
    ///
    /// Fails with [`ClockError::NotSynchronised`] until a burst has anchored the clock (the
    /// scan still informs later estimates).
    pub fn on_scan(&mut self, scan: ScanArrival) -> Result<i64, ClockError> {
        let unwrapped = self.observe(scan.device_ms, scan.host_recv_ns);
        let config = self.config;
        let Some(epoch) = self.epoch.as_mut() else {
            return Err(ClockError::NotSynchronised);
        };
        let x_ms = epoch.frame.x_ms(unwrapped.time.ms);
        let point = epoch.frame.point(x_ms, scan.host_recv_ns);
        epoch.add_scan(point, &config);
        let fit = epoch.fit.as_ref().ok_or(ClockError::NotSynchronised)?;
        Ok(epoch.frame.host_ns(x_ms, line_at(fit, x_ms)))
    }

    /// Quality of the current fit; `None` before the first burst.
    pub fn quality(&self) -> Option<ClockQuality> {
        let epoch = self.epoch.as_ref()?;
        let fit = epoch.fit.as_ref()?;
        let tm1: Vec<&Point> = epoch.bursts.iter().flatten().map(|p| &p.at).collect();
        let (rms, max) = rms_and_max(tm1.iter().map(|p| p.y_ns - line_at(fit, p.x_ms)));
        let slope = fit.params()[B];
        let slope_sigma = fit.variance(&unit(B)).sqrt();
        Some(ClockQuality {
            tm1_residual_rms_ns: rms,
            tm1_residual_max_ns: max,
            drift_ppm: drift_ppm(slope),
            drift_std_dev_ppm: drift_std_dev_ppm(slope, slope_sigma),
            tm1_samples_used: tm1.len(),
            envelope_points_used: (epoch.envelope.weight_sum()
                * self.config.fit.envelope_sigma_ns.powi(2))
            .round() as usize,
        })
    }

    /// The current epoch (0 until the first counter reset); `None` before any input.
    pub fn epoch(&self) -> Option<u32> {
        self.epoch.as_ref().map(|e| e.id)
    }

    /// How far the latest burst's midpoints were from the prediction just before it (weighted
    /// mean, ns): the error the stamps had at that moment. `None` until a burst followed a fit.
    pub fn last_innovation_ns(&self) -> Option<f64> {
        self.last_innovation_ns
    }

    /// Unwraps a counter value, opening a new epoch (with priors from the old one) on a reset.
    fn observe(&mut self, raw_ms: u32, host_ns: i64) -> Unwrapped {
        let unwrapped = self.unwrapper.push(raw_ms, host_ns);
        if unwrapped.starts_epoch {
            let prior = self.epoch.as_ref().map_or(
                Prior {
                    slope_ns_per_ms: 0.0,
                    delay_ns: None,
                },
                Epoch::successor_prior,
            );
            self.epoch = Some(Epoch::start(unwrapped.time, host_ns, prior, &self.config));
        }
        unwrapped
    }
}

impl Epoch {
    fn start(origin: DeviceTime, host_ns: i64, prior: Prior, config: &OnlineConfig) -> Self {
        let mut epoch = Self {
            id: origin.epoch,
            frame: Frame::new(origin.ms, host_ns),
            prior,
            bursts: VecDeque::new(),
            envelope: NormalEquations::new(PARAMS),
            block: BlockMin::new(config.fit.envelope_block_scans),
            gated_in_a_row: 0,
            fit: None,
        };
        epoch.refit(config);
        epoch
    }

    /// The slope and envelope delay this epoch leaves to the next: the same crystal and the
    /// same link, only the counter restarted.
    fn successor_prior(&self) -> Prior {
        let Some(fit) = &self.fit else {
            return self.prior;
        };
        let delay_ns = if self.envelope.weight_sum() > 0.0 {
            Some(fit.params()[D])
        } else {
            self.prior.delay_ns
        };
        Prior {
            slope_ns_per_ms: fit.params()[B],
            delay_ns,
        }
    }

    fn add_scan(&mut self, point: Point, config: &OnlineConfig) {
        let key = match &self.fit {
            Some(fit) => point.y_ns - line_at(fit, point.x_ms),
            None => point.y_ns - self.prior.slope_ns_per_ms * point.x_ms,
        };
        let Some(earliest) = self.block.push(point, key) else {
            return;
        };
        if let Some(fit) = self
            .fit
            .as_ref()
            .filter(|_| self.envelope.weight_sum() > 0.0)
        {
            let above_ns = earliest.y_ns - line_at(fit, earliest.x_ms) - fit.params()[D];
            if above_ns > config.envelope_gate_ns && self.gated_in_a_row < config.max_gated_in_a_row
            {
                self.gated_in_a_row += 1;
                return;
            }
        }
        self.gated_in_a_row = 0;
        let memory = config.envelope_memory_points.max(1.0);
        self.envelope.scale(1.0 - 1.0 / memory);
        self.envelope.add(
            &[(A, 1.0), (B, earliest.x_ms), (D, 1.0)],
            earliest.y_ns,
            config.fit.envelope_sigma_ns.powi(-2),
        );
        self.refit(config);
    }

    /// Refits the line; leaves no fit while nothing anchors the absolute offset (no TM1 and
    /// no inherited delay), and keeps the previous fit if the data are degenerate.
    fn refit(&mut self, config: &OnlineConfig) {
        let has_tm1 = self.bursts.iter().any(|b| !b.is_empty());
        if !has_tm1 && self.prior.delay_ns.is_none() {
            self.fit = None;
            return;
        }
        let mut normal = NormalEquations::new(PARAMS);
        for p in self.bursts.iter().flatten() {
            normal.add(&[(A, 1.0), (B, p.at.x_ms)], p.at.y_ns, p.sigma_ns.powi(-2));
        }
        normal.absorb(&self.envelope);
        normal.add(
            &[(B, 1.0)],
            self.prior.slope_ns_per_ms,
            config.fit.drift_prior_sigma_ppm.powi(-2),
        );
        match self.prior.delay_ns {
            Some(delay_ns) if !has_tm1 => {
                normal.add(&[(D, 1.0)], delay_ns, config.fit.envelope_sigma_ns.powi(-2));
            }
            _ if self.envelope.weight_sum() == 0.0 => {
                normal.add(&[(D, 1.0)], 0.0, UNOBSERVED_DELAY_WEIGHT);
            }
            _ => {}
        }
        if let Ok(fit) = normal.solve() {
            self.fit = Some(fit);
        }
    }
}

/// The fitted line's value at `x_ms`.
fn line_at(fit: &Solution, x_ms: f64) -> f64 {
    fit.params()[A] + fit.params()[B] * x_ms
}

fn unit(index: usize) -> [f64; PARAMS] {
    let mut c = [0.0; PARAMS];
    c[index] = 1.0;
    c
}
