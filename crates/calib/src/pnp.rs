//! T_cam←rig from correspondences and known intrinsics (perspective-n-point).
//!
//! 1. Every pixel is undistorted to normalised image coordinates through the full camera
//!    model ([`CameraModel::undistort_normalized`]), so the closed-form step is exact for a
//!    pinhole.
//! 2. Closed-form start inside RANSAC: for points spread in 3D, DLT on normalised coordinates
//!    ([`super::dlt::linear_projection`], 6-point samples), its left 3×3 projected onto the
//!    nearest rotation; for points in one plane (a board), the plane's homography (4-point
//!    samples) decomposed into R, t. DLT rather than EPnP because it is short, has no
//!    special cases besides the plane, and RANSAC plus LM remove its bias; the samples are
//!    scored by their reprojection error in raw pixels through the full model.
//! 3. Levenberg–Marquardt ([`super::solve()`]) on the inliers over a rotation vector (applied
//!    to the start rotation) and the translation, projecting through the full model with
//!    distortion, with a Huber loss so that a mis-clicked pair that slipped through is
//!    down-weighted rather than trusted.
//!
//! The covariance is σ̂²·(JᵀWJ)⁻¹ of the six pose parameters; the rotation part is a small
//! rotation about the camera's axes (applied after R), reported in degrees.

use nalgebra::{DMatrix, Matrix3, Vector3};

use super::dlt::{linear_projection, null_vector, to_transform};
use super::extrinsics::{
    COLLINEAR_RATIO, ExtrinsicsError, FitQuality, PLANAR_RATIO, leave_one_out,
    rotation_from_vector, spread,
};
use super::pairs::Correspondence;
use super::{Fit, Loss, Problem, SolveOptions, solve};
use scanrig_core::numerics::ransac::{Draws, Scored, search};
use scanrig_core::numerics::rng::SplitMix64;
use scanrig_core::numerics::stats;
use scanrig_core::rig::{CameraModel, RigToCamera};

/// The fewest correspondences [`solve_pnp`] takes: 6 pose parameters need ≥ 3 points (4 for
/// a unique pose), and RANSAC needs more than its sample to tell an outlier; 6 keeps both the
/// planar (4-point) and the general (6-point) start possible.
pub const PNP_MIN_POINTS: usize = 6;

const MODEL: &str = "PnP";

/// Options of [`solve_pnp`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PnpOptions {
    /// RANSAC samples at most (fewer when `confidence` is reached first).
    pub max_iterations: usize,
    /// A pair within this reprojection error (px) of a hypothesis supports it.
    pub inlier_px: f64,
    /// Stop sampling once an all-inlier sample has been drawn with this probability.
    pub confidence: f64,
    /// The refinement's loss (px).
    pub loss: Loss,
    /// RANSAC's random stream, so runs are reproducible.
    pub seed: u64,
    /// After the fit, drop the pair whose leave-one-out error is worst if it exceeds both
    /// 3× the median leave-one-out error and half the inlier threshold, and refit (repeated
    /// while one does, keeping at least 8 pairs).
    pub loo_rejection: bool,
}

impl Default for PnpOptions {
    /// OpenCV's `solvePnPRansac` defaults (100 iterations, 8 px, 0.99), with a Huber loss
    /// at 2 px for the refinement: above the few-pixel noise of corners picked by hand or
    /// extracted from a sweep, far below a wrong pair.
    fn default() -> Self {
        PnpOptions {
            max_iterations: 100,
            inlier_px: 8.0,
            confidence: 0.99,
            loss: Loss::Huber { scale: 2.0 },
            seed: 0x5ca9_41c5,
            loo_rejection: true,
        }
    }
}

