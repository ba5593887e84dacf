//! The polled command pulse as a function of time, and what the servo makes of its steps.
//!
//! The controller changes its output once per update ([`UPDATE_PERIOD`], 10 ms on the
//! Maestro), so a ramp is a staircase. A servo with a lag does not follow the steps: its
//! shaft runs along the staircase's mean, the ramp through the middle of its steps. Polled
//! once per update, the linear interpolation of the polls is already a ramp (through the
//! polls' phase, which the record cannot tell from the steps' — the lag absorbs it, up to
//! ± half an update); polled faster, the interpolation is the staircase itself, and fitting
//! a delay to it leaves each step's jump as a tear in the sweep and a lag the data can
//! hardly pin (the residuals are flat in it between the jumps). [`CommandTrack::smoothed`]
//! therefore averages the command over a window of the lag, up to one update
//! ([`smoothing_window_s`]): an ideal servo (no lag) follows the staircase, a real one its
//! mean — the same for the rig model's replay (`super::tilt`) and its calibration
//! (`scanrig_calib::scanner`), so the lag means the same in both.

use scanrig_devices::servo::maestro::UPDATE_PERIOD;

use super::search::partition_point_near;

/// The averaging window of a servo with `lag_s`: the lag itself, at most one controller
/// update, 0 for none.
pub fn smoothing_window_s(lag_s: f64) -> f64 {
    lag_s.clamp(0.0, UPDATE_PERIOD.as_secs_f64())
}

/// The polled command pulses of one recording, on seconds since its first poll.
#[derive(Debug, Clone)]
pub struct CommandTrack {
    epoch_ns: i64,
    t_s: Vec<f64>,
    /// NaN while the pulses were off.
    pulse_us: Vec<f64>,
    /// ∫ pulse dt from the first poll to each poll (µs·s), the pieces across a gap or with
    /// the pulses off counted as 0 (windows that touch them are refused anyway).
    integral: Vec<f64>,
    max_gap_s: f64,
}

impl CommandTrack {
    /// The track of `samples` (host-base ns, pulse µs or NaN; time order), not interpolated
    /// across polls more than `max_gap_s` apart.
    pub fn new(samples: impl Iterator<Item = (i64, f64)>, max_gap_s: f64) -> CommandTrack {
        let samples: Vec<(i64, f64)> = samples.collect();
        let epoch_ns = samples.first().map_or(0, |s| s.0);
        let t_s: Vec<f64> = samples
            .iter()
            .map(|s| (s.0 - epoch_ns) as f64 * 1e-9)
            .collect();
        let pulse_us: Vec<f64> = samples.iter().map(|s| s.1).collect();
        let mut integral = Vec::with_capacity(t_s.len());
        let mut total = 0.0;
        for i in 0..t_s.len() {
            if i > 0 {
                let piece = 0.5 * (pulse_us[i - 1] + pulse_us[i]) * (t_s[i] - t_s[i - 1]);
                if piece.is_finite() && t_s[i] - t_s[i - 1] <= max_gap_s {
                    total += piece;
                }
            }
            integral.push(total);
        }
        CommandTrack {
            epoch_ns,
            t_s,
            pulse_us,
            integral,
            max_gap_s,
        }
    }

    /// Seconds on this track of a host-base time.
    pub fn seconds(&self, t_ns: i64) -> f64 {
        (t_ns - self.epoch_ns) as f64 * 1e-9
    }

    /// The piece of the record `t` falls in (its first poll's index), if the pulse is defined
    /// there.
    fn piece(&self, t: f64) -> Option<usize> {
        self.piece_before(self.t_s.partition_point(|&s| s <= t))
    }

    /// [`Self::piece`] of a time whose first poll after it is `after`.
    fn piece_before(&self, after: usize) -> Option<usize> {
        let i = after.checked_sub(1)?;
        let t1 = *self.t_s.get(after)?;
        let ok = t1 - self.t_s[i] <= self.max_gap_s
            && !self.pulse_us[i].is_nan()
            && !self.pulse_us[after].is_nan();
        ok.then_some(i)
    }

    /// The linearly interpolated pulse at `t`; `None` outside the record, across a gap or
    /// while off.
    pub fn pulse(&self, t: f64) -> Option<f64> {
        self.interpolate(t).map(|(_, pulse)| pulse)
    }

    /// [`Self::pulse`] with the index of the poll at or before `t` it interpolates from.
    pub fn interpolate(&self, t: f64) -> Option<(usize, f64)> {
        self.interpolate_piece(t, self.piece(t)?)
    }

    /// [`Self::interpolate`] for a time near the last one asked: `near` holds where the
    /// search for that one ended, and is moved to where this one ends.
    pub fn interpolate_near(&self, t: f64, near: &mut usize) -> Option<(usize, f64)> {
        *near = partition_point_near(&self.t_s, *near, |&s| s <= t);
        self.interpolate_piece(t, self.piece_before(*near)?)
    }

