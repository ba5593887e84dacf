//! [`fuse_sweep`]: one sweep and the frames around it → colours, counts, depth maps.
//!
//! The steps, each in its own module: pick frames by time ([`super::frames`]); project every
//! return; mesh and rasterise the dense depth map ([`super::mesh`]), which is also the
//! z-buffer of the occlusion test ([`super::occlusion`]); splat the sparse map; colour the
//! returns ([`super::colour`]). The still rig makes the geometry one for all frames, so the
//! depth maps are computed once per sweep whatever the frame policy. Rectified images are
//! not made here: a frame may colour several sweeps, so the caller rectifies each used frame
//! once with a [`super::Rectifier`].

use std::cell::RefCell;

use image::RgbImage;

use super::FuseError;
use super::canvas::{self, Canvas};
use super::cells::ProjectedSweep;
use super::colour::{ColourCounts, colour_cells};
use super::depth_map::{DepthMap, pixel_count};
use super::frames::{FrameChoice, FramePolicy, choose_frames};
use super::mesh::{self, Mesh, MeshRule};
use super::occlusion::{self, OcclusionRule};
use super::projector::Projector;
use super::reuse::with_reused;
use scanrig_sweep::OrganizedSweep;

/// A camera frame: its capture stamp on the host base (ns) and its raw RGB image.
#[derive(Debug, Clone, Copy)]
pub struct TimedFrame<'a> {
    pub stamp_ns: i64,
    pub image: &'a RgbImage,
}

impl<'a> TimedFrame<'a> {
    /// The frames of decoded `(stamp, image)` pairs, borrowing each image.
    pub fn all(decoded: &'a [(i64, RgbImage)]) -> Vec<Self> {
        decoded
            .iter()
            .map(|(stamp_ns, image)| TimedFrame {
                stamp_ns: *stamp_ns,
                image,
            })
            .collect()
    }
}

/// How to fuse; the defaults suit the URG at 0.4–0.7° spacing and a camera ~0.1 m from it.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
pub struct FuseOptions {
    pub frame_policy: FramePolicy,
    /// Largest |frame stamp − wanted time| for a frame to be used; `None`: any.
    pub max_frame_gap_ns: Option<u64>,
    pub mesh: MeshRule,
    pub occlusion: OcclusionRule,
}

impl FuseOptions {
    /// Checks every option; errors name the field (`mesh.max_edge_fraction`).
    pub fn validate(&self) -> Result<(), FuseError> {
        self.mesh.validate()?;
        self.occlusion.validate()
    }
}

/// What [`fuse_sweep`] makes of a sweep.
#[derive(Debug, Clone, PartialEq)]
pub struct Fusion {
    /// One per cell of the sweep, row-major; `None`: no return, or not coloured (see
    /// `counts`).
    pub colours: Vec<Option<[u8; 3]>>,
    pub counts: ColourCounts,
    /// The meshed sweep's depth, aligned to the rectified image (raw for the paper model).
    /// Pixels within the silhouette guard's radius of a nearer surface are NaN (see
    /// [`OcclusionRule`]): the mesh there may be a surface hidden behind the nearer one's
    /// unmeshed border.
    pub depth: DepthMap,
    /// Each return alone at its rounded pixel, same alignment.
    pub sparse_depth: DepthMap,
    /// The frame each row was coloured from.
    pub frames: FrameChoice,
    /// The silhouette guard's radius used, px (measured unless set in the options).
    pub silhouette_radius_px: u32,
}

/// Fuses `sweep` with `frames` through `projector`.
///
/// No frames, or none near enough in time, is not an error: the returns stay uncoloured
/// and are counted in `no_frame`, and the depth maps are still made. Errors: a frame whose
/// size is not the projector's, a sweep whose arrays do not fill its grid, options out of
/// range, an unusable image size.
pub fn fuse_sweep(
    sweep: &OrganizedSweep,
    frames: &[TimedFrame],
    projector: &Projector,
    options: &FuseOptions,
) -> Result<Fusion, FuseError> {
    options.validate()?;
    mesh::check_shape(sweep)?;
    pixel_count(projector.width(), projector.height())?;
    for (i, frame) in frames.iter().enumerate() {
        let (width, height) = frame.image.dimensions();
        if (width, height) != (projector.width(), projector.height()) {
            return Err(FuseError::ImageSize {
                frame: i,
                width,
                height,
                expected_width: projector.width(),
                expected_height: projector.height(),
            });
        }
    }
    let stamps: Vec<i64> = frames.iter().map(|f| f.stamp_ns).collect();
    let choice = choose_frames(
        &stamps,
        &sweep.scan_stamps_ns,
        options.frame_policy,
        options.max_frame_gap_ns,
    );

    let prepared = projector.prepare();
    // Drawn with a margin so points the raw image sees beyond the rectified one are tested.
    let canvas = Canvas::new(
        projector.width(),
        projector.height(),
        projector.raw_view_margin_px(),
    )?;
    with_reused(&SWEEP, |SweepBuffers { cells, mesh }| {
        cells.fill(sweep, &prepared);
        let silhouette_radius_px = options
            .occlusion
            .silhouette_radius_px
            .unwrap_or_else(|| mesh::guard_radius_px(cells, projector, &options.mesh));
        mesh.fill(cells, projector, &options.mesh, &canvas);
        let size = (projector.width(), projector.height());
        let (seen, sparse_depth) = rayon::join(
            || {
                occlusion::look(
                    cells,
                    mesh,
                    &canvas,
                    &options.occlusion,
                    silhouette_radius_px,
                    size,
                )
            },
            || mesh::sparse_depth(cells, projector),
        );
        let sparse_depth = sparse_depth?;
        let images: Vec<&RgbImage> = frames.iter().map(|f| f.image).collect();
        let (colours, counts) =
            colour_cells(cells, &images, &choice, &prepared, &canvas, &seen.sight);
        Ok(Fusion {
            colours,
            counts,
            depth: seen.depth,
            sparse_depth,
            frames: choice,
            silhouette_radius_px,
        })
    })
}

/// What fusing a sweep needs between its steps, kept by each thread for the next sweep.
#[derive(Default)]
struct SweepBuffers {
    cells: ProjectedSweep,
    mesh: Mesh,
}

thread_local! {
    static SWEEP: RefCell<SweepBuffers> = RefCell::default();
}

/// The dense depth map of `sweep` alone — the meshed returns, rasterised — without the
/// silhouette cleaning [`fuse_sweep`] applies (which needs the guard radius); for depth
/// without colour.
pub fn dense_depth_map(
    sweep: &OrganizedSweep,
    projector: &Projector,
    rule: &MeshRule,
) -> Result<DepthMap, FuseError> {
    rule.validate()?;
    mesh::check_shape(sweep)?;
    let canvas = Canvas::new(projector.width(), projector.height(), 0)?;
    Ok(with_reused(&SWEEP, |SweepBuffers { cells, mesh }| {
        cells.fill(sweep, &projector.prepare());
        mesh.fill(cells, projector, rule, &canvas);
        canvas::drawn_depth(mesh, &canvas)
    }))
}

/// The sparse depth map of `sweep`: each return at its rounded pixel, nearest wins.
pub fn sparse_depth_map(
    sweep: &OrganizedSweep,
    projector: &Projector,
) -> Result<DepthMap, FuseError> {
    mesh::check_shape(sweep)?;
    with_reused(&SWEEP, |SweepBuffers { cells, .. }| {
        cells.fill(sweep, &projector.prepare());
        mesh::sparse_depth(cells, projector)
    })
}
