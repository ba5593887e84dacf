//! `scanrig sim snapshot`: one rendered camera frame (PNG) and one laser sweep (PLY) of the
//! virtual rig's scene, straight from the simulator (no devices, no recording), to see what
//! the rig sees.

use std::path::{Path, PathBuf};

use scanrig::export::{SweepCloud, write_ply};
use scanrig_core::geometry::{LaserPose, RigCamera};
use scanrig_sim::camera::{SimCamera, SimCameraConfig};
use scanrig_sim::laser::{Laser, LaserConfig, ScanTiming, UrgGeometry};
use scanrig_sim::rig::RigSimConfig;
use scanrig_sweep::OrganizedSweep;

/// The sweep: −30° to +30° at 30°/s, one scan per 25 ms.
const SWEEP_DEG: [f64; 2] = [-30.0, 30.0];
const RATE_DEG_PER_S: f64 = 30.0;
const PERIOD_S: f64 = 0.025;

/// What the snapshot wrote: `sim snapshot`'s `--json` object.
#[derive(Debug, serde::Serialize)]
pub struct Snapshot {
    pub frame: PathBuf,
    pub sweep: PathBuf,
    pub points: usize,
}

/// Why the snapshot failed.
#[derive(Debug, thiserror::Error)]
pub enum SnapshotError {
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("scene: {0}")]
    Scene(#[from] scanrig_sim::scene::SceneError),
    #[error("camera: {0}")]
    Camera(#[from] scanrig_sim::camera::SimCameraError),
    #[error("{path}: {message}")]
    Image { path: PathBuf, message: String },
    #[error(transparent)]
    Export(#[from] scanrig::export::ExportError),
}

/// Renders frame 0 and ray-casts one sweep of `config`'s scene into `out`.
pub fn snapshot(config: &RigSimConfig, out: &Path) -> Result<Snapshot, SnapshotError> {
    std::fs::create_dir_all(out).map_err(|source| SnapshotError::Io {
        path: out.into(),
        source,
    })?;
    let truth = config.truth.calibration();
    let camera = RigCamera::from_calibration(&truth);
    let camera_config = if config.ideal {
        SimCameraConfig::ideal(camera)
    } else {
        SimCameraConfig::new(camera)
    };
    let frame = SimCamera::new(&camera_config, config.scene.clone())?.frame(0)?;
    let frame_path = out.join("snapshot.png");
    image::save_buffer(
        &frame_path,
        &frame.data,
        frame.width,
        frame.height,
        image::ExtendedColorType::Rgb8,
    )
    .map_err(|e| SnapshotError::Image {
        path: frame_path.clone(),
        message: e.to_string(),
    })?;

    let sweep = sweep(config)?;
    let sweep_path = out.join("snapshot.ply");
    write_ply(&sweep_path, &SweepCloud::new(&sweep, None)?)?;
    Ok(Snapshot {
        frame: frame_path,
        sweep: sweep_path,
        points: sweep.valid_points(),
    })
}

/// One sweep ray-cast through the true mechanics at a steadily rising tilt.
fn sweep(config: &RigSimConfig) -> Result<OrganizedSweep, SnapshotError> {
    let mechanics = config.truth.mechanics();
    let geometry = UrgGeometry::UBG_04LX_F01;
    let laser_config = if config.ideal {
        LaserConfig::ideal(geometry, mechanics)
    } else {
        LaserConfig::new(geometry, mechanics)
    };
    let mut laser = Laser::new(laser_config, config.seed);
    let scene = config.scene.compile_at(0.0)?;
    let [from, to] = SWEEP_DEG.map(f64::to_radians);
    let rate = RATE_DEG_PER_S.to_radians();
    let tilt = |t: f64| from + rate * t;
    let scans = ((to - from) / rate / PERIOD_S) as usize;
    let width = geometry.steps().count();
    let mut sweep = OrganizedSweep {
        index: 0,
        width,
        first_step: geometry.amin,
        scan_stamps_ns: Vec::with_capacity(scans),
        points_m: Vec::with_capacity(scans * width),
        time_s: Vec::with_capacity(scans * width),
        intensity: None,
    };
    for k in 0..scans {
        let timing = ScanTiming {
            step0_time_s: k as f64 * PERIOD_S,
            period_s: PERIOD_S,
        };
        let scan = laser.scan(&scene, timing, tilt);
        sweep
            .scan_stamps_ns
            .push((timing.step0_time_s * 1e9) as i64);
        for (step, &range_mm) in scan.steps.iter().zip(&scan.ranges_mm) {
            let point = match step.error {
                Some(_) => [f32::NAN; 3],
                None => {
                    let p = LaserPose::new(&mechanics, step.tilt_rad)
                        .point_m(f64::from(range_mm) / 1000.0, step.beam_angle_rad);
                    [p[0] as f32, p[1] as f32, p[2] as f32]
                }
            };
            sweep.points_m.push(point);
            sweep.time_s.push(step.time_s as f32);
        }
    }
    Ok(sweep)
}
