//! The project's seeded random numbers: [`SplitMix64`], the one generator, for draws in
//! order (RANSAC's samples, fault decisions, simulated clock jitter); [`Rng`], xoshiro256++
//! seeded through it, with normal deviates by Box–Muller, for the long noise streams of the
//! virtual rig; and a stateless hash for procedural textures and per-step streams.
//!
//! Hand-written rather than a crate so the streams can never change under a dependency
//! update: a seed names the same samples and the same noise in every build, which is what
//! makes a calibration and a simulated recording reproducible. Not for cryptography.

use std::f64::consts::TAU;

/// SplitMix64's output function: a bijective 64-bit mix, used to expand seeds and as a hash.
pub fn mix64(x: u64) -> u64 {
    let mut z = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// A hash of several words, order-sensitive (for per-cell colours, per-step streams).
pub fn hash(words: &[u64]) -> u64 {
    words
        .iter()
        .fold(0x5EED_5EED_5EED_5EED, |h, &w| mix64(h ^ mix64(w)))
}

/// SplitMix64 (Steele, Lea & Flood): a 64-bit counter stepped by the golden ratio, each step
/// through [`mix64`]. Small and fast; its stream is pinned by the tests of what draws from
/// it.
#[derive(Debug, Clone)]
pub struct SplitMix64(u64);

impl SplitMix64 {
    /// A generator whose whole stream is fixed by `seed`.
    pub fn new(seed: u64) -> Self {
        SplitMix64(seed)
    }

    pub fn next_u64(&mut self) -> u64 {
        let z = mix64(self.0);
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        z
    }

    /// Uniform in [0, 1), 53 bits.
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// True with probability `p` (never for 0, always for 1).
    pub fn chance(&mut self, p: f64) -> bool {
        p > 0.0 && self.uniform() < p
    }

    /// Uniform in 0..n (0 for n = 0).
    pub fn below(&mut self, n: u64) -> u64 {
        if n == 0 { 0 } else { self.next_u64() % n }
    }

    /// `k` distinct indices below `n` (partial Fisher–Yates), in the order drawn.
    pub fn sample(&mut self, n: usize, k: usize) -> Vec<usize> {
        let mut all: Vec<usize> = (0..n).collect();
        for i in 0..k.min(n) {
            let j = i + self.below((n - i) as u64) as usize;
            all.swap(i, j);
        }
        all.truncate(k.min(n));
        all
    }
}

/// xoshiro256++ (Blackman & Vigna), with a cached second Box–Muller deviate.
#[derive(Debug, Clone)]
pub struct Rng {
    state: [u64; 4],
    spare_normal: Option<f64>,
}

impl Rng {
    /// A generator whose whole stream is fixed by `seed`.
    pub fn seed_from(seed: u64) -> Self {
        let mut x = seed;
        let state = [(); 4].map(|()| {
            x = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
            mix64(x)
        });
        Rng {
            state,
            spare_normal: None,
        }
    }

    /// An independent stream identified by several words (e.g. seed, scan, step), so work
    /// can be split in any order, or in parallel, and draw the same numbers.
    pub fn for_stream(words: &[u64]) -> Self {
        Rng::seed_from(hash(words))
    }

    pub fn next_u64(&mut self) -> u64 {
        let s = &mut self.state;
        let result = s[0].wrapping_add(s[3]).rotate_left(23).wrapping_add(s[0]);
        let t = s[1] << 17;
        s[2] ^= s[0];
        s[3] ^= s[1];
        s[1] ^= s[2];
        s[0] ^= s[3];
        s[2] ^= t;
        s[3] = s[3].rotate_left(45);
        result
    }

    /// Uniform in [0, 1), 53 bits.
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// Standard normal (mean 0, σ 1) by Box–Muller; each pair of uniforms gives two.
    pub fn normal(&mut self) -> f64 {
        if let Some(z) = self.spare_normal.take() {
            return z;
        }
        let radius = (-2.0 * (1.0 - self.uniform()).ln()).sqrt(); // 1 − u ∈ (0, 1]
        let (sin, cos) = (TAU * self.uniform()).sin_cos();
        self.spare_normal = Some(radius * sin);
        radius * cos
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn same_seed_same_stream_and_streams_differ() {
        let a: Vec<u64> = (0..4)
            .scan(Rng::seed_from(7), |r, _| Some(r.next_u64()))
            .collect();
        let b: Vec<u64> = (0..4)
            .scan(Rng::seed_from(7), |r, _| Some(r.next_u64()))
            .collect();
        assert_eq!(a, b);
        assert_ne!(Rng::seed_from(8).next_u64(), a[0]);
        assert_ne!(
            Rng::for_stream(&[1, 2]).next_u64(),
            Rng::for_stream(&[2, 1]).next_u64()
        );
    }

    #[test]
    fn splitmix_is_the_reference_splitmix64() {
        // The first outputs for seed 0 of the reference implementation (Vigna's splitmix64.c).
        let mut rng = SplitMix64::new(0);
        assert_eq!(rng.next_u64(), 0xE220_A839_7B1D_CDAF);
        assert_eq!(rng.next_u64(), 0x6E78_9E6A_A1B9_65F4);
        let picks = SplitMix64::new(9).sample(10, 4);
        assert_eq!(picks.len(), 4);
        assert!(picks.iter().all(|&i| i < 10));
        let mut unique = picks.clone();
        unique.sort_unstable();
        unique.dedup();
        assert_eq!(unique.len(), 4);
        assert_eq!(SplitMix64::new(1).below(0), 0);
        assert!(!SplitMix64::new(1).chance(0.0) && SplitMix64::new(1).chance(1.0));
    }

    #[test]
    fn normal_deviates_have_unit_variance() {
        let mut rng = Rng::seed_from(42);
        let n = 200_000;
        let samples: Vec<f64> = (0..n).map(|_| rng.normal()).collect();
        let mean = samples.iter().sum::<f64>() / n as f64;
        let var = samples.iter().map(|z| (z - mean).powi(2)).sum::<f64>() / n as f64;
        assert!(mean.abs() < 0.01, "{mean}");
        assert!((var - 1.0).abs() < 0.02, "{var}");
        let u = rng.uniform();
        assert!((0.0..1.0).contains(&u));
    }
}
