//! The default scene, after the paper's calibration area: a room with a floor, a back wall
//! and side walls, boxes with differently coloured faces scattered in front of the rig, two
//! textured posters on the back wall and a checkerboard on a stand; plus the default
//! checkerboard schedule for intrinsic and target-based extrinsic calibration.
//!
//! Layout (rig frame, metres): the tilt axis is 0.60 m above the floor (floor at z = −0.60),
//! the back wall 3.60 m ahead, side walls 2.20 m to either side; nothing behind the rig, so
//! backward beams see only the side walls or nothing. Seven boxes 0.25–0.40 m tall stand
//! 1.8–3.1 m ahead within ±30° of the camera axis, so their top faces lie 0.2–0.35 m below
//! the camera (0.70 m above the floor) and the laser (≈ 0.6 m), and each is turned by 20–45°
//! against its line of sight, so both its front faces are seen: their corners with the floor
//! and the top are three faces meeting, as box corners for calibration should be. (Taller
//! boxes turned square to the rig show the laser one face and a grazing top, so most of
//! their corners cannot be found.)
//!
//! The scanner-calibration scene ([`Scene::room_corner`]) is the same floor and two walls
//! meeting ahead of the rig at 45° to its axis: walls seen obliquely show the lever arm apart
//! from the servo's gain, a wall square to the rig does not.

use super::{
    BoxShape, Checkerboard, Paint, Plane, Pose, Rectangle, Rgb, Scene, ScheduledPose, Shape, Stand,
    Surface, TargetSchedule, Texture,
};

/// The floor's height in the rig frame: the tilt axis is 0.60 m above it.
pub const FLOOR_Z_M: f64 = -0.60;

/// Distance from the tilt axis to the back wall.
const BACK_WALL_X_M: f64 = 3.60;
/// Distance from the tilt axis to either side wall.
const SIDE_WALL_Y_M: f64 = 2.20;
/// How far ahead of the tilt axis the corner of [`Scene::room_corner`] stands: its walls
/// come within 1.8 m of the rig, where the URG's range noise is under 2 cm, and fill its
/// whole field of view.
pub const ROOM_CORNER_APEX_M: f64 = 2.5;
/// Posters hang this far in front of the wall, so they are not coplanar with it: a paper
/// poster's millimetre. (At 5 mm the scanner calibration takes the posters for a bend in the
/// wall and biases the servo gain by 0.4 %, even on the ideal rig.)
const POSTER_OFFSET_M: f64 = 0.001;

/// Name of the default scene's checkerboard (the schedule's target).
const BOARD: &str = "board";
/// Where the board stands when not scheduled: to the right, beside the camera's view,
/// turned towards the rig, clear of the boxes' corners.
const PARKED_BOARD_M: [f64; 3] = [1.20, -1.05, 0.00];
/// The default schedule starts after a still period, so the first sweeps see the boxes with
/// nothing in front of them.
pub const SCHEDULE_START_S: f64 = 8.0;

/// Boxes on the floor: (name, centre x, centre y, size x/y/z, yaw in degrees).
const BOXES: [(&str, f64, f64, [f64; 3], f64); 7] = [
    ("box-a", 1.90, 0.55, [0.40, 0.50, 0.35], -29.0),
    ("box-b", 2.05, -0.45, [0.50, 0.40, 0.30], 33.0),
    ("box-c", 2.70, 0.05, [0.45, 0.45, 0.40], -44.0),
    ("box-d", 2.90, 1.20, [0.40, 0.60, 0.30], -23.0),
    ("box-e", 3.00, -1.25, [0.60, 0.40, 0.35], 22.0),
    ("box-f", 2.40, 1.60, [0.35, 0.35, 0.25], -11.0),
    ("box-g", 2.35, -1.05, [0.30, 0.30, 0.35], 21.0),
];

impl Scene {
    /// The built-in scene of the name `scanrig sim --scene` takes: `calibration-area`
    /// ([`Scene::calibration_area`]) or `room-corner` ([`Scene::room_corner`]).
    pub fn builtin(name: &str) -> Option<Scene> {
        match name {
            "calibration-area" => Some(Scene::calibration_area()),
            "room-corner" => Some(Scene::room_corner()),
            _ => None,
        }
    }

