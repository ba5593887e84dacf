//! How close the demo's outputs are to the virtual rig's ground truth, read back from
//! `processed.mcap` (so the check covers what a user gets, not an in-memory copy).
//!
//! * Geometry: every returned point's distance to the nearest scene surface, at the instant
//!   of its sweep (the checkerboard moves), against the URG's range noise σ.
//! * Depth maps: at known pixels of `/camera/depth`, the depth against the true scene depth
//!   ray-cast from the true camera through the rectified pixel.

use std::collections::HashMap;
use std::path::Path;

use scanrig::export::pointcloud2::from_point_cloud2;
use scanrig_core::contract::processed_topics as topics;
use scanrig_core::geometry::vec3;
use scanrig_core::rig::Calibration;
use scanrig_log::LogReader;
use scanrig_log::msg::sensor_msgs::{Image, PointCloud2};
use scanrig_sim::scene::{CompiledScene, Ray, Scene};
use scanrig_sweep::RangeNoise;

/// Points checked per sweep at most (evenly spread): enough for stable statistics in debug
/// builds.
const POINTS_PER_SWEEP: usize = 4000;
/// Depth pixels checked per map at most.
const PIXELS_PER_MAP: usize = 4000;

/// Summary statistics of absolute errors, millimetres.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct ErrorStats {
    pub samples: usize,
    pub rms_mm: f64,
    pub p95_mm: f64,
    pub max_mm: f64,
}

impl ErrorStats {
    fn new(mut errors_m: Vec<f64>) -> Option<Self> {
        if errors_m.is_empty() {
            return None;
        }
        errors_m.sort_by(f64::total_cmp);
        let n = errors_m.len();
        let rms = (errors_m.iter().map(|e| e * e).sum::<f64>() / n as f64).sqrt();
        Some(ErrorStats {
            samples: n,
            rms_mm: rms * 1e3,
            p95_mm: errors_m[(n * 95 / 100).min(n - 1)] * 1e3,
            max_mm: errors_m[n - 1] * 1e3,
        })
    }
}

/// How far a calibration is from the truth.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct CalibrationErrors {
    pub fx_percent: f64,
    pub fy_percent: f64,
    pub cx_px: f64,
    pub cy_px: f64,
    /// The angle of R_estimated · R_trueᵀ, degrees.
    pub rotation_deg: f64,
    /// |t_estimated − t_true| of T_cam←rig, millimetres.
    pub translation_mm: f64,
    /// The lever arm, millimetres.
    pub dx_mm: f64,
    pub dz_mm: f64,
    /// The servo's gain, relative, %.
    pub servo_gain_percent: f64,
    /// The servo's zero, degrees.
    pub servo_zero_deg: f64,
    /// The servo's lag, milliseconds.
    pub servo_lag_ms: f64,
    /// The servo's deadband, µs.
    pub servo_deadband_us: f64,
    /// The camera–laser time offset, milliseconds.
    pub time_offset_ms: f64,
}

/// The errors of `estimated` against `truth` (signed for the intrinsics).
pub fn calibration_errors(estimated: &Calibration, truth: &Calibration) -> CalibrationErrors {
    let (e, t) = (&estimated.camera, &truth.camera);
    let (es, ts) = (&estimated.scanner, &truth.scanner);
    let (re, rt) = (
        estimated.camera_from_rig.rotation_matrix(),
        truth.camera_from_rig.rotation_matrix(),
    );
    let trace: f64 = (0..3)
        .map(|i| (0..3).map(|k| re[i][k] * rt[i][k]).sum::<f64>())
        .sum();
    CalibrationErrors {
        fx_percent: 100.0 * (e.fx - t.fx) / t.fx,
        fy_percent: 100.0 * (e.fy - t.fy) / t.fy,
        cx_px: e.cx - t.cx,
        cy_px: e.cy - t.cy,
        rotation_deg: ((trace - 1.0) / 2.0).clamp(-1.0, 1.0).acos().to_degrees(),
        translation_mm: 1e3
            * vec3::distance(
                estimated.camera_from_rig.translation_m,
                truth.camera_from_rig.translation_m,
            ),
        dx_mm: 1e3 * (es.dx_m - ts.dx_m),
        dz_mm: 1e3 * (es.dz_m - ts.dz_m),
        servo_gain_percent: 100.0 * (es.servo_gain_rad_per_us / ts.servo_gain_rad_per_us - 1.0),
        servo_zero_deg: (es.servo_zero_rad - ts.servo_zero_rad).to_degrees(),
        servo_lag_ms: 1e3 * (es.servo_lag_s - ts.servo_lag_s),
        servo_deadband_us: es.servo_deadband_us - ts.servo_deadband_us,
        time_offset_ms: 1e3 * (e.time_offset_s - t.time_offset_s),
    }
}