/// A fitted pose.
#[derive(Debug, Clone, PartialEq)]
pub struct PoseFit {
    pub camera_from_rig: RigToCamera,
    /// One standard deviation of a small rotation about the camera's x, y, z axes, degrees.
    pub rotation_std_deg: [f64; 3],
    /// One standard deviation of t, metres.
    pub translation_std_m: [f64; 3],
    /// Covariance of (ω₁..₃ in rad, t₁..₃ in m).
    pub covariance: [[f64; 6]; 6],
    /// Which input pairs were kept by RANSAC and the leave-one-out check (the others are not
    /// in `quality`).
    pub inliers: Vec<bool>,
    /// Huber weight of each inlier (input order among inliers).
    pub weights: Vec<f64>,
    /// Errors of the inliers, and their leave-one-out errors.
    pub quality: FitQuality,
    /// Whether the planar (homography) start was used.
    pub planar: bool,
}

impl PoseFit {
    /// Indices of the pairs RANSAC rejected.
    pub fn outliers(&self) -> Vec<usize> {
        (0..self.inliers.len())
            .filter(|&i| !self.inliers[i])
            .collect()
    }
}

/// Solves T_cam←rig for `pairs` seen by `camera` (see the module docs).
pub fn solve_pnp(
    pairs: &[Correspondence],
    camera: &CameraModel,
    options: &PnpOptions,
) -> Result<PoseFit, ExtrinsicsError> {
    if pairs.len() < PNP_MIN_POINTS {
        return Err(ExtrinsicsError::TooFewPoints {
            model: MODEL,
            needed: PNP_MIN_POINTS,
            got: pairs.len(),
        });
    }
    let points: Vec<[f64; 3]> = pairs.iter().map(|p| p.point_m).collect();
    let [s1, s2, s3] = spread(&points);
    if s2.is_nan() || s2 < COLLINEAR_RATIO * s1 {
        return Err(ExtrinsicsError::Degenerate {
            model: MODEL,
            reason: "the 3D points lie on one line, which leaves the rotation about it free".into(),
        });
    }
    let planar = s3 < PLANAR_RATIO * s1;
    let mut normalized = Vec::with_capacity(pairs.len());
    for (i, p) in pairs.iter().enumerate() {
        let n = [
            (p.pixel[0] - camera.cx) / camera.fx,
            (p.pixel[1] - camera.cy) / camera.fy,
        ];
        normalized.push(camera.undistort_normalized(n).ok_or_else(|| {
            ExtrinsicsError::Degenerate {
                model: MODEL,
                reason: format!(
                    "pixel {:?} of pair {i} is outside the lens model's valid region",
                    p.pixel
                ),
            }
        })?);
    }
    let hypotheses = Hypotheses {
        pairs,
        points: &points,
        normalized: &normalized,
        camera,
        planar,
        inlier_px: options.inlier_px,
    };
    let sample_size = hypotheses.sample_size();
    let best = hypotheses.consensus(options);
    let min_inliers = sample_size.max(PNP_MIN_POINTS.min(pairs.len()));
    let (inliers, r0, t0) = match best {
        Some((count, _, inliers, r, t)) if count >= min_inliers => (inliers, r, t),
        other => {
            return Err(ExtrinsicsError::NoConsensus {
                model: MODEL,
                best: other.map_or(0, |b| b.0),
                total: pairs.len(),
                threshold_px: options.inlier_px,
            });
        }
    };
    let Refined {
        problem,
        fit,
        inliers,
        errors_px,
        loo,
    } = refine_on_inliers(pairs, camera, options, (inliers, r0, t0))?;
    let (r, t) = problem.pose(&fit.params);
    let sd = fit.std_dev();
    Ok(PoseFit {
        camera_from_rig: to_transform(&r, [t[0], t[1], t[2]]),
        rotation_std_deg: [sd[0], sd[1], sd[2]].map(f64::to_degrees),
        translation_std_m: [sd[3], sd[4], sd[5]],
        covariance: std::array::from_fn(|i| std::array::from_fn(|j| fit.covariance[(i, j)])),
        inliers,
        weights: fit.weights.clone(),
        quality: FitQuality::new(errors_px, loo),
        planar,
    })
}

/// A best pose hypothesis: inliers, truncated cost, inlier flags, R, t.
type Best = (usize, f64, Vec<bool>, Matrix3<f64>, Vector3<f64>);