    /// The scanner-calibration scene: a room's corner seen across its diagonal — the floor
    /// and two walls turned 45° either way, meeting [`ROOM_CORNER_APEX_M`] ahead; nothing
    /// else (`docs/calibration.md` says why a corner).
    pub fn room_corner() -> Scene {
        let h = std::f64::consts::FRAC_1_SQRT_2;
        Scene {
            surfaces: vec![
                floor(),
                wall(
                    "left-wall",
                    [ROOM_CORNER_APEX_M, 0.0, 0.0],
                    [-h, -h, 0.0],
                    [180, 190, 200],
                ),
                wall(
                    "right-wall",
                    [ROOM_CORNER_APEX_M, 0.0, 0.0],
                    [-h, h, 0.0],
                    [185, 200, 180],
                ),
            ],
            schedule: None,
        }
    }

    /// The default scene, with [`calibration_schedule`] moving its checkerboard.
    pub fn calibration_area() -> Scene {
        let mut surfaces = vec![
            floor(),
            wall(
                "back-wall",
                [BACK_WALL_X_M, 0.0, 0.0],
                [-1.0, 0.0, 0.0],
                [205, 195, 175],
            ),
            wall(
                "left-wall",
                [0.0, SIDE_WALL_Y_M, 0.0],
                [0.0, -1.0, 0.0],
                [180, 190, 200],
            ),
            wall(
                "right-wall",
                [0.0, -SIDE_WALL_Y_M, 0.0],
                [0.0, 1.0, 0.0],
                [185, 200, 180],
            ),
            poster(
                "poster-rings",
                [-0.90, 0.50],
                [1.00, 0.70],
                Texture::Rings {
                    centre_m: [0.0, 0.0],
                    period_m: 0.06,
                    colors: vec![
                        [200, 40, 40],
                        [240, 220, 60],
                        [40, 60, 200],
                        [250, 250, 250],
                    ],
                },
            ),
            poster(
                "poster-blocks",
                [1.00, 0.60],
                [0.90, 0.90],
                Texture::Blocks {
                    cell_m: 0.1,
                    seed: 7,
                    colors: vec![
                        [230, 50, 50],
                        [50, 160, 70],
                        [40, 70, 210],
                        [240, 210, 40],
                        [20, 20, 20],
                        [245, 245, 245],
                    ],
                },
            ),
        ];
        surfaces.extend(
            BOXES
                .iter()
                .enumerate()
                .map(|(i, &(name, x, y, size_m, yaw))| {
                    surface(
                        name,
                        0.8,
                        Shape::Box(BoxShape {
                            pose: Pose {
                                position_m: [x, y, FLOOR_Z_M + size_m[2] / 2.0],
                                rpy_deg: [0.0, 0.0, yaw],
                            },
                            size_m,
                            face_colors: face_colors(i),
                        }),
                    )
                }),
        );
        surfaces.push(surface(
            BOARD,
            0.7,
            Shape::Checkerboard(Checkerboard {
                pose: Pose {
                    position_m: PARKED_BOARD_M,
                    rpy_deg: [90.0, 0.0, -90.0 - 40.0],
                },
                inner_corners: [8, 6],
                square_m: 0.06,
                margin_m: 0.03,
            }),
        ));
        surfaces.push(surface(
            "board-stand",
            0.3,
            Shape::Stand(Stand {
                under: BOARD.to_string(),
                width_m: 0.04,
                floor_z_m: FLOOR_Z_M,
                color: [60, 60, 60],
            }),
        ));
        Scene {
            surfaces,
            schedule: Some(calibration_schedule(BOARD, SCHEDULE_START_S)),
        }
    }
}

