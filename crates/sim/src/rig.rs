//! The whole virtual rig: the URG emulator measuring the scene by ray casting at the tilt the
//! emulated servo's shaft really has, the Maestro emulator driving that servo, and (with the
//! camera renderer) the camera — each device on its stable path under
//! [`super::pty::runtime_dir`] (`urg`, `maestro`, `camera.sock`), as `scanrig sim` serves them.
//!
//! [`TrueRig`] is what only the simulator knows — the rig's true mechanics, servo, camera and
//! clocks — and [`TrueRig::calibration`] exports it as a calibration file, so tests compare
//! estimates with the truth like with like.

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::{Duration, Instant};

use super::camera::{CameraRunner, SimCamera, SimCameraConfig};
use super::laser::{Laser, LaserConfig, ScanTiming, SceneTimeline, UrgGeometry};
use super::maestro::{MaestroConfig, MaestroEmulator, MaestroRunner};
use super::scene::{CompiledScene, Scene};
use super::servo::{ServoModel, ServoParams};
use super::urg::serve::{self, Runner};
use super::urg::{ClockConfig, EmulatorConfig, FaultConfig, RangeSource, ScanValues, UrgEmulator};
use scanrig_core::clock::{HostClock, TimeSource};
use scanrig_core::geometry::RigCamera;
use scanrig_core::rig::{Calibration, CameraModel, RigidTransform, ScannerMechanics};
use scanrig_devices::camera::socket::FrameServer;
use scanrig_urg::scip::Parameters;

/// What only the simulator knows about the rig.
#[derive(Debug, Clone, PartialEq)]
pub struct TrueRig {
    /// The laser's optical centre from the tilt axis along and across the scan plane, m
    /// (the calibration's `dx_m`, `dz_m`).
    pub lever_arm_m: [f64; 2],
    /// The servo's physics, which the calibration's servo terms model
    /// ([`TrueRig::mechanics`]).
    pub servo: ServoParams,
    pub camera: CameraModel,
    pub camera_from_rig: RigidTransform,
    /// The URG's counter at the rig's start and its rate error.
    pub urg_clock: ClockConfig,
    /// One mirror turn in device ms: the nominal 25 ms regulated only to a fraction of a
    /// percent, never locked to the counter.
    pub scan_period_ms: f64,
    /// Camera clock minus host clock, s.
    pub camera_clock_offset_s: f64,
}

impl Default for TrueRig {
    /// A unit that is close to, but not, nominal — so calibration has something to find.
    fn default() -> Self {
        Self {
            lever_arm_m: [0.0935, 0.0182],
            servo: ServoParams {
                gain_rad_per_us: 0.0017,
                zero_rad: 0.6_f64.to_radians(),
                ..ServoParams::hs422()
            },
            camera: CameraModel {
                fx: 588.2,
                fy: 586.9,
                cx: 372.8,
                cy: 241.7,
                distortion: [-0.205, 0.086, 0.0006, -0.0005, -0.011],
                ..CameraModel::nominal()
            },
            camera_from_rig: nudged(RigidTransform::nominal_camera_from_rig()),
            urg_clock: ClockConfig {
                offset_ms: 5_000.0,
                drift: 100e-6,
            },
            scan_period_ms: 25.0 * (1.0 + 3e-4),
            camera_clock_offset_s: 0.0,
        }
    }
}

/// The nominal camera pose turned by a fraction of a degree and moved by millimetres, as a
/// real bracket would hold it.
fn nudged(nominal: RigidTransform) -> RigidTransform {
    let (rx, ry, rz) = (
        0.4_f64.to_radians(),
        -0.3_f64.to_radians(),
        0.7_f64.to_radians(),
    );
    let (cx, sx, cy, sy, cz, sz) = (rx.cos(), rx.sin(), ry.cos(), ry.sin(), rz.cos(), rz.sin());
    let turn = [
        [cy * cz, sx * sy * cz - cx * sz, cx * sy * cz + sx * sz],
        [cy * sz, sx * sy * sz + cx * cz, cx * sy * sz - sx * cz],
        [-sy, sx * cy, cx * cy],
    ];
    let turned = RigidTransform::from_rotation_matrix(&turn, [0.0; 3]).compose(&nominal);
    let [t0, t1, t2] = turned.translation_m;
    RigidTransform {
        translation_m: [t0 + 0.012, t1 - 0.004, t2 + 0.006],
        ..turned
    }
}

