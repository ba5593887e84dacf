//! Triangle rasterisation into a z-buffer, a band of rows at a time, with perspective-correct
//! depth.
//!
//! A pixel is covered when its centre (integer coordinates) lies inside the triangle or on
//! its edges; shared edges are drawn twice, which "nearest wins" makes harmless. Under a
//! pinhole, 1/z of a plane is affine in (u, v), so 1/z is interpolated with screen-space
//! barycentrics and inverted per pixel: exact for a planar triangle, where interpolating z
//! itself would bow towards the far vertex.
//!
//! Refused without drawing: degenerate triangles (zero screen area: nothing to cover, and
//! barycentrics would divide by zero), vertices at or behind the camera (depth ≤ 0 or not
//! finite: the triangle's projection would wrap around), and anything off the image (the
//! bounding box is clipped first, so a huge triangle costs only the pixels it covers).

use std::ops::RangeInclusive;

use super::round;

/// A mesh vertex in the image: pixel (u, v) and depth along the optical axis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct ScreenVertex {
    pub pixel: [f64; 2],
    pub depth_m: f64,
    /// 1 / `depth_m`, worked out once per return rather than once per triangle using it.
    pub inverse_depth: f64,
}

impl ScreenVertex {
    pub(crate) fn new(pixel: [f64; 2], depth_m: f64) -> Self {
        ScreenVertex {
            pixel,
            depth_m,
            inverse_depth: 1.0 / depth_m,
        }
    }
}

/// Twice the signed area below which a triangle counts as degenerate, px².
const MIN_DOUBLE_AREA_PX2: f64 = 1e-9;
/// Barycentric slack so pixel centres exactly on an edge are covered despite rounding.
const EDGE_SLACK: f64 = 1e-9;

