//! The corner around one anchor: the patch's faces, then the ways a corner shows in them,
//! tried in order (see the module docs, steps 4–6): three faces meeting, two faces and the
//! end of one, one face's outline.

use nalgebra::{Matrix3, Vector3};

use super::crossings::{FaceEnd, face_end_from_crossings};
use super::faces::{Segment, segment};
use super::outline::outline_corner;
use super::square::{intersect, square_up};
use super::{CornerError, CornerKind, CornerOptions, CornerSeed, ExtractedCorner, Returns};

/// A triple of faces counts only where each has points within this many inlier bands of
/// the intersection: it is a corner of the box, not where extended planes happen to meet.
const SUPPORT_BANDS: f64 = 4.0;

/// A face's end is taken at its third outermost return along the edge (this many skipped),
/// so that one stray point does not decide.
const STRAY_RETURNS: usize = 2;

/// A face end this close to the patch's rim, m, is the rim's, not the face's (the floor
/// reaches past every patch).
const RIM_MARGIN_M: f64 = 0.03;

/// The URG's beam step, about 360°/1024, degrees.
const BEAM_STEP_DEG: f64 = 0.352;

/// Without scan lines a face ends at its outermost return: that return's inset and mixed
/// returns are allowed for by this fraction of the beam spacing at the corner's range (a
/// conservative σ of the end along the edge).
const OUTERMOST_RETURN_STEPS: f64 = 0.3;

/// The points around one anchor and the faces among them.
struct Patch<'a> {
    returns: &'a Returns<'a>,
    anchor: Vector3<f64>,
    /// Indices into `returns` of the patch's points.
    in_patch: Vec<usize>,
    points: Vec<[f64; 3]>,
    /// The inlier band of the patch's range noise, m.
    band: f64,
    faces: Vec<Segment>,
}

impl<'a> Patch<'a> {
    /// The returns within [`CornerOptions::patch_radius_m`] of `anchor`, and their faces;
    /// too few points for three faces is an error.
    fn around(
        returns: &'a Returns<'a>,
        anchor: Vector3<f64>,
        options: &CornerOptions,
    ) -> Result<Self, CornerError> {
        let in_patch: Vec<usize> = (0..returns.len())
            .filter(|&i| {
                (Vector3::from(returns.points[i]) - anchor).norm() <= options.patch_radius_m
            })
            .collect();
        let points: Vec<[f64; 3]> = in_patch.iter().map(|&i| returns.points[i]).collect();
        let needed = 3 * options.min_plane_points;
        if points.len() < needed {
            return Err(CornerError::TooFewPoints {
                found: points.len(),
                needed,
                radius_m: options.patch_radius_m,
            });
        }
        let mut ranges: Vec<f64> = points.iter().map(|p| Vector3::from(*p).norm()).collect();
        ranges.sort_by(f64::total_cmp);
        let range = ranges[ranges.len() / 2];
        let band =
            options.inlier_sigmas * options.noise_floor_m.max(options.noise_fraction * range);
        let faces = segment(&points, band, options);
        for s in &faces {
            tracing::debug!(
                normal = ?s.plane.normal,
                offset_m = s.plane.offset_m,
                points = s.members.len(),
                rms_m = s.plane.rms_m,
                "plane near the corner seed"
            );
        }
        Ok(Patch {
            returns,
            anchor,
            in_patch,
            points,
            band,
            faces,
        })
    }

    /// The indices into `returns` of a face's members.
    fn returns_of(&self, face: &Segment) -> Vec<usize> {
        face.members.iter().map(|&k| self.in_patch[k]).collect()
    }
}

/// One way a corner shows in a patch: the corner nearest the seed, if any.
type Strategy = fn(&Patch, &CornerSeed, &CornerOptions) -> Option<ExtractedCorner>;

/// The strategies, most trusted first.
const STRATEGIES: [Strategy; 3] = [three_planes, two_planes_and_end, face_outline];

/// The corner nearest `seed` among the faces around `anchor`: the first strategy that finds
/// one decides.
pub(super) fn corner_near(
    returns: &Returns,
    anchor: Vector3<f64>,
    seed: &CornerSeed,
    options: &CornerOptions,
) -> Result<ExtractedCorner, CornerError> {
    let patch = Patch::around(returns, anchor, options)?;
    if let Some(corner) = STRATEGIES
        .iter()
        .find_map(|strategy| strategy(&patch, seed, options))
    {
        return Ok(corner);
    }
    let planes = patch.faces.len();
    Err(if planes < 2 {
        CornerError::TooFewPlanes { planes }
    } else {
        CornerError::NoCorner {
            planes,
            max_m: options.max_seed_distance_m,
        }
    })
}