    fn interpolate_piece(&self, t: f64, i: usize) -> Option<(usize, f64)> {
        let (t0, t1) = (self.t_s[i], self.t_s[i + 1]);
        let (p0, p1) = (self.pulse_us[i], self.pulse_us[i + 1]);
        Some((i, p0 + (t - t0) / (t1 - t0) * (p1 - p0)))
    }

    /// ∫ pulse dt from the first poll to `t`.
    fn integral_to(&self, t: f64) -> Option<f64> {
        let i = self.piece(t)?;
        Some(self.integral[i] + 0.5 * (self.pulse_us[i] + self.pulse(t)?) * (t - self.t_s[i]))
    }

    /// The mean pulse over `window_s` centred on `t` (the pulse itself for a window of 0);
    /// `None` unless the record covers it all.
    pub fn smoothed(&self, t: f64, window_s: f64) -> Option<f64> {
        if window_s <= 0.0 {
            return self.pulse(t);
        }
        let (a, b) = (t - 0.5 * window_s, t + 0.5 * window_s);
        if !self.covers(a, b) {
            return None;
        }
        Some((self.integral_to(b)? - self.integral_to(a)?) / window_s)
    }

    /// Whether the pulse is defined all the way from `a` to `b`.
    pub fn covers(&self, a: f64, b: f64) -> bool {
        let lo = self.t_s.partition_point(|&s| s <= a);
        let hi = self.t_s.partition_point(|&s| s < b);
        if lo == 0 || hi >= self.t_s.len() {
            return false;
        }
        (lo - 1..=hi).all(|i| {
            !self.pulse_us[i].is_nan()
                && (i == lo - 1 || self.t_s[i] - self.t_s[i - 1] <= self.max_gap_s)
        })
    }

    /// The command's mean speed from `a` to `b`, µs/s.
    pub fn speed(&self, a: f64, b: f64) -> Option<f64> {
        Some((self.pulse(b)? - self.pulse(a)?) / (b - a))
    }

    /// The direction the command last moved in before `t` (within two seconds, by more than
    /// half a µs), for a servo standing still: its deadband left the shaft short of the
    /// command that way. 0 if it did not move.
    pub fn last_direction(&self, t: f64) -> f64 {
        let Some(now) = self.pulse(t) else {
            return 0.0;
        };
        let end = self.t_s.partition_point(|&s| s <= t);
        for i in (0..end).rev() {
            if t - self.t_s[i] > 2.0 || self.pulse_us[i].is_nan() {
                break;
            }
            let d = now - self.pulse_us[i];
            if d.abs() > 0.5 {
                return d.signum();
            }
        }
        0.0
    }

    /// The median interval between polls, s (∞ with fewer than two).
    pub fn median_interval_s(&self) -> f64 {
        let mut gaps: Vec<f64> = self.t_s.windows(2).map(|w| w[1] - w[0]).collect();
        if gaps.is_empty() {
            return f64::INFINITY;
        }
        gaps.sort_by(f64::total_cmp);
        gaps[gaps.len() / 2]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 10 ms staircase of 3 µs steps polled every ms.
    fn staircase() -> CommandTrack {
        CommandTrack::new(
            (0..200).map(|ms| (ms * 1_000_000, 1500.0 + 3.0 * (ms / 10) as f64)),
            0.1,
        )
    }

    #[test]
    fn a_window_of_one_update_turns_the_staircase_into_its_mean_ramp() {
        let track = staircase();
        // Step k holds 1500 + 3k µs over [10k, 10k + 10) ms, the interpolation reaching it
        // over the millisecond before: the ramp through the steps' middles, 1500 + 0.3 µs/ms
        // · (t − 4.5 ms).
        for t_ms in [55.0, 60.0, 72.5, 101.3] {
            let mean = track.smoothed(t_ms * 1e-3, 0.010).unwrap();
            let ramp = 1500.0 + 0.3 * (t_ms - 4.5);
            assert!((mean - ramp).abs() < 1e-6, "{t_ms} ms: {mean} vs {ramp}");
        }
        // No window: the staircase.
        assert_eq!(track.smoothed(0.0555, 0.0), Some(1515.0));
    }

    #[test]
    fn windows_beyond_the_record_or_across_pulses_off_are_refused() {
        let track = staircase();
        assert_eq!(track.smoothed(0.002, 0.010), None);
        assert_eq!(track.smoothed(0.197, 0.010), None);
        let off = CommandTrack::new(
            (0..100).map(|ms| {
                let pulse = if ms == 50 { f64::NAN } else { 1500.0 };
                (ms * 1_000_000, pulse)
            }),
            0.1,
        );
        assert_eq!(off.smoothed(0.052, 0.010), None);
        assert!((off.smoothed(0.030, 0.010).unwrap() - 1500.0).abs() < 1e-9);
    }

    #[test]
    fn the_window_is_the_lag_up_to_one_update() {
        assert_eq!(smoothing_window_s(0.0), 0.0);
        assert_eq!(smoothing_window_s(-0.01), 0.0);
        assert_eq!(smoothing_window_s(0.004), 0.004);
        assert_eq!(smoothing_window_s(0.020), 0.010);
    }
}
