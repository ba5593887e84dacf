//! Triangle rasterisation into a z-buffer, a band of rows at a time, with perspective-correct
//! depth.
//!
//! A pixel is covered when its centre (integer coordinates) lies inside the triangle or on
//! its edges; shared edges are drawn twice, which "nearest wins" makes harmless. Each row's
//! covered pixels are found at once: every edge bounds the row's x from one side (a pixel
//! centre is covered when it is on the inner side of all three), so a row is one span, and
//! only the pixels in it are visited — most mesh triangles cover a few pixels of a bounding
//! box twice their size. Under a pinhole, 1/z of a plane is affine in (u, v), so 1/z is
//! interpolated across the span: exact for a planar triangle, where interpolating z itself
//! would bow towards the far vertex. The z-buffer holds 1/z in f32 and keeps the largest,
//! which is the nearest surface; a band is turned into depth once, after all its triangles
//! are drawn, so no pixel of a triangle pays a division, and the span loop is a
//! multiply-add and a maximum the compiler vectorises. f32 keeps 1/z within ~1e-7 of its
//! f64 value, far below the range noise of any laser.
//!
//! Refused without drawing: vertices at or behind the camera (depth ≤ 0 or not finite: the
//! triangle's projection would wrap around), which are no [`ScreenVertex`] at all;
//! degenerate triangles (zero screen area: nothing to cover, and the interpolation would
//! divide by zero); and anything off the image (the bounding box is clipped first, so a
//! huge triangle costs only the pixels it covers).

use std::ops::RangeInclusive;

use super::order::{greater, lesser};
use super::round;

/// A mesh vertex in the image: pixel (u, v) and depth along the optical axis, both finite
/// and the depth positive ([`Self::new`] makes no other), so a triangle of three can be set
/// up without checking them again.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct ScreenVertex {
    pub pixel: [f64; 2],
    pub depth_m: f64,
    /// 1 / `depth_m`, worked out once per return rather than once per triangle using it.
    pub inverse_depth: f64,
}

impl ScreenVertex {
    /// `None` at or behind the camera (depth ≤ 0 or not finite: a triangle's projection
    /// would wrap around) or where the pixel is not finite.
    pub(crate) fn new(pixel: [f64; 2], depth_m: f64) -> Option<Self> {
        let usable =
            depth_m.is_finite() && depth_m > 0.0 && pixel[0].is_finite() && pixel[1].is_finite();
        usable.then(|| ScreenVertex {
            pixel,
            depth_m,
            inverse_depth: 1.0 / depth_m,
        })
    }
}

/// Twice the signed area below which a triangle counts as degenerate, px².
const MIN_DOUBLE_AREA_PX2: f64 = 1e-9;
/// Slack, as a fraction of the triangle's area, so pixel centres exactly on an edge are
/// covered despite rounding (a centre on an edge two triangles share is then drawn by both,
/// never by neither).
const EDGE_SLACK: f64 = 1e-9;

/// A triangle set up for drawing on a canvas: its bounding box clipped to the canvas, its
/// edges as bounds on x per row, and 1/z as an affine function of the pixel. It can be drawn
/// a band of rows at a time ([`Self::draw`]), each row computed exactly as when the whole
/// triangle is drawn at once.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Triangle {
    /// The edges that bound a row's x from below and from above. A triangle's edges that are
    /// not level split two and one, or one and one, between the sides; a missing one is
    /// [`Bound::NONE_BELOW`] or [`Bound::NONE_ABOVE`], so a row takes no branch.
    lows: [Bound; 2],
    highs: [Bound; 2],
    /// A vertex, 1/z there, and 1/z's change per pixel right and down.
    origin: [f64; 2],
    inverse_depth: f64,
    gradient: [f64; 2],
    /// Columns drawn at most, first and last.
    columns: [u32; 2],
    /// Canvas rows it may cover, first and last.
    rows: [u32; 2],
}

