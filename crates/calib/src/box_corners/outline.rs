//! A corner of one face alone: where two straight sides of its outline meet at a right
//! angle. The laser often sees a box's back corners only over its top (the sides there
//! face away), and a front corner whose faces a nearer box hides; the top's outline, traced
//! by where the scan lines leave it ([`crossings`]), still has the corner.

use nalgebra::{Matrix2, SymmetricEigen, Vector2, Vector3};

use super::crossings::{Crossing, crossings, sight_line_on_plane};
use super::{CornerKind, ExtractedCorner, FittedFace, Returns};
use scanrig_core::numerics::rng::SplitMix64;

/// Crossings each side needs.
const MIN_SIDE_CROSSINGS: usize = 6;
/// The shortest stretch of each side the crossings must cover, m: a few crossings bunched
/// in one spot do not give a direction.
const MIN_SIDE_LENGTH_M: f64 = 0.06;
/// Of a side's crossings, at least this share lies on one side of the corner (an L, not
/// a cross or a T).
const ONE_SIDED_SHARE: f64 = 0.85;
/// Of the face's returns within [`QUADRANT_REACH_M`] of the corner, at least this share
/// lies inside the quadrant its two sides open (the face is on the corner's inside).
const INSIDE_SHARE: f64 = 0.9;
const QUADRANT_REACH_M: f64 = 0.10;
/// Line hypotheses tried.
const HYPOTHESES: usize = 400;

/// The corner of the face `members` (indices into `returns`) on `plane` where the
/// best-supported pair of perpendicular straight sides of its outline meets within `reach_m`
/// of `anchor`; `None` without scan lines or without such a pair of sides.
///
/// Each crossing lies within half a step of its side (uniformly, along the step), so a side
/// is the line within that tolerance of the most crossings; the two sides are fitted
/// together, exactly perpendicular (a box's face is a rectangle). The corner's covariance
/// takes each side's offset from its crossings (σ² = mean (step·normal)²/12 over n) and the
/// plane's along its normal; the sides' direction error (their lever over the few
/// centimetres to the corner) is left out.
pub(super) fn outline_corner(
    returns: &Returns,
    members: &[usize],
    plane: &FittedFace,
    band_m: f64,
    anchor: Vector3<f64>,
    reach_m: f64,
) -> Option<ExtractedCorner> {
    let found = crossings(returns, members, plane, band_m);
    if found.len() < 2 * MIN_SIDE_CROSSINGS {
        return None;
    }
    let frame = PlaneFrame::of(plane);
    let flat: Vec<FlatCrossing> = found.iter().map(|c| frame.flatten(c)).collect();
    let mut steps: Vec<f64> = flat.iter().map(|c| c.step.norm()).collect();
    steps.sort_by(f64::total_cmp);
    let tolerance = (0.6 * steps[steps.len() / 2]).max(0.005);
    let anchor_2d = frame.to_2d(anchor);
    let mut rng = SplitMix64::new(0x71e5);
    let mut best: Option<(usize, Sides)> = None;
    for _ in 0..HYPOTHESES {
        let pick = rng.sample(flat.len(), 2);
        let (p, q) = (flat[pick[0]].point, flat[pick[1]].point);
        let Some(direction) = (q - p).try_normalize(1e-9) else {
            continue;
        };
        if (q - p).norm() < 3.0 * tolerance {
            continue;
        }
        let Some(sides) = Sides::around(&flat, p, direction, tolerance) else {
            continue;
        };
        let support = sides.first.len() + sides.second.len();
        if (sides.corner - anchor_2d).norm() <= reach_m
            && best.as_ref().is_none_or(|b| support > b.0)
        {
            best = Some((support, sides));
        }
    }
    let (_, mut sides) = best?;
    for _ in 0..3 {
        sides = sides.refit(&flat, tolerance)?;
    }
    // The face's returns placed by their sight lines (the range noise would move them
    // across a face seen at grazing incidence by centimetres).
    let face: Vec<Vector2<f64>> = members
        .iter()
        .filter_map(|&i| sight_line_on_plane(plane, Vector3::from(returns.points[i])))
        .map(|p| frame.to_2d(p))
        .collect();
    if !sides.valid(&flat, &face, tolerance) {
        return None;
    }
    let corner = frame.to_3d(sides.corner);
    let var_along = |indices: &[usize], across: Vector2<f64>| {
        indices
            .iter()
            .map(|&i| flat[i].step.dot(&across).powi(2) / 12.0)
            .sum::<f64>()
            / (indices.len() as f64).powi(2)
    };
    let (d, e) = (sides.direction, perpendicular(sides.direction));
    let position_m = [corner[0], corner[1], corner[2]];
    let cov = var_along(&sides.first, e) * frame.lift(e) * frame.lift(e).transpose()
        + var_along(&sides.second, d) * frame.lift(d) * frame.lift(d).transpose()
        + plane.variance_at_m2(position_m) * frame.normal * frame.normal.transpose();
    Some(ExtractedCorner {
        position_m,
        covariance_m2: std::array::from_fn(|r| std::array::from_fn(|c| cov[(r, c)])),
        kind: CornerKind::FaceOutline,
        planes: vec![*plane],
        seed_distance_m: 0.0,
    })
}

