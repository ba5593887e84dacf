//! The paper's translation-only, per-axis camera model (Rimkus et al., eq. 4–5) fitted to
//! correspondences as the paper fitted it: each image axis on its own, four coefficients,
//! plain least squares.
//!
//! ```text
//! u = cx3 + cx2 · (x_c + cx1) / (z_c − cx4)
//! v = cy3 + cy2 · (y_c + cy1) / (z_c − cy4)
//! ```
//!
//! with (x_c, y_c, z_c) = 1000 · (−y_rig, −z_rig, x_rig) in millimetres (see
//! [`PaperModel`]), so the coefficients compare with the paper's
//! cx = [111.2 479.1 254.7 39.0], cy = [175.8 550.4 235.3 19.8].
//!
//! The start is linear: multiplying out, u·z = c3·z + c2·x + (c2·c1 − c3·c4) + c4·u is linear
//! in (c3, c2, c2·c1 − c3·c4, c4), solved by least squares and mapped back. Levenberg–Marquardt
//! ([`super::solve()`]) then minimises the pixel residuals themselves — the linear form weights
//! points by their depth and has the noisy u on both sides — and gives each coefficient's
//! covariance. The model has no rotation and no distortion, which is why it cannot do better
//! than a few pixels on a real lens; [`super::pnp`] is the full model.

use nalgebra::{DMatrix, DVector};

use super::extrinsics::{ExtrinsicsError, FitQuality, leave_one_out};
use super::pairs::Correspondence;
use super::{Loss, Problem, SolveOptions, solve};
use scanrig_core::rig::PaperModel;

/// The fewest correspondences [`fit_paper_model`] takes: four coefficients per axis and at
/// least one residual degree of freedom, so σ can be estimated.
pub const PAPER_MIN_POINTS: usize = 5;

const MODEL: &str = "the paper model (eq. 4-5)";

/// A fitted eq. 4–5 model.
#[derive(Debug, Clone, PartialEq)]
pub struct PaperFit {
    pub model: PaperModel,
    /// One standard deviation of cx1..cx4 (mm, px, px, mm).
    pub std_dev_cx: [f64; 4],
    /// One standard deviation of cy1..cy4 (mm, px, px, mm).
    pub std_dev_cy: [f64; 4],
    /// Covariance of cx1..cx4 (the axes are fitted independently, so cx and cy do not
    /// covary).
    pub covariance_cx: [[f64; 4]; 4],
    pub covariance_cy: [[f64; 4]; 4],
    /// Euclidean (u, v) errors and their leave-one-out counterpart.
    pub quality: FitQuality,
}

/// (x_c, y_c, z_c) of the paper: right, down, forward, millimetres.
pub fn rig_to_paper_mm(p_rig_m: [f64; 3]) -> [f64; 3] {
    let [x, y, z] = p_rig_m;
    [-1000.0 * y, -1000.0 * z, 1000.0 * x]
}

/// Fits eq. 4–5 to `pairs` (see the module docs).
pub fn fit_paper_model(pairs: &[Correspondence]) -> Result<PaperFit, ExtrinsicsError> {
    let (cx, cy) = fit_axes(pairs)?;
    let model = PaperModel {
        cx: params(&cx.params),
        cy: params(&cy.params),
    };
    let errors_px = pairs.iter().map(|p| error_px(&model, p)).collect();
    let loo = leave_one_out(pairs.len(), |i| {
        let rest: Vec<Correspondence> = pairs
            .iter()
            .enumerate()
            .filter(|&(k, _)| k != i)
            .map(|(_, p)| *p)
            .collect();
        let (a, b) = fit_axes(&rest).ok()?;
        let m = PaperModel {
            cx: params(&a.params),
            cy: params(&b.params),
        };
        Some(error_px(&m, &pairs[i]))
    });
    Ok(PaperFit {
        model,
        std_dev_cx: params(&cx.std_dev()),
        std_dev_cy: params(&cy.std_dev()),
        covariance_cx: covariance(&cx.covariance),
        covariance_cy: covariance(&cy.covariance),
        quality: FitQuality::new(errors_px, loo),
    })
}

fn fit_axes(pairs: &[Correspondence]) -> Result<(super::Fit, super::Fit), ExtrinsicsError> {
    if pairs.len() < PAPER_MIN_POINTS {
        return Err(ExtrinsicsError::TooFewPoints {
            model: MODEL,
            needed: PAPER_MIN_POINTS,
            got: pairs.len(),
        });
    }
    let mm: Vec<[f64; 3]> = pairs.iter().map(|p| rig_to_paper_mm(p.point_m)).collect();
    let axis = |k: usize| Axis {
        samples: mm
            .iter()
            .zip(pairs)
            .map(|(m, p)| [m[k], m[2], p.pixel[k]])
            .collect(),
    };
    Ok((fit_axis(&axis(0))?, fit_axis(&axis(1))?))
}

fn fit_axis(axis: &Axis) -> Result<super::Fit, ExtrinsicsError> {
    let start = axis.linear_start()?;
    solve(
        axis,
        &start,
        &SolveOptions {
            loss: Loss::Squared,
            ..SolveOptions::default()
        },
    )
    .map_err(|source| ExtrinsicsError::Solve {
        model: MODEL,
        source,
    })
}

fn error_px(model: &PaperModel, p: &Correspondence) -> f64 {
    model
        .project(rig_to_paper_mm(p.point_m))
        .map_or(f64::INFINITY, |[u, v]| {
            (u - p.pixel[0]).hypot(v - p.pixel[1])
        })
}

fn params(v: &[f64]) -> [f64; 4] {
    std::array::from_fn(|i| v.get(i).copied().unwrap_or(f64::NAN))
}

