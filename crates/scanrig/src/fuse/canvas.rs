//! [`Canvas`]: the z-buffer's geometry, drawn a band of rows at a time.
//!
//! The dense depth map is never held whole. Each band of [`BAND_ROWS`] canvas rows is drawn
//! into a buffer of its own — with `halo` rows above and below, so that a filter reaching
//! `halo` rows up and down sees what drawing the whole canvas would have put there — and
//! everything that reads the z-buffer (the silhouette guard's minimum filter, the cleaned
//! depth map, the occlusion test of the returns that fall in the band) is done on it while
//! it is in the core's cache. One band is one rayon job: bands never share a cell, so no
//! atomics, and each is thousands of pixels, so two threads split a frame evenly.
//!
//! Each worker thread keeps its band buffers from sweep to sweep ([`with_scratch`]): no
//! allocation per band or per sweep once a thread has drawn its first band.

use std::cell::RefCell;

use rayon::prelude::*;

use super::FuseError;
use super::depth_map::{DepthMap, known_or_nan, pixel_count};
use super::mesh::Mesh;
use super::raster::{BandCells, inverse_depths_to_depths};
use super::reuse::with_reused;

/// Canvas rows per band: a band of a 830-px-wide canvas with a few rows of halo is ~240 KB
/// of f32, and the three buffers drawing and filtering it use stay within a core's 1 MiB L2
/// cache; a 550-row canvas makes 9 bands for two threads to share. Halves of that redraw
/// the halo rows twice as often, which costs more than the cache saves (5 % more
/// instructions a sweep, `cargo bench --bench fuse_instructions`).
pub(crate) const BAND_ROWS: usize = 64;

/// How far beyond the raw view's margin [`Canvas::may_see`] still answers yes, px.
const VIEW_SLACK_PX: f64 = 2.0;

/// The z-buffer's canvas: the image grown by `margin` px on every side, so the pixel (u, v)
/// of the depth maps' image is the canvas's (u + margin, v + margin).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct Canvas {
    pub width: usize,
    pub height: usize,
    pub margin: usize,
}

/// A band: canvas rows `first ..= last`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct Band {
    pub first: usize,
    pub last: usize,
}

impl Band {
    pub(crate) fn rows(&self) -> usize {
        self.last + 1 - self.first
    }
}

impl Canvas {
    /// The canvas of an image of `width` × `height` px with `margin`; refused when it cannot
    /// be indexed.
    pub(crate) fn new(width: u32, height: u32, margin: u32) -> Result<Self, FuseError> {
        let grown = |size: u32| {
            margin
                .checked_mul(2)
                .and_then(|m| size.checked_add(m))
                .ok_or(FuseError::ImageGeometry {
                    width,
                    height,
                    reason: "too large for the occlusion canvas",
                })
        };
        let (w, h) = (grown(width)?, grown(height)?);
        pixel_count(w, h)?;
        Ok(Canvas {
            width: w as usize,
            height: h as usize,
            margin: margin as usize,
        })
    }

    /// Whether a pixel of the rectified image's coordinates may lie in the raw image: a
    /// canvas with the raw view's margin ([`super::Projector::raw_view_margin_px`], rounded
    /// up from samples of the raw image's border 4 px apart) reaches as far as the raw image
    /// sees, and [`VIEW_SLACK_PX`] more covers what the samples may miss between them. A
    /// pixel outside needs no projection through the lens to be called outside the image.
    pub(crate) fn may_see(&self, [u, v]: [f64; 2]) -> bool {
        let margin = self.margin as f64;
        let inside = |x: f64, size: usize| {
            (-0.5 - VIEW_SLACK_PX..=size as f64 - 0.5 + VIEW_SLACK_PX).contains(&(x + margin))
        };
        inside(u, self.width) && inside(v, self.height)
    }

    /// The bands covering the canvas, top to bottom.
    pub(crate) fn bands(&self) -> impl ExactSizeIterator<Item = Band> + Clone + use<> {
        let height = self.height;
        (0..height.div_ceil(BAND_ROWS)).map(move |b| Band {
            first: b * BAND_ROWS,
            last: ((b + 1) * BAND_ROWS).min(height) - 1,
        })
    }

    /// The band holding canvas row `y`.
    pub(crate) fn band_of_row(y: usize) -> usize {
        y / BAND_ROWS
    }