/// An edge's bound on the x of a covered pixel centre in row y: `x + slope · (y − from_y)`,
/// measured from the edge's start so that a steep slope loses no precision to cancellation.
#[derive(Debug, Clone, Copy)]
struct Bound {
    x: f64,
    from_y: f64,
    slope: f64,
}

impl Bound {
    const NONE_BELOW: Bound = Bound {
        x: f64::NEG_INFINITY,
        from_y: 0.0,
        slope: 0.0,
    };
    const NONE_ABOVE: Bound = Bound {
        x: f64::INFINITY,
        from_y: 0.0,
        slope: 0.0,
    };

    #[inline]
    fn at(&self, y: f64) -> f64 {
        self.x + self.slope * (y - self.from_y)
    }
}

/// The canvas rows (of `height`) that pixel centres between `v_min` and `v_max` fall on;
/// `None` when there are none. Clipped in f64 before any cast, so far-off vertices cannot
/// overflow an integer.
fn rows_between(v_min: f64, v_max: f64, height: usize) -> Option<RangeInclusive<usize>> {
    let y0 = round::ceil(v_min).max(0.0);
    let y1 = round::floor(v_max).min(height as f64 - 1.0);
    (y0 <= y1).then_some(y0 as usize..=y1 as usize)
}

impl Triangle {
    /// Sets (a, b, c) up for a `width` × `height` canvas; `None` when it would draw nothing:
    /// see the module docs.
    pub(crate) fn new([a, b, c]: [ScreenVertex; 3], width: usize, height: usize) -> Option<Self> {
        let double_area = edge(a.pixel, b.pixel, c.pixel);
        // Written so that a NaN or infinite area (from far-off vertices) is refused too:
        // with a finite area every bound and gradient below is finite.
        let has_area = double_area.abs() > MIN_DOUBLE_AREA_PX2 && double_area.is_finite();
        if !has_area {
            return None;
        }
        // The pixels are finite ([`ScreenVertex::new`]): plain comparisons order them.
        let min = |i: usize| lesser(lesser(a.pixel[i], b.pixel[i]), c.pixel[i]);
        let max = |i: usize| greater(greater(a.pixel[i], b.pixel[i]), c.pixel[i]);
        let x0 = round::ceil(min(0)).max(0.0);
        let x1 = round::floor(max(0)).min(width as f64 - 1.0);
        let rows = rows_between(min(1), max(1), height)?;
        if x0 > x1 {
            return None;
        }
        let [a, b, c] = if double_area > 0.0 {
            [a, b, c]
        } else {
            [a, c, b]
        };
        let double_area = double_area.abs();
        // 1/z = 1/z_a + (1/z_b − 1/z_a)·w_b + (1/z_c − 1/z_a)·w_c, the barycentrics w_b and
        // w_c affine in the pixel.
        let (db, dc) = (
            b.inverse_depth - a.inverse_depth,
            c.inverse_depth - a.inverse_depth,
        );
        let [ab, ac] = [b, c].map(|v| [v.pixel[0] - a.pixel[0], v.pixel[1] - a.pixel[1]]);
        let per_area = 1.0 / double_area;
        let gradient = [
            (db * ac[1] - dc * ab[1]) * per_area,
            (dc * ab[0] - db * ac[0]) * per_area,
        ];
        // Each edge p→q keeps the centres left of it, (q − p) × (centre − p) ≥ −slack: x at
        // most p_x + (dx·(y − p_y) + slack)/dy when the edge runs down the canvas (dy > 0),
        // at least that when it runs up. A level edge keeps every row the bounding box
        // does, which is the side of it the triangle is on.
        let slack = EDGE_SLACK * double_area;
        let (mut lows, mut highs) = ([Bound::NONE_BELOW; 2], [Bound::NONE_ABOVE; 2]);
        let (mut n_low, mut n_high) = (0, 0);
        let pixels = [a.pixel, b.pixel, c.pixel];
        for k in 0..3 {
            let (p, q) = (pixels[k], pixels[(k + 1) % 3]);
            let (dx, dy) = (q[0] - p[0], q[1] - p[1]);
            let per_dy = 1.0 / dy;
            let bound = Bound {
                x: p[0] + slack * per_dy,
                from_y: p[1],
                slope: dx * per_dy,
            };
            if dy > 0.0 {
                highs[n_high.min(1)] = bound;
                n_high += 1;
            } else if dy < 0.0 {
                lows[n_low.min(1)] = bound;
                n_low += 1;
            }
        }
        Some(Triangle {
            lows,
            highs,
            origin: a.pixel,
            inverse_depth: a.inverse_depth,
            gradient,
            columns: [x0 as u32, x1 as u32],
            rows: [*rows.start() as u32, *rows.end() as u32],
        })
    }

