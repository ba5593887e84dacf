//! The tilt at any instant, from the servo record and the calibration's servo model.
//!
//! `/servo/state` holds the controller's commanded pulse (Get Position), sampled somewhere
//! between the request and the reply; the header stamp is their midpoint and is taken as the
//! sampling instant. The pulse is interpolated linearly between polls and averaged over the
//! servo's lag up to one controller update (a lagging servo follows the mean of the
//! controller's staircase, not its steps: `super::command`), and the calibration's servo
//! model gives the tilt: φ(t) = gain · (aim(t − servo_lag_s) − 1500 µs) + zero.
//!
//! The aim is the pulse through the servo's deadband hysteresis, the play operator of
//! half-width h = `servo_deadband_us` (`scanrig_core::rig::play_us`), run over the polls in time
//! order and, between two polls, from the earlier poll's aim to the interpolated pulse:
//!
//! * while the pulse moves, the aim is h behind it (φ −= gain·h·direction);
//! * when it reverses, the aim holds where it was until the pulse has come back 2h, then
//!   follows h behind it the other way — the shaft stands still through a reversal until
//!   the pulse has crossed the deadband;
//! * while it stands still, the aim stays where the last motion left it, h short of the pulse
//!   the way it last moved;
//! * at the first poll, and at the first after the pulses were off, the aim is the pulse (the
//!   history that would say which side it is on is not in the record).
//!
//! h = 0 makes the aim the pulse.
//!
//! A JointState joint's measured angle goes through the same record
//! ([`TiltRecord::from_joint`]): each angle as the pulse the calibration's gain turns into it,
//! without deadband, so φ(t) = angle(t − `servo_lag_s`) + `servo_zero_rad`.
//!
//! What the record cannot vouch for is reported rather than guessed:
//!
//! * beams outside the record, across a pause in it or while the pulses were off:
//!   [`NoTilt::OutsideRecord`];
//! * beams while the shaft is still catching up with a jump of the command (more than the
//!   servo turns in one controller update, 10 ms on the Maestro): [`NoTilt::Unsettled`], from
//!   the jump until |jump| / top speed plus five time constants after it;
//! * how far the command may have been from the interpolation: [`Tilt::uncertainty_rad`], the
//!   spread of the polled pulses from the last poll surely sampled before the instant to the
//!   first surely sampled after it (by their request and reply times, widened by
//!   [`SweepOptions::tilt_margin_s`] for the error of the beam's time) — zero only where the
//!   polls on both sides agree.

use std::cmp::Ordering;

use scanrig_core::rig::{CENTRE_PULSE_US, ScannerMechanics, quarter_us_to_us};
use scanrig_devices::servo::maestro::UPDATE_PERIOD;

use super::command::{CommandTrack, smoothing_window_s};
use super::options::SweepOptions;
use super::search::partition_point_near;
use super::split::NodSignal;

/// One poll as replay uses it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Poll {
    /// Host-base ns the request was written: the position was sampled after it.
    pub request_ns: i64,
    /// Host-base ns the position was most likely sampled: the header stamp, the midpoint of
    /// request and reply.
    pub stamp_ns: i64,
    /// The commanded pulse in ¼ µs; 0 while the channel sends no pulses.
    pub position_quarter_us: u16,
}

impl Poll {
    /// Host-base ns the reply was read: the position was sampled before it.
    pub fn reply_ns(&self) -> i64 {
        self.stamp_ns
            .saturating_add(self.stamp_ns.saturating_sub(self.request_ns))
    }
}

/// The tilt at a beam.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tilt {
    pub tilt_rad: f64,
    /// How far the true command may have been from the interpolated one, in tilt.
    pub uncertainty_rad: f64,
}

/// Why a beam has no tilt.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum NoTilt {
    /// Outside the servo record, across a gap in it, or with the pulses off.
    OutsideRecord,
    /// The shaft was still moving after a jump of the command.
    Unsettled,
}

/// Where the last lookup's searches of a [`TiltRecord`] ended, for the next one near it
/// ([`TiltRecord::at`]); any value gives the same answers, a near one faster.
#[derive(Debug, Clone, Copy, Default)]
pub struct Near {
    command: usize,
    reply: usize,
    request: usize,
}

