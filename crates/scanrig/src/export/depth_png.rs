//! A depth map as a 16-bit greyscale PNG in millimetres (`depth/sweep_NNNN.png`), the form
//! RGB-D tools (Open3D, TUM/Kinect datasets, REP 118's `16UC1`) read.
//!
//! One pixel is `round(depth_m × 1000)` as u16; 0 means unknown. Depths that cannot be stored
//! — NaN, infinite, ≤ 0, or beyond 65.535 m — become 0 too: a saturated 65535 would claim a
//! surface where none was measured. The laser reaches 5.6 m, so nothing real is lost.

use std::path::Path;

use image::codecs::png::PngEncoder;
use image::{ExtendedColorType, ImageEncoder};

use super::error::write_file;
use super::{DepthView, ExportError};

/// One depth in millimetres, 0 for unknown or unrepresentable (see the module docs).
pub fn depth_to_mm(depth_m: f32) -> u16 {
    let mm = (depth_m * 1000.0).round();
    // NaN fails both comparisons.
    if mm >= 1.0 && mm <= f32::from(u16::MAX) {
        mm as u16
    } else {
        0
    }
}

/// Writes the depth map to `path` as a 16-bit greyscale PNG in millimetres.
pub fn write_depth_png(path: &Path, depth: &DepthView) -> Result<(), ExportError> {
    let png = encode(depth).map_err(|source| ExportError::Png {
        path: path.to_path_buf(),
        source,
    })?;
    write_file(path, &png)
}

fn encode(depth: &DepthView) -> Result<Vec<u8>, image::ImageError> {
    // `write_image` takes 16-bit samples in native byte order and writes PNG's big-endian.
    let samples: Vec<u8> = depth
        .depth_m()
        .iter()
        .flat_map(|&d| depth_to_mm(d).to_ne_bytes())
        .collect();
    let mut png = Vec::new();
    PngEncoder::new(&mut png).write_image(
        &samples,
        depth.width(),
        depth.height(),
        ExtendedColorType::L16,
    )?;
    Ok(png)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The largest depth a pixel holds, metres.
    const MAX_DEPTH_M: f32 = u16::MAX as f32 / 1000.0;

    #[test]
    fn millimetres_round_and_unknowns_are_zero() {
        assert_eq!(depth_to_mm(1.2344), 1234);
        assert_eq!(depth_to_mm(1.2346), 1235);
        assert_eq!(depth_to_mm(MAX_DEPTH_M), 65535);
        for unknown in [f32::NAN, f32::INFINITY, -1.0, 0.0, 0.0004, 65.536, 1e9] {
            assert_eq!(depth_to_mm(unknown), 0, "{unknown}");
        }
    }

    #[test]
    fn png_round_trips_through_the_image_crate_as_16_bit() {
        let depth = [0.5f32, f32::NAN, 2.0, 5.6, 65.535, 0.001];
        let view = DepthView::new(3, 2, &depth).unwrap();
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("depth.png");
        write_depth_png(&path, &view).unwrap();
        let back = image::open(&path).unwrap();
        assert_eq!(back.color(), image::ColorType::L16);
        let back = back.into_luma16();
        assert_eq!(back.dimensions(), (3, 2));
        assert_eq!(back.into_raw(), [500, 0, 2000, 5600, 65535, 1]);
    }
}
