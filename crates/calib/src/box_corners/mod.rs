//! Box corners from laser sweeps as the meeting point of three fitted planes, so users pick
//! corners in the image only, never in the point cloud.
//!
//! A corner is found near a [`CornerSeed`] — in practice the sight line of a clicked pixel
//! through the current (or nominal) calibration, which passes within centimetres of the true
//! corner even when the extrinsics are off by a degree:
//!
//! 1. The patch: every laser point within [`CornerOptions::patch_radius_m`] of an anchor,
//!    a place where the sight line meets a surface (`anchors`: the near end, the return
//!    nearest the line and the far end of each surface it passes, nearest first, the first
//!    that gives a corner winning).
//! 2. Planes in the patch by sequential RANSAC (the URG's range noise, ≈ 1 % of range, is
//!    far too large for local normals), each refined by least squares on its inliers; only
//!    planes within [`CornerOptions::upright_within_deg`] of vertical or horizontal are
//!    faces (a box's top and front near their edge otherwise fit one "roof" plane).
//! 3. Exclusive re-assignment: a point within the inlier band of two planes (the strip along
//!    an edge) is dropped from both, and each plane is refitted on the points only it
//!    explains — otherwise the strip of a perpendicular face biases the fit towards it.
//! 4. Every triple of mutually near-orthogonal planes is squared up (refitted with exactly
//!    orthogonal normals by LM, [`super::solve()`]) and intersected; a triple counts only when
//!    each of its planes has points near the intersection (it is a corner *of the box*, not
//!    where extended planes happen to meet), and the one nearest the seed wins.
//! 5. Failing that, two orthogonal faces and the end of one of them along their edge
//!    ([`CornerKind::TwoPlanesAndEnd`]): with the laser and camera both near the boxes' top
//!    height, the side of a box turned by 15–20° is nearly edge-on to the laser, so many of
//!    a scene's corners show only a front face plus the top (or the floor). The end is
//!    where the face's scan lines leave it, each half a beam step past its last return
//!    (`face_end_from_crossings`): unbiased, and better with every sweep pooled. (Points
//!    without their scan lines fall back to the outermost returns, biased inward by a
//!    fraction of a step and outward by mixed returns: 2–4 cm seen on the virtual rig.)
//! 6. Failing that, one face alone ([`CornerKind::FaceOutline`], `outline`): where two
//!    perpendicular straight sides of its outline meet — a back corner seen only over the
//!    box's top.
//!
//! Steps 1–3 are `faces`' (with the squaring-up of step 4 in `square`); steps 4–6 are the
//! strategies of `strategies`, tried in that order until one finds a corner.
//!
//! [`find_clicked_corners`] (`clicked`) runs this for a list of clicked pixels in two
//! rounds, the second seeded through the pose of the first.
//!
//! The sight line also gates the result: a corner more than
//! [`CornerOptions::max_seed_angle_deg`] off it is not the one clicked (a box's back corner
//! lines up with its front one within a few centimetres in the image).
//!
//! The corner's covariance comes from the planes': each plane's offset at the corner has the
//! variance σ²·(1/n + aᵀ(n·S)⁻¹a) of a least-squares plane evaluated at in-plane offset a from
//! its centroid (S the in-plane scatter), and the three offsets map to the point through the
//! inverse of the normals' matrix.

mod clicked;
mod crossings;
mod faces;
mod outline;
mod square;
mod strategies;

use nalgebra::Vector3;

pub use clicked::{
    ClickOutcome, ClickedCorners, EXTRACTED_CORNER_INLIER_PX, RESEEDED_SEED_ANGLE_DEG,
    RESEEDED_SEED_DISTANCE_M, find_clicked_corners,
};
pub use faces::FittedFace;
use scanrig_sweep::OrganizedSweep;
use strategies::corner_near;

/// Where to look for a corner.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum CornerSeed {
    /// A sight line (rig frame): the corner lies near `origin + s·direction`, s > 0.
    Ray {
        origin_m: [f64; 3],
        direction: [f64; 3],
    },
    /// A rough position (rig frame).
    Point([f64; 3]),
}