    /// The canvas rows it may cover, first and last.
    pub(crate) fn canvas_rows(&self) -> (usize, usize) {
        (self.rows[0] as usize, self.rows[1] as usize)
    }

    /// Whether it may cover a canvas row from `first` to `last`.
    pub(crate) fn reaches(&self, first: usize, last: usize) -> bool {
        let (top, bottom) = self.canvas_rows();
        top <= last && bottom >= first
    }

    /// The columns of canvas row `y` whose centres it covers, if any.
    ///
    /// The bounds are finite (the vertices are, and a bounding edge is not level), so plain
    /// comparisons order them, and the span, clipped to the columns, is within the canvas
    /// before it is converted: no NaN or overflow to handle, one instruction each.
    #[inline]
    fn span(&self, y: f64) -> Option<(usize, usize)> {
        let [first, last] = self.columns.map(f64::from);
        let low = greater(greater(first, self.lows[0].at(y)), self.lows[1].at(y));
        let high = lesser(lesser(last, self.highs[0].at(y)), self.highs[1].at(y));
        if low > high {
            return None;
        }
        // 0 ≤ first ≤ low ≤ high ≤ last < 2³²: truncation is the floor.
        let (below, end) = (low as u32, high as u32);
        let start = if f64::from(below) < low {
            below + 1
        } else {
            below
        };
        (start <= end).then_some((start as usize, end as usize))
    }

    /// Draws the triangle's rows that fall in `band`, keeping the largest 1/z (the nearest
    /// surface) per cell. A cell no triangle covers keeps the 0 it starts with
    /// ([`inverse_depths_to_depths`] turns the band into depths).
    pub(crate) fn draw(&self, band: &mut BandCells) {
        let (width, first_row) = (band.width, band.first_row);
        let (top, bottom) = self.canvas_rows();
        let top = top.max(first_row);
        let Some(last_row) = (first_row + band.rows).checked_sub(1) else {
            return;
        };
        let bottom = bottom.min(last_row);
        let [ax, ay] = self.origin;
        let [gx, gy] = self.gradient;
        let step = gx as f32;
        for y in top..=bottom {
            let Some((start, end)) = self.span(y as f64) else {
                continue;
            };
            let at_start =
                (self.inverse_depth + gx * (start as f64 - ax) + gy * (y as f64 - ay)) as f32;
            let row = (y - first_row) * width;
            let cells = &mut band.cells[row + start..=row + end];
            // Indexed by an i32 so the loop vectorises (its conversion to f32 is one
            // instruction; a span is at most a canvas row wide). The cells hold no NaN, so
            // a plain comparison keeps the larger.
            for (k, cell) in (0i32..).zip(cells.iter_mut()) {
                let inverse_depth = at_start + step * k as f32;
                if inverse_depth > *cell {
                    *cell = inverse_depth;
                }
            }
        }
    }
}

/// `rows` rows of a canvas `width` cells wide from `first_row` on, row-major, for
/// [`Triangle::draw`]: 1/z, 0 where nothing is drawn yet.
pub(crate) struct BandCells<'a> {
    cells: &'a mut [f32],
    width: usize,
    first_row: usize,
    rows: usize,
}

impl<'a> BandCells<'a> {
    /// The rows of `cells` (whole rows of `width`) as canvas rows from `first_row` on.
    pub(crate) fn new(cells: &'a mut [f32], width: usize, first_row: usize) -> Self {
        let rows = cells.len().checked_div(width).unwrap_or(0);
        BandCells {
            cells,
            width,
            first_row,
            rows,
        }
    }
}

