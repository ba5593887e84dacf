//! [`Projector`]: how rig-frame points reach the image — the full pinhole + plumb_bob camera,
//! or the paper's eq. 4–5 model when a calibration only has that.
//!
//! Two images matter. Colours are sampled from the *raw* image (what the camera delivered),
//! so [`Projector::project_raw`] goes through the lens distortion. Depth maps are aligned to
//! the *rectified* image (`/camera/image_rect`: same K, zero distortion, same size), so
//! [`Projector::project_rectified`] is the bare pinhole, where a plane stays a plane and
//! 1/z is affine in (u, v) — what lets the rasteriser interpolate depth exactly.
//!
//! The paper's model has no distortion terms and no rectified image: both projections are
//! eq. 4–5 itself, and its maps are aligned to the raw image.

use std::sync::{Mutex, PoisonError};

use scanrig_core::geometry::{RigCamera, Vec3, vec3};
use scanrig_core::rig::{Calibration, CameraModel, PaperModel, RadialFold, Section};

/// A projected point: pixel (u, v), pixel centres at integers (OpenCV), and its depth.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Projection {
    pub pixel: [f64; 2],
    /// Metres along the optical axis: camera z for the pinhole, forward distance x_rig for
    /// the paper model.
    pub depth_m: f64,
}

/// See the module docs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Projector {
    /// Pinhole K + Brown–Conrady distortion and T_cam←rig.
    Camera(RigCamera),
    /// The paper's eq. 4–5, on an image of `width` × `height` px (the model itself has no
    /// size). Depth is the forward distance x_rig: the model's z_c is 1000·x_rig, and it has
    /// no rotation, so its "optical axis" is the rig's x.
    Paper {
        model: PaperModel,
        width: u32,
        height: u32,
    },
}

impl Projector {
    /// The projector a calibration supports best: the full camera, unless the calibration
    /// holds a paper model and its rig→camera transform was never estimated (the nominal
    /// extrinsics would then be a guess while the paper model was fitted to this rig). The
    /// image size always comes from `[camera]`.
    pub fn from_calibration(calibration: &Calibration) -> Self {
        match calibration.paper_model {
            Some(model) if !calibration.estimation.contains_key(&Section::CameraFromRig) => {
                Projector::Paper {
                    model,
                    width: calibration.camera.width,
                    height: calibration.camera.height,
                }
            }
            _ => Projector::Camera(RigCamera::from_calibration(calibration)),
        }
    }

    /// Image width in pixels (raw and rectified alike).
    pub fn width(&self) -> u32 {
        match self {
            Projector::Camera(camera) => camera.model.width,
            Projector::Paper { width, .. } => *width,
        }
    }

    /// Image height in pixels.
    pub fn height(&self) -> u32 {
        match self {
            Projector::Camera(camera) => camera.model.height,
            Projector::Paper { height, .. } => *height,
        }
    }

    /// The camera model of the rectified image (K unchanged, D = 0) for `camera_info`;
    /// `None` for the paper model, which has no rectified image.
    pub fn rectified_model(&self) -> Option<CameraModel> {
        match self {
            Projector::Camera(camera) => Some(camera.model.rectified()),
            Projector::Paper { .. } => None,
        }
    }

    /// One line for logs and provenance: which model, and what the depth maps align to.
    pub fn describe(&self) -> String {
        match self {
            Projector::Camera(c) => format!(
                "pinhole + plumb_bob camera {}×{} (fx {:.1}, fy {:.1}); colours from the raw \
                 image, depth maps aligned to the rectified image (same K, no distortion)",
                c.model.width, c.model.height, c.model.fx, c.model.fy
            ),
            Projector::Paper { width, height, .. } => format!(
                "the paper's eq. 4-5 model on a {width}×{height} image: projection through it, \
                 no rectification (depth maps aligned to the raw image); depth = forward \
                 distance x_rig"
            ),
        }
    }

    /// Where sight lines start, in the rig frame. For the paper model, the point each axis'
    /// equation is centred on: x_c = −cx1, y_c = −cy1, z_c = mean of cx4 and cy4 (mm).
    pub fn centre_in_rig_m(&self) -> Vec3 {
        match self {
            Projector::Camera(camera) => camera.centre_in_rig_m(),
            Projector::Paper { model, .. } => {
                let forward_mm = 0.5 * (model.cx[3] + model.cy[3]);
                [
                    forward_mm / 1000.0,
                    model.cx[0] / 1000.0,
                    model.cy[0] / 1000.0,
                ]
            }
        }
    }