/// In-plane coordinates: the plane's centroid and two axes.
struct PlaneFrame {
    origin: Vector3<f64>,
    axes: [Vector3<f64>; 2],
    normal: Vector3<f64>,
}

/// A crossing in [`PlaneFrame`] coordinates.
struct FlatCrossing {
    point: Vector2<f64>,
    step: Vector2<f64>,
}

impl PlaneFrame {
    fn of(plane: &FittedFace) -> PlaneFrame {
        let normal = Vector3::from(plane.normal);
        let first = Vector3::from(plane.axes[0]);
        PlaneFrame {
            origin: Vector3::from(plane.centroid_m),
            axes: [first, normal.cross(&first)],
            normal,
        }
    }

    fn to_2d(&self, p: Vector3<f64>) -> Vector2<f64> {
        let d = p - self.origin;
        Vector2::new(d.dot(&self.axes[0]), d.dot(&self.axes[1]))
    }

    fn lift(&self, v: Vector2<f64>) -> Vector3<f64> {
        v[0] * self.axes[0] + v[1] * self.axes[1]
    }

    fn to_3d(&self, p: Vector2<f64>) -> Vector3<f64> {
        self.origin + self.lift(p)
    }

    fn flatten(&self, c: &Crossing) -> FlatCrossing {
        FlatCrossing {
            point: self.to_2d(c.point),
            step: Vector2::new(c.step.dot(&self.axes[0]), c.step.dot(&self.axes[1])),
        }
    }
}

fn perpendicular(d: Vector2<f64>) -> Vector2<f64> {
    Vector2::new(-d[1], d[0])
}

/// Two perpendicular sides: the first along `direction`, the second across it, meeting at
/// `corner`; each with the crossings (indices) within tolerance of it.
#[derive(Debug, Clone)]
struct Sides {
    direction: Vector2<f64>,
    corner: Vector2<f64>,
    first: Vec<usize>,
    second: Vec<usize>,
}

impl Sides {
    /// The side through `p` along `direction`, and across it the line at the densest place
    /// of the remaining crossings.
    fn around(
        flat: &[FlatCrossing],
        p: Vector2<f64>,
        direction: Vector2<f64>,
        tolerance: f64,
    ) -> Option<Sides> {
        let across = perpendicular(direction);
        let (first, rest): (Vec<usize>, Vec<usize>) =
            (0..flat.len()).partition(|&i| (flat[i].point - p).dot(&across).abs() < tolerance);
        if first.len() < MIN_SIDE_CROSSINGS || rest.len() < MIN_SIDE_CROSSINGS {
            return None;
        }
        // The second side: the window of width 2·tolerance along `direction` holding the
        // most of the rest.
        let mut along: Vec<(f64, usize)> = rest
            .iter()
            .map(|&i| ((flat[i].point - p).dot(&direction), i))
            .collect();
        along.sort_by(|a, b| a.0.total_cmp(&b.0));
        let (mut start, mut widest) = (0, (0, 0));
        for end in 0..along.len() {
            while along[end].0 - along[start].0 > 2.0 * tolerance {
                start += 1;
            }
            if end + 1 - start > widest.1 - widest.0 {
                widest = (start, end + 1);
            }
        }
        let second: Vec<usize> = along[widest.0..widest.1].iter().map(|a| a.1).collect();
        if second.len() < MIN_SIDE_CROSSINGS {
            return None;
        }
        let at = second
            .iter()
            .map(|&i| (flat[i].point - p).dot(&direction))
            .sum::<f64>()
            / second.len() as f64;
        Some(Sides {
            direction,
            corner: p + at * direction,
            first,
            second,
        })
    }