impl CornerSeed {
    /// The sight line of a raw-image pixel through `camera` (intrinsics and T_cam←rig).
    pub fn from_pixel(camera: &scanrig_core::geometry::RigCamera, pixel: [f64; 2]) -> Option<Self> {
        let m = &camera.model;
        let n = m.undistort_normalized([(pixel[0] - m.cx) / m.fx, (pixel[1] - m.cy) / m.fy])?;
        let rig_from_cam = camera.camera_from_rig.inverse();
        let origin_m = rig_from_cam.translation_m;
        let far = rig_from_cam.apply([n[0], n[1], 1.0]);
        let d = [
            far[0] - origin_m[0],
            far[1] - origin_m[1],
            far[2] - origin_m[2],
        ];
        let norm = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
        (norm > 0.0).then(|| CornerSeed::Ray {
            origin_m,
            direction: d.map(|x| x / norm),
        })
    }

    /// Distance of `p` from the seed (perpendicular to a ray; behind its origin, to the
    /// origin).
    pub fn distance_m(&self, p: [f64; 3]) -> f64 {
        match *self {
            CornerSeed::Point(q) => (Vector3::from(p) - Vector3::from(q)).norm(),
            CornerSeed::Ray {
                origin_m,
                direction,
            } => {
                let d = Vector3::from(p) - Vector3::from(origin_m);
                let along = d.dot(&Vector3::from(direction));
                if along <= 0.0 {
                    d.norm()
                } else {
                    (d - along * Vector3::from(direction)).norm()
                }
            }
        }
    }
}

/// Options of [`extract_corner`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CornerOptions {
    /// Laser points this close to a seed ray place the patch along it, m: wider than the
    /// sight line's error with a nominal calibration (≈ 1° and 1 cm: 5 cm at 2.5 m).
    pub anchor_radius_m: f64,
    /// Points this close to the anchor form the patch, m: large enough for a good share of
    /// each face of a 0.3–0.6 m box, small enough to keep other objects out.
    pub patch_radius_m: f64,
    /// The laser's range noise: σ = max(floor, fraction · range). The inlier band is
    /// `inlier_sigmas` of it at the patch's median range.
    pub noise_floor_m: f64,
    pub noise_fraction: f64,
    pub inlier_sigmas: f64,
    /// The fewest inliers a plane needs.
    pub min_plane_points: usize,
    /// Planes looked for per patch at most.
    pub max_planes: usize,
    /// RANSAC hypotheses per plane.
    pub ransac_iterations: usize,
    /// How far from 90° two faces of a corner may be, degrees.
    pub orthogonality_tolerance_deg: f64,
    /// How far the corner may be from the seed, m; for a ray, also at most
    /// `max_seed_angle_deg` off it as seen from its origin — about 15 px at f ≈ 600 px, above
    /// a nominal calibration's error, below the distance between a box's front and back
    /// corners that line up in the image.
    pub max_seed_distance_m: f64,
    pub max_seed_angle_deg: f64,
    /// Faces are within this many degrees of vertical or horizontal in the rig frame (boxes
    /// standing on a level floor, the rig standing about level): a plane at another angle is
    /// not a face. Near a box's top edge the points of its top and its front face, both
    /// within the inlier band of the range noise, otherwise fit a "roof" plane across the
    /// two (seen on the default scene: the top corners of boxes turned 45°). `None` for
    /// targets standing askew.
    pub upright_within_deg: Option<f64>,
    /// Random stream of RANSAC.
    pub seed: u64,
}

impl CornerOptions {
    /// Whether a plane with unit normal `n` may be a face ([`Self::upright_within_deg`]).
    fn allows_face_normal(&self, n: &Vector3<f64>) -> bool {
        self.upright_within_deg.is_none_or(|deg| {
            let (sin, cos) = deg.to_radians().sin_cos();
            let vertical = n[2].abs();
            vertical >= cos || vertical <= sin
        })
    }
}

impl Default for CornerOptions {
    fn default() -> Self {
        CornerOptions {
            anchor_radius_m: 0.08,
            patch_radius_m: 0.25,
            noise_floor_m: 0.010,
            noise_fraction: 0.010,
            inlier_sigmas: 2.0,
            min_plane_points: 25,
            max_planes: 6,
            ransac_iterations: 200,
            orthogonality_tolerance_deg: 20.0,
            max_seed_distance_m: 0.15,
            max_seed_angle_deg: 1.5,
            upright_within_deg: Some(20.0),
            seed: 0xc0_27e5,
        }
    }
}

