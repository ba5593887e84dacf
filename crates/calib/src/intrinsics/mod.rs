//! Camera intrinsics from checkerboard views: Zhang's closed form ([`super::zhang`]), then
//! Levenberg–Marquardt over every view at once through [`super::solve`](mod@super::solve)
//! with the plumb_bob model, as OpenCV's `calibrateCamera` and Bouguet's toolbox do.
//!
//! * [`Board`]: the target (inner-corner grid and square size); its corners lie at
//!   (col·s, row·s, 0) in the board's frame, row by row — the order
//!   [`super::detect_board`] returns.
//! * [`View`]: one image's detected corners, its name (the file, for messages) and size.
//! * [`calibrate_intrinsics`] → [`IntrinsicsResult`]: the [`CameraModel`], one standard
//!   deviation per parameter (σ̂²(JᵀWJ)⁻¹, OpenCV's `calibrateCameraExtended` /
//!   Bouguet's numbers divided by 3), per-view errors and poses, which views were rejected.
//!
//! Parameters of the refinement: fx fy cx cy k1 k2 p1 p2 k3, then per view a rotation
//! vector (Rodrigues, board → camera) and a translation in metres. Residuals are reprojection
//! errors in pixels, grouped per corner so the robust loss treats u and v together. A view
//! whose RMS exceeds [`IntrinsicsOptions::outlier_factor`] × the median (and
//! [`IntrinsicsOptions::outlier_floor_px`]) is dropped and the rest refitted: a misdetected
//! grid or a blurred frame shifts the intrinsics far more than a robust loss can undo,
//! because all of its corners are wrong together.

use std::collections::BTreeMap;

use nalgebra::{DMatrix, Matrix3, Rotation3, Vector3};

use super::chessboard::BoardSize;
use super::solve::{BlockLayout, Loss, Problem, SolveError, SolveOptions, solve};
use super::stats::residual_stats;
use super::zhang::{self, ZhangError};
use scanrig_core::rig::{CameraModel, DistortionModel, Estimation, InputFile, rfc3339_utc};

/// A checkerboard target.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Board {
    pub size: BoardSize,
    /// Side of one square, metres.
    pub square_m: f64,
}

impl Board {
    /// The inner corners in the board's frame (metres, z = 0), row by row.
    pub fn object_points(&self) -> Vec<[f64; 2]> {
        let BoardSize { cols, rows } = self.size;
        (0..rows)
            .flat_map(|r| {
                (0..cols).map(move |c| [f64::from(c) * self.square_m, f64::from(r) * self.square_m])
            })
            .collect()
    }
}

/// One image's detection.
#[derive(Debug, Clone, PartialEq)]
pub struct View {
    /// Where it came from (a file name, or `FILE@t` for a recording's frame).
    pub name: String,
    /// Image width and height, px.
    pub image_size: [u32; 2],
    /// The board's inner corners in [`Board::object_points`] order, px.
    pub corners_px: Vec<[f64; 2]>,
}

/// Knobs of [`calibrate_intrinsics`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IntrinsicsOptions {
    /// Robust loss on each corner's reprojection error (px).
    pub loss: Loss,
    /// Fewest views to calibrate from (after rejection).
    pub min_views: usize,
    /// A view is rejected when its RMS exceeds this multiple of the median view's...
    pub outlier_factor: f64,
    /// ...and this many pixels (so a set of excellent views does not lose its slightly
    /// worse members).
    pub outlier_floor_px: f64,
    /// Smallest angle between two views' board planes, degrees: below it every board is
    /// (nearly) parallel and the focal length trades off with distance.
    pub min_tilt_spread_deg: f64,
}

impl Default for IntrinsicsOptions {
    fn default() -> Self {
        IntrinsicsOptions {
            loss: Loss::Huber { scale: 1.0 },
            min_views: 3,
            outlier_factor: 3.0,
            outlier_floor_px: 0.5,
            min_tilt_spread_deg: 5.0,
        }
    }
}

