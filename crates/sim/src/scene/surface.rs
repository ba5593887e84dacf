//! The objects a scene is made of: [`Surface`] = a name, an infrared reflectivity and a
//! [`Shape`] with its appearance.
//!
//! Flat shapes have a front: local +z for rectangles and checkerboards (the printed side),
//! the given normal for planes. Ray casting treats flat shapes as two-sided.

use serde::{Deserialize, Serialize};

use super::error::check;
use super::{Paint, Pose, Rgb, SceneError};
use scanrig_core::geometry::vec3::{self, Vec3};

/// Index of a surface in [`super::Scene::surfaces`]; hits and ground truth refer to it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(transparent)]
pub struct SurfaceId(pub u32);

impl SurfaceId {
    pub fn index(self) -> usize {
        self.0 as usize
    }
}

/// One object of the scene.
#[derive(Debug, Clone, PartialEq)]
pub struct Surface {
    /// Unique within the scene; stands and schedules refer to surfaces by name.
    pub name: String,
    /// Fraction of the laser's light returned at normal incidence, 0..=1. Low values give the
    /// URG's low-intensity error codes, more so at range and at grazing angles.
    pub reflectivity: f64,
    pub shape: Shape,
}

/// The geometry of a surface, with its appearance.
#[derive(Debug, Clone, PartialEq)]
pub enum Shape {
    Plane(Plane),
    Rectangle(Rectangle),
    Box(BoxShape),
    Checkerboard(Checkerboard),
    Stand(Stand),
}

/// An infinite plane through `point_m` with normal `normal` (any length but zero).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Plane {
    pub point_m: Vec3,
    pub normal: Vec3,
    pub paint: Paint,
}

/// A rectangle centred on its pose, `size_m` = (width along local x, height along local y);
/// surface coordinates are local (x, y) from the centre.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Rectangle {
    pub pose: Pose,
    pub size_m: [f64; 2],
    pub paint: Paint,
}

/// A solid box centred on its pose, `size_m` along local x, y, z, one colour per face in the
/// order +x, −x, +y, −y, +z (top when unrotated), −z.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BoxShape {
    pub pose: Pose,
    pub size_m: Vec3,
    pub face_colors: [Rgb; 6],
}

/// A printed checkerboard: `inner_corners` = (columns along local x, rows along local y) of
/// inner corners, so (cols + 1) × (rows + 1) squares of side `square_m`, inside a white
/// margin `margin_m` wide; centred on its pose, printed on the local +z side.
///
/// Square (0, 0), at the board's local −x, −y corner, is dark. Inner corner (i, j) sits at
/// local ((i − (cols − 1)/2)·s, (j − (rows − 1)/2)·s, 0).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Checkerboard {
    pub pose: Pose,
    pub inner_corners: [u32; 2],
    pub square_m: f64,
    pub margin_m: f64,
}

/// A square pole from the floor up to just below a checkerboard, under its centre; it follows
/// the board when a schedule moves it. Vanishes if the board is too low to stand on it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Stand {
    /// The name of the checkerboard it carries.
    pub under: String,
    pub width_m: f64,
    /// Height of the floor it stands on, in the scene frame.
    pub floor_z_m: f64,
    pub color: Rgb,
}

/// Colours of the checkerboard's print.
pub const BOARD_DARK: Rgb = [20, 20, 20];
pub const BOARD_LIGHT: Rgb = [235, 235, 235];

/// Gap between a stand's top and the lowest point of its board, so they never overlap.
pub(crate) const STAND_GAP_M: f64 = 0.005;

impl Shape {
    /// The shape's key in a scene file.
    pub fn kind_name(&self) -> &'static str {
        match self {
            Shape::Plane(_) => "plane",
            Shape::Rectangle(_) => "rectangle",
            Shape::Box(_) => "box",
            Shape::Checkerboard(_) => "checkerboard",
            Shape::Stand(_) => "stand",
        }
    }
}

impl BoxShape {
    /// The eight corners in the scene frame; corner `k` has local coordinate signs
    /// (bit 0 → +x, bit 1 → +y, bit 2 → +z), so corners 4–7 are the top when unrotated.
    pub fn corners_m(&self) -> [Vec3; 8] {
        let frame = self.pose.frame();
        let half = vec3::scale(self.size_m, 0.5);
        std::array::from_fn(|k| {
            let sign = |bit: usize| if k >> bit & 1 == 1 { 1.0 } else { -1.0 };
            frame.scene_point([sign(0) * half[0], sign(1) * half[1], sign(2) * half[2]])
        })
    }
}

impl Checkerboard {
    /// Width and height of the squares' area (without the margin).
    pub fn pattern_size_m(&self) -> [f64; 2] {
        self.inner_corners
            .map(|n| (f64::from(n) + 1.0) * self.square_m)
    }

    /// Width and height of the whole board, margin included.
    pub fn board_size_m(&self) -> [f64; 2] {
        self.pattern_size_m().map(|s| s + 2.0 * self.margin_m)
    }

    /// The inner corners in the scene frame, row by row (j outer, i inner).
    pub fn inner_corners_m(&self) -> Vec<Vec3> {
        let frame = self.pose.frame();
        let [cols, rows] = self.inner_corners;
        let offset = |i: u32, n: u32| (f64::from(i) - (f64::from(n) - 1.0) / 2.0) * self.square_m;
        (0..rows)
            .flat_map(|j| (0..cols).map(move |i| (i, j)))
            .map(|(i, j)| frame.scene_point([offset(i, cols), offset(j, rows), 0.0]))
            .collect()
    }

