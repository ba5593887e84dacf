//! Ground truth: a bounded history of the true shaft angle, so the virtual laser can ask
//! "what was the tilt at time t" for a beam fired a little while ago.
//!
//! Samples are taken on a regular grid (1 ms by default) plus two at every instant the shaft
//! jumps (an ideal servo follows a step of its pulse at once): the angle just before and just
//! after. Between samples the angle is interpolated linearly; at a jump the later sample wins,
//! so the history reproduces a step exactly.

use std::collections::VecDeque;
use std::time::Duration;

/// One true shaft angle on the emulator's clock.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ShaftSample {
    /// Time since the emulator's epoch.
    pub time: Duration,
    /// The shaft's angle (the servo model of its position).
    pub angle_rad: f64,
}

/// The most recent shaft samples, oldest first, at most `capacity` of them.
#[derive(Debug, Clone, PartialEq)]
pub struct ShaftHistory {
    samples: VecDeque<ShaftSample>,
    capacity: usize,
}

impl ShaftHistory {
    /// An empty history keeping the last `capacity` samples (at least 2, so it can always
    /// interpolate).
    pub fn new(capacity: usize) -> Self {
        let capacity = capacity.max(2);
        Self {
            samples: VecDeque::with_capacity(capacity),
            capacity,
        }
    }

    /// Appends a sample; times must not decrease (a sample earlier than the last is dropped).
    pub fn push(&mut self, sample: ShaftSample) {
        if self
            .samples
            .back()
            .is_some_and(|last| sample.time < last.time)
        {
            return;
        }
        if self.samples.len() == self.capacity {
            self.samples.pop_front();
        }
        self.samples.push_back(sample);
    }

    /// The samples, oldest first.
    pub fn samples(&self) -> impl ExactSizeIterator<Item = &ShaftSample> {
        self.samples.iter()
    }

    /// The angle at `time`, interpolated between the samples and, after the last one,
    /// `current` (the shaft now, which the grid has not sampled yet); `None` outside that
    /// span.
    pub fn angle_rad_at(&self, time: Duration, current: ShaftSample) -> Option<f64> {
        let after = self.samples.partition_point(|sample| sample.time <= time);
        let before = self.samples.get(after.checked_sub(1)?)?;
        if before.time == time {
            return Some(before.angle_rad);
        }
        let next = self.samples.get(after).unwrap_or(&current);
        if time > next.time {
            return None;
        }
        let fraction = (time - before.time).as_secs_f64() / (next.time - before.time).as_secs_f64();
        Some(before.angle_rad + fraction * (next.angle_rad - before.angle_rad))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(time_ms: u64, angle_rad: f64) -> ShaftSample {
        ShaftSample {
            time: Duration::from_millis(time_ms),
            angle_rad,
        }
    }

    #[test]
    fn interpolates_inside_and_refuses_outside() {
        let mut history = ShaftHistory::new(10);
        history.push(sample(10, 0.0));
        history.push(sample(20, 1.0));
        let current = sample(24, 3.0);
        let at = |ms| history.angle_rad_at(Duration::from_millis(ms), current);
        assert_eq!(at(10), Some(0.0));
        assert_eq!(at(15), Some(0.5));
        assert_eq!(at(20), Some(1.0));
        assert_eq!(at(22), Some(2.0));
        assert_eq!(at(24), Some(3.0));
        assert_eq!(at(9), None);
        assert_eq!(at(25), None);
    }

    #[test]
    fn a_jump_is_a_step() {
        let mut history = ShaftHistory::new(10);
        for s in [
            sample(0, 0.0),
            sample(5, 0.0),
            sample(5, 2.0),
            sample(10, 2.0),
        ] {
            history.push(s);
        }
        let current = sample(10, 2.0);
        let at = |us| history.angle_rad_at(Duration::from_micros(us), current);
        assert_eq!(at(4999), Some(0.0));
        assert_eq!(at(5000), Some(2.0));
        assert_eq!(at(7500), Some(2.0));
    }

    #[test]
    fn keeps_only_the_newest_and_ignores_the_past() {
        let mut history = ShaftHistory::new(3);
        for ms in 0..5 {
            history.push(sample(ms, ms as f64));
        }
        history.push(sample(1, 9.0));
        let times: Vec<u64> = history
            .samples()
            .map(|s| s.time.as_millis() as u64)
            .collect();
        assert_eq!(times, [2, 3, 4]);
        assert_eq!(
            history.angle_rad_at(Duration::from_millis(1), sample(4, 4.0)),
            None
        );
    }
}