/// The demo's accuracy against the ground truth.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Accuracy {
    /// Point-to-surface distances of the sweeps' returns.
    pub geometry: Option<ErrorStats>,
    /// RMS of distance / range σ at each point (1 is what the sensor's noise explains).
    pub normalized_rms: Option<f64>,
    /// Depth-map pixels against the true depth.
    pub depth: Option<ErrorStats>,
}

/// The scene as the rig ran it, compiled once per pose of the moving target.
struct SceneClock<'a> {
    scene: &'a Scene,
    epoch_host_ns: i64,
    compiled: HashMap<SceneKey, Option<CompiledScene>>,
}

/// What tells two instants' scenes apart: the target's pose index, and while it glides to
/// that pose, the millisecond (a board at walking speed moves a millimetre in it).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
struct SceneKey {
    pose: Option<usize>,
    gliding_ms: Option<i64>,
}

impl<'a> SceneClock<'a> {
    fn new(scene: &'a Scene, epoch_host_ns: i64) -> Self {
        SceneClock {
            scene,
            epoch_host_ns,
            compiled: HashMap::new(),
        }
    }

    fn scene_time_s(&self, host_ns: i64) -> f64 {
        (host_ns - self.epoch_host_ns) as f64 * 1e-9
    }

    /// Which pose of the target holds at `host_ns` (`None`: none scheduled then), and
    /// whether the target is still gliding there.
    fn key(&self, host_ns: i64) -> SceneKey {
        let t = self.scene_time_s(host_ns);
        let schedule = self.scene.schedule.as_ref();
        let pose = schedule.and_then(|s| s.index_at(t));
        let gliding = schedule
            .zip(pose)
            .is_some_and(|(s, i)| s.pose_at(t) != Some(s.poses[i].pose));
        SceneKey {
            pose,
            gliding_ms: gliding.then(|| (t * 1e3).round() as i64),
        }
    }

    /// The scene at `host_ns`: still poses' kept, a glide's only its latest millisecond's
    /// (points come in time order; a glide has thousands).
    fn at(&mut self, host_ns: i64) -> Option<&CompiledScene> {
        let t = self.scene_time_s(host_ns);
        let key = self.key(host_ns);
        if key.gliding_ms.is_some() {
            self.compiled
                .retain(|k, _| k.gliding_ms.is_none() || *k == key);
        }
        self.compiled
            .entry(key)
            .or_insert_with(|| self.scene.compile_at(t).ok())
            .as_ref()
    }
}