/// A triangle set up for drawing on a canvas: its bounding box clipped to the canvas and
/// what each covered row needs. It can be drawn a band of rows at a time ([`Self::draw`]),
/// each row computed exactly as when the whole triangle is drawn at once.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Triangle {
    pixels: [[f64; 2]; 3],
    inverse_depth: [f64; 3],
    inverse_area: f64,
    /// How the barycentrics of a and b change per pixel to the right.
    slopes: [f64; 2],
    /// Columns drawn, as f64 (each row starts its barycentrics at `x0`).
    x0: f64,
    x1: f64,
    /// Canvas rows it may cover, first and last.
    rows: [usize; 2],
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
        let vertices = [a, b, c];
        let usable = |v: &ScreenVertex| {
            v.depth_m.is_finite() && v.depth_m > 0.0 && v.pixel.iter().all(|p| p.is_finite())
        };
        if !vertices.iter().all(usable) {
            return None;
        }
        let double_area = edge(a.pixel, b.pixel, c.pixel);
        // Written so that a NaN area (from far-off vertices) is refused too.
        let has_area = double_area.abs() > MIN_DOUBLE_AREA_PX2;
        if !has_area {
            return None;
        }
        let min = |i: usize| a.pixel[i].min(b.pixel[i]).min(c.pixel[i]);
        let max = |i: usize| a.pixel[i].max(b.pixel[i]).max(c.pixel[i]);
        let x0 = round::ceil(min(0)).max(0.0);
        let x1 = round::floor(max(0)).min(width as f64 - 1.0);
        let rows = rows_between(min(1), max(1), height)?;
        if x0 > x1 {
            return None;
        }
        let inverse_area = 1.0 / double_area;
        Some(Triangle {
            pixels: [a.pixel, b.pixel, c.pixel],
            inverse_depth: vertices.map(|v| v.inverse_depth),
            inverse_area,
            // Barycentrics are affine in the pixel: each row starts at x0 and steps by these.
            slopes: [
                (b.pixel[1] - c.pixel[1]) * inverse_area,
                (c.pixel[1] - a.pixel[1]) * inverse_area,
            ],
            x0,
            x1,
            rows: [*rows.start(), *rows.end()],
        })
    }

    /// The canvas rows it may cover, first and last.
    pub(crate) fn canvas_rows(&self) -> (usize, usize) {
        (self.rows[0], self.rows[1])
    }

    /// Whether it may cover a canvas row from `first` to `last`.
    pub(crate) fn reaches(&self, first: usize, last: usize) -> bool {
        self.rows[0] <= last && self.rows[1] >= first
    }

    /// Draws the triangle's rows that fall in `band` — whole canvas rows of `width` cells,
    /// the first being canvas row `first_row` — keeping the nearest depth per cell. Returns
    /// the pixels covered (before the depth test).
    pub(crate) fn draw(&self, band: &mut [f32], width: usize, first_row: usize) -> usize {
        let band_rows = band.len() / width.max(1);
        let top = self.rows[0].max(first_row);
        let bottom = self.rows[1].min((first_row + band_rows).saturating_sub(1));
        let [a, b, c] = self.pixels;
        let [slope_a, slope_b] = self.slopes;
        let [ia, ib, ic] = self.inverse_depth;
        let columns = self.x0 as usize..=self.x1 as usize;
        let mut written = 0;
        for y in top..=bottom {
            let start = [self.x0, y as f64];
            let mut wa = edge(b, c, start) * self.inverse_area;
            let mut wb = edge(c, a, start) * self.inverse_area;
            let row = (y - first_row) * width;
            for cell in &mut band[row + columns.start()..=row + columns.end()] {
                let wc = 1.0 - wa - wb;
                if wa >= -EDGE_SLACK && wb >= -EDGE_SLACK && wc >= -EDGE_SLACK {
                    let depth = (1.0 / (wa * ia + wb * ib + wc * ic)) as f32;
                    if depth.is_finite() && depth > 0.0 {
                        *cell = cell.min(depth);
                    }
                    written += 1;
                }
                wa += slope_a;
                wb += slope_b;
            }
        }
        written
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
        ScreenVertex::new([u, v], depth_m)
    }

    use super::super::DepthMap;
    use super::super::depth_map::known_or_nan;

    const W: usize = 8;
    const H: usize = 6;

    /// Draws `triangle` whole into `cells` (an 8×6 z-buffer); the pixels it covered.
    fn draw_into(cells: &mut [f32], triangle: [ScreenVertex; 3]) -> usize {
        Triangle::new(triangle, W, H).map_or(0, |t| t.draw(cells, W, 0))
    }

    fn depth_map(cells: Vec<f32>) -> DepthMap {
        DepthMap {
            width: W as u32,
            height: H as u32,
            depth_m: cells.into_iter().map(known_or_nan).collect(),
        }
    }

    fn draw(triangle: [ScreenVertex; 3]) -> (usize, DepthMap) {
        let mut cells = vec![f32::INFINITY; W * H];
        let n = draw_into(&mut cells, triangle);
        (n, depth_map(cells))
    }

    #[test]
    fn drawing_in_bands_covers_what_drawing_whole_does() {
        let t = [v(0.3, 0.2, 2.0), v(7.6, 1.1, 3.0), v(2.2, 5.8, 4.0)];
        let (n, whole) = draw(t);
        let mut banded = vec![f32::INFINITY; W * H];
        let triangle = Triangle::new(t, W, H).expect("draws");
        let m: usize = banded
            .chunks_mut(2 * W)
            .enumerate()
            .map(|(band, cells)| triangle.draw(cells, W, 2 * band))
            .sum();
        assert_eq!(m, n);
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
        let mut buffer = vec![f32::INFINITY; W * H];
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
        assert_eq!(
            draw([v(f64::NAN, 1.0, 2.0), v(3.0, 1.0, 2.0), v(1.0, 5.0, 2.0)]).0,
            0
        );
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
        assert_eq!(
            draw([v(0.0, 0.0, -2.0), v(4.0, 0.0, 2.0), v(0.0, 4.0, 2.0)]).0,
            0
        );
        assert_eq!(
            draw([v(0.0, 0.0, 0.0), v(4.0, 0.0, 2.0), v(0.0, 4.0, 2.0)]).0,
            0
        );
        assert_eq!(
            draw([
                v(0.0, 0.0, f64::INFINITY),
                v(4.0, 0.0, 2.0),
                v(0.0, 4.0, 2.0)
            ])
            .0,
            0
        );
    }

    #[test]
    fn a_huge_triangle_is_clipped_to_the_image() {
        let (n, map) = draw([v(-1e12, -1e12, 2.0), v(1e12, -1e12, 2.0), v(0.0, 1e12, 2.0)]);
        assert_eq!(n, 48);
        assert_eq!(map.known_pixels(), 48);
    }
}