/// What RANSAC makes and scores pose hypotheses from.
struct Hypotheses<'a> {
    pairs: &'a [Correspondence],
    points: &'a [[f64; 3]],
    /// The pairs' pixels, undistorted and normalised.
    normalized: &'a [[f64; 2]],
    camera: &'a CameraModel,
    planar: bool,
    inlier_px: f64,
}

impl Hypotheses<'_> {
    /// Pairs a hypothesis is made of.
    fn sample_size(&self) -> usize {
        if self.planar { 4 } else { 6 }
    }

    fn linear(&self, sample: &[usize]) -> Option<(Matrix3<f64>, Vector3<f64>)> {
        let pts: Vec<[f64; 3]> = sample.iter().map(|&i| self.points[i]).collect();
        let img: Vec<[f64; 2]> = sample.iter().map(|&i| self.normalized[i]).collect();
        if self.planar {
            planar_pose(&pts, &img)
        } else {
            general_pose(&pts, &img)
        }
    }

    /// A linear pose from a handful of noisy points is rough (DLT spends 11 unknowns on 6
    /// degrees of freedom); a few LM steps through the full model on the same points make
    /// it a rigid pose that fits them, which is what the hypothesis should be scored as.
    fn refine(&self, sample: &[usize]) -> Option<(Matrix3<f64>, Vector3<f64>)> {
        let (r0, t0) = self.linear(sample)?;
        let problem = PoseProblem {
            pairs: sample.iter().map(|&i| self.pairs[i]).collect(),
            camera: *self.camera,
            r0,
        };
        let start = [0.0, 0.0, 0.0, t0[0], t0[1], t0[2]];
        let quick = SolveOptions {
            tolerance: 1e-8,
            ..SolveOptions::default()
        };
        match solve(&problem, &start, &quick) {
            Ok(fit) => Some(problem.pose(&fit.params)),
            Err(_) => Some((r0, t0)),
        }
    }

    /// Inliers, truncated squared error (MSAC) and the inlier flags of pose (r, t).
    fn score(&self, r: &Matrix3<f64>, t: &Vector3<f64>) -> (usize, f64, Vec<bool>) {
        let e: Vec<f64> = self
            .pairs
            .iter()
            .map(|p| reprojection_px(self.camera, r, t, p))
            .collect();
        let inliers: Vec<bool> = e.iter().map(|&x| x < self.inlier_px).collect();
        let count = inliers.iter().filter(|&&b| b).count();
        let cost: f64 = e.iter().map(|&x| x.min(self.inlier_px).powi(2)).sum();
        (count, cost, inliers)
    }

    /// RANSAC with a local optimisation (refit on the inliers, rescore) at every new best,
    /// and as many draws as `options.confidence` asks of the inlier ratio so far.
    fn consensus(&self, options: &PnpOptions) -> Option<Best> {
        let pairs = self.pairs;
        let sample_size = self.sample_size();
        let mut rng = SplitMix64::new(options.seed);
        // MSAC: the least truncated squared error, not the most inliers, so a pose bent to
        // take in a wrong pair at the threshold's edge loses to the one that fits the rest
        // tightly.
        let scored = |pose: (Matrix3<f64>, Vector3<f64>)| {
            let (count, cost, inliers) = self.score(&pose.0, &pose.1);
            Scored {
                cost,
                inliers: count,
                hypothesis: (inliers, pose),
            }
        };
        let draw = |rng: &mut SplitMix64| {
            let sample = rng.sample(pairs.len(), sample_size);
            self.refine(&sample).map(scored)
        };
        let improve = |best: &Scored<(Vec<bool>, _)>| {
            if best.inliers <= sample_size {
                return None;
            }
            let inliers = &best.hypothesis.0;
            let kept: Vec<usize> = (0..pairs.len()).filter(|&i| inliers[i]).collect();
            self.refine(&kept).map(scored)
        };
        let draws = Draws::Adaptive {
            max: options.max_iterations,
            // At least a quarter of the budget: a pose bent to take in a wrong pair can claim
            // nearly all pairs, and the adaptive count would stop before the right one is
            // drawn.
            min: (options.max_iterations / 4).max(1),
            confidence: options.confidence,
            sample_size,
            data: pairs.len(),
        };
        search(&mut rng, draws, draw, improve).map(|best| {
            let (inliers, (r, t)) = best.hypothesis;
            (best.inliers, best.cost, inliers, r, t)
        })
    }
}

