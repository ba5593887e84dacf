//! The sweep schedule: what to command the servo, given what the controller reports.
//!
//! Pure: each [`Schedule::update`] takes one poll of the controller (and the laser's scan
//! count) and returns the actions to take, so the schedule is tested without hardware.
//!
//! * Nodding: the Maestro's speed limit makes the commanded pulse ramp at the configured tilt
//!   rate between the two angles; a sweep ends when the controller reports the end reached.
//! * Step-and-scan: move to each angle at full speed, wait for the controller to stop plus a
//!   settling time, take N scans, move on; the list reverses at each end.

use super::config::{SweepConfig, SweepMode};
use scanrig_core::rig::ScannerMechanics;

/// Something for the servo thread to do.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Action {
    /// Set the controller's speed limit, (¼ µs)/(10 ms); 0 = unlimited.
    SetSpeed(u16),
    /// Move toward a pulse; `angle_rad` through the nominal servo model.
    SetTarget {
        target_quarter_us: u16,
        angle_rad: f64,
    },
    /// A sweep starts now.
    SweepStart(SweepBounds),
    /// A sweep ended now.
    SweepEnd(SweepBounds),
}

/// One sweep's index and angles.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SweepBounds {
    pub index: u32,
    pub start_angle_rad: f64,
    pub end_angle_rad: f64,
}

/// One poll of the controller.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Observation {
    pub now_ns: i64,
    pub position_quarter_us: u16,
    pub moving: bool,
    /// Scans the laser has delivered so far.
    pub scans: u64,
}

#[derive(Debug, Clone, PartialEq)]
enum State {
    Start,
    /// Moving at full speed to the first angle.
    Approach,
    /// Nodding toward `targets[to]`.
    Nod {
        to: usize,
    },
    /// Step: moving to `targets[step]`.
    Move {
        step: usize,
    },
    Settle {
        step: usize,
        until_ns: i64,
    },
    Scan {
        step: usize,
        until_scans: u64,
    },
}

/// See the module docs.
#[derive(Debug, Clone)]
pub struct Schedule {
    mode: SweepMode,
    /// Nodding: [start, end]; step: every step's pulse from start to end.
    targets: Vec<u16>,
    mechanics: ScannerMechanics,
    speed: u16,
    settle_ns: i64,
    scans_per_step: u64,
    state: State,
    sweep: u32,
    /// Step mode walks `targets` backwards on odd sweeps.
    reversed: bool,
}

/// Why a sweep cannot be scheduled.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("sweep: {0}")]
pub struct ScheduleError(String);

impl Schedule {
    pub fn new(config: &SweepConfig, mechanics: ScannerMechanics) -> Result<Self, ScheduleError> {
        let pulse = |deg: f64| {
            mechanics
                .quarter_us_for_tilt(deg.to_radians())
                .filter(|&q| (2000..=12000).contains(&q))
                .ok_or_else(|| ScheduleError(format!("{deg}° is outside the servo's pulse range")))
        };
        let targets = match config.mode {
            SweepMode::Nodding => vec![pulse(config.start_deg)?, pulse(config.end_deg)?],
            SweepMode::Step => {
                let steps =
                    ((config.end_deg - config.start_deg).abs() / config.step_deg).floor() as usize;
                let sign = (config.end_deg - config.start_deg).signum();
                let mut targets: Vec<u16> = (0..=steps)
                    .map(|i| pulse(config.start_deg + sign * config.step_deg * i as f64))
                    .collect::<Result<_, _>>()?;
                targets.dedup();
                targets
            }
        };
        if targets.len() < 2 || targets.first() == targets.last() {
            return Err(ScheduleError("the two angles map to the same pulse".into()));
        }
        // (rad/s) / (rad/µs) = µs/s; × 4 (¼ µs) × 0.01 s per update.
        let units =
            config.speed_deg_per_s.to_radians() / mechanics.servo_gain_rad_per_us.abs() * 0.04;
        Ok(Self {
            mode: config.mode,
            targets,
            mechanics,
            speed: units.round().clamp(1.0, 10_000.0) as u16,
            settle_ns: (config.settle_s * 1e9) as i64,
            scans_per_step: u64::from(config.scans_per_step),
            state: State::Start,
            sweep: 0,
            reversed: false,
        })
    }

