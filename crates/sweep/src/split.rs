//! Where one sweep ends and the next begins.
//!
//! From `/rig/sweep` when the recorder wrote it: each START opens sweep `sweep_index`, its END
//! closes it. Without events, from the servo record: a sweep ends where the commanded
//! position turns back — the first poll at an extreme, once the position has come back more
//! than the hysteresis from it; a record that never turns back is one sweep.
//!
//! Both are snapped to a servo poll, so they agree: the recorder emits an event right after
//! the poll its schedule acted on (the one that reported the end reached), which is the first
//! poll at the extreme. Both are then moved by `servo_lag_s`, since the shaft turns that much
//! after its command. In step-and-scan mode the recorder ends a sweep after the scans at the
//! last step, while the reversal fallback ends it on arrival there: the end step's scans go
//! to the next sweep.

use scanrig_log::msg::scanrig_msgs::SweepEvent;

/// The nod as a sampled signal: what splitting needs of a tilt record, whatever its kind.
#[derive(Debug, Clone, PartialEq)]
pub struct NodSignal {
    /// Host-base ns of each sample, sorted.
    pub stamps_ns: Vec<i64>,
    /// The command (or the measured angle) at each sample, in its own unit; NaN where the
    /// record has none (the servo's pulses off).
    pub values: Vec<f64>,
    /// Radians of tilt per unit of `values` (magnitude).
    pub rad_per_unit: f64,
    /// How long after a command the shaft follows it, ns (0 for a measured angle).
    pub lag_ns: i64,
}

impl NodSignal {
    fn samples(&self) -> impl Iterator<Item = (i64, f64)> + '_ {
        self.stamps_ns
            .iter()
            .copied()
            .zip(self.values.iter().copied())
    }

    fn last_stamp_at_or_before(&self, t_ns: i64) -> Option<i64> {
        let after = self.stamps_ns.partition_point(|&s| s <= t_ns);
        self.stamps_ns.get(after.checked_sub(1)?).copied()
    }
}

/// One sweep's span of beam time (host-base ns).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SweepSpan {
    /// From `/rig/sweep`, or counted from the first reversal.
    pub index: u32,
    pub start_ns: i64,
    /// `None`: to the end of the recording.
    pub end_ns: Option<i64>,
    /// Both ends were seen (an END event, or the next reversal).
    pub complete: bool,
}

impl SweepSpan {
    /// Whether a scan whose step 0 is at `t_ns` belongs to this sweep.
    pub fn contains(&self, t_ns: i64) -> bool {
        t_ns >= self.start_ns && self.end_ns.is_none_or(|end| t_ns < end)
    }
}

/// Sweeps from `/rig/sweep` events (any order).
pub fn from_events(events: &[SweepEvent], record: &NodSignal) -> Vec<SweepSpan> {
    let mut events: Vec<&SweepEvent> = events.iter().collect();
    events.sort_by_key(|e| e.header.stamp.as_nanos());
    let mut spans = Vec::new();
    let mut open: Option<(u32, i64)> = None;
    for event in events {
        let at_ns = beam_time(record, snap_to_poll(record, event.header.stamp.as_nanos()));
        let close = |(index, start_ns): (u32, i64), complete| SweepSpan {
            index,
            start_ns,
            end_ns: Some(at_ns),
            complete,
        };
        match event.event {
            SweepEvent::EVENT_START => {
                spans.extend(open.take().map(|o| close(o, false)));
                open = Some((event.sweep_index, at_ns));
            }
            SweepEvent::EVENT_END => {
                if let Some(o) = open.take() {
                    spans.push(close(o, o.0 == event.sweep_index));
                }
            }
            _ => {}
        }
    }
    spans.extend(open.map(|(index, start_ns)| SweepSpan {
        index,
        start_ns,
        end_ns: None,
        complete: false,
    }));
    spans
}

/// Sweeps between the reversals of the commanded position.
pub fn from_reversals(record: &NodSignal, hysteresis_rad: f64) -> Vec<SweepSpan> {
    let hysteresis = hysteresis_rad / record.rad_per_unit;
    let boundaries: Vec<i64> = reversals(record.samples(), hysteresis)
        .into_iter()
        .map(|t| beam_time(record, t))
        .collect();
    if boundaries.is_empty() {
        // The servo never turned back: the whole record is one sweep.
        return record
            .samples()
            .next()
            .map(|(first_ns, _)| SweepSpan {
                index: 0,
                start_ns: beam_time(record, first_ns),
                end_ns: None,
                complete: false,
            })
            .into_iter()
            .collect();
    }
    let mut spans: Vec<SweepSpan> = (0u32..)
        .zip(boundaries.windows(2))
        .map(|(index, pair)| SweepSpan {
            index,
            start_ns: pair[0],
            end_ns: Some(pair[1]),
            complete: true,
        })
        .collect();
    if let Some(&last) = boundaries.last() {
        spans.push(SweepSpan {
            index: u32::try_from(boundaries.len() - 1).unwrap_or(u32::MAX),
            start_ns: last,
            end_ns: None,
            complete: false,
        });
    }
    spans
}