/// The servo record, ready for lookups.
#[derive(Debug, Clone)]
pub struct TiltRecord {
    stamps_ns: Vec<i64>,
    /// Each poll's request and reply times: its position was sampled between them.
    requests_ns: Vec<i64>,
    replies_ns: Vec<i64>,
    /// NaN while the pulses were off.
    pulse_us: Vec<f64>,
    /// The command as the servo follows it, at each poll the pulse averaged over the lag's
    /// window (`super::command`; the pulse where the window leaves the record), interpolated
    /// between polls.
    command: CommandTrack,
    /// The servo's aim at each poll: the command through the deadband hysteresis (NaN while
    /// the pulses were off).
    aim_us: Vec<f64>,
    mechanics: ScannerMechanics,
    lag_ns: i64,
    margin_ns: i64,
    /// Beam-time intervals (ns, start ≤ end, sorted, disjoint) of a settling shaft.
    unsettled_ns: Vec<(i64, i64)>,
}

impl TiltRecord {
    /// The record of `polls` (any order; equal stamps keep the first) through `mechanics`.
    pub fn new(mut polls: Vec<Poll>, mechanics: ScannerMechanics, options: &SweepOptions) -> Self {
        polls.sort_by_key(|p| p.stamp_ns);
        polls.dedup_by_key(|p| p.stamp_ns);
        let stamps_ns: Vec<i64> = polls.iter().map(|p| p.stamp_ns).collect();
        // Running extremes keep both sorted even if a clock hiccup reordered a pair.
        let requests_ns = running(polls.iter().rev().map(|p| p.request_ns), i64::min)
            .into_iter()
            .rev()
            .collect();
        let replies_ns = running(polls.iter().map(Poll::reply_ns), i64::max);
        let pulse_us: Vec<f64> = polls
            .iter()
            .map(|p| match p.position_quarter_us {
                0 => f64::NAN,
                q => quarter_us_to_us(q),
            })
            .collect();
        Self::from_pulses(
            Sampled {
                stamps_ns,
                requests_ns,
                replies_ns,
                pulse_us,
            },
            mechanics,
            options,
        )
    }

    /// The record of a joint's measured angles (host-base ns, rad; any order; equal stamps
    /// keep the first): the tilt is the angle at the beam's time less `servo_lag_s`, plus
    /// `servo_zero_rad`. The servo model is kept as it is for pulses: each angle is taken as
    /// the pulse `mechanics`' gain turns into it (`1500 µs + angle / gain`), with no deadband,
    /// so the gain cancels and the interpolation, lag, jump and reversal logic is the servo
    /// record's own.
    pub fn from_joint(
        mut samples: Vec<(i64, f64)>,
        mechanics: ScannerMechanics,
        options: &SweepOptions,
    ) -> Self {
        samples.sort_by_key(|s| s.0);
        samples.dedup_by_key(|s| s.0);
        let mechanics = ScannerMechanics {
            servo_deadband_us: 0.0,
            ..mechanics
        };
        let stamps_ns: Vec<i64> = samples.iter().map(|s| s.0).collect();
        let pulse_us = samples
            .iter()
            .map(|&(_, angle)| joint_pulse_us(angle, &mechanics))
            .collect();
        Self::from_pulses(
            Sampled {
                requests_ns: stamps_ns.clone(),
                replies_ns: stamps_ns.clone(),
                stamps_ns,
                pulse_us,
            },
            mechanics,
            options,
        )
    }

