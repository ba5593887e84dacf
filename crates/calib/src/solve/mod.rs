//! Nonlinear least squares for every estimator: Levenberg–Marquardt (the
//! `levenberg-marquardt` crate, MINPACK's algorithm) inside iteratively reweighted least
//! squares for robust losses, and the covariance of the estimate.
//!
//! An estimator describes its model as a [`Problem`] — parameters in, residuals out, an
//! analytic Jacobian if it has one — and [`solve`] returns a [`Fit`]: the parameters, the
//! residuals, the robust weight of every residual group, and the covariance of the estimate.
//! For plain least squares that is σ̂²·(JᵀJ)⁻¹ with σ̂² = Σ rᵢ² / (n − p), the a-posteriori
//! variance of unit weight that Bouguet's toolbox and OpenCV's `calibrateCameraExtended`
//! also use. For a robust loss it is Huber's M-estimator covariance (Huber, *Robust
//! Statistics*, 1981, §7.6), K²·[Σ ψ(rᵢ)² / (n − p)] / [mean ψ'(r)]²·(JᵀJ)⁻¹, ψ the loss's
//! influence: σ̂²·(JᵀWJ)⁻¹ with the weighted residuals would understate it (a Huber loss at
//! the noise level, by about 16 % in σ: the weights shrink the residuals that say how noisy
//! the data are). Its square roots are the standard deviations the calibration file reports
//! — or, for a problem whose residuals come in clusters that share errors
//! ([`Problem::clusters`]: a sweep's points share its timing, a board pose's points its
//! pose), a jackknife over the clusters where that is larger.
//!
//! Robust losses act per *group* of residuals (a pixel's u and v together), so one bad
//! correspondence is down-weighted as a whole, not one axis at a time.
//!
//! A problem whose parameters split into a few shared ones and many small independent blocks
//! says so ([`Problem::blocks`]), and each Levenberg–Marquardt step then eliminates the blocks
//! (`blocks`: the Schur complement) instead of factoring the whole Jacobian; the covariance
//! is the same dense one either way.

mod blocks;

use std::cell::Cell;

use levenberg_marquardt::{LeastSquaresProblem, LevenbergMarquardt};
use nalgebra::{DMatrix, DVector, Dyn, Owned};
use rayon::prelude::*;

pub use blocks::BlockLayout;

/// A model to fit: parameters in, residuals out.
pub trait Problem: Sync {
    /// How many parameters the model has.
    fn parameter_count(&self) -> usize;

    /// The residuals at `params`, appended to `out` (which arrives empty). Every call must
    /// produce the same number of residuals, a multiple of [`Problem::group_size`]; a value
    /// that cannot be computed (a point behind the camera) should be a large finite residual,
    /// not NaN.
    fn residuals(&self, params: &[f64], out: &mut Vec<f64>);

    /// Residuals per robust group (2 for an image point's u, v).
    fn group_size(&self) -> usize {
        1
    }

    /// The Jacobian (residuals × parameters) at `params`, if the model has it in closed form;
    /// `None` (the default) differentiates numerically by central differences.
    fn jacobian(&self, _params: &[f64]) -> Option<DMatrix<f64>> {
        None
    }

    /// The step of the numerical derivative along parameter `index` at `value`.
    fn derivative_step(&self, _index: usize, value: f64) -> f64 {
        1e-6 * value.abs().max(1.0)
    }

    /// Which cluster each residual group belongs to, where the errors of one cluster may be
    /// shared (the points of one sweep share its timing error): the standard deviations then
    /// take a jackknife over the clusters into account ([`Fit::std_dev`]). `None` (the
    /// default): every group's error is its own.
    fn clusters(&self) -> Option<Vec<usize>> {
        None
    }

    /// How the parameters split into shared ones and independent blocks, where they do (a
    /// camera's intrinsics and one pose per view): Levenberg–Marquardt then eliminates the
    /// blocks at every step ([`BlockLayout`]) instead of factoring the whole Jacobian. `None`
    /// (the default): the dense solver.
    fn blocks(&self) -> Option<BlockLayout> {
        None
    }
}

/// How residual groups are weighted (`scale` in the residuals' unit).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Loss {
    /// Plain least squares.
    Squared,
    /// Quadratic within `scale`, linear beyond: outliers count, but not squared.
    Huber { scale: f64 },
    /// Cauchy (Lorentzian): far outliers fade out almost completely.
    Cauchy { scale: f64 },
}

