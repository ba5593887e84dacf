//! The mechanics parameters the fit estimates, by name, and the box around the start they are
//! kept in.

use scanrig_core::rig::ScannerMechanics;

use super::beams::LAG_RANGE_S;

/// A parameter of the fitted servo and lever-arm model.
/// Serialised by its name in the file ([`MechanicsParameter::name`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, serde::Serialize)]
pub enum MechanicsParameter {
    #[serde(rename = "dx_m")]
    Dx,
    #[serde(rename = "dz_m")]
    Dz,
    #[serde(rename = "servo_gain_rad_per_us")]
    ServoGain,
    #[serde(rename = "servo_zero_rad")]
    ServoZero,
    #[serde(rename = "servo_lag_s")]
    ServoLag,
    /// The servo's deadband hysteresis h (µs).
    #[serde(rename = "servo_deadband_us")]
    ServoDeadband,
}

impl MechanicsParameter {
    pub const ALL: [MechanicsParameter; 6] = [
        MechanicsParameter::Dx,
        MechanicsParameter::Dz,
        MechanicsParameter::ServoGain,
        MechanicsParameter::ServoZero,
        MechanicsParameter::ServoLag,
        MechanicsParameter::ServoDeadband,
    ];

    /// Its value in `m`.
    pub fn value(self, m: &ScannerMechanics) -> f64 {
        match self {
            MechanicsParameter::Dx => m.dx_m,
            MechanicsParameter::Dz => m.dz_m,
            MechanicsParameter::ServoGain => m.servo_gain_rad_per_us,
            MechanicsParameter::ServoZero => m.servo_zero_rad,
            MechanicsParameter::ServoLag => m.servo_lag_s,
            MechanicsParameter::ServoDeadband => m.servo_deadband_us,
        }
    }

    /// Its field in `m`.
    pub fn value_mut(self, m: &mut ScannerMechanics) -> &mut f64 {
        match self {
            MechanicsParameter::Dx => &mut m.dx_m,
            MechanicsParameter::Dz => &mut m.dz_m,
            MechanicsParameter::ServoGain => &mut m.servo_gain_rad_per_us,
            MechanicsParameter::ServoZero => &mut m.servo_zero_rad,
            MechanicsParameter::ServoLag => &mut m.servo_lag_s,
            MechanicsParameter::ServoDeadband => &mut m.servo_deadband_us,
        }
    }

    /// The name in the calibration file and the JSON output (with its unit).
    pub fn name(self) -> &'static str {
        match self {
            MechanicsParameter::Dx => "dx_m",
            MechanicsParameter::Dz => "dz_m",
            MechanicsParameter::ServoGain => "servo_gain_rad_per_us",
            MechanicsParameter::ServoZero => "servo_zero_rad",
            MechanicsParameter::ServoLag => "servo_lag_s",
            MechanicsParameter::ServoDeadband => "servo_deadband_us",
        }
    }
}

impl std::str::FromStr for MechanicsParameter {
    type Err = String;

    /// Its [`MechanicsParameter::name`], with or without the unit (`dx_m` or `dx`).
    fn from_str(text: &str) -> Result<Self, String> {
        MechanicsParameter::ALL
            .into_iter()
            .find(|p| {
                let name = p.name();
                text == name || name.rsplit_once('_').is_some_and(|(stem, _)| text == stem)
            })
            .ok_or_else(|| {
                let names: Vec<&str> = MechanicsParameter::ALL.iter().map(|p| p.name()).collect();
                format!(
                    "no mechanics parameter {text:?} (one of {})",
                    names.join(", ")
                )
            })
    }
}

impl std::fmt::Display for MechanicsParameter {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// How far parameter `p` of `m` has moved from `start`, as a fraction of the most a rig like
/// the start can differ: lever arm 3 cm, gain 25 %, zero 15°, deadband 30 µs, lag to the
/// ends of the lags the fit may try.
pub(super) fn excess(p: MechanicsParameter, m: &ScannerMechanics, start: &ScannerMechanics) -> f64 {
    let (value, start) = (p.value(m), p.value(start));
    match p {
        MechanicsParameter::Dx | MechanicsParameter::Dz => (value - start).abs() / 0.03,
        MechanicsParameter::ServoGain => (value / start - 1.0).abs() / 0.25,
        MechanicsParameter::ServoZero => (value - start).abs() / 15_f64.to_radians(),
        MechanicsParameter::ServoDeadband => value.abs() / 30.0,
        MechanicsParameter::ServoLag => {
            let centre = 0.5 * (LAG_RANGE_S.0 + LAG_RANGE_S.1);
            (value - centre).abs() / (0.5 * (LAG_RANGE_S.1 - LAG_RANGE_S.0))
        }
    }
}

/// Whether the fit ran parameter `p` to the edge of what is plausible: the scene does not
/// hold it, something the model lacks pulls it.
pub(super) fn at_bound(
    p: MechanicsParameter,
    m: &ScannerMechanics,
    start: &ScannerMechanics,
) -> bool {
    excess(p, m, start) > 0.97
}
