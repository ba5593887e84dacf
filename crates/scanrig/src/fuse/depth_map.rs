//! [`DepthMap`]: a depth image aligned to the camera.
//!
//! Depth is metres along the optical axis (camera z), NaN where unknown, row-major
//! `width × height` f32 — `/camera/depth`'s 32FC1 layout. The z-buffer it is made from is
//! drawn a band at a time ([`super::canvas`]), with +∞ for empty cells (farther than any
//! depth, so "nearest wins" is a plain minimum and the occlusion test reads empty cells as
//! hiding nothing).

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

/// A depth of the z-buffer as a depth map holds it: +∞ (empty) becomes NaN (unknown).
pub(crate) fn known_or_nan(depth_m: f32) -> f32 {
    if depth_m == f32::INFINITY {
        f32::NAN
    } else {
        depth_m
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn known_depths_are_read_back_and_empty_cells_are_nan() {
        let map = DepthMap {
            width: 3,
            height: 2,
            depth_m: [1.0, f32::NAN, 2.0, 3.0, 4.0, known_or_nan(f32::INFINITY)].to_vec(),
        };
        assert_eq!(map.get(2, 0), Some(2.0));
        assert_eq!(map.get(1, 0), None);
        assert_eq!(map.get(2, 1), None);
        assert_eq!(map.get(3, 0), None);
        assert_eq!(map.known_pixels(), 4);
    }

    #[test]
    fn empty_images_are_refused() {
        assert!(matches!(
            pixel_count(0, 480),
            Err(FuseError::ImageGeometry { width: 0, .. })
        ));
    }
}