impl Loss {
    /// The IRLS weight of a group whose residual norm is `norm`.
    pub fn weight(self, norm: f64) -> f64 {
        match self {
            Loss::Squared => 1.0,
            Loss::Huber { scale } => {
                if norm <= scale {
                    1.0
                } else {
                    scale / norm
                }
            }
            Loss::Cauchy { scale } => 1.0 / (1.0 + (norm / scale).powi(2)),
        }
    }

    /// The mean slope of the influence ψ(g) = w(‖g‖)·g over the `size` residuals of a group
    /// whose norm is `norm`: tr(∂ψ/∂g) / size = w + w'(‖g‖)·‖g‖ / size.
    fn influence_slope(self, norm: f64, size: usize) -> f64 {
        self.weight(norm) + self.weight_slope_times_norm(norm) / size.max(1) as f64
    }

    /// w'(n)·n: how the weight falls off with the norm.
    fn weight_slope_times_norm(self, norm: f64) -> f64 {
        match self {
            Loss::Squared => 0.0,
            // w = k/n beyond k: w'·n = −k/n.
            Loss::Huber { scale } => {
                if norm <= scale {
                    0.0
                } else {
                    -scale / norm
                }
            }
            // w = 1/(1 + u²), u = n/k: w'·n = −2u²/(1 + u²)².
            Loss::Cauchy { .. } => {
                let w = self.weight(norm);
                -2.0 * (1.0 / w - 1.0) * w * w
            }
        }
    }
}

/// Options of [`solve`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SolveOptions {
    pub loss: Loss,
    /// Reweighting rounds at most (a robust loss only; plain least squares solves once).
    pub max_reweights: usize,
    /// Relative tolerance of the LM stopping tests (MINPACK's ftol = xtol).
    pub tolerance: f64,
}

impl Default for SolveOptions {
    fn default() -> Self {
        SolveOptions {
            loss: Loss::Squared,
            max_reweights: 10,
            tolerance: 1e-12,
        }
    }
}

/// Why a fit failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum SolveError {
    #[error("{residuals} residuals cannot determine {parameters} parameters")]
    TooFewResiduals { residuals: usize, parameters: usize },
    #[error("the residuals are not finite at the {at} parameters")]
    NotFinite { at: &'static str },
    #[error(
        "the data do not determine parameter {parameter} (and those it trades off with): \
         the normal matrix has condition number {condition:.3e}"
    )]
    Degenerate { parameter: usize, condition: f64 },
    #[error("Levenberg–Marquardt failed: {0}")]
    Failed(String),
}

/// A solved problem.
#[derive(Debug, Clone)]
pub struct Fit {
    pub params: Vec<f64>,
    /// Unweighted residuals at `params`.
    pub residuals: Vec<f64>,
    /// Robust weight of each residual group (all 1 for [`Loss::Squared`]).
    pub weights: Vec<f64>,
    /// The covariance of the estimate (see the module docs), parameters × parameters.
    pub covariance: DMatrix<f64>,
    /// σ̂: the a-posteriori standard deviation of a unit-weight residual.
    pub sigma: f64,
    /// One standard deviation per parameter from a jackknife over the problem's
    /// [`Problem::clusters`] (`None` without clusters, or when one cannot be left out).
    pub cluster_std_dev: Option<Vec<f64>>,
    /// Residual evaluations spent, a Jacobian counted as the 2·p of central differences.
    pub evaluations: usize,
}

impl Fit {
    /// One standard deviation per parameter: the covariance's, or the cluster jackknife's
    /// where that is larger (errors shared within clusters make the covariance, which takes
    /// every residual as independent, too small; it never claims less than the covariance).
    pub fn std_dev(&self) -> Vec<f64> {
        (0..self.params.len())
            .map(|i| {
                let plain = self.covariance[(i, i)].max(0.0).sqrt();
                self.cluster_std_dev
                    .as_ref()
                    .map_or(plain, |jackknife| plain.max(jackknife[i]))
            })
            .collect()
    }

    /// The norm of each residual group (a pixel's reprojection error), unweighted.
    pub fn group_norms(&self, group_size: usize) -> Vec<f64> {
        self.residuals
            .chunks(group_size.max(1))
            .map(|g| g.iter().map(|r| r * r).sum::<f64>().sqrt())
            .collect()
    }
}

