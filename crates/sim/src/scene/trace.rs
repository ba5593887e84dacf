//! Ray casting: [`CompiledScene`] holds a validated scene with every pose evaluated once and
//! answers "what does this ray hit first" ([`CompiledScene::nearest_hit`]), "is this segment
//! clear" and "how far is this point from surface k".
//!
//! Speed: each bounded surface has a bounding sphere, tested first and skipped when the ray
//! misses it or when it lies wholly beyond the nearest hit so far; colour and normal are
//! worked out only for the winning hit.

use super::surface::{STAND_GAP_M, Shape, Stand};
use super::{Frame, Rgb, Scene, SceneError, Surface, SurfaceId};
use scanrig_core::geometry::vec3::{self, Vec3};

/// Hits closer than this to a ray's origin are ignored, so a ray leaving a surface does not
/// hit the surface it leaves.
pub const MIN_HIT_DISTANCE_M: f64 = 1e-9;

/// A half-line. `direction` must be unit length: hit distances are `t` along it, in metres.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ray {
    pub origin_m: Vec3,
    pub direction: Vec3,
}

impl Ray {
    /// The ray from `from_m` through `to_m`, with the distance between them; `None` if the
    /// points coincide.
    pub fn between(from_m: Vec3, to_m: Vec3) -> Option<(Ray, f64)> {
        let d = vec3::sub(to_m, from_m);
        let direction = vec3::normalize(d)?;
        Some((
            Ray {
                origin_m: from_m,
                direction,
            },
            vec3::norm(d),
        ))
    }
}

/// The first surface a ray meets.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hit {
    pub distance_m: f64,
    pub point_m: Vec3,
    /// Unit normal: a box face's outward normal; for flat shapes the side facing the ray.
    pub normal: Vec3,
    pub surface: SurfaceId,
    /// The face of a box or stand (+x, −x, +y, −y, +z, −z = 0..6); 0 for flat shapes.
    pub face: u8,
    /// Coordinates in the hit face's plane, metres (see each shape for the origin).
    pub surface_uv_m: [f64; 2],
    pub color: Rgb,
    pub reflectivity: f64,
}

/// One flat face of a surface: a point on it and its unit normal (outward for boxes, the
/// front for flat shapes).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct FacePlane {
    pub point_m: Vec3,
    pub normal: Vec3,
}

/// A shape reduced to what intersection needs.
#[derive(Debug, Clone, Copy)]
enum Geometry {
    /// Unit normal and an in-plane basis for surface coordinates.
    Plane {
        point_m: Vec3,
        normal: Vec3,
        u_axis: Vec3,
        v_axis: Vec3,
    },
    /// Centred on the frame, in its x–y plane.
    Rectangle {
        frame: Frame,
        half_m: [f64; 2],
    },
    Cuboid {
        frame: Frame,
        half_m: Vec3,
    },
}

#[derive(Debug, Clone, Copy)]
struct Primitive {
    surface: SurfaceId,
    geometry: Geometry,
    /// Centre and radius of a sphere holding the shape; `None` for unbounded shapes.
    bound: Option<(Vec3, f64)>,
}

/// A validated scene, ready for ray casting. Build one per instant of a scheduled scene
/// ([`Scene::compile_at`]).
#[derive(Debug, Clone)]
pub struct CompiledScene {
    scene: Scene,
    primitives: Vec<Primitive>,
    /// Index into `primitives` for each surface; `None` for a stand with no room to stand.
    by_surface: Vec<Option<usize>>,
}

impl CompiledScene {
    /// Validates `scene` (ignoring its schedule: surfaces stay where they are) and evaluates
    /// every pose.
    pub fn new(scene: &Scene) -> Result<Self, SceneError> {
        scene.validate()?;
        let mut primitives = Vec::with_capacity(scene.surfaces.len());
        let mut by_surface = Vec::with_capacity(scene.surfaces.len());
        for (index, surface) in scene.surfaces.iter().enumerate() {
            let id = SurfaceId(
                u32::try_from(index)
                    .map_err(|_| SceneError::field("surface", "more than 2^32 surfaces"))?,
            );
            by_surface.push(shape_geometry(scene, &surface.shape).map(|geometry| {
                primitives.push(Primitive {
                    surface: id,
                    bound: bound_of(&geometry),
                    geometry,
                });
                primitives.len() - 1
            }));
        }
        Ok(CompiledScene {
            scene: scene.clone(),
            primitives,
            by_surface,
        })
    }

