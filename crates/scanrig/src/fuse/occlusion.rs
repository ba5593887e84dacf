//! Does the camera see this return? The z-buffer test against the dense depth map, plus a
//! guard at silhouettes.
//!
//! Camera and laser look from places ~0.1 m apart, so the laser measures parts of a wall that
//! an occluder hides from the camera. Such a point projects onto the occluder's pixels, where
//! the depth map holds the occluder's depth: a point farther than that by more than the
//! tolerance is *occluded* and gets no colour. The tolerance grows with range
//! (`tolerance_m + tolerance_fraction · depth`) because range noise does (the URG's σ is
//! ~1 % of the range beyond 1 m) and because a pixel of a slanted surface spans more depth
//! the farther it is; the defaults (2 cm + 3 %) cover ~3σ of the difference between a point
//! and the mesh interpolated through its noisy neighbours.
//!
//! The mesh only reaches the occluder's *outermost return*; the strip from there to its true
//! edge (up to one laser sample spacing wide) is unmeshed, and wall points hidden behind that
//! strip would pass the plain test. Hence the *silhouette guard*: a point is also occluded
//! when some pixel within `radius` of its own holds a depth nearer than
//! `depth · (1 − silhouette_jump_fraction)` — a different surface in front, not the slope
//! of its own. The radius defaults to the measured sample spacing in the image (the 90th
//! percentile of grid neighbours' pixel distance), which is what the strip can be. The price:
//! visible background points within that radius of a nearer object's silhouette are called
//! occluded too (uncoloured, never wrongly coloured).

use rayon::prelude::*;

use super::FuseError;
use super::canvas::{Band, BandScratch, Canvas, split_lengths, with_scratch};
use super::cells::ProjectedSweep;
use super::depth_map::{DepthMap, known_or_nan};
use super::mesh::Mesh;
use super::order::lesser;
use super::round;

/// The occlusion test's thresholds: see the module docs.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct OcclusionRule {
    /// Fixed part of the depth tolerance, metres.
    pub tolerance_m: f64,
    /// Range-proportional part of the depth tolerance.
    pub tolerance_fraction: f64,
    /// How much nearer (as a fraction of the point's depth) a pixel near the point must be
    /// to count as another surface in front of it.
    pub silhouette_jump_fraction: f64,
    /// The guard's radius in pixels; `None`: the sweep's measured sample spacing. `Some(0)`
    /// turns the guard off.
    pub silhouette_radius_px: Option<u32>,
}

impl Default for OcclusionRule {
    fn default() -> Self {
        OcclusionRule {
            tolerance_m: 0.02,
            tolerance_fraction: 0.03,
            silhouette_jump_fraction: 0.10,
            silhouette_radius_px: None,
        }
    }
}

impl OcclusionRule {
    pub(crate) fn validate(&self) -> Result<(), FuseError> {
        let check = |field, value: f64, low: f64, high: f64| {
            if value.is_finite() && (low..=high).contains(&value) {
                Ok(())
            } else {
                Err(FuseError::Option {
                    field,
                    reason: format!("must be within {low}..={high}, got {value}"),
                })
            }
        };
        check("occlusion.tolerance_m", self.tolerance_m, 0.0, f64::MAX)?;
        check(
            "occlusion.tolerance_fraction",
            self.tolerance_fraction,
            0.0,
            1.0,
        )?;
        check(
            "occlusion.silhouette_jump_fraction",
            self.silhouette_jump_fraction,
            0.0,
            1.0,
        )?;
        match self.silhouette_radius_px {
            Some(r) if r > 64 => Err(FuseError::Option {
                field: "occlusion.silhouette_radius_px",
                reason: format!("at most 64 px, got {r}"),
            }),
            _ => Ok(()),
        }
    }
}

/// Why a point is or is not seen.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Sight {
    Visible,
    Occluded,
}

