//! Levenberg–Marquardt for problems whose parameters split into a few shared ones and many
//! small blocks, each residual group depending on the shared parameters and one block only
//! (a camera's intrinsics and one board pose per view, as in bundle adjustment).
//!
//! The normal equations' block-block part is then block-diagonal, so every step eliminates
//! the blocks (the Schur complement) and solves a system of the shared parameters alone, then
//! each block on its own. The `levenberg-marquardt` crate's pivoted QR of the whole Jacobian
//! costs n·p² per step for n residuals and p parameters; this costs n·(s + b)² to assemble,
//! s³ for the shared system and b³ per block. On 20 views of 48 corners (p = 129, s = 9,
//! b = 6) it took a whole calibration from 140 ms to 12 ms.
//!
//! The damping is Marquardt's (λ times the normal matrix's diagonal, so parameters in
//! different units are damped alike) with Nielsen's update of λ from the gain ratio (Madsen,
//! Nielsen & Tingleff, *Methods for Non-Linear Least Squares Problems*, 2004, §3.2); it stops
//! on MINPACK's tests, a relative cost reduction or a scaled step below the tolerance.

use nalgebra::{DMatrix, DVector};

use super::{Problem, SolveError, jacobian_cost, weighted_jacobian, weighted_residuals};

/// How a problem's parameters split ([`Problem::blocks`]): the first `shared`, then blocks of
/// `block_size` one after another.
#[derive(Debug, Clone, PartialEq)]
pub struct BlockLayout {
    /// Parameters every residual group may depend on.
    pub shared: usize,
    /// Parameters per block.
    pub block_size: usize,
    /// The block each residual group depends on besides the shared parameters.
    pub group_blocks: Vec<usize>,
}

impl BlockLayout {
    fn blocks(&self) -> usize {
        self.group_blocks.iter().max().map_or(0, |&k| k + 1)
    }

    /// Whether the layout describes `parameters` parameters and `groups` residual groups.
    fn check(&self, parameters: usize, groups: usize) -> Result<(), SolveError> {
        let described = self.shared + self.block_size * self.blocks();
        if described != parameters || self.group_blocks.len() != groups || self.block_size == 0 {
            return Err(SolveError::Failed(format!(
                "the block layout ({} shared + {} × {} parameters, {} groups) does not fit the \
                 problem ({parameters} parameters, {groups} groups)",
                self.shared,
                self.blocks(),
                self.block_size,
                self.group_blocks.len()
            )));
        }
        Ok(())
    }
}

/// Steps tried at most; a step may retry its damping up to [`MAX_DAMPING_TRIES`] times (λ
/// has then grown 2⁷⁸-fold: no step that small would show in the cost).
const MAX_STEPS: usize = 200;
const MAX_DAMPING_TRIES: usize = 12;
const INITIAL_DAMPING: f64 = 1e-3;

/// Minimises Σ wᵍ‖rᵍ‖² from `start` (`weights` per residual group of `group` residuals);
/// returns the parameters and the residual and Jacobian evaluations spent.
pub(super) fn minimize<P: Problem>(
    problem: &P,
    layout: &BlockLayout,
    weights: &[f64],
    group: usize,
    start: &[f64],
    tolerance: f64,
) -> Result<(Vec<f64>, usize), SolveError> {
    let weighted = |params: &[f64]| weighted_residuals(problem, params, weights, group);
    let mut params = start.to_vec();
    let mut residuals = weighted(&params).ok_or(SolveError::NotFinite { at: "starting" })?;
    layout.check(params.len(), residuals.len() / group)?;
    let mut cost = squared_norm(&residuals);
    let mut evaluations = 1;
    // λ is relative to each parameter's own curvature (Marquardt's scaling), so one start
    // suits every problem: a small one, the start being a closed form near the minimum.
    let mut lambda = INITIAL_DAMPING;
    let mut growth = 2.0;
    for _ in 0..MAX_STEPS {
        let jacobian = weighted_jacobian(problem, &params, weights, group);
        evaluations += jacobian_cost(params.len());
        if jacobian.iter().any(|v| !v.is_finite()) {
            return Err(SolveError::NotFinite { at: "fitted" });
        }
        let normal = Normal::assemble(&jacobian, &residuals, layout, group);
        let mut accepted = None;
        for _ in 0..MAX_DAMPING_TRIES {
            if let Some(step) = normal.damped_step(lambda) {
                let trial: Vec<f64> = params.iter().zip(step.iter()).map(|(p, d)| p + d).collect();
                evaluations += 1;
                if let Some(trial_residuals) = weighted(&trial) {
                    let trial_cost = squared_norm(&trial_residuals);
                    let predicted = normal.predicted_reduction(&step, lambda);
                    if trial_cost < cost && predicted > 0.0 {
                        let gain = (cost - trial_cost) / predicted;
                        lambda *= (1.0 - (2.0 * gain - 1.0).powi(3)).max(1.0 / 3.0);
                        growth = 2.0;
                        accepted = Some((trial, trial_residuals, trial_cost, step));
                        break;
                    }
                }
            }
            lambda *= growth;
            growth *= 2.0;
        }
        // No damping found a lower cost: the start of this step is the minimum as far as
        // rounding lets it be seen.
        let Some((trial, trial_residuals, trial_cost, step)) = accepted else {
            break;
        };
        let reduction = cost - trial_cost;
        let scaled_step = normal.scaled_norm(step.as_slice());
        params = trial;
        residuals = trial_residuals;
        cost = trial_cost;
        if reduction <= tolerance * (cost + reduction)
            || scaled_step <= tolerance * (normal.scaled_norm(&params) + tolerance)
        {
            break;
        }
    }
    Ok((params, evaluations))
}