fn covariance(m: &DMatrix<f64>) -> [[f64; 4]; 4] {
    std::array::from_fn(|i| std::array::from_fn(|j| m.get((i, j)).copied().unwrap_or(f64::NAN)))
}

/// One image axis: samples (offset mm, forward mm, observed px).
struct Axis {
    samples: Vec<[f64; 3]>,
}

/// The residual of a point the model puts at or behind its depth offset: large, finite, so
/// LM backs off instead of failing.
const BEHIND_PX: f64 = 1e6;

impl Axis {
    fn linear_start(&self) -> Result<Vec<f64>, ExtrinsicsError> {
        let n = self.samples.len();
        // Columns scaled to unit size so the condition number measures geometry, not units.
        let a = DMatrix::from_fn(n, 4, |r, c| {
            let [o, f, obs] = self.samples[r];
            [f / 1000.0, o / 1000.0, 1.0, obs / 100.0][c]
        });
        let b = DVector::from_fn(n, |r, _| {
            let [_, f, obs] = self.samples[r];
            obs * f / 1000.0
        });
        let svd = a.svd(true, true);
        let s = &svd.singular_values;
        let (max, min) = (s.max(), s.min());
        if min.partial_cmp(&(1e-9 * max)) != Some(std::cmp::Ordering::Greater) {
            return Err(ExtrinsicsError::Degenerate {
                model: MODEL,
                reason: "the points do not vary enough in offset and depth to separate the \
                         four coefficients of an axis (spread them across the image and in \
                         distance)"
                    .into(),
            });
        }
        let x = svd
            .solve(&b, 0.0)
            .map_err(|e| ExtrinsicsError::Degenerate {
                model: MODEL,
                reason: e.to_string(),
            })?;
        // Dividing u·z = c3·z + c2·x + d + c4·u by 1000 gives the scaled columns above, so
        // x = (c3, c2, d / 1000, c4 / 10).
        let (c3, c2, d, c4) = (x[0], x[1], x[2] * 1000.0, x[3] * 10.0);
        let c1 = if c2.abs() > f64::EPSILON {
            (d + c3 * c4) / c2
        } else {
            0.0
        };
        Ok(vec![c1, c2, c3, c4])
    }
}

impl Problem for Axis {
    fn parameter_count(&self) -> usize {
        4
    }

    fn residuals(&self, p: &[f64], out: &mut Vec<f64>) {
        let (c1, c2, c3, c4) = (p[0], p[1], p[2], p[3]);
        out.extend(self.samples.iter().map(|&[o, f, obs]| {
            let depth = f - c4;
            if depth > 0.0 {
                c3 + c2 * (o + c1) / depth - obs
            } else {
                BEHIND_PX
            }
        }));
    }

    fn jacobian(&self, p: &[f64]) -> Option<DMatrix<f64>> {
        let (c1, c2, c4) = (p[0], p[1], p[3]);
        let n = self.samples.len();
        Some(DMatrix::from_fn(n, 4, |r, c| {
            let [o, f, _] = self.samples[r];
            let depth = f - c4;
            if depth <= 0.0 {
                return 0.0;
            }
            match c {
                0 => c2 / depth,
                1 => (o + c1) / depth,
                2 => 1.0,
                _ => c2 * (o + c1) / (depth * depth),
            }
        }))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn paper() -> PaperModel {
        PaperModel {
            cx: [111.2, 479.1, 254.7, 39.0],
            cy: [175.8, 550.4, 235.3, 19.8],
        }
    }

    /// Points over a room-sized volume and their exact eq. 4–5 pixels.
    fn exact_pairs() -> Vec<Correspondence> {
        let mut pairs = Vec::new();
        for i in 0..24 {
            let t = f64::from(i);
            let p = [
                1.5 + 0.09 * t,
                0.8 * (0.7 * t).sin(),
                -0.5 + 0.45 * (1.3 * t).cos().abs(),
            ];
            let pixel = paper().project(rig_to_paper_mm(p)).expect("in front");
            pairs.push(Correspondence { point_m: p, pixel });
        }
        pairs
    }

    #[test]
    fn recovers_exact_coefficients() {
        let fit = fit_paper_model(&exact_pairs()).expect("fit");
        for (got, want) in fit.model.cx.iter().zip(paper().cx) {
            assert!((got - want).abs() < 1e-6, "{:?}", fit.model);
        }
        for (got, want) in fit.model.cy.iter().zip(paper().cy) {
            assert!((got - want).abs() < 1e-6, "{:?}", fit.model);
        }
        assert!(fit.quality.residuals.max < 1e-6);
        assert!(fit.quality.loo.max < 1e-5);
    }

    #[test]
    fn too_few_and_degenerate_points_are_errors() {
        let pairs = exact_pairs();
        assert!(matches!(
            fit_paper_model(&pairs[..4]),
            Err(ExtrinsicsError::TooFewPoints {
                needed: 5,
                got: 4,
                ..
            })
        ));
        // All at one depth: scale and depth offset cannot be told apart.
        let flat: Vec<Correspondence> = pairs
            .iter()
            .map(|p| {
                let point_m = [2.0, p.point_m[1], p.point_m[2]];
                Correspondence {
                    point_m,
                    pixel: paper().project(rig_to_paper_mm(point_m)).expect("front"),
                }
            })
            .collect();
        let e = fit_paper_model(&flat).expect_err("one depth");
        assert!(
            matches!(
                e,
                ExtrinsicsError::Degenerate { .. } | ExtrinsicsError::Solve { .. }
            ),
            "{e}"
        );
    }
}