/// Fits `problem` from `start`.
pub fn solve<P: Problem>(
    problem: &P,
    start: &[f64],
    options: &SolveOptions,
) -> Result<Fit, SolveError> {
    let parameters = problem.parameter_count();
    let group = problem.group_size().max(1);
    let mut params = start.to_vec();
    let first = evaluate(problem, &params);
    if first.iter().any(|r| !r.is_finite()) {
        return Err(SolveError::NotFinite { at: "starting" });
    }
    if first.len() < parameters || !first.len().is_multiple_of(group) {
        return Err(SolveError::TooFewResiduals {
            residuals: first.len(),
            parameters,
        });
    }
    let mut weights = vec![1.0; first.len() / group];
    let mut evaluations = 1;
    let rounds = if options.loss == Loss::Squared {
        1
    } else {
        options.max_reweights.max(1)
    };
    let layout = problem.blocks();
    for _ in 0..rounds {
        let (next, spent) = match &layout {
            Some(layout) => {
                blocks::minimize(problem, layout, &weights, group, &params, options.tolerance)?
            }
            None => minimize_dense(problem, &weights, group, &params, options.tolerance)?,
        };
        evaluations += spent;
        if next.iter().any(|p| !p.is_finite()) {
            return Err(SolveError::NotFinite { at: "fitted" });
        }
        let residuals = evaluate(problem, &next);
        if residuals.iter().any(|r| !r.is_finite()) {
            return Err(SolveError::NotFinite { at: "fitted" });
        }
        let moved = next
            .iter()
            .zip(&params)
            .map(|(a, b)| (a - b).abs() / b.abs().max(1.0))
            .fold(0.0, f64::max);
        params = next;
        weights = residuals
            .chunks(group)
            .map(|g| {
                options
                    .loss
                    .weight(g.iter().map(|r| r * r).sum::<f64>().sqrt())
            })
            .collect();
        if moved < 1e-10 {
            break;
        }
    }
    let residuals = evaluate(problem, &params);
    let jacobian = weighted_jacobian(problem, &params, &weights, group);
    evaluations += jacobian_cost(parameters) + 1;
    let (covariance, sigma) = covariance(&jacobian, &residuals, &weights, group, options.loss)?;
    let cluster_std_dev = problem.clusters().and_then(|labels| {
        cluster_jackknife_std_dev(&jacobian, &residuals, &weights, options.loss, &labels)
    });
    Ok(Fit {
        params,
        residuals,
        weights,
        covariance,
        sigma,
        cluster_std_dev,
        evaluations,
    })
}

/// The jackknife over clusters, each left out by one Newton step from the fit (the CR3
/// cluster-robust covariance): with Aₖ = Σ_{g∈k} ψ'ᵍJᵍᵀJᵍ and gₖ = Σ_{g∈k} Jᵍᵀψ(rᵍ) (ψ the
/// loss's influence, ψ(r) = w·r with the robust weights w of the fit's last round, ψ' its
/// slope, negative slopes of a redescending loss taken as 0; J from `weighted_jacobian`,
/// which holds √W·J), leaving
/// cluster k out moves the estimate by dₖ = (A − Aₖ)⁻¹gₖ, and the covariance is
/// (C − 1)/C·Σₖ(dₖ − d̄)(dₖ − d̄)ᵀ. Without the leave-one-out (the plain sandwich, CR1) the
/// spread of ten clusters understates it (error/σ RMS 1.5 where the jackknife gives 1).
/// `None` with fewer than three clusters or where one cannot be left out (the others alone
/// do not constrain the fit).
fn cluster_jackknife_std_dev(
    weighted_jacobian: &DMatrix<f64>,
    residuals: &[f64],
    weights: &[f64],
    loss: Loss,
    labels: &[usize],
) -> Option<Vec<f64>> {
    let (rows, p) = weighted_jacobian.shape();
    if labels.is_empty() || !rows.is_multiple_of(labels.len()) {
        return None;
    }
    let group = rows / labels.len();
    let count = labels.iter().max().map_or(0, |&k| k + 1);
    // ψ'/w per group: the rows hold √w·J.
    let slope_over_weight: Vec<f64> = residuals
        .chunks(group)
        .zip(weights)
        .map(|(g, &w)| {
            let norm = g.iter().map(|r| r * r).sum::<f64>().sqrt();
            loss.influence_slope(norm, group).max(0.0) / w.max(f64::MIN_POSITIVE)
        })
        .collect();
    let mut shares = vec![(DMatrix::<f64>::zeros(p, p), DVector::<f64>::zeros(p)); count];
    for (row, jw) in weighted_jacobian.row_iter().enumerate() {
        let (normal, score) = &mut shares[labels[row / group]];
        let rw = residuals[row] * weights[row / group].sqrt();
        *normal += jw.transpose() * jw * slope_over_weight[row / group];
        *score += jw.transpose() * rw;
    }
    shares.retain(|(normal, _)| normal.iter().any(|&v| v != 0.0));
    if shares.len() < 3 {
        return None;
    }
    let total = shares
        .iter()
        .fold(DMatrix::zeros(p, p), |sum, (normal, _)| sum + normal);
    // Unit diagonal first, so parameters in different units do not look singular.
    let scale = DVector::from_fn(p, |i, _| 1.0 / total[(i, i)].max(f64::MIN_POSITIVE).sqrt());
    let scaling = DMatrix::from_diagonal(&scale);
    let steps: Vec<DVector<f64>> = shares
        .iter()
        .map(|(normal, score)| {
            let rest = &scaling * (&total - normal) * &scaling;
            Some(&scaling * rest.try_inverse()? * &scaling * score)
        })
        .collect::<Option<_>>()?;
    let clusters = steps.len() as f64;
    let mean = steps.iter().fold(DVector::zeros(p), |sum, d| sum + d) / clusters;
    let spread = steps.iter().fold(DMatrix::zeros(p, p), |sum, d| {
        let centred = d - &mean;
        sum + &centred * centred.transpose()
    });
    let covariance = spread * ((clusters - 1.0) / clusters);
    Some((0..p).map(|i| covariance[(i, i)].max(0.0).sqrt()).collect())
}

