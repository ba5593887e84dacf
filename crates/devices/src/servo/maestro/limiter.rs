//! The Maestro's speed and acceleration limits as a pure, tick-driven model of one channel.
//!
//! Every 10 ms the Maestro moves each channel's output (the pulse width it sends, which Get
//! Position reports) toward the channel's target:
//!
//! * speed limit `s` in (¼ µs)/(10 ms): the output changes by at most `s` ¼ µs per update, so
//!   1000 µs → 2000 µs at speed 10 takes 4000 / 10 = 400 updates = 4 s; 0 = unlimited;
//! * acceleration limit `a` in (¼ µs)/(10 ms)/(80 ms): the speed changes by at most `a`
//!   (¼ µs)/(10 ms) per 80 ms, i.e. `a`/8 per update; 0 = unlimited. The output speeds up,
//!   and slows down again as it nears the target so that it stops there;
//! * with both 0, or while the output is off (target 0, or no target since start-up, when the
//!   Maestro cannot know where the servo is), a new target takes effect at once.
//!
//! (User's guide: "Serial Servo Commands", "Channel Settings"; Pololu's forum answers on
//! acceleration.) Pololu describes the deceleration point as: heading toward the target and
//! `|target − position| × acceleration ≤ velocity² × 4`, i.e. the remaining distance is within
//! the stopping distance. The firmware's rounding is not published, so this model makes its
//! own exact choice: it keeps the output in ⅛ ¼ µs so an acceleration step is a whole number,
//! and each update picks the fastest of "speed up", "hold" and "slow down" after which it can
//! still stop on the target braking at the limit. A move from rest therefore speeds up, may
//! cruise, slows down along the mirror image of its start, never passes the target and makes
//! its last step no faster than one acceleration step. Speed-limited moves without an
//! acceleration limit are exact; accelerated ones may differ from a real Maestro by a few
//! updates. A target moved inside the stopping distance is reached with an abrupt stop rather
//! than an overshoot.

use std::time::Duration;

/// How often the Maestro updates channel outputs; the time unit of speed and acceleration.
pub const UPDATE_PERIOD: Duration = Duration::from_millis(10);

/// Model sub-steps per ¼ µs: an acceleration of `a` changes the speed by `a` sub-steps per
/// update, which is `a` (¼ µs)/(10 ms) per 80 ms.
const SUBSTEPS: i64 = 8;

/// One channel's output under the Maestro's speed and acceleration limits.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct ChannelLimiter {
    target_quarter_us: u16,
    /// The output in sub-steps (⅛ ¼ µs); 0 while the channel is off.
    position_substeps: i64,
    /// Change of the output per update in sub-steps; positive while the pulse lengthens.
    velocity_substeps: i64,
    /// Speed limit in (¼ µs)/(10 ms), 0 = unlimited.
    speed: u16,
    /// Acceleration limit in (¼ µs)/(10 ms)/(80 ms), 0 = unlimited.
    accel: u8,
}

impl ChannelLimiter {
    /// A channel at start-up: off, no speed or acceleration limit.
    pub fn new() -> Self {
        Self::default()
    }

    /// Sets the speed limit in (¼ µs)/(10 ms) (0 = unlimited); it applies from the next update.
    pub fn set_speed(&mut self, speed: u16) {
        self.speed = speed;
    }

    /// Sets the acceleration limit in (¼ µs)/(10 ms)/(80 ms) (0 = unlimited).
    pub fn set_acceleration(&mut self, accel: u8) {
        self.accel = accel;
    }

    /// Sets the target in ¼ µs. Target 0 turns the output off; an output that is off, or a
    /// channel without limits, jumps to the target at once.
    pub fn set_target(&mut self, target_quarter_us: u16) {
        self.target_quarter_us = target_quarter_us;
        if target_quarter_us == 0 || self.is_off() || (self.speed == 0 && self.accel == 0) {
            self.position_substeps = to_substeps(target_quarter_us);
            self.velocity_substeps = 0;
        }
    }

    /// The target in ¼ µs.
    pub fn target_quarter_us(&self) -> u16 {
        self.target_quarter_us
    }

    /// The output in ¼ µs, as Get Position reports it (0 = off). Rounded toward where the move
    /// came from, so it equals the target exactly when the move is over.
    pub fn position_quarter_us(&self) -> u16 {
        let position = if self.position_substeps <= to_substeps(self.target_quarter_us) {
            self.position_substeps / SUBSTEPS
        } else {
            (self.position_substeps + SUBSTEPS - 1) / SUBSTEPS
        };
        u16::try_from(position).unwrap_or(u16::MAX)
    }

    /// True until the output has reached the target (what Get Moving State reports).
    pub fn is_moving(&self) -> bool {
        self.position_substeps != to_substeps(self.target_quarter_us)
    }

    /// Number of updates until the output reaches the target (0 if it is there).
    pub fn updates_to_target(&self) -> u32 {
        let mut channel = self.clone();
        let mut updates = 0;
        while channel.is_moving() {
            channel.update();
            updates += 1;
        }
        updates
    }

