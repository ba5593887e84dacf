//! [`ProjectedSweep`]: every return of a sweep projected once, for all of fusion's steps.
//!
//! The mesh rule, the guard radius, the depth maps and the colouring all ask the same of a
//! return: its point in f64, its distance from the camera's centre, and its pixel and depth
//! in the depth maps' image. They are computed here in one pass (rows in parallel) through
//! a [`PreparedProjector`], instead of once per triangle or per neighbour that uses them.

use rayon::prelude::*;

use super::mesh::GRID_ROWS_PER_JOB;
use super::projector::PreparedProjector;
use super::raster::ScreenVertex;
use scanrig_core::geometry::{Vec3, vec3};
use scanrig_sweep::OrganizedSweep;

/// A return as fusion uses it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Vertex {
    /// The point, rig frame, metres.
    pub point: Vec3,
    /// Its distance from where the camera's sight lines start, metres.
    pub range_m: f64,
    /// Its pixel and depth in the depth maps' image; `None` behind the camera (see
    /// [`ScreenVertex::new`]).
    pub screen: Option<ScreenVertex>,
}

/// The sweep's grid of [`Vertex`], row-major; `None` where a cell holds no return.
#[derive(Debug, Clone, Default)]
pub(crate) struct ProjectedSweep {
    pub rows: usize,
    pub width: usize,
    pub cells: Vec<Option<Vertex>>,
}

impl ProjectedSweep {
    /// Projects every return of `sweep` (whose shape was checked: points fill its grid)
    /// into these cells, reusing their buffer.
    pub(crate) fn fill(&mut self, sweep: &OrganizedSweep, projector: &PreparedProjector) {
        let centre = projector.projector().centre_in_rig_m();
        let width = sweep.width;
        self.cells.clear();
        self.cells.resize(sweep.points_m.len(), None);
        self.cells
            .par_chunks_mut(width.max(1))
            .zip(sweep.points_m.par_chunks(width.max(1)))
            .with_min_len(GRID_ROWS_PER_JOB)
            .for_each(|(out, points)| {
                for (cell, p) in out.iter_mut().zip(points) {
                    *cell = p.iter().all(|c| c.is_finite()).then(|| {
                        let point = p.map(f64::from);
                        Vertex {
                            point,
                            range_m: vec3::distance(point, centre),
                            screen: projector
                                .project_rectified(point)
                                .and_then(|q| ScreenVertex::new(q.pixel, q.depth_m)),
                        }
                    });
                }
            });
        self.rows = sweep.rows();
        self.width = width;
    }

    /// The cell at `i`, if it holds a return.
    pub(crate) fn at(&self, i: usize) -> Option<&Vertex> {
        self.cells.get(i)?.as_ref()
    }
}