    /// The rows of `band` grown by `halo` on each side, clipped to the canvas.
    pub(crate) fn with_halo(&self, band: Band, halo: usize) -> Band {
        Band {
            first: band.first.saturating_sub(halo),
            last: (band.last + halo).min(self.height - 1),
        }
    }

    /// Draws the mesh's triangles on the rows of `drawn`, into `cells` (resized to those
    /// rows): depth, +∞ where no triangle is.
    pub(crate) fn draw(&self, mesh: &Mesh, drawn: Band, cells: &mut Vec<f32>) {
        cells.clear();
        cells.resize(drawn.rows() * self.width, 0.0);
        let mut band = BandCells::new(cells, self.width, drawn.first);
        for triangle in mesh.reaching(drawn.first, drawn.last) {
            triangle.draw(&mut band);
        }
        inverse_depths_to_depths(cells);
    }
}

/// The mesh drawn on the whole canvas as a depth map (NaN where no triangle is), a band
/// per job.
pub(crate) fn drawn_depth(mesh: &Mesh, canvas: &Canvas) -> DepthMap {
    let mut depth_m = vec![f32::NAN; canvas.width * canvas.height];
    depth_m
        .par_chunks_mut(BAND_ROWS * canvas.width)
        .zip(canvas.bands().collect::<Vec<_>>())
        .for_each(|(out, band)| {
            with_scratch(|scratch| {
                canvas.draw(mesh, band, &mut scratch.drawn);
                for (o, &d) in out.iter_mut().zip(&scratch.drawn) {
                    *o = known_or_nan(d);
                }
            })
        });
    DepthMap {
        width: canvas.width as u32,
        height: canvas.height as u32,
        depth_m,
    }
}

/// What a worker keeps between bands: the drawn rows, and buffers for what is made of them.
#[derive(Debug, Default)]
pub(crate) struct BandScratch {
    pub drawn: Vec<f32>,
    pub buffers: [Vec<f32>; 4],
}

thread_local! {
    static SCRATCH: RefCell<BandScratch> = RefCell::default();
}

/// Runs `f` with this thread's band buffers.
pub(crate) fn with_scratch<R>(f: impl FnOnce(&mut BandScratch) -> R) -> R {
    with_reused(&SCRATCH, f)
}

/// Splits `items` into consecutive slices of `lengths` (which must not sum beyond it).
pub(crate) fn split_lengths<T>(
    mut items: &mut [T],
    lengths: impl IntoIterator<Item = usize>,
) -> Vec<&mut [T]> {
    lengths
        .into_iter()
        .map(|n| {
            let n = n.min(items.len());
            let (head, tail) = std::mem::take(&mut items).split_at_mut(n);
            items = tail;
            head
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bands_tile_the_canvas_and_halos_stay_on_it() {
        let canvas = Canvas::new(752, 480, 37).expect("size");
        assert_eq!((canvas.width, canvas.height), (826, 554));
        let bands: Vec<Band> = canvas.bands().collect();
        assert_eq!(bands.first().map(|b| b.first), Some(0));
        assert_eq!(bands.last().map(|b| b.last), Some(553));
        assert!(bands.windows(2).all(|w| w[1].first == w[0].last + 1));
        assert!(
            bands
                .iter()
                .all(|b| Canvas::band_of_row(b.last) == b.first / BAND_ROWS)
        );
        let last = *bands.last().expect("bands");
        assert_eq!(
            canvas.with_halo(last, 3),
            Band {
                first: last.first - 3,
                last: 553
            }
        );
        assert_eq!(
            canvas.with_halo(bands[0], 3),
            Band {
                first: 0,
                last: BAND_ROWS - 1 + 3
            }
        );
        assert!(Canvas::new(u32::MAX, 480, 1).is_err());
        // The raw view reaches 37 px beyond the rectified image, and the slack 2 px more.
        assert!(canvas.may_see([-39.4, 479.0 + 39.4]));
        assert!(canvas.may_see([751.0 + 39.4, -39.4]));
        assert!(!canvas.may_see([-39.6, 0.0]));
        assert!(!canvas.may_see([0.0, 479.0 + 39.6]));
        assert!(!canvas.may_see([f64::NAN, 0.0]));
    }

    #[test]
    fn split_lengths_cuts_consecutive_slices() {
        let mut items = [1, 2, 3, 4, 5, 6];
        let parts = split_lengths(&mut items, [2, 0, 3]);
        assert_eq!(parts.iter().map(|p| p.len()).collect::<Vec<_>>(), [2, 0, 3]);
        assert_eq!(parts[2], [3, 4, 5]);
    }
}