    /// The scene as compiled (schedule included, poses as they were compiled).
    pub fn scene(&self) -> &Scene {
        &self.scene
    }

    pub fn surface(&self, id: SurfaceId) -> Option<&Surface> {
        self.scene.surfaces.get(id.index())
    }

    pub fn surface_id(&self, name: &str) -> Option<SurfaceId> {
        self.scene.surface_id(name)
    }

    /// The nearest hit along `ray` no farther than `max_distance_m`.
    pub fn nearest_hit(&self, ray: &Ray, max_distance_m: f64) -> Option<Hit> {
        let mut best: Option<(f64, u8, &Primitive)> = None;
        for primitive in &self.primitives {
            let limit = best.map_or(max_distance_m, |(t, _, _)| t);
            if let Some((centre, radius)) = primitive.bound {
                let oc = vec3::sub(centre, ray.origin_m);
                let along = vec3::dot(oc, ray.direction);
                let miss_sq = vec3::dot(oc, oc) - along * along;
                if miss_sq > radius * radius || along - radius > limit || along + radius < 0.0 {
                    continue;
                }
            }
            if let Some((t, face)) = intersect(&primitive.geometry, ray, limit) {
                best = Some((t, face, primitive));
            }
        }
        let (t, face, primitive) = best?;
        Some(self.describe_hit(primitive, ray, t, face))
    }

    /// Whether something lies strictly between `from_m` and `to_m` (closer to `from_m` than
    /// `to_m` is, by more than `tolerance_m`): the sight-line test for visibility.
    pub fn is_blocked(&self, from_m: Vec3, to_m: Vec3, tolerance_m: f64) -> bool {
        let Some((ray, length)) = Ray::between(from_m, to_m) else {
            return false;
        };
        self.nearest_hit(&ray, length - tolerance_m).is_some()
    }

    /// Euclidean distance from `p_m` to surface `id` (to its boundary, for a box); `None`
    /// for an unknown id or a stand that is not there.
    pub fn distance_to_surface(&self, id: SurfaceId, p_m: Vec3) -> Option<f64> {
        let primitive = self.primitive(id)?;
        Some(match primitive.geometry {
            Geometry::Plane {
                point_m, normal, ..
            } => vec3::dot(vec3::sub(p_m, point_m), normal).abs(),
            Geometry::Rectangle { frame, half_m } => {
                let [x, y, z] = frame.local_point(p_m);
                let outside = |c: f64, h: f64| (c.abs() - h).max(0.0);
                vec3::norm([outside(x, half_m[0]), outside(y, half_m[1]), z])
            }
            Geometry::Cuboid { frame, half_m } => {
                let q = frame.local_point(p_m);
                let excess: [f64; 3] = std::array::from_fn(|a| q[a].abs() - half_m[a]);
                let outside = vec3::norm(excess.map(|e| e.max(0.0)));
                if outside > 0.0 {
                    outside
                } else {
                    -excess.into_iter().fold(f64::NEG_INFINITY, f64::max)
                }
            }
        })
    }

    /// The surface nearest to `p_m` and its distance: "which surface did this point come
    /// from" for a reconstructed point. `None` for an empty scene.
    pub fn closest_surface(&self, p_m: Vec3) -> Option<(SurfaceId, f64)> {
        self.primitives
            .iter()
            .filter_map(|p| Some((p.surface, self.distance_to_surface(p.surface, p_m)?)))
            .min_by(|a, b| a.1.total_cmp(&b.1))
    }

    /// The planes of surface `id`'s faces: one for flat shapes, six for boxes and stands
    /// (in face order +x, −x, +y, −y, +z, −z, through each face's centre); empty for an
    /// unknown id or an absent stand.
    pub fn face_planes(&self, id: SurfaceId) -> Vec<FacePlane> {
        let Some(primitive) = self.primitive(id) else {
            return Vec::new();
        };
        match primitive.geometry {
            Geometry::Plane {
                point_m, normal, ..
            } => vec![FacePlane { point_m, normal }],
            Geometry::Rectangle { frame, .. } => vec![FacePlane {
                point_m: frame.origin_m,
                normal: frame.axis(2),
            }],
            Geometry::Cuboid { frame, half_m } => (0..6)
                .map(|face| {
                    let (axis, sign) = face_axis(face);
                    let normal = vec3::scale(frame.axis(axis), sign);
                    FacePlane {
                        point_m: vec3::along(frame.origin_m, normal, half_m[axis]),
                        normal,
                    }
                })
                .collect(),
        }
    }