    /// The print's colour at board coordinates (local x, y from the centre).
    pub fn color_at(&self, [u, v]: [f64; 2]) -> Rgb {
        let [w, h] = self.pattern_size_m();
        if u.abs() > w / 2.0 || v.abs() > h / 2.0 {
            return BOARD_LIGHT;
        }
        let square = |x: f64, size: f64| ((x + size / 2.0) / self.square_m).floor() as i64;
        if (square(u, w) + square(v, h)) % 2 == 0 {
            BOARD_DARK
        } else {
            BOARD_LIGHT
        }
    }
}

impl Surface {
    /// Checks this surface's own values; references to other surfaces are checked by the
    /// scene. Errors name the field relative to the surface (`box.size_m[2]`).
    pub fn validate(&self) -> Result<(), SceneError> {
        if self.name.trim().is_empty() {
            return Err(SceneError::field("name", "must not be empty"));
        }
        check::finite("reflectivity", &[self.reflectivity])?;
        if !(0.0..=1.0).contains(&self.reflectivity) {
            return Err(SceneError::field(
                "reflectivity",
                format!("must be within 0..=1, got {}", self.reflectivity),
            ));
        }
        self.validate_shape()
            .map_err(|e| e.within(self.shape.kind_name()))
    }

    fn validate_shape(&self) -> Result<(), SceneError> {
        match &self.shape {
            Shape::Plane(p) => {
                check::finite("point_m", &p.point_m)?;
                check::finite("normal", &p.normal)?;
                if vec3::normalize(p.normal).is_none() {
                    return Err(SceneError::field("normal", "must not be zero"));
                }
                p.paint.validate().map_err(|e| e.within("paint"))
            }
            Shape::Rectangle(r) => {
                r.pose.validate().map_err(|e| e.within("pose"))?;
                check::positive("size_m", &r.size_m)?;
                r.paint.validate().map_err(|e| e.within("paint"))
            }
            Shape::Box(b) => {
                b.pose.validate().map_err(|e| e.within("pose"))?;
                check::positive("size_m", &b.size_m)
            }
            Shape::Checkerboard(c) => {
                c.pose.validate().map_err(|e| e.within("pose"))?;
                if c.inner_corners.contains(&0) {
                    return Err(SceneError::field(
                        "inner_corners",
                        "needs at least one inner corner each way",
                    ));
                }
                check::positive("square_m", &[c.square_m])?;
                check::non_negative("margin_m", c.margin_m)
            }
            Shape::Stand(s) => {
                check::positive("width_m", &[s.width_m])?;
                check::finite("floor_z_m", &[s.floor_z_m])
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use scanrig_core::geometry::vec3::distance;

    fn board() -> Checkerboard {
        Checkerboard {
            pose: Pose::at([0.0; 3]),
            inner_corners: [3, 2],
            square_m: 0.1,
            margin_m: 0.05,
        }
    }

    #[test]
    fn checkerboard_layout_and_colours() {
        let b = board();
        assert_eq!(b.pattern_size_m(), [0.4, 0.30000000000000004]);
        assert_eq!(b.board_size_m()[0], 0.5);
        let corners = b.inner_corners_m();
        assert_eq!(corners.len(), 6);
        assert!(distance(corners[0], [-0.1, -0.05, 0.0]) < 1e-15);
        assert!(distance(corners[5], [0.1, 0.05, 0.0]) < 1e-15);
        // Square (0, 0) at local −x, −y is dark; its neighbours are light.
        assert_eq!(b.color_at([-0.15, -0.1]), BOARD_DARK);
        assert_eq!(b.color_at([-0.05, -0.1]), BOARD_LIGHT);
        assert_eq!(b.color_at([-0.15, 0.0]), BOARD_LIGHT);
        assert_eq!(b.color_at([-0.05, 0.0]), BOARD_DARK);
        assert_eq!(b.color_at([0.22, 0.0]), BOARD_LIGHT); // margin
    }

    #[test]
    fn box_corner_bits_follow_local_axes() {
        let b = BoxShape {
            pose: Pose::at([1.0, 0.0, 0.5]),
            size_m: [0.2, 0.4, 1.0],
            face_colors: [[0; 3]; 6],
        };
        let c = b.corners_m();
        assert!(distance(c[0], [0.9, -0.2, 0.0]) < 1e-15);
        assert!(distance(c[7], [1.1, 0.2, 1.0]) < 1e-15);
    }

    #[test]
    fn validation_names_the_field_within_the_shape() {
        let s = Surface {
            name: "b".into(),
            reflectivity: 0.5,
            shape: Shape::Checkerboard(Checkerboard {
                square_m: -0.1,
                ..board()
            }),
        };
        let e = s.validate().expect_err("negative square");
        assert_eq!(e.field_path(), Some("checkerboard.square_m"));
        let s = Surface {
            reflectivity: 1.5,
            ..s
        };
        assert_eq!(
            s.validate().expect_err("reflectivity").field_path(),
            Some("reflectivity")
        );
    }
}
