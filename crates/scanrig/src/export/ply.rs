//! A sweep as a binary little-endian PLY file (`ply/sweep_NNNN.ply`), for MeshLab, CloudCompare,
//! Open3D and Blender.
//!
//! PLY has no notion of an organized grid or of a missing point, so only returns are written
//! (holes are skipped, not NaN: several readers choke on NaN vertices). One vertex record:
//!
//! ```text
//! byte  0       4       8       12    13    14    15 (or 12 without colours)
//!       ┌───────┬───────┬───────┬─────┬─────┬─────┬───────────────┐
//!       │ x f32 │ y f32 │ z f32 │ red │green│blue │ intensity f32 │
//!       │ m     │ m     │ m     │ u8  │ u8  │ u8  │ (if measured) │
//!       └───────┴───────┴───────┴─────┴─────┴─────┴───────────────┘
//! ```
//!
//! `red green blue` are written when the sweep was coloured, `intensity` when the sensor
//! measured it; the header lists exactly what follows. Records are packed (no alignment), as
//! PLY requires.

use std::path::Path;

use super::error::write_file;
use super::{ExportError, SweepCloud};

/// The file's bytes: header, then one packed record per return.
pub fn encode_ply(cloud: &SweepCloud) -> Vec<u8> {
    let sweep = cloud.sweep();
    let colours = cloud.rgb().is_some();
    let intensity = sweep.intensity.is_some();
    let mut header = format!(
        "ply\nformat binary_little_endian 1.0\n\
         comment scanrig sweep {} ({} scans x {} beams), frame rig, metres\n\
         element vertex {}\n\
         property float x\nproperty float y\nproperty float z\n",
        sweep.index,
        cloud.rows(),
        cloud.width(),
        sweep.valid_points(),
    );
    if colours {
        header.push_str("property uchar red\nproperty uchar green\nproperty uchar blue\n");
    }
    if intensity {
        header.push_str("property float intensity\n");
    }
    header.push_str("end_header\n");
    let record = 12 + if colours { 3 } else { 0 } + if intensity { 4 } else { 0 };
    let mut bytes = header.into_bytes();
    bytes.reserve(record * sweep.valid_points());
    for cell in cloud.returns() {
        for v in cell.point_m {
            bytes.extend_from_slice(&v.to_le_bytes());
        }
        if let Some(rgb) = cell.rgb {
            bytes.extend_from_slice(&rgb);
        }
        if let Some(i) = cell.intensity {
            bytes.extend_from_slice(&i.to_le_bytes());
        }
    }
    bytes
}

/// Writes `encode_ply` to `path`.
pub fn write_ply(path: &Path, cloud: &SweepCloud) -> Result<(), ExportError> {
    write_file(path, &encode_ply(cloud))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::export::cloud::fixture;

    fn split_header(bytes: &[u8]) -> (&str, &[u8]) {
        let end = bytes
            .windows(11)
            .position(|w| w == b"end_header\n")
            .expect("end_header")
            + 11;
        (std::str::from_utf8(&bytes[..end]).unwrap(), &bytes[end..])
    }

    #[test]
    fn coloured_sweep_with_intensity_has_the_drawn_layout() {
        let sweep = fixture::sweep(true);
        let bytes = encode_ply(&SweepCloud::new(&sweep, Some(&fixture::RGB)).unwrap());
        let (header, body) = split_header(&bytes);
        assert_eq!(
            header,
            "ply\n\
             format binary_little_endian 1.0\n\
             comment scanrig sweep 7 (2 scans x 3 beams), frame rig, metres\n\
             element vertex 5\n\
             property float x\n\
             property float y\n\
             property float z\n\
             property uchar red\n\
             property uchar green\n\
             property uchar blue\n\
             property float intensity\n\
             end_header\n"
        );
        assert_eq!(body.len(), 5 * 19, "the hole is skipped");
        // The second record is the third cell (the second is the hole).
        let r = &body[19..38];
        assert_eq!(r[0..4], 1.5f32.to_le_bytes());
        assert_eq!(r[4..8], (-0.5f32).to_le_bytes());
        assert_eq!(r[8..12], (-0.125f32).to_le_bytes());
        assert_eq!(r[12..15], [0, 255, 0]);
        assert_eq!(r[15..19], 300f32.to_le_bytes());
    }

    #[test]
    fn plain_sweep_has_only_coordinates() {
        let sweep = fixture::sweep(false);
        let bytes = encode_ply(&SweepCloud::new(&sweep, None).unwrap());
        let (header, body) = split_header(&bytes);
        assert!(header.ends_with("property float z\nend_header\n"));
        assert_eq!(body.len(), 5 * 12);
        assert_eq!(body[48..52], 3.0f32.to_le_bytes());
    }

    #[test]
    fn write_errors_name_the_file() {
        let sweep = fixture::sweep(false);
        let path = Path::new("/nonexistent-dir/sweep_0007.ply");
        let e = write_ply(path, &SweepCloud::new(&sweep, None).unwrap()).expect_err("no dir");
        assert!(
            e.to_string()
                .starts_with("/nonexistent-dir/sweep_0007.ply: ")
        );
    }
}