    pub fn mode(&self) -> SweepMode {
        self.mode
    }

    /// The tilt rate the nodding speed limit gives, rad/s (the limit's unit is coarse).
    pub fn nodding_rate_rad_per_s(&self) -> f64 {
        f64::from(self.speed) / 0.04 * self.mechanics.servo_gain_rad_per_us.abs()
    }

    /// Step mode: scans at each step; 0 when nodding.
    pub fn scans_per_step(&self) -> u32 {
        match self.mode {
            SweepMode::Nodding => 0,
            SweepMode::Step => u32::try_from(self.scans_per_step).unwrap_or(u32::MAX),
        }
    }

    /// Sweeps completed.
    pub fn sweeps_done(&self) -> u32 {
        match self.state {
            State::Start | State::Approach => 0,
            _ => self.sweep,
        }
    }

    /// The actions due after `seen`.
    pub fn update(&mut self, seen: Observation) -> Vec<Action> {
        let mut actions = Vec::new();
        let arrived = |target: u16| seen.position_quarter_us == target && !seen.moving;
        match self.state.clone() {
            State::Start => {
                actions.push(Action::SetSpeed(0));
                actions.push(self.target(self.targets[0]));
                self.state = State::Approach;
            }
            State::Approach if arrived(self.targets[0]) => {
                self.begin_sweep(&mut actions, seen);
            }
            State::Nod { to } if arrived(self.targets[to]) => {
                actions.push(Action::SweepEnd(self.bounds()));
                self.sweep += 1;
                self.reversed = !self.reversed;
                self.begin_sweep(&mut actions, seen);
            }
            State::Move { step } if arrived(self.step_target(step)) => {
                self.state = State::Settle {
                    step,
                    until_ns: seen.now_ns + self.settle_ns,
                };
            }
            State::Settle { step, until_ns } if seen.now_ns >= until_ns => {
                self.state = State::Scan {
                    step,
                    until_scans: seen.scans + self.scans_per_step,
                };
            }
            State::Scan { step, until_scans } if seen.scans >= until_scans => {
                if step + 1 < self.targets.len() {
                    actions.push(self.target(self.step_target(step + 1)));
                    self.state = State::Move { step: step + 1 };
                } else {
                    actions.push(Action::SweepEnd(self.bounds()));
                    self.sweep += 1;
                    self.reversed = !self.reversed;
                    self.begin_sweep(&mut actions, seen);
                }
            }
            _ => {}
        }
        actions
    }

    fn begin_sweep(&mut self, actions: &mut Vec<Action>, seen: Observation) {
        actions.push(Action::SweepStart(self.bounds()));
        match self.mode {
            SweepMode::Nodding => {
                let to = if self.reversed { 0 } else { 1 };
                actions.push(Action::SetSpeed(self.speed));
                actions.push(self.target(self.targets[to]));
                self.state = State::Nod { to };
            }
            SweepMode::Step => {
                // The sweep starts where the last one ended: scan there first.
                actions.push(Action::SetSpeed(0));
                self.state = State::Settle {
                    step: 0,
                    until_ns: seen.now_ns + self.settle_ns,
                };
            }
        }
    }

    fn step_target(&self, step: usize) -> u16 {
        let i = if self.reversed {
            self.targets.len() - 1 - step
        } else {
            step
        };
        self.targets[i]
    }

    fn bounds(&self) -> SweepBounds {
        let (first, last) = (self.targets[0], self.targets[self.targets.len() - 1]);
        let (from, to) = if self.reversed {
            (last, first)
        } else {
            (first, last)
        };
        SweepBounds {
            index: self.sweep,
            start_angle_rad: self.mechanics.tilt_rad_from_quarter_us(from),
            end_angle_rad: self.mechanics.tilt_rad_from_quarter_us(to),
        }
    }

