//! [`SweepCloud`]: a sweep and the colours fusion gave it, checked once for every writer.

use super::ExportError;
use scanrig_sweep::OrganizedSweep;

/// An [`OrganizedSweep`] with optional per-point colours, its arrays checked against its grid.
///
/// Every writer (PointCloud2, PLY, PCD, rerun) takes this, so a sweep whose arrays disagree
/// with `rows × width` is refused in one place with one message instead of being indexed out
/// of bounds (or silently truncated) in four.
#[derive(Debug, Clone, Copy)]
pub struct SweepCloud<'a> {
    sweep: &'a OrganizedSweep,
    rgb: Option<&'a [[u8; 3]]>,
}

impl<'a> SweepCloud<'a> {
    /// Checks that the sweep's points, times, intensities and the colours (row-major, one per
    /// cell, as fusion produces them) all have `rows × width` entries.
    pub fn new(sweep: &'a OrganizedSweep, rgb: Option<&'a [[u8; 3]]>) -> Result<Self, ExportError> {
        let cells = sweep.rows() * sweep.width;
        let name = |array: &'static str| move || format!("sweep {} {array}", sweep.index);
        ExportError::check_len(name("points_m"), cells, sweep.points_m.len())?;
        ExportError::check_len(name("time_s"), cells, sweep.time_s.len())?;
        if let Some(intensity) = &sweep.intensity {
            ExportError::check_len(name("intensity"), cells, intensity.len())?;
        }
        if let Some(rgb) = rgb {
            ExportError::check_len(name("colours"), cells, rgb.len())?;
        }
        Ok(SweepCloud { sweep, rgb })
    }

    pub fn sweep(&self) -> &'a OrganizedSweep {
        self.sweep
    }

    /// Per-cell colours, row-major, when the sweep was fused with an image.
    pub fn rgb(&self) -> Option<&'a [[u8; 3]]> {
        self.rgb
    }

    /// Scans (the grid's height).
    pub fn rows(&self) -> usize {
        self.sweep.rows()
    }

    /// Beams per scan (the grid's width).
    pub fn width(&self) -> usize {
        self.sweep.width
    }

    /// Every cell in row-major order, returns and holes alike.
    pub fn cells(&self) -> impl Iterator<Item = Cell> + 'a {
        let sweep = self.sweep;
        let rgb = self.rgb;
        let width = sweep.width.max(1);
        sweep
            .points_m
            .iter()
            .zip(&sweep.time_s)
            .enumerate()
            .map(move |(i, (&point_m, &time_s))| Cell {
                point_m,
                time_s,
                // Lengths were checked in `new`, so these lookups always hit.
                intensity: sweep.intensity.as_ref().and_then(|v| v.get(i).copied()),
                rgb: rgb.and_then(|c| c.get(i).copied()),
                row: i / width,
            })
    }

    /// The cells that hold a return (finite x; replay writes NaN to all three otherwise).
    pub fn returns(&self) -> impl Iterator<Item = Cell> + 'a {
        self.cells().filter(Cell::is_return)
    }
}

/// The colour written for a return the camera did not colour (occluded, outside the image,
/// no frame): black, as CloudCompare and PCL show points without colour. A surface that
/// really is pure black is written as [`LIFTED_BLACK`] so the two never mix.
pub const NO_COLOUR: [u8; 3] = [0, 0, 0];
/// What a truly black point becomes in files (see [`NO_COLOUR`]).
pub const LIFTED_BLACK: [u8; 3] = [1, 1, 1];

/// Fusion's per-cell colours (`None`: no colour) as the writers store them: `None` becomes
/// `NO_COLOUR`, a coloured pure black becomes `LIFTED_BLACK`.
pub fn stored_colours(colours: &[Option<[u8; 3]>]) -> Vec<[u8; 3]> {
    colours
        .iter()
        .map(|c| match *c {
            None => NO_COLOUR,
            Some(NO_COLOUR) => LIFTED_BLACK,
            Some(rgb) => rgb,
        })
        .collect()
}

/// One cell of a [`SweepCloud`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Cell {
    /// Rig frame, metres; NaN where the beam had no return.
    pub point_m: [f32; 3],
    /// Seconds since the sweep's first ray.
    pub time_s: f32,
    pub intensity: Option<f32>,
    pub rgb: Option<[u8; 3]>,
    /// The scan the cell belongs to (its row).
    pub row: usize,
}

impl Cell {
    /// Whether the beam had a return.
    pub fn is_return(&self) -> bool {
        self.point_m[0].is_finite()
    }
}

/// Small sweeps for the writers' tests.
#[cfg(test)]
pub(crate) mod fixture {
    use scanrig_sweep::OrganizedSweep;

    /// A 2-scan × 3-beam sweep with one hole (row 0, column 1), intensities when `intensity`.
    pub fn sweep(intensity: bool) -> OrganizedSweep {
        let nan = [f32::NAN; 3];
        OrganizedSweep {
            index: 7,
            width: 3,
            first_step: 44,
            scan_stamps_ns: vec![1_000_000_000, 1_025_000_000],
            points_m: vec![
                [1.0, 0.5, 0.25],
                nan,
                [1.5, -0.5, -0.125],
                [2.0, 0.75, 0.5],
                [2.5, 0.0, 1.0],
                [3.0, -1.0, 2.0],
            ],
            time_s: vec![0.0, 1e-4, 2e-4, 0.025, 0.0251, 0.0252],
            intensity: intensity.then(|| vec![100.0, 0.0, 300.0, 400.0, 500.0, 600.0]),
        }
    }

    /// Distinct colours for the six cells of [`sweep`].
    pub const RGB: [[u8; 3]; 6] = [
        [255, 0, 0],
        [0, 0, 0],
        [0, 255, 0],
        [0, 0, 255],
        [18, 52, 86],
        [254, 128, 1],
    ];
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cells_without_colour_are_black_and_true_black_is_lifted() {
        let stored = stored_colours(&[None, Some([0, 0, 0]), Some([9, 8, 7])]);
        assert_eq!(stored, [NO_COLOUR, LIFTED_BLACK, [9, 8, 7]]);
    }

    #[test]
    fn arrays_that_do_not_fit_the_grid_are_refused_by_name() {
        let mut sweep = fixture::sweep(true);
        sweep.time_s.pop();
        let e = SweepCloud::new(&sweep, None).expect_err("short time_s");
        assert_eq!(e.to_string(), "sweep 7 time_s: 5 values, expected 6");

        let sweep = fixture::sweep(false);
        let e = SweepCloud::new(&sweep, Some(&fixture::RGB[..4])).expect_err("short colours");
        assert_eq!(e.to_string(), "sweep 7 colours: 4 values, expected 6");
    }

    #[test]
    fn cells_carry_their_row_and_returns_skip_holes() {
        let sweep = fixture::sweep(true);
        let cloud = SweepCloud::new(&sweep, Some(&fixture::RGB)).unwrap();
        let rows: Vec<usize> = cloud.cells().map(|c| c.row).collect();
        assert_eq!(rows, [0, 0, 0, 1, 1, 1]);
        assert_eq!(cloud.returns().count(), sweep.valid_points());
        let last = cloud.cells().last().unwrap();
        assert_eq!(
            (last.intensity, last.rgb),
            (Some(600.0), Some([254, 128, 1]))
        );
    }
}