/// How a corner was located.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CornerKind {
    /// Three mutually orthogonal faces meet there.
    ThreePlanes,
    /// Only two faces are seen (the third is edge-on to the laser, as the side of a box
    /// facing the rig often is): the corner is on their edge line, where the face that
    /// ends there ends — where its scan lines leave it (`crossings`).
    TwoPlanesAndEnd,
    /// One face only (a box's top seen over it, its sides facing away or hidden by a nearer
    /// box): the corner where two perpendicular straight sides of the face's outline meet,
    /// the outline traced by where the scan lines leave the face (`outline`).
    FaceOutline,
}

/// A corner found in the laser points.
#[derive(Debug, Clone, PartialEq)]
pub struct ExtractedCorner {
    /// Rig frame, m.
    pub position_m: [f64; 3],
    /// Covariance of `position_m`, m².
    pub covariance_m2: [[f64; 3]; 3],
    pub kind: CornerKind,
    /// The faces meeting there (three, or two for [`CornerKind::TwoPlanesAndEnd`]).
    pub planes: Vec<FittedFace>,
    /// Distance from the seed, m.
    pub seed_distance_m: f64,
}

impl ExtractedCorner {
    /// √trace of the covariance: the corner's 3D position uncertainty, m.
    pub fn std_dev_m(&self) -> f64 {
        (0..3)
            .map(|i| self.covariance_m2[i][i])
            .sum::<f64>()
            .max(0.0)
            .sqrt()
    }
}

/// Why no corner was found near a seed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum CornerError {
    #[error("only {found} laser points within {radius_m} m of the seed (need {needed})")]
    TooFewPoints {
        found: usize,
        needed: usize,
        radius_m: f64,
    },
    #[error("{planes} plane(s) near the seed; a corner needs two or three faces")]
    TooFewPlanes { planes: usize },
    #[error(
        "{planes} planes near the seed, but no three of them are mutually orthogonal and meet \
         within {max_m} m of it where all three have points"
    )]
    NoCorner { planes: usize, max_m: f64 },
    #[error(
        "the sweeps disagree on this corner by {spread_m:.3} m (more than {max_m} m): \
         something moved, or the planes there are not well seen"
    )]
    Inconsistent { spread_m: f64, max_m: f64 },
}

/// Returns along a sight line farther apart than this belong to different surfaces, m.
const SURFACE_GAP_M: f64 = 0.10;
/// Two anchors nearer than this are one, m.
const SAME_ANCHOR_M: f64 = 0.05;
/// Returns a surface along the sight line needs to be tried.
const MIN_SURFACE_RETURNS: usize = 5;

/// Where along the seed the corner may be. For a ray: the laser points within
/// `anchor_radius_m` of it, grouped into the surfaces the sight line passes (gaps of more
/// than [`SURFACE_GAP_M`] along it), each surface's near end, its return nearest the line
/// and its far end (the ends its 2nd and 98th percentile along the ray, so a stray return
/// does not decide), nearest first. The first surface is usually the corner; but the sight
/// line to a box's back corner skims its top face from the front edge on, a few centimetres
/// above it, so the corner is that surface's far end; the line to a bottom corner passes the
/// floor in front and the face above within the radius, the corner between their ends, where
/// the line meets them; and a front face the line passes beside is not where the corner is
/// at all.
fn anchors(points: &[[f64; 3]], seed: &CornerSeed, options: &CornerOptions) -> Vec<Vector3<f64>> {
    match *seed {
        CornerSeed::Point(p) => vec![Vector3::from(p)],
        CornerSeed::Ray {
            origin_m,
            direction,
        } => {
            let (o, d) = (Vector3::from(origin_m), Vector3::from(direction));
            // (along the ray, off it) of the returns near it.
            let mut near: Vec<(f64, f64)> = points
                .iter()
                .map(|&p| ((Vector3::from(p) - o).dot(&d), seed.distance_m(p)))
                .filter(|&(s, off)| s > 0.0 && off <= options.anchor_radius_m)
                .collect();
            near.sort_by(|a, b| a.0.total_cmp(&b.0));
            let mut anchors: Vec<f64> = Vec::new();
            for surface in near.chunk_by(|a, b| b.0 - a.0 <= SURFACE_GAP_M) {
                if surface.len() >= MIN_SURFACE_RETURNS {
                    let last = surface.len() - 1;
                    let nearest = surface
                        .iter()
                        .min_by(|a, b| a.1.total_cmp(&b.1))
                        .map_or(surface[0].0, |n| n.0);
                    let mut ends = [surface[last / 50].0, nearest, surface[last - last / 50].0];
                    ends.sort_by(f64::total_cmp);
                    for s in ends {
                        if anchors.last().is_none_or(|&a| s - a > SAME_ANCHOR_M) {
                            anchors.push(s);
                        }
                    }
                }
            }
            anchors.into_iter().map(|s| o + s * d).collect()
        }
    }
}

