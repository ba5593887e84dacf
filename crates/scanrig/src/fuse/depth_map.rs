//! [`DepthMap`]: a depth image aligned to the camera, and the lock-free z-buffer that fills it.
//!
//! Depth is metres along the optical axis (camera z), NaN where unknown, row-major
//! `width × height` f32 — `/camera/depth`'s 32FC1 layout. While it is drawn, rows of the
//! sweep rasterise in parallel into one shared buffer: a cell keeps the nearest depth offered
//! with an atomic `fetch_min` on the f32's bits, which for positive floats order as the
//! floats do, so "nearest wins" needs no locks and no per-thread copies.

use std::sync::atomic::{AtomicU32, Ordering};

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

    /// The `width` × `height` window starting `margin` px in from the top-left: the image
    /// inside a canvas drawn with a margin on every side.
    pub(crate) fn crop(&self, margin: u32, width: u32, height: u32) -> DepthMap {
        let (m, w, canvas_w) = (margin as usize, width as usize, self.width as usize);
        let depth_m = (0..height as usize)
            .flat_map(|y| {
                let start = (y + m) * canvas_w + m;
                self.depth_m
                    .get(start..start + w)
                    .map_or_else(|| vec![f32::NAN; w], <[f32]>::to_vec)
            })
            .collect();
        DepthMap {
            width,
            height,
            depth_m,
        }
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

/// A z-buffer shared by threads: each cell the bits of the nearest depth written so far.
#[derive(Debug)]
pub(crate) struct ZBuffer {
    width: usize,
    height: usize,
    cells: Vec<AtomicU32>,
}

/// Empty cells hold +∞, farther than any depth.
const EMPTY: u32 = 0x7f80_0000;

impl ZBuffer {
    pub(crate) fn new(width: u32, height: u32) -> Result<Self, FuseError> {
        let n = pixel_count(width, height)?;
        Ok(ZBuffer {
            width: width as usize,
            height: height as usize,
            cells: (0..n).map(|_| AtomicU32::new(EMPTY)).collect(),
        })
    }

    pub(crate) fn width(&self) -> usize {
        self.width
    }

    pub(crate) fn height(&self) -> usize {
        self.height
    }

    /// Keeps `depth_m` at (x, y) if it is nearer than what is there. Only positive finite
    /// depths are written (the bit trick needs them, and nothing else is a depth).
    pub(crate) fn write_nearest(&self, x: usize, y: usize, depth_m: f32) {
        if !(depth_m.is_finite() && depth_m > 0.0) || x >= self.width {
            return;
        }
        if let Some(cell) = self.cells.get(y * self.width + x) {
            cell.fetch_min(depth_m.to_bits(), Ordering::Relaxed);
        }
    }

    pub(crate) fn into_depth_map(self) -> DepthMap {
        DepthMap {
            width: self.width as u32,
            height: self.height as u32,
            depth_m: self
                .cells
                .into_iter()
                .map(|cell| match cell.into_inner() {
                    EMPTY => f32::NAN,
                    bits => f32::from_bits(bits),
                })
                .collect(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_nearest_depth_wins_and_empty_cells_are_nan() {
        let z = ZBuffer::new(3, 2).expect("size");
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
    fn cropping_takes_the_inner_window() {
        let map = DepthMap {
            width: 4,
            height: 3,
            depth_m: (0..12).map(|i| i as f32).collect(),
        };
        let inner = map.crop(1, 2, 1);
        assert_eq!(inner.depth_m, vec![5.0, 6.0]);
        assert_eq!(map.crop(0, 4, 3), map);
    }

    #[test]
    fn empty_images_are_refused() {
        assert!(matches!(
            ZBuffer::new(0, 480),
            Err(FuseError::ImageGeometry { width: 0, .. })
        ));
    }
}
