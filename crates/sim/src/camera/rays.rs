//! Which way each image point looks: back-projection of a raw-image point through the true
//! lens (the inverse of [`scanrig_core::rig::CameraModel::project`]) into a unit ray in the rig
//! frame, from the optical centre.
//!
//! The intrinsics never change during a run, so [`RayMode::Table`] solves the distortion's
//! inverse once per pixel centre and once per pixel *corner* ((w + 1) × (h + 1) Newton
//! solves): centre rays are a lookup, and sub-pixel rays are interpolated bilinearly between
//! the pixel's corners in the normalized image plane. The inverse is smooth, so
//! interpolating across one pixel errs by about ⅛·|∂²f|·(1 px)² ≈ 2·10⁻⁴ px at the nominal
//! lens's image corners. Entries are `f32` (4 MB each for 752×480, a few 10⁻⁵ px) so
//! the tables stream through the cache. [`RayMode::Exact`] solves every ray (the reference,
//! and the naive baseline of `benches/render.rs`).

use rayon::prelude::*;

use scanrig_core::geometry::{RigCamera, Vec3, vec3};
use scanrig_core::rig::CameraModel;

use super::sampling::PIXEL_CENTRE;

/// How rays are found.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RayMode {
    /// A per-corner lookup table, interpolated (fast).
    Table,
    /// The distortion inverted for every ray (slow; the reference).
    Exact,
}

/// The camera's rays in the rig frame.
#[derive(Debug, Clone)]
pub(crate) struct Rays {
    origin_m: Vec3,
    lens: Lens,
    table: Option<Table>,
}

/// The lens and pose: raw pixel → unnormalized rig-frame direction.
#[derive(Debug, Clone, Copy)]
struct Lens {
    model: CameraModel,
    /// R of T_cam←rig (row-major); its transpose turns camera directions into rig ones.
    camera_from_rig: [[f64; 3]; 3],
}

/// Rig-frame directions, row by row; [`NO_RAY`] where the lens has no inverse.
#[derive(Debug, Clone)]
struct Table {
    width: usize,
    /// Unit directions through the pixel centres, `width` per row.
    centres: Vec<[f32; 3]>,
    /// R⁻¹·(x, y, 1) (not unit) at the pixel corners, `width + 1` per row.
    corners: Vec<[f32; 3]>,
}

/// A table entry with no ray.
const NO_RAY: [f32; 3] = [f32::NAN; 3];

fn stored(d: Option<Vec3>) -> [f32; 3] {
    d.map_or(NO_RAY, |d| d.map(|c| c as f32))
}

fn loaded(d: [f32; 3]) -> Option<Vec3> {
    (!d[0].is_nan()).then(|| d.map(f64::from))
}

impl Lens {
    /// R⁻¹·(x, y, 1) for the raw-image point (u, v) in pixels; `None` past the lens fold.
    fn direction(&self, [u, v]: [f64; 2]) -> Option<Vec3> {
        let m = &self.model;
        let distorted = [(u - m.cx) / m.fx, (v - m.cy) / m.fy];
        let [x, y] = m.undistort_normalized(distorted)?;
        Some(vec3::mat_t_vec(&self.camera_from_rig, [x, y, 1.0]))
    }
}

impl Rays {
    /// The rays of `camera`; [`RayMode::Table`] builds its table here (in parallel).
    pub(crate) fn new(camera: &RigCamera, mode: RayMode) -> Self {
        let lens = Lens {
            model: camera.model,
            camera_from_rig: camera.camera_from_rig.rotation_matrix(),
        };
        let table = (mode == RayMode::Table).then(|| {
            let (width, height) = (camera.model.width as usize, camera.model.height as usize);
            let grid = |columns: usize, rows: usize, at: f64, unit: bool| -> Vec<[f32; 3]> {
                (0..rows * columns)
                    .into_par_iter()
                    .map(|k| {
                        let pixel = [(k % columns) as f64 + at, (k / columns) as f64 + at];
                        let d = lens.direction(pixel);
                        stored(if unit { d.and_then(vec3::normalize) } else { d })
                    })
                    .collect()
            };
            Table {
                width,
                centres: grid(width, height, 0.0, true),
                corners: grid(width + 1, height + 1, -0.5, false),
            }
        });
        Rays {
            origin_m: camera.centre_in_rig_m(),
            lens,
            table,
        }
    }

    /// Where every ray starts: the optical centre, rig frame.
    pub(crate) fn origin_m(&self) -> Vec3 {
        self.origin_m
    }

    /// The unit rig-frame direction through pixel (x, y)'s centre; `None` where the lens
    /// has no inverse (or outside the image).
    pub(crate) fn centre(&self, x: usize, y: usize) -> Option<Vec3> {
        match &self.table {
            None => self.direction(x, y, PIXEL_CENTRE),
            Some(table) => loaded(*table.centres.get(y * table.width + x)?),
        }
    }