/// The final pose fit and what it was fitted to.
struct Refined {
    problem: PoseProblem,
    fit: Fit,
    inliers: Vec<bool>,
    /// Per inlier, its reprojection error and its error predicted by the others, px.
    errors_px: Vec<f64>,
    loo: Vec<f64>,
}

/// The fit of the pose on the `start` inliers, repeated without the pair the others predict
/// worst while it stands out ([`PnpOptions::loo_rejection`]).
fn refine_on_inliers(
    pairs: &[Correspondence],
    camera: &CameraModel,
    options: &PnpOptions,
    start: (Vec<bool>, Matrix3<f64>, Vector3<f64>),
) -> Result<Refined, ExtrinsicsError> {
    let solve_options = SolveOptions {
        loss: options.loss,
        ..SolveOptions::default()
    };
    let (mut inliers, mut r0, mut t0) = start;
    loop {
        let kept: Vec<usize> = (0..pairs.len()).filter(|&i| inliers[i]).collect();
        let problem = PoseProblem {
            pairs: kept.iter().map(|&i| pairs[i]).collect(),
            camera: *camera,
            r0,
        };
        let start = [0.0, 0.0, 0.0, t0[0], t0[1], t0[2]];
        let fit =
            solve(&problem, &start, &solve_options).map_err(|source| ExtrinsicsError::Solve {
                model: MODEL,
                source,
            })?;
        let errors_px = fit.group_norms(2);
        let loo = leave_one_out(problem.pairs.len(), |i| {
            let mut rest = problem.pairs.clone();
            let held = rest.remove(i);
            let sub = PoseProblem {
                pairs: rest,
                ..problem.clone()
            };
            let f = solve(&sub, &fit.params, &solve_options).ok()?;
            let (r, t) = problem.pose(&f.params);
            Some(reprojection_px(camera, &r, &t, &held))
        });
        // A pair the others predict far worse than they predict each other is wrong even
        // if it is within the RANSAC threshold of a pose bent to fit it.
        let median = stats::median(&mut loo.clone()).unwrap_or(0.0);
        let worst = (0..loo.len()).max_by(|&a, &b| loo[a].total_cmp(&loo[b]));
        match worst {
            Some(w)
                if options.loo_rejection
                    && kept.len() > 8
                    && loo[w] > (3.0 * median).max(0.5 * options.inlier_px) =>
            {
                inliers[kept[w]] = false;
                (r0, t0) = problem.pose(&fit.params);
            }
            _ => {
                return Ok(Refined {
                    problem,
                    fit,
                    inliers,
                    errors_px,
                    loo,
                });
            }
        }
    }
}

/// A pixel the model cannot produce (behind the camera, past the lens fold): far beyond any
/// inlier threshold, finite so LM backs off.
const UNPROJECTABLE_PX: f64 = 1e4;

fn reprojection_px(
    camera: &CameraModel,
    r: &Matrix3<f64>,
    t: &Vector3<f64>,
    p: &Correspondence,
) -> f64 {
    let c = r * Vector3::from(p.point_m) + t;
    camera
        .project([c[0], c[1], c[2]])
        .map_or(UNPROJECTABLE_PX, |[u, v]| {
            (u - p.pixel[0]).hypot(v - p.pixel[1])
        })
}

