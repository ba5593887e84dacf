//! The scene's planes: every sweep segmented under the current mechanics, the segments of all
//! sweeps merged into one plane per surface, each plane's points averaged into observations.

use nalgebra::Vector3;

use super::ScannerOptions;
use super::beams::{
    Beam, Recording, SweepBeams, beam_direction, cloud, incidence, point, tilt, window_of,
};
use super::report::PlaneReference;
use crate::planes::{Plane, PlaneSegment, away_from_others, fit_plane, segment_planes};
use scanrig_core::rig::ScannerMechanics;
use scanrig_sweep::{OrganizedSweep, RangeNoise};

/// Segments merge only if their boxes overlap once widened by this (box tops of similar
/// height stand apart).
pub(super) const MERGE_MARGIN_M: f64 = 0.1;

/// A point off a segment's plane by more than this many range σ is another object.
pub(super) const OBJECT_SIGMAS: f64 = 4.0;

/// Planes whose normal is within about 10° of the tilt axis are left out.
pub(super) const AXIS_FACING_COS: f64 = 0.985;

/// A merged plane needs at least this many beams to be fitted.
pub(super) const MIN_PLANE_BEAMS: usize = 30;

/// A point of the fit: a run of neighbouring beams of one scan on one plane, averaged.
///
/// Within one scan the tilt is the same for every beam (up to the few hundred µs between
/// them), and for a fixed tilt the point is linear in the return's scan-plane coordinates, so
/// the mean of the coordinates maps to the mean of the points — exactly the point-to-plane
/// information of the run, with its noise averaged. The fit then handles a few tens of
/// thousands of points instead of every beam.
#[derive(Debug, Clone, Copy)]
pub(super) struct Observation {
    pub(super) recording: usize,
    /// The sweep of the recording it was taken in.
    pub(super) sweep: usize,
    pub(super) beam: Beam,
    /// Beams averaged.
    pub(super) count: usize,
    /// |cos incidence| on its plane when segmented (at least [`MIN_INCIDENCE_FACTOR`]): the
    /// plane's fit weights it by the noise across the surface, σ(ρ)·|cos i| (1 until
    /// segmented).
    pub(super) incidence: f64,
}

/// A plane of the scene: the segments of all sweeps that are one surface.
#[derive(Debug, Clone)]
pub(super) struct Cluster {
    pub(super) plane: Plane,
    /// The union of its segments' boxes, m.
    pub(super) bounds_m: [[f64; 3]; 2],
    pub(super) members: Vec<Observation>,
    pub(super) reference: PlaneReference,
}

/// Whether two boxes overlap once each is widened by `margin_m`.
pub(super) fn overlap(a: &[[f64; 3]; 2], b: &[[f64; 3]; 2], margin_m: f64) -> bool {
    (0..3).all(|i| a[0][i] - margin_m <= b[1][i] && b[0][i] - margin_m <= a[1][i])
}

/// The usable beams of `cells` (a segment, ascending) averaged in runs of at most `block`
/// consecutive columns of one scan, then thinned evenly to at most `max` points.
pub(super) fn observations(
    (recording, sweep_index): (usize, usize),
    sweep: &SweepBeams,
    by_cell: &[usize],
    cells: &[usize],
    block: usize,
    max: usize,
) -> Vec<Observation> {
    let block = block.max(1);
    let width = sweep.width.max(1);
    let mut out: Vec<Observation> = Vec::new();
    let mut run: Vec<Beam> = Vec::new();
    let mut run_key = None;
    let flush = |run: &mut Vec<Beam>, out: &mut Vec<Observation>| {
        if run.is_empty() {
            return;
        }
        let k = run.len() as f64;
        let mut mean = run[0];
        mean.along_m = run.iter().map(|b| b.along_m).sum::<f64>() / k;
        mean.across_m = run.iter().map(|b| b.across_m).sum::<f64>() / k;
        mean.t_s = run.iter().map(|b| b.t_s).sum::<f64>() / k;
        mean.sigma_m = run
            .iter()
            .map(|b| b.sigma_m * b.sigma_m)
            .sum::<f64>()
            .sqrt()
            / k;
        out.push(Observation {
            recording,
            sweep: sweep_index,
            beam: mean,
            count: run.len(),
            incidence: 1.0,
        });
        run.clear();
    };
    for &cell in cells {
        let Some(beam) = by_cell
            .get(cell)
            .and_then(|&i| sweep.beams.get(i))
            .filter(|b| b.usable)
        else {
            continue;
        };
        let key = (cell / width, (cell % width) / block, beam.direction as i8);
        if run_key != Some(key) {
            flush(&mut run, &mut out);
            run_key = Some(key);
        }
        run.push(*beam);
    }
    flush(&mut run, &mut out);
    let stride = out.len().div_ceil(max.max(1)).max(1);
    out.into_iter().step_by(stride).collect()
}