    /// The raw-image pixel of a rig point (through the lens distortion), with its depth;
    /// `None` behind the camera or past the lens model's fold. The pixel may lie outside
    /// the image: see [`Self::contains_pixel`].
    pub fn project_raw(&self, p_rig_m: Vec3) -> Option<Projection> {
        self.prepare().project_raw(p_rig_m)
    }

    /// The pixel of a rig point in the image depth maps align to (rectified for the camera,
    /// raw for the paper model), with its depth; `None` behind the camera.
    pub fn project_rectified(&self, p_rig_m: Vec3) -> Option<Projection> {
        self.prepare().project_rectified(p_rig_m)
    }

    /// This projector with its per-point constants worked out, for projecting a sweep.
    pub(crate) fn prepare(&self) -> PreparedProjector {
        let lens = match self {
            Projector::Camera(camera) => Lens::Camera(CameraConstants {
                model: camera.model,
                rotation: camera.camera_from_rig.rotation_matrix(),
                translation_m: camera.camera_from_rig.translation_m,
                fold: camera.model.radial_fold(),
            }),
            Projector::Paper { model, .. } => Lens::Paper(*model),
        };
        PreparedProjector {
            projector: *self,
            lens,
        }
    }

    /// How far (px) beyond the rectified image's edges the raw image sees: barrel distortion
    /// packs a wider view into the raw frame, so raw-image corners hold points whose
    /// rectified pixel lies outside the rectified image. The occlusion z-buffer is drawn
    /// with this margin so those points are tested too. 0 for the paper model (one image).
    pub fn raw_view_margin_px(&self) -> u32 {
        let Projector::Camera(camera) = self else {
            return 0;
        };
        let mut known = MARGINS.lock().unwrap_or_else(PoisonError::into_inner);
        if let Some(&(_, margin)) = known.iter().find(|(model, _)| model == &camera.model) {
            return margin;
        }
        let margin = raw_view_margin_of(&camera.model);
        if known.len() == REMEMBERED_MARGINS {
            known.remove(0);
        }
        known.push((camera.model, margin));
        margin
    }

    /// Whether (u, v) lies on the image, which spans −0.5 … size − 0.5.
    pub fn contains_pixel(&self, [u, v]: [f64; 2]) -> bool {
        let inside = |x: f64, size: u32| (-0.5..f64::from(size) - 0.5).contains(&x);
        inside(u, self.width()) && inside(v, self.height())
    }
}

/// [`Projector::raw_view_margin_px`] of the last few camera models: it inverts the lens at
/// ~600 border pixels, and every sweep of a recording asks for the same model's.
static MARGINS: Mutex<Vec<(CameraModel, u32)>> = Mutex::new(Vec::new());
const REMEMBERED_MARGINS: usize = 4;

/// See [`Projector::raw_view_margin_px`].
fn raw_view_margin_of(m: &CameraModel) -> u32 {
    let (w, h) = (f64::from(m.width), f64::from(m.height));
    let border = (0..m.width)
        .step_by(4)
        .flat_map(|u| [[f64::from(u), -0.5], [f64::from(u), h - 0.5]])
        .chain(
            (0..m.height)
                .step_by(4)
                .flat_map(|v| [[-0.5, f64::from(v)], [w - 0.5, f64::from(v)]]),
        )
        .chain([[w - 0.5, h - 0.5]]);
    let overshoot = border
        .filter_map(|[u, v]| {
            let [x, y] = m.undistort_normalized([(u - m.cx) / m.fx, (v - m.cy) / m.fy])?;
            let [ru, rv] = [m.fx * x + m.cx, m.fy * y + m.cy];
            Some(
                (-0.5 - ru)
                    .max(ru - (w - 0.5))
                    .max(-0.5 - rv)
                    .max(rv - (h - 0.5)),
            )
        })
        .fold(0.0f64, f64::max);
    // A lens that sees past twice the image is not one this pipeline is for; cap the
    // canvas rather than allocate without bound.
    (overshoot.ceil() as u32).min(m.width.max(m.height))
}

/// A [`Projector`] with what every point needs computed once: T_cam←rig as a rotation
/// matrix (the transform holds a quaternion) and the lens's [`RadialFold`] (a square root
/// and a quadratic per point otherwise). The arithmetic per point is the projector's own,
/// operation for operation, so the pixels are the same to the last bit.
#[derive(Debug, Clone, Copy)]
pub(crate) struct PreparedProjector {
    projector: Projector,
    lens: Lens,
}

#[derive(Debug, Clone, Copy)]
enum Lens {
    Camera(CameraConstants),
    Paper(PaperModel),
}

