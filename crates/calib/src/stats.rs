//! Residual statistics as the calibration file reports them.

use scanrig_core::rig::Residuals;

/// Mean, RMS and maximum of residual magnitudes (reprojection errors in px, point-to-plane
/// distances in m, …); all zero for no residuals.
pub fn residual_stats(magnitudes: &[f64], unit: &str) -> Residuals {
    let n = magnitudes.len().max(1) as f64;
    Residuals {
        mean: magnitudes.iter().map(|m| m.abs()).sum::<f64>() / n,
        rms: (magnitudes.iter().map(|m| m * m).sum::<f64>() / n).sqrt(),
        max: magnitudes.iter().map(|m| m.abs()).fold(0.0, f64::max),
        unit: unit.to_string(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mean_rms_and_max_of_magnitudes() {
        let r = residual_stats(&[3.0, -4.0], "px");
        assert_eq!((r.mean, r.max), (3.5, 4.0));
        assert!((r.rms - 12.5f64.sqrt()).abs() < 1e-12);
        assert_eq!(residual_stats(&[], "m").rms, 0.0);
    }
}