/// Segments every sweep under `m` and merges the segments into the scene's planes; each
/// plane is refitted from all its points. Planes with too few beams are dropped.
pub(super) fn segment(
    data: &[Recording],
    m: &ScannerMechanics,
    options: &ScannerOptions,
) -> Vec<Cluster> {
    use rayon::prelude::*;
    let jobs: Vec<(usize, usize)> = data
        .iter()
        .enumerate()
        .flat_map(|(r, rec)| (0..rec.sweeps.len()).map(move |s| (r, s)))
        .collect();
    let segmented: Vec<Vec<Segment>> = jobs
        .par_iter()
        .map(|&(r, s)| segment_sweep(data, (r, s), m, options))
        .collect();
    let clusters = merge(segmented.into_iter().flatten(), options);
    clusters
        .into_iter()
        .filter(|c| c.members.iter().map(|o| o.count).sum::<usize>() >= MIN_PLANE_BEAMS)
        // A plane facing along the tilt axis (a side wall) tells nothing: a return's y,
        // ρ·sin θ, depends on no mechanics. It would only cost time.
        .filter(|c| c.plane.normal[1].abs() < AXIS_FACING_COS)
        .filter_map(|mut c| {
            let points: Vec<[f64; 3]> = c
                .members
                .iter()
                .filter_map(|o| observation_point(data, m, o))
                .map(Into::into)
                .collect();
            c.plane = fit_plane(&points)?.0;
            // The range noise acts along the beam: across a surface seen at a grazing angle
            // (the far floor) it is a fraction of σ(ρ). Weighting by the distance's own noise
            // gives those points their due and lets the robust loss see what lies off the
            // surface by more than that (the foot of a box face, the wall's bottom row).
            let normal = Vector3::from(c.plane.normal);
            for o in &mut c.members {
                let Some((phi, _)) = tilt(m, window_of(m), &data[o.recording].track, &o.beam)
                else {
                    continue;
                };
                o.incidence = incidence(&normal, &beam_direction(&o.beam, phi));
            }
            Some(c)
        })
        .collect()
}

/// One sweep's plane segment: its plane, its box and its observations.
type Segment = (Plane, [[f64; 3]; 2], Vec<Observation>);

/// The plane segments of sweep `s` of recording `r` under `m`, each without its borders and
/// the cells near other objects.
fn segment_sweep(
    data: &[Recording],
    (r, s): (usize, usize),
    m: &ScannerMechanics,
    options: &ScannerOptions,
) -> Vec<Segment> {
    let rec = &data[r];
    let sweep = &rec.sweeps[s];
    let organized = cloud(m, &rec.track, sweep);
    let mut by_cell = vec![usize::MAX; sweep.rows * sweep.width];
    for (i, beam) in sweep.beams.iter().enumerate() {
        if let Some(slot) = by_cell.get_mut(beam.cell) {
            *slot = i;
        }
    }
    let segments = segment_planes(&organized, &options.planes);
    for seg in &segments {
        tracing::trace!(
            "recording {r} sweep {s}: plane {:?} {:.3} m, {} cells, rms {:.4}",
            seg.plane.normal,
            seg.plane.offset_m,
            seg.cells.len(),
            seg.rms_m
        );
    }
    let inside = away_from_others(&segments, sweep.width, sweep.rows, options.border_cells);
    let inside: Vec<Vec<usize>> = segments
        .iter()
        .zip(inside)
        .map(|(segment, cells)| {
            clear_of_objects(&organized, segment, &cells, sweep, options.object_cells)
        })
        .collect();
    segments
        .into_iter()
        .zip(inside)
        .map(|(segment, inner)| {
            let members = observations(
                (r, s),
                sweep,
                &by_cell,
                &inner,
                options.block_beams,
                options.max_points_per_segment,
            );
            tracing::trace!(
                "recording {r} sweep {s}: {:.3} m: {} cells, {} inside, {} points",
                segment.plane.offset_m,
                segment.cells.len(),
                inner.len(),
                members.len()
            );
            (segment.plane, segment.bounds_m, members)
        })
        .collect()
}

