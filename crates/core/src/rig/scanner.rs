//! The nodding scanner's mechanics: where the laser's mirror sits relative to the tilt axis,
//! and the servo model that turns a pulse width into a tilt angle.
//!
//! Servo model (`docs/architecture.md`, "Frames and geometry"): φ = gain · (aim_us − 1500) + zero, where
//! `aim_us` is the pulse the shaft had `servo_lag_s` before the beam's time, passed through the
//! servo's deadband hysteresis. Positive φ pitches the scan plane up. The Maestro controller
//! counts pulses in quarter-microseconds (1500 µs = 6000).
//!
//! Deadband hysteresis ([`ScannerMechanics::servo_deadband_us`], h): a hobby servo ignores a
//! pulse change within its deadband, so its aim trails a moving pulse. The model is a *play*
//! (backlash) operator of half-width h on the pulse ([`play_us`]): while the pulse moves the
//! aim follows h behind it, against the direction of motion; after a reversal the aim holds
//! until the pulse has come back by 2h, then follows h behind it the other way; a pulse
//! standing still keeps the aim where the last motion left it. It is what a proportional
//! servo with a deadband does — its motor drives only while the pulse is more than the
//! deadband from where it aims and stops as soon as it is within it — so h is the servo's
//! deadband (an HS-422: about 8 µs). h = 0 is the model without
//! hysteresis: the aim is the pulse.

use serde::{Deserialize, Serialize};

use super::{Error, check};

/// The pulse width at which the servo model's angle is `servo_zero_rad`.
pub const CENTRE_PULSE_US: f64 = 1500.0;

/// The largest Maestro target: targets are 14-bit values in ¼ µs.
pub const MAX_PULSE_QUARTER_US: u16 = (1 << 14) - 1;

/// Lever arm of the laser and the servo's pulse→angle model.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScannerMechanics {
    /// Mirror centre forward of the tilt axis, in the tilted laser frame, metres.
    pub dx_m: f64,
    /// Mirror centre above the tilt axis, in the tilted laser frame, metres.
    pub dz_m: f64,
    /// Tilt angle at [`CENTRE_PULSE_US`].
    pub servo_zero_rad: f64,
    /// Tilt change per microsecond of pulse width; negative if the servo is mounted reversed.
    pub servo_gain_rad_per_us: f64,
    /// How long the shaft trails the pulse it is given.
    pub servo_lag_s: f64,
    /// The servo's deadband hysteresis h, µs: the half-width of the play operator between the
    /// pulse and the aim (see the module docs) — while the pulse moves, the shaft aims this
    /// far behind it. Optional in the file (0: no hysteresis), for files from before it.
    #[serde(default)]
    pub servo_deadband_us: f64,
}

impl ScannerMechanics {
    /// The rig as drawn: mirror 90 mm ahead of and 20 mm above the axis, 0.1°/µs
    /// (HS-422 class), no offset, no lag, no deadband.
    pub fn nominal() -> Self {
        ScannerMechanics {
            dx_m: 0.090,
            dz_m: 0.020,
            servo_zero_rad: 0.0,
            servo_gain_rad_per_us: 0.001745,
            servo_lag_s: 0.0,
            servo_deadband_us: 0.0,
        }
    }

    /// Tilt angle φ for a pulse width in µs.
    pub fn tilt_rad(&self, pulse_us: f64) -> f64 {
        self.servo_gain_rad_per_us * (pulse_us - CENTRE_PULSE_US) + self.servo_zero_rad
    }

    /// The pulse width in µs that gives tilt `tilt_rad` (the inverse of [`Self::tilt_rad`];
    /// needs a non-zero gain, which [`Self::validate`] guarantees for loaded files).
    pub fn pulse_us(&self, tilt_rad: f64) -> f64 {
        (tilt_rad - self.servo_zero_rad) / self.servo_gain_rad_per_us + CENTRE_PULSE_US
    }

    /// Tilt angle for a Maestro position or target in ¼ µs.
    pub fn tilt_rad_from_quarter_us(&self, pulse_quarter_us: u16) -> f64 {
        self.tilt_rad(quarter_us_to_us(pulse_quarter_us))
    }

    /// The Maestro target (¼ µs, rounded) for a tilt angle; `None` if it is outside the
    /// controller's 14-bit range.
    pub fn quarter_us_for_tilt(&self, tilt_rad: f64) -> Option<u16> {
        us_to_quarter_us(self.pulse_us(tilt_rad))
    }

    /// The aim after the pulse moved to `pulse_us` from where the aim was, `aim_us`: the
    /// play operator of half-width [`Self::servo_deadband_us`] ([`play_us`]).
    pub fn aim_us(&self, aim_us: f64, pulse_us: f64) -> f64 {
        play_us(aim_us, pulse_us, self.servo_deadband_us)
    }

    /// Rejects non-finite values, a zero gain (no inverse: every pulse would give the same
    /// angle), a negative lag (the shaft cannot lead its command) and a negative deadband.
    pub fn validate(&self) -> Result<(), Error> {
        check::finite("dx_m", self.dx_m)?;
        check::finite("dz_m", self.dz_m)?;
        check::finite("servo_zero_rad", self.servo_zero_rad)?;
        check::finite("servo_gain_rad_per_us", self.servo_gain_rad_per_us)?;
        if self.servo_gain_rad_per_us == 0.0 {
            return Err(Error::field(
                "servo_gain_rad_per_us",
                "servo gain must not be zero (nominal 0.001745 rad/µs)",
            ));
        }
        check::non_negative("servo_lag_s", "servo lag", self.servo_lag_s)?;
        check::non_negative(
            "servo_deadband_us",
            "servo deadband",
            self.servo_deadband_us,
        )
    }
}

