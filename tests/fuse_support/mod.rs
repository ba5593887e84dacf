//! The virtual rig for fusion tests and benches: a scene with a blue panel in front of a red
//! wall over a green floor, a sweep ray-cast through [`LaserPose`] (with each cell's true
//! surface), and frames rendered by the ideal simulated camera.

#![allow(dead_code)]

use image::RgbImage;
use scanrig_core::geometry::{LaserPose, RigCamera, Vec3};
use scanrig_core::numerics::rng::Rng;
use scanrig_core::rig::{Calibration, CameraModel, PaperModel, ScannerMechanics};
use scanrig_sim::camera::{SimCamera, SimCameraConfig};
use scanrig_sim::laser::UrgGeometry;
use scanrig_sim::scene::{
    CompiledScene, Paint, Plane, Pose, Ray, Rectangle, Rgb, Scene, Shape, Surface, SurfaceId,
};
use scanrig_sweep::OrganizedSweep;

pub const RED: Rgb = [200, 40, 40];
pub const GREEN: Rgb = [40, 170, 60];
pub const BLUE: Rgb = [40, 60, 200];

/// Where the wall stands (x, m) and the panel (x, m), so the panel hides a band of wall
/// ~0.08 m (camera–laser height difference) × (3.0 − 1.0) / 1.0 ≈ 0.16 m tall below it.
pub const WALL_X_M: f64 = 3.0;
pub const PANEL_X_M: f64 = 1.0;

/// Red wall, green floor, blue panel facing the rig.
pub fn occluder_scene() -> Scene {
    scene_with_panel_at([PANEL_X_M, 0.05, -0.05])
}

/// [`occluder_scene`] with the panel's centre at `panel_m`.
pub fn scene_with_panel_at(panel_m: Vec3) -> Scene {
    let surface = |name: &str, shape| Surface {
        name: name.into(),
        reflectivity: 0.8,
        shape,
    };
    Scene {
        surfaces: vec![
            surface(
                "wall",
                Shape::Plane(Plane {
                    point_m: [WALL_X_M, 0.0, 0.0],
                    normal: [-1.0, 0.0, 0.0],
                    paint: Paint::Color(RED),
                }),
            ),
            surface(
                "floor",
                Shape::Plane(Plane {
                    point_m: [0.0, 0.0, -0.6],
                    normal: [0.0, 0.0, 1.0],
                    paint: Paint::Color(GREEN),
                }),
            ),
            surface(
                "panel",
                Shape::Rectangle(Rectangle {
                    pose: Pose::facing_rig(panel_m),
                    size_m: [0.6, 0.4],
                    paint: Paint::Color(BLUE),
                }),
            ),
        ],
        schedule: None,
    }
}

/// The paint of each test surface (by id), for classifying colours.
pub fn paint_of(surface: SurfaceId) -> Rgb {
    [RED, GREEN, BLUE][surface.index()]
}

/// Which of red, green, blue (0, 1, 2) dominates `c`, by 1.5× over both others, if one does.
pub fn hue(c: [u8; 3]) -> Option<usize> {
    let c = c.map(f32::from);
    (0..3).find(|&i| (0..3).all(|j| j == i || c[i] > 1.5 * c[j]))
}

/// The hue class of a paint.
pub fn paint_hue(surface: SurfaceId) -> Option<usize> {
    hue(paint_of(surface))
}

/// A ray-cast sweep and each cell's true surface.
pub struct VirtualSweep {
    pub sweep: OrganizedSweep,
    pub truth: Vec<Option<SurfaceId>>,
    /// Where each beam really hit (before noise).
    pub true_points: Vec<Option<Vec3>>,
}

/// Range noise like the URG's: σ = 10 mm below 1 m, 1 % of the range beyond.
pub fn urg_sigma_m(range_m: f64) -> f64 {
    if range_m < 1.0 { 0.010 } else { 0.01 * range_m }
}

