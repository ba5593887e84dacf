//! Plane segmentation of organized sweeps: the large flat surfaces (floor, walls, box faces)
//! a scanner calibration measures planarity on.
//!
//! [`segment_planes`] runs RANSAC on the points of one [`OrganizedSweep`], then grows the
//! winning hypothesis as a region over the grid: only inliers connected to each other through
//! grid neighbours count, so two separate surfaces that happen to lie near one plane (a box
//! top and a distant shelf) do not become one segment, and the plane is refitted by least
//! squares before each growth. The largest plane is taken out and the search repeats on what
//! is left. [`fit_plane`] is the least-squares plane of a point set (the smallest
//! eigenvector of its scatter matrix, [`scanrig_core::numerics::plane`]).
//!
//! Sampling is deterministic (a seeded generator), so a calibration is reproducible.

use nalgebra::Vector3;

pub use scanrig_core::numerics::plane::{Plane, fit_plane};
use scanrig_core::numerics::ransac::cheapest;
use scanrig_core::numerics::rng::SplitMix64;
use scanrig_sweep::OrganizedSweep;

/// How [`segment_planes`] searches.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlaneOptions {
    /// A point within this distance of a plane is an inlier, m. Of the order of the range
    /// noise (the URG: 10 mm, 1 % beyond 1 m) plus what wrong mechanics bend a surface by.
    pub distance_m: f64,
    /// Segments with fewer points are not planes worth fitting (and end the search).
    pub min_points: usize,
    /// At most this many planes per sweep.
    pub max_planes: usize,
    /// RANSAC hypotheses per plane.
    pub iterations: usize,
    /// Points each hypothesis is scored on (a strided sample of what is left): scoring every
    /// point of a 50 000-point sweep for every hypothesis is wasted work.
    pub score_sample: usize,
    /// Planes closer than this to the rig's origin (the tilt axis) are refused. Every scan
    /// lies in its own scan plane, through the mirror; a run of scans at nearly the same tilt
    /// looks like a plane through the scanner to RANSAC, but it is no surface.
    pub min_offset_m: f64,
    /// Seed of the sampling.
    pub seed: u64,
}

impl Default for PlaneOptions {
    fn default() -> Self {
        PlaneOptions {
            distance_m: 0.04,
            min_points: 80,
            max_planes: 24,
            iterations: 400,
            score_sample: 3000,
            min_offset_m: 0.25,
            seed: 0x5ca1_ab1e,
        }
    }
}

/// One plane found in a sweep.
#[derive(Debug, Clone, PartialEq)]
pub struct PlaneSegment {
    /// The least-squares plane of its points.
    pub plane: Plane,
    /// The axis-aligned box of its points, m: min and max corners.
    pub bounds_m: [[f64; 3]; 2],
    /// Its cells in the sweep's grid (`row * width + column`), ascending.
    pub cells: Vec<usize>,
    /// RMS distance of its points from the plane, m.
    pub rms_m: f64,
}

/// The large planes of `cloud`, largest first. Cells belong to one segment at most.
pub fn segment_planes(cloud: &OrganizedSweep, options: &PlaneOptions) -> Vec<PlaneSegment> {
    let points: Vec<Option<[f64; 3]>> = cloud
        .points_m
        .iter()
        .map(|p| p[0].is_finite().then(|| p.map(f64::from)))
        .collect();
    let width = cloud.width.max(1);
    let mut free: Vec<bool> = points.iter().map(Option::is_some).collect();
    let mut rng = SplitMix64::new(options.seed);
    let mut segments = Vec::new();
    let mut attempts = 0;
    while segments.len() < options.max_planes && attempts < 2 * options.max_planes {
        attempts += 1;
        let remaining: Vec<usize> = (0..points.len()).filter(|&i| free[i]).collect();
        if remaining.len() < options.min_points.max(3) {
            break;
        }
        let Some(hypothesis) = ransac(&points, &remaining, options, &mut rng) else {
            break;
        };
        let Some(segment) = grow(&points, &free, width, hypothesis, options) else {
            break;
        };
        if segment.cells.len() < options.min_points {
            break;
        }
        if segment.plane.offset_m < options.min_offset_m {
            // The refit drifted to a scan-plane fan: take its cells out of the search, but
            // it is no plane.
            for &cell in &segment.cells {
                free[cell] = false;
            }
            continue;
        }
        for &cell in &segment.cells {
            free[cell] = false;
        }
        segments.push(segment);
    }
    segments
}