    fn from_pulses(sampled: Sampled, mechanics: ScannerMechanics, options: &SweepOptions) -> Self {
        let Sampled {
            stamps_ns,
            requests_ns,
            replies_ns,
            pulse_us,
        } = sampled;
        let lag_s = mechanics.servo_lag_s.max(0.0);
        let track = CommandTrack::new(
            stamps_ns.iter().copied().zip(pulse_us.iter().copied()),
            options.max_servo_gap_s,
        );
        let window_s = smoothing_window_s(lag_s);
        let command_us: Vec<f64> = stamps_ns
            .iter()
            .zip(&pulse_us)
            .map(|(&t, &pulse)| track.smoothed(track.seconds(t), window_s).unwrap_or(pulse))
            .collect();
        let aim_us = aims(&command_us, &mechanics);
        let command = CommandTrack::new(
            stamps_ns.iter().copied().zip(command_us),
            options.max_servo_gap_s,
        );
        let mut record = Self {
            stamps_ns,
            requests_ns,
            replies_ns,
            pulse_us,
            command,
            aim_us,
            mechanics,
            lag_ns: seconds_to_ns(lag_s),
            margin_ns: seconds_to_ns(options.tilt_margin_s),
            unsettled_ns: Vec::new(),
        };
        record.unsettled_ns =
            record.settling_intervals(options.max_servo_rate_rad_per_s, 5.0 * lag_s);
        record
    }

    /// The record as the signal sweeps are split on.
    pub fn nod(&self) -> NodSignal {
        NodSignal {
            stamps_ns: self.stamps_ns.clone(),
            values: self.pulse_us.clone(),
            rad_per_unit: self.mechanics.servo_gain_rad_per_us.abs(),
            lag_ns: (self.mechanics.servo_lag_s * 1e9).round() as i64,
        }
    }

    /// Tilt of the scan plane when the beam at host-base `beam_ns` was fired. `near` holds
    /// where the searches of the record for the last beam asked ended, and moves to where
    /// this one's do: a sweep's beams, asked in order, each cost a step or two.
    pub fn at(&self, beam_ns: i64, near: &mut Near) -> Result<Tilt, NoTilt> {
        let command_ns = beam_ns - self.lag_ns;
        let (i, pulse_us) = self
            .command
            .interpolate_near(self.command.seconds(command_ns), &mut near.command)
            .ok_or(NoTilt::OutsideRecord)?;
        if self.is_unsettled(beam_ns) {
            return Err(NoTilt::Unsettled);
        }
        // Between two polls the pulse is monotonic: the play operator from the earlier poll's
        // aim is exact.
        let aim_us = self.mechanics.aim_us(self.aim_us[i], pulse_us);
        Ok(Tilt {
            tilt_rad: self.mechanics.tilt_rad(aim_us),
            uncertainty_rad: self.uncertainty_rad(command_ns, near)?,
        })
    }

    /// The spread of the polled pulses from the last poll whose reply came before
    /// `command_ns − margin` to the first whose request went after `command_ns + margin`, as
    /// tilt: between two polls the command can have changed only where they differ.
    fn uncertainty_rad(&self, command_ns: i64, near: &mut Near) -> Result<f64, NoTilt> {
        near.reply = partition_point_near(&self.replies_ns, near.reply, |&r| {
            r <= command_ns - self.margin_ns
        });
        near.request = partition_point_near(&self.requests_ns, near.request, |&r| {
            r < command_ns + self.margin_ns
        });
        let lo = near.reply.checked_sub(1).ok_or(NoTilt::OutsideRecord)?;
        let window = self
            .pulse_us
            .get(lo..=near.request)
            .ok_or(NoTilt::OutsideRecord)?;
        let (min, max) = window
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &p| {
                (lo.min(p), hi.max(p))
            });
        if min.is_nan() || max.is_nan() {
            return Err(NoTilt::OutsideRecord);
        }
        Ok((max - min) * self.mechanics.servo_gain_rad_per_us.abs())
    }

    fn is_unsettled(&self, beam_ns: i64) -> bool {
        let after = self
            .unsettled_ns
            .partition_point(|&(start, _)| start <= beam_ns);
        after
            .checked_sub(1)
            .and_then(|i| self.unsettled_ns.get(i))
            .is_some_and(|&(_, end)| beam_ns <= end)
    }

    /// Beam-time intervals in which the shaft is still catching up: a command change between
    /// two polls larger than the servo turns at `max_rate` in their interval (at least one
    /// controller update) leaves the shaft moving from the first poll until |jump| /
    /// `max_rate` plus `settle_s` after the second.
    ///
    /// A change across a longer interval than the record's usual one (the recorder stalled) is
    /// judged over the usual interval: between two polls that far apart a jump and a move
    /// look alike, and a jump taken for a move puts the beams in between at interpolated
    /// tilts the shaft never had (a step-and-scan's 4° step across a 50 ms stall: tens of
    /// millimetres at 3 m).
    fn settling_intervals(&self, max_rate_rad_per_s: f64, settle_s: f64) -> Vec<(i64, i64)> {
        let gain = self.mechanics.servo_gain_rad_per_us.abs();
        let usual_s = usual_interval_s(&self.stamps_ns);
        let mut intervals: Vec<(i64, i64)> = Vec::new();
        for i in 1..self.stamps_ns.len() {
            let (t0, t1) = (self.stamps_ns[i - 1], self.stamps_ns[i]);
            let jump_rad = (self.pulse_us[i] - self.pulse_us[i - 1]).abs() * gain;
            // The controller changes its output in steps, once per update: a step is a jump
            // only if the servo could not make it within an update.
            let over_s = ((t1 - t0) as f64 * 1e-9)
                .min(usual_s)
                .max(UPDATE_PERIOD.as_secs_f64());
            // NaN (pulses off on either side) is no jump.
            if jump_rad.partial_cmp(&(max_rate_rad_per_s * over_s)) != Some(Ordering::Greater) {
                continue;
            }
            let end = t1 + seconds_to_ns(jump_rad / max_rate_rad_per_s + settle_s);
            match intervals.last_mut() {
                Some(last) if t0 <= last.1 => last.1 = last.1.max(end),
                _ => intervals.push((t0, end)),
            }
        }
        intervals
    }
}