/// Turns a band drawn by [`Triangle::draw`] from 1/z into depth, metres; +∞ where nothing
/// was drawn (or 1/z is not a positive number).
pub(crate) fn inverse_depths_to_depths(cells: &mut [f32]) {
    for cell in cells {
        *cell = if *cell > 0.0 {
            1.0 / *cell
        } else {
            f32::INFINITY
        };
    }
}

/// Twice the signed area of (a, b, p): positive when p is left of a→b.
fn edge(a: [f64; 2], b: [f64; 2], p: [f64; 2]) -> f64 {
    (b[0] - a[0]) * (p[1] - a[1]) - (b[1] - a[1]) * (p[0] - a[0])
}

#[cfg(test)]
mod tests {
    use super::*;

    fn v(u: f64, v: f64, depth_m: f64) -> ScreenVertex {
        ScreenVertex::new([u, v], depth_m).expect("a usable vertex")
    }

    use super::super::DepthMap;
    use super::super::depth_map::known_or_nan;

    const W: usize = 8;
    const H: usize = 6;

    /// Draws `triangle` whole into `cells` (an 8×6 z-buffer).
    fn draw_into(cells: &mut [f32], triangle: [ScreenVertex; 3]) {
        if let Some(t) = Triangle::new(triangle, W, H) {
            t.draw(&mut BandCells::new(cells, W, 0));
        }
    }

    fn depth_map(mut cells: Vec<f32>) -> DepthMap {
        inverse_depths_to_depths(&mut cells);
        DepthMap {
            width: W as u32,
            height: H as u32,
            depth_m: cells.into_iter().map(known_or_nan).collect(),
        }
    }

    /// The pixels `triangle` covers on an empty 8×6 z-buffer, and the depth map it leaves.
    fn draw(triangle: [ScreenVertex; 3]) -> (usize, DepthMap) {
        let mut cells = vec![0.0; W * H];
        draw_into(&mut cells, triangle);
        let map = depth_map(cells);
        (map.known_pixels(), map)
    }

    #[test]
    fn drawing_in_bands_covers_what_drawing_whole_does() {
        let t = [v(0.3, 0.2, 2.0), v(7.6, 1.1, 3.0), v(2.2, 5.8, 4.0)];
        let (_, whole) = draw(t);
        let mut banded = vec![0.0; W * H];
        let triangle = Triangle::new(t, W, H).expect("draws");
        for (band, cells) in banded.chunks_mut(2 * W).enumerate() {
            triangle.draw(&mut BandCells::new(cells, W, 2 * band));
        }
        let bits = |map: DepthMap| map.depth_m.iter().map(|d| d.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(depth_map(banded)), bits(whole));
    }

    #[test]
    fn a_triangle_covers_the_centres_inside_it_in_either_winding() {
        let t = [v(0.0, 0.0, 2.0), v(4.0, 0.0, 2.0), v(0.0, 4.0, 2.0)];
        let (n, map) = draw(t);
        assert_eq!(n, 15, "the 5+4+3+2+1 centres with x + y ≤ 4");
        assert_eq!(map.get(2, 2), Some(2.0));
        assert_eq!(map.get(3, 2), None);
        let (n_reversed, _) = draw([t[0], t[2], t[1]]);
        assert_eq!(n_reversed, n);
    }

    #[test]
    fn depth_is_perspective_correct() {
        // A plane whose 1/z is affine: 1/z = 0.5 at u = 0 and 0.25 at u = 4, so the pixel
        // at u = 2 lies at 1/z = 0.375 (z = 2.667), not at the mean z = 3.
        let (_, map) = draw([v(0.0, 0.0, 2.0), v(4.0, 0.0, 4.0), v(0.0, 4.0, 2.0)]);
        let z = map.get(2, 0).expect("covered");
        assert!((z - 1.0 / 0.375).abs() < 1e-5, "{z}");
    }