    fn primitive(&self, id: SurfaceId) -> Option<&Primitive> {
        self.primitives
            .get(self.by_surface.get(id.index()).copied().flatten()?)
    }

    fn describe_hit(&self, primitive: &Primitive, ray: &Ray, t: f64, face: u8) -> Hit {
        let point_m = vec3::along(ray.origin_m, ray.direction, t);
        let (normal, surface_uv_m) = match primitive.geometry {
            Geometry::Plane {
                point_m: origin,
                normal,
                u_axis,
                v_axis,
            } => {
                let d = vec3::sub(point_m, origin);
                (normal, [vec3::dot(d, u_axis), vec3::dot(d, v_axis)])
            }
            Geometry::Rectangle { frame, .. } => {
                let [x, y, _] = frame.local_point(point_m);
                (frame.axis(2), [x, y])
            }
            Geometry::Cuboid { frame, .. } => {
                let (axis, sign) = face_axis(face);
                let q = frame.local_point(point_m);
                (
                    vec3::scale(frame.axis(axis), sign),
                    [q[(axis + 1) % 3], q[(axis + 2) % 3]],
                )
            }
        };
        let normal = match primitive.geometry {
            Geometry::Cuboid { .. } => normal,
            _ if vec3::dot(normal, ray.direction) > 0.0 => vec3::scale(normal, -1.0),
            _ => normal,
        };
        let surface = &self.scene.surfaces[primitive.surface.index()];
        let color = match &surface.shape {
            Shape::Plane(p) => p.paint.color_at(surface_uv_m),
            Shape::Rectangle(r) => r.paint.color_at(surface_uv_m),
            Shape::Box(b) => b.face_colors[usize::from(face) % 6],
            Shape::Checkerboard(c) => c.color_at(surface_uv_m),
            Shape::Stand(s) => s.color,
        };
        Hit {
            distance_m: t,
            point_m,
            normal,
            surface: primitive.surface,
            face,
            surface_uv_m,
            color,
            reflectivity: surface.reflectivity,
        }
    }
}

/// The geometry of a shape as posed in `scene`; `None` for a stand with no room.
fn shape_geometry(scene: &Scene, shape: &Shape) -> Option<Geometry> {
    Some(match shape {
        Shape::Plane(p) => {
            // Validation guarantees a non-zero normal.
            let normal = vec3::normalize(p.normal).unwrap_or([0.0, 0.0, 1.0]);
            let helper = if normal[0].abs() < 0.9 {
                [1.0, 0.0, 0.0]
            } else {
                [0.0, 1.0, 0.0]
            };
            let u_axis = vec3::normalize(vec3::cross(helper, normal)).unwrap_or(helper);
            Geometry::Plane {
                point_m: p.point_m,
                normal,
                u_axis,
                v_axis: vec3::cross(normal, u_axis),
            }
        }
        Shape::Rectangle(r) => Geometry::Rectangle {
            frame: r.pose.frame(),
            half_m: r.size_m.map(|s| s / 2.0),
        },
        Shape::Checkerboard(c) => Geometry::Rectangle {
            frame: c.pose.frame(),
            half_m: c.board_size_m().map(|s| s / 2.0),
        },
        Shape::Box(b) => Geometry::Cuboid {
            frame: b.pose.frame(),
            half_m: vec3::scale(b.size_m, 0.5),
        },
        Shape::Stand(stand) => return stand_geometry(scene, stand),
    })
}