/// Levenberg–Marquardt by the `levenberg-marquardt` crate (MINPACK's pivoted QR of the
/// whole Jacobian); returns the parameters and the evaluations spent.
fn minimize_dense<P: Problem>(
    problem: &P,
    weights: &[f64],
    group: usize,
    start: &[f64],
    tolerance: f64,
) -> Result<(Vec<f64>, usize), SolveError> {
    let weighted = Weighted {
        problem,
        weights,
        group,
        params: DVector::from_column_slice(start),
        jacobians: Cell::new(0),
    };
    let (done, report) = LevenbergMarquardt::new()
        .with_ftol(tolerance)
        .with_xtol(tolerance)
        .minimize(weighted);
    if report.termination.was_usage_issue() {
        return Err(SolveError::Failed(format!("{:?}", report.termination)));
    }
    let evaluations =
        report.number_of_evaluations + done.jacobians.get() * jacobian_cost(start.len());
    Ok((done.params.iter().copied().collect(), evaluations))
}

/// What [`Fit::evaluations`] counts for one Jacobian: the 2·p residual evaluations of central
/// differences (an analytic Jacobian costs less, but the count stays comparable).
fn jacobian_cost(parameters: usize) -> usize {
    2 * parameters
}

/// The residuals at `params`, each scaled by √weight of its group; `None` where one is not
/// finite.
fn weighted_residuals<P: Problem>(
    problem: &P,
    params: &[f64],
    weights: &[f64],
    group: usize,
) -> Option<Vec<f64>> {
    let mut residuals = evaluate(problem, params);
    for (values, &w) in residuals.chunks_mut(group).zip(weights) {
        values.iter_mut().for_each(|v| *v *= w.sqrt());
    }
    residuals.iter().all(|v| v.is_finite()).then_some(residuals)
}

fn evaluate<P: Problem>(problem: &P, params: &[f64]) -> Vec<f64> {
    let mut out = Vec::new();
    problem.residuals(params, &mut out);
    out
}