/// The median interval between consecutive `stamps_ns` (sorted), s; +∞ for fewer than two.
fn usual_interval_s(stamps_ns: &[i64]) -> f64 {
    let mut intervals: Vec<i64> = stamps_ns.windows(2).map(|w| w[1] - w[0]).collect();
    if intervals.is_empty() {
        return f64::INFINITY;
    }
    let middle = intervals.len() / 2;
    let (_, median, _) = intervals.select_nth_unstable(middle);
    *median as f64 * 1e-9
}

/// The pulse `mechanics`' gain turns into `angle_rad` (before the zero): a joint's angle in
/// the servo record's unit.
pub fn joint_pulse_us(angle_rad: f64, mechanics: &ScannerMechanics) -> f64 {
    CENTRE_PULSE_US + angle_rad / mechanics.servo_gain_rad_per_us
}

/// A record's samples before the servo model: stamps (sorted), each sample's window, pulses.
struct Sampled {
    stamps_ns: Vec<i64>,
    requests_ns: Vec<i64>,
    replies_ns: Vec<i64>,
    /// NaN while the pulses were off.
    pulse_us: Vec<f64>,
}

/// The servo's aim at each poll of `pulse_us` (time order): the play operator of
/// `mechanics`' deadband, restarted at the pulse after every stretch of pulses off.
fn aims(pulse_us: &[f64], mechanics: &ScannerMechanics) -> Vec<f64> {
    let mut aim = f64::NAN;
    pulse_us
        .iter()
        .map(|&pulse| {
            aim = if aim.is_nan() {
                pulse
            } else {
                mechanics.aim_us(aim, pulse)
            };
            aim
        })
        .collect()
}

/// Each element folded with all before it.
fn running(values: impl Iterator<Item = i64>, fold: fn(i64, i64) -> i64) -> Vec<i64> {
    let mut acc: Option<i64> = None;
    values
        .map(|v| {
            let next = acc.map_or(v, |a| fold(a, v));
            acc = Some(next);
            next
        })
        .collect()
}