/// Why there is no calibration.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum CalibError {
    #[error("{found} usable checkerboard views, at least {needed} are needed{detail}")]
    TooFewViews {
        found: usize,
        needed: usize,
        /// What was dropped, for the message.
        detail: String,
    },
    #[error("view {view}: {found} corners, the {board} board has {expected}")]
    WrongCornerCount {
        view: String,
        found: usize,
        expected: usize,
        board: BoardSize,
    },
    #[error(
        "images differ in size: {first} is {}x{}, {other} is {}x{}",
        first_size[0], first_size[1], other_size[0], other_size[1]
    )]
    MismatchedImageSizes {
        first: String,
        first_size: [u32; 2],
        other: String,
        other_size: [u32; 2],
    },
    #[error("the square size must be a positive length in metres, got {0}")]
    BadSquare(f64),
    #[error("degenerate views: {0}")]
    Degenerate(String),
    #[error("view {view}: {source}")]
    View { view: String, source: ZhangError },
    #[error("the refinement failed: {0}")]
    Solve(#[from] SolveError),
}

/// One view's outcome.
#[derive(Debug, Clone, PartialEq)]
pub struct ViewResult {
    pub name: String,
    /// False when rejected as an outlier (its errors are then those of the final model).
    pub used: bool,
    pub rms_px: f64,
    pub max_px: f64,
    /// Board → camera rotation vector (axis × angle, radians).
    pub rotation: [f64; 3],
    pub translation_m: [f64; 3],
    /// The board's corners reprojected through the final model, px.
    pub reprojected_px: Vec<[f64; 2]>,
}

/// One standard deviation of each intrinsic parameter, in its unit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IntrinsicsStdDev {
    pub fx: f64,
    pub fy: f64,
    pub cx: f64,
    pub cy: f64,
    /// k1 k2 p1 p2 k3.
    pub distortion: [f64; 5],
}

impl IntrinsicsStdDev {
    /// From the standard deviations of the parameters fx fy cx cy k1 k2 p1 p2 k3, in order.
    pub(super) fn from_slice(sd: &[f64]) -> Self {
        IntrinsicsStdDev {
            fx: sd[0],
            fy: sd[1],
            cx: sd[2],
            cy: sd[3],
            distortion: [sd[4], sd[5], sd[6], sd[7], sd[8]],
        }
    }

    /// By parameter name, as the estimation table stores them.
    pub fn by_name(&self) -> BTreeMap<String, f64> {
        let mut m = BTreeMap::new();
        for (name, v) in [
            ("fx", self.fx),
            ("fy", self.fy),
            ("cx", self.cx),
            ("cy", self.cy),
        ] {
            m.insert(name.to_string(), v);
        }
        for (name, v) in DISTORTION_NAMES.iter().zip(self.distortion) {
            m.insert((*name).to_string(), v);
        }
        m
    }
}

/// The distortion coefficients' names, in [`CameraModel::distortion`] order.
pub const DISTORTION_NAMES: [&str; 5] = ["k1", "k2", "p1", "p2", "k3"];

/// What [`calibrate_intrinsics`] found.
#[derive(Debug, Clone, PartialEq)]
pub struct IntrinsicsResult {
    /// The estimated camera (time offset 0: checkerboards do not see clocks).
    pub camera: CameraModel,
    pub std_dev: IntrinsicsStdDev,
    /// Every view given, in input order.
    pub views: Vec<ViewResult>,
    /// Reprojection error magnitudes of every corner of the used views, px.
    pub errors_px: Vec<f64>,
    pub mean_px: f64,
    pub rms_px: f64,
    pub max_px: f64,
    /// σ̂ of one residual coordinate (px), the scale of the standard deviations.
    pub sigma_px: f64,
    /// The closed-form start (Zhang, no distortion), for the record.
    pub zhang: CameraModel,
    /// Residual evaluations the refinement spent (its cost), over all rejection rounds.
    pub evaluations: usize,
}

impl IntrinsicsResult {
    pub fn used_views(&self) -> impl Iterator<Item = &ViewResult> {
        self.views.iter().filter(|v| v.used)
    }

    /// The `[estimation.camera]` table for these results, computed from `inputs`.
    pub fn estimation(&self, inputs: Vec<InputFile>, notes: String) -> Estimation {
        Estimation {
            method: "zhang+lm".into(),
            date: rfc3339_utc(std::time::SystemTime::now()),
            notes,
            inputs,
            residuals: residual_stats(&self.errors_px, "px"),
            std_dev: self.std_dev.by_name(),
        }
    }
}