    fn target(&self, target_quarter_us: u16) -> Action {
        Action::SetTarget {
            target_quarter_us,
            angle_rad: self.mechanics.tilt_rad_from_quarter_us(target_quarter_us),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use scanrig_devices::servo::maestro::ChannelLimiter;

    /// Runs a schedule against the Maestro's own limiter for `ticks` 10 ms updates, counting
    /// one scan per 25 ms.
    fn run(config: &SweepConfig, ticks: u32) -> Vec<(i64, Action)> {
        let mut schedule = Schedule::new(config, ScannerMechanics::nominal()).unwrap();
        let mut limiter = ChannelLimiter::new();
        let mut log = Vec::new();
        for tick in 0..ticks {
            let now_ns = i64::from(tick) * 10_000_000;
            let seen = Observation {
                now_ns,
                position_quarter_us: limiter.position_quarter_us(),
                moving: limiter.is_moving(),
                scans: u64::from(tick) * 10 / 25,
            };
            for action in schedule.update(seen) {
                match action {
                    Action::SetSpeed(s) => limiter.set_speed(s),
                    Action::SetTarget {
                        target_quarter_us, ..
                    } => limiter.set_target(target_quarter_us),
                    _ => {}
                }
                log.push((now_ns, action));
            }
            limiter.update();
        }
        log
    }

    #[test]
    fn nodding_sweeps_take_the_time_the_rate_says() {
        let config = SweepConfig {
            start_deg: -20.0,
            end_deg: 20.0,
            speed_deg_per_s: 40.0,
            ..SweepConfig::default()
        };
        let log = run(&config, 600);
        let starts: Vec<(i64, SweepBounds)> = log
            .iter()
            .filter_map(|(t, a)| match a {
                Action::SweepStart(b) => Some((*t, *b)),
                _ => None,
            })
            .collect();
        assert!(starts.len() >= 4, "{starts:?}");
        assert!(starts[0].1.start_angle_rad < starts[0].1.end_angle_rad);
        assert!(
            starts[1].1.start_angle_rad > starts[1].1.end_angle_rad,
            "sweeps alternate"
        );
        // 40° at 40°/s is 1 s; the speed unit rounds to 1/4 µs per 10 ms steps.
        let duration_s = (starts[2].0 - starts[1].0) as f64 * 1e-9;
        assert!((duration_s - 1.0).abs() < 0.1, "{duration_s}");
        let ends = log
            .iter()
            .filter(|(_, a)| matches!(a, Action::SweepEnd(_)))
            .count();
        assert_eq!(ends, starts.len() - 1);
    }

    #[test]
    fn step_mode_scans_at_every_step() {
        let config = SweepConfig {
            mode: SweepMode::Step,
            start_deg: -4.0,
            end_deg: 4.0,
            step_deg: 2.0,
            settle_s: 0.05,
            scans_per_step: 3,
            ..SweepConfig::default()
        };
        let log = run(&config, 800);
        let targets: Vec<u16> = log
            .iter()
            .filter_map(|(_, a)| match a {
                Action::SetTarget {
                    target_quarter_us, ..
                } => Some(*target_quarter_us),
                _ => None,
            })
            .collect();
        // Approach to -4°, then -2, 0, 2, 4, then back 2, 0, -2, -4 …
        assert!(targets.len() >= 9, "{targets:?}");
        assert!(targets[1..5].windows(2).all(|w| w[1] > w[0]), "{targets:?}");
        assert!(targets[5..9].windows(2).all(|w| w[1] < w[0]), "{targets:?}");
    }

    #[test]
    fn angles_outside_the_servo_are_refused() {
        let config = SweepConfig {
            start_deg: -200.0,
            ..SweepConfig::default()
        };
        assert!(Schedule::new(&config, ScannerMechanics::nominal()).is_err());
    }
}
