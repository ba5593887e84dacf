//! [`DepthMap`]: a depth image aligned to the camera, and the z-buffer that fills it.
//!
//! Depth is metres along the optical axis (camera z), NaN where unknown, row-major
//! `width × height` f32 — `/camera/depth`'s 32FC1 layout. While it is drawn, each thread
//! owns a band of rows of the buffer, so "nearest wins" is a plain `min` on memory no other
//! thread touches: no atomics (a locked compare-and-swap per pixel cost more than the
//! raster itself) and no per-thread copies.

use rayon::prelude::*;

use super::FuseError;

/// See the module docs.
#[derive(Debug, Clone, PartialEq)]
pub struct DepthMap {
    pub width: u32,
    pub height: u32,
    /// Row-major, metres along the optical axis; NaN unknown.
    pub depth_m: Vec<f32>,
}

impl DepthMap {
    /// The depth at pixel (x, y), if known (and on the map).
    pub fn get(&self, x: u32, y: u32) -> Option<f32> {
        if x >= self.width || y >= self.height {
            return None;
        }
        let d = *self
            .depth_m
            .get(y as usize * self.width as usize + x as usize)?;
        d.is_finite().then_some(d)
    }

    /// Pixels with a known depth.
    pub fn known_pixels(&self) -> usize {
        self.depth_m.iter().filter(|d| d.is_finite()).count()
    }
}

/// Pixels of an image of `width` × `height`, refused when zero or too many to index.
pub(crate) fn pixel_count(width: u32, height: u32) -> Result<usize, FuseError> {
    let refuse = |reason| FuseError::ImageGeometry {
        width,
        height,
        reason,
    };
    if width == 0 || height == 0 {
        return Err(refuse("an image needs at least one pixel"));
    }
    (width as usize)
        .checked_mul(height as usize)
        .filter(|&n| n <= (i32::MAX as usize))
        .ok_or_else(|| refuse("more than 2^31 pixels"))
}

/// A z-buffer: each cell the nearest depth written so far, +∞ where none (farther than any
/// depth, so "nearest wins" is a plain minimum and the occlusion test reads empty cells as
/// hiding nothing). Threads draw disjoint bands of rows ([`Self::bands_mut`]), so no cell
/// is shared and none needs an atomic.
#[derive(Debug, Clone)]
pub(crate) struct ZBuffer {
    width: usize,
    height: usize,
    depth_m: Vec<f32>,
}

impl ZBuffer {
    pub(crate) fn new(width: u32, height: u32) -> Result<Self, FuseError> {
        let n = pixel_count(width, height)?;
        Ok(ZBuffer {
            width: width as usize,
            height: height as usize,
            depth_m: vec![f32::INFINITY; n],
        })
    }

    /// A buffer holding `cells` (row-major, +∞ empty), for tests of what reads one.
    #[cfg(test)]
    pub(crate) fn from_cells(width: u32, height: u32, cells: impl Iterator<Item = f32>) -> Self {
        let depth_m: Vec<f32> = cells.collect();
        assert_eq!(depth_m.len(), width as usize * height as usize);
        ZBuffer {
            width: width as usize,
            height: height as usize,
            depth_m,
        }
    }

    pub(crate) fn width(&self) -> usize {
        self.width
    }

    pub(crate) fn height(&self) -> usize {
        self.height
    }

    /// The cells, row-major, +∞ where empty.
    pub(crate) fn cells(&self) -> &[f32] {
        &self.depth_m
    }

    /// The depth at (x, y), +∞ where empty or off the buffer.
    pub(crate) fn at(&self, x: usize, y: usize) -> f32 {
        if x >= self.width {
            return f32::INFINITY;
        }
        self.depth_m
            .get(y * self.width + x)
            .copied()
            .unwrap_or(f32::INFINITY)
    }

    /// Keeps `depth_m` at (x, y) if it is nearer than what is there. Only positive finite
    /// depths are written (nothing else is a depth).
    pub(crate) fn write_nearest(&mut self, x: usize, y: usize, depth_m: f32) {
        if !(depth_m.is_finite() && depth_m > 0.0) || x >= self.width {
            return;
        }
        if let Some(cell) = self.depth_m.get_mut(y * self.width + x) {
            *cell = cell.min(depth_m);
        }
    }

    /// Bands of `rows` rows (the last may be shorter), each with the index of its first row,
    /// for threads to draw one band each.
    pub(crate) fn bands_mut(
        &mut self,
        rows: usize,
    ) -> impl IndexedParallelIterator<Item = (usize, &mut [f32])> {
        let rows = rows.max(1);
        self.depth_m
            .par_chunks_mut(rows * self.width.max(1))
            .enumerate()
            .map(move |(band, cells)| (band * rows, cells))
    }

    pub(crate) fn into_depth_map(self) -> DepthMap {
        let mut depth_m = self.depth_m;
        depth_m
            .par_chunks_mut(PASS_CHUNK)
            .for_each(|cells| cells.iter_mut().for_each(|d| *d = known_or_nan(*d)));
        DepthMap {
            width: self.width as u32,
            height: self.height as u32,
            depth_m,
        }
    }
}

/// A depth of the buffer as a depth map holds it: +∞ (empty) becomes NaN (unknown).
pub(crate) fn known_or_nan(depth_m: f32) -> f32 {
    if depth_m == f32::INFINITY {
        f32::NAN
    } else {
        depth_m
    }
}

/// Cells per rayon job in whole-image passes: large enough that a job outweighs its
/// scheduling, small enough that two threads share a 752×480 image evenly.
pub(crate) const PASS_CHUNK: usize = 1 << 15;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_nearest_depth_wins_and_empty_cells_are_nan() {
        let mut z = ZBuffer::new(3, 2).expect("size");
        z.write_nearest(1, 1, 2.5);
        z.write_nearest(1, 1, 3.0);
        z.write_nearest(1, 1, 1.25);
        z.write_nearest(0, 0, -1.0);
        z.write_nearest(0, 0, f32::NAN);
        z.write_nearest(7, 0, 1.0);
        z.write_nearest(0, 9, 1.0);
        let map = z.into_depth_map();
        assert_eq!(map.get(1, 1), Some(1.25));
        assert_eq!(map.get(0, 0), None);
        assert_eq!(map.get(3, 0), None);
        assert_eq!(map.known_pixels(), 1);
    }

    #[test]
    fn empty_images_are_refused() {
        assert!(matches!(
            ZBuffer::new(0, 480),
            Err(FuseError::ImageGeometry { width: 0, .. })
        ));
    }
}