    /// Advances the output by one 10 ms update.
    pub fn update(&mut self) {
        if self.is_off() {
            return;
        }
        let target = to_substeps(self.target_quarter_us);
        let remaining = target - self.position_substeps;
        if remaining == 0 {
            self.velocity_substeps = 0;
            return;
        }
        let direction = remaining.signum();
        let distance = remaining.abs();
        let speed_toward = self.velocity_substeps * direction;
        let max_speed = self.max_speed_substeps();
        let accel = i64::from(self.accel);
        let step = if accel == 0 {
            max_speed.min(distance)
        } else if speed_toward < 0 {
            // Still moving away after the target moved behind: brake first.
            -slower(-speed_toward, accel)
        } else {
            next_speed(speed_toward.min(max_speed), distance, max_speed, accel)
        };
        self.velocity_substeps = step * direction;
        self.position_substeps = (self.position_substeps + self.velocity_substeps)
            .clamp(SUBSTEPS, to_substeps(u16::MAX));
        if self.position_substeps == target {
            self.velocity_substeps = 0;
        }
    }

    fn is_off(&self) -> bool {
        self.position_substeps == 0
    }

    /// The speed limit in sub-steps per update; "unlimited" crosses the whole range at once.
    fn max_speed_substeps(&self) -> i64 {
        match self.speed {
            0 => to_substeps(u16::MAX),
            speed => to_substeps(speed),
        }
    }
}

/// Number of updates a move takes: from `from_quarter_us` (0 = the output is off, so the move
/// is a jump) to `to_quarter_us` under the given limits.
pub fn move_updates(from_quarter_us: u16, to_quarter_us: u16, speed: u16, accel: u8) -> u32 {
    let mut channel = ChannelLimiter::new();
    channel.set_target(from_quarter_us);
    channel.set_speed(speed);
    channel.set_acceleration(accel);
    channel.set_target(to_quarter_us);
    channel.updates_to_target()
}

fn to_substeps(quarter_us: u16) -> i64 {
    i64::from(quarter_us) * SUBSTEPS
}

/// The speed for this update when moving toward the target at `speed` with `distance` to go:
/// the fastest choice from which braking at the limit still stops on the target.
///
/// From rest toward a fixed target a choice always exists (braking is always possible
/// because the previous update made sure of it); only a target moved too close leaves none,
/// and then the output brakes as hard as allowed and stops abruptly on arrival.
fn next_speed(speed: i64, distance: i64, max_speed: i64, accel: i64) -> i64 {
    let faster = (speed + accel).min(max_speed);
    let slower = slower(speed, accel);
    [faster, speed, slower]
        .into_iter()
        .find(|&choice| {
            choice > 0 && choice <= distance && distance - choice >= braking_distance(choice, accel)
        })
        .unwrap_or(if distance <= faster { distance } else { slower })
}

/// The speed after one braking update: the next lower multiple of `accel`. Braking onto
/// multiples keeps the slow-down the mirror image of the speed-up, which starts from rest.
fn slower(speed: i64, accel: i64) -> i64 {
    if speed <= 0 {
        0
    } else {
        (speed - 1) / accel * accel
    }
}