/// Measures `processed` (a `process` output) against `scene` as the rig ran it: scene time
/// is host time minus `epoch_host_ns`; `truth` is the rig's true calibration. Each point is
/// judged against the scene at its own time; depth maps of sweeps during which the target
/// moved are left out (their mesh mixes two scenes).
pub fn measure(
    processed: &Path,
    scene: &Scene,
    epoch_host_ns: i64,
    truth: &Calibration,
) -> Result<Accuracy, scanrig_log::LogError> {
    let reader = LogReader::open(&[processed])?;
    let mut clock = SceneClock::new(scene, epoch_host_ns);
    let noise = RangeNoise::URG_04LX;
    let laser_origin = [truth.scanner.dx_m, 0.0, truth.scanner.dz_m];
    let (mut distances, mut normalized) = (Vec::new(), Vec::new());
    // Sweeps that start and end in the same still pose (the target moves only while gliding
    // into a pose, at its start), by stamp.
    let mut still_sweeps = std::collections::HashSet::new();
    for (_, msg) in reader.read_topic::<PointCloud2>(topics::POINTS)? {
        let Ok(cloud) = from_point_cloud2(&msg) else {
            continue;
        };
        let stamp_ns = msg.header.stamp.as_nanos();
        let times = cloud.time_s.clone().unwrap_or_default();
        let last_ns = stamp_ns + (times.iter().copied().fold(0.0f32, f32::max) as f64 * 1e9) as i64;
        let (first, last) = (clock.key(stamp_ns), clock.key(last_ns));
        if first.pose == last.pose && first.gliding_ms.is_none() && last.gliding_ms.is_none() {
            still_sweeps.insert(stamp_ns);
        }
        let returns: Vec<(i64, [f64; 3])> = cloud
            .points_m
            .iter()
            .zip(times.iter().chain(std::iter::repeat(&0.0)))
            .filter(|(p, _)| p[0].is_finite())
            .map(|(p, &t)| (stamp_ns + (f64::from(t) * 1e9) as i64, p.map(f64::from)))
            .collect();
        let stride = (returns.len() / POINTS_PER_SWEEP).max(1);
        for &(t_ns, p) in returns.iter().step_by(stride) {
            let Some(compiled) = clock.at(t_ns) else {
                continue;
            };
            if let Some((_, d)) = compiled.closest_surface(p) {
                distances.push(d);
                // The range is measured from the mirror, which sits within a few cm of this
                // point's origin; σ depends on range only weakly, so this is close enough.
                normalized.push(d / noise.sigma_m(vec3::distance(p, laser_origin)));
            }
        }
    }
    // Depth maps are stamped with their frame; a sweep's map is published with it, so pair
    // them in order.
    let sweep_stamps: Vec<i64> = reader
        .read_topic::<PointCloud2>(topics::POINTS)?
        .iter()
        .map(|(_, m)| m.header.stamp.as_nanos())
        .collect();
    let mut depth_errors = Vec::new();
    let camera = truth.camera.rectified();
    let rig_from_camera = truth.camera_from_rig.inverse();
    let origin = rig_from_camera.apply([0.0; 3]);
    let depth_maps = reader.read_topic::<Image>(topics::DEPTH)?;
    for ((_, msg), sweep_ns) in depth_maps.iter().zip(&sweep_stamps) {
        if !still_sweeps.contains(sweep_ns) {
            continue;
        }
        let Some(compiled) = clock.at(msg.header.stamp.as_nanos()) else {
            continue;
        };
        let known: Vec<(usize, f32)> = msg
            .data
            .chunks_exact(4)
            .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
            .enumerate()
            .filter(|(_, d)| d.is_finite())
            .collect();
        let stride = (known.len() / PIXELS_PER_MAP).max(1);
        let width = msg.width.max(1) as usize;
        for &(i, depth_m) in known.iter().step_by(stride) {
            let (u, v) = ((i % width) as f64, (i / width) as f64);
            let ray_cam = [
                (u - camera.cx) / camera.fx,
                (v - camera.cy) / camera.fy,
                1.0,
            ];
            let through = rig_from_camera.apply(ray_cam);
            let Some((ray, _)) = Ray::between(origin, through) else {
                continue;
            };
            if let Some(hit) = compiled.nearest_hit(&ray, 100.0) {
                // Depth along the optical axis: the hit distance times the ray's cosine.
                let cos = 1.0 / vec3::norm(ray_cam);
                depth_errors.push((hit.distance_m * cos - f64::from(depth_m)).abs());
            }
        }
    }
    Ok(Accuracy {
        normalized_rms: (!normalized.is_empty()).then(|| {
            (normalized.iter().map(|x| x * x).sum::<f64>() / normalized.len() as f64).sqrt()
        }),
        geometry: ErrorStats::new(distances),
        depth: ErrorStats::new(depth_errors),
    })
}
