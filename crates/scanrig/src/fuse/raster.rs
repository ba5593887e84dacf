//! Triangle rasterisation into a [`ZBuffer`], with perspective-correct depth.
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

use super::depth_map::ZBuffer;

/// A mesh vertex in the image: pixel (u, v) and depth along the optical axis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct ScreenVertex {
    pub pixel: [f64; 2],
    pub depth_m: f64,
}

/// Twice the signed area below which a triangle counts as degenerate, px².
const MIN_DOUBLE_AREA_PX2: f64 = 1e-9;
/// Barycentric slack so pixel centres exactly on an edge are covered despite rounding.
const EDGE_SLACK: f64 = 1e-9;

/// Draws one triangle; returns the pixels it wrote (covered, before the depth test).
pub(crate) fn rasterize_triangle(buffer: &ZBuffer, [a, b, c]: [ScreenVertex; 3]) -> usize {
    let vertices = [a, b, c];
    let usable = |v: &ScreenVertex| {
        v.depth_m.is_finite() && v.depth_m > 0.0 && v.pixel.iter().all(|p| p.is_finite())
    };
    if !vertices.iter().all(usable) {
        return 0;
    }
    let double_area = edge(a.pixel, b.pixel, c.pixel);
    // Written so that a NaN area (from far-off vertices) is refused too.
    let has_area = double_area.abs() > MIN_DOUBLE_AREA_PX2;
    if !has_area {
        return 0;
    }
    let (w, h) = (buffer.width() as f64, buffer.height() as f64);
    let min = |i: usize| a.pixel[i].min(b.pixel[i]).min(c.pixel[i]);
    let max = |i: usize| a.pixel[i].max(b.pixel[i]).max(c.pixel[i]);
    // Clipped in f64 before any cast, so far-off vertices cannot overflow an integer.
    let x0 = min(0).ceil().max(0.0);
    let x1 = max(0).floor().min(w - 1.0);
    let y0 = min(1).ceil().max(0.0);
    let y1 = max(1).floor().min(h - 1.0);
    if x0 > x1 || y0 > y1 {
        return 0;
    }
    let inverse_depth = vertices.map(|v| 1.0 / v.depth_m);
    let inverse_area = 1.0 / double_area;
    // Barycentrics are affine in the pixel: start each row at x0 and step by their x slopes.
    let slope_a = (b.pixel[1] - c.pixel[1]) * inverse_area;
    let slope_b = (c.pixel[1] - a.pixel[1]) * inverse_area;
    let mut written = 0;
    for y in y0 as usize..=y1 as usize {
        let start = [x0, y as f64];
        let mut wa = edge(b.pixel, c.pixel, start) * inverse_area;
        let mut wb = edge(c.pixel, a.pixel, start) * inverse_area;
        for x in x0 as usize..=x1 as usize {
            let wc = 1.0 - wa - wb;
            if wa >= -EDGE_SLACK && wb >= -EDGE_SLACK && wc >= -EDGE_SLACK {
                let inverse = wa * inverse_depth[0] + wb * inverse_depth[1] + wc * inverse_depth[2];
                buffer.write_nearest(x, y, (1.0 / inverse) as f32);
                written += 1;
            }
            wa += slope_a;
            wb += slope_b;
        }
    }
    written
}

/// Twice the signed area of (a, b, p): positive when p is left of a→b.
fn edge(a: [f64; 2], b: [f64; 2], p: [f64; 2]) -> f64 {
    (b[0] - a[0]) * (p[1] - a[1]) - (b[1] - a[1]) * (p[0] - a[0])
}

#[cfg(test)]
mod tests {
    use super::*;

    fn v(u: f64, v: f64, depth_m: f64) -> ScreenVertex {
        ScreenVertex {
            pixel: [u, v],
            depth_m,
        }
    }

    fn draw(triangle: [ScreenVertex; 3]) -> (usize, super::super::DepthMap) {
        let buffer = ZBuffer::new(8, 6).expect("size");
        let n = rasterize_triangle(&buffer, triangle);
        (n, buffer.into_depth_map())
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
        let buffer = ZBuffer::new(8, 6).expect("size");
        rasterize_triangle(
            &buffer,
            [v(0.0, 0.0, 3.0), v(6.0, 0.0, 3.0), v(0.0, 5.0, 3.0)],
        );
        rasterize_triangle(
            &buffer,
            [v(0.0, 0.0, 1.0), v(2.0, 0.0, 1.0), v(0.0, 2.0, 1.0)],
        );
        rasterize_triangle(
            &buffer,
            [v(0.0, 0.0, 5.0), v(7.0, 0.0, 5.0), v(0.0, 5.0, 5.0)],
        );
        let map = buffer.into_depth_map();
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