/// `segments` of all sweeps merged into the scene's planes: one surface, one cluster.
fn merge(segments: impl Iterator<Item = Segment>, options: &ScannerOptions) -> Vec<Cluster> {
    let mut clusters: Vec<Cluster> = Vec::new();
    for (plane, bounds_m, members) in segments {
        let same = clusters.iter_mut().find(|c| {
            c.plane.angle_to(&plane) < options.merge_angle_rad
                && (c.plane.offset_m - plane.offset_m).abs() < options.merge_offset_m
                && overlap(&c.bounds_m, &bounds_m, MERGE_MARGIN_M)
        });
        match same {
            Some(cluster) => {
                cluster.members.extend(members);
                let [lo, hi] = &mut cluster.bounds_m;
                for (axis, (l, h)) in lo.iter_mut().zip(hi.iter_mut()).enumerate() {
                    *l = l.min(bounds_m[0][axis]);
                    *h = h.max(bounds_m[1][axis]);
                }
            }
            None => clusters.push(Cluster {
                plane,
                bounds_m,
                members,
                reference: PlaneReference::Free,
            }),
        }
    }
    clusters
}

pub(super) fn observation_point(
    data: &[Recording],
    m: &ScannerMechanics,
    o: &Observation,
) -> Option<Vector3<f64>> {
    let track = &data.get(o.recording)?.track;
    let (phi, _) = tilt(m, window_of(m), track, &o.beam)?;
    Some(point(m, &o.beam, phi))
}

/// The floor among `clusters`: the lowest large plane whose normal is within 15° of
/// vertical, below the scanner.
pub(super) fn find_floor(
    data: &[Recording],
    m: &ScannerMechanics,
    clusters: &[Cluster],
) -> Option<usize> {
    let horizontal: Vec<(usize, f64, usize)> = clusters
        .iter()
        .enumerate()
        .filter(|(_, c)| c.plane.normal[2].abs() > 15_f64.to_radians().cos())
        .filter_map(|(i, c)| {
            let zs: Vec<f64> = c
                .members
                .iter()
                .filter_map(|o| observation_point(data, m, o))
                .map(|p| p.z)
                .collect();
            let mean = zs.iter().sum::<f64>() / zs.len().max(1) as f64;
            (mean < -0.1).then_some((i, mean, c.members.len()))
        })
        .collect();
    let largest = horizontal.iter().map(|h| h.2).max()?;
    horizontal
        .iter()
        .filter(|h| h.2 * 10 >= largest * 3)
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .map(|h| h.0)
}

/// The cells of `cells` (of `segment`) farther than `radius` rows and columns from any point
/// of `cloud` that lies off the segment's plane by more than [`OBJECT_SIGMAS`] range σ (and
/// twice the inlier distance): the foot of a box standing on the floor lies within the inlier
/// distance and joins the floor's segment, but the box above it does not, and keeping clear
/// of it keeps the foot out.
pub(super) fn clear_of_objects(
    cloud: &OrganizedSweep,
    segment: &PlaneSegment,
    cells: &[usize],
    sweep: &SweepBeams,
    radius: usize,
) -> Vec<usize> {
    let (width, rows) = (sweep.width, sweep.rows);
    if radius == 0 || width == 0 {
        return cells.to_vec();
    }
    let plane = &segment.plane;
    let object: Vec<bool> = cloud
        .points_m
        .iter()
        .map(|p| {
            if !p[0].is_finite() {
                return false;
            }
            let q = p.map(f64::from);
            let range = q[0].hypot(q[1]).hypot(q[2]);
            let limit = (OBJECT_SIGMAS * RangeNoise::default().sigma_m(range)).max(0.08);
            plane.distance_m(q).abs() > limit
        })
        .collect();
    // Dilate by `radius` along rows, then along columns.
    let mut along = vec![false; object.len()];
    for r in 0..rows {
        let mut last: Option<usize> = None;
        for c in 0..width {
            if object[r * width + c] {
                last = Some(c);
            }
            if last.is_some_and(|l| c - l <= radius) {
                along[r * width + c] = true;
            }
        }
        let mut next: Option<usize> = None;
        for c in (0..width).rev() {
            if object[r * width + c] {
                next = Some(c);
            }
            if next.is_some_and(|n| n - c <= radius) {
                along[r * width + c] = true;
            }
        }
    }
    let near = |cell: usize| {
        let (r, c) = (cell / width, cell % width);
        let lo = r.saturating_sub(radius);
        let hi = (r + radius).min(rows.saturating_sub(1));
        (lo..=hi).any(|rr| along.get(rr * width + c).copied().unwrap_or(false))
    };
    cells.iter().copied().filter(|&c| !near(c)).collect()
}
