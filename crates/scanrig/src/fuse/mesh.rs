//! Dense and sparse depth maps of an organized sweep, seen from the camera.
//!
//! *Dense*: the grid is meshed — each cell of four neighbouring returns is split along its
//! shorter 3D diagonal into two triangles (a cell with one return missing keeps the triangle
//! of the other three) — and the triangles are rasterised with a z-buffer. Grid neighbours
//! are neighbours on a surface only when no depth discontinuity lies between them, so a
//! triangle is dropped ([`MeshRule`]) when
//!
//! * its longest edge is longer than `max_edge_fraction` × the distance from the camera to
//!   its nearest vertex: the laser samples a surface every ~0.4–0.7° (≈1 % of the range
//!   face-on), so an edge of 10 % spans either a jump between two surfaces (an occluder and
//!   the wall behind it) or a surface seen within ~6° of grazing; or
//! * the camera sees it more obliquely than `max_incidence_deg` (angle between its normal and
//!   the sight line to its centroid): the "veil" of triangles that bridges a small jump
//!   shows edge-on.
//!
//! Dropped triangles leave NaN: a depth map says "unknown" rather than invent a surface in
//! the gap between an occluder's silhouette and the wall.
//!
//! *Sparse*: each return alone, at its rounded pixel, nearest wins.

use rayon::prelude::*;

use super::FuseError;
use super::depth_map::{DepthMap, ZBuffer};
use super::projector::Projector;
use super::raster::{ScreenVertex, rasterize_triangle};
use scanrig_core::geometry::{Vec3, vec3};
use scanrig_sweep::OrganizedSweep;

/// When a mesh triangle spans a discontinuity: see the module docs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MeshRule {
    /// Longest edge allowed, as a fraction of the camera's distance to the nearest vertex.
    pub max_edge_fraction: f64,
    /// Steepest view of a triangle allowed: normal vs sight line, degrees.
    pub max_incidence_deg: f64,
}

impl Default for MeshRule {
    fn default() -> Self {
        MeshRule {
            max_edge_fraction: 0.10,
            max_incidence_deg: 85.0,
        }
    }
}

impl MeshRule {
    pub(crate) fn validate(&self) -> Result<(), FuseError> {
        if !(self.max_edge_fraction.is_finite() && self.max_edge_fraction > 0.0) {
            return Err(FuseError::Option {
                field: "mesh.max_edge_fraction",
                reason: format!("must be a positive number, got {}", self.max_edge_fraction),
            });
        }
        if !(self.max_incidence_deg > 0.0 && self.max_incidence_deg <= 90.0) {
            return Err(FuseError::Option {
                field: "mesh.max_incidence_deg",
                reason: format!("must be within (0, 90], got {}", self.max_incidence_deg),
            });
        }
        Ok(())
    }

    /// Whether the triangle (a, b, c) lies on one surface as seen from `centre`.
    fn accepts(&self, centre: Vec3, [a, b, c]: [Vec3; 3]) -> bool {
        let nearest = [a, b, c]
            .map(|p| vec3::distance(p, centre))
            .into_iter()
            .fold(f64::INFINITY, f64::min);
        let longest = vec3::distance(a, b)
            .max(vec3::distance(b, c))
            .max(vec3::distance(c, a));
        // Written so that NaN lengths (a degenerate input) are refused too.
        let short_enough = longest <= self.max_edge_fraction * nearest;
        if !short_enough {
            return false;
        }
        let normal = vec3::cross(vec3::sub(b, a), vec3::sub(c, a));
        let centroid = vec3::scale(vec3::add(vec3::add(a, b), c), 1.0 / 3.0);
        let sight = vec3::sub(centroid, centre);
        let cos = vec3::dot(normal, sight).abs() / (vec3::norm(normal) * vec3::norm(sight));
        cos >= self.max_incidence_deg.to_radians().cos()
    }
}

/// Checks that the sweep's points fill its grid.
pub(crate) fn check_shape(sweep: &OrganizedSweep) -> Result<(), FuseError> {
    let (rows, width) = (sweep.rows(), sweep.width);
    if rows.checked_mul(width) != Some(sweep.points_m.len()) {
        return Err(FuseError::SweepShape {
            sweep: sweep.index,
            field: "points_m",
            len: sweep.points_m.len(),
            rows,
            width,
        });
    }
    Ok(())
}

/// Each cell's point in f64, `None` for no return.
pub(crate) fn points_f64(sweep: &OrganizedSweep) -> Vec<Option<Vec3>> {
    sweep
        .points_m
        .par_iter()
        .map(|p| p.iter().all(|c| c.is_finite()).then(|| p.map(f64::from)))
        .collect()
}