/// The pole under `stand.under`'s centre, from the floor to just below the board's lowest
/// corner; `None` when the board is not above the floor.
fn stand_geometry(scene: &Scene, stand: &Stand) -> Option<Geometry> {
    let board = scene.surfaces.iter().find_map(|s| match &s.shape {
        Shape::Checkerboard(c) if s.name == stand.under => Some(c),
        _ => None,
    })?;
    let frame = board.pose.frame();
    let [w, h] = board.board_size_m().map(|s| s / 2.0);
    let lowest = [[-w, -h], [w, -h], [-w, h], [w, h]]
        .map(|[x, y]| frame.scene_point([x, y, 0.0])[2])
        .into_iter()
        .fold(f64::INFINITY, f64::min);
    let top = lowest - STAND_GAP_M;
    if top <= stand.floor_z_m {
        return None;
    }
    let [cx, cy, _] = frame.origin_m;
    let half_width = stand.width_m / 2.0;
    Some(Geometry::Cuboid {
        frame: super::Pose::at([cx, cy, (top + stand.floor_z_m) / 2.0]).frame(),
        half_m: [half_width, half_width, (top - stand.floor_z_m) / 2.0],
    })
}

/// The local axis a box face is normal to, and the sign of its outward normal along it.
fn face_axis(face: u8) -> (usize, f64) {
    let sign = if face.is_multiple_of(2) { 1.0 } else { -1.0 };
    (usize::from(face / 2), sign)
}

fn bound_of(geometry: &Geometry) -> Option<(Vec3, f64)> {
    match *geometry {
        Geometry::Plane { .. } => None,
        Geometry::Rectangle { frame, half_m } => Some((frame.origin_m, half_m[0].hypot(half_m[1]))),
        Geometry::Cuboid { frame, half_m } => Some((frame.origin_m, vec3::norm(half_m))),
    }
}

/// Distance and face of the first crossing of `geometry` within (MIN_HIT_DISTANCE_M, limit].
fn intersect(geometry: &Geometry, ray: &Ray, limit: f64) -> Option<(f64, u8)> {
    let within = |t: f64| (t > MIN_HIT_DISTANCE_M && t <= limit).then_some(t);
    match *geometry {
        Geometry::Plane {
            point_m, normal, ..
        } => {
            let t = plane_crossing(point_m, normal, ray)?;
            within(t).map(|t| (t, 0))
        }
        Geometry::Rectangle { frame, half_m } => {
            let t = within(plane_crossing(frame.origin_m, frame.axis(2), ray)?)?;
            let [x, y, _] = frame.local_point(vec3::along(ray.origin_m, ray.direction, t));
            (x.abs() <= half_m[0] && y.abs() <= half_m[1]).then_some((t, 0))
        }
        Geometry::Cuboid { frame, half_m } => {
            let (enter, exit) = slab_crossings(&frame, half_m, ray)?;
            within(enter.0)
                .map(|t| (t, enter.1))
                .or_else(|| within(exit.0).map(|t| (t, exit.1)))
        }
    }
}

/// `t` where the ray's line meets the plane; `None` if parallel.
fn plane_crossing(point_m: Vec3, normal: Vec3, ray: &Ray) -> Option<f64> {
    let denominator = vec3::dot(normal, ray.direction);
    if denominator.abs() < 1e-15 {
        return None;
    }
    Some(vec3::dot(normal, vec3::sub(point_m, ray.origin_m)) / denominator)
}