fn seconds_to_ns(s: f64) -> i64 {
    // `as` saturates on absurd values, which only nonsense options give.
    (s * 1e9).round() as i64
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: i64 = 1_000_000;

    fn mechanics(lag_s: f64) -> ScannerMechanics {
        ScannerMechanics {
            servo_lag_s: lag_s,
            ..ScannerMechanics::nominal()
        }
    }

    fn polls(samples: &[(i64, u16)]) -> Vec<Poll> {
        samples
            .iter()
            .map(|&(t, q)| Poll {
                request_ns: t * MS - 50_000,
                stamp_ns: t * MS,
                position_quarter_us: q,
            })
            .collect()
    }

    #[test]
    fn interpolates_the_pulse_at_the_lagged_time() {
        let m = mechanics(0.005);
        let record = TiltRecord::new(
            polls(&[(0, 6000), (10, 6040), (20, 6080)]),
            m,
            &SweepOptions::default(),
        );
        // Beam at 10 ms reads the command at 5 ms: halfway from 1500 to 1510 µs.
        let tilt = record.at(10 * MS, &mut Near::default()).expect("inside");
        assert!((tilt.tilt_rad - m.tilt_rad(1505.0)).abs() < 1e-12);
        assert!((tilt.uncertainty_rad - 10.0 * m.servo_gain_rad_per_us).abs() < 1e-12);
        assert_eq!(
            record.at(4 * MS, &mut Near::default()),
            Err(NoTilt::OutsideRecord)
        );
        assert_eq!(
            record.at(25 * MS, &mut Near::default()),
            Err(NoTilt::OutsideRecord)
        );
    }

    #[test]
    fn a_joint_angle_is_the_tilt_before_lag_and_zero_whatever_the_gain() {
        let m = ScannerMechanics {
            servo_lag_s: 0.004,
            servo_zero_rad: 0.01,
            servo_gain_rad_per_us: 0.0021,
            servo_deadband_us: 5.0,
            ..ScannerMechanics::nominal()
        };
        // 0.1 rad/s from 0.2 rad, sampled every 10 ms.
        let samples = (0..20)
            .map(|k| (k * 10 * MS, 0.2 + 0.001 * k as f64))
            .collect();
        let record = TiltRecord::from_joint(samples, m, &SweepOptions::default());
        // The beam at 54 ms reads the joint at 50 ms (0.205 rad), plus the zero.
        let tilt = record
            .at(54 * MS, &mut Near::default())
            .expect("inside")
            .tilt_rad;
        assert!((tilt - 0.215).abs() < 1e-12, "{tilt}");
    }

    #[test]
    fn the_deadband_trails_the_motion_and_holds_through_a_reversal() {
        let m = ScannerMechanics {
            servo_deadband_us: 3.0,
            ..mechanics(0.0)
        };
        // 1 µs per ms up to 1520 µs at 20 ms, down to 1500 µs at 40 ms, then still.
        let pulse = |k: i64| 1500.0 + 20.0 - (k - 20).abs().min(20) as f64;
        let samples: Vec<(i64, u16)> = (0..60)
            .map(|k| (k, (4.0 * pulse(k.min(40))) as u16))
            .collect();
        let record = TiltRecord::new(polls(&samples), m, &SweepOptions::default());
        let aim = |t_ms: f64| {
            let tilt = record
                .at((t_ms * 1e6) as i64, &mut Near::default())
                .expect("inside");
            m.pulse_us(tilt.tilt_rad)
        };
        let close = |a: f64, b: f64| (a - b).abs() < 1e-9;
        // Rising: 3 µs behind (after the first 3 µs, within the deadband of the start).
        assert!(close(aim(2.0), 1500.0));
        assert!(close(aim(10.5), 1507.5));
        // The top is 1520 µs: the aim holds at 1517 until the pulse is back at 1514 (26 ms)…
        assert!(close(aim(20.0), 1517.0));
        assert!(close(aim(25.5), 1517.0));
        // …then follows 3 µs above it, and stays 3 µs above where the pulse stops.
        assert!(close(aim(30.0), 1513.0));
        assert!(close(aim(50.0), 1503.0));
        // Without the deadband the same record is the pulse itself.
        let plain = TiltRecord::new(polls(&samples), mechanics(0.0), &SweepOptions::default());
        let tilt = plain
            .at(30 * MS, &mut Near::default())
            .expect("inside")
            .tilt_rad;
        assert!((tilt - m.tilt_rad(1510.0)).abs() < 1e-12);
    }

    #[test]
    fn equal_polls_pin_the_tilt_down() {
        let samples: Vec<(i64, u16)> = (0..30).map(|k| (k, 6000 + 4 * (k as u16 / 10))).collect();
        let record = TiltRecord::new(polls(&samples), mechanics(0.0), &SweepOptions::default());
        // 5 ms is between equal polls, farther than the margin from a change.
        assert_eq!(
            record
                .at(5 * MS, &mut Near::default())
                .map(|t| t.uncertainty_rad),
            Ok(0.0)
        );
        // 9.7 ms is within the margin of the change between 9 and 10 ms.
        let near = record
            .at(9 * MS + 700_000, &mut Near::default())
            .expect("inside");
        assert!(near.uncertainty_rad > 0.0);
    }

    #[test]
    fn gaps_and_pulses_off_give_no_tilt() {
        let record = TiltRecord::new(
            polls(&[(0, 6000), (10, 6000), (1000, 6000), (1010, 0), (1020, 6000)]),
            mechanics(0.0),
            &SweepOptions::default(),
        );
        assert!(record.at(5 * MS, &mut Near::default()).is_ok());
        assert_eq!(
            record.at(500 * MS, &mut Near::default()),
            Err(NoTilt::OutsideRecord)
        );
        assert_eq!(
            record.at(1015 * MS, &mut Near::default()),
            Err(NoTilt::OutsideRecord)
        );
    }

    #[test]
    fn a_step_across_a_stalled_poll_is_a_jump_and_a_move_across_one_is_not() {
        let options = SweepOptions::default();
        let m = mechanics(0.0);
        // Polls every 10 ms but none between 90 and 150 ms: a 4° step (40 µs) inside the
        // stall, which the servo could turn in 60 ms but not in the usual 10.
        let step_us = 4_f64.to_radians() / m.servo_gain_rad_per_us.abs();
        let stamps = (0..10).chain(15..30).map(|k| 10 * k);
        let samples: Vec<(i64, u16)> = stamps
            .clone()
            .map(|t| {
                (
                    t,
                    if t < 150 {
                        6000
                    } else {
                        6000 + (4.0 * step_us) as u16
                    },
                )
            })
            .collect();
        let record = TiltRecord::new(polls(&samples), m, &options);
        for t in [95, 120, 150] {
            assert_eq!(
                record.at(t * MS, &mut Near::default()),
                Err(NoTilt::Unsettled),
                "{t} ms"
            );
        }
        assert!(record.at(85 * MS, &mut Near::default()).is_ok());
        assert!(record.at(200 * MS, &mut Near::default()).is_ok());
        // Nodding at 30°/s through the same stall: a move, interpolated.
        let per_10_ms_us = 30_f64.to_radians() * 0.01 / m.servo_gain_rad_per_us.abs();
        let ramp: Vec<(i64, u16)> = stamps
            .map(|t| (t, 6000 + (4.0 * per_10_ms_us * (t / 10) as f64) as u16))
            .collect();
        let record = TiltRecord::new(polls(&ramp), m, &options);
        assert!(record.at(120 * MS, &mut Near::default()).is_ok());
    }

    #[test]
    fn a_jump_leaves_the_shaft_unsettled_for_its_travel_and_lag() {
        let options = SweepOptions::default();
        let m = mechanics(0.02);
        // 1500 → 1800 µs: 0.52 rad, ≈ 0.1 s at 5 rad/s, plus 5 × 20 ms.
        let samples: Vec<(i64, u16)> = (0..100)
            .map(|k| (10 * k, if k < 10 { 6000 } else { 7200 }))
            .collect();
        let record = TiltRecord::new(polls(&samples), m, &options);
        let travel_ms =
            (300.0 * m.servo_gain_rad_per_us / options.max_servo_rate_rad_per_s * 1e3) as i64;
        assert_eq!(
            record.at(95 * MS, &mut Near::default()),
            Err(NoTilt::Unsettled)
        );
        assert_eq!(
            record.at((100 + travel_ms + 95) * MS, &mut Near::default()),
            Err(NoTilt::Unsettled)
        );
        let settled = record
            .at((100 + travel_ms + 105) * MS, &mut Near::default())
            .expect("settled");
        assert!((settled.tilt_rad - m.tilt_rad(1800.0)).abs() < 1e-12);
        assert!(
            record.at(70 * MS, &mut Near::default()).is_ok(),
            "before the jump"
        );
    }
}
