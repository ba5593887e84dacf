//! Weighted linear least squares by normal equations, small and dense.
//!
//! Both estimators are linear in their parameters (clock line values, slopes and the minimum
//! scan delay), with at most a few dozen parameters, so accumulating AᵀWA and solving it by
//! Cholesky is exact enough and needs no linear-algebra crate. The factor is kept to give
//! parameter variances, which become the quality figures (e.g. the drift's standard error).

use super::ClockError;

/// Accumulated AᵀWA and AᵀWy of a weighted least-squares problem with `n` parameters.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct NormalEquations {
    n: usize,
    ata: Vec<f64>,
    aty: Vec<f64>,
    weight_sum: f64,
}

/// One observation row: the non-zero coefficients as (parameter index, value).
pub(crate) type Row<'a> = &'a [(usize, f64)];

impl NormalEquations {
    pub(crate) fn new(n: usize) -> Self {
        Self {
            n,
            ata: vec![0.0; n * n],
            aty: vec![0.0; n],
            weight_sum: 0.0,
        }
    }

    /// Adds the observation `row · params = y` with weight `w` (1/σ²).
    pub(crate) fn add(&mut self, row: Row<'_>, y: f64, w: f64) {
        for &(i, ai) in row {
            self.aty[i] += w * ai * y;
            for &(j, aj) in row {
                self.ata[i * self.n + j] += w * ai * aj;
            }
        }
        self.weight_sum += w;
    }

    /// Multiplies everything accumulated so far by `factor`: exponential forgetting.
    pub(crate) fn scale(&mut self, factor: f64) {
        self.ata.iter_mut().for_each(|v| *v *= factor);
        self.aty.iter_mut().for_each(|v| *v *= factor);
        self.weight_sum *= factor;
    }

    /// Adds another problem over the same parameters.
    pub(crate) fn absorb(&mut self, other: &Self) {
        self.ata
            .iter_mut()
            .zip(&other.ata)
            .for_each(|(a, b)| *a += b);
        self.aty
            .iter_mut()
            .zip(&other.aty)
            .for_each(|(a, b)| *a += b);
        self.weight_sum += other.weight_sum;
    }

    /// Sum of the weights of all rows added (after forgetting).
    pub(crate) fn weight_sum(&self) -> f64 {
        self.weight_sum
    }

    /// Solves by Cholesky; [`ClockError::Singular`] when a parameter is not determined.
    pub(crate) fn solve(&self) -> Result<Solution, ClockError> {
        let n = self.n;
        let mut l = vec![0.0; n * n];
        for j in 0..n {
            let mut d = self.ata[j * n + j];
            for k in 0..j {
                d -= l[j * n + k] * l[j * n + k];
            }
            let scale = self.ata[j * n + j].abs();
            if !(d.is_finite() && d > 1e-13 * scale && scale > 0.0) {
                return Err(ClockError::Singular);
            }
            let d = d.sqrt();
            l[j * n + j] = d;
            for i in j + 1..n {
                let mut s = self.ata[i * n + j];
                for k in 0..j {
                    s -= l[i * n + k] * l[j * n + k];
                }
                l[i * n + j] = s / d;
            }
        }
        let chol = Cholesky { n, l };
        let params = chol.back(&chol.forward(&self.aty));
        Ok(Solution { params, chol })
    }
}

/// Lower-triangular factor L of AᵀWA = L·Lᵀ.
#[derive(Debug, Clone, PartialEq)]
struct Cholesky {
    n: usize,
    l: Vec<f64>,
}

impl Cholesky {
    /// Solves L·z = b.
    fn forward(&self, b: &[f64]) -> Vec<f64> {
        let n = self.n;
        let mut z = b.to_vec();
        for i in 0..n {
            for k in 0..i {
                z[i] -= self.l[i * n + k] * z[k];
            }
            z[i] /= self.l[i * n + i];
        }
        z
    }

    /// Solves Lᵀ·x = z.
    fn back(&self, z: &[f64]) -> Vec<f64> {
        let n = self.n;
        let mut x = z.to_vec();
        for i in (0..n).rev() {
            for k in i + 1..n {
                x[i] -= self.l[k * n + i] * x[k];
            }
            x[i] /= self.l[i * n + i];
        }
        x
    }
}

/// The least-squares parameters and what is needed for their covariance.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Solution {
    params: Vec<f64>,
    chol: Cholesky,
}

impl Solution {
    pub(crate) fn params(&self) -> &[f64] {
        &self.params
    }

    /// Variance of the linear combination c·params: cᵀ(AᵀWA)⁻¹c = |L⁻¹c|². Meaningful when the
    /// weights were 1/σ² of the observations.
    pub(crate) fn variance(&self, c: &[f64]) -> f64 {
        self.chol.forward(c).iter().map(|z| z * z).sum()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fits_a_line_and_its_slope_variance() {
        // y = 2 + 3x at x = 0..4, unit weights.
        let mut normal = NormalEquations::new(2);
        for x in 0..5 {
            let x = f64::from(x);
            normal.add(&[(0, 1.0), (1, x)], 2.0 + 3.0 * x, 1.0);
        }
        let solution = normal.solve().expect("determined");
        assert!((solution.params()[0] - 2.0).abs() < 1e-12);
        assert!((solution.params()[1] - 3.0).abs() < 1e-12);
        // Var(slope) = 1/Σ(x − x̄)² = 1/10.
        assert!((solution.variance(&[0.0, 1.0]) - 0.1).abs() < 1e-12);
    }

    #[test]
    fn forgetting_and_absorbing_keep_the_solution() {
        let mut a = NormalEquations::new(2);
        a.add(&[(0, 1.0), (1, 0.0)], 1.0, 1.0);
        let mut b = NormalEquations::new(2);
        b.add(&[(0, 1.0), (1, 1.0)], 3.0, 1.0);
        b.scale(0.25);
        a.absorb(&b);
        assert!((a.weight_sum() - 1.25).abs() < 1e-12);
        let params = a.solve().expect("determined").params().to_vec();
        assert!((params[0] - 1.0).abs() < 1e-12 && (params[1] - 2.0).abs() < 1e-12);
    }

    #[test]
    fn undetermined_parameter_is_an_error() {
        let mut normal = NormalEquations::new(2);
        normal.add(&[(0, 1.0)], 1.0, 1.0);
        assert_eq!(normal.solve(), Err(ClockError::Singular));
    }
}