/// One step of the play (backlash) operator of half-width `half_width_us`: the output that was
/// at `output_us` when the input moves (monotonically) to `input_us` — unchanged while within
/// `half_width_us` of the input, else dragged along `half_width_us` behind it. Exact for a
/// piecewise-monotonic input evaluated at its turning points. With a half-width of 0 it is the
/// input.
pub fn play_us(output_us: f64, input_us: f64, half_width_us: f64) -> f64 {
    if half_width_us <= 0.0 {
        return input_us;
    }
    output_us.clamp(input_us - half_width_us, input_us + half_width_us)
}

/// A Maestro value in ¼ µs as microseconds.
pub fn quarter_us_to_us(pulse_quarter_us: u16) -> f64 {
    f64::from(pulse_quarter_us) / 4.0
}

/// Microseconds to the nearest Maestro ¼ µs value; `None` outside 0..=16383 or non-finite.
pub fn us_to_quarter_us(pulse_us: f64) -> Option<u16> {
    let quarters = (pulse_us * 4.0).round();
    (0.0..=f64::from(MAX_PULSE_QUARTER_US))
        .contains(&quarters)
        .then_some(quarters as u16)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn centre_pulse_is_6000_quarter_us_and_zero_tilt() {
        let s = ScannerMechanics::nominal();
        assert_eq!(us_to_quarter_us(1500.0), Some(6000));
        assert_eq!(quarter_us_to_us(6000), 1500.0);
        assert_eq!(s.tilt_rad_from_quarter_us(6000), 0.0);
        assert_eq!(s.quarter_us_for_tilt(0.0), Some(6000));
        assert!((s.tilt_rad(1600.0) - 0.1745).abs() < 1e-12);
    }

    #[test]
    fn quarter_us_outside_14_bits_is_refused() {
        assert_eq!(us_to_quarter_us(-1.0), None);
        assert_eq!(us_to_quarter_us(4096.0), None);
        assert_eq!(us_to_quarter_us(f64::NAN), None);
        assert_eq!(us_to_quarter_us(4095.75), Some(MAX_PULSE_QUARTER_US));
    }

    #[test]
    fn validation_names_each_field() {
        let nominal = ScannerMechanics::nominal();
        let cases = [
            (
                "dx_m",
                ScannerMechanics {
                    dx_m: f64::NAN,
                    ..nominal
                },
            ),
            (
                "dz_m",
                ScannerMechanics {
                    dz_m: f64::INFINITY,
                    ..nominal
                },
            ),
            (
                "servo_zero_rad",
                ScannerMechanics {
                    servo_zero_rad: f64::NAN,
                    ..nominal
                },
            ),
            (
                "servo_gain_rad_per_us",
                ScannerMechanics {
                    servo_gain_rad_per_us: 0.0,
                    ..nominal
                },
            ),
            (
                "servo_lag_s",
                ScannerMechanics {
                    servo_lag_s: -0.01,
                    ..nominal
                },
            ),
            (
                "servo_deadband_us",
                ScannerMechanics {
                    servo_deadband_us: -1.0,
                    ..nominal
                },
            ),
            (
                "servo_deadband_us",
                ScannerMechanics {
                    servo_deadband_us: f64::NAN,
                    ..nominal
                },
            ),
        ];
        for (field, s) in cases {
            assert_eq!(s.validate().expect_err(field).field_path(), Some(field));
        }
        assert!(nominal.validate().is_ok());
    }

    #[test]
    fn play_trails_by_the_half_width_and_holds_through_a_reversal() {
        let h = 3.0;
        let mut aim = 1500.0;
        let mut trace = Vec::new();
        for pulse in [
            1501.0, 1510.0, 1520.0, 1518.0, 1515.0, 1514.0, 1510.0, 1510.0,
        ] {
            aim = play_us(aim, pulse, h);
            trace.push(aim);
        }
        // Up: 1 µs is within h of the start; then h behind. Back down: holds at 1517 until the
        // pulse is 2h below its top (1514), then h above it; standing still keeps it.
        assert_eq!(
            trace,
            [
                1500.0, 1507.0, 1517.0, 1517.0, 1517.0, 1517.0, 1513.0, 1513.0
            ]
        );
        assert_eq!(play_us(1490.0, 1512.5, 0.0), 1512.5);
    }

    proptest! {
        #[test]
        fn pulse_for_tilt_inverts_tilt_for_pulse(
            pulse_us in 500.0f64..2500.0,
            gain in prop_oneof![-0.003f64..-0.0005, 0.0005f64..0.003],
            zero in -0.2f64..0.2,
        ) {
            let s = ScannerMechanics { servo_gain_rad_per_us: gain, servo_zero_rad: zero, ..ScannerMechanics::nominal() };
            prop_assert!((s.pulse_us(s.tilt_rad(pulse_us)) - pulse_us).abs() < 1e-9);
        }

        #[test]
        fn quarter_us_round_trips(q in 0u16..=MAX_PULSE_QUARTER_US) {
            let s = ScannerMechanics::nominal();
            prop_assert_eq!(s.quarter_us_for_tilt(s.tilt_rad_from_quarter_us(q)), Some(q));
        }
    }
}