/// Laser returns to find corners in (rig frame, m), with where the scanner took each when
/// known — its sweep, scan line and step — so a face's end can be found scan line by scan
/// line (`face_end_from_crossings`).
#[derive(Debug, Clone, Default)]
pub struct Returns<'a> {
    points: Vec<[f64; 3]>,
    /// Per point: (sweep, row, column) in `sweeps`; empty when the points came unordered.
    cells: Vec<(usize, usize, usize)>,
    sweeps: Vec<&'a OrganizedSweep>,
}

impl<'a> Returns<'a> {
    /// Every return of `sweeps`, pooled: planes fitted to several sweeps of a still scene
    /// average their noise down.
    pub fn of(sweeps: &[&'a OrganizedSweep]) -> Self {
        let mut returns = Returns {
            sweeps: sweeps.to_vec(),
            ..Returns::default()
        };
        for (k, sweep) in sweeps.iter().enumerate() {
            for (i, p) in sweep.points_m.iter().enumerate() {
                if p.iter().all(|v| v.is_finite()) && sweep.width > 0 {
                    returns.points.push(p.map(f64::from));
                    returns.cells.push((k, i / sweep.width, i % sweep.width));
                }
            }
        }
        returns
    }

    /// Points without their scan lines (faces then end at their outermost returns).
    pub fn unordered(points: Vec<[f64; 3]>) -> Self {
        Returns {
            points,
            ..Returns::default()
        }
    }

    pub fn len(&self) -> usize {
        self.points.len()
    }

    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    /// The point at `(row, column)` of sweep `sweep`, if the grid has that cell and a return
    /// there: `None` outside the grid, `Some(None)` for a step without a return.
    fn at(&self, sweep: usize, row: isize, column: isize) -> Option<Option<Vector3<f64>>> {
        let s = self.sweeps.get(sweep)?;
        let (row, column) = (usize::try_from(row).ok()?, usize::try_from(column).ok()?);
        if column >= s.width {
            return None;
        }
        let p = s.points_m.get(row * s.width + column)?;
        Some(
            p.iter()
                .all(|v| v.is_finite())
                .then(|| Vector3::new(f64::from(p[0]), f64::from(p[1]), f64::from(p[2]))),
        )
    }
}

/// The returns of a recording's sweeps, pooled and one by one, gathered once for every
/// corner looked for in them ([`extract_corner_verified`]).
#[derive(Debug, Clone)]
pub struct SweepReturns<'a> {
    pooled: Returns<'a>,
    single: Vec<Returns<'a>>,
}

