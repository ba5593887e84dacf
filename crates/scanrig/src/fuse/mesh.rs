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
use super::canvas::Canvas;
use super::cells::{ProjectedSweep, Vertex};
use super::depth_map::{DepthMap, pixel_count};
use super::lengths::{not_longer, squared_distance, within};
use super::order::{greater, lesser};
use super::projector::Projector;
use super::raster::{ScreenVertex, Triangle};
use super::round;
use scanrig_core::geometry::{Vec3, vec3};
use scanrig_sweep::OrganizedSweep;

/// When a mesh triangle spans a discontinuity: see the module docs.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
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

    /// The rule with its cosine worked out once, seen from `centre`.
    fn prepare(&self, centre: Vec3) -> PreparedRule {
        PreparedRule {
            max_edge_fraction: self.max_edge_fraction,
            min_cos_squared: self.max_incidence_deg.to_radians().cos().powi(2),
            centre,
        }
    }
}

/// A [`MeshRule`] ready to test triangles seen from `centre`.
#[derive(Debug, Clone, Copy)]
struct PreparedRule {
    max_edge_fraction: f64,
    /// cos²(max_incidence_deg), positive as the angle is at most 90°.
    min_cos_squared: f64,
    centre: Vec3,
}

impl PreparedRule {
    /// Whether the triangle (a, b, c) lies on one surface as seen from the centre.
    fn accepts(&self, [a, b, c]: [&Vertex; 3]) -> bool {
        // The cells hold finite points only, so their ranges and squared lengths are numbers
        // that plain comparisons order.
        let nearest = lesser(lesser(a.range_m, b.range_m), c.range_m);
        let (a, b, c) = (a.point, b.point, c.point);
        // The longest edge by its square: the root is monotonic, so the root of the longest
        // square is the longest length to the bit.
        let longest_squared = greater(
            greater(squared_distance(a, b), squared_distance(b, c)),
            squared_distance(c, a),
        );
        let short_enough = within(longest_squared, self.max_edge_fraction * nearest);
        if !short_enough {
            return false;
        }
        let normal = vec3::cross(vec3::sub(b, a), vec3::sub(c, a));
        let centroid = vec3::scale(vec3::add(vec3::add(a, b), c), 1.0 / 3.0);
        let sight = vec3::sub(centroid, self.centre);
        // |cos| ≥ min_cos by squares (min_cos > 0): no roots, no division. A zero normal
        // (collinear corners) has no bound to pass, and NaN passes nothing.
        let dot = vec3::dot(normal, sight);
        let bound = self.min_cos_squared * vec3::dot(normal, normal) * vec3::dot(sight, sight);
        bound > 0.0 && dot * dot >= bound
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

/// The triangles a cell can be split into, as its corners — 0: (r, c), 1: (r, c+1), 2:
/// (r+1, c), 3: (r+1, c+1) — in drawing order.
const SHAPES: [[usize; 3]; 4] = [[0, 1, 3], [0, 3, 2], [0, 1, 2], [1, 3, 2]];

/// The meshed sweep: the triangles that are drawn — on the canvas and accepted by the
/// rule — each set up for drawing once, grouped by grid row with the canvas rows each row
/// reaches, so a band of the canvas ([`super::canvas`]) finds its triangles without
/// looking at the others, and neither the rule nor a triangle's set-up is repeated however
/// many bands a triangle spans.
#[derive(Default)]
pub(crate) struct Mesh {
    rows: Vec<RowTriangles>,
}

impl Mesh {
    /// Meshes `sweep` for `canvas` (grid rows in parallel), whose pixel (u, v) is the
    /// image's (u + margin, v + margin), reusing this mesh's buffers.
    pub(crate) fn fill(
        &mut self,
        sweep: &ProjectedSweep,
        projector: &Projector,
        rule: &MeshRule,
        canvas: &Canvas,
    ) {
        let size = [canvas.width, canvas.height];
        let shift = canvas.margin as f64;
        let rule = rule.prepare(projector.centre_in_rig_m());
        self.rows
            .resize_with(sweep.rows.saturating_sub(1), RowTriangles::default);
        self.rows
            .par_iter_mut()
            .enumerate()
            .with_min_len(GRID_ROWS_PER_JOB)
            .for_each(|(r, row)| accept_row(sweep, r, &rule, shift, size, row));
    }

    /// The triangles that may cover a canvas row from `first` to `last`, in drawing order.
    pub(crate) fn reaching(&self, first: usize, last: usize) -> impl Iterator<Item = &Triangle> {
        self.rows
            .iter()
            .filter(move |row| {
                row.reach
                    .is_some_and(|(top, bottom)| top <= last && bottom >= first)
            })
            .flat_map(|row| &row.triangles)
            .filter(move |triangle| triangle.reaches(first, last))
    }
}

/// Grid rows per rayon job when a pass works row by row: ~8 rows of ~680 cells outweigh a
/// job's scheduling, and an 80-row sweep still makes ten jobs for two threads to share.
pub(crate) const GRID_ROWS_PER_JOB: usize = 8;

/// The triangles of one grid row that are drawn, set up for the canvas, and the canvas rows
/// they reach (first, last).
#[derive(Default)]
struct RowTriangles {
    triangles: Vec<Triangle>,
    reach: Option<(usize, usize)>,
}

/// Sets up for drawing, into `row`, the triangles of grid row `r` that lie on the canvas
/// and pass the rule, on a canvas whose pixel (u, v) is the image's (u − shift, v − shift).
fn accept_row(
    sweep: &ProjectedSweep,
    r: usize,
    rule: &PreparedRule,
    shift: f64,
    [canvas_w, canvas_h]: [usize; 2],
    row: &mut RowTriangles,
) {
    let (width_px, height_px) = (canvas_w as f64, canvas_h as f64);
    let RowTriangles { triangles, reach } = row;
    triangles.clear();
    *reach = None;
    let shifted = |v: ScreenVertex| ScreenVertex {
        pixel: [v.pixel[0] + shift, v.pixel[1] + shift],
        ..v
    };
    for c in 0..sweep.width.saturating_sub(1) {
        let corners = corner_indices(sweep.width, r, c).map(|i| sweep.at(i));
        // Off-canvas cells are common (the URG sees 240°): skip them before the rule's
        // square roots. A triangle is on the canvas only if its cell's pixels are. Screen
        // pixels are never NaN (finite points ahead of the camera), so plain comparisons
        // order them.
        let mut low = [f64::INFINITY; 2];
        let mut high = [f64::NEG_INFINITY; 2];
        for screen in corners.iter().flatten().filter_map(|v| v.screen) {
            for axis in 0..2 {
                low[axis] = lesser(low[axis], screen.pixel[axis]);
                high[axis] = greater(high[axis], screen.pixel[axis]);
            }
        }
        let cell_on_canvas =
            |axis: usize, size: f64| high[axis] + shift >= -0.5 && low[axis] + shift <= size - 0.5;
        if !(cell_on_canvas(0, width_px) && cell_on_canvas(1, height_px)) {
            continue;
        }
        for &k in cell_shapes(corners) {
            let [a, b, c] = SHAPES[k].map(|i| corners[i]);
            let (Some(va), Some(vb), Some(vc)) = (a, b, c) else {
                continue;
            };
            let (Some(sa), Some(sb), Some(sc)) = (va.screen, vb.screen, vc.screen) else {
                continue;
            };
            // Set up first: that refuses a triangle covering no pixel centre of the canvas,
            // so the rule is only asked of triangles that would be drawn.
            let Some(triangle) = Triangle::new([sa, sb, sc].map(shifted), canvas_w, canvas_h)
            else {
                continue;
            };
            if !rule.accepts([va, vb, vc]) {
                continue;
            }
            let (top, bottom) = triangle.canvas_rows();
            *reach = Some(reach.map_or((top, bottom), |(t, b)| (t.min(top), b.max(bottom))));
            triangles.push(triangle);
        }
    }
}

/// The sweep indices of grid cell (r, c)'s corners, in [`SHAPES`]' numbering.
fn corner_indices(width: usize, r: usize, c: usize) -> [usize; 4] {
    [
        r * width + c,
        r * width + c + 1,
        (r + 1) * width + c,
        (r + 1) * width + c + 1,
    ]
}

/// The (up to two) triangles of a cell with these corners, as indices into [`SHAPES`]: a
/// full cell is split along its shorter 3D diagonal, a cell missing one return keeps the
/// triangle of the other three.
fn cell_shapes(corners: [Option<&Vertex>; 4]) -> &'static [usize] {
    match corners.map(|v| v.map(|v| v.point)) {
        [Some(p00), Some(p01), Some(p10), Some(p11)] => {
            if not_longer(squared_distance(p00, p11), squared_distance(p01, p10)) {
                &[0, 1]
            } else {
                &[2, 3]
            }
        }
        [None, Some(_), Some(_), Some(_)] => &[3],
        [Some(_), None, Some(_), Some(_)] => &[1],
        [Some(_), Some(_), None, Some(_)] => &[0],
        [Some(_), Some(_), Some(_), None] => &[2],
        _ => &[],
    }
}

/// The sparse depth map: every return at its rounded pixel, nearest wins. Filled with NaN,
/// which `f32::min` treats as missing, so the nearest depth needs no second pass.
pub(crate) fn sparse_depth(
    sweep: &ProjectedSweep,
    projector: &Projector,
) -> Result<DepthMap, FuseError> {
    let (width, height) = (projector.width(), projector.height());
    let mut depth_m = vec![f32::NAN; pixel_count(width, height)?];
    let w = width as usize;
    for v in sweep.cells.iter().flatten().filter_map(|v| v.screen) {
        let depth = v.depth_m as f32;
        // Only positive finite depths are depths.
        if projector.contains_pixel(v.pixel) && depth.is_finite() && depth > 0.0 {
            let [u, row] = v.pixel.map(|p| round::round(p).max(0.0) as usize);
            if let Some(cell) = depth_m.get_mut(row * w + u) {
                *cell = cell.min(depth);
            }
        }
    }
    Ok(DepthMap {
        width,
        height,
        depth_m,
    })
}

/// Largest silhouette guard radius [`guard_radius_px`] returns, px.
pub(crate) const MAX_SPACING_PX: u32 = 16;

/// The silhouette guard's radius: how far apart neighbouring returns on one surface land in
/// the image, rounded up — the 90th percentile of the pixel distance between grid
/// neighbours (along a scan and across scans) on the image whose 3D gap passes the edge
/// rule, clamped to 1 … [`MAX_SPACING_PX`]; 1 px when there are none. The laser's angular
/// spacing, seen from a camera close beside it, makes this nearly independent of range.
///
/// Only the percentile's ceiling matters, so the distances are counted by their ceiling
/// (17 bins, rows in parallel) instead of sorted: the k-th smallest distance's ceiling is
/// the bin where the running count passes k.
pub(crate) fn guard_radius_px(
    sweep: &ProjectedSweep,
    projector: &Projector,
    rule: &MeshRule,
) -> u32 {
    const BINS: usize = MAX_SPACING_PX as usize + 2;
    let (rows, width) = (sweep.rows, sweep.width);
    let histogram = (0..rows)
        .into_par_iter()
        .with_min_len(GRID_ROWS_PER_JOB)
        .map(|r| {
            let mut bins = [0usize; BINS];
            let row = &sweep.cells[r * width..(r + 1) * width];
            let below = sweep.cells.get((r + 1) * width..(r + 2) * width);
            for (c, cell) in row.iter().enumerate() {
                let Some(a) = on_image(cell, projector) else {
                    continue;
                };
                let neighbours = [row.get(c + 1), below.and_then(|b| b.get(c))];
                for b in neighbours.into_iter().flatten() {
                    let ceiling = on_image(b, projector).and_then(|b| gap_ceiling_px(a, b, rule));
                    if let Some(ceiling) = ceiling {
                        bins[ceiling.min(BINS - 1)] += 1;
                    }
                }
            }
            bins
        })
        .reduce(
            || [0; BINS],
            |mut a, b| {
                a.iter_mut().zip(b).for_each(|(a, b)| *a += b);
                a
            },
        );
    let n: usize = histogram.iter().sum();
    if n == 0 {
        return 1;
    }
    let k = (n * 9 / 10).min(n - 1);
    let mut below = 0;
    let ceiling = histogram
        .iter()
        .position(|&count| {
            below += count;
            below > k
        })
        .unwrap_or(BINS - 1);
    (ceiling as u32).clamp(1, MAX_SPACING_PX)
}

/// The ceiling of the pixel distance between two returns on the image (as f32, `hypot`'s)
/// when their 3D gap passes the edge rule.
///
/// `hypot` is a libm call; the plain square root differs from it by an ulp or two, which
/// can change the ceiling only within a hair of an integer: there `hypot` decides.
fn gap_ceiling_px(
    (a, va): (&Vertex, ScreenVertex),
    (b, vb): (&Vertex, ScreenVertex),
    rule: &MeshRule,
) -> Option<usize> {
    let near = a.range_m.min(b.range_m);
    // A NaN length is refused too.
    let one_surface = within(
        squared_distance(a.point, b.point),
        rule.max_edge_fraction * near,
    );
    if !one_surface {
        return None;
    }
    let du = va.pixel[0] - vb.pixel[0];
    let dv = va.pixel[1] - vb.pixel[1];
    let root = (du * du + dv * dv).sqrt();
    let clear_of_integers = (root - round::round(root)).abs() > 1e-6 * root.max(1.0);
    let gap = if clear_of_integers {
        root
    } else {
        f64::from(du.hypot(dv) as f32)
    };
    Some(round::ceil(gap) as usize)
}

/// A cell's return and its pixel, when it has one on the image.
fn on_image<'a>(
    cell: &'a Option<Vertex>,
    projector: &Projector,
) -> Option<(&'a Vertex, ScreenVertex)> {
    let vertex = cell.as_ref()?;
    let screen = vertex.screen?;
    projector
        .contains_pixel(screen.pixel)
        .then_some((vertex, screen))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A vertex at `point` seen from the origin, with no screen position.
    fn vertex(point: Vec3) -> Vertex {
        Vertex {
            point,
            range_m: vec3::norm(point),
            screen: None,
        }
    }

    fn accepts(points: [Vec3; 3]) -> bool {
        let rule = MeshRule::default().prepare([0.0; 3]);
        let [a, b, c] = points.map(vertex);
        rule.accepts([&a, &b, &c])
    }

    #[test]
    fn the_rule_keeps_a_face_on_patch_and_drops_jumps_and_grazing_views() {
        assert!(accepts([
            [2.0, 0.0, 0.0],
            [2.0, 0.02, 0.0],
            [2.0, 0.0, 0.02]
        ]));
        assert!(!accepts([
            [1.2, 0.0, 0.0],
            [3.0, 0.02, 0.0],
            [1.2, 0.0, 0.02]
        ]));
        // A strip along the sight line: short edges, but seen edge-on.
        assert!(!accepts([
            [2.0, 0.0, 0.0],
            [2.1, 0.0, 0.0],
            [2.0, 0.0005, 0.0]
        ]));
        let collinear = [[2.0, 0.0, 0.0], [2.0, 0.01, 0.0], [2.0, 0.02, 0.0]];
        assert!(!accepts(collinear), "no normal, no surface");
    }

    #[test]
    fn cells_split_along_the_shorter_diagonal_and_keep_three_returns() {
        let p = |x: f64, y: f64| Some(vertex([2.0, x, y]));
        let split = |corners: [Option<Vertex>; 4]| {
            let shapes = cell_shapes(corners.each_ref().map(Option::as_ref));
            shapes.iter().map(|&k| SHAPES[k]).collect::<Vec<_>>()
        };
        assert_eq!(
            split([p(0.0, 0.0), p(1.0, 0.0), p(0.0, 1.0), p(1.0, 1.5)]),
            [[0, 1, 2], [1, 3, 2]]
        );
        assert_eq!(
            split([p(0.0, 0.0), p(1.0, 0.0), p(-0.5, 1.0), p(1.0, 1.0)]),
            [[0, 1, 3], [0, 3, 2]]
        );
        assert_eq!(
            split([p(0.0, 0.0), None, p(0.0, 1.0), p(1.0, 1.0)]),
            [[0, 3, 2]]
        );
        assert!(split([p(0.0, 0.0), None, None, p(1.0, 1.0)]).is_empty());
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