/// Number of intrinsic parameters: fx fy cx cy k1 k2 p1 p2 k3.
pub(super) const INTRINSICS: usize = 9;
/// Per view: rotation vector and translation.
pub(super) const PER_VIEW: usize = 6;
/// Rejection rounds at most.
const MAX_REJECTION_ROUNDS: usize = 3;

/// Calibrates from `views` of `board` (see the module docs).
///
/// Errors: fewer than `options.min_views` views, a view with the wrong number of corners,
/// images of different sizes, boards all (nearly) parallel, or a fit the data do not
/// determine.
pub fn calibrate_intrinsics(
    views: &[View],
    board: Board,
    options: &IntrinsicsOptions,
) -> Result<IntrinsicsResult, CalibError> {
    let needed = options.min_views.max(2);
    let [width, height] = check_views(views, &board, needed)?;
    let object = board.object_points();
    let start = closed_form(views, &object, [width, height])?;
    check_tilt_spread(&start.poses, options.min_tilt_spread_deg)?;

    let mut used: Vec<bool> = vec![true; views.len()];
    let mut intrinsics = start.intrinsics;
    let mut poses = start.poses.clone();
    let mut fit_result;
    let mut round = 0;
    let mut evaluations = 0;
    loop {
        let chosen: Vec<usize> = (0..views.len()).filter(|&i| used[i]).collect();
        let problem = Reprojection {
            object: &object,
            views: chosen
                .iter()
                .map(|&i| views[i].corners_px.as_slice())
                .collect(),
        };
        let mut x0 = intrinsics.to_vec();
        for &i in &chosen {
            x0.extend_from_slice(&poses[i]);
        }
        let fit = fit_robustly(&problem, &x0, options.loss).map_err(|e| match e {
            SolveError::Degenerate { parameter, .. } => CalibError::Degenerate(format!(
                "the views do not determine {} (tilt the board more between views, and \
                     show it in every part of the image)",
                parameter_name(parameter)
            )),
            other => CalibError::Solve(other),
        })?;
        evaluations += fit.evaluations;
        intrinsics.copy_from_slice(&fit.params[..INTRINSICS]);
        for (slot, &i) in chosen.iter().enumerate() {
            let at = INTRINSICS + PER_VIEW * slot;
            poses[i].copy_from_slice(&fit.params[at..at + PER_VIEW]);
        }
        // Views not in this fit get their own pose under the current intrinsics.
        for i in (0..views.len()).filter(|&i| !used[i]) {
            poses[i] = refine_pose(&intrinsics, &object, &views[i].corners_px, poses[i]);
        }
        let rms: Vec<f64> = (0..views.len())
            .map(|i| view_errors(&intrinsics, &poses[i], &object, &views[i].corners_px).0)
            .collect();
        let mut used_rms: Vec<f64> = chosen.iter().map(|&i| rms[i]).collect();
        used_rms.sort_by(f64::total_cmp);
        let median = used_rms[used_rms.len() / 2];
        let limit = (options.outlier_factor * median).max(options.outlier_floor_px);
        let reject: Vec<usize> = chosen.iter().copied().filter(|&i| rms[i] > limit).collect();
        fit_result = Some(fit);
        round += 1;
        if reject.is_empty() || round > MAX_REJECTION_ROUNDS {
            break;
        }
        let remaining = chosen.len() - reject.len();
        if remaining < needed {
            return Err(CalibError::TooFewViews {
                found: remaining,
                needed,
                detail: format!(
                    " ({} of {} views reprojected worse than {limit:.2} px: {})",
                    reject.len(),
                    views.len(),
                    reject
                        .iter()
                        .map(|&i| views[i].name.as_str())
                        .collect::<Vec<_>>()
                        .join(", ")
                ),
            });
        }
        for i in reject {
            used[i] = false;
        }
    }
    let Some(fit) = fit_result else {
        return Err(CalibError::Degenerate("no fit was made".into()));
    };
    let sd = fit.std_dev();
    let camera = camera_model(&intrinsics, [width, height]);
    let (view_results, errors_px) = view_results(views, &intrinsics, &poses, &object, &used);
    let stats = residual_stats(&errors_px, "px");
    Ok(IntrinsicsResult {
        camera,
        std_dev: IntrinsicsStdDev::from_slice(&sd[..INTRINSICS]),
        views: view_results,
        mean_px: stats.mean,
        rms_px: stats.rms,
        max_px: stats.max,
        errors_px,
        sigma_px: fit.sigma,
        zhang: camera_model(&start.intrinsics, [width, height]),
        evaluations,
    })
}