/// The pose of a 3D-spread sample: DLT in normalised coordinates gives λ·[R | t]; the nearest
/// rotation to its left 3×3 (by SVD) and the matching scale give R and t.
fn general_pose(
    points: &[[f64; 3]],
    normalized: &[[f64; 2]],
) -> Option<(Matrix3<f64>, Vector3<f64>)> {
    let p = linear_projection(points, normalized)?;
    let mut m: Matrix3<f64> = p.fixed_view::<3, 3>(0, 0).into_owned();
    let mut col = p.column(3).into_owned();
    if m.determinant() < 0.0 {
        m = -m;
        col = -col;
    }
    let svd = m.svd(true, true);
    let (u, v_t) = (svd.u?, svd.v_t?);
    let r = u * v_t;
    let scale = svd.singular_values.mean();
    if r.determinant() <= 0.0 || scale <= 0.0 {
        return None;
    }
    Some((r, col / scale))
}

/// The pose of a planar sample: the homography H ~ [R·e₁ R·e₂ R·c + t] from plane
/// coordinates (origin c, axes e₁, e₂) to normalised image points.
fn planar_pose(
    points: &[[f64; 3]],
    normalized: &[[f64; 2]],
) -> Option<(Matrix3<f64>, Vector3<f64>)> {
    let n = points.len();
    if n < 4 {
        return None;
    }
    let c = points
        .iter()
        .fold(Vector3::zeros(), |a, p| a + Vector3::from(*p))
        / n as f64;
    let centred = DMatrix::from_fn(n, 3, |r, k| points[r][k] - c[k]);
    let svd = centred.svd(false, true);
    let v_t = svd.v_t?;
    let mut order: Vec<usize> = (0..3).collect();
    order.sort_by(|&a, &b| svd.singular_values[b].total_cmp(&svd.singular_values[a]));
    let e1 = v_t
        .row(order[0])
        .transpose()
        .fixed_rows::<3>(0)
        .into_owned();
    let e2 = v_t
        .row(order[1])
        .transpose()
        .fixed_rows::<3>(0)
        .into_owned();
    let e3 = e1.cross(&e2);
    let mut a = DMatrix::zeros(2 * n, 9);
    for (i, (p, m)) in points.iter().zip(normalized).enumerate() {
        let d = Vector3::from(*p) - c;
        let x = [d.dot(&e1), d.dot(&e2), 1.0];
        for k in 0..3 {
            a[(2 * i, 3 + k)] = -x[k];
            a[(2 * i, 6 + k)] = m[1] * x[k];
            a[(2 * i + 1, k)] = x[k];
            a[(2 * i + 1, 6 + k)] = -m[0] * x[k];
        }
    }
    let h = null_vector(a)?;
    let h = Matrix3::from_fn(|r, k| h[3 * r + k]);
    let (h1, h2, h3) = (h.column(0), h.column(1), h.column(2));
    let mut lambda = 0.5 * (h1.norm() + h2.norm());
    if h3[2] < 0.0 {
        lambda = -lambda;
    }
    if lambda == 0.0 {
        return None;
    }
    let r1 = h1 / lambda;
    let r2 = h2 / lambda;
    let q = Matrix3::from_columns(&[r1, r2, r1.cross(&r2)]);
    let svd = q.svd(true, true);
    let q = svd.u? * svd.v_t?;
    let basis = Matrix3::from_columns(&[e1, e2, e3]);
    let r = q * basis.transpose();
    if r.determinant() <= 0.0 {
        return None;
    }
    let t = h3 / lambda - r * c;
    Some((r, t))
}

/// (ω, t) → pixel residuals through the full camera model.
#[derive(Clone)]
struct PoseProblem {
    pairs: Vec<Correspondence>,
    camera: CameraModel,
    r0: Matrix3<f64>,
}

impl PoseProblem {
    fn pose(&self, q: &[f64]) -> (Matrix3<f64>, Vector3<f64>) {
        (
            rotation_from_vector([q[0], q[1], q[2]]) * self.r0,
            Vector3::new(q[3], q[4], q[5]),
        )
    }
}

impl Problem for PoseProblem {
    fn parameter_count(&self) -> usize {
        6
    }

    fn group_size(&self) -> usize {
        2
    }