/// Whether the normals of `a` and `b` are within the orthogonality tolerance of 90°.
fn orthogonal(a: &Segment, b: &Segment, options: &CornerOptions) -> bool {
    let max_dot = options.orthogonality_tolerance_deg.to_radians().sin();
    Vector3::from(a.plane.normal)
        .dot(&Vector3::from(b.plane.normal))
        .abs()
        < max_dot
}

/// Three mutually orthogonal faces, squared up and intersected ([`CornerKind::ThreePlanes`]).
fn three_planes(
    patch: &Patch,
    seed: &CornerSeed,
    options: &CornerOptions,
) -> Option<ExtractedCorner> {
    let faces = &patch.faces;
    let reach = SUPPORT_BANDS * patch.band;
    let mut best: Option<ExtractedCorner> = None;
    for i in 0..faces.len() {
        for j in i + 1..faces.len() {
            for k in j + 1..faces.len() {
                let (a, b, c) = (&faces[i], &faces[j], &faces[k]);
                if ![(a, b), (a, c), (b, c)]
                    .iter()
                    .all(|(p, q)| orthogonal(p, q, options))
                {
                    continue;
                }
                let Some(squared) = square_up(&patch.points, &[a, b, c]) else {
                    continue;
                };
                let Some(corner) = intersect([squared[0], squared[1], squared[2]]) else {
                    continue;
                };
                let distance = seed.distance_m(corner.position_m);
                let at = Vector3::from(corner.position_m);
                let supported = [a, b, c].iter().all(|s| {
                    s.members
                        .iter()
                        .any(|&m| (Vector3::from(patch.points[m]) - at).norm() < reach)
                });
                if seed_allows(seed, corner.position_m, distance, options)
                    && supported
                    && best.as_ref().is_none_or(|b| distance < b.seed_distance_m)
                {
                    best = Some(ExtractedCorner {
                        seed_distance_m: distance,
                        ..corner
                    });
                }
            }
        }
    }
    best
}

/// Two orthogonal faces and where one of them ends along their edge
/// ([`CornerKind::TwoPlanesAndEnd`]).
fn two_planes_and_end(
    patch: &Patch,
    seed: &CornerSeed,
    options: &CornerOptions,
) -> Option<ExtractedCorner> {
    let faces = &patch.faces;
    let mut best: Option<ExtractedCorner> = None;
    for i in 0..faces.len() {
        for j in i + 1..faces.len() {
            if !orthogonal(&faces[i], &faces[j], options) {
                continue;
            }
            let Some(corner) = edge_corner(patch, [&faces[i], &faces[j]], seed, options) else {
                continue;
            };
            if best
                .as_ref()
                .is_none_or(|b| corner.seed_distance_m < b.seed_distance_m)
            {
                best = Some(corner);
            }
        }
    }
    best
}