/// A return to test: the cell it came from, its canvas pixel (rounded), its depth.
#[derive(Debug, Clone, Copy, Default)]
struct Probe {
    cell: u32,
    x: u32,
    y: u32,
    depth_m: f64,
}

/// What the camera sees of a sweep: the cleaned dense depth map, and for each cell whether
/// its return is seen.
#[derive(Debug, Clone)]
pub(crate) struct Seen {
    /// The dense depth map of the image (the canvas's margin cropped), NaN where nothing was
    /// drawn and within the guard's radius of a nearer surface (see
    /// [`super::Fusion::depth`]).
    pub depth: DepthMap,
    /// Per cell of the sweep; [`Sight::Visible`] for cells with no return or none on the
    /// canvas (nothing can be tested there; a point on the raw image is always on it, as
    /// the canvas's margin covers the raw view).
    pub sight: Vec<Sight>,
}

/// Draws `mesh` band by band ([`super::canvas`]), each band with the guard's radius of halo,
/// and on each band while it is in cache: the minimum within the radius, the cleaned depth
/// map's rows, and the test of the returns whose pixel falls in it. A return is hidden when
/// its depth exceeds the z-buffer's at its pixel by more than the tolerance, or when a pixel
/// within the radius holds a surface nearer by the jump fraction.
pub(crate) fn look(
    sweep: &ProjectedSweep,
    mesh: &Mesh,
    canvas: &Canvas,
    rule: &OcclusionRule,
    radius_px: u32,
    (width, height): (u32, u32),
) -> Seen {
    let (probes, per_band) = probes_by_band(sweep, canvas);
    let (w, h, m) = (width as usize, height as usize, canvas.margin);
    let bands: Vec<Band> = canvas.bands().collect();
    let image_rows = |b: &Band| {
        let first = b.first.max(m);
        let last = b.last.min(m + h - 1);
        (first <= last).then_some((first, last))
    };
    let mut depth_m = vec![f32::NAN; w * h];
    let mut sights = vec![Sight::Visible; probes.len()];
    let depth_parts = split_lengths(
        &mut depth_m,
        bands
            .iter()
            .map(|b| image_rows(b).map_or(0, |(f, l)| (l + 1 - f) * w)),
    );
    let sight_parts = split_lengths(&mut sights, per_band.iter().copied());
    let mut probe_parts = Vec::with_capacity(bands.len());
    let mut rest = probes.as_slice();
    for &n in &per_band {
        let (head, tail) = rest.split_at(n.min(rest.len()));
        probe_parts.push(head);
        rest = tail;
    }
    let radius = radius_px as usize;
    let jobs: Vec<_> = bands
        .into_iter()
        .zip(depth_parts)
        .zip(sight_parts)
        .zip(probe_parts)
        .collect();
    jobs.into_par_iter()
        .for_each(|(((band, depth_out), sight_out), probes)| {
            with_scratch(|scratch| {
                let drawn = canvas.with_halo(band, radius);
                canvas.draw(mesh, drawn, &mut scratch.drawn);
                let BandScratch {
                    drawn: cells,
                    buffers,
                } = scratch;
                let nearest = nearest_within(cells, drawn, band, canvas.width, radius, buffers);
                let at = |y: usize, x: usize| -> (f32, f32) {
                    let d = cells[(y - drawn.first) * canvas.width + x];
                    let near = nearest[(y - band.first) * canvas.width + x];
                    (d, near)
                };
                let jump = 1.0 - rule.silhouette_jump_fraction as f32;
                if let Some((first, last)) = image_rows(&band) {
                    for (y, out) in (first..=last).zip(depth_out.chunks_exact_mut(w)) {
                        let start = (y - drawn.first) * canvas.width + m;
                        let near_start = (y - band.first) * canvas.width + m;
                        let depth = &cells[start..start + w];
                        let near = &nearest[near_start..near_start + w];
                        for ((o, &d), &near) in out.iter_mut().zip(depth).zip(near) {
                            *o = if near < d * jump {
                                f32::NAN
                            } else {
                                known_or_nan(d)
                            };
                        }
                    }
                }
                for (probe, sight) in probes.iter().zip(sight_out.iter_mut()) {
                    let (d, near) = at(probe.y as usize, probe.x as usize);
                    *sight = rule.sight(probe.depth_m, d, near);
                }
            });
        });
    let mut sight = vec![Sight::Visible; sweep.cells.len()];
    for (probe, &s) in probes.iter().zip(&sights) {
        sight[probe.cell as usize] = s;
    }
    Seen {
        depth: DepthMap {
            width,
            height,
            depth_m,
        },
        sight,
    }
}

