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
use super::depth_map::{DepthMap, ZBuffer, known_or_nan};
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

/// The dense depth map prepared for occlusion tests.
#[derive(Debug, Clone)]
pub(crate) struct OcclusionTest<'a> {
    /// The dense depth map on a canvas `margin` px wider than the image on every side.
    depth: &'a ZBuffer,
    margin: u32,
    /// The nearest depth within the guard's radius of each pixel (+∞ where none).
    nearest_around: Vec<f32>,
    rule: OcclusionRule,
}

/// Why a point is or is not seen.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Sight {
    Visible,
    Occluded,
}

impl<'a> OcclusionTest<'a> {
    pub(crate) fn new(
        depth: &'a ZBuffer,
        margin: u32,
        rule: OcclusionRule,
        radius_px: u32,
    ) -> Self {
        OcclusionTest {
            depth,
            margin,
            nearest_around: min_filter(depth, radius_px as usize),
            rule,
        }
    }

    /// Whether a point at depth `depth_m` whose pixel (in the depth map's image) is
    /// `pixel` is what the camera sees there. Off the canvas nothing can be tested and the
    /// point counts as visible; for a point on the raw image that cannot happen, as the
    /// canvas's margin covers the raw view.
    pub(crate) fn sight(&self, pixel: [f64; 2], depth_m: f64) -> Sight {
        let [x, y] = pixel.map(|p| round::round(p + f64::from(self.margin)));
        let on_canvas =
            x >= 0.0 && y >= 0.0 && x < self.depth.width() as f64 && y < self.depth.height() as f64;
        if !on_canvas {
            return Sight::Visible;
        }
        let (x, y) = (x as usize, y as usize);
        let tolerance = self.rule.tolerance_m + self.rule.tolerance_fraction * depth_m;
        // An empty cell holds +∞, which hides nothing.
        if f64::from(self.depth.at(x, y)) < depth_m - tolerance {
            return Sight::Occluded;
        }
        let index = y * self.depth.width() + x;
        if let Some(&nearest) = self.nearest_around.get(index)
            && f64::from(nearest) < depth_m * (1.0 - self.rule.silhouette_jump_fraction)
        {
            return Sight::Occluded;
        }
        Sight::Visible
    }

    /// The depth map with every pixel that has a nearer surface (by more than the jump
    /// fraction) within the guard's radius set to NaN: there the mesh may show a surface
    /// that lies hidden behind the unmeshed border of a nearer one. Cropped to the
    /// `width` × `height` image inside the canvas's margin.
    pub(crate) fn cleaned_depth(&self, width: u32, height: u32) -> DepthMap {
        let jump = 1.0 - self.rule.silhouette_jump_fraction as f32;
        let (m, w, canvas_w) = (self.margin as usize, width as usize, self.depth.width());
        let mut depth_m = vec![f32::NAN; w * height as usize];
        depth_m
            .par_chunks_mut(w.max(1))
            .enumerate()
            .with_min_len(ROWS_PER_JOB)
            .for_each(|(y, out)| {
                let start = (y + m) * canvas_w + m;
                let (Some(depth), Some(nearest)) = (
                    self.depth.cells().get(start..start + w),
                    self.nearest_around.get(start..start + w),
                ) else {
                    return;
                };
                for ((o, &d), &near) in out.iter_mut().zip(depth).zip(nearest) {
                    *o = if near < d * jump {
                        f32::NAN
                    } else {
                        known_or_nan(d)
                    };
                }
            });
        DepthMap {
            width,
            height,
            depth_m,
        }
    }
}

/// Rows per rayon job in the per-row image passes (16 rows of 830 px ≈ 53 KB).
const ROWS_PER_JOB: usize = 16;