impl TrueRig {
    /// The scanner's true mechanics in the calibration's model: the lever arm, the servo's
    /// gain and zero, `servo_lag_s` its time constant (how long its shaft trails a steady
    /// sweep) and `servo_deadband_us` its deadband (how far its aim trails the pulse).
    pub fn mechanics(&self) -> ScannerMechanics {
        let [dx_m, dz_m] = self.lever_arm_m;
        ScannerMechanics {
            dx_m,
            dz_m,
            servo_zero_rad: self.servo.zero_rad,
            servo_gain_rad_per_us: self.servo.gain_rad_per_us,
            servo_lag_s: self.servo.time_constant_s,
            servo_deadband_us: self.servo.deadband_us,
        }
    }

    /// The truth as a calibration file (every section as it really is).
    pub fn calibration(&self) -> Calibration {
        let mut camera = self.camera;
        camera.time_offset_s = self.camera_clock_offset_s;
        Calibration {
            camera,
            camera_from_rig: self.camera_from_rig,
            scanner: self.mechanics(),
            ..Calibration::nominal()
        }
    }
}

impl TrueRig {
    /// Writes the truth into `dir`: `calibration.toml` (the true calibration) and
    /// `scene_truth.toml` (surfaces, box corners seen by both sensors, checkerboard corners) of
    /// `scene` at time `time_s`, for the laser's ±40° tilt envelope.
    pub fn export(&self, scene: &Scene, time_s: f64, dir: &Path) -> Result<(), RigSimError> {
        use super::scene::GroundTruth;
        use scanrig_core::geometry::RigCamera;
        std::fs::create_dir_all(dir).map_err(|source| RigSimError::Io {
            path: dir.to_path_buf(),
            source,
        })?;
        let calibration = self.calibration();
        calibration
            .save(&dir.join("calibration.toml"))
            .map_err(RigSimError::Truth)?;
        let compiled = scene.compile_at(time_s)?;
        let camera = RigCamera::from_calibration(&calibration);
        let tilt = 40_f64.to_radians();
        let envelope = UrgGeometry::UBG_04LX_F01.envelope(self.mechanics(), [-tilt, tilt]);
        GroundTruth::new(&compiled, &camera, &envelope, time_s)
            .save(&dir.join("scene_truth.toml"))?;
        Ok(())
    }
}

/// How to run the virtual rig.
#[derive(Debug, Clone)]
pub struct RigSimConfig {
    pub scene: Scene,
    pub truth: TrueRig,
    pub seed: u64,
    /// No noise, quantisation, mixed pixels, servo lag or deadband.
    pub ideal: bool,
    pub urg_faults: FaultConfig,
    /// Where the device links go (default: the runtime dir).
    pub dir: PathBuf,
    /// Camera frames per second; 0: no camera.
    pub camera_rate_hz: f64,
}

impl Default for RigSimConfig {
    fn default() -> Self {
        Self {
            scene: Scene::calibration_area(),
            truth: TrueRig::default(),
            seed: 1,
            ideal: false,
            urg_faults: FaultConfig::default(),
            dir: super::pty::runtime_dir(),
            camera_rate_hz: 10.0,
        }
    }
}

/// Why the rig could not start.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum RigSimError {
    #[error("scene: {0}")]
    Scene(#[from] super::scene::SceneError),
    #[error("servo: {0}")]
    Servo(String),
    #[error("URG emulator: {0}")]
    Urg(String),
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("camera: {0}")]
    Camera(String),
    #[error("the calibration file of the truth: {0}")]
    Truth(scanrig_core::rig::Error),
}

/// The true tilt of the servo shaft at a host-base time.
#[derive(Clone)]
pub struct TiltTruth {
    maestro: Arc<MaestroRunner>,
    channel: u8,
    epoch: Instant,
    epoch_host_ns: i64,
}

impl TiltTruth {
    /// The shaft angle at `host_ns` (the servo's zero if it has no pulse yet).
    pub fn at(&self, host_ns: i64) -> Option<f64> {
        let since = Duration::from_nanos(u64::try_from(host_ns - self.epoch_host_ns).ok()?);
        self.maestro
            .shaft_angle_rad_at(self.channel, self.epoch + since)
    }
}

/// How often a scan's scene is compiled anew while the board moves, s.
const MOVING_STEP_S: f64 = 0.001;

/// The laser looking at the scene through the true mechanics, as the URG emulator's source.
struct SceneRanges {
    scene: Scene,
    laser: Laser,
    tilt: TiltTruth,
    start_host_ns: i64,
    period_s: f64,
    zero_rad: f64,
    cache: Option<(Option<super::scene::Pose>, CompiledScene)>,
}