impl OcclusionRule {
    /// Whether a return at `depth_m` is seen where the z-buffer holds `drawn` (+∞: empty,
    /// which hides nothing) and the nearest depth within the guard's radius is `nearest`.
    fn sight(&self, depth_m: f64, drawn: f32, nearest: f32) -> Sight {
        let tolerance = self.tolerance_m + self.tolerance_fraction * depth_m;
        if f64::from(drawn) < depth_m - tolerance {
            return Sight::Occluded;
        }
        if f64::from(nearest) < depth_m * (1.0 - self.silhouette_jump_fraction) {
            return Sight::Occluded;
        }
        Sight::Visible
    }
}

/// The returns whose rounded pixel lies on the canvas, ordered by band (a counting sort),
/// and how many fall in each band.
fn probes_by_band(sweep: &ProjectedSweep, canvas: &Canvas) -> (Vec<Probe>, Vec<usize>) {
    let margin = canvas.margin as f64;
    let (w, h) = (canvas.width as f64, canvas.height as f64);
    let on_canvas: Vec<Probe> = sweep
        .cells
        .iter()
        .enumerate()
        .filter_map(|(cell, v)| {
            let screen = v.as_ref()?.screen?;
            let [x, y] = screen.pixel.map(|p| round::round(p + margin));
            // Written so that NaN pixels fall off the canvas.
            let on = x >= 0.0 && y >= 0.0 && x < w && y < h;
            on.then_some(Probe {
                cell: cell as u32,
                x: x as u32,
                y: y as u32,
                depth_m: screen.depth_m,
            })
        })
        .collect();
    let mut per_band = vec![0usize; canvas.bands().len()];
    for p in &on_canvas {
        per_band[Canvas::band_of_row(p.y as usize)] += 1;
    }
    let mut next: Vec<usize> = per_band
        .iter()
        .scan(0, |start, &n| {
            let at = *start;
            *start += n;
            Some(at)
        })
        .collect();
    let mut sorted = vec![Probe::default(); on_canvas.len()];
    for p in on_canvas {
        let slot = &mut next[Canvas::band_of_row(p.y as usize)];
        sorted[*slot] = p;
        *slot += 1;
    }
    (sorted, per_band)
}