/// The default checkerboard schedule from `start_s`: 16 still poses, 5 s each, near (0.9 m)
/// to far (2.4 m), leaning back or forward and turned left or right by up to 45°, every one
/// fully in the nominal camera's image and crossed by the laser's ±40° sweep.
pub fn calibration_schedule(target: &str, start_s: f64) -> TargetSchedule {
    // (distance ahead, offset left, height, lean back °, turn left °)
    const POSES: [(f64, f64, f64, f64, f64); 16] = [
        (1.20, 0.00, 0.10, 0.0, 0.0),
        (0.90, 0.00, 0.10, 30.0, 0.0),
        (0.90, 0.10, 0.05, -30.0, 15.0),
        (1.00, -0.15, 0.10, 0.0, 40.0),
        (1.00, 0.15, 0.10, 0.0, -40.0),
        (1.30, 0.30, 0.20, 20.0, 30.0),
        (1.30, -0.30, 0.00, -20.0, -30.0),
        (1.50, 0.00, 0.10, 45.0, 0.0),
        (1.60, -0.40, 0.20, 15.0, 45.0),
        (1.60, 0.40, 0.00, -15.0, -45.0),
        (1.90, 0.20, 0.30, 35.0, -20.0),
        (1.90, -0.20, -0.05, -35.0, 20.0),
        (2.20, 0.50, 0.10, 10.0, 25.0),
        (2.20, -0.50, 0.10, -10.0, -25.0),
        (2.40, 0.00, 0.15, 25.0, 10.0),
        (2.40, 0.00, 0.25, 0.0, -10.0),
    ];
    TargetSchedule {
        target: target.to_string(),
        start_s,
        poses: POSES
            .iter()
            .map(|&(x, y, z, lean_deg, turn_deg)| still_board([x, y, z], lean_deg, turn_deg))
            .collect(),
    }
}

/// [`calibration_schedule`] plus four poses that put the board into the image's corners,
/// where distortion is strongest: the 20 views the intrinsics are tested and benchmarked
/// on. Pose 9 is lifted by 12 cm, clear of the boxes for the whole board.
pub fn intrinsics_schedule(target: &str, start_s: f64) -> TargetSchedule {
    let mut schedule = calibration_schedule(target, start_s);
    schedule.poses[9].pose.position_m[2] += 0.12;
    // (distance ahead, offset left, height, lean back °, turn left °), as the default's.
    for (x, y, z, lean_deg, turn_deg) in [
        (1.05, 0.22, 0.22, 20.0, -30.0),
        (1.05, -0.22, 0.22, -20.0, 30.0),
        (1.10, 0.22, -0.08, -25.0, -20.0),
        (1.10, -0.22, -0.08, 25.0, 20.0),
    ] {
        schedule
            .poses
            .push(still_board([x, y, z], lean_deg, turn_deg));
    }
    schedule
}

/// The board standing still for 5 s at `position_m`, leaning back by `lean_deg` and turned
/// left by `turn_deg` from facing the rig.
fn still_board(position_m: [f64; 3], lean_deg: f64, turn_deg: f64) -> ScheduledPose {
    ScheduledPose {
        dwell_s: 5.0,
        pose: Pose {
            position_m,
            // From facing the rig: roll 90° − lean tilts the front up, yaw turns it.
            rpy_deg: [90.0 - lean_deg, 0.0, -90.0 + turn_deg],
        },
        move_s: 0.0,
    }
}

fn surface(name: &str, reflectivity: f64, shape: Shape) -> Surface {
    Surface {
        name: name.to_string(),
        reflectivity,
        shape,
    }
}

/// The floor, [`FLOOR_Z_M`] below the tilt axis, in half-metre tiles.
fn floor() -> Surface {
    surface(
        "floor",
        0.6,
        Shape::Plane(Plane {
            point_m: [0.0, 0.0, FLOOR_Z_M],
            normal: [0.0, 0.0, 1.0],
            paint: Paint::Texture(Texture::Blocks {
                cell_m: 0.5,
                seed: 1,
                colors: vec![[110, 105, 100], [125, 120, 112], [98, 95, 92]],
            }),
        }),
    )
}

fn wall(name: &str, point_m: [f64; 3], normal: [f64; 3], color: Rgb) -> Surface {
    surface(
        name,
        0.8,
        Shape::Plane(Plane {
            point_m,
            normal,
            paint: Paint::Color(color),
        }),
    )
}