/// Distance covered after an update at `speed` when braking at the limit down to rest:
/// `m·a + (m−1)·a + … + a` with `m·a` the first multiple of `a` below `speed`.
fn braking_distance(speed: i64, accel: i64) -> i64 {
    let steps = slower(speed, accel) / accel;
    accel * steps * (steps + 1) / 2
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// The output after every update until the move ends, starting at `from` with the target
    /// set to `to`.
    fn trajectory(from: u16, to: u16, speed: u16, accel: u8) -> Vec<u16> {
        let mut channel = ChannelLimiter::new();
        channel.set_target(from);
        channel.set_speed(speed);
        channel.set_acceleration(accel);
        channel.set_target(to);
        let mut positions = Vec::new();
        while channel.is_moving() {
            channel.update();
            positions.push(channel.position_quarter_us());
        }
        positions
    }

    /// Per-update steps in ¼ µs of a move that starts at `from`.
    fn steps(from: u16, positions: &[u16]) -> Vec<i32> {
        std::iter::once(from)
            .chain(positions.iter().copied())
            .collect::<Vec<_>>()
            .windows(2)
            .map(|pair| i32::from(pair[1]) - i32::from(pair[0]))
            .collect()
    }

    /// The user's guide: speed 10 means 1000 → 2000 µs in 4 s; speed 140 takes 1000 → 1350 µs
    /// in 100 ms; speed 1 takes 1 → 2 ms in 40 s.
    #[test]
    fn speed_limited_moves_take_what_the_units_say() {
        assert_eq!(move_updates(4000, 8000, 10, 0), 400);
        assert_eq!(
            UPDATE_PERIOD * move_updates(4000, 8000, 10, 0),
            Duration::from_secs(4)
        );
        assert_eq!(move_updates(4000, 5400, 140, 0), 10);
        assert_eq!(move_updates(4000, 8000, 1, 0), 4000);
        assert_eq!(move_updates(8000, 4000, 10, 0), 400);
        assert_eq!(move_updates(4000, 4005, 10, 0), 1);
    }

    #[test]
    fn speed_limited_output_moves_in_equal_steps() {
        let positions = trajectory(4000, 8000, 10, 0);
        let expected: Vec<u16> = (1..=400).map(|k| 4000 + 10 * k).collect();
        assert_eq!(positions, expected);
    }

    #[test]
    fn targets_take_effect_at_once_without_limits_or_when_off() {
        assert_eq!(move_updates(4000, 8000, 0, 0), 0);
        assert_eq!(move_updates(0, 8000, 10, 4), 0);
        let mut channel = ChannelLimiter::new();
        channel.set_speed(10);
        channel.set_target(6000);
        assert_eq!(channel.position_quarter_us(), 6000);
        channel.set_target(7000);
        assert!(channel.is_moving());
        channel.set_target(0);
        assert_eq!(
            (channel.position_quarter_us(), channel.is_moving()),
            (0, false)
        );
        channel.set_target(5000);
        assert_eq!(
            (channel.position_quarter_us(), channel.is_moving()),
            (5000, false)
        );
    }

    /// A distance of n² ¼ µs at acceleration 8 (1 (¼ µs)/(10 ms) per update) fits a triangle
    /// exactly: steps 1, 2, …, n, …, 2, 1.
    #[test]
    fn acceleration_profile_is_a_symmetric_triangle() {
        let n = 20;
        let positions = trajectory(6000, 6000 + n * n, 0, 8);
        let up: Vec<i32> = (1..=i32::from(n)).collect();
        let expected: Vec<i32> = up.iter().chain(up.iter().rev().skip(1)).copied().collect();
        assert_eq!(steps(6000, &positions), expected);
    }

    /// With a speed limit of k the triangle is cut flat: 1, …, k, k × m, k − 1, …, 1.
    #[test]
    fn speed_and_acceleration_give_a_symmetric_trapezoid() {
        let (k, m) = (5, 7);
        let positions = trajectory(8000, 8000 - (k * k + m * k), k, 8);
        let up: Vec<i32> = (1..=i32::from(k)).collect();
        let expected: Vec<i32> = up
            .iter()
            .chain(std::iter::repeat_n(&i32::from(k), usize::from(m)))
            .chain(up.iter().rev().skip(1))
            .map(|step| -step)
            .collect();
        assert_eq!(steps(8000, &positions), expected);
    }

    #[test]
    fn lowering_the_speed_applies_at_the_next_update() {
        let mut channel = ChannelLimiter::new();
        channel.set_target(4000);
        channel.set_speed(100);
        channel.set_target(8000);
        channel.update();
        channel.set_speed(10);
        channel.update();
        assert_eq!(channel.position_quarter_us(), 4110);
    }

    #[test]
    fn reversing_brakes_before_turning_back() {
        let mut channel = ChannelLimiter::new();
        channel.set_target(6000);
        channel.set_acceleration(8);
        channel.set_target(7000);
        for _ in 0..10 {
            channel.update();
        }
        let turn_point = channel.position_quarter_us();
        assert_eq!(turn_point, 6000 + 55);
        channel.set_target(5000);
        let mut previous = turn_point;
        let mut steps = Vec::new();
        while channel.is_moving() {
            channel.update();
            let position = channel.position_quarter_us();
            steps.push(i32::from(position) - i32::from(previous));
            previous = position;
        }
        assert_eq!(steps[..11], [9, 8, 7, 6, 5, 4, 3, 2, 1, 0, -1]);
        assert_eq!(previous, 5000);
    }

    proptest! {
        /// Any move from rest: never past the target, speed changes by at most one
        /// acceleration step per update, the last step is at most one acceleration step, and
        /// the speed profile mirrors itself to within two acceleration steps.
        #[test]
        fn accelerated_moves_are_smooth_and_symmetric(
            from in 1u16..=16383,
            to in 1u16..=16383,
            speed in prop_oneof![Just(0u16), 1u16..=400],
            accel in 1u8..=255,
        ) {
            let mut channel = ChannelLimiter::new();
            channel.set_target(from);
            channel.set_speed(speed);
            channel.set_acceleration(accel);
            channel.set_target(to);
            let target = to_substeps(to);
            let direction = (target - to_substeps(from)).signum();
            let accel = i64::from(accel);
            let mut speeds = Vec::new();
            let mut previous = channel.position_substeps;
            while channel.is_moving() {
                prop_assert!(speeds.len() < 100_000, "move does not end");
                channel.update();
                let position = channel.position_substeps;
                prop_assert!((target - position) * direction >= 0, "passed the target");
                speeds.push((position - previous) * direction);
                previous = position;
            }
            let mut last_speed = 0;
            for &speed in &speeds {
                prop_assert!(speed > 0 && (speed - last_speed).abs() <= accel, "{speeds:?}");
                last_speed = speed;
            }
            prop_assert!(last_speed <= accel);
            for (early, late) in speeds.iter().zip(speeds.iter().rev()) {
                prop_assert!((early - late).abs() <= 2 * accel, "{speeds:?}");
            }
        }
    }
}