    /// Both sides refitted together on their crossings, exactly perpendicular (the first's
    /// centred points and the second's turned by 90° share one principal direction), and the
    /// crossings reassigned.
    fn refit(&self, flat: &[FlatCrossing], tolerance: f64) -> Option<Sides> {
        let mean = |indices: &[usize]| {
            indices
                .iter()
                .fold(Vector2::zeros(), |a, &i| a + flat[i].point)
                / indices.len().max(1) as f64
        };
        let (m1, m2) = (mean(&self.first), mean(&self.second));
        let mut scatter = Matrix2::zeros();
        for &i in &self.first {
            let d = flat[i].point - m1;
            scatter += d * d.transpose();
        }
        for &i in &self.second {
            let d = flat[i].point - m2;
            let turned = Vector2::new(d[1], -d[0]);
            scatter += turned * turned.transpose();
        }
        let eigen = SymmetricEigen::new(scatter);
        let k = if eigen.eigenvalues[0] > eigen.eigenvalues[1] {
            0
        } else {
            1
        };
        let mut direction: Vector2<f64> = eigen.eigenvectors.column(k).into_owned();
        if direction.dot(&self.direction) < 0.0 {
            direction = -direction;
        }
        let across = perpendicular(direction);
        let corner = m1 + (m2 - m1).dot(&direction) * direction;
        let (first, rest): (Vec<usize>, Vec<usize>) =
            (0..flat.len()).partition(|&i| (flat[i].point - corner).dot(&across).abs() < tolerance);
        let second: Vec<usize> = rest
            .into_iter()
            .filter(|&i| (flat[i].point - corner).dot(&direction).abs() < tolerance)
            .collect();
        (first.len() >= MIN_SIDE_CROSSINGS && second.len() >= MIN_SIDE_CROSSINGS).then_some(Sides {
            direction,
            corner,
            first,
            second,
        })
    }

    /// An L: each side's crossings run one way from the corner, over
    /// [`MIN_SIDE_LENGTH_M`] at least, and the face (its returns in plane coordinates) lies
    /// in the quadrant they open.
    fn valid(&self, flat: &[FlatCrossing], face: &[Vector2<f64>], tolerance: f64) -> bool {
        let ray = |indices: &[usize], along: Vector2<f64>| -> Option<Vector2<f64>> {
            let t: Vec<f64> = indices
                .iter()
                .map(|&i| (flat[i].point - self.corner).dot(&along))
                .collect();
            let positive = t.iter().filter(|&&v| v > 0.0).count() as f64 / t.len() as f64;
            let sign = if positive >= 0.5 { 1.0 } else { -1.0 };
            let share = positive.max(1.0 - positive);
            let length = t.iter().map(|v| v * sign).fold(0.0, f64::max);
            (share >= ONE_SIDED_SHARE && length >= MIN_SIDE_LENGTH_M).then(|| sign * along)
        };
        let (Some(r1), Some(r2)) = (
            ray(&self.first, self.direction),
            ray(&self.second, perpendicular(self.direction)),
        ) else {
            return false;
        };
        let near: Vec<Vector2<f64>> = face
            .iter()
            .map(|p| p - self.corner)
            .filter(|d| d.norm() <= QUADRANT_REACH_M)
            .collect();
        let inside = near
            .iter()
            .filter(|d| d.dot(&r1) > -tolerance && d.dot(&r2) > -tolerance)
            .count();
        !near.is_empty() && inside as f64 >= INSIDE_SHARE * near.len() as f64
    }
}