/// Each view's result under `intrinsics` and its pose, and the corner errors of the views
/// `used` in the fit (px).
fn view_results(
    views: &[View],
    intrinsics: &[f64; INTRINSICS],
    poses: &[[f64; PER_VIEW]],
    object: &[[f64; 2]],
    used: &[bool],
) -> (Vec<ViewResult>, Vec<f64>) {
    let mut errors_px = Vec::new();
    let results: Vec<ViewResult> = views
        .iter()
        .enumerate()
        .map(|(i, v)| {
            let (rms_px, max_px, errors, reprojected_px) =
                view_errors_full(intrinsics, &poses[i], object, &v.corners_px);
            if used[i] {
                errors_px.extend(errors);
            }
            ViewResult {
                name: v.name.clone(),
                used: used[i],
                rms_px,
                max_px,
                rotation: [poses[i][0], poses[i][1], poses[i][2]],
                translation_m: [poses[i][3], poses[i][4], poses[i][5]],
                reprojected_px,
            }
        })
        .collect();
    (results, errors_px)
}

/// The image size of `views`, after checking them against `board`: a positive square, at
/// least `needed` views, every view of one size with every corner.
fn check_views(views: &[View], board: &Board, needed: usize) -> Result<[u32; 2], CalibError> {
    if board.square_m.is_nan() || board.square_m <= 0.0 || !board.square_m.is_finite() {
        return Err(CalibError::BadSquare(board.square_m));
    }
    let Some(first) = views.first() else {
        return Err(CalibError::TooFewViews {
            found: 0,
            needed,
            detail: String::new(),
        });
    };
    for v in views {
        if v.image_size != first.image_size {
            return Err(CalibError::MismatchedImageSizes {
                first: first.name.clone(),
                first_size: first.image_size,
                other: v.name.clone(),
                other_size: v.image_size,
            });
        }
        if v.corners_px.len() != board.size.corner_count() {
            return Err(CalibError::WrongCornerCount {
                view: v.name.clone(),
                found: v.corners_px.len(),
                expected: board.size.corner_count(),
                board: board.size,
            });
        }
    }
    if views.len() < needed {
        return Err(CalibError::TooFewViews {
            found: views.len(),
            needed,
            detail: String::new(),
        });
    }
    Ok(first.image_size)
}

/// Plain least squares first; the robust loss only when some corner's error reaches its
/// scale. With good data every robust weight is 1 and the reweighted solve would repeat the
/// plain one at the full cost of a second Levenberg–Marquardt run.
fn fit_robustly(
    problem: &Reprojection<'_>,
    x0: &[f64],
    loss: Loss,
) -> Result<super::Fit, SolveError> {
    let plain = solve(problem, x0, &SolveOptions::default())?;
    let scale = match loss {
        Loss::Squared => return Ok(plain),
        Loss::Huber { scale } | Loss::Cauchy { scale } => scale,
    };
    if plain.group_norms(2).iter().all(|&n| n < scale) {
        return Ok(plain);
    }
    let robust = solve(
        problem,
        &plain.params,
        &SolveOptions {
            loss,
            ..SolveOptions::default()
        },
    )?;
    Ok(super::Fit {
        evaluations: robust.evaluations + plain.evaluations,
        ..robust
    })
}

/// Names of the refinement's parameters, for messages.
fn parameter_name(index: usize) -> String {
    const NAMES: [&str; INTRINSICS] = ["fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2", "k3"];
    match NAMES.get(index) {
        Some(n) => (*n).to_string(),
        None => {
            let view = (index - INTRINSICS) / PER_VIEW;
            format!("the pose of view {view}")
        }
    }
}

pub(super) fn camera_model(p: &[f64; INTRINSICS], [width, height]: [u32; 2]) -> CameraModel {
    CameraModel {
        width,
        height,
        model: DistortionModel::PlumbBob,
        fx: p[0],
        fy: p[1],
        cx: p[2],
        cy: p[3],
        distortion: [p[4], p[5], p[6], p[7], p[8]],
        time_offset_s: 0.0,
    }
}

