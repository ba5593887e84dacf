//! Colouring: each return takes the colour of the raw-image pixel it projects to, sampled
//! bilinearly, when the camera sees it there ([`super::occlusion`]) and its row has a frame.

use image::RgbImage;
use rayon::prelude::*;

use super::canvas::Canvas;
use super::cells::{ProjectedSweep, Vertex};
use super::frames::FrameChoice;
use super::mesh::GRID_ROWS_PER_JOB;
use super::occlusion::Sight;
use super::projector::PreparedProjector;

/// What happened to the returns of a sweep; `coloured + occluded + outside_image + no_frame
/// = points`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize)]
pub struct ColourCounts {
    /// Cells that hold a return.
    pub points: usize,
    /// Returns given a colour.
    pub coloured: usize,
    /// Returns hidden from the camera by a nearer surface.
    pub occluded: usize,
    /// Returns behind the camera, past the lens model's fold, or off the image.
    pub outside_image: usize,
    /// Returns whose row had no frame near enough in time.
    pub no_frame: usize,
}

impl std::ops::AddAssign for ColourCounts {
    fn add_assign(&mut self, other: ColourCounts) {
        self.points += other.points;
        self.coloured += other.coloured;
        self.occluded += other.occluded;
        self.outside_image += other.outside_image;
        self.no_frame += other.no_frame;
    }
}

/// One colour per cell (`None`: no return, or see [`ColourCounts`]), rows in parallel;
/// `canvas` is the occlusion test's, whose margin covers what the raw image sees.
pub(crate) fn colour_cells(
    sweep: &ProjectedSweep,
    frames: &[&RgbImage],
    choice: &FrameChoice,
    projector: &PreparedProjector,
    canvas: &Canvas,
    sight: &[Sight],
) -> (Vec<Option<[u8; 3]>>, ColourCounts) {
    let width = sweep.width.max(1);
    let mut colours = vec![None; sweep.cells.len()];
    let counts = colours
        .par_chunks_mut(width)
        .zip(sweep.cells.par_chunks(width))
        .zip(sight.par_chunks(width))
        .enumerate()
        .with_min_len(GRID_ROWS_PER_JOB)
        .map(|(row, ((out, cells), sight))| {
            let frame = choice
                .per_row
                .get(row)
                .copied()
                .flatten()
                .and_then(|i| frames.get(i));
            let mut counts = ColourCounts::default();
            for ((colour, cell), &sight) in out.iter_mut().zip(cells).zip(sight) {
                let Some(vertex) = cell else { continue };
                counts.points += 1;
                let Some(image) = frame else {
                    counts.no_frame += 1;
                    continue;
                };
                *colour = colour_point(vertex, image, projector, canvas, sight, &mut counts);
            }
            counts
        })
        .reduce(ColourCounts::default, |mut a, b| {
            a += b;
            a
        });
    (colours, counts)
}

/// Most of a sweep lies outside the camera's view (the URG sees 240°); those returns are
/// told from their rectified pixel before any projection through the lens.
fn colour_point(
    vertex: &Vertex,
    image: &RgbImage,
    projector: &PreparedProjector,
    canvas: &Canvas,
    sight: Sight,
    counts: &mut ColourCounts,
) -> Option<[u8; 3]> {
    let raw = vertex
        .screen
        .filter(|s| canvas.may_see(s.pixel))
        .and_then(|_| projector.project_raw(vertex.point))
        .filter(|q| projector.projector().contains_pixel(q.pixel));
    let Some(raw) = raw else {
        counts.outside_image += 1;
        return None;
    };
    if sight == Sight::Occluded {
        counts.occluded += 1;
        return None;
    }
    let colour = super::sample::bilinear(image, raw.pixel);
    match colour {
        Some(_) => counts.coloured += 1,
        None => counts.outside_image += 1,
    }
    colour
}