#[derive(Debug, Clone, Copy)]
struct CameraConstants {
    model: CameraModel,
    rotation: [[f64; 3]; 3],
    translation_m: Vec3,
    fold: RadialFold,
}

impl CameraConstants {
    fn in_camera_frame(&self, p_rig_m: Vec3) -> Vec3 {
        vec3::add(vec3::mat_vec(&self.rotation, p_rig_m), self.translation_m)
    }
}

impl PreparedProjector {
    /// See [`Projector::project_raw`].
    #[inline]
    pub(crate) fn project_raw(&self, p_rig_m: Vec3) -> Option<Projection> {
        match &self.lens {
            Lens::Camera(camera) => {
                let p = camera.in_camera_frame(p_rig_m);
                Some(Projection {
                    pixel: camera.model.project_within(&camera.fold, p)?,
                    depth_m: p[2],
                })
            }
            Lens::Paper(model) => paper_projection(model, p_rig_m),
        }
    }

    /// See [`Projector::project_rectified`].
    #[inline]
    pub(crate) fn project_rectified(&self, p_rig_m: Vec3) -> Option<Projection> {
        match &self.lens {
            Lens::Camera(camera) => {
                let [x, y, z] = camera.in_camera_frame(p_rig_m);
                if z.is_nan() || z <= 0.0 {
                    return None;
                }
                let m = &camera.model;
                Some(Projection {
                    pixel: [m.fx * x / z + m.cx, m.fy * y / z + m.cy],
                    depth_m: z,
                })
            }
            Lens::Paper(model) => paper_projection(model, p_rig_m),
        }
    }

    /// The projector these constants belong to.
    pub(crate) fn projector(&self) -> &Projector {
        &self.projector
    }
}

#[inline]
fn paper_projection(model: &PaperModel, [x, y, z]: Vec3) -> Option<Projection> {
    if !x.is_finite() {
        return None;
    }
    let pixel = model.project([-1000.0 * y, -1000.0 * z, 1000.0 * x])?;
    Some(Projection { pixel, depth_m: x })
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

    #[test]
    fn the_rectified_projection_is_the_raw_one_without_distortion() {
        let camera = RigCamera::from_calibration(&Calibration::nominal());
        let projector = Projector::Camera(camera);
        let p = [2.5, 0.8, -0.3];
        let rect = projector.project_rectified(p).expect("ahead");
        let ideal = RigCamera {
            model: camera.model.rectified(),
            ..camera
        };
        let raw_ideal = ideal.project(p).expect("ahead");
        assert!((rect.pixel[0] - raw_ideal[0]).abs() < 1e-9);
        assert!((rect.pixel[1] - raw_ideal[1]).abs() < 1e-9);
        assert!(
            (rect.depth_m - 2.5).abs() < 1e-9,
            "nominal camera looks along x"
        );
        let raw = projector.project_raw(p).expect("ahead");
        assert!(
            (raw.pixel[0] - rect.pixel[0]).abs() > 1.0,
            "distortion moves it"
        );
        assert_eq!(projector.project_rectified([-1.0, 0.0, 0.0]), None);
        // The nominal lens's barrel distortion shows ~10 % more than the rectified image.
        let margin = projector.raw_view_margin_px();
        assert!((20..80).contains(&margin), "{margin}");
        assert_eq!(Projector::Camera(ideal).raw_view_margin_px(), 0);
    }

    #[test]
    fn the_paper_model_projects_by_its_equations_with_forward_depth() {
        let projector = Projector::Paper {
            model: paper(),
            width: 752,
            height: 480,
        };
        let p = [2.0, -0.1, 0.05];
        let got = projector.project_raw(p).expect("ahead");
        let want = paper().project([100.0, -50.0, 2000.0]).expect("ahead");
        assert!((got.pixel[0] - want[0]).abs() < 1e-9 && (got.pixel[1] - want[1]).abs() < 1e-9);
        assert_eq!(got.depth_m, 2.0);
        assert_eq!(projector.project_rectified(p), Some(got));
        assert_eq!(projector.rectified_model(), None);
        assert!(projector.describe().contains("no rectification"));
        assert_eq!(projector.raw_view_margin_px(), 0);
        assert_eq!(projector.project_raw([f64::NAN, 0.0, 0.0]), None);
    }

    #[test]
    fn a_calibration_with_only_the_paper_model_fitted_uses_it() {
        let mut calibration = Calibration::nominal();
        assert!(matches!(
            Projector::from_calibration(&calibration),
            Projector::Camera(_)
        ));
        calibration.paper_model = Some(paper());
        let projector = Projector::from_calibration(&calibration);
        assert!(matches!(projector, Projector::Paper { width: 752, .. }));
    }
}