/// The hypothesis with the most inliers among a strided sample of `remaining`.
fn ransac(
    points: &[Option<[f64; 3]>],
    remaining: &[usize],
    options: &PlaneOptions,
    rng: &mut SplitMix64,
) -> Option<Plane> {
    let stride = (remaining.len() / options.score_sample.max(1)).max(1);
    let sample: Vec<[f64; 3]> = remaining
        .iter()
        .step_by(stride)
        .filter_map(|&i| points[i])
        .collect();
    let draw = |rng: &mut SplitMix64| {
        let mut pick = || points[remaining[rng.below(remaining.len() as u64) as usize]];
        let (Some(a), Some(b), Some(c)) = (pick(), pick(), pick()) else {
            return None;
        };
        let (a, b, c) = (Vector3::from(a), Vector3::from(b), Vector3::from(c));
        let normal = (b - a).cross(&(c - a));
        // Nearly collinear triples give a normal dominated by noise.
        if normal.norm() < 1e-3 * (b - a).norm() * (c - a).norm() {
            return None;
        }
        Plane::through(normal.into(), a.into()).filter(|p| p.offset_m >= options.min_offset_m)
    };
    // Plain RANSAC: the most inliers.
    let cost = |plane: &Plane| {
        -(sample
            .iter()
            .filter(|p| plane.distance_m(**p).abs() < options.distance_m)
            .count() as f64)
    };
    cheapest(rng, options.iterations, draw, cost).map(|(_, plane)| plane)
}

/// The largest grid-connected set of free inliers of `plane`, refitted and grown again (twice)
/// so the segment is the surface's, not the hypothesis's.
fn grow(
    points: &[Option<[f64; 3]>],
    free: &[bool],
    width: usize,
    mut plane: Plane,
    options: &PlaneOptions,
) -> Option<PlaneSegment> {
    let mut cells = Vec::new();
    let mut rms_m = 0.0;
    for _ in 0..3 {
        let inlier: Vec<bool> = points
            .iter()
            .zip(free)
            .map(|(p, &f)| f && p.is_some_and(|p| plane.distance_m(p).abs() < options.distance_m))
            .collect();
        cells = largest_component(&inlier, width);
        let members: Vec<[f64; 3]> = cells.iter().filter_map(|&i| points[i]).collect();
        let (refit, rms) = fit_plane(&members)?;
        plane = refit;
        rms_m = rms;
    }
    let bounds_m = bounds(cells.iter().filter_map(|&i| points[i]));
    Some(PlaneSegment {
        plane,
        bounds_m,
        cells,
        rms_m,
    })
}

/// The axis-aligned box of `points`: min and max corners.
pub fn bounds(points: impl Iterator<Item = [f64; 3]>) -> [[f64; 3]; 2] {
    points.fold(
        [[f64::INFINITY; 3], [f64::NEG_INFINITY; 3]],
        |[lo, hi], p| {
            [
                [lo[0].min(p[0]), lo[1].min(p[1]), lo[2].min(p[2])],
                [hi[0].max(p[0]), hi[1].max(p[1]), hi[2].max(p[2])],
            ]
        },
    )
}

/// Which cells of `segments` (of one grid `width` wide and `rows` high) have no cell of
/// another segment within `radius` rows and columns: each segment without its rim where it
/// meets another. Where two surfaces meet, the points of one within the inlier distance of
/// the other join whichever was found first; they lie along that border, and leaving it out
/// keeps them from a fit that would take them for the plane's. (Holes from noise or
/// unsegmented objects do not erode a segment.)
pub fn away_from_others(
    segments: &[PlaneSegment],
    width: usize,
    rows: usize,
    radius: usize,
) -> Vec<Vec<usize>> {
    let mut label = vec![usize::MAX; width * rows];
    for (k, segment) in segments.iter().enumerate() {
        for &c in &segment.cells {
            if let Some(l) = label.get_mut(c) {
                *l = k;
            }
        }
    }
    let r = radius as i64;
    segments
        .iter()
        .enumerate()
        .map(|(k, segment)| {
            segment
                .cells
                .iter()
                .copied()
                .filter(|&cell| {
                    let (row, column) =
                        ((cell / width.max(1)) as i64, (cell % width.max(1)) as i64);
                    (-r..=r).all(|dr| {
                        (-r..=r).all(|dc| {
                            let (nr, nc) = (row + dr, column + dc);
                            if nr < 0 || nc < 0 || nr as usize >= rows || nc as usize >= width {
                                return true;
                            }
                            let other = label[nr as usize * width + nc as usize];
                            other == usize::MAX || other == k
                        })
                    })
                })
                .collect()
        })
        .collect()
}

