//! The physical servo behind the controller: how the shaft follows the pulse it is given.
//!
//! A hobby servo (Hitec HS-422 class) has no position feedback to the host, so the controller
//! only knows what it commands; this model is what the shaft really does, the ground truth
//! the virtual laser casts its rays at. Three imperfections shape it:
//!
//! * **deadband** (≈ 8 µs): the servo's amplifier drives the motor only while the pulse is
//!   more than the deadband from where it aims, and stops as soon as it is within it — a play
//!   operator of that half-width: under a steady sweep the aim trails the pulse by exactly the
//!   deadband, and a reversal smaller than twice the deadband does not move the shaft at all
//!   (true hysteresis). This is the rig model's `servo_deadband_us`;
//! * **rate limit** (0.21 s / 60° at 4.8 V ≈ 286°/s): the motor's top speed;
//! * **first-order lag** (time constant ≈ 20 ms): the shaft approaches its aim exponentially,
//!   so under a constant-speed sweep it trails the command by about the time constant — what
//!   the calibration's `servo_lag_s` estimates.
//!
//! The angle is the rig's servo model, φ = gain · (pulse_us − 1500) + zero (`docs/architecture.md`, "Frames
//! and geometry"), with a per-unit gain (nominal 0.1°/µs; one measured unit was 0.087°/µs).
//!
//! The model is pure and deterministic: [`ServoModel::step`] advances it by an explicit time
//! and solves the rate-limited lag exactly for a constant aim, so the result does not depend
//! on how a span is cut into steps. [`ServoParams::ideal`] switches every imperfection off.

use std::time::Duration;

use scanrig_core::rig::{CENTRE_PULSE_US, play_us};

/// How one servo unit turns pulses into shaft motion.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ServoParams {
    /// Shaft angle change per µs of pulse width; negative if mounted reversed.
    pub gain_rad_per_us: f64,
    /// Shaft angle at the centre pulse (1500 µs).
    pub zero_rad: f64,
    /// Time constant of the first-order lag, seconds; 0 = none.
    pub time_constant_s: f64,
    /// Top shaft speed, rad/s; `f64::INFINITY` = none.
    pub max_rate_rad_per_s: f64,
    /// Pulse change the servo ignores, µs; 0 = none.
    pub deadband_us: f64,
}

impl ServoParams {
    /// An HS-422 at 4.8 V with the nominal gain: 20 ms lag, 60° in 0.21 s, 8 µs deadband.
    pub fn hs422() -> Self {
        Self {
            gain_rad_per_us: 0.001745,
            zero_rad: 0.0,
            time_constant_s: 0.020,
            max_rate_rad_per_s: 60f64.to_radians() / 0.21,
            deadband_us: 8.0,
        }
    }

    /// A servo whose shaft is always exactly at the model angle of its pulse: no lag, no rate
    /// limit, no deadband. For exact geometry tests.
    pub fn ideal(gain_rad_per_us: f64, zero_rad: f64) -> Self {
        Self {
            gain_rad_per_us,
            zero_rad,
            time_constant_s: 0.0,
            max_rate_rad_per_s: f64::INFINITY,
            deadband_us: 0.0,
        }
    }

    /// The shaft angle of a pulse width in µs.
    pub fn angle_rad(&self, pulse_us: f64) -> f64 {
        self.gain_rad_per_us * (pulse_us - CENTRE_PULSE_US) + self.zero_rad
    }

    /// Rejects parameters no servo has: non-finite values, zero gain, negative times or
    /// deadband, a non-positive rate limit.
    pub fn validate(&self) -> Result<(), InvalidServoParams> {
        let fail = |field, value| Err(InvalidServoParams { field, value });
        if !self.gain_rad_per_us.is_finite() || self.gain_rad_per_us == 0.0 {
            return fail("gain_rad_per_us", self.gain_rad_per_us);
        }
        if !self.zero_rad.is_finite() {
            return fail("zero_rad", self.zero_rad);
        }
        if !(self.time_constant_s.is_finite() && self.time_constant_s >= 0.0) {
            return fail("time_constant_s", self.time_constant_s);
        }
        if self.max_rate_rad_per_s.is_nan() || self.max_rate_rad_per_s <= 0.0 {
            return fail("max_rate_rad_per_s", self.max_rate_rad_per_s);
        }
        if !(self.deadband_us.is_finite() && self.deadband_us >= 0.0) {
            return fail("deadband_us", self.deadband_us);
        }
        Ok(())
    }
}