/// The minimum over the (2r+1)² square around each cell of the band's rows (empty cells
/// are +∞), from `cells`, the drawn rows `drawn` (the band with `radius` rows of halo, so
/// every row the square reaches is there). Separable: rows, then columns, each by
/// [`doubling`] windows, so a radius of 5 px costs four passes per direction rather than
/// eleven; every pass is a minimum of two whole slices, which the compiler vectorises, and
/// the minimum is exact, so the result is the square's to the bit. With radius 0 it is the
/// band's own rows.
fn nearest_within<'a>(
    cells: &'a [f32],
    drawn: Band,
    band: Band,
    width: usize,
    radius: usize,
    [across, columns, ping, pong]: &'a mut [Vec<f32>; 4],
) -> &'a [f32] {
    let own = (band.first - drawn.first) * width;
    if radius == 0 || width == 0 {
        return &cells[own..own + band.rows() * width];
    }
    let window = 2 * radius + 1;
    // Rows: each row padded with +∞ by the radius on both ends (nothing beyond the canvas
    // hides anything), its windows taken in two buffers in turn.
    across.clear();
    across.resize(cells.len(), f32::INFINITY);
    for (out, row) in across
        .chunks_exact_mut(width)
        .zip(cells.chunks_exact(width))
    {
        ping.clear();
        ping.resize(width + 2 * radius, f32::INFINITY);
        ping[radius..radius + width].copy_from_slice(row);
        let span = doubling(ping, pong, window, |dst, src, step| {
            let n = src.len() - step;
            dst.resize(src.len(), f32::INFINITY);
            for ((d, &a), &b) in dst[..n].iter_mut().zip(&src[..n]).zip(&src[step..]) {
                *d = lesser(a, b);
            }
        });
        let (a, b) = (&ping[..width], &ping[window - span..window - span + width]);
        for ((o, &a), &b) in out.iter_mut().zip(a).zip(b) {
            *o = lesser(a, b);
        }
    }
    // Columns: whole rows are the units, the band's rows padded with +∞ rows by the radius
    // where the drawn rows (clipped to the canvas) stop.
    let padded_first = band.first as isize - radius as isize;
    let padded_rows = band.rows() + 2 * radius;
    columns.clear();
    columns.resize(padded_rows * width, f32::INFINITY);
    for (q, row) in columns.chunks_exact_mut(width).enumerate() {
        let y = padded_first + q as isize;
        if y >= drawn.first as isize && y <= drawn.last as isize {
            let start = (y as usize - drawn.first) * width;
            row.copy_from_slice(&across[start..start + width]);
        }
    }
    let span = doubling(columns, pong, window, |dst, src, step| {
        let n = src.len() - step * width;
        dst.resize(src.len(), f32::INFINITY);
        for ((d, &a), &b) in dst[..n].iter_mut().zip(&src[..n]).zip(&src[step * width..]) {
            *d = lesser(a, b);
        }
    });
    // Row j of the band: the minimum of the runs starting at padded rows j and
    // j + window − span (a window is odd and a span even, so that is a later row), written
    // over row j, which no later row reads.
    let shift = window - span;
    for j in 0..band.rows() {
        let (head, tail) = columns.split_at_mut((j + shift) * width);
        let out = &mut head[j * width..(j + 1) * width];
        for (o, &b) in out.iter_mut().zip(&tail[..width]) {
            *o = lesser(*o, b);
        }
    }
    columns.truncate(band.rows() * width);
    columns
}