/// Zhang's start: intrinsics (no distortion) and one pose per view.
struct Start {
    intrinsics: [f64; INTRINSICS],
    poses: Vec<[f64; PER_VIEW]>,
}

fn closed_form(views: &[View], object: &[[f64; 2]], [w, h]: [u32; 2]) -> Result<Start, CalibError> {
    // Pixels conditioned to about ±1 around the image centre, so B's entries are of one
    // magnitude (see `zhang`); K is mapped back afterwards.
    let s = 2.0 / f64::from(w.max(h).max(1));
    let (ox, oy) = (f64::from(w) / 2.0, f64::from(h) / 2.0);
    let n = Matrix3::new(s, 0.0, -s * ox, 0.0, s, -s * oy, 0.0, 0.0, 1.0);
    let mut hs = Vec::with_capacity(views.len());
    for v in views {
        let conditioned: Vec<[f64; 2]> = v
            .corners_px
            .iter()
            .map(|p| [(p[0] - ox) * s, (p[1] - oy) * s])
            .collect();
        let h = zhang::homography(object, &conditioned).map_err(|source| CalibError::View {
            view: v.name.clone(),
            source,
        })?;
        hs.push(h);
    }
    let kn = zhang::intrinsics_from_homographies(&hs)
        .map_err(|e| CalibError::Degenerate(e.to_string()))?;
    let Some(n_inv) = n.try_inverse() else {
        return Err(CalibError::Degenerate("image size".into()));
    };
    let k = n_inv * kn;
    let mut poses = Vec::with_capacity(views.len());
    for (v, hn) in views.iter().zip(&hs) {
        let Some((r, t)) = zhang::pose_from_homography(&kn, hn) else {
            return Err(CalibError::Degenerate(format!("view {}: no pose", v.name)));
        };
        let rv = r.scaled_axis();
        poses.push([rv[0], rv[1], rv[2], t[0], t[1], t[2]]);
    }
    let mut intrinsics = [
        k[(0, 0)],
        k[(1, 1)],
        k[(0, 2)],
        k[(1, 2)],
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
    ];
    let [k1, k2] = radial_start(&intrinsics, &poses, views, object);
    intrinsics[4] = k1;
    intrinsics[5] = k2;
    Ok(Start { intrinsics, poses })
}

/// Zhang's linear estimate of k1, k2 (his §3.3) given the distortion-free fit: each
/// corner's offset from its ideal projection is (ideal − principal point)·(k1·r² + k2·r⁴).
/// A start near the answer saves Levenberg–Marquardt iterations, each a QR of the whole
/// Jacobian. Zero when the system is singular.
fn radial_start(
    k: &[f64; INTRINSICS],
    poses: &[[f64; PER_VIEW]],
    views: &[View],
    object: &[[f64; 2]],
) -> [f64; 2] {
    let (mut a11, mut a12, mut a22, mut b1, mut b2) = (0.0, 0.0, 0.0, 0.0, 0.0);
    for (pose, view) in poses.iter().zip(views) {
        let r = Rotation3::new(Vector3::new(pose[0], pose[1], pose[2]));
        for (p, o) in object.iter().zip(&view.corners_px) {
            let c = r * Vector3::new(p[0], p[1], 0.0) + Vector3::new(pose[3], pose[4], pose[5]);
            if c[2] <= 1e-9 {
                continue;
            }
            let (x, y) = (c[0] / c[2], c[1] / c[2]);
            let r2 = x * x + y * y;
            for (d, offset) in [
                (k[0] * x, o[0] - (k[0] * x + k[2])),
                (k[1] * y, o[1] - (k[1] * y + k[3])),
            ] {
                let (g1, g2) = (d * r2, d * r2 * r2);
                a11 += g1 * g1;
                a12 += g1 * g2;
                a22 += g2 * g2;
                b1 += g1 * offset;
                b2 += g2 * offset;
            }
        }
    }
    let det = a11 * a22 - a12 * a12;
    if det.is_nan() || det.abs() <= 1e-12 * (a11 * a22).abs() {
        return [0.0, 0.0];
    }
    [(a22 * b1 - a12 * b2) / det, (a11 * b2 - a12 * b1) / det]
}