impl Default for ServoParams {
    /// [`ServoParams::hs422`].
    fn default() -> Self {
        Self::hs422()
    }
}

/// A servo parameter outside what the model can simulate.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
#[error(
    "servo parameter {field} = {value} is invalid (gain finite and non-zero, times and deadband \
     finite and >= 0, rate limit > 0)"
)]
pub struct InvalidServoParams {
    /// The offending field of [`ServoParams`].
    pub field: &'static str,
    /// Its value.
    pub value: f64,
}

/// One servo's shaft, stepped through time.
#[derive(Debug, Clone, PartialEq)]
pub struct ServoModel {
    params: ServoParams,
    /// Where the shaft is, as the pulse width whose model angle it is at, µs.
    shaft_us: f64,
    /// The pulse the servo is driving toward; `None` while it gets no pulses (motor off, the
    /// shaft stays where it is).
    aim_us: Option<f64>,
}

impl ServoModel {
    /// A servo at rest at the centre pulse, not yet receiving pulses.
    pub fn new(params: ServoParams) -> Result<Self, InvalidServoParams> {
        params.validate()?;
        Ok(Self {
            params,
            shaft_us: CENTRE_PULSE_US,
            aim_us: None,
        })
    }

    /// The parameters this servo was built with.
    pub fn params(&self) -> &ServoParams {
        &self.params
    }

    /// Gives the servo a new pulse width in µs (`None`: pulses stopped, the motor goes limp).
    ///
    /// The servo's aim moves only as far as it must to come within the deadband of the pulse
    /// (from its current aim, or, when it had none, from where the shaft is): the play
    /// operator. A servo without lag and rate limit is at its new aim at once.
    pub fn command(&mut self, pulse_us: Option<f64>) {
        let Some(pulse_us) = pulse_us else {
            self.aim_us = None;
            return;
        };
        let reference_us = self.aim_us.unwrap_or(self.shaft_us);
        self.aim_us = Some(play_us(reference_us, pulse_us, self.params.deadband_us));
        self.step(Duration::ZERO);
    }

    /// Advances the shaft by `dt` toward its aim.
    ///
    /// The motion is `d(shaft)/dt = clamp((aim − shaft)/τ, ±rate)`, solved exactly: at the rate
    /// limit while the error exceeds `rate·τ`, then exponentially.
    pub fn step(&mut self, dt: Duration) {
        let Some(aim_us) = self.aim_us else {
            return;
        };
        let error_us = aim_us - self.shaft_us;
        let direction = error_us.signum();
        let tau_s = self.params.time_constant_s;
        let rate_us_per_s = self.params.max_rate_rad_per_s / self.params.gain_rad_per_us.abs();
        // The error below which the lag alone is slower than the rate limit.
        let saturation_us = if tau_s == 0.0 {
            0.0
        } else {
            rate_us_per_s * tau_s
        };
        let mut remaining_us = error_us.abs();
        let mut dt_s = dt.as_secs_f64();
        if remaining_us > saturation_us {
            let rate_limited_s = (remaining_us - saturation_us) / rate_us_per_s;
            if dt_s < rate_limited_s {
                self.shaft_us += direction * rate_us_per_s * dt_s;
                return;
            }
            remaining_us = saturation_us;
            dt_s -= rate_limited_s;
        }
        remaining_us = if tau_s == 0.0 {
            0.0
        } else {
            remaining_us * (-dt_s / tau_s).exp()
        };
        self.shaft_us = aim_us - direction * remaining_us;
    }

    /// The true shaft angle (ground truth: nothing on the real rig measures it).
    pub fn shaft_angle_rad(&self) -> f64 {
        self.params.angle_rad(self.shaft_us)
    }