/// The damping's weight D for a parameter whose JᵀJ diagonal is `diagonal`: the diagonal
/// itself (Marquardt), kept above zero so a parameter the residuals do not see is damped.
fn damping_scale(diagonal: f64) -> f64 {
    diagonal.max(f64::MIN_POSITIVE)
}

fn squared_norm(values: &[f64]) -> f64 {
    values.iter().map(|v| v * v).sum()
}

/// The normal equations JᵀJ·δ = −Jᵀr in blocks: U (shared × shared), W (shared × block) and
/// V (block × block) per block, and the gradient's parts.
struct Normal {
    /// JᵀJ's diagonal, shared parameters first, then block by block.
    diagonal: Vec<f64>,
    shared: DMatrix<f64>,
    coupling: Vec<DMatrix<f64>>,
    blocks: Vec<DMatrix<f64>>,
    shared_gradient: DVector<f64>,
    block_gradients: Vec<DVector<f64>>,
}

impl Normal {
    fn assemble(
        jacobian: &DMatrix<f64>,
        residuals: &[f64],
        layout: &BlockLayout,
        group: usize,
    ) -> Self {
        let (s, b) = (layout.shared, layout.block_size);
        let count = layout.blocks();
        let mut shared = DMatrix::zeros(s, s);
        let mut coupling = vec![DMatrix::zeros(s, b); count];
        let mut blocks = vec![DMatrix::zeros(b, b); count];
        let mut shared_gradient = DVector::zeros(s);
        let mut block_gradients = vec![DVector::zeros(b); count];
        let mut a = DVector::zeros(s);
        let mut c = DVector::zeros(b);
        for (row, &r) in residuals.iter().enumerate() {
            let k = layout.group_blocks[row / group];
            let at = s + b * k;
            a.iter_mut()
                .enumerate()
                .for_each(|(i, v)| *v = jacobian[(row, i)]);
            c.iter_mut()
                .enumerate()
                .for_each(|(i, v)| *v = jacobian[(row, at + i)]);
            shared.ger(1.0, &a, &a, 1.0);
            coupling[k].ger(1.0, &a, &c, 1.0);
            blocks[k].ger(1.0, &c, &c, 1.0);
            shared_gradient.axpy(r, &a, 1.0);
            block_gradients[k].axpy(r, &c, 1.0);
        }
        let diagonal = std::iter::once(&shared)
            .chain(&blocks)
            .flat_map(|m| (0..m.nrows()).map(move |i| m[(i, i)]))
            .collect();
        Normal {
            diagonal,
            shared,
            coupling,
            blocks,
            shared_gradient,
            block_gradients,
        }
    }

    fn gradient(&self) -> impl Iterator<Item = f64> + '_ {
        self.shared_gradient
            .iter()
            .copied()
            .chain(self.block_gradients.iter().flat_map(|g| g.iter().copied()))
    }

    /// ‖D·x‖ with D = √diag(JᵀJ), MINPACK's scaling of the step test.
    fn scaled_norm(&self, x: &[f64]) -> f64 {
        self.diagonal
            .iter()
            .zip(x)
            .map(|(d, v)| d * v * v)
            .sum::<f64>()
            .sqrt()
    }

    /// The model's cost reduction for `step`: −2gᵀδ − δᵀJᵀJδ, which the damped equations
    /// (JᵀJ + λD)δ = −g turn into −gᵀδ + λ·δᵀDδ.
    fn predicted_reduction(&self, step: &DVector<f64>, lambda: f64) -> f64 {
        let along_gradient: f64 = self.gradient().zip(step.iter()).map(|(g, d)| g * d).sum();
        let damped: f64 = self
            .diagonal
            .iter()
            .zip(step.iter())
            .map(|(&d, v)| damping_scale(d) * v * v)
            .sum();
        -along_gradient + lambda * damped
    }

    /// δ solving (JᵀJ + λ·diag(JᵀJ))δ = −Jᵀr by eliminating the blocks; `None` where a damped
    /// system is not positive definite (more damping will make it so).
    fn damped_step(&self, lambda: f64) -> Option<DVector<f64>> {
        let damp = |m: &DMatrix<f64>| {
            let mut d = m.clone();
            for i in 0..d.nrows() {
                d[(i, i)] += lambda * damping_scale(m[(i, i)]);
            }
            d
        };
        let mut reduced = damp(&self.shared);
        let mut rhs = -&self.shared_gradient;
        let mut solved_blocks = Vec::with_capacity(self.blocks.len());
        for ((v, w), g) in self
            .blocks
            .iter()
            .zip(&self.coupling)
            .zip(&self.block_gradients)
        {
            let v_inverse = damp(v).cholesky()?.inverse();
            let y = w * &v_inverse;
            reduced -= &y * w.transpose();
            rhs += &y * g;
            solved_blocks.push(v_inverse);
        }
        let shared_step = reduced.cholesky()?.solve(&rhs);
        let mut step = shared_step.as_slice().to_vec();
        for ((v_inverse, w), g) in solved_blocks
            .iter()
            .zip(&self.coupling)
            .zip(&self.block_gradients)
        {
            let block_step = v_inverse * (-g - w.transpose() * &shared_step);
            step.extend(block_step.iter());
        }
        Some(DVector::from_vec(step))
    }
}

