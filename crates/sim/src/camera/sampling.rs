//! Where in a pixel the renderer samples: [`Antialias`] says how many rays a pixel gets and
//! whether only pixels on an edge get them.
//!
//! The n×n sub-pixel points form a sheared grid, the canonical arrangement of multi-jittered
//! sampling (Chiu, Shirley & Wang 1994) without the jitter: point (i, j) sits at
//! x = (i + (j + ½)/n)/n, y = (j + (i + ½)/n)/n. Each of the n² columns and rows of a
//! pixel holds exactly one point, so an edge parallel to an image axis — the worst case of a
//! square grid, which resolves it to 1/n px — resolves to 1/n² px, and the pattern is
//! deterministic, so ideal frames are exact repeats. For odd n the middle point is the pixel
//! centre (exactly, in floating point too: ((n − 1)/2 + ½)/n = ½), so the centre ray the
//! renderer casts first is reused.

use super::SimCameraError;

/// Sub-pixel sampling. The default, 3×3 adaptive, puts 9 rays in pixels whose centre ray
/// hit something other than one of its 8 neighbours' (another surface, face or texture
/// colour) and at most one ray elsewhere (see [`super::Renderer`]).
///
/// Why 3×3: rendered checkerboard corners of the default schedule come out at 0.048 px RMS
/// from the true projections with it, 0.045 px with 4×4 and 0.027 px (the measuring
/// estimator's floor) with 8×8, while 4×4 casts 1.6× the rays of a 752×480 frame (515 k
/// against 313 k).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Antialias {
    /// Rays per pixel along each axis (1 = one ray through the pixel centre).
    pub samples_per_axis: u32,
    /// Supersample only pixels on an edge (see above); `false` supersamples every pixel.
    pub adaptive: bool,
}

impl Default for Antialias {
    fn default() -> Self {
        Antialias {
            samples_per_axis: 3,
            adaptive: true,
        }
    }
}

/// The most rays a pixel may get along one axis (1024 rays a pixel).
const MAX_SAMPLES_PER_AXIS: u32 = 32;

impl Antialias {
    /// The sub-pixel points, as offsets in [0, 1)² from the pixel's top-left corner.
    pub(crate) fn pattern(&self) -> Vec<[f64; 2]> {
        let n = self.samples_per_axis;
        let nf = f64::from(n);
        (0..n)
            .flat_map(|j| (0..n).map(move |i| (f64::from(i), f64::from(j))))
            .map(|(i, j)| [(i + (j + 0.5) / nf) / nf, (j + (i + 0.5) / nf) / nf])
            .collect()
    }

    pub(crate) fn validate(&self) -> Result<(), SimCameraError> {
        if (1..=MAX_SAMPLES_PER_AXIS).contains(&self.samples_per_axis) {
            Ok(())
        } else {
            Err(SimCameraError::config(
                "antialias.samples_per_axis",
                format!(
                    "must be within 1..={MAX_SAMPLES_PER_AXIS}, got {}",
                    self.samples_per_axis
                ),
            ))
        }
    }
}

/// The offset of a pixel's centre, where a single ray goes.
pub(crate) const PIXEL_CENTRE: [f64; 2] = [0.5, 0.5];

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_sample_is_the_pixel_centre() {
        let a = Antialias {
            samples_per_axis: 1,
            adaptive: false,
        };
        assert_eq!(a.pattern(), vec![PIXEL_CENTRE]);
        for n in [3u32, 5, 7] {
            let odd = Antialias {
                samples_per_axis: n,
                adaptive: true,
            };
            assert!(odd.pattern().contains(&PIXEL_CENTRE), "{n}");
        }
    }

    #[test]
    fn every_row_and_column_stratum_holds_one_point_and_the_mean_is_the_centre() {
        for n in [2u32, 3, 4, 8] {
            let points = Antialias {
                samples_per_axis: n,
                adaptive: true,
            }
            .pattern();
            let strata = (n * n) as usize;
            for axis in 0..2 {
                let mut seen = vec![0; strata];
                for p in &points {
                    seen[(p[axis] * strata as f64) as usize] += 1;
                }
                assert!(seen.iter().all(|&c| c == 1), "n = {n}, axis {axis}");
                let mean = points.iter().map(|p| p[axis]).sum::<f64>() / strata as f64;
                assert!((mean - 0.5).abs() < 1e-12);
            }
        }
    }
}
