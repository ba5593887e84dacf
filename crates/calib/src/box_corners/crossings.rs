//! Where a face's scan lines leave it: the face's outline from the scanner's grid, free of
//! the range noise (the beams' directions place each crossing, not their ranges).

use nalgebra::Vector3;

use super::{FittedFace, Returns};

/// A place where a scan line leaves a face: on the face's plane, half a step past its last
/// return there, towards the next beam, which misses the face.
#[derive(Debug, Clone, Copy)]
pub(super) struct Crossing {
    /// Rig frame, m.
    pub point: Vector3<f64>,
    /// From the last return's sight line to the next beam's, on the plane: the crossing is
    /// uniform over it, so its error is uniform over ± half of it.
    pub step: Vector3<f64>,
}

/// Every crossing of the face `members` (indices into `returns`) on `plane`: a return of the
/// face whose next beam — along its scan line or across scan lines — misses the face (no
/// return, or one behind the plane by more than `band_m`) while the beam before it is on the
/// face. A next beam that hits something nearer is an occlusion, not the face's end, and
/// gives no crossing. The step is taken on the plane between the two beams' sight lines (from
/// the rig's origin, close enough to the laser's for a half step). Empty without scan lines.
pub(super) fn crossings(
    returns: &Returns,
    members: &[usize],
    plane: &FittedFace,
    band_m: f64,
) -> Vec<Crossing> {
    if returns.cells.is_empty() {
        return Vec::new();
    }
    let on_plane = |p: Vector3<f64>| sight_line_on_plane(plane, p);
    let cells: std::collections::HashSet<(usize, usize, usize)> =
        members.iter().map(|&i| returns.cells[i]).collect();
    let member = |s: usize, r: isize, c: isize| {
        usize::try_from(r)
            .ok()
            .zip(usize::try_from(c).ok())
            .is_some_and(|(r, c)| cells.contains(&(s, r, c)))
    };
    let mut found = Vec::new();
    for &i in members {
        let (s, row, column) = returns.cells[i];
        let (row, column) = (row as isize, column as isize);
        for (dr, dc) in [(0, 1), (0, -1), (1, 0), (-1, 0)] {
            if !member(s, row - dr, column - dc) || member(s, row + dr, column + dc) {
                continue;
            }
            let missed = match returns.at(s, row + dr, column + dc) {
                None => continue,
                Some(None) => true,
                Some(Some(next)) => {
                    on_plane(next).is_some_and(|hit| next.norm() > hit.norm() + band_m)
                }
            };
            if !missed {
                continue;
            }
            let previous = returns.at(s, row - dr, column - dc).flatten();
            if let (Some(this), Some(previous)) = (
                on_plane(Vector3::from(returns.points[i])),
                previous.and_then(on_plane),
            ) {
                let step = this - previous;
                found.push(Crossing {
                    point: this + 0.5 * step,
                    step,
                });
            }
        }
    }
    found
}

/// Where the sight line from the rig's origin through `p` meets `plane` (`None` when it
/// grazes it): a return placed by its beam's direction alone, free of the range noise, which
/// moves a return seen at grazing incidence far across its face.
pub(super) fn sight_line_on_plane(plane: &FittedFace, p: Vector3<f64>) -> Option<Vector3<f64>> {
    let d = p.try_normalize(1e-9)?;
    let cos = Vector3::from(plane.normal).dot(&d);
    (cos.abs() > 0.1).then(|| d * (plane.offset_m / cos))
}

/// A face whose end along an edge is sought: its plane, the edge's foot near the anchor,
/// the edge direction pointing outward (towards the end) and the outermost return's place
/// along it (m from the foot), and the inlier band.
pub(super) struct FaceEnd<'p> {
    pub plane: &'p FittedFace,
    pub foot: Vector3<f64>,
    pub edge: Vector3<f64>,
    pub near_m: f64,
    pub band_m: f64,
}

/// Crossings farther than this from the outermost return are other boundaries, m.
const CROSSING_REACH_M: f64 = 0.05;
/// Crossings a face's end needs.
const MIN_CROSSINGS: usize = 3;

/// Where a face ends along its edge, from its [`crossings`]: one counts when its step runs
/// along the edge (it crosses the boundary sought, not the face's sides) and lies within
/// [`CROSSING_REACH_M`] of the outermost return; the end is their median-centred mean (m
/// along the edge, outward) with its σ, each crossing's being |step·edge|/√12. `None`
/// without scan lines or with fewer than [`MIN_CROSSINGS`].
pub(super) fn face_end_from_crossings(
    returns: &Returns,
    members: &[usize],
    face: &FaceEnd,
) -> Option<(f64, f64)> {
    let mut along: Vec<(f64, f64)> = crossings(returns, members, face.plane, face.band_m)
        .into_iter()
        .filter_map(|c| {
            let along_step = c.step.dot(&face.edge);
            let at = (c.point - face.foot).dot(&face.edge);
            (along_step >= 0.5 * c.step.norm() && (at - face.near_m).abs() <= CROSSING_REACH_M)
                .then_some((at, along_step))
        })
        .collect();
    if along.len() < MIN_CROSSINGS {
        return None;
    }
    along.sort_by(|a, b| a.0.total_cmp(&b.0));
    let median = along[along.len() / 2].0;
    let widest = along.iter().map(|c| c.1).fold(0.0, f64::max);
    let kept: Vec<&(f64, f64)> = along
        .iter()
        .filter(|c| (c.0 - median).abs() <= widest)
        .collect();
    let k = kept.len() as f64;
    let end = kept.iter().map(|c| c.0).sum::<f64>() / k;
    let variance = kept.iter().map(|c| c.1 * c.1 / 12.0).sum::<f64>() / (k * k);
    Some((end, variance.sqrt()))
}