/// Stamps of the polls at which the position turned: the first poll at each extreme that the
/// position later left by more than `hysteresis_us` the other way. Polls with the pulses off
/// (NaN) are skipped.
fn reversals(samples: impl Iterator<Item = (i64, f64)>, hysteresis_us: f64) -> Vec<i64> {
    let mut turns = Vec::new();
    let mut start: Option<f64> = None;
    // Direction of travel (+1 / −1) and the extreme reached so far, once moving.
    let mut travel: Option<(f64, f64, i64)> = None;
    for (t, pulse) in samples.filter(|(_, p)| !p.is_nan()) {
        match travel {
            None => {
                let origin = *start.get_or_insert(pulse);
                if (pulse - origin).abs() > hysteresis_us {
                    travel = Some(((pulse - origin).signum(), pulse, t));
                }
            }
            Some((direction, extreme, at)) => {
                if (pulse - extreme) * direction > 0.0 {
                    travel = Some((direction, pulse, t));
                } else if (extreme - pulse) * direction > hysteresis_us {
                    turns.push(at);
                    travel = Some((-direction, pulse, t));
                }
            }
        }
    }
    turns
}

/// The stamp of the last poll at or before `t_ns` (the one an event was emitted after), or
/// `t_ns` itself before the first poll.
fn snap_to_poll(record: &NodSignal, t_ns: i64) -> i64 {
    record.last_stamp_at_or_before(t_ns).unwrap_or(t_ns)
}

/// A command instant as the beam time at which the shaft follows it.
fn beam_time(record: &NodSignal, command_ns: i64) -> i64 {
    command_ns + record.lag_ns
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::SweepOptions;
    use crate::tilt::{Poll, TiltRecord};
    use scanrig_core::rig::ScannerMechanics;
    use scanrig_log::msg::std_msgs::Header;

    const MS: i64 = 1_000_000;

    /// A nod: home at 6000, a jump to 4800, then ramps 4800 ↔ 7200 at 12 per 10 ms poll.
    fn nodding(periods: usize) -> (Vec<Poll>, Vec<i64>) {
        let mut positions = vec![6000u16, 4800];
        let mut arrivals = vec![1];
        for k in 0..periods {
            let (from, to): (i32, i32) = if k % 2 == 0 {
                (4800, 7200)
            } else {
                (7200, 4800)
            };
            let step = (to - from).signum() * 12;
            let mut p = from;
            while p != to {
                p += step;
                positions.push(p as u16);
            }
            arrivals.push(positions.len() - 1);
        }
        // The next sweep has begun when the recording ends.
        let last = positions.last().copied().unwrap_or(4800);
        let back: i32 = if last == 7200 { -12 } else { 12 };
        positions.extend((1..=5).map(|k| (i32::from(last) + back * k) as u16));
        let polls = positions
            .iter()
            .enumerate()
            .map(|(i, &q)| Poll {
                request_ns: i as i64 * 10 * MS,
                stamp_ns: i as i64 * 10 * MS + 3,
                position_quarter_us: q,
            })
            .collect();
        let times = arrivals
            .into_iter()
            .map(|i| i as i64 * 10 * MS + 3)
            .collect();
        (polls, times)
    }

    fn event(kind: u8, index: u32, t_ns: i64) -> SweepEvent {
        SweepEvent {
            header: Header::new(t_ns, "rig"),
            event: kind,
            mode: SweepEvent::MODE_NODDING,
            sweep_index: index,
            start_angle_rad: 0.0,
            end_angle_rad: 0.0,
            angular_speed_rad_per_s: 0.0,
            scans_per_step: 0,
        }
    }

    #[test]
    fn events_and_reversals_give_the_same_sweeps() {
        let (polls, arrivals) = nodding(3);
        let mechanics = ScannerMechanics {
            servo_lag_s: 0.02,
            ..ScannerMechanics::nominal()
        };
        let record = TiltRecord::new(polls, mechanics, &SweepOptions::default()).nod();
        // The recorder emits its events a little after the poll it acted on.
        let mut events = Vec::new();
        for (i, &t) in (0u32..).zip(&arrivals) {
            if i > 0 {
                events.push(event(SweepEvent::EVENT_END, i - 1, t + 150_000));
            }
            events.push(event(SweepEvent::EVENT_START, i, t + 160_000));
        }
        let from_events = from_events(&events, &record);
        let from_turns = from_reversals(&record, 0.5_f64.to_radians());
        assert_eq!(from_events, from_turns);
        assert_eq!(from_events.len(), 4);
        assert_eq!(from_events[0].start_ns, arrivals[0] + 20 * MS);
        assert!(from_events[..3].iter().all(|s| s.complete));
        assert_eq!(from_events[3].end_ns, None);
        assert!(from_events[1].contains(arrivals[1] + 20 * MS));
        assert!(!from_events[0].contains(arrivals[1] + 20 * MS));
    }

    #[test]
    fn an_unmatched_end_is_ignored_and_a_restart_leaves_a_partial_sweep() {
        let (polls, _) = nodding(1);
        let record =
            TiltRecord::new(polls, ScannerMechanics::nominal(), &SweepOptions::default()).nod();
        let events = [
            event(SweepEvent::EVENT_END, 7, 5 * MS),
            event(SweepEvent::EVENT_START, 0, 20 * MS),
            event(SweepEvent::EVENT_START, 1, 90 * MS),
            event(SweepEvent::EVENT_END, 1, 150 * MS),
        ];
        let spans = from_events(&events, &record);
        assert_eq!(spans.len(), 2);
        assert_eq!((spans[0].index, spans[0].complete), (0, false));
        assert_eq!((spans[1].index, spans[1].complete), (1, true));
    }

    #[test]
    fn small_wiggles_are_not_reversals() {
        let samples = [
            0.0,
            3.0,
            1.5,
            10.0,
            20.0,
            19.0,
            20.5,
            12.0,
            f64::NAN,
            2.0,
            9.0,
        ];
        let turns = reversals(samples.iter().enumerate().map(|(i, &p)| (i as i64, p)), 2.0);
        assert_eq!(turns, [6, 9]);
    }
}