#[cfg(test)]
mod tests {
    use super::super::{Loss, SolveOptions, solve};
    use super::*;

    /// Circles of one shared radius, each with its own centre: a point's residual is its
    /// distance from its circle's centre minus the radius.
    struct Circles {
        points: Vec<(usize, [f64; 2])>,
        circles: usize,
        blocked: bool,
    }

    impl Circles {
        fn new(blocked: bool) -> Self {
            let centres = [[0.0, 0.0], [5.0, 1.0], [-3.0, 4.0], [2.0, -6.0]];
            let radius = 1.7;
            let mut points = Vec::new();
            for (k, c) in centres.iter().enumerate() {
                for i in 0..12 {
                    let a = i as f64 * 0.5 + k as f64;
                    // A deterministic wobble stands for noise.
                    let r = radius + 0.02 * ((i * 7 + k * 3) % 5) as f64 - 0.04;
                    points.push((k, [c[0] + r * a.cos(), c[1] + r * a.sin()]));
                }
            }
            Circles {
                points,
                circles: centres.len(),
                blocked,
            }
        }
    }

    impl Problem for Circles {
        fn parameter_count(&self) -> usize {
            1 + 2 * self.circles
        }

        fn residuals(&self, p: &[f64], out: &mut Vec<f64>) {
            for &(k, [x, y]) in &self.points {
                let (cx, cy) = (p[1 + 2 * k], p[2 + 2 * k]);
                out.push(((x - cx).powi(2) + (y - cy).powi(2)).sqrt() - p[0]);
            }
        }

        fn blocks(&self) -> Option<BlockLayout> {
            self.blocked.then(|| BlockLayout {
                shared: 1,
                block_size: 2,
                group_blocks: self.points.iter().map(|&(k, _)| k).collect(),
            })
        }
    }

    #[test]
    fn the_block_step_reaches_the_dense_solution() {
        let start = [1.0, 0.3, -0.2, 4.5, 1.4, -2.6, 3.5, 2.4, -5.5];
        // Plain least squares, and a robust loss whose scale down-weights the wobble's top.
        for loss in [Loss::Squared, Loss::Huber { scale: 0.03 }] {
            let options = SolveOptions {
                loss,
                ..SolveOptions::default()
            };
            let dense = solve(&Circles::new(false), &start, &options).unwrap();
            let blocked = solve(&Circles::new(true), &start, &options).unwrap();
            // Both stop where a step no longer changes the cost measurably: within a
            // millionth of the estimate's standard deviation of each other.
            for ((d, b), sd) in dense
                .params
                .iter()
                .zip(&blocked.params)
                .zip(dense.std_dev())
            {
                assert!((d - b).abs() < 1e-6 * sd, "{loss:?}: {d} vs {b}, σ {sd}");
            }
            assert!((dense.params[0] - 1.7).abs() < 0.02, "{:?}", dense.params);
            assert!((dense.sigma - blocked.sigma).abs() < 1e-9 * dense.sigma);
        }
    }

    #[test]
    fn a_layout_that_does_not_fit_the_problem_is_an_error() {
        struct Misdescribed(Circles);
        impl Problem for Misdescribed {
            fn parameter_count(&self) -> usize {
                self.0.parameter_count()
            }
            fn residuals(&self, p: &[f64], out: &mut Vec<f64>) {
                self.0.residuals(p, out)
            }
            fn blocks(&self) -> Option<BlockLayout> {
                Some(BlockLayout {
                    shared: 1,
                    block_size: 3,
                    group_blocks: vec![0; self.0.points.len()],
                })
            }
        }
        let start = [1.0, 0.0, 0.0, 5.0, 1.0, -3.0, 4.0, 2.0, -6.0];
        let err = solve(
            &Misdescribed(Circles::new(true)),
            &start,
            &SolveOptions::default(),
        )
        .unwrap_err();
        assert!(
            err.to_string()
                .contains("does not fit the problem (9 parameters, 48 groups)"),
            "{err}"
        );
    }
}