/// Entry and exit (t, face) of the ray's line through a box (Kay–Kajiya slabs in the box
/// frame); `None` if the line misses it.
fn slab_crossings(frame: &Frame, half_m: Vec3, ray: &Ray) -> Option<((f64, u8), (f64, u8))> {
    let o = frame.local_point(ray.origin_m);
    let d = frame.local_direction(ray.direction);
    let mut enter = (f64::NEG_INFINITY, 0u8);
    let mut exit = (f64::INFINITY, 0u8);
    for axis in 0..3 {
        let plus_face = 2 * axis as u8;
        if d[axis] == 0.0 {
            if o[axis].abs() > half_m[axis] {
                return None;
            }
            continue;
        }
        let t_plus = (half_m[axis] - o[axis]) / d[axis];
        let t_minus = (-half_m[axis] - o[axis]) / d[axis];
        let (near, far) = if d[axis] > 0.0 {
            ((t_minus, plus_face + 1), (t_plus, plus_face))
        } else {
            ((t_plus, plus_face), (t_minus, plus_face + 1))
        };
        if near.0 > enter.0 {
            enter = near;
        }
        if far.0 < exit.0 {
            exit = far;
        }
    }
    (enter.0 <= exit.0).then_some((enter, exit))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::{
        BOARD_DARK, BOARD_LIGHT, BoxShape, Checkerboard, Paint, Plane, Pose, Rectangle,
    };
    use scanrig_core::geometry::vec3::distance;

    const RED: Rgb = [200, 0, 0];
    const FACES: [Rgb; 6] = [[1; 3], [2; 3], [3; 3], [4; 3], [5; 3], [6; 3]];

    fn surface(name: &str, shape: Shape) -> Surface {
        Surface {
            name: name.into(),
            reflectivity: 0.5,
            shape,
        }
    }

    fn wall_at(x: f64) -> Surface {
        surface(
            "wall",
            Shape::Plane(Plane {
                point_m: [x, 0.0, 0.0],
                normal: [-2.0, 0.0, 0.0],
                paint: Paint::Color(RED),
            }),
        )
    }

    fn unit_box(position_m: Vec3, yaw_deg: f64) -> Surface {
        surface(
            "box",
            Shape::Box(BoxShape {
                pose: Pose {
                    position_m,
                    rpy_deg: [0.0, 0.0, yaw_deg],
                },
                size_m: [1.0, 1.0, 1.0],
                face_colors: FACES,
            }),
        )
    }

    fn compile(surfaces: Vec<Surface>) -> CompiledScene {
        CompiledScene::new(&Scene {
            surfaces,
            schedule: None,
        })
        .expect("valid")
    }

    fn ray(origin_m: Vec3, direction: Vec3) -> Ray {
        Ray {
            origin_m,
            direction: vec3::normalize(direction).expect("non-zero"),
        }
    }

    #[test]
    fn plane_hit_from_either_side_faces_the_ray() {
        let scene = compile(vec![wall_at(3.0)]);
        let hit = scene
            .nearest_hit(&ray([0.0; 3], [1.0, 1.0, 0.0]), 100.0)
            .expect("hits");
        assert!((hit.distance_m - 3.0 * 2f64.sqrt()).abs() < 1e-12);
        assert!(distance(hit.point_m, [3.0, 3.0, 0.0]) < 1e-12);
        assert_eq!(hit.normal, [-1.0, 0.0, 0.0]);
        assert_eq!(
            (hit.surface, hit.color, hit.reflectivity),
            (SurfaceId(0), RED, 0.5)
        );
        let back = scene
            .nearest_hit(&ray([5.0, 0.0, 0.0], [-1.0, 0.0, 0.0]), 100.0)
            .expect("hits");
        assert_eq!(back.normal, [1.0, 0.0, 0.0]);
        assert!(
            scene
                .nearest_hit(&ray([0.0; 3], [-1.0, 0.0, 0.0]), 100.0)
                .is_none()
        );
        assert!(
            scene
                .nearest_hit(&ray([0.0; 3], [0.0, 1.0, 0.0]), 100.0)
                .is_none()
        );
        assert!(
            scene
                .nearest_hit(&ray([0.0; 3], [1.0, 0.0, 0.0]), 2.9)
                .is_none()
        );
    }

    #[test]
    fn box_faces_and_outward_normals() {
        let scene = compile(vec![unit_box([3.0, 0.0, 0.0], 0.0)]);
        let cases = [
            ([0.0, 0.0, 0.0], [1.0, 0.0, 0.0], 1, 2.5, [-1.0, 0.0, 0.0]),
            ([6.0, 0.2, 0.1], [-1.0, 0.0, 0.0], 0, 2.5, [1.0, 0.0, 0.0]),
            ([3.1, 5.0, 0.0], [0.0, -1.0, 0.0], 2, 4.5, [0.0, 1.0, 0.0]),
            ([3.1, -5.0, 0.0], [0.0, 1.0, 0.0], 3, 4.5, [0.0, -1.0, 0.0]),
            ([3.2, 0.1, 2.0], [0.0, 0.0, -1.0], 4, 1.5, [0.0, 0.0, 1.0]),
            ([3.2, 0.1, -2.0], [0.0, 0.0, 1.0], 5, 1.5, [0.0, 0.0, -1.0]),
        ];
        for (origin, direction, face, t, normal) in cases {
            let hit = scene
                .nearest_hit(&ray(origin, direction), 100.0)
                .expect("hits");
            assert_eq!(hit.face, face, "{origin:?}");
            assert!((hit.distance_m - t).abs() < 1e-12, "{origin:?}: {hit:?}");
            assert!(distance(hit.normal, normal) < 1e-12, "{origin:?}: {hit:?}");
            assert_eq!(hit.color, FACES[usize::from(face)]);
        }
        // From inside, the ray meets the face it leaves through.
        let inside = scene
            .nearest_hit(&ray([3.0, 0.0, 0.0], [0.0, 1.0, 0.0]), 100.0)
            .expect("exit");
        assert_eq!((inside.face, inside.distance_m), (2, 0.5));
        assert!(
            scene
                .nearest_hit(&ray([0.0, 0.6, 0.0], [1.0, 0.0, 0.0]), 100.0)
                .is_none()
        );
    }

    #[test]
    fn yawed_box_turns_its_faces() {
        let scene = compile(vec![unit_box([3.0, 0.0, 0.0], 45.0)]);
        let hit = scene
            .nearest_hit(&ray([0.0; 3], [1.0, 0.0, 0.0]), 100.0)
            .expect("hits the leading edge");
        assert!((hit.distance_m - (3.0 - 0.5 * 2f64.sqrt())).abs() < 1e-12);
        let hit = scene
            .nearest_hit(&ray([0.0, 0.2, 0.0], [1.0, 0.0, 0.0]), 100.0)
            .expect("hits the +y face, which now looks back and left");
        assert_eq!(hit.face, 2);
        let h = 0.5f64.sqrt();
        assert!(distance(hit.normal, [-h, h, 0.0]) < 1e-12);
    }

    #[test]
    fn nearest_of_several_wins_and_occludes() {
        let scene = compile(vec![wall_at(5.0), unit_box([3.0, 0.0, 0.0], 0.0)]);
        let hit = scene
            .nearest_hit(&ray([0.0; 3], [1.0, 0.0, 0.0]), 100.0)
            .expect("hits");
        assert_eq!((hit.surface, hit.distance_m), (SurfaceId(1), 2.5));
        let beside = scene
            .nearest_hit(&ray([0.0, 0.8, 0.0], [1.0, 0.0, 0.0]), 100.0)
            .expect("hits wall");
        assert_eq!(beside.surface, SurfaceId(0));
        assert!(scene.is_blocked([0.0; 3], [5.0, 0.0, 0.0], 1e-6));
        assert!(!scene.is_blocked([0.0; 3], [2.5, 0.0, 0.0], 1e-6));
        assert!(!scene.is_blocked([0.0, 0.8, 0.0], [5.0, 0.8, 0.0], 1e-6));
    }

    #[test]
    fn checkerboard_colours_at_known_points() {
        let board = Checkerboard {
            pose: Pose::facing_rig([2.0, 0.0, 0.0]),
            inner_corners: [3, 2],
            square_m: 0.1,
            margin_m: 0.05,
        };
        let scene = compile(vec![surface("board", Shape::Checkerboard(board.clone()))]);
        // Facing the rig, local x is −y and local y is +z: square (0, 0) (local −x, −y) is
        // to the rig's left and low.
        let look = |y: f64, z: f64| {
            scene
                .nearest_hit(&ray([0.0; 3], [2.0, y, z]), 100.0)
                .map(|h| h.color)
        };
        assert_eq!(look(0.15, -0.1), Some(BOARD_DARK));
        assert_eq!(look(0.05, -0.1), Some(BOARD_LIGHT));
        assert_eq!(look(0.05, 0.0), Some(BOARD_DARK));
        assert_eq!(look(-0.15, 0.1), Some(BOARD_LIGHT));
        assert_eq!(look(0.22, 0.0), Some(BOARD_LIGHT)); // margin
        assert_eq!(look(0.26, 0.0), None); // beyond the board
        let corner = board.inner_corners_m()[0];
        assert!(distance(corner, [2.0, 0.1, -0.05]) < 1e-12);
    }

    #[test]
    fn textured_rectangle_colour_follows_surface_coordinates() {
        let paint = Paint::Texture(super::super::Texture::Rings {
            centre_m: [0.0, 0.0],
            period_m: 0.1,
            colors: vec![[1; 3], [2; 3]],
        });
        let scene = compile(vec![surface(
            "poster",
            Shape::Rectangle(Rectangle {
                pose: Pose::facing_rig([2.0, 0.0, 0.0]),
                size_m: [1.0, 1.0],
                paint,
            }),
        )]);
        let hit = scene
            .nearest_hit(&ray([0.0; 3], [2.0, -0.15, 0.0]), 100.0)
            .expect("hits");
        assert!((hit.surface_uv_m[0] - 0.15).abs() < 1e-12 && hit.surface_uv_m[1].abs() < 1e-12);
        assert_eq!(hit.color, [2; 3]);
    }

    #[test]
    fn distance_to_each_kind_of_surface() {
        let scene = compile(vec![
            wall_at(5.0),
            unit_box([3.0, 0.0, 0.0], 0.0),
            surface(
                "panel",
                Shape::Rectangle(Rectangle {
                    pose: Pose::at([0.0, 0.0, 2.0]),
                    size_m: [2.0, 2.0],
                    paint: Paint::Color(RED),
                }),
            ),
        ]);
        let d = |k: u32, p: Vec3| scene.distance_to_surface(SurfaceId(k), p).expect("known");
        assert!((d(0, [4.0, 7.0, 1.0]) - 1.0).abs() < 1e-12);
        assert!((d(1, [3.0, 0.0, 0.0]) - 0.5).abs() < 1e-12); // centre to a face
        assert!((d(1, [3.5, 0.5, 2.5]) - 2.0).abs() < 1e-12); // above the top
        assert!((d(1, [4.5, 1.5, 0.0]) - 2f64.sqrt()).abs() < 1e-12); // off an edge
        assert!((d(2, [0.5, 0.5, 2.5]) - 0.5).abs() < 1e-12);
        assert!((d(2, [3.0, 0.0, 2.0]) - 2.0).abs() < 1e-12);
        assert_eq!(scene.distance_to_surface(SurfaceId(9), [0.0; 3]), None);
        let (id, d) = scene.closest_surface([3.6, 0.0, 0.0]).expect("not empty");
        assert!(id == SurfaceId(1) && (d - 0.1).abs() < 1e-12);
        assert_eq!(
            scene.closest_surface([4.9, 0.0, 0.0]).map(|c| c.0),
            Some(SurfaceId(0))
        );
        let faces = scene.face_planes(SurfaceId(1));
        assert_eq!(faces.len(), 6);
        assert_eq!(faces[4].point_m, [3.0, 0.0, 0.5]);
        assert_eq!(faces[4].normal, [0.0, 0.0, 1.0]);
    }

    #[test]
    fn stand_reaches_from_the_floor_to_below_its_board() {
        let board = Checkerboard {
            pose: Pose::facing_rig([2.0, 0.0, 0.0]),
            inner_corners: [3, 2],
            square_m: 0.1,
            margin_m: 0.0,
        };
        let stand = super::super::Stand {
            under: "board".into(),
            width_m: 0.04,
            floor_z_m: -1.0,
            color: RED,
        };
        let scene = compile(vec![
            surface("board", Shape::Checkerboard(board)),
            surface("stand", Shape::Stand(stand.clone())),
        ]);
        let hit = scene
            .nearest_hit(&ray([0.0, 0.0, -0.5], [1.0, 0.0, 0.0]), 100.0)
            .expect("hits the pole");
        assert_eq!((hit.surface, hit.color), (SurfaceId(1), RED));
        assert!((hit.distance_m - 1.98).abs() < 1e-12);
        let top = scene.face_planes(SurfaceId(1))[4].point_m[2];
        assert!((top - (-0.15 - STAND_GAP_M)).abs() < 1e-12);
        // A board below the floor leaves no stand.
        let mut low = scene.scene().clone();
        if let Shape::Stand(s) = &mut low.surfaces[1].shape {
            s.floor_z_m = 0.0;
        }
        let low = CompiledScene::new(&low).expect("valid");
        assert!(low.face_planes(SurfaceId(1)).is_empty());
        assert_eq!(low.distance_to_surface(SurfaceId(1), [0.0; 3]), None);
    }

    #[test]
    fn invalid_scenes_do_not_compile() {
        let mut bad = wall_at(1.0);
        if let Shape::Plane(p) = &mut bad.shape {
            p.normal = [0.0; 3];
        }
        let e = CompiledScene::new(&Scene {
            surfaces: vec![bad],
            schedule: None,
        })
        .expect_err("zero normal");
        assert_eq!(e.field_path(), Some("surface[0].plane.normal"));
    }
}
