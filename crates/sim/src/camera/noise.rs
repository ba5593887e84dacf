//! Sensor noise: the model ([`SensorNoise`]: Gaussian read noise plus shot noise whose
//! variance grows with the signal) and the deviates it draws.
//!
//! Speed matters here — a 752×480 `rgb8` frame needs 1.1 M deviates, and load tests want
//! two cameras at 60 fps — so deviates are not made by Box–Muller per sample. One table of
//! 2¹⁶ standard normals is drawn once from a fixed seed with [`Rng::normal`] and
//! standardised (mean 0, σ 1 exactly); each sample then takes 16 bits of the frame's own
//! [`Rng`] stream as an index. The marginal distribution is Gaussian to within the table's
//! resolution, and a (seed, frame, row) triple still names the same noise in every build.

use std::sync::OnceLock;

use scanrig_core::numerics::rng::Rng;

use super::SimCameraError;
use super::config::positive;

/// Noise in 8-bit digital numbers (DN). At analogue gain g and noise-free value S (DN,
/// after the gain), σ² = (g·`read_sigma_dn`)² + g·S / `electrons_per_dn`: read noise is
/// amplified by the gain, and shot noise is Poisson in the S·`electrons_per_dn`/g electrons
/// collected (large counts: Gaussian).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensorNoise {
    /// Read noise at unit gain, DN.
    pub read_sigma_dn: f64,
    /// Conversion gain at unit gain: electrons per DN.
    pub electrons_per_dn: f64,
}

impl Default for SensorNoise {
    /// A small CMOS sensor: 1 DN read noise, 25 e⁻/DN (σ ≈ 2.9 DN at 200 DN).
    fn default() -> Self {
        SensorNoise {
            read_sigma_dn: 1.0,
            electrons_per_dn: 25.0,
        }
    }
}

impl SensorNoise {
    /// σ in DN of a sample whose noise-free value is `signal_dn` at analogue `gain`.
    pub fn sigma_dn(&self, signal_dn: f64, gain: f64) -> f64 {
        let read = gain * self.read_sigma_dn;
        (read * read + gain * signal_dn.max(0.0) / self.electrons_per_dn).sqrt()
    }

    pub(crate) fn validate(&self) -> Result<(), SimCameraError> {
        super::config::within(
            "sensor.noise.read_sigma_dn",
            self.read_sigma_dn,
            0.0,
            f64::MAX,
        )?;
        positive("sensor.noise.electrons_per_dn", self.electrons_per_dn)
    }
}

const TABLE_BITS: u32 = 16;
const TABLE_LEN: usize = 1 << TABLE_BITS;
/// The seed of the deviates table: part of the noise's definition, never change it.
const TABLE_SEED: u64 = 0x4E01_5E7A_B1E0_0001;

/// 2¹⁶ standard normal deviates with mean exactly 0 and variance exactly 1.
fn standard_normals() -> &'static [f32] {
    static TABLE: OnceLock<Vec<f32>> = OnceLock::new();
    TABLE.get_or_init(|| {
        let mut rng = Rng::seed_from(TABLE_SEED);
        let raw: Vec<f64> = (0..TABLE_LEN).map(|_| rng.normal()).collect();
        let n = TABLE_LEN as f64;
        let mean = raw.iter().sum::<f64>() / n;
        let sigma = (raw.iter().map(|z| (z - mean).powi(2)).sum::<f64>() / n).sqrt();
        raw.iter().map(|z| ((z - mean) / sigma) as f32).collect()
    })
}

/// Standard normal deviates from one [`Rng`] stream, four per 64-bit draw.
pub(crate) struct NormalStream {
    rng: Rng,
    table: &'static [f32],
    bits: u64,
    left: u32,
}

impl NormalStream {
    /// The stream named by `words` (see [`Rng::for_stream`]).
    pub(crate) fn new(words: &[u64]) -> Self {
        NormalStream {
            rng: Rng::for_stream(words),
            table: standard_normals(),
            bits: 0,
            left: 0,
        }
    }

    pub(crate) fn next_normal(&mut self) -> f32 {
        if self.left == 0 {
            self.bits = self.rng.next_u64();
            self.left = 64 / TABLE_BITS;
        }
        let index = (self.bits & (TABLE_LEN as u64 - 1)) as usize;
        self.bits >>= TABLE_BITS;
        self.left -= 1;
        self.table.get(index).copied().unwrap_or(0.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_stream_is_standard_normal_and_repeatable() {
        let draw = |words: &[u64]| {
            let mut s = NormalStream::new(words);
            (0..100_000).map(|_| s.next_normal()).collect::<Vec<f32>>()
        };
        let a = draw(&[1, 2]);
        assert_eq!(a, draw(&[1, 2]));
        assert_ne!(a, draw(&[1, 3]));
        let n = a.len() as f64;
        let mean = a.iter().map(|&z| f64::from(z)).sum::<f64>() / n;
        let var = a
            .iter()
            .map(|&z| (f64::from(z) - mean).powi(2))
            .sum::<f64>()
            / n;
        assert!(mean.abs() < 0.01, "{mean}");
        assert!((var - 1.0).abs() < 0.02, "{var}");
        let beyond_2_sigma = a.iter().filter(|z| z.abs() > 2.0).count() as f64 / n;
        assert!((beyond_2_sigma - 0.0455).abs() < 0.004, "{beyond_2_sigma}");
    }

    #[test]
    fn shot_noise_grows_with_the_signal_and_gain_amplifies_read_noise() {
        let noise = SensorNoise::default();
        assert_eq!(noise.sigma_dn(0.0, 1.0), 1.0);
        assert!((noise.sigma_dn(200.0, 1.0) - (1.0f64 + 8.0).sqrt()).abs() < 1e-12);
        assert!((noise.sigma_dn(0.0, 4.0) - 4.0).abs() < 1e-12);
    }
}