/// `rows` scans at tilts evenly from `tilt_rad[0]` to `[1]`, every UBG-04LX step, each a
/// single exact ray (plus Gaussian range noise when `noise_seed` is given), 25 ms apart
/// starting at `start_ns`.
pub fn laser_sweep(
    scene: &CompiledScene,
    mechanics: &ScannerMechanics,
    tilt_rad: [f64; 2],
    rows: usize,
    noise_seed: Option<u64>,
    start_ns: i64,
) -> VirtualSweep {
    let urg = UrgGeometry::UBG_04LX_F01;
    let angles = urg.angles();
    let steps: Vec<u32> = urg.steps().collect();
    let (dmin, dmax) = (
        f64::from(urg.dmin_mm) / 1000.0,
        f64::from(urg.dmax_mm) / 1000.0,
    );
    let mut points = Vec::with_capacity(rows * steps.len());
    let mut truth = Vec::with_capacity(rows * steps.len());
    let mut time_s = Vec::with_capacity(rows * steps.len());
    let mut true_points = Vec::with_capacity(rows * steps.len());
    for r in 0..rows {
        let f = if rows > 1 {
            r as f64 / (rows - 1) as f64
        } else {
            0.5
        };
        let pose = LaserPose::new(mechanics, tilt_rad[0] + f * (tilt_rad[1] - tilt_rad[0]));
        for (k, &step) in steps.iter().enumerate() {
            let theta = angles.angle_rad(step);
            let ray = Ray {
                origin_m: pose.origin_m(),
                direction: pose.beam_direction(theta),
            };
            time_s.push(r as f32 * 0.025 + k as f32 * 0.025 / 1024.0);
            match scene.nearest_hit(&ray, dmax) {
                Some(hit) if hit.distance_m >= dmin => {
                    let mut range = hit.distance_m;
                    if let Some(seed) = noise_seed {
                        let mut rng = Rng::for_stream(&[seed, r as u64, u64::from(step)]);
                        range += urg_sigma_m(range) * rng.normal();
                    }
                    points.push(pose.point_m(range, theta).map(|c| c as f32));
                    truth.push(Some(hit.surface));
                    true_points.push(Some(hit.point_m));
                }
                _ => {
                    points.push([f32::NAN; 3]);
                    truth.push(None);
                    true_points.push(None);
                }
            }
        }
    }
    VirtualSweep {
        sweep: OrganizedSweep {
            index: 0,
            width: steps.len(),
            first_step: urg.amin,
            scan_stamps_ns: (0..rows as i64)
                .map(|r| start_ns + r * 25_000_000)
                .collect(),
            points_m: points,
            time_s,
            intensity: None,
        },
        truth,
        true_points,
    }
}

/// The nominal rig: its camera and laser mechanics.
pub fn nominal_rig() -> (RigCamera, ScannerMechanics) {
    let calibration = Calibration::nominal();
    (
        RigCamera::from_calibration(&calibration),
        calibration.scanner,
    )
}

/// The paper's eq. 4-5 model equal to `camera` without its distortion (centred on the camera,
/// 0.10 m above the laser axis, so cy1 = 100 mm; scales fx, fy; centres cx, cy), and that
/// distortion-free pinhole camera: the two project alike.
pub fn paper_model_of(camera: RigCamera) -> (PaperModel, RigCamera) {
    let m = camera.model;
    let paper = PaperModel {
        cx: [0.0, m.fx, m.cx, 0.0],
        cy: [100.0, m.fy, m.cy, 0.0],
    };
    let pinhole = RigCamera {
        model: CameraModel {
            distortion: [0.0; 5],
            ..m
        },
        ..camera
    };
    (paper, pinhole)
}

/// The raw frame the ideal simulated camera takes of `scene` through `camera`.
pub fn render(scene: &Scene, camera: RigCamera) -> RgbImage {
    let mut sim = SimCamera::new(&SimCameraConfig::ideal(camera), scene.clone()).expect("camera");
    let frame = sim.frame(0).expect("frame");
    RgbImage::from_raw(frame.width, frame.height, frame.data).expect("rgb8")
}

/// Whether the camera's sight line to `p` is blocked by another surface first.
pub fn hidden_from(scene: &CompiledScene, centre: Vec3, p: Vec3) -> bool {
    scene.is_blocked(centre, p, 0.01)
}