/// Turns `values` (in units the `pass` knows) into the minimum of each run of `span`
/// consecutive units — `span` the largest power of two within `window` — by doubling: a
/// pass `pass(dst, src, step)` writes `dst[j] = min(src[j], src[j + step])`, the runs of
/// 2·step from those of `step`, and +∞ for the last `step` units, which only runs past the
/// end would need. The minimum over a window is then that of the runs starting at its first unit and at
/// `window − span` units on, which overlap and together cover it. Returns `span`.
fn doubling(
    values: &mut Vec<f32>,
    spare: &mut Vec<f32>,
    window: usize,
    mut pass: impl FnMut(&mut Vec<f32>, &[f32], usize),
) -> usize {
    let mut span = 1;
    while span * 2 <= window {
        spare.clear();
        pass(spare, values, span);
        std::mem::swap(values, spare);
        span *= 2;
    }
    span
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The z-buffer a raster would have left for `map` (NaN: nothing drawn).
    fn cells(map: &DepthMap) -> Vec<f32> {
        map.depth_m
            .iter()
            .map(|&d| if d.is_nan() { f32::INFINITY } else { d })
            .collect()
    }

    /// Whether a point at `depth_m` on pixel (x, y) of `map` is seen, with the guard's
    /// `radius`, the whole map drawn as one band.
    fn sight(map: &DepthMap, radius: usize, [x, y]: [usize; 2], depth_m: f64) -> Sight {
        let (w, h) = (map.width as usize, map.height as usize);
        let whole = Band {
            first: 0,
            last: h - 1,
        };
        let drawn = cells(map);
        let mut buffers = Default::default();
        let near = nearest_within(&drawn, whole, whole, w, radius, &mut buffers);
        OcclusionRule::default().sight(depth_m, drawn[y * w + x], near[y * w + x])
    }

    fn wall_with_panel() -> DepthMap {
        // 10×10: a wall at 3 m, a panel at 1.2 m over columns 0..4.
        let depth_m = (0..100)
            .map(|i| if i % 10 < 4 { 1.2 } else { 3.0 })
            .collect();
        DepthMap {
            width: 10,
            height: 10,
            depth_m,
        }
    }

    #[test]
    fn a_point_behind_the_surface_seen_is_occluded_within_range_scaled_tolerance() {
        let map = wall_with_panel();
        assert_eq!(sight(&map, 0, [2, 5], 3.0), Sight::Occluded);
        assert_eq!(sight(&map, 0, [2, 5], 1.2), Sight::Visible);
        // 1.2 m + 2 cm + 3.6 cm: within tolerance.
        assert_eq!(sight(&map, 0, [2, 5], 1.25), Sight::Visible);
        assert_eq!(sight(&map, 0, [2, 5], 1.28), Sight::Occluded);
        assert_eq!(sight(&map, 0, [7, 5], 3.0), Sight::Visible);
    }

    #[test]
    fn the_guard_occludes_points_beside_a_nearer_silhouette_only() {
        let map = wall_with_panel();
        assert_eq!(
            sight(&map, 2, [5, 5], 3.0),
            Sight::Occluded,
            "2 px from the panel"
        );
        assert_eq!(sight(&map, 2, [6, 5], 3.0), Sight::Visible, "3 px away");
        assert_eq!(sight(&map, 2, [1, 5], 1.2), Sight::Visible);
    }

    #[test]
    fn the_minimum_is_over_the_square_whatever_the_band_and_radius() {
        let (w, h) = (7usize, 9usize);
        let depth_m: Vec<f32> = (0..(w * h) as u32)
            .map(|i| {
                if i % 4 == 0 {
                    f32::NAN
                } else {
                    ((i * 37) % 11) as f32
                }
            })
            .collect();
        let map = DepthMap {
            width: w as u32,
            height: h as u32,
            depth_m,
        };
        let all = cells(&map);
        let bands = [(0, 3), (4, 8), (3, 5), (0, 8)].map(|(first, last)| Band { first, last });
        for r in [1, 2, 3, 5, 8] {
            for band in bands {
                let drawn = Band {
                    first: band.first.saturating_sub(r),
                    last: (band.last + r).min(h - 1),
                };
                let rows = &all[drawn.first * w..(drawn.last + 1) * w];
                let mut buffers = Default::default();
                let got = nearest_within(rows, drawn, band, w, r, &mut buffers);
                for y in band.first..=band.last {
                    for x in 0..w {
                        let mut want = f32::INFINITY;
                        for ny in y.saturating_sub(r)..(y + r + 1).min(h) {
                            for nx in x.saturating_sub(r)..(x + r + 1).min(w) {
                                let d = map.depth_m[ny * w + nx];
                                if !d.is_nan() {
                                    want = want.min(d);
                                }
                            }
                        }
                        let at = (y - band.first) * w + x;
                        assert_eq!(got[at], want, "({x}, {y}), radius {r}, {band:?}");
                    }
                }
            }
        }
    }

    #[test]
    fn nan_depths_hide_nothing() {
        let map = DepthMap {
            width: 3,
            height: 3,
            depth_m: vec![f32::NAN; 9],
        };
        assert_eq!(sight(&map, 1, [1, 1], 2.0), Sight::Visible);
    }

    #[test]
    fn out_of_range_options_are_refused() {
        let rule = OcclusionRule {
            tolerance_fraction: -0.1,
            ..OcclusionRule::default()
        };
        assert!(rule.validate().is_err());
        assert!(OcclusionRule::default().validate().is_ok());
    }
}