/// Refuses views whose board planes are all within `min_deg` of each other.
fn check_tilt_spread(poses: &[[f64; PER_VIEW]], min_deg: f64) -> Result<(), CalibError> {
    let normals: Vec<Vector3<f64>> = poses
        .iter()
        .map(|p| Rotation3::new(Vector3::new(p[0], p[1], p[2])) * Vector3::z())
        .collect();
    let mut widest = 0.0f64;
    for (i, a) in normals.iter().enumerate() {
        for b in &normals[i + 1..] {
            widest = widest.max(a.dot(b).clamp(-1.0, 1.0).acos().to_degrees());
        }
    }
    if widest < min_deg {
        return Err(CalibError::Degenerate(format!(
            "every board is within {widest:.1}° of parallel to the others (at least \
             {min_deg}° is needed): tilt the board between views"
        )));
    }
    Ok(())
}

/// Projects board point `p` (z = 0) through intrinsics `k` and pose `pose`; `None` behind
/// the camera.
fn project(k: &[f64], pose: &[f64], p: [f64; 2]) -> Option<[f64; 2]> {
    let r = Rotation3::new(Vector3::new(pose[0], pose[1], pose[2]));
    project_with(k, &r, [pose[3], pose[4], pose[5]], p)
}

fn project_with(k: &[f64], r: &Rotation3<f64>, t: [f64; 3], p: [f64; 2]) -> Option<[f64; 2]> {
    let c = r * Vector3::new(p[0], p[1], 0.0) + Vector3::from(t);
    if c[2].is_nan() || c[2] <= 1e-9 {
        return None;
    }
    let (x, y) = (c[0] / c[2], c[1] / c[2]);
    let [fx, fy, cx, cy, k1, k2, p1, p2, k3] =
        [k[0], k[1], k[2], k[3], k[4], k[5], k[6], k[7], k[8]];
    let r2 = x * x + y * y;
    let radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3));
    let xd = x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x);
    let yd = y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y;
    Some([fx * xd + cx, fy * yd + cy])
}

/// A residual for a point behind the camera: large and finite, as [`Problem`] asks.
const BEHIND_PX: f64 = 1e4;

/// Reprojection errors of every corner of every view.
struct Reprojection<'a> {
    object: &'a [[f64; 2]],
    views: Vec<&'a [[f64; 2]]>,
}

impl Problem for Reprojection<'_> {
    fn parameter_count(&self) -> usize {
        INTRINSICS + PER_VIEW * self.views.len()
    }

    fn residuals(&self, params: &[f64], out: &mut Vec<f64>) {
        let k = &params[..INTRINSICS];
        for (v, observed) in self.views.iter().enumerate() {
            let pose = &params[INTRINSICS + PER_VIEW * v..INTRINSICS + PER_VIEW * (v + 1)];
            view_residuals(k, pose, self.object, observed, out);
        }
    }

    fn group_size(&self) -> usize {
        2
    }

    /// The intrinsics are shared, each view's pose moves only that view's corners.
    fn blocks(&self) -> Option<BlockLayout> {
        Some(BlockLayout {
            shared: INTRINSICS,
            block_size: PER_VIEW,
            group_blocks: (0..self.views.len())
                .flat_map(|v| std::iter::repeat_n(v, self.object.len()))
                .collect(),
        })
    }

    /// Central differences exploiting the structure: a view's pose moves only that view's
    /// residuals, so its columns cost one view's projections, not every view's (≈ 9× fewer
    /// projections than differentiating the whole problem for 20 views).
    fn jacobian(&self, params: &[f64]) -> Option<DMatrix<f64>> {
        let rows = 2 * self.object.len() * self.views.len();
        let mut j = DMatrix::<f64>::zeros(rows, params.len());
        let per_view = 2 * self.object.len();
        let mut plus = Vec::with_capacity(rows);
        let mut minus = Vec::with_capacity(rows);
        let mut shifted = params.to_vec();
        for c in 0..INTRINSICS {
            let h = self.derivative_step(c, params[c]);
            shifted[c] = params[c] + h;
            plus.clear();
            self.residuals(&shifted, &mut plus);
            shifted[c] = params[c] - h;
            minus.clear();
            self.residuals(&shifted, &mut minus);
            shifted[c] = params[c];
            for (r, (a, b)) in plus.iter().zip(&minus).enumerate() {
                j[(r, c)] = (a - b) / (2.0 * h);
            }
        }
        let k = &params[..INTRINSICS];
        for (v, observed) in self.views.iter().enumerate() {
            let at = INTRINSICS + PER_VIEW * v;
            let mut pose: [f64; PER_VIEW] = std::array::from_fn(|i| params[at + i]);
            for d in 0..PER_VIEW {
                let h = self.derivative_step(at + d, pose[d]);
                let base = pose[d];
                pose[d] = base + h;
                plus.clear();
                view_residuals(k, &pose, self.object, observed, &mut plus);
                pose[d] = base - h;
                minus.clear();
                view_residuals(k, &pose, self.object, observed, &mut minus);
                pose[d] = base;
                for (r, (a, b)) in plus.iter().zip(&minus).enumerate() {
                    j[(v * per_view + r, at + d)] = (a - b) / (2.0 * h);
                }
            }
        }
        Some(j)
    }
}