/// The covariance of the estimate (see the module docs) from the weighted Jacobian √W·J, and
/// σ̂ = √(Σ wᵢ rᵢ² / (n − p)); or the parameter the data leave free.
fn covariance(
    weighted_jacobian: &DMatrix<f64>,
    residuals: &[f64],
    weights: &[f64],
    group: usize,
    loss: Loss,
) -> Result<(DMatrix<f64>, f64), SolveError> {
    let (n, p) = weighted_jacobian.shape();
    // JᵀJ: the robust weights (all > 0) divided back out of the rows.
    let mut jacobian = weighted_jacobian.clone();
    for (row, w) in (0..n).zip(weights.iter().flat_map(|w| std::iter::repeat_n(w, group))) {
        jacobian
            .row_mut(row)
            .unscale_mut(w.sqrt().max(f64::MIN_POSITIVE));
    }
    let normal = jacobian.transpose() * &jacobian;
    // Scale to unit diagonal first, so parameters in different units (px and radians) do
    // not make a well-posed problem look ill-conditioned.
    let scale: Vec<f64> = (0..p)
        .map(|i| {
            let d = normal[(i, i)];
            if d > 0.0 { 1.0 / d.sqrt() } else { 0.0 }
        })
        .collect();
    let scaled = DMatrix::from_fn(p, p, |i, j| normal[(i, j)] * scale[i] * scale[j]);
    let svd = scaled.clone().svd(true, true);
    let largest = svd.singular_values.max();
    let (weakest, smallest) = svd
        .singular_values
        .iter()
        .copied()
        .enumerate()
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .unwrap_or((0, 0.0));
    let condition = largest / smallest.max(f64::MIN_POSITIVE);
    if scale.contains(&0.0) || condition > 1e14 {
        let parameter = match scale.iter().position(|&s| s == 0.0) {
            Some(free) => free,
            None => svd
                .v_t
                .as_ref()
                .map_or(0, |v_t| v_t.row(weakest).transpose().iamax()),
        };
        return Err(SolveError::Degenerate {
            parameter,
            condition,
        });
    }
    let inverse = svd
        .pseudo_inverse(0.0)
        .map_err(|e| SolveError::Failed(e.to_string()))?;
    let norms: Vec<(f64, f64)> = residuals
        .chunks(group)
        .zip(weights)
        .map(|(g, &w)| (g.iter().map(|r| r * r).sum::<f64>(), w))
        .collect();
    let dof = n.saturating_sub(p).max(1) as f64;
    let sigma2 = norms.iter().map(|(sq, w)| w * sq).sum::<f64>() / dof;
    // Huber's: Σψ² / (n − p) over the squared mean slope of ψ, with his small-sample factor.
    let influence2 = norms.iter().map(|(sq, w)| w * w * sq).sum::<f64>() / dof;
    let slopes: Vec<f64> = norms
        .iter()
        .map(|(sq, _)| loss.influence_slope(sq.sqrt(), group))
        .collect();
    let groups = slopes.len().max(1) as f64;
    let mean_slope = slopes.iter().sum::<f64>() / groups;
    let slope_var = slopes.iter().map(|s| (s - mean_slope).powi(2)).sum::<f64>() / groups;
    // Most residuals past a redescending loss's scale: the slope says nothing; fall back to
    // the weighted form.
    let variance = if mean_slope > 0.1 {
        let k = 1.0 + p as f64 / n.max(1) as f64 * slope_var / (mean_slope * mean_slope);
        k * k * influence2 / (mean_slope * mean_slope)
    } else {
        sigma2
    };
    let covariance = DMatrix::from_fn(p, p, |i, j| {
        variance * inverse[(i, j)] * scale[i] * scale[j]
    });
    Ok((covariance, sigma2.sqrt()))
}

/// √W·J: the problem's Jacobian (analytic or by central differences, columns in parallel)
/// with each row scaled by its group's √weight.
fn weighted_jacobian<P: Problem>(
    problem: &P,
    params: &[f64],
    weights: &[f64],
    group: usize,
) -> DMatrix<f64> {
    let mut jacobian = problem
        .jacobian(params)
        .unwrap_or_else(|| numeric_jacobian(problem, params));
    if weights.iter().any(|&w| w != 1.0) {
        // Column by column: the matrix is column-major, and a row walk strides through it.
        let row_scale = DVector::from_fn(jacobian.nrows(), |row, _| {
            weights.get(row / group).copied().unwrap_or(1.0).sqrt()
        });
        for mut column in jacobian.column_iter_mut() {
            column.component_mul_assign(&row_scale);
        }
    }
    jacobian
}

fn numeric_jacobian<P: Problem>(problem: &P, params: &[f64]) -> DMatrix<f64> {
    let columns: Vec<Vec<f64>> = (0..params.len())
        .into_par_iter()
        .map(|i| {
            let h = problem.derivative_step(i, params[i]);
            let mut shifted = params.to_vec();
            shifted[i] = params[i] + h;
            let plus = evaluate(problem, &shifted);
            shifted[i] = params[i] - h;
            let minus = evaluate(problem, &shifted);
            plus.iter()
                .zip(&minus)
                .map(|(a, b)| (a - b) / (2.0 * h))
                .collect()
        })
        .collect();
    let rows = columns.first().map_or(0, Vec::len);
    DMatrix::from_fn(rows, params.len(), |r, c| columns[c][r])
}