/// The largest 8-connected component of the `true` cells of a grid `width` wide, ascending.
fn largest_component(member: &[bool], width: usize) -> Vec<usize> {
    let rows = member.len().div_ceil(width);
    let mut seen = vec![false; member.len()];
    let mut best: Vec<usize> = Vec::new();
    let mut stack = Vec::new();
    for start in 0..member.len() {
        if !member[start] || seen[start] {
            continue;
        }
        let mut component = Vec::new();
        seen[start] = true;
        stack.push(start);
        while let Some(cell) = stack.pop() {
            component.push(cell);
            let (r, c) = (cell / width, cell % width);
            for dr in -1i64..=1 {
                for dc in -1i64..=1 {
                    let (nr, nc) = (r as i64 + dr, c as i64 + dc);
                    if nr < 0 || nc < 0 || nr >= rows as i64 || nc >= width as i64 {
                        continue;
                    }
                    let next = nr as usize * width + nc as usize;
                    if next < member.len() && member[next] && !seen[next] {
                        seen[next] = true;
                        stack.push(next);
                    }
                }
            }
        }
        if component.len() > best.len() {
            best = component;
        }
    }
    best.sort_unstable();
    best
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A grid looking at a floor (z = −0.6) in its lower rows and a wall (x = 3) above, with
    /// a little deterministic noise.
    fn room() -> OrganizedSweep {
        let (rows, width) = (60, 80);
        let mut points_m = Vec::new();
        for r in 0..rows {
            for c in 0..width {
                let y = -1.0 + 2.0 * c as f64 / width as f64;
                let wiggle = 0.003 * (((r * 31 + c * 17) % 7) as f64 - 3.0) / 3.0;
                let p = if r < 30 {
                    [1.0 + 2.0 * r as f64 / 30.0, y, -0.6 + wiggle]
                } else {
                    [3.0 + wiggle, y, -0.6 + (r - 30) as f64 * 0.04]
                };
                points_m.push(p.map(|v| v as f32));
            }
        }
        points_m[5] = [f32::NAN; 3];
        OrganizedSweep {
            index: 0,
            width,
            first_step: 0,
            scan_stamps_ns: vec![0; rows],
            points_m,
            time_s: vec![0.0; rows * width],
            intensity: None,
        }
    }

    #[test]
    fn finds_the_floor_and_the_wall() {
        let cloud = room();
        let segments = segment_planes(&cloud, &PlaneOptions::default());
        assert_eq!(segments.len(), 2, "{segments:?}");
        let floor = segments
            .iter()
            .find(|s| s.plane.normal[2].abs() > 0.99)
            .expect("a floor");
        let wall = segments
            .iter()
            .find(|s| s.plane.normal[0].abs() > 0.99)
            .expect("a wall");
        assert!((floor.plane.offset_m - 0.6).abs() < 0.01, "{floor:?}");
        assert!((wall.plane.offset_m - 3.0).abs() < 0.01, "{wall:?}");
        assert!(floor.cells.len() + wall.cells.len() >= 60 * 80 - 1 - 200);
        assert!(
            floor.rms_m < 0.01 && wall.rms_m < 0.01,
            "{floor:?} {wall:?}"
        );
        assert!(!floor.cells.contains(&5), "a NaN cell is in no segment");
    }

    #[test]
    fn borders_between_segments_are_left_out() {
        // Two segments side by side in a 3×8 grid (columns 0–3 and 4–7), a hole in the first.
        let segment = |columns: std::ops::Range<usize>| PlaneSegment {
            plane: Plane {
                normal: [1.0, 0.0, 0.0],
                offset_m: 1.0,
            },
            bounds_m: [[0.0; 3]; 2],
            cells: (0..3)
                .flat_map(|r| columns.clone().map(move |c| r * 8 + c))
                .filter(|&c| c != 9)
                .collect(),
            rms_m: 0.0,
        };
        let kept = away_from_others(&[segment(0..4), segment(4..8)], 8, 3, 1);
        let columns = |cells: &[usize]| {
            let mut c: Vec<usize> = cells.iter().map(|c| c % 8).collect();
            c.sort_unstable();
            c.dedup();
            c
        };
        assert_eq!(
            columns(&kept[0]),
            [0, 1, 2],
            "the hole at cell 9 erodes nothing"
        );
        assert_eq!(kept[0].len(), 8);
        assert_eq!(columns(&kept[1]), [5, 6, 7]);
    }

    #[test]
    fn an_empty_cloud_has_no_planes() {
        let mut cloud = room();
        cloud.points_m.iter_mut().for_each(|p| *p = [f32::NAN; 3]);
        assert!(segment_planes(&cloud, &PlaneOptions::default()).is_empty());
    }
}