/// A poster on the back wall, centred at (y, z) = `centre_yz_m`, facing the rig.
fn poster(name: &str, centre_yz_m: [f64; 2], size_m: [f64; 2], texture: Texture) -> Surface {
    let [y, z] = centre_yz_m;
    surface(
        name,
        0.7,
        Shape::Rectangle(Rectangle {
            pose: Pose::facing_rig([BACK_WALL_X_M - POSTER_OFFSET_M, y, z]),
            size_m,
            paint: Paint::Texture(texture),
        }),
    )
}

/// Six distinct colours for box `index`'s faces: hues 60° apart, turned per box, alternating
/// bright and dark so neighbouring faces differ in brightness too.
fn face_colors(index: usize) -> [Rgb; 6] {
    std::array::from_fn(|face| {
        let hue_deg = (index as f64 * 23.0 + face as f64 * 60.0) % 360.0;
        let value = if face % 2 == 0 { 0.9 } else { 0.6 };
        hsv_to_rgb(hue_deg, 0.75, value)
    })
}

fn hsv_to_rgb(hue_deg: f64, saturation: f64, value: f64) -> Rgb {
    let channel = |n: f64| {
        let k = (n + hue_deg / 60.0) % 6.0;
        let v = value - value * saturation * k.min(4.0 - k).clamp(0.0, 1.0);
        (v * 255.0).round() as u8
    };
    [channel(5.0), channel(3.0), channel(1.0)]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::{CompiledScene, GroundTruth, LaserEnvelope, Ray};
    use scanrig_core::geometry::vec3::distance;
    use scanrig_core::geometry::{LaserPose, RigCamera};
    use scanrig_core::rig::{Calibration, ScannerMechanics};

    /// The UBG-04LX-F01's reach (steps 44..=725 of 1024 around 384, 20 mm–5.6 m) on a ±40°
    /// sweep with the nominal mechanics.
    pub(crate) fn urg_envelope() -> LaserEnvelope {
        let step = std::f64::consts::TAU / 1024.0;
        LaserEnvelope {
            mechanics: ScannerMechanics::nominal(),
            tilt_rad: [-40f64.to_radians(), 40f64.to_radians()],
            range_m: [0.020, 5.600],
            beam_angle_rad: [(44.0 - 384.0) * step, (725.0 - 384.0) * step],
        }
    }

    fn parked() -> CompiledScene {
        let scene = Scene::calibration_area();
        scene.compile_at(SCHEDULE_START_S - 1.0).expect("valid")
    }

    fn camera() -> RigCamera {
        RigCamera::from_calibration(&Calibration::nominal())
    }

    /// Re-derives each listed corner's visibility by casting the sensors' own rays, rather
    /// than trusting the sight-line test that produced the list.
    #[test]
    fn at_least_24_box_corners_are_seen_by_laser_and_camera() {
        let scene = parked();
        let (cam, envelope) = (camera(), urg_envelope());
        let corners = scene.visible_box_corners(&cam, &envelope);
        assert!(corners.len() >= 24, "only {} corners", corners.len());
        let boxes: std::collections::BTreeSet<_> =
            corners.iter().map(|c| c.corner.surface).collect();
        assert!(boxes.len() >= 6, "corners on only {} boxes", boxes.len());
        for c in &corners {
            let p = c.corner.position_m;
            let s = c.laser;
            assert!(s.tilt_rad.abs() <= 40f64.to_radians() + 1e-12);
            assert!((0.020..=5.6).contains(&s.range_m));
            assert!(s.beam_angle_rad.abs() <= 120f64.to_radians());
            let pose = LaserPose::new(&envelope.mechanics, s.tilt_rad);
            assert!(distance(pose.point_m(s.range_m, s.beam_angle_rad), p) < 1e-9);
            let beam = Ray {
                origin_m: pose.origin_m(),
                direction: pose.beam_direction(s.beam_angle_rad),
            };
            // The beam passes exactly through the corner and may graze past it within
            // rounding; what matters is that nothing nearer is in the way.
            let hit = scene.nearest_hit(&beam, s.range_m - 1e-6);
            assert!(hit.is_none(), "laser view of {c:?} blocked at {hit:?}");
            assert!(cam.contains_pixel(c.pixel));
            let (sight, length) = Ray::between(cam.centre_in_rig_m(), p).expect("apart");
            let hit = scene.nearest_hit(&sight, length - 1e-6);
            assert!(hit.is_none(), "camera view of {c:?} blocked at {hit:?}");
        }
    }

    #[test]
    fn every_box_has_six_different_face_colours() {
        for (i, _) in BOXES.iter().enumerate() {
            let colors: std::collections::BTreeSet<Rgb> = face_colors(i).into_iter().collect();
            assert_eq!(colors.len(), 6, "box {i}");
        }
    }

    #[test]
    fn every_scheduled_board_pose_is_seen_whole_by_both_sensors() {
        let scene = Scene::calibration_area();
        let schedule = scene.schedule.clone().expect("default has a schedule");
        assert!((10..=20).contains(&schedule.poses.len()));
        let (cam, envelope) = (camera(), urg_envelope());
        let (mut nearest, mut farthest, mut steepest) = (f64::MAX, 0.0f64, 0.0f64);
        for i in 0..schedule.poses.len() {
            let t = schedule.pose_start_s(i) + 0.5 * schedule.poses[i].dwell_s;
            let still = scene.compile_at(t).expect("valid");
            let board = still.surface_id(BOARD).expect("board");
            let Some(Shape::Checkerboard(b)) = still.surface(board).map(|s| &s.shape) else {
                panic!("board is a checkerboard");
            };
            assert_eq!(b.pose, schedule.poses[i].pose);
            for p in b.inner_corners_m() {
                assert!(still.camera_sighting(&cam, p).is_some(), "pose {i}: {p:?}");
                assert!(
                    still.laser_sighting(&envelope, p).is_some(),
                    "pose {i}: {p:?}"
                );
            }
            nearest = nearest.min(b.pose.position_m[0]);
            farthest = farthest.max(b.pose.position_m[0]);
            let front = b.pose.frame().axis(2);
            steepest = steepest.max((-front[0]).acos().to_degrees());
        }
        assert!(nearest <= 1.0 && farthest >= 2.0, "{nearest}..{farthest}");
        assert!((40.0..=50.0).contains(&steepest), "{steepest}");
    }

    #[test]
    fn board_stands_parked_outside_the_schedule() {
        let scene = Scene::calibration_area();
        let parked = scene.board_pose_at(0.0).expect("scheduled target");
        assert_eq!(parked.position_m, PARKED_BOARD_M);
        let first = scene.board_pose_at(SCHEDULE_START_S).expect("scheduled");
        assert_ne!(first, parked);
        let end = scene
            .schedule
            .as_ref()
            .map(TargetSchedule::end_s)
            .unwrap_or(0.0);
        assert_eq!(scene.board_pose_at(end), Some(parked));
    }

    #[test]
    fn default_scene_round_trips_through_toml() {
        let scene = Scene::calibration_area();
        let text = scene.to_toml_string().expect("writes");
        assert_eq!(Scene::from_toml_str(&text).expect("reads"), scene);
    }

    #[test]
    fn ground_truth_lists_faces_corners_and_board_corners() {
        let scene = parked();
        let truth = GroundTruth::new(&scene, &camera(), &urg_envelope(), 0.0);
        assert_eq!(truth.surfaces.len(), scene.scene().surfaces.len());
        assert_eq!(truth.corners.len(), 8 * BOXES.len());
        let both = truth
            .corners
            .iter()
            .filter(|c| c.pixel.is_some() && c.laser.is_some())
            .count();
        assert_eq!(
            both,
            scene.visible_box_corners(&camera(), &urg_envelope()).len()
        );
        assert_eq!(truth.checkerboards.len(), 1);
        assert_eq!(truth.checkerboards[0].inner_corners_m.len(), 48);
        let stand = scene.surface_id("board-stand").expect("stand");
        assert_eq!(truth.surfaces[stand.index()].faces.len(), 6);
        let text = truth.to_toml_string().expect("writes");
        assert_eq!(GroundTruth::from_toml_str(&text).expect("reads"), truth);
    }
}