    /// Where the shaft is, as the pulse width in µs whose model angle it is at.
    pub fn shaft_pulse_us(&self) -> f64 {
        self.shaft_us
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: Duration = Duration::from_millis(1);

    fn hs422() -> ServoModel {
        ServoModel::new(ServoParams::hs422()).expect("valid parameters")
    }

    /// A servo settled at `pulse_us`.
    fn settled_at(params: ServoParams, pulse_us: f64) -> ServoModel {
        let mut servo = ServoModel::new(params).expect("valid parameters");
        servo.command(Some(pulse_us));
        servo.step(Duration::from_secs(10));
        servo
    }

    #[test]
    fn ideal_shaft_is_the_model_of_its_pulse_at_once() {
        let params = ServoParams::ideal(0.087f64.to_radians(), 0.01);
        let mut servo = ServoModel::new(params).expect("valid");
        for pulse_us in [1500.0, 1500.25, 1503.0, 2100.0, 900.0, 900.25] {
            servo.command(Some(pulse_us));
            assert_eq!(servo.shaft_angle_rad(), params.angle_rad(pulse_us));
            servo.step(MS);
            assert_eq!(servo.shaft_angle_rad(), params.angle_rad(pulse_us));
        }
        assert_eq!(params.angle_rad(1500.0), 0.01);
    }

    #[test]
    fn a_large_step_is_rate_limited_then_lags() {
        let params = ServoParams::hs422();
        let mut servo = settled_at(params, 1500.0);
        servo.command(Some(2100.0)); // 600 µs ≈ 60°: about 0.21 s at the rate limit
        let rate_us_per_s = params.max_rate_rad_per_s / params.gain_rad_per_us;
        servo.step(100 * MS);
        assert!((servo.shaft_pulse_us() - (1500.0 + 0.1 * rate_us_per_s)).abs() < 1e-9);
        // The rate limit lasts until the error is rate·τ, then the approach is exponential —
        // to the deadband's edge, where the servo stops driving.
        let aim_us = 2100.0 - params.deadband_us;
        let saturation_us = rate_us_per_s * params.time_constant_s;
        let linear_s = (aim_us - 1500.0 - saturation_us) / rate_us_per_s;
        let mut servo = settled_at(params, 1500.0);
        servo.command(Some(2100.0));
        servo.step(Duration::from_secs_f64(linear_s + 0.020));
        let expected_us = aim_us - saturation_us * (-1f64).exp();
        assert!((servo.shaft_pulse_us() - expected_us).abs() < 1e-6);
    }

    #[test]
    fn a_ramp_is_trailed_by_about_the_time_constant() {
        let params = ServoParams {
            deadband_us: 0.0,
            ..ServoParams::hs422()
        };
        let mut servo = settled_at(params, 1000.0);
        let speed_us_per_ms = 0.25; // slow enough that the rate limit never applies
        for k in 1..=1000 {
            servo.command(Some(1000.0 + speed_us_per_ms * f64::from(k)));
            servo.step(MS);
        }
        let trail_us = 1250.0 - servo.shaft_pulse_us();
        let trail_ms = trail_us / speed_us_per_ms;
        assert!((trail_ms - 20.0).abs() < 1.5, "trails by {trail_ms} ms");
    }

    #[test]
    fn stepping_in_pieces_equals_one_step() {
        let mut whole = settled_at(ServoParams::hs422(), 1200.0);
        let mut pieces = whole.clone();
        whole.command(Some(1900.0));
        pieces.command(Some(1900.0));
        whole.step(300 * MS);
        for _ in 0..300 {
            pieces.step(MS);
        }
        assert!((whole.shaft_pulse_us() - pieces.shaft_pulse_us()).abs() < 1e-9);
    }

    /// The rig model's deadband term against the servo it stands for: a triangle sweep
    /// stepped every 10 ms (as the Maestro steps it) at the sim's nodding speeds and others,
    /// the shaft's mean offset behind the pulse `time_constant_s` earlier, on the steady parts
    /// of each direction, sampled every millisecond: the deadband itself, at every speed.
    #[test]
    fn a_stepped_ramp_trails_by_the_deadband() {
        let params = ServoParams::hs422();
        // Updates the pulse is read back by: the lag of 20 ms.
        let lag_updates = (params.time_constant_s / 0.010).round() as usize;
        // ¼ µs per update: 30°/s and 60°/s at the nominal gain (12, 24), and others.
        for speed_quarter_us in [4u16, 7, 12, 24, 33, 40] {
            let step_us = f64::from(speed_quarter_us) / 4.0;
            let (lo_us, hi_us) = (1200.0, 1800.0);
            let far_us = (20.0 * step_us + 20.0).min(200.0);
            let mut servo = settled_at(params, lo_us);
            let mut pulses: Vec<f64> = Vec::new();
            let (mut pulse, mut up) = (lo_us, true);
            let (mut sum, mut count) = ([0.0; 2], [0usize; 2]);
            for k in 0..4000usize {
                pulse = if up {
                    (pulse + step_us).min(hi_us)
                } else {
                    (pulse - step_us).max(lo_us)
                };
                let direction = if up { 1.0 } else { -1.0 };
                let steady = pulse > lo_us + far_us && pulse < hi_us - far_us;
                if pulse >= hi_us || pulse <= lo_us {
                    up = !up;
                }
                pulses.push(pulse);
                servo.command(Some(pulse));
                // Sampled mid-millisecond: the midpoint rule, exact for the shaft's ramp.
                for _ in 0..10 {
                    servo.step(MS / 2);
                    if let (true, Some(&lagged)) = (
                        steady,
                        k.checked_sub(lag_updates).and_then(|i| pulses.get(i)),
                    ) {
                        let i = usize::from(direction < 0.0);
                        sum[i] += direction * (lagged - servo.shaft_pulse_us());
                        count[i] += 1;
                    }
                    servo.step(MS / 2);
                }
            }
            for i in 0..2 {
                let mean = sum[i] / count[i] as f64;
                eprintln!(
                    "step {step_us} µs {}: mean trail {mean:.3} µs, deadband {}",
                    ["up", "down"][i],
                    params.deadband_us
                );
                assert!(
                    (mean - params.deadband_us).abs() < 0.15,
                    "step {step_us} µs, {}: mean trail {mean:.3} µs, deadband {}",
                    ["up", "down"][i],
                    params.deadband_us
                );
            }
        }
    }

    #[test]
    fn deadband_is_hysteresis() {
        let mut servo = settled_at(ServoParams::hs422(), 1500.0);
        // Within 8 µs of where it settled, in either direction: nothing moves.
        for pulse_us in [1507.0, 1508.0, 1492.0, 1504.0] {
            servo.command(Some(pulse_us));
            servo.step(Duration::from_secs(1));
            assert_eq!(servo.shaft_pulse_us(), 1500.0, "moved for {pulse_us}");
        }
        // Beyond it, the shaft goes only as far as the deadband's edge…
        servo.command(Some(1510.0));
        servo.step(Duration::from_secs(1));
        assert!((servo.shaft_pulse_us() - 1502.0).abs() < 1e-9);
        // …a small reversal back toward the old pulse does not bring it back…
        servo.command(Some(1496.0));
        servo.step(Duration::from_secs(1));
        assert!((servo.shaft_pulse_us() - 1502.0).abs() < 1e-9);
        // …and a larger one drags it to the other edge.
        servo.command(Some(1490.0));
        servo.step(Duration::from_secs(1));
        assert!((servo.shaft_pulse_us() - 1498.0).abs() < 1e-9);
    }

    #[test]
    fn limp_servo_stays_put() {
        let mut servo = hs422();
        servo.command(Some(1800.0));
        servo.step(50 * MS);
        let stopped_us = servo.shaft_pulse_us();
        servo.command(None);
        servo.step(Duration::from_secs(1));
        assert_eq!(servo.shaft_pulse_us(), stopped_us);
        // Pulses again: the deadband counts from where the shaft stopped.
        servo.command(Some(stopped_us + 5.0));
        servo.step(Duration::from_secs(1));
        assert_eq!(servo.shaft_pulse_us(), stopped_us);
    }

    #[test]
    fn nonsense_parameters_are_refused() {
        let cases = [
            ("gain_rad_per_us", ServoParams::ideal(0.0, 0.0)),
            ("zero_rad", ServoParams::ideal(0.001, f64::NAN)),
            (
                "time_constant_s",
                ServoParams {
                    time_constant_s: -1.0,
                    ..ServoParams::hs422()
                },
            ),
            (
                "max_rate_rad_per_s",
                ServoParams {
                    max_rate_rad_per_s: 0.0,
                    ..ServoParams::hs422()
                },
            ),
            (
                "deadband_us",
                ServoParams {
                    deadband_us: f64::INFINITY,
                    ..ServoParams::hs422()
                },
            ),
        ];
        for (field, params) in cases {
            assert_eq!(
                ServoModel::new(params).map(|_| ()).map_err(|e| e.field),
                Err(field)
            );
        }
    }
}