/// The problem as the LM crate sees it: residuals scaled by √weight of their group.
struct Weighted<'a, P> {
    problem: &'a P,
    weights: &'a [f64],
    group: usize,
    params: DVector<f64>,
    /// Jacobians computed, for [`Fit::evaluations`].
    jacobians: Cell<usize>,
}

impl<P: Problem> LeastSquaresProblem<f64, Dyn, Dyn> for Weighted<'_, P> {
    type ResidualStorage = Owned<f64, Dyn>;
    type JacobianStorage = Owned<f64, Dyn, Dyn>;
    type ParameterStorage = Owned<f64, Dyn>;

    fn set_params(&mut self, x: &DVector<f64>) {
        self.params.copy_from(x);
    }

    fn params(&self) -> DVector<f64> {
        self.params.clone()
    }

    fn residuals(&self) -> Option<DVector<f64>> {
        weighted_residuals(
            self.problem,
            self.params.as_slice(),
            self.weights,
            self.group,
        )
        .map(DVector::from_vec)
    }

    fn jacobian(&self) -> Option<DMatrix<f64>> {
        self.jacobians.set(self.jacobians.get() + 1);
        let j = weighted_jacobian(
            self.problem,
            self.params.as_slice(),
            self.weights,
            self.group,
        );
        j.iter().all(|v| v.is_finite()).then_some(j)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// y = a·exp(b·x) sampled with known noise, plus optional gross outliers.
    struct Exponential {
        samples: Vec<(f64, f64)>,
    }

    impl Problem for Exponential {
        fn parameter_count(&self) -> usize {
            2
        }
        fn residuals(&self, p: &[f64], out: &mut Vec<f64>) {
            out.extend(
                self.samples
                    .iter()
                    .map(|(x, y)| p[0] * (p[1] * x).exp() - y),
            );
        }
    }

    fn samples(noise: &[f64]) -> Vec<(f64, f64)> {
        noise
            .iter()
            .enumerate()
            .map(|(i, e)| {
                let x = i as f64 / 10.0;
                (x, 2.0 * (0.5 * x).exp() + e)
            })
            .collect()
    }

    /// A line y = a + b·x through points in clusters that share an offset: cluster k holds
    /// 50 points at x in [k, k + 1) (metres, say), its offset drawn once for all of them.
    struct ClusteredLine {
        points: Vec<(usize, f64, f64)>,
        clustered: bool,
    }

    impl Problem for ClusteredLine {
        fn parameter_count(&self) -> usize {
            2
        }
        fn residuals(&self, p: &[f64], out: &mut Vec<f64>) {
            out.extend(self.points.iter().map(|&(_, x, y)| p[0] + p[1] * x - y));
        }
        fn clusters(&self) -> Option<Vec<usize>> {
            self.clustered
                .then(|| self.points.iter().map(|&(k, _, _)| k).collect())
        }
    }

    /// Over 60 seeds of 10 clusters with a shared offset (σ 0.05) and per-point noise (σ
    /// 0.1), the RMS of (a, b)'s error over the reported σ, with or without the clusters.
    fn clustered_z_rms(clustered: bool, loss: Loss) -> [f64; 2] {
        let mut z2 = [0.0; 2];
        let seeds = 60;
        for seed in 0..seeds {
            let mut rng = scanrig_core::numerics::rng::Rng::seed_from(seed);
            let mut points = Vec::new();
            for k in 0..10 {
                let shared = 0.05 * rng.normal();
                for i in 0..50 {
                    let x = k as f64 + i as f64 / 50.0;
                    points.push((k, x, 1.0 + 0.5 * x + shared + 0.1 * rng.normal()));
                }
            }
            let problem = ClusteredLine { points, clustered };
            let options = SolveOptions {
                loss,
                ..SolveOptions::default()
            };
            let fit = solve(&problem, &[0.0, 0.0], &options).expect("fits");
            let sd = fit.std_dev();
            for (k, truth) in [1.0, 0.5].into_iter().enumerate() {
                z2[k] += ((fit.params[k] - truth) / sd[k]).powi(2);
            }
        }
        z2.map(|s| (s / seeds as f64).sqrt())
    }

    #[test]
    fn the_cluster_jackknife_keeps_standard_deviations_honest_when_clusters_share_errors() {
        let plain = clustered_z_rms(false, Loss::Squared);
        let clustered = clustered_z_rms(true, Loss::Squared);
        let robust = clustered_z_rms(true, Loss::Huber { scale: 0.1 });
        eprintln!("error/σ RMS: plain {plain:?}, clusters {clustered:?}, Huber {robust:?}");
        // 500 points that are 10 looks at the offsets: the covariance is 3× too small here
        // (RMS 3.3). The jackknife's own spread from 10 clusters (a t with 9 degrees of
        // freedom: RMS 1.13) leaves it 1.1–1.3.
        assert!(plain.iter().all(|&z| z > 1.8), "{plain:?}");
        for z in clustered.iter().chain(&robust) {
            assert!((0.7..1.4).contains(z), "{clustered:?} {robust:?}");
        }
    }

    /// A deterministic ±σ pattern with mean 0 and RMS σ.
    fn pattern(n: usize, sigma: f64) -> Vec<f64> {
        (0..n)
            .map(|i| if (i * 7 + 3) % 4 < 2 { sigma } else { -sigma })
            .collect()
    }

    #[test]
    fn fits_and_reports_the_standard_deviations_of_linear_theory() {
        let problem = Exponential {
            samples: samples(&pattern(40, 0.01)),
        };
        let fit = solve(&problem, &[1.0, 0.1], &SolveOptions::default()).expect("fits");
        assert!((fit.params[0] - 2.0).abs() < 0.01, "{:?}", fit.params);
        assert!((fit.params[1] - 0.5).abs() < 0.005, "{:?}", fit.params);
        // σ̂ recovers the noise; the standard deviations are those of the linearised model.
        assert!((fit.sigma - 0.01).abs() < 0.002, "σ̂ = {}", fit.sigma);
        let sd = fit.std_dev();
        assert!(sd[0] > 1e-4 && sd[0] < 0.02, "{sd:?}");
        assert!(
            (fit.params[0] - 2.0).abs() < 4.0 * sd[0],
            "{:?} ± {sd:?}",
            fit.params
        );
    }

    #[test]
    fn a_robust_loss_ignores_gross_outliers_that_ruin_plain_least_squares() {
        let mut noise = pattern(40, 0.01);
        noise[5] = 5.0;
        noise[30] = -8.0;
        let problem = Exponential {
            samples: samples(&noise),
        };
        let plain = solve(&problem, &[1.0, 0.1], &SolveOptions::default()).expect("fits");
        let robust = solve(
            &problem,
            &[1.0, 0.1],
            &SolveOptions {
                loss: Loss::Cauchy { scale: 0.03 },
                ..SolveOptions::default()
            },
        )
        .expect("fits");
        assert!((plain.params[1] - 0.5).abs() > 0.01, "{:?}", plain.params);
        assert!(
            (robust.params[1] - 0.5).abs() < 0.005,
            "{:?}",
            robust.params
        );
        assert!(robust.weights[5] < 0.01 && robust.weights[30] < 0.01);
    }

    #[test]
    fn a_parameter_the_data_cannot_see_is_named() {
        /// The second parameter never enters the residuals.
        struct Blind;
        impl Problem for Blind {
            fn parameter_count(&self) -> usize {
                2
            }
            fn residuals(&self, p: &[f64], out: &mut Vec<f64>) {
                out.extend([p[0] - 1.0, p[0] - 1.2, p[0] - 0.9]);
            }
        }
        let e = solve(&Blind, &[0.0, 0.0], &SolveOptions::default()).expect_err("degenerate");
        assert!(
            matches!(e, SolveError::Degenerate { parameter: 1, .. }),
            "{e}"
        );
    }

    #[test]
    fn too_few_residuals_and_non_finite_starts_are_errors() {
        let one = Exponential {
            samples: samples(&[0.0]),
        };
        assert!(matches!(
            solve(&one, &[1.0, 0.1], &SolveOptions::default()),
            Err(SolveError::TooFewResiduals {
                residuals: 1,
                parameters: 2
            })
        ));
        let problem = Exponential {
            samples: samples(&pattern(10, 0.01)),
        };
        assert!(matches!(
            solve(&problem, &[f64::NAN, 0.1], &SolveOptions::default()),
            Err(SolveError::NotFinite { .. })
        ));
    }
}