/// The minimum over the (2r+1)² square around each cell of the buffer (empty cells are +∞);
/// separable (rows, then columns), bands of rows in parallel. Each pass takes the minimum
/// of 2r + 1 shifted copies of whole rows, which the compiler vectorises.
fn min_filter(buffer: &ZBuffer, radius: usize) -> Vec<f32> {
    let (w, h) = (buffer.width(), buffer.height());
    let cells = buffer.cells();
    if radius == 0 || w == 0 {
        return cells.to_vec();
    }
    let mut across = cells.to_vec();
    across
        .par_chunks_mut(w)
        .zip(cells.par_chunks(w))
        .with_min_len(ROWS_PER_JOB)
        .for_each(|(out, row)| {
            for shift in 1..=radius.min(w - 1) {
                let (left, right) = (&row[..w - shift], &row[shift..]);
                for (o, &d) in out[shift..].iter_mut().zip(left) {
                    *o = o.min(d);
                }
                for (o, &d) in out[..w - shift].iter_mut().zip(right) {
                    *o = o.min(d);
                }
            }
        });
    let mut result = vec![f32::INFINITY; w * h];
    result
        .par_chunks_mut(w)
        .enumerate()
        .with_min_len(ROWS_PER_JOB)
        .for_each(|(y, out)| {
            for ny in y.saturating_sub(radius)..(y + radius + 1).min(h) {
                let row = &across[ny * w..(ny + 1) * w];
                for (o, &d) in out.iter_mut().zip(row) {
                    *o = o.min(d);
                }
            }
        });
    result
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The z-buffer a raster would have left for `map` (NaN: nothing drawn).
    fn buffer(map: &DepthMap) -> ZBuffer {
        ZBuffer::from_cells(
            map.width,
            map.height,
            map.depth_m
                .iter()
                .map(|&d| if d.is_nan() { f32::INFINITY } else { d }),
        )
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
        let map = buffer(&wall_with_panel());
        let test = OcclusionTest::new(&map, 0, OcclusionRule::default(), 0);
        assert_eq!(test.sight([2.0, 5.0], 3.0), Sight::Occluded);
        assert_eq!(test.sight([2.0, 5.0], 1.2), Sight::Visible);
        // 1.2 m + 2 cm + 3.6 cm: within tolerance.
        assert_eq!(test.sight([2.0, 5.0], 1.25), Sight::Visible);
        assert_eq!(test.sight([2.0, 5.0], 1.28), Sight::Occluded);
        assert_eq!(test.sight([7.0, 5.0], 3.0), Sight::Visible);
        assert_eq!(test.sight([70.0, 5.0], 3.0), Sight::Visible, "off the map");
    }

    #[test]
    fn the_guard_occludes_points_beside_a_nearer_silhouette_only() {
        let map = buffer(&wall_with_panel());
        let guarded = OcclusionTest::new(&map, 0, OcclusionRule::default(), 2);
        assert_eq!(
            guarded.sight([5.0, 5.0], 3.0),
            Sight::Occluded,
            "2 px from the panel"
        );
        assert_eq!(guarded.sight([6.0, 5.0], 3.0), Sight::Visible, "3 px away");
        assert_eq!(guarded.sight([1.0, 5.0], 1.2), Sight::Visible);
    }

    #[test]
    fn the_min_filter_is_the_minimum_over_the_square() {
        let depth_m: Vec<f32> = (0..35u32)
            .map(|i| {
                if i % 4 == 0 {
                    f32::NAN
                } else {
                    ((i * 37) % 11) as f32
                }
            })
            .collect();
        let map = DepthMap {
            width: 7,
            height: 5,
            depth_m,
        };
        let filtered = min_filter(&buffer(&map), 2);
        for y in 0..5usize {
            for x in 0..7usize {
                let mut want = f32::INFINITY;
                for ny in y.saturating_sub(2)..(y + 3).min(5) {
                    for nx in x.saturating_sub(2)..(x + 3).min(7) {
                        let d = map.depth_m[ny * 7 + nx];
                        if !d.is_nan() {
                            want = want.min(d);
                        }
                    }
                }
                assert_eq!(filtered[y * 7 + x], want, "({x}, {y})");
            }
        }
    }

    #[test]
    fn nan_depths_hide_nothing() {
        let map = buffer(&DepthMap {
            width: 3,
            height: 3,
            depth_m: vec![f32::NAN; 9],
        });
        let test = OcclusionTest::new(&map, 0, OcclusionRule::default(), 1);
        assert_eq!(test.sight([1.0, 1.0], 2.0), Sight::Visible);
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
