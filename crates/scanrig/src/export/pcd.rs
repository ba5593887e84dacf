//! A sweep as a PCD v0.7 binary file (`pcd/sweep_NNNN.pcd`), PCL's own format.
//!
//! Unlike PLY, PCD keeps the organized grid: `WIDTH` = beams, `HEIGHT` = scans, every cell
//! written and holes as NaN, so PCL's organized algorithms (normals from neighbours, plane
//! segmentation) work on it. `DATA binary` is the points one after another, little-endian:
//!
//! ```text
//! byte  0       4       8       12             16 (or 12 without colours)
//!       ┌───────┬───────┬───────┬──────────────┬───────────────┐
//!       │ x f32 │ y f32 │ z f32 │ rgb f32 bits │ intensity f32 │
//!       │ m     │ m     │ m     │ 0x00RRGGBB   │ (if measured) │
//!       └───────┴───────┴───────┴──────────────┴───────────────┘
//! ```
//!
//! `rgb` is PCL's packed colour (TYPE F, the same bits as PointCloud2's `rgb`), present when
//! the sweep was coloured; `intensity` when the sensor measured it.

use std::path::Path;

use super::error::write_file;
use super::pointcloud2::pack_rgb;
use super::{ExportError, SweepCloud};

/// The file's bytes: the ASCII header, then every cell of the grid.
pub fn encode_pcd(cloud: &SweepCloud) -> Vec<u8> {
    let sweep = cloud.sweep();
    let mut fields = vec!["x", "y", "z"];
    if cloud.rgb().is_some() {
        fields.push("rgb");
    }
    if sweep.intensity.is_some() {
        fields.push("intensity");
    }
    let repeat = |v: &str| vec![v; fields.len()].join(" ");
    let header = format!(
        "# .PCD v0.7 - Point Cloud Data file format\n\
         # scanrig sweep {}, frame rig, metres\n\
         VERSION 0.7\n\
         FIELDS {}\n\
         SIZE {}\n\
         TYPE {}\n\
         COUNT {}\n\
         WIDTH {}\n\
         HEIGHT {}\n\
         VIEWPOINT 0 0 0 1 0 0 0\n\
         POINTS {}\n\
         DATA binary\n",
        sweep.index,
        fields.join(" "),
        repeat("4"),
        repeat("F"),
        repeat("1"),
        cloud.width(),
        cloud.rows(),
        sweep.points_m.len(),
    );
    let mut bytes = header.into_bytes();
    bytes.reserve(4 * fields.len() * sweep.points_m.len());
    for cell in cloud.cells() {
        for v in cell.point_m {
            bytes.extend_from_slice(&v.to_le_bytes());
        }
        if let Some(rgb) = cell.rgb {
            bytes.extend_from_slice(&pack_rgb(rgb).to_le_bytes());
        }
        if let Some(i) = cell.intensity {
            bytes.extend_from_slice(&i.to_le_bytes());
        }
    }
    bytes
}

/// Writes `encode_pcd` to `path`.
pub fn write_pcd(path: &Path, cloud: &SweepCloud) -> Result<(), ExportError> {
    write_file(path, &encode_pcd(cloud))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::export::cloud::fixture;

    #[test]
    fn header_keeps_the_grid_and_lists_the_fields() {
        let sweep = fixture::sweep(true);
        let bytes = encode_pcd(&SweepCloud::new(&sweep, Some(&fixture::RGB)).unwrap());
        let header = "# .PCD v0.7 - Point Cloud Data file format\n\
                      # scanrig sweep 7, frame rig, metres\n\
                      VERSION 0.7\n\
                      FIELDS x y z rgb intensity\n\
                      SIZE 4 4 4 4 4\n\
                      TYPE F F F F F\n\
                      COUNT 1 1 1 1 1\n\
                      WIDTH 3\n\
                      HEIGHT 2\n\
                      VIEWPOINT 0 0 0 1 0 0 0\n\
                      POINTS 6\n\
                      DATA binary\n";
        assert_eq!(std::str::from_utf8(&bytes[..header.len()]).unwrap(), header);
        let body = &bytes[header.len()..];
        assert_eq!(body.len(), 6 * 20, "every cell, holes included");
        let hole = &body[20..40];
        assert!(f32::from_le_bytes([hole[0], hole[1], hole[2], hole[3]]).is_nan());
        let last = &body[100..120];
        assert_eq!(last[0..4], 3.0f32.to_le_bytes());
        assert_eq!(last[12..16], [1, 128, 254, 0], "rgb bits 0x00FE8001");
        assert_eq!(last[16..20], 600f32.to_le_bytes());
    }

    #[test]
    fn plain_sweep_has_three_fields() {
        let sweep = fixture::sweep(false);
        let bytes = encode_pcd(&SweepCloud::new(&sweep, None).unwrap());
        let text = String::from_utf8_lossy(&bytes);
        assert!(text.contains("\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\n"));
        let body_start = text.find("DATA binary\n").unwrap() + 12;
        assert_eq!(bytes.len() - body_start, 6 * 12);
    }
}