/// One view's residuals (u, v per corner) under intrinsics `k` and `pose`.
pub(super) fn view_residuals(
    k: &[f64],
    pose: &[f64],
    object: &[[f64; 2]],
    observed: &[[f64; 2]],
    out: &mut Vec<f64>,
) {
    let r = Rotation3::new(Vector3::new(pose[0], pose[1], pose[2]));
    for (p, o) in object.iter().zip(observed) {
        match project_with(k, &r, [pose[3], pose[4], pose[5]], *p) {
            Some(uv) => out.extend([uv[0] - o[0], uv[1] - o[1]]),
            None => out.extend([BEHIND_PX, BEHIND_PX]),
        }
    }
}

/// One view's pose alone, intrinsics fixed (for views left out of the fit).
fn refine_pose(
    k: &[f64; INTRINSICS],
    object: &[[f64; 2]],
    observed: &[[f64; 2]],
    start: [f64; PER_VIEW],
) -> [f64; PER_VIEW] {
    struct OnePose<'a> {
        k: &'a [f64; INTRINSICS],
        object: &'a [[f64; 2]],
        observed: &'a [[f64; 2]],
    }
    impl Problem for OnePose<'_> {
        fn parameter_count(&self) -> usize {
            PER_VIEW
        }
        fn residuals(&self, pose: &[f64], out: &mut Vec<f64>) {
            for (p, o) in self.object.iter().zip(self.observed) {
                match project(self.k, pose, *p) {
                    Some(uv) => out.extend([uv[0] - o[0], uv[1] - o[1]]),
                    None => out.extend([BEHIND_PX, BEHIND_PX]),
                }
            }
        }
        fn group_size(&self) -> usize {
            2
        }
    }
    let problem = OnePose {
        k,
        object,
        observed,
    };
    solve(&problem, &start, &SolveOptions::default())
        .ok()
        .and_then(|f| f.params.try_into().ok())
        .unwrap_or(start)
}

fn view_errors(
    k: &[f64; INTRINSICS],
    pose: &[f64; PER_VIEW],
    object: &[[f64; 2]],
    observed: &[[f64; 2]],
) -> (f64, f64) {
    let (rms, max, _, _) = view_errors_full(k, pose, object, observed);
    (rms, max)
}

fn view_errors_full(
    k: &[f64; INTRINSICS],
    pose: &[f64; PER_VIEW],
    object: &[[f64; 2]],
    observed: &[[f64; 2]],
) -> (f64, f64, Vec<f64>, Vec<[f64; 2]>) {
    let r = Rotation3::new(Vector3::new(pose[0], pose[1], pose[2]));
    let mut errors = Vec::with_capacity(object.len());
    let mut reprojected = Vec::with_capacity(object.len());
    for (p, o) in object.iter().zip(observed) {
        let uv = project_with(k, &r, [pose[3], pose[4], pose[5]], *p)
            .unwrap_or([f64::INFINITY, f64::INFINITY]);
        errors.push((uv[0] - o[0]).hypot(uv[1] - o[1]));
        reprojected.push(uv);
    }
    let n = errors.len().max(1) as f64;
    let rms = (errors.iter().map(|e| e * e).sum::<f64>() / n).sqrt();
    let max = errors.iter().copied().fold(0.0, f64::max);
    (rms, max, errors, reprojected)
}

#[cfg(test)]
mod tests;