impl<'a> SweepReturns<'a> {
    pub fn of(sweeps: &[&'a OrganizedSweep]) -> Self {
        SweepReturns {
            pooled: Returns::of(sweeps),
            single: sweeps.iter().map(|s| Returns::of(&[*s])).collect(),
        }
    }

    pub fn is_empty(&self) -> bool {
        self.pooled.is_empty()
    }
}

/// How far apart the corners found in single sweeps may be for [`extract_corner_verified`]
/// to trust the pooled one, m. Generous: in a live recording of the virtual rig, replayed
/// with its true calibration, rising and falling sweeps put the same corner 2.5–3.5 cm
/// apart (a tilt/timing offset between sweep directions), and pooling averages that out.
pub const MAX_SWEEP_SPREAD_M: f64 = 0.05;

/// [`extract_corner`] on the pooled points of all `sweeps`, verified sweep by sweep: where
/// two or more sweeps give the corner on their own, they must agree within
/// [`MAX_SWEEP_SPREAD_M`], so a corner whose planes are not really seen (or a box that
/// moved) is rejected instead of entering the fit.
pub fn extract_corner_verified(
    sweeps: &SweepReturns,
    seed: &CornerSeed,
    options: &CornerOptions,
) -> Result<ExtractedCorner, CornerError> {
    let corner = extract_corner(&sweeps.pooled, seed, options)?;
    if sweeps.single.len() >= 2 {
        let near_pooled = CornerSeed::Point(corner.position_m);
        let singles: Vec<Vector3<f64>> = sweeps
            .single
            .iter()
            .filter_map(|s| extract_corner(s, &near_pooled, options).ok())
            .map(|c| Vector3::from(c.position_m))
            .collect();
        let spread_m = singles
            .iter()
            .flat_map(|a| singles.iter().map(move |b| (a - b).norm()))
            .fold(0.0, f64::max);
        if spread_m > MAX_SWEEP_SPREAD_M {
            return Err(CornerError::Inconsistent {
                spread_m,
                max_m: MAX_SWEEP_SPREAD_M,
            });
        }
    }
    Ok(corner)
}

/// Finds the box corner nearest `seed` in `points` (see the module docs): the one found
/// around the nearest of its anchors (`anchors`) that gives one — the camera sees the
/// corner, so it is the first along the sight line, and the room's corners behind it line
/// up with it as well; failing all, why the nearest anchor gave none.
pub fn extract_corner(
    returns: &Returns,
    seed: &CornerSeed,
    options: &CornerOptions,
) -> Result<ExtractedCorner, CornerError> {
    let mut first_error = None;
    for anchor in anchors(&returns.points, seed, options) {
        match corner_near(returns, anchor, seed, options) {
            Ok(corner) => return Ok(corner),
            Err(e) => {
                first_error.get_or_insert(e);
            }
        }
    }
    Err(first_error.unwrap_or(CornerError::TooFewPoints {
        found: 0,
        needed: 3 * options.min_plane_points,
        radius_m: options.anchor_radius_m,
    }))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Points on three faces of an axis-aligned box corner at `c` (faces x = c.x facing −x,
    /// y = c.y facing −y, and the top z = c.z), on a grid, with a deterministic ripple as
    /// noise, plus a far wall behind.
    fn corner_cloud(c: [f64; 3]) -> Vec<[f64; 3]> {
        let mut pts = Vec::new();
        let ripple = |i: i32, j: i32| 0.004 * (f64::from(i * 7 + j * 13) * 0.37).sin();
        for i in 0..30 {
            for j in 0..30 {
                let (a, b) = (f64::from(i) * 0.01, f64::from(j) * 0.01);
                pts.push([c[0] + ripple(i, j), c[1] + a, c[2] - b]);
                pts.push([c[0] + a, c[1] + ripple(j, i), c[2] - b]);
                pts.push([c[0] + a, c[1] + b, c[2] + ripple(i + 1, j)]);
                pts.push([c[0] + 1.5, c[1] - 0.3 + a, c[2] - b]);
            }
        }
        pts
    }

    #[test]
    fn finds_the_meeting_point_of_three_faces() {
        let c = [2.0, -0.2, -0.3];
        let seed = CornerSeed::Ray {
            origin_m: [0.0, 0.0, 0.1],
            direction: {
                let d = Vector3::new(2.02, -0.19, -0.41).normalize();
                [d[0], d[1], d[2]]
            },
        };
        let corner = extract_corner(
            &Returns::unordered(corner_cloud(c)),
            &seed,
            &CornerOptions::default(),
        )
        .expect("corner");
        let err = (Vector3::from(corner.position_m) - Vector3::from(c)).norm();
        assert!(err < 2e-3, "{:?} vs {c:?}", corner.position_m);
        assert!(corner.std_dev_m() > 0.0 && corner.std_dev_m() < 0.01);
    }

    #[test]
    fn two_faces_meet_where_one_ends() {
        let c = [2.0, -0.2, -0.3];
        // Without the top face: the corner is where the two side faces end, at their top.
        let pts: Vec<[f64; 3]> = corner_cloud(c)
            .into_iter()
            .filter(|p| p[2] < c[2] - 0.006)
            .collect();
        let corner = extract_corner(
            &Returns::unordered(pts.clone()),
            &CornerSeed::Point(c),
            &CornerOptions::default(),
        )
        .expect("two");
        assert_eq!(corner.kind, CornerKind::TwoPlanesAndEnd, "{corner:?}");
        let err = (Vector3::from(corner.position_m) - Vector3::from(c)).norm();
        assert!(err < 0.015, "{:?}", corner.position_m);
    }

    #[test]
    fn one_face_is_not_a_corner() {
        let c = [2.0, -0.2, -0.3];
        let pts: Vec<[f64; 3]> = corner_cloud(c)
            .into_iter()
            .filter(|p| (p[0] - c[0]).abs() < 0.01)
            .collect();
        let e = extract_corner(
            &Returns::unordered(pts.clone()),
            &CornerSeed::Point(c),
            &CornerOptions::default(),
        )
        .expect_err("one face");
        assert!(
            matches!(
                e,
                CornerError::TooFewPlanes { .. } | CornerError::TooFewPoints { .. }
            ),
            "{e}"
        );
        let e = extract_corner(
            &Returns::default(),
            &CornerSeed::Point(c),
            &CornerOptions::default(),
        )
        .expect_err("empty");
        assert!(
            matches!(e, CornerError::TooFewPoints { found: 0, .. }),
            "{e}"
        );
    }

    /// A box 0.4 × 0.4 × 0.3 m on the floor (z = −0.6), its front face at x = 1.8, swept
    /// from above at the scanner's spacing (0.352° along a scan line, 0.15° between lines),
    /// with a deterministic ripple on the ranges: an organized sweep.
    fn box_sweep() -> OrganizedSweep {
        let (top, floor) = (-0.3, -0.6);
        let (x0, x1, y0, y1) = (1.8, 2.2, -0.3, 0.1);
        let hit = |d: Vector3<f64>| -> Option<f64> {
            let on_top = top / d[2];
            let p = d * on_top;
            if (x0..=x1).contains(&p[0]) && (y0..=y1).contains(&p[1]) {
                return Some(on_top);
            }
            let on_front = x0 / d[0];
            let q = d * on_front;
            if (y0..=y1).contains(&q[1]) && (floor..=top).contains(&q[2]) {
                return Some(on_front);
            }
            let on_floor = floor / d[2];
            (on_floor < 4.0).then_some(on_floor)
        };
        let (rows, width) = (120, 80);
        let mut points_m = Vec::new();
        for r in 0..rows {
            let tilt = (-15.0 + 0.15 * f64::from(r)).to_radians();
            for c in 0..width {
                let beam = (-14.0 + 0.352 * f64::from(c)).to_radians();
                let d = Vector3::new(beam.cos() * tilt.cos(), beam.sin(), beam.cos() * tilt.sin());
                let point = hit(d).map_or([f32::NAN; 3], |range| {
                    let ripple = 0.002 * (f64::from(r * 7 + c * 13) * 0.37).sin();
                    (d * (range + ripple)).map(|v| v as f32).into()
                });
                points_m.push(point);
            }
        }
        OrganizedSweep {
            index: 0,
            width: width as usize,
            first_step: 0,
            scan_stamps_ns: vec![0; rows as usize],
            time_s: vec![0.0; points_m.len()],
            points_m,
            intensity: None,
        }
    }

    #[test]
    fn a_top_seen_alone_has_its_corner_where_two_sides_of_its_outline_meet() {
        let sweep = box_sweep();
        let returns = Returns::of(&[&sweep]);
        // The back corner: the laser sees only the top there (its sides face away).
        let back = [2.2, 0.1, -0.3];
        let corner = extract_corner(
            &returns,
            &CornerSeed::Point(back),
            &CornerOptions::default(),
        )
        .expect("the top's corner");
        assert_eq!(corner.kind, CornerKind::FaceOutline, "{corner:?}");
        let err = (Vector3::from(corner.position_m) - Vector3::from(back)).norm();
        assert!(err < 0.01, "{:?} off by {err} m", corner.position_m);
        // Its σ is that of the outline's crossings (a few mm), not zero and not a shrug.
        let sd = corner.std_dev_m();
        assert!((0.0005..0.01).contains(&sd), "σ {sd} m");
        // Without scan lines the same points give no outline.
        let e = extract_corner(
            &Returns::unordered(returns.points.clone()),
            &CornerSeed::Point(back),
            &CornerOptions::default(),
        )
        .expect_err("no outline without scan lines");
        assert!(
            matches!(
                e,
                CornerError::NoCorner { .. } | CornerError::TooFewPlanes { .. }
            ),
            "{e}"
        );
    }
}
