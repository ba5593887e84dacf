//! A picture of a sweep's points: a perspective view from behind and above the rig, each
//! point splatted with its fused colour (height-shaded grey where the camera gave none),
//! nearer points hiding farther ones.

use image::{Rgb, RgbImage};

use scanrig::export::NO_COLOUR;

/// Size of the rendered view, pixels.
pub const WIDTH: u32 = 640;
pub const HEIGHT: u32 = 480;
/// Where the virtual eye sits relative to the points' median (rig frame: x forward, y left,
/// z up), m: behind, to the right and above, so the scene's depth shows.
const EYE_OFFSET_M: [f32; 3] = [-2.2, -1.2, 1.4];
const BACKGROUND: Rgb<u8> = Rgb([24, 26, 30]);

type V3 = [f32; 3];

fn sub(a: V3, b: V3) -> V3 {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
fn dot(a: V3, b: V3) -> f32 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
fn cross(a: V3, b: V3) -> V3 {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}
fn unit(a: V3) -> V3 {
    let n = dot(a, a).sqrt().max(1e-9);
    [a[0] / n, a[1] / n, a[2] / n]
}

/// The median of each coordinate of the finite points.
fn median_point(points: &[V3]) -> Option<V3> {
    let mut centre = [0.0; 3];
    for (axis, c) in centre.iter_mut().enumerate() {
        let mut values: Vec<f32> = points.iter().map(|p| p[axis]).collect();
        if values.is_empty() {
            return None;
        }
        let mid = values.len() / 2;
        values.select_nth_unstable_by(mid, f32::total_cmp);
        *c = values[mid];
    }
    Some(centre)
}

/// Renders `points` (rig frame, m; NaN cells are skipped) with `colours` (one per point,
/// [`NO_COLOUR`] for none). None when no point is finite.
pub fn render(points: &[V3], colours: Option<&[[u8; 3]]>) -> Option<RgbImage> {
    let finite: Vec<(V3, Option<[u8; 3]>)> = points
        .iter()
        .enumerate()
        .filter(|(_, p)| p.iter().all(|v| v.is_finite()))
        .map(|(i, p)| (*p, colours.and_then(|c| c.get(i).copied())))
        .filter(|(p, _)| dot(*p, *p) > 1e-6)
        .collect();
    let target = median_point(&finite.iter().map(|(p, _)| *p).collect::<Vec<_>>())?;
    let eye = [
        target[0] + EYE_OFFSET_M[0],
        target[1] + EYE_OFFSET_M[1],
        target[2] + EYE_OFFSET_M[2],
    ];
    let forward = unit(sub(target, eye));
    let right = unit(cross(forward, [0.0, 0.0, 1.0]));
    let up = cross(right, forward);
    let (z_min, z_max) = finite
        .iter()
        .fold((f32::MAX, f32::MIN), |(lo, hi), (p, _)| {
            (lo.min(p[2]), hi.max(p[2]))
        });
    let focal_px = 0.9 * WIDTH as f32;
    let (cx, cy) = (WIDTH as f32 / 2.0, HEIGHT as f32 / 2.0);
    let mut image = RgbImage::from_pixel(WIDTH, HEIGHT, BACKGROUND);
    let mut depth = vec![f32::INFINITY; (WIDTH * HEIGHT) as usize];
    for (p, colour) in finite {
        let d = sub(p, eye);
        let z = dot(d, forward);
        if z < 0.1 {
            continue;
        }
        let u = cx + focal_px * dot(d, right) / z;
        let v = cy - focal_px * dot(d, up) / z;
        let colour = match colour {
            Some(c) if c != NO_COLOUR => Rgb(c),
            _ => {
                let shade = 90.0 + 140.0 * (p[2] - z_min) / (z_max - z_min).max(1e-3);
                Rgb([shade as u8; 3])
            }
        };
        // Nearer points are drawn larger, as a surface would look.
        let radius = (3.0 / z).clamp(1.0, 3.0) as i64;
        for dv in -radius..radius {
            for du in -radius..radius {
                let (x, y) = (u as i64 + du, v as i64 + dv);
                if x < 0 || y < 0 || x >= i64::from(WIDTH) || y >= i64::from(HEIGHT) {
                    continue;
                }
                let index = (y as u32 * WIDTH + x as u32) as usize;
                if z < depth[index] {
                    depth[index] = z;
                    image.put_pixel(x as u32, y as u32, colour);
                }
            }
        }
    }
    Some(image)
}

/// `render` on the left and the camera frame (scaled to the same height) on its right.
pub fn beside(render: &RgbImage, frame: Option<&RgbImage>) -> RgbImage {
    let Some(frame) = frame.filter(|f| f.height() > 0 && f.width() > 0) else {
        return render.clone();
    };
    let scaled_width =
        (u64::from(frame.width()) * u64::from(HEIGHT) / u64::from(frame.height())).max(1) as u32;
    let scaled = image::imageops::resize(
        frame,
        scaled_width,
        HEIGHT,
        image::imageops::FilterType::Triangle,
    );
    let mut out = RgbImage::from_pixel(WIDTH + scaled_width, HEIGHT, BACKGROUND);
    image::imageops::replace(&mut out, render, 0, 0);
    image::imageops::replace(&mut out, &scaled, i64::from(WIDTH), 0);
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_wall_of_coloured_points_fills_the_view_with_its_colour() {
        // A 2 m × 1 m red wall 3 m ahead.
        let mut points = Vec::new();
        for i in 0..200 {
            for j in 0..100 {
                points.push([3.0, -1.0 + i as f32 * 0.01, j as f32 * 0.01]);
            }
        }
        let colours = vec![[200, 10, 10]; points.len()];
        let image = render(&points, Some(&colours)).expect("rendered");
        let red = image.pixels().filter(|p| p.0 == [200, 10, 10]).count();
        assert!(red > (WIDTH * HEIGHT / 20) as usize, "{red} red pixels");
        assert!(render(&[[f32::NAN; 3]], None).is_none());
    }
}
