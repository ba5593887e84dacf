//! The paper's translation-only per-axis camera model (Rimkus et al., eq. 4–5), kept so its
//! published numbers can be reproduced next to the full pinhole + distortion model.
//!
//! ```text
//! u = cx3 + cx2 · (x_c + cx1) / (z_c − cx4)
//! v = cy3 + cy2 · (y_c + cy1) / (z_c − cy4)
//! ```
//!
//! x_c, y_c are the point's offsets to the right and down, z_c its forward distance, all in
//! millimetres in the rig frame: (x_c, y_c, z_c) = 1000 · (−y_rig, −z_rig, x_rig). Indices are
//! 1-based as in the paper, so `cx[0]` is cx1.

use serde::{Deserialize, Serialize};

use super::{Error, check};

/// Coefficients of eq. 4–5: `[c1 (mm), c2 (px), c3 (px), c4 (mm)]` per image axis.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PaperModel {
    /// Horizontal: offset (mm), scale (px), centre (px), depth offset (mm).
    pub cx: [f64; 4],
    /// Vertical: offset (mm), scale (px), centre (px), depth offset (mm).
    pub cy: [f64; 4],
}

impl PaperModel {
    /// Pixel (u, v) of a point given as (right, down, forward) millimetres; `None` when the
    /// point is not in front of either axis' depth offset.
    pub fn project(&self, right_down_forward_mm: [f64; 3]) -> Option<[f64; 2]> {
        let [x_c, y_c, z_c] = right_down_forward_mm;
        Some([axis(&self.cx, x_c, z_c)?, axis(&self.cy, y_c, z_c)?])
    }

    /// Rejects non-finite coefficients and non-positive scales (c2 is a focal length in px;
    /// with right/down offsets and image axes pointing right/down it is positive).
    pub fn validate(&self) -> Result<(), Error> {
        for (field, c) in [("cx", &self.cx), ("cy", &self.cy)] {
            check::all_finite(field, c)?;
            check::positive(&format!("{field}[1]"), "scale (c2)", c[1])?;
        }
        Ok(())
    }
}

fn axis(c: &[f64; 4], offset_mm: f64, forward_mm: f64) -> Option<f64> {
    let [c1, c2, c3, c4] = *c;
    let depth = forward_mm - c4;
    (depth > 0.0).then(|| c3 + c2 * (offset_mm + c1) / depth)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn design_example() -> PaperModel {
        PaperModel {
            cx: [111.2, 479.1, 254.7, 39.0],
            cy: [175.8, 550.4, 235.3, 19.8],
        }
    }

    #[test]
    fn projects_by_the_papers_equations() {
        let m = design_example();
        let [u, v] = m.project([100.0, -50.0, 2000.0]).expect("in front");
        assert!((u - (254.7 + 479.1 * (100.0 + 111.2) / (2000.0 - 39.0))).abs() < 1e-12);
        assert!((v - (235.3 + 550.4 * (-50.0 + 175.8) / (2000.0 - 19.8))).abs() < 1e-12);
    }

    #[test]
    fn points_behind_the_depth_offset_do_not_project() {
        assert_eq!(design_example().project([0.0, 0.0, 30.0]), None);
        assert_eq!(design_example().project([0.0, 0.0, f64::NAN]), None);
    }

    #[test]
    fn validation_names_the_coefficient() {
        let mut m = design_example();
        m.cy[1] = 0.0;
        assert_eq!(m.validate().expect_err("scale").field_path(), Some("cy[1]"));
        m.cy[1] = 550.4;
        m.cx[3] = f64::NAN;
        assert_eq!(m.validate().expect_err("nan").field_path(), Some("cx[3]"));
    }
}