/// Each cell's projection into the depth maps' image.
pub(crate) fn screen_vertices(
    points: &[Option<Vec3>],
    projector: &Projector,
) -> Vec<Option<ScreenVertex>> {
    points
        .par_iter()
        .map(|p| {
            let q = projector.project_rectified((*p)?)?;
            Some(ScreenVertex {
                pixel: q.pixel,
                depth_m: q.depth_m,
            })
        })
        .collect()
}

/// The dense depth map: the meshed sweep rasterised, rows of cells in parallel, on a canvas
/// `margin` px larger than the image on every side (pixel (u, v) at (u + margin, v +
/// margin)).
pub(crate) fn dense_depth(
    points: &[Option<Vec3>],
    vertices: &[Option<ScreenVertex>],
    rows: usize,
    width: usize,
    projector: &Projector,
    rule: &MeshRule,
    margin: u32,
) -> Result<DepthMap, FuseError> {
    let grown = |size: u32| {
        margin
            .checked_mul(2)
            .and_then(|m| size.checked_add(m))
            .ok_or(FuseError::ImageGeometry {
                width: projector.width(),
                height: projector.height(),
                reason: "too large for the occlusion canvas",
            })
    };
    let buffer = ZBuffer::new(grown(projector.width())?, grown(projector.height())?)?;
    let (canvas_w, canvas_h) = (buffer.width() as f64, buffer.height() as f64);
    let shift = f64::from(margin);
    let shifted = |v: ScreenVertex| ScreenVertex {
        pixel: [v.pixel[0] + shift, v.pixel[1] + shift],
        ..v
    };
    let centre = projector.centre_in_rig_m();
    (0..rows.saturating_sub(1)).into_par_iter().for_each(|r| {
        for c in 0..width.saturating_sub(1) {
            for triangle in cell_triangles(points, width, r, c).into_iter().flatten() {
                let corners = triangle.map(|i| (points[i], vertices[i]));
                let [
                    (Some(pa), Some(va)),
                    (Some(pb), Some(vb)),
                    (Some(pc), Some(vc)),
                ] = corners
                else {
                    continue;
                };
                // Off-canvas triangles are common (the URG sees 240°): skip them before
                // the rule's square roots.
                let on_canvas = |axis: usize, size: f64| {
                    let low = va.pixel[axis].min(vb.pixel[axis]).min(vc.pixel[axis]) + shift;
                    let high = va.pixel[axis].max(vb.pixel[axis]).max(vc.pixel[axis]) + shift;
                    high >= -0.5 && low <= size - 0.5
                };
                if on_canvas(0, canvas_w)
                    && on_canvas(1, canvas_h)
                    && rule.accepts(centre, [pa, pb, pc])
                {
                    rasterize_triangle(&buffer, [va, vb, vc].map(shifted));
                }
            }
        }
    });
    Ok(buffer.into_depth_map())
}

/// The (up to two) triangles of grid cell (r, c) — cells (r, c), (r, c+1), (r+1, c),
/// (r+1, c+1) — as indices of valid points.
fn cell_triangles(
    points: &[Option<Vec3>],
    width: usize,
    r: usize,
    c: usize,
) -> [Option<[usize; 3]>; 2] {
    let [i00, i01, i10, i11] = [
        r * width + c,
        r * width + c + 1,
        (r + 1) * width + c,
        (r + 1) * width + c + 1,
    ];
    let at = |i: usize| points.get(i).copied().flatten();
    match [at(i00), at(i01), at(i10), at(i11)] {
        [Some(p00), Some(p01), Some(p10), Some(p11)] => {
            if vec3::distance(p00, p11) <= vec3::distance(p01, p10) {
                [Some([i00, i01, i11]), Some([i00, i11, i10])]
            } else {
                [Some([i00, i01, i10]), Some([i01, i11, i10])]
            }
        }
        [None, Some(_), Some(_), Some(_)] => [Some([i01, i11, i10]), None],
        [Some(_), None, Some(_), Some(_)] => [Some([i00, i11, i10]), None],
        [Some(_), Some(_), None, Some(_)] => [Some([i00, i01, i11]), None],
        [Some(_), Some(_), Some(_), None] => [Some([i00, i01, i10]), None],
        _ => [None, None],
    }
}

/// The sparse depth map: every return at its rounded pixel, nearest wins.
pub(crate) fn sparse_depth(
    vertices: &[Option<ScreenVertex>],
    projector: &Projector,
) -> Result<DepthMap, FuseError> {
    let buffer = ZBuffer::new(projector.width(), projector.height())?;
    vertices.par_iter().flatten().for_each(|v| {
        if projector.contains_pixel(v.pixel) {
            let [u, w] = v.pixel.map(|p| p.round().max(0.0) as usize);
            buffer.write_nearest(u, w, v.depth_m as f32);
        }
    });
    Ok(buffer.into_depth_map())
}