    fn residuals(&self, q: &[f64], out: &mut Vec<f64>) {
        let (r, t) = self.pose(q);
        for p in &self.pairs {
            let c = r * Vector3::from(p.point_m) + t;
            match self.camera.project([c[0], c[1], c[2]]) {
                Some([u, v]) => out.extend([u - p.pixel[0], v - p.pixel[1]]),
                None => out.extend([UNPROJECTABLE_PX, UNPROJECTABLE_PX]),
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn truth() -> RigToCamera {
        let nominal = Matrix3::new(0.0, -1.0, 0.0, 0.0, 0.0, -1.0, 1.0, 0.0, 0.0);
        to_transform(
            &(rotation_from_vector([0.01, -0.02, 0.015]) * nominal),
            [0.012, 0.096, 0.006],
        )
    }

    fn camera() -> CameraModel {
        CameraModel {
            fx: 588.2,
            fy: 586.9,
            cx: 372.8,
            cy: 241.7,
            distortion: [-0.205, 0.086, 0.0006, -0.0005, -0.011],
            ..CameraModel::nominal()
        }
    }

    fn pairs(points: &[[f64; 3]]) -> Vec<Correspondence> {
        points
            .iter()
            .map(|&p| Correspondence {
                point_m: p,
                pixel: camera().project(truth().apply(p)).expect("in front"),
            })
            .collect()
    }

    fn spread_points() -> Vec<[f64; 3]> {
        (0..20)
            .map(|i| {
                let t = f64::from(i);
                [
                    1.5 + 0.1 * t,
                    0.9 * (0.7 * t).sin(),
                    -0.5 + 0.5 * (1.3 * t).cos().abs(),
                ]
            })
            .collect()
    }

    fn assert_pose(fit: &PoseFit, tolerance: f64) {
        for (a, b) in fit
            .camera_from_rig
            .translation_m
            .iter()
            .zip(truth().translation_m)
        {
            assert!((a - b).abs() < tolerance, "{:?}", fit.camera_from_rig);
        }
        for (a, b) in fit
            .camera_from_rig
            .rotation_xyzw
            .iter()
            .zip(truth().rotation_xyzw)
        {
            assert!((a - b).abs() < tolerance, "{:?}", fit.camera_from_rig);
        }
    }

    #[test]
    fn exact_pairs_give_the_exact_pose() {
        let fit =
            solve_pnp(&pairs(&spread_points()), &camera(), &PnpOptions::default()).expect("pose");
        assert!(!fit.planar);
        assert_pose(&fit, 1e-9);
        assert!(fit.quality.residuals.max < 1e-6 && fit.quality.loo.max < 1e-5);
    }

    #[test]
    fn planar_pairs_use_the_homography_start() {
        let board: Vec<[f64; 3]> = (0..12)
            .map(|i| {
                let (a, b) = (f64::from(i % 4), f64::from(i / 4));
                [2.0 + 0.1 * a, -0.3 + 0.2 * a, -0.2 + 0.15 * b]
            })
            .collect();
        let fit = solve_pnp(&pairs(&board), &camera(), &PnpOptions::default()).expect("pose");
        assert!(fit.planar);
        assert_pose(&fit, 1e-8);
    }

    #[test]
    fn a_wrong_pair_is_an_outlier() {
        let mut pairs = pairs(&spread_points());
        pairs[3].pixel[0] += 60.0;
        let fit = solve_pnp(&pairs, &camera(), &PnpOptions::default()).expect("pose");
        assert_eq!(fit.outliers(), vec![3]);
        assert_pose(&fit, 1e-9);
    }

    #[test]
    fn collinear_and_too_few_points_are_errors() {
        let line: Vec<[f64; 3]> = (0..8)
            .map(|i| [2.0 + 0.1 * f64::from(i), 0.1, 0.0])
            .collect();
        let e = solve_pnp(&pairs(&line), &camera(), &PnpOptions::default()).expect_err("line");
        assert!(e.to_string().contains("one line"), "{e}");
        let e = solve_pnp(
            &pairs(&spread_points()[..5]),
            &camera(),
            &PnpOptions::default(),
        )
        .expect_err("few");
        assert!(
            matches!(e, ExtrinsicsError::TooFewPoints { got: 5, .. }),
            "{e}"
        );
    }
}