    #[test]
    fn the_nearer_of_two_overlapping_triangles_wins() {
        let mut buffer = vec![0.0; W * H];
        draw_into(
            &mut buffer,
            [v(0.0, 0.0, 3.0), v(6.0, 0.0, 3.0), v(0.0, 5.0, 3.0)],
        );
        draw_into(
            &mut buffer,
            [v(0.0, 0.0, 1.0), v(2.0, 0.0, 1.0), v(0.0, 2.0, 1.0)],
        );
        draw_into(
            &mut buffer,
            [v(0.0, 0.0, 5.0), v(7.0, 0.0, 5.0), v(0.0, 5.0, 5.0)],
        );
        let map = depth_map(buffer);
        assert_eq!(map.get(1, 1), Some(1.0));
        assert_eq!(map.get(3, 1), Some(3.0));
        assert_eq!(map.get(7, 0), Some(5.0));
    }

    #[test]
    fn degenerate_triangles_draw_nothing() {
        assert_eq!(
            draw([v(1.0, 1.0, 2.0), v(3.0, 3.0, 2.0), v(5.0, 5.0, 2.0)]).0,
            0
        );
        assert_eq!(
            draw([v(1.0, 1.0, 2.0), v(1.0, 1.0, 2.0), v(1.0, 1.0, 2.0)]).0,
            0
        );
        assert_eq!(ScreenVertex::new([f64::NAN, 1.0], 2.0), None);
        assert_eq!(ScreenVertex::new([1.0, f64::INFINITY], 2.0), None);
    }

    #[test]
    fn triangles_off_the_image_or_behind_the_camera_draw_nothing() {
        assert_eq!(
            draw([v(-9.0, -9.0, 2.0), v(-1.0, -9.0, 2.0), v(-9.0, -1.0, 2.0)]).0,
            0
        );
        assert_eq!(
            draw([v(20.0, 0.0, 2.0), v(30.0, 0.0, 2.0), v(20.0, 5.0, 2.0)]).0,
            0
        );
        for depth_m in [-2.0, 0.0, f64::INFINITY, f64::NAN] {
            assert_eq!(ScreenVertex::new([0.0, 0.0], depth_m), None, "{depth_m}");
        }
    }

    #[test]
    fn a_triangle_too_far_off_for_its_area_to_be_a_number_draws_nothing() {
        assert_eq!(
            draw([v(-1e200, 0.0, 2.0), v(1e200, 0.0, 2.0), v(0.0, 1e200, 2.0)]).0,
            0
        );
    }

    proptest::proptest! {
        /// Every pixel centre inside the triangle by more than rounding is covered, and none
        /// outside it by more than rounding, whichever vertex is in the middle.
        #[test]
        fn covers_the_centres_inside_its_three_edges(
            corners in proptest::array::uniform3((-2.0f64..10.0, -2.0f64..8.0)),
        ) {
            let t = corners.map(|(u, y)| v(u, y, 2.0));
            let (_, map) = draw(t);
            let pixels = t.map(|c| c.pixel);
            let area = edge(pixels[0], pixels[1], pixels[2]);
            proptest::prop_assume!(area.abs() > 1e-3);
            for y in 0..H {
                for x in 0..W {
                    let centre = [x as f64, y as f64];
                    let sides: Vec<f64> = (0..3)
                        .map(|k| edge(pixels[k], pixels[(k + 1) % 3], centre) * area.signum())
                        .collect();
                    if sides.iter().any(|s| s.abs() < 1e-6) {
                        continue;
                    }
                    let inside = sides.iter().all(|&s| s > 0.0);
                    let covered = map.get(x as u32, y as u32).is_some();
                    proptest::prop_assert_eq!(covered, inside, "({}, {})", x, y);
                }
            }
        }
    }

    #[test]
    fn a_huge_triangle_is_clipped_to_the_image() {
        let (n, map) = draw([v(-1e12, -1e12, 2.0), v(1e12, -1e12, 2.0), v(0.0, 1e12, 2.0)]);
        assert_eq!(n, 48);
        assert_eq!(map.get(0, 0), Some(2.0));
    }
}
