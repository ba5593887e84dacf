//! One sweep as an organized cloud: a row per scan, a column per beam, in the rig frame.
//!
//! Organized, because neighbours in the grid are neighbours on the surface: fusion meshes the
//! grid into triangles for dense depth maps, and filters compare a point with the ones beside
//! it. A beam without a usable return keeps its cell, as NaN.

/// See the module docs.
#[derive(Debug, Clone, PartialEq)]
pub struct OrganizedSweep {
    /// The sweep's index in the recording (from `/rig/sweep`, or counted from reversals).
    pub index: u32,
    /// Beams per scan (the grid's width): the scan's steps, first step first.
    pub width: usize,
    /// The first beam's SCIP step (AMIN for a full-range scan).
    pub first_step: u32,
    /// Host-base ns of each scan's first ray (a row's `header.stamp`).
    pub scan_stamps_ns: Vec<i64>,
    /// `rows × width` points in the rig frame, metres, row-major; NaN where no return.
    pub points_m: Vec<[f32; 3]>,
    /// Seconds since the sweep's first ray, per point (every beam has its own time).
    pub time_s: Vec<f32>,
    /// Measured intensity per point, when the sensor reports it (ME/GE).
    pub intensity: Option<Vec<f32>>,
}

impl OrganizedSweep {
    /// Scans (the grid's height).
    pub fn rows(&self) -> usize {
        self.scan_stamps_ns.len()
    }

    /// Host-base ns of the sweep's first ray.
    pub fn start_ns(&self) -> Option<i64> {
        self.scan_stamps_ns.first().copied()
    }

    /// The point at `row`, `column`, if it is a return.
    pub fn point(&self, row: usize, column: usize) -> Option<[f32; 3]> {
        let p = *self.points_m.get(row * self.width + column)?;
        p[0].is_finite().then_some(p)
    }

    /// Cells that hold a return.
    pub fn valid_points(&self) -> usize {
        self.points_m.iter().filter(|p| p[0].is_finite()).count()
    }
}