impl RangeSource for SceneRanges {
    fn scan(
        &mut self,
        step0_host_ns: i64,
        _params: &Parameters,
        first_step: u32,
        last_step: u32,
    ) -> ScanValues {
        let step0_time_s = (step0_host_ns - self.start_host_ns) as f64 * 1e-9;
        let pose = self.scene.board_pose_at(step0_time_s);
        let end_pose = self.scene.board_pose_at(step0_time_s + self.period_s);
        let (tilt, start, zero) = (&self.tilt, self.start_host_ns, self.zero_rad);
        let tilt_at = |t_s: f64| tilt.at(start + (t_s * 1e9) as i64).unwrap_or(zero);
        let timing = ScanTiming {
            step0_time_s,
            period_s: self.period_s,
        };
        let not_measurable = || ScanValues {
            ranges_mm: vec![0; (last_step + 1 - first_step) as usize],
            intensities: None,
        };
        let scan = if pose == end_pose {
            let compiled = match self.cache.take() {
                Some((cached_pose, compiled)) if cached_pose == pose => compiled,
                _ => match self.scene.compile_at(step0_time_s) {
                    Ok(compiled) => compiled,
                    Err(_) => return not_measurable(),
                },
            };
            let scan = self.laser.scan(&compiled, timing, tilt_at);
            self.cache = Some((pose, compiled));
            scan
        } else {
            // The board moves during the scan: each step sees it where it is then.
            match SceneTimeline::new(&self.scene, step0_time_s, self.period_s, MOVING_STEP_S) {
                Ok(timeline) => self.laser.scan(&timeline, timing, tilt_at),
                Err(_) => return not_measurable(),
            }
        };
        let ranges_mm = (first_step..=last_step)
            .map(|step| {
                step.checked_sub(scan.first_step)
                    .and_then(|i| scan.ranges_mm.get(i as usize).copied())
                    // Outside the measurable steps the URG reports "not measurable".
                    .unwrap_or(19)
            })
            .collect();
        ScanValues {
            ranges_mm,
            intensities: None,
        }
    }
}

/// The running rig.
pub struct VirtualRig {
    urg: Runner,
    maestro: Arc<MaestroRunner>,
    camera: Option<CameraRunner>,
    truth: TrueRig,
    tilt: TiltTruth,
    paths: RigPaths,
    clock: HostClock,
}

/// Where a driver finds each device.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize)]
pub struct RigPaths {
    pub urg: PathBuf,
    pub maestro: PathBuf,
    /// The camera's frame socket, when the rig has a camera.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub camera: Option<PathBuf>,
}

/// The Maestro channel the tilt servo is on.
pub const TILT_CHANNEL: u8 = 0;

impl VirtualRig {
    /// Starts every device.
    pub fn start(config: RigSimConfig) -> Result<Self, RigSimError> {
        config.scene.validate()?;
        let clock = HostClock::start();
        let epoch = Instant::now();
        let epoch_host_ns = clock.now_ns();
        let mut truth = config.truth;
        if config.ideal {
            // The servo that runs is the truth: an ideal one has no lag, so the exported
            // calibration's servo_lag_s is 0 too.
            truth.servo = ServoParams::ideal(truth.servo.gain_rad_per_us, truth.servo.zero_rad);
        }
        let servo = ServoModel::new(truth.servo).map_err(|e| RigSimError::Servo(e.to_string()))?;
        let mut emulator = MaestroEmulator::new(MaestroConfig::default())
            .map_err(|e| RigSimError::Servo(e.to_string()))?;
        emulator
            .attach_servo(TILT_CHANNEL, servo)
            .map_err(|e| RigSimError::Servo(e.to_string()))?;
        let maestro_link = config.dir.join("maestro");
        let io = |path: &Path| {
            let path = path.to_path_buf();
            move |source| RigSimError::Io { path, source }
        };
        let maestro = Arc::new(
            MaestroRunner::spawn(emulator, Some(&maestro_link), epoch)
                .map_err(io(&maestro_link))?,
        );
        let tilt = TiltTruth {
            maestro: Arc::clone(&maestro),
            channel: TILT_CHANNEL,
            epoch,
            epoch_host_ns,
        };

        let laser_config = if config.ideal {
            LaserConfig::ideal(UrgGeometry::UBG_04LX_F01, truth.mechanics())
        } else {
            LaserConfig::new(UrgGeometry::UBG_04LX_F01, truth.mechanics())
        };
        let period_s = truth.scan_period_ms * 1e-3 / (1.0 + truth.urg_clock.drift);
        let camera = if config.camera_rate_hz > 0.0 {
            let rig_camera = RigCamera::from_calibration(&truth.calibration());
            let mut camera_config = if config.ideal {
                SimCameraConfig::ideal(rig_camera)
            } else {
                SimCameraConfig::new(rig_camera)
            };
            camera_config.timing.rate_hz = config.camera_rate_hz;
            camera_config.seed = config.seed;
            let camera = SimCamera::new(&camera_config, config.scene.clone())
                .map_err(|e| RigSimError::Camera(e.to_string()))?;
            let socket = config.dir.join("camera.sock");
            let server =
                FrameServer::bind(&socket).map_err(|e| RigSimError::Camera(e.to_string()))?;
            Some(
                CameraRunner::spawn(camera, server, Arc::new(clock), epoch_host_ns)
                    .map_err(|e| RigSimError::Camera(e.to_string()))?,
            )
        } else {
            None
        };
        let source = SceneRanges {
            scene: config.scene,
            laser: Laser::new(laser_config, config.seed),
            tilt: tilt.clone(),
            start_host_ns: epoch_host_ns,
            period_s,
            zero_rad: truth.servo.zero_rad,
            cache: None,
        };
        let urg_config = EmulatorConfig {
            clock: truth.urg_clock,
            scan_period_ms: Some(truth.scan_period_ms),
            faults: config.urg_faults,
            ..EmulatorConfig::default()
        };
        let emulator = UrgEmulator::new(urg_config, Box::new(source), clock.now_ns())
            .map_err(|e| RigSimError::Urg(e.to_string()))?;
        let urg_link = config.dir.join("urg");
        let urg = serve::serve_pty(
            emulator,
            Arc::new(clock) as Arc<dyn TimeSource>,
            Some(&urg_link),
        )
        .map_err(|e| RigSimError::Urg(e.to_string()))?;
        let paths = RigPaths {
            urg: urg_link,
            maestro: maestro_link,
            camera: camera.as_ref().map(|c| c.path().to_path_buf()),
        };
        Ok(Self {
            urg,
            maestro,
            camera,
            truth,
            tilt,
            paths,
            clock,
        })
    }

