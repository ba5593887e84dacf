//! Quality figures of a clock fit, for the recorder's status and `scanrig info`.

/// How well a clock model fits its data.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct ClockQuality {
    /// RMS of the used TM1 midpoints against the model. It includes the counter's 1 ms
    /// quantisation (0.29 ms RMS), so values near 0.3–0.5 ms mean a clean link.
    pub tm1_residual_rms_ns: f64,
    /// Largest absolute TM1 residual among the used samples.
    pub tm1_residual_max_ns: f64,
    /// Device clock rate relative to the host, ppm; positive when the device runs fast.
    pub drift_ppm: f64,
    /// Standard error of `drift_ppm`. About the prior (200 ppm by default) when the data
    /// cannot tell, e.g. a single burst and no scans.
    pub drift_std_dev_ppm: f64,
    /// TM1 samples the model rests on (after burst selection and outlier rejection).
    pub tm1_samples_used: usize,
    /// Envelope points (blocks of scans) the model rests on; for the online estimator, the
    /// effective number left after forgetting.
    pub envelope_points_used: usize,
}

impl ClockQuality {
    /// Combines per-epoch figures: RMS over all samples, the largest maximum, counts summed and
    /// the drift averaged with inverse-variance weights (one crystal, measured several times).
    /// `None` for no parts.
    pub fn pooled(parts: &[ClockQuality]) -> Option<ClockQuality> {
        let first = parts.first()?;
        let used: usize = parts.iter().map(|q| q.tm1_samples_used).sum();
        let sum_sq: f64 = parts
            .iter()
            .map(|q| q.tm1_samples_used as f64 * q.tm1_residual_rms_ns.powi(2))
            .sum();
        let weights: Vec<f64> = parts
            .iter()
            .map(|q| q.drift_std_dev_ppm.powi(-2))
            .map(|w| if w.is_finite() { w } else { 0.0 })
            .collect();
        let weight_sum: f64 = weights.iter().sum();
        let (drift_ppm, drift_std_dev_ppm) = if weight_sum > 0.0 {
            let mean = parts
                .iter()
                .zip(&weights)
                .map(|(q, w)| q.drift_ppm * w)
                .sum::<f64>()
                / weight_sum;
            (mean, weight_sum.sqrt().recip())
        } else {
            (first.drift_ppm, first.drift_std_dev_ppm)
        };
        Some(ClockQuality {
            tm1_residual_rms_ns: if used > 0 {
                (sum_sq / used as f64).sqrt()
            } else {
                0.0
            },
            tm1_residual_max_ns: parts
                .iter()
                .map(|q| q.tm1_residual_max_ns)
                .fold(0.0, f64::max),
            drift_ppm,
            drift_std_dev_ppm,
            tm1_samples_used: used,
            envelope_points_used: parts.iter().map(|q| q.envelope_points_used).sum(),
        })
    }
}

/// RMS and maximum of absolute residuals.
pub(crate) fn rms_and_max(residuals: impl IntoIterator<Item = f64>) -> (f64, f64) {
    let (n, sum_sq, max) = residuals
        .into_iter()
        .fold((0usize, 0.0, 0.0f64), |(n, s, m), r| {
            (n + 1, s + r * r, m.max(r.abs()))
        });
    if n == 0 {
        (0.0, 0.0)
    } else {
        ((sum_sq / n as f64).sqrt(), max)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn quality(rms: f64, drift: f64, sigma: f64, used: usize) -> ClockQuality {
        ClockQuality {
            tm1_residual_rms_ns: rms,
            tm1_residual_max_ns: 2.0 * rms,
            drift_ppm: drift,
            drift_std_dev_ppm: sigma,
            tm1_samples_used: used,
            envelope_points_used: 10,
        }
    }

    #[test]
    fn pooling_weights_drift_by_precision() {
        let pooled =
            ClockQuality::pooled(&[quality(3.0, 100.0, 1.0, 1), quality(1.0, 110.0, 3.0, 3)])
                .expect("two parts");
        assert!((pooled.drift_ppm - 101.0).abs() < 1e-9);
        assert!((pooled.drift_std_dev_ppm - (0.9f64).sqrt()).abs() < 1e-9);
        assert!((pooled.tm1_residual_rms_ns - 3.0f64.sqrt()).abs() < 1e-9);
        assert_eq!(pooled.tm1_residual_max_ns, 6.0);
        assert_eq!(pooled.tm1_samples_used, 4);
        assert_eq!(pooled.envelope_points_used, 20);
        assert_eq!(ClockQuality::pooled(&[]), None);
    }

    #[test]
    fn rms_and_max_of_nothing_is_zero() {
        assert_eq!(rms_and_max([]), (0.0, 0.0));
        assert_eq!(rms_and_max([3.0, -4.0]), ((12.5f64).sqrt(), 4.0));
    }
}