    /// The unit rig-frame direction through pixel (x, y) at `offset` ∈ [0, 1)² from its
    /// top-left corner; `None` where the lens has no inverse (or outside the table).
    pub(crate) fn direction(&self, x: usize, y: usize, offset: [f64; 2]) -> Option<Vec3> {
        let d = match &self.table {
            None => self
                .lens
                .direction([x as f64 - 0.5 + offset[0], y as f64 - 0.5 + offset[1]])?,
            Some(table) => table.interpolate(x, y, offset)?,
        };
        vec3::normalize(d)
    }
}

impl Table {
    fn at(&self, i: usize, j: usize) -> Option<Vec3> {
        loaded(*self.corners.get(j * (self.width + 1) + i)?)
    }

    fn interpolate(&self, x: usize, y: usize, [s, t]: [f64; 2]) -> Option<Vec3> {
        let (d00, d10) = (self.at(x, y)?, self.at(x + 1, y)?);
        let (d01, d11) = (self.at(x, y + 1)?, self.at(x + 1, y + 1)?);
        let top = vec3::add(vec3::scale(d00, 1.0 - s), vec3::scale(d10, s));
        let bottom = vec3::add(vec3::scale(d01, 1.0 - s), vec3::scale(d11, s));
        Some(vec3::add(vec3::scale(top, 1.0 - t), vec3::scale(bottom, t)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use scanrig_core::rig::Calibration;

    fn camera() -> RigCamera {
        RigCamera::from_calibration(&Calibration::nominal())
    }

    /// A ray's pixel: where a point along it projects.
    fn pixel_of(cam: &RigCamera, rays: &Rays, d: Vec3) -> [f64; 2] {
        cam.project(vec3::along(rays.origin_m(), d, 2.0))
            .expect("in front")
    }

    #[test]
    fn exact_rays_project_back_to_their_pixel() {
        let cam = camera();
        let rays = Rays::new(&cam, RayMode::Exact);
        for (x, y, offset) in [
            (0, 0, [0.0, 0.0]),
            (375, 240, [0.5, 0.5]),
            (751, 479, [0.9, 0.3]),
        ] {
            let d = rays.direction(x, y, offset).expect("inside the image");
            assert!((vec3::norm(d) - 1.0).abs() < 1e-12);
            let [u, v] = pixel_of(&cam, &rays, d);
            let want = [x as f64 - 0.5 + offset[0], y as f64 - 0.5 + offset[1]];
            assert!(
                (u - want[0]).abs() < 1e-8 && (v - want[1]).abs() < 1e-8,
                "{u} {v}"
            );
        }
    }

    #[test]
    fn the_table_agrees_with_the_exact_inverse_to_a_thousandth_of_a_pixel() {
        let cam = camera();
        let (table, exact) = (
            Rays::new(&cam, RayMode::Table),
            Rays::new(&cam, RayMode::Exact),
        );
        let mut worst_px = 0.0f64;
        for (x, y) in [
            (0, 0),
            (751, 0),
            (0, 479),
            (751, 479),
            (371, 244),
            (100, 400),
        ] {
            let centres = [table.centre(x, y), exact.centre(x, y)]
                .map(|d| pixel_of(&cam, &table, d.expect("centre ray")));
            worst_px =
                worst_px.max((centres[0][0] - centres[1][0]).hypot(centres[0][1] - centres[1][1]));
            for offset in [[0.5, 0.5], [0.1, 0.8], [0.99, 0.01]] {
                let a = pixel_of(&cam, &table, table.direction(x, y, offset).expect("table"));
                let b = pixel_of(&cam, &exact, exact.direction(x, y, offset).expect("exact"));
                worst_px = worst_px.max((a[0] - b[0]).hypot(a[1] - b[1]));
            }
        }
        assert!(worst_px < 1e-3, "{worst_px} px");
    }

    #[test]
    fn pixels_past_the_lens_fold_have_no_ray() {
        let mut cam = camera();
        // A lens so strong that the image corners lie beyond its fold.
        cam.model.distortion = [-2.0, 0.0, 0.0, 0.0, 0.0];
        let rays = Rays::new(&cam, RayMode::Table);
        assert!(rays.direction(0, 0, [0.5, 0.5]).is_none());
        assert!(rays.centre(0, 0).is_none());
        assert!(rays.direction(371, 244, [0.5, 0.5]).is_some());
        assert!(
            Rays::new(&cam, RayMode::Exact)
                .direction(0, 0, [0.5, 0.5])
                .is_none()
        );
    }
}
