//! What the correspondence fits report: the `--json` objects of `calibrate extrinsics
//! --pairs` / `--mcap --corners`, one per model, and the estimation tables they write.

use std::collections::BTreeMap;

use serde::Serialize;

use scanrig_calib::{FitQuality, PaperFit, PoseFit, ProjectionFit};
use scanrig_core::rig::{Estimation, InputFile, RigToCamera, pose_std_dev};

/// The report of one correspondence fit, by model.
#[derive(Debug, Clone, Serialize)]
#[serde(untagged)]
pub enum PairsReport {
    Paper(PaperReport),
    Pose(PoseReport),
    Projection(ProjectionReport),
}

/// T_cam←rig and one standard deviation per rotation axis (deg) and translation axis (m).
#[derive(Debug, Clone, Copy, Serialize)]
pub struct PoseEstimate {
    pub rotation_xyzw: [f64; 4],
    pub translation_m: [f64; 3],
    pub rotation_std_dev_deg: [f64; 3],
    pub translation_std_dev_m: [f64; 3],
}

impl PoseEstimate {
    pub fn new(
        pose: &RigToCamera,
        rotation_std_dev_deg: [f64; 3],
        translation_std_dev_m: [f64; 3],
    ) -> Self {
        PoseEstimate {
            rotation_xyzw: pose.rotation_xyzw,
            translation_m: pose.translation_m,
            rotation_std_dev_deg,
            translation_std_dev_m,
        }
    }

    /// The standard deviations by the names the calibration file uses.
    pub fn std_dev(&self) -> BTreeMap<String, f64> {
        pose_std_dev(self.rotation_std_dev_deg, self.translation_std_dev_m)
    }
}

/// Reprojection errors of the pairs a fit kept, px, and their leave-one-out errors (each
/// pair predicted by a fit without it).
#[derive(Debug, Clone, Serialize)]
pub struct QualityReport {
    pub mean_px: f64,
    pub rms_px: f64,
    pub max_px: f64,
    pub loo_mean_px: f64,
    pub loo_rms_px: f64,
    pub loo_max_px: f64,
    pub errors_px: Vec<f64>,
    pub loo_errors_px: Vec<f64>,
}

impl QualityReport {
    fn new(q: &FitQuality) -> Self {
        QualityReport {
            mean_px: q.residuals.mean,
            rms_px: q.residuals.rms,
            max_px: q.residuals.max,
            loo_mean_px: q.loo.mean,
            loo_rms_px: q.loo.rms,
            loo_max_px: q.loo.max,
            errors_px: q.errors_px.clone(),
            loo_errors_px: q.loo_errors_px.clone(),
        }
    }
}

/// The paper's eq. 4–5 model (`[paper_model]`).
#[derive(Debug, Clone, Serialize)]
pub struct PaperReport {
    pub model: &'static str,
    pub method: &'static str,
    /// cx1..4 and cy1..4 (mm, px, px, mm).
    pub paper_cx: [f64; 4],
    pub paper_cy: [f64; 4],
    pub paper_cx_std_dev: [f64; 4],
    pub paper_cy_std_dev: [f64; 4],
    /// The same standard deviations by the file's names (cx1..cy4).
    pub std_dev: BTreeMap<String, f64>,
    /// Pairs fitted.
    pub points: usize,
    #[serde(flatten)]
    pub quality: QualityReport,
}

impl PaperReport {
    pub(super) fn new(fit: &PaperFit) -> Self {
        let mut std_dev = BTreeMap::new();
        for i in 0..4 {
            std_dev.insert(format!("cx{}", i + 1), fit.std_dev_cx[i]);
            std_dev.insert(format!("cy{}", i + 1), fit.std_dev_cy[i]);
        }
        PaperReport {
            model: "paper",
            method: "paper-eq4-5",
            paper_cx: fit.model.cx,
            paper_cy: fit.model.cy,
            paper_cx_std_dev: fit.std_dev_cx,
            paper_cy_std_dev: fit.std_dev_cy,
            std_dev,
            points: fit.quality.errors_px.len(),
            quality: QualityReport::new(&fit.quality),
        }
    }
}

