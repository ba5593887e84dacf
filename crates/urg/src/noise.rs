//! The URG's range noise, as specified: what the sensor's ranges are good to, for the
//! replay's filters and fits and for the virtual rig's simulated returns alike.

/// The URG's range noise model: σ = max(`floor_m`, `fraction` · ρ). The URG-04LX family is
/// specified to ±10 mm up to 1 m and ±1 % of the range beyond.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct RangeNoise {
    pub floor_m: f64,
    pub fraction: f64,
}

impl RangeNoise {
    /// The URG-04LX / UBG-04LX-F01 specification.
    pub const URG_04LX: RangeNoise = RangeNoise {
        floor_m: 0.010,
        fraction: 0.01,
    };

    /// σ of a range `range_m`.
    pub fn sigma_m(&self, range_m: f64) -> f64 {
        (self.fraction * range_m).max(self.floor_m)
    }
}

impl Default for RangeNoise {
    fn default() -> Self {
        Self::URG_04LX
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ten_mm_near_and_one_percent_far() {
        assert_eq!(RangeNoise::URG_04LX.sigma_m(0.5), 0.010);
        assert!((RangeNoise::URG_04LX.sigma_m(3.0) - 0.030).abs() < 1e-15);
    }
}