/// The corner on the edge of two orthogonal `faces` where one of them ends, if the seed
/// allows it.
fn edge_corner(
    patch: &Patch,
    [sa, sb]: [&Segment; 2],
    seed: &CornerSeed,
    options: &CornerOptions,
) -> Option<ExtractedCorner> {
    let squared = square_up(&patch.points, &[sa, sb])?;
    let a = Segment {
        plane: squared[0],
        members: sa.members.clone(),
    };
    let b = Segment {
        plane: squared[1],
        members: sb.members.clone(),
    };
    let (na, nb) = (Vector3::from(a.plane.normal), Vector3::from(b.plane.normal));
    let e = na.cross(&nb).normalize();
    // The point of the edge line nearest the anchor: solve n_a·x = d_a, n_b·x = d_b,
    // e·x = e·anchor.
    let m = Matrix3::from_rows(&[na.transpose(), nb.transpose(), e.transpose()]);
    let inverse = m.try_inverse()?;
    let foot = inverse * Vector3::new(a.plane.offset_m, b.plane.offset_m, e.dot(&patch.anchor));
    // Each face's end on the anchor's side, with its variance along the edge.
    let ends: Vec<(f64, f64)> = [&a, &b]
        .into_iter()
        .filter_map(|s| face_end(patch, s, foot, e, options))
        .collect();
    if ends.is_empty() {
        return None;
    }
    // Inverse-variance mean of the faces' ends.
    let weight: f64 = ends.iter().map(|(_, v)| 1.0 / v).sum();
    let end = ends.iter().map(|(x, v)| x / v).sum::<f64>() / weight;
    let x = foot + end * e;
    let position_m = [x[0], x[1], x[2]];
    let distance = seed.distance_m(position_m);
    if !seed_allows(seed, position_m, distance, options) {
        return None;
    }
    // Across the edge: the two planes' offsets; along it: the end's.
    let va = a.plane.variance_at_m2(position_m);
    let vb = b.plane.variance_at_m2(position_m);
    let cov =
        inverse * Matrix3::from_diagonal(&Vector3::new(va, vb, 1.0 / weight)) * inverse.transpose();
    Some(ExtractedCorner {
        position_m,
        covariance_m2: std::array::from_fn(|r| std::array::from_fn(|c| cov[(r, c)])),
        kind: CornerKind::TwoPlanesAndEnd,
        planes: vec![a.plane, b.plane],
        seed_distance_m: distance,
    })
}

/// Where face `s` ends along the edge `foot + t·e` on the anchor's side (t, m) and the
/// variance of that end (m²); `None` for a face too small or one that reaches the patch's
/// rim.
fn face_end(
    patch: &Patch,
    s: &Segment,
    foot: Vector3<f64>,
    e: Vector3<f64>,
    options: &CornerOptions,
) -> Option<(f64, f64)> {
    let mut along: Vec<f64> = s
        .members
        .iter()
        .map(|&k| (Vector3::from(patch.points[k]) - foot).dot(&e))
        .collect();
    if along.len() < options.min_plane_points.max(2 * STRAY_RETURNS + 1) {
        return None;
    }
    along.sort_by(f64::total_cmp);
    // The end on the anchor's side (the anchor is at 0 along the edge).
    let (outward, outermost) = if along[along.len() / 2] < 0.0 {
        (1.0, along[along.len() - 1 - STRAY_RETURNS])
    } else {
        (-1.0, along[STRAY_RETURNS])
    };
    let at = foot + outermost * e;
    if (at - patch.anchor).norm() >= options.patch_radius_m - RIM_MARGIN_M {
        return None;
    }
    let face = FaceEnd {
        plane: &s.plane,
        foot,
        edge: e * outward,
        near_m: outermost * outward,
        band_m: patch.band,
    };
    Some(
        face_end_from_crossings(patch.returns, &patch.returns_of(s), &face)
            .map(|(end, sd)| (end * outward, sd * sd))
            .unwrap_or_else(|| {
                (
                    outermost,
                    (OUTERMOST_RETURN_STEPS * at.norm() * BEAM_STEP_DEG.to_radians()).powi(2),
                )
            }),
    )
}

/// One face and two perpendicular sides of its outline ([`CornerKind::FaceOutline`]).
fn face_outline(
    patch: &Patch,
    seed: &CornerSeed,
    options: &CornerOptions,
) -> Option<ExtractedCorner> {
    patch
        .faces
        .iter()
        .filter_map(|s| {
            outline_corner(
                patch.returns,
                &patch.returns_of(s),
                &s.plane,
                patch.band,
                patch.anchor,
                options.max_seed_distance_m,
            )
        })
        .map(|c| (seed.distance_m(c.position_m), c))
        .filter(|(distance, c)| seed_allows(seed, c.position_m, *distance, options))
        .min_by(|a, b| a.0.total_cmp(&b.0))
        .map(|(distance, corner)| ExtractedCorner {
            seed_distance_m: distance,
            ..corner
        })
}

/// Whether a corner `distance` from the seed is near enough to it.
fn seed_allows(seed: &CornerSeed, p: [f64; 3], distance: f64, options: &CornerOptions) -> bool {
    let angle_ok = match *seed {
        CornerSeed::Point(_) => true,
        CornerSeed::Ray { origin_m, .. } => {
            let range = (Vector3::from(p) - Vector3::from(origin_m)).norm();
            distance <= range * options.max_seed_angle_deg.to_radians().tan()
        }
    };
    angle_ok && distance <= options.max_seed_distance_m
}