    pub fn paths(&self) -> &RigPaths {
        &self.paths
    }

    /// Host-base ns of the rig's start: scene time 0 (the target schedule runs from here).
    pub fn epoch_host_ns(&self) -> i64 {
        self.tilt.epoch_host_ns
    }

    pub fn truth(&self) -> &TrueRig {
        &self.truth
    }

    /// The true shaft angle over time.
    pub fn tilt_truth(&self) -> &TiltTruth {
        &self.tilt
    }

    /// The rig's time base (the emulators' host clock).
    pub fn clock(&self) -> HostClock {
        self.clock
    }

    pub fn urg(&self) -> &Runner {
        &self.urg
    }

    pub fn maestro(&self) -> &MaestroRunner {
        &self.maestro
    }

    pub fn camera(&self) -> Option<&CameraRunner> {
        self.camera.as_ref()
    }

    /// Stops every device; their paths go away.
    pub fn stop(self) -> Result<(), RigSimError> {
        let urg_path = self.paths.urg.clone();
        self.urg
            .stop()
            .map_err(|e| RigSimError::Urg(e.to_string()))?;
        drop(self.tilt);
        if let Ok(maestro) = Arc::try_unwrap(self.maestro) {
            maestro.stop().map_err(|source| RigSimError::Io {
                path: urg_path,
                source,
            })?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_truth_is_near_nominal_but_not_nominal() {
        let truth = TrueRig::default().calibration();
        let nominal = Calibration::nominal();
        assert_ne!(truth.scanner, nominal.scanner);
        assert!((truth.scanner.dx_m - nominal.scanner.dx_m).abs() < 0.01);
        assert!((truth.camera.fx - nominal.camera.fx).abs() / nominal.camera.fx < 0.01);
        truth.validate().unwrap();
    }

    #[test]
    fn the_tilt_truth_follows_the_servo_the_maestro_drives() {
        use scanrig_devices::servo::device::{DeviceConfig, MaestroDevice, open_serial};
        let dir = tempfile::tempdir().unwrap();
        let rig = VirtualRig::start(RigSimConfig {
            ideal: true,
            dir: dir.path().into(),
            camera_rate_hz: 0.0,
            ..RigSimConfig::default()
        })
        .unwrap();
        assert!(rig.paths().urg.exists() && rig.paths().maestro.exists());
        let port = open_serial(&rig.paths().maestro, 115_200).unwrap();
        let mut maestro = MaestroDevice::new(port, DeviceConfig::default());
        maestro.set_target(TILT_CHANNEL, 7000).unwrap(); // 1750 µs, unlimited speed
        std::thread::sleep(Duration::from_millis(50));
        let servo = rig.truth().servo;
        let expected = servo.gain_rad_per_us * (1750.0 - 1500.0) + servo.zero_rad;
        let tilt = rig
            .tilt_truth()
            .at(rig.clock().now_ns() - 10_000_000)
            .expect("a tilt 10 ms ago");
        assert!((tilt - expected).abs() < 1e-9, "{tilt} vs {expected}");
        rig.stop().unwrap();
        assert!(!dir.path().join("urg").exists());
    }
}