/// T_cam←rig by PnP through given intrinsics.
#[derive(Debug, Clone, Serialize)]
pub struct PoseReport {
    pub model: &'static str,
    pub method: &'static str,
    #[serde(flatten)]
    pub pose: PoseEstimate,
    /// The pose's standard deviations by the file's names.
    pub std_dev: BTreeMap<String, f64>,
    /// Pairs given.
    pub points: usize,
    /// Pairs kept by RANSAC and the leave-one-out check.
    pub inliers: usize,
    /// Indices of the pairs rejected.
    pub outliers: Vec<usize>,
    /// Whether the planar (homography) start was used.
    pub planar: bool,
    #[serde(flatten)]
    pub quality: QualityReport,
}

impl PoseReport {
    pub(super) fn new(fit: &PoseFit) -> Self {
        let pose = PoseEstimate::new(
            &fit.camera_from_rig,
            fit.rotation_std_deg,
            fit.translation_std_m,
        );
        PoseReport {
            model: "pinhole",
            method: "pnp-ransac+lm",
            std_dev: pose.std_dev(),
            pose,
            points: fit.inliers.len(),
            inliers: fit.quality.errors_px.len(),
            outliers: fit.outliers(),
            planar: fit.planar,
            quality: QualityReport::new(&fit.quality),
        }
    }
}

/// A full projection by DLT without intrinsics, decomposed into K and T_cam←rig.
#[derive(Debug, Clone, Serialize)]
pub struct ProjectionReport {
    pub model: &'static str,
    pub method: &'static str,
    pub intrinsics: &'static str,
    #[serde(flatten)]
    pub pose: PoseEstimate,
    pub fx: f64,
    pub fy: f64,
    pub cx: f64,
    pub cy: f64,
    pub skew: f64,
    /// The 3×4 projection matrix, rows.
    pub projection: [[f64; 4]; 3],
    /// One standard deviation of K's entries (px) and of the pose, by name.
    pub std_dev: BTreeMap<String, f64>,
    /// Pairs fitted.
    pub points: usize,
    /// K's standard deviations, px, for the summary (also in `std_dev`).
    #[serde(skip)]
    pub k_std_dev_px: [f64; 5],
    #[serde(flatten)]
    pub quality: QualityReport,
}

impl ProjectionReport {
    pub(super) fn new(fit: &ProjectionFit) -> Self {
        let s = &fit.std_dev;
        let (mut std_dev, pose_std) = projection_std_dev(fit);
        std_dev.extend(pose_std);
        ProjectionReport {
            model: "pinhole",
            method: "dlt+lm",
            intrinsics: "estimated by DLT (no distortion)",
            pose: PoseEstimate::new(&fit.camera_from_rig, s.rotation_deg, s.translation_m),
            fx: fit.camera.fx,
            fy: fit.camera.fy,
            cx: fit.camera.cx,
            cy: fit.camera.cy,
            skew: fit.skew,
            projection: fit.projection,
            std_dev,
            points: fit.quality.errors_px.len(),
            k_std_dev_px: [s.fx, s.fy, s.cx, s.cy, s.skew],
            quality: QualityReport::new(&fit.quality),
        }
    }
}

/// The DLT fit's standard deviations by name: K's (`[estimation.camera]`) and the pose's
/// (`[estimation.camera_from_rig]`).
pub(super) fn projection_std_dev(
    fit: &ProjectionFit,
) -> (BTreeMap<String, f64>, BTreeMap<String, f64>) {
    let s = &fit.std_dev;
    let camera = BTreeMap::from([
        ("fx".to_string(), s.fx),
        ("fy".to_string(), s.fy),
        ("cx".to_string(), s.cx),
        ("cy".to_string(), s.cy),
        ("skew".to_string(), s.skew),
    ]);
    (camera, pose_std_dev(s.rotation_deg, s.translation_m))
}

/// An estimation table of a correspondence fit: its notes end with the leave-one-out error.
pub(super) fn estimation(
    method: &str,
    date: &str,
    inputs: &[InputFile],
    quality: &FitQuality,
    std_dev: BTreeMap<String, f64>,
    notes: &str,
) -> Estimation {
    Estimation {
        method: method.into(),
        date: date.into(),
        notes: format!(
            "{notes}{}leave-one-out error mean {:.3} px, RMS {:.3} px, max {:.3} px over {} points",
            if notes.is_empty() { "" } else { "; " },
            quality.loo.mean,
            quality.loo.rms,
            quality.loo.max,
            quality.errors_px.len()
        ),
        inputs: inputs.to_vec(),
        residuals: quality.residuals.clone(),
        std_dev,
    }
}