/// Largest silhouette guard radius [`sample_spacing_px`] returns, px.
pub(crate) const MAX_SPACING_PX: f64 = 16.0;

/// How far apart neighbouring returns on one surface land in the image: the 90th
/// percentile of the pixel distance between grid neighbours (along a scan and across
/// scans) on the image whose 3D gap passes the edge rule; 1 px when there are none. The laser's angular
/// spacing, seen from a camera close beside it, makes this nearly independent of range.
pub(crate) fn sample_spacing_px(
    points: &[Option<Vec3>],
    vertices: &[Option<ScreenVertex>],
    rows: usize,
    width: usize,
    projector: &Projector,
    rule: &MeshRule,
) -> f64 {
    let centre = projector.centre_in_rig_m();
    let mut gaps: Vec<f32> = (0..rows)
        .into_par_iter()
        .flat_map_iter(|r| {
            (0..width).flat_map(move |c| {
                let i = r * width + c;
                let right = (c + 1 < width).then_some(i + 1);
                let below = (r + 1 < rows).then_some(i + width);
                [right, below].into_iter().flatten().filter_map(move |j| {
                    let (pa, pb) = (points[i]?, points[j]?);
                    let (va, vb) = (vertices[i]?, vertices[j]?);
                    if !(projector.contains_pixel(va.pixel) && projector.contains_pixel(vb.pixel)) {
                        return None;
                    }
                    let near = vec3::distance(pa, centre).min(vec3::distance(pb, centre));
                    (vec3::distance(pa, pb) <= rule.max_edge_fraction * near).then(|| {
                        let du = va.pixel[0] - vb.pixel[0];
                        let dv = va.pixel[1] - vb.pixel[1];
                        du.hypot(dv) as f32
                    })
                })
            })
        })
        .collect();
    if gaps.is_empty() {
        return 1.0;
    }
    let k = (gaps.len() * 9 / 10).min(gaps.len() - 1);
    let (_, p90, _) = gaps.select_nth_unstable_by(k, f32::total_cmp);
    f64::from(*p90).clamp(1.0, MAX_SPACING_PX)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_rule_keeps_a_face_on_patch_and_drops_jumps_and_grazing_views() {
        let rule = MeshRule::default();
        let centre = [0.0, 0.0, 0.0];
        let patch = [[2.0, 0.0, 0.0], [2.0, 0.02, 0.0], [2.0, 0.0, 0.02]];
        assert!(rule.accepts(centre, patch));
        let jump = [[1.2, 0.0, 0.0], [3.0, 0.02, 0.0], [1.2, 0.0, 0.02]];
        assert!(!rule.accepts(centre, jump));
        // A strip along the sight line: short edges, but seen edge-on.
        let grazing = [[2.0, 0.0, 0.0], [2.1, 0.0, 0.0], [2.0, 0.0005, 0.0]];
        assert!(!rule.accepts(centre, grazing));
        let collinear = [[2.0, 0.0, 0.0], [2.0, 0.01, 0.0], [2.0, 0.02, 0.0]];
        assert!(!rule.accepts(centre, collinear), "no normal, no surface");
    }

    #[test]
    fn cells_split_along_the_shorter_diagonal_and_keep_three_returns() {
        let p = |x: f64, y: f64| Some([2.0, x, y]);
        let points = vec![p(0.0, 0.0), p(1.0, 0.0), p(0.0, 1.0), p(1.0, 1.5)];
        assert_eq!(
            cell_triangles(&points, 2, 0, 0),
            [Some([0, 1, 2]), Some([1, 3, 2])]
        );
        let points = vec![p(0.0, 0.0), p(1.0, 0.0), p(-0.5, 1.0), p(1.0, 1.0)];
        assert_eq!(
            cell_triangles(&points, 2, 0, 0),
            [Some([0, 1, 3]), Some([0, 3, 2])]
        );
        let points = vec![p(0.0, 0.0), None, p(0.0, 1.0), p(1.0, 1.0)];
        assert_eq!(cell_triangles(&points, 2, 0, 0), [Some([0, 3, 2]), None]);
        let points = vec![p(0.0, 0.0), None, None, p(1.0, 1.0)];
        assert_eq!(cell_triangles(&points, 2, 0, 0), [None, None]);
    }

    #[test]
    fn rule_options_out_of_range_are_refused() {
        let bad = MeshRule {
            max_incidence_deg: 120.0,
            ..MeshRule::default()
        };
        assert!(matches!(
            bad.validate(),
            Err(FuseError::Option {
                field: "mesh.max_incidence_deg",
                ..
            })
        ));
    }
}
