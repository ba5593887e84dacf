//! The simulated URG: one scan at a time, ray-cast through the scene at the tilt the servo
//! really has when the mirror passes each step, returned as the range values (mm) the URG
//! would send, with per-step ground truth.
//!
//! * [`UrgGeometry`]: the `PP` values (DMIN, DMAX, ARES, AMIN, AMAX, AFRT) of a model.
//! * [`LaserConfig`]: geometry, the *true* mechanics (lever arm dx, dz; the servo fields are
//!   not used here — the caller's tilt function is the servo's truth), and the imperfections.
//! * [`Laser::scan`]: step s is measured at t(s) = t₀ + s·T/ARES, at tilt φ(t(s)), along the
//!   beam [`LaserPose`] gives — the same formula replay inverts.
//!
//! What a return becomes (URG-04LX family codes, REFERENCE.md):
//!
//! | case | reported |
//! |---|---|
//! | nothing hit, or hit beyond DMAX | 0 ([`ErrorCode::NoReturn`]) |
//! | hit nearer than DMIN | 6 ([`ErrorCode::TooNear`], "others") |
//! | reflectivity · cos(incidence) < [`RETURN_THRESHOLD`] (dark or grazing surface) | 1 ([`ErrorCode::DarkSurface`]) |
//! | that times (4 m / ρ)², capped at 1, below the threshold (too weak at this range) | 2 ([`ErrorCode::WeakAtRange`]) |
//! | otherwise | ρ + noise, in mm |
//!
//! Imperfections, all off in [`LaserConfig::ideal`]: Gaussian range noise (σ = 10 mm below
//! 1 m, 1 % of the range beyond), 1 mm quantisation, and mixed returns. For the latter the
//! beam is five sub-rays across its divergence (one step, ≈ 0.35°, by default) with binomial
//! weights 1-4-6-4-1; when the sub-rays that return differ in range by more than
//! [`LaserConfig::mixed_depth_threshold_m`] the sensor reports their weight × strength
//! mean — a "veiling" point between the two surfaces, which replay must filter. Ideal mode
//! casts only the centre ray and keeps the exact f64 range in [`StepTruth::measured_m`]; the
//! error codes stay, as they follow from the geometry.
//!
//! Noise is deterministic: every step draws from its own stream of [`Rng`], keyed by (seed,
//! scan number, step), so a seed reproduces a recording exactly.

use std::ops::RangeInclusive;

use crate::scene::{CompiledScene, LaserEnvelope, Ray, SurfaceId};
use scanrig_core::geometry::{LaserPose, StepAngles, Vec3, vec3};
use scanrig_core::numerics::rng::Rng;
use scanrig_core::rig::ScannerMechanics;
use scanrig_urg::noise::RangeNoise;

/// A URG model's scan geometry, as its `PP` reply states it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct UrgGeometry {
    pub dmin_mm: u32,
    pub dmax_mm: u32,
    /// Steps per full turn.
    pub ares: u32,
    /// First measured step.
    pub amin: u32,
    /// Last measured step.
    pub amax: u32,
    /// The step looking straight ahead.
    pub afrt: u32,
}

impl UrgGeometry {
    /// UBG-04LX-F01 "Rapid-URG" (and URG-04LX, which has the same geometry): 682 steps over
    /// 239.77°, 20 mm – 5.6 m — the emulator's PP values, so the two cannot disagree.
    pub const UBG_04LX_F01: UrgGeometry = UrgGeometry::of(&super::urg::profile::UBG_04LX_F01);

    /// UTM-30LX: 1081 steps over 270°, 23 mm – 60 m. (This model reports different error
    /// codes on the wire; the simulator uses the URG-04LX family's for all.)
    pub const UTM_30LX: UrgGeometry = UrgGeometry::of(&super::urg::profile::UTM_30LX);

    /// The geometry an emulator profile's PP reply states.
    pub const fn of(profile: &super::urg::Profile) -> UrgGeometry {
        UrgGeometry {
            dmin_mm: profile.dmin_mm,
            dmax_mm: profile.dmax_mm,
            ares: profile.ares,
            amin: profile.amin,
            amax: profile.amax,
            afrt: profile.afrt,
        }
    }

    pub fn angles(&self) -> StepAngles {
        StepAngles {
            ares: self.ares,
            afrt: self.afrt,
        }
    }

    /// The measured steps, AMIN..=AMAX.
    pub fn steps(&self) -> RangeInclusive<u32> {
        self.amin..=self.amax
    }

    /// Where this sensor, on `mechanics`, can measure when swept over `tilt_rad` (min, max).
    pub fn envelope(&self, mechanics: ScannerMechanics, tilt_rad: [f64; 2]) -> LaserEnvelope {
        let angles = self.angles();
        LaserEnvelope {
            mechanics,
            tilt_rad,
            range_m: [self.dmin_mm, self.dmax_mm].map(|mm| f64::from(mm) / 1000.0),
            beam_angle_rad: [angles.angle_rad(self.amin), angles.angle_rad(self.amax)],
        }
    }
}

/// Range values below DMIN that the simulator reports (URG-04LX family meanings).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ErrorCode {
    /// No object within range (0).
    NoReturn,
    /// Low intensity: a dark surface or a grazing angle (1).
    DarkSurface,
    /// Low intensity: too far for this surface (2).
    WeakAtRange,
    /// Nearer than DMIN ("others", 6).
    TooNear,
}

impl ErrorCode {
    /// The value on the wire.
    pub fn value(self) -> u32 {
        match self {
            ErrorCode::NoReturn => 0,
            ErrorCode::DarkSurface => 1,
            ErrorCode::WeakAtRange => 2,
            ErrorCode::TooNear => 6,
        }
    }
}

/// Relative return strength (reflectivity × cos incidence × range falloff) below which the
/// URG reports low intensity instead of a range.
pub const RETURN_THRESHOLD: f64 = 0.05;
/// Up to this range the return strength does not fall off (the sensor's gain keeps up).
const FULL_STRENGTH_RANGE_M: f64 = 4.0;
/// Sub-ray weights across the beam (binomial, ≈ Gaussian), centre in the middle.
const SUB_RAY_WEIGHTS: [f64; SUB_RAYS] =
    [1.0 / 16.0, 4.0 / 16.0, 6.0 / 16.0, 4.0 / 16.0, 1.0 / 16.0];
const SUB_RAYS: usize = 5;
const CENTRE: usize = SUB_RAYS / 2;

/// The simulated sensor's parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LaserConfig {
    pub geometry: UrgGeometry,
    /// The true mechanics; only `dx_m` and `dz_m` are used.
    pub mechanics: ScannerMechanics,
    /// No noise, no quantisation, no mixed returns.
    pub ideal: bool,
    /// Full width of the beam's footprint in the scan plane.
    pub beam_divergence_rad: f64,
    /// Sub-ray ranges differing by more than this blend into a mixed return.
    pub mixed_depth_threshold_m: f64,
}

impl LaserConfig {
    /// A realistic sensor: noise, quantisation, mixed returns; the beam one step wide.
    pub fn new(geometry: UrgGeometry, mechanics: ScannerMechanics) -> Self {
        LaserConfig {
            geometry,
            mechanics,
            ideal: false,
            beam_divergence_rad: geometry.angles().step_width_rad(),
            mixed_depth_threshold_m: 0.03,
        }
    }

    /// The same sensor without imperfections, for exact geometry tests.
    pub fn ideal(geometry: UrgGeometry, mechanics: ScannerMechanics) -> Self {
        LaserConfig {
            ideal: true,
            ..LaserConfig::new(geometry, mechanics)
        }
    }
}

/// When a scan happens: the time of step 0 and the mirror's period.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScanTiming {
    pub step0_time_s: f64,
    pub period_s: f64,
}

/// What the beam's centre really hit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BeamHit {
    pub surface: SurfaceId,
    pub point_m: Vec3,
    pub range_m: f64,
    /// Relative return strength (see [`RETURN_THRESHOLD`]).
    pub strength: f64,
}

/// Ground truth of one step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepTruth {
    pub step: u32,
    pub time_s: f64,
    pub tilt_rad: f64,
    pub beam_angle_rad: f64,
    /// The first surface on the centre ray, at any distance.
    pub hit: Option<BeamHit>,
    /// The range the sensor measured before quantisation (exact in ideal mode); `None` when
    /// it reports an error code.
    pub measured_m: Option<f64>,
    pub error: Option<ErrorCode>,
    /// The return blends sub-rays from different depths.
    pub mixed: bool,
}

/// One simulated scan: steps AMIN..=AMAX.
#[derive(Debug, Clone, PartialEq)]
pub struct SimScan {
    pub first_step: u32,
    /// As the URG reports them: mm, or an error code below DMIN.
    pub ranges_mm: Vec<u32>,
    pub steps: Vec<StepTruth>,
}

/// A scene as it stands at a scene time: still ([`CompiledScene`]), or moving
/// ([`SceneTimeline`]).
pub trait SceneAt {
    fn at(&self, t_s: f64) -> &CompiledScene;
}

impl SceneAt for CompiledScene {
    fn at(&self, _t_s: f64) -> &CompiledScene {
        self
    }
}

/// A moving scene compiled every `step_s` over a span: each time sees the compilation
/// nearest it (a board at 0.3 m/s moves 0.15 mm in half a millisecond).
pub struct SceneTimeline {
    start_s: f64,
    step_s: f64,
    /// Compiled at `start_s + (k + ½)·step_s`.
    scenes: Vec<CompiledScene>,
}

impl SceneTimeline {
    /// `scene` compiled over `[start_s, start_s + span_s]` every `step_s`.
    pub fn new(
        scene: &crate::scene::Scene,
        start_s: f64,
        span_s: f64,
        step_s: f64,
    ) -> Result<Self, crate::scene::SceneError> {
        let count = (span_s / step_s).ceil().max(1.0) as usize;
        let scenes = (0..count)
            .map(|k| scene.compile_at(start_s + (k as f64 + 0.5) * step_s))
            .collect::<Result<_, _>>()?;
        Ok(SceneTimeline {
            start_s,
            step_s,
            scenes,
        })
    }
}

impl SceneAt for SceneTimeline {
    fn at(&self, t_s: f64) -> &CompiledScene {
        let k = ((t_s - self.start_s) / self.step_s).floor().max(0.0) as usize;
        &self.scenes[k.min(self.scenes.len() - 1)]
    }
}

/// The simulated sensor with its noise streams.
#[derive(Debug, Clone)]
pub struct Laser {
    config: LaserConfig,
    seed: u64,
    scans: u64,
}

impl Laser {
    pub fn new(config: LaserConfig, seed: u64) -> Self {
        Laser {
            config,
            seed,
            scans: 0,
        }
    }

    pub fn config(&self) -> &LaserConfig {
        &self.config
    }

    /// Measures one scan of `scene` (each step sees it as it stands at the step's time);
    /// `tilt_at(t)` is the true tilt at scene time `t` seconds.
    pub fn scan(
        &mut self,
        scene: &impl SceneAt,
        timing: ScanTiming,
        tilt_at: impl Fn(f64) -> f64,
    ) -> SimScan {
        let scan_index = self.scans;
        self.scans += 1;
        let geometry = self.config.geometry;
        let angles = geometry.angles();
        let steps: Vec<StepTruth> = geometry
            .steps()
            .map(|step| {
                let time_s = angles.step_time_s(step, timing.step0_time_s, timing.period_s);
                let tilt_rad = tilt_at(time_s);
                let mut rng = Rng::for_stream(&[self.seed, scan_index, u64::from(step)]);
                self.measure_step(scene.at(time_s), step, time_s, tilt_rad, &mut rng)
            })
            .collect();
        SimScan {
            first_step: geometry.amin,
            ranges_mm: steps.iter().map(|s| self.report_mm(s)).collect(),
            steps,
        }
    }

    fn measure_step(
        &self,
        scene: &CompiledScene,
        step: u32,
        time_s: f64,
        tilt_rad: f64,
        rng: &mut Rng,
    ) -> StepTruth {
        let beam_angle_rad = self.config.geometry.angles().angle_rad(step);
        let pose = LaserPose::new(&self.config.mechanics, tilt_rad);
        let hit = cast(scene, &pose, beam_angle_rad);
        let centre = self.classify(hit.as_ref());
        let (measured, mixed) = if self.config.ideal {
            (centre, false)
        } else {
            let centre_return = centre.ok().zip(hit.map(|h| h.strength));
            let (blended, mixed) = self.blend(centre_return, |offset| {
                cast(scene, &pose, beam_angle_rad + offset)
            });
            (
                blended
                    .map(|r| r + noise_sigma_m(r) * rng.normal())
                    .ok_or_else(|| centre.err().unwrap_or(ErrorCode::NoReturn)),
                mixed,
            )
        };
        StepTruth {
            step,
            time_s,
            tilt_rad,
            beam_angle_rad,
            hit,
            measured_m: measured.ok(),
            error: measured.err(),
            mixed,
        }
    }

    /// What the sensor makes of a hit (or of none): a range, or an error code.
    fn classify(&self, hit: Option<&BeamHit>) -> Result<f64, ErrorCode> {
        let Some(hit) = hit else {
            return Err(ErrorCode::NoReturn);
        };
        let g = self.config.geometry;
        let range_mm = hit.range_m * 1000.0;
        if range_mm > f64::from(g.dmax_mm) {
            Err(ErrorCode::NoReturn)
        } else if range_mm < f64::from(g.dmin_mm) {
            Err(ErrorCode::TooNear)
        } else if hit.strength < RETURN_THRESHOLD {
            Err(falloff_code(hit.strength, hit.range_m))
        } else {
            Ok(hit.range_m)
        }
    }

    /// The footprint's range, and whether it is mixed: the centre's unless the sub-rays that
    /// return straddle a depth edge, then their weight × strength mean. A footprint whose
    /// centre does not return still returns if most of its weight does. `centre_return` is
    /// the centre's (range, strength) if it returns; `cast_at(offset)` casts a sub-ray.
    ///
    /// The outer sub-rays are cast first; if they agree with the centre the inner ones,
    /// between them, are skipped.
    fn blend(
        &self,
        centre_return: Option<(f64, f64)>,
        cast_at: impl Fn(f64) -> Option<BeamHit>,
    ) -> (Option<f64>, bool) {
        let n = SUB_RAYS;
        let threshold = self.config.mixed_depth_threshold_m;
        let sub_return = |k: usize| {
            if k == CENTRE {
                return centre_return;
            }
            let offset = (k as f64 / (n - 1) as f64 - 0.5) * self.config.beam_divergence_rad;
            let hit = cast_at(offset);
            let range_m = self.classify(hit.as_ref()).ok()?;
            Some((range_m, hit.map_or(0.0, |h| h.strength)))
        };
        let outer = [sub_return(0), sub_return(n - 1)];
        if let Some((centre_m, _)) = centre_return
            && outer
                .iter()
                .all(|r| r.is_some_and(|(range_m, _)| (range_m - centre_m).abs() <= threshold))
        {
            return (Some(centre_m), false);
        }
        let subs: [Option<(f64, f64)>; SUB_RAYS] = std::array::from_fn(|k| match k {
            0 => outer[0],
            k if k == n - 1 => outer[1],
            k => sub_return(k),
        });
        let (mut low, mut high) = (f64::INFINITY, f64::NEG_INFINITY);
        let (mut sum, mut weight, mut returning_weight) = (0.0, 0.0, 0.0);
        for (sub, w) in subs.iter().zip(SUB_RAY_WEIGHTS) {
            if let Some((range_m, strength)) = *sub {
                low = low.min(range_m);
                high = high.max(range_m);
                sum += range_m * strength * w;
                weight += strength * w;
                returning_weight += w;
            }
        }
        let straddles = high - low > threshold;
        match centre_return {
            Some((centre_m, _)) if !straddles => (Some(centre_m), false),
            None if returning_weight < 0.5 => (None, false),
            _ => (Some(sum / weight), straddles),
        }
    }

    /// The wire value of a step: the measured range in mm (rounded; clamped to DMIN..=DMAX
    /// where noise pushed it out), or the error code.
    fn report_mm(&self, step: &StepTruth) -> u32 {
        let g = self.config.geometry;
        match (step.measured_m, step.error) {
            (Some(range_m), _) => {
                let mm = (range_m * 1000.0).round();
                mm.clamp(f64::from(g.dmin_mm), f64::from(g.dmax_mm)) as u32
            }
            (None, Some(code)) => code.value(),
            (None, None) => ErrorCode::NoReturn.value(),
        }
    }
}

/// The first surface along the beam at `beam_angle_rad` from `pose`, with its strength.
fn cast(scene: &CompiledScene, pose: &LaserPose, beam_angle_rad: f64) -> Option<BeamHit> {
    let ray = Ray {
        origin_m: pose.origin_m(),
        direction: pose.beam_direction(beam_angle_rad),
    };
    let hit = scene.nearest_hit(&ray, f64::INFINITY)?;
    let cos_incidence = vec3::dot(ray.direction, hit.normal).abs();
    Some(BeamHit {
        surface: hit.surface,
        point_m: hit.point_m,
        range_m: hit.distance_m,
        strength: hit.reflectivity * cos_incidence * falloff(hit.distance_m),
    })
}

fn falloff(range_m: f64) -> f64 {
    (FULL_STRENGTH_RANGE_M / range_m).powi(2).min(1.0)
}

/// Low intensity because of the surface (1), or because of the range (2).
fn falloff_code(strength: f64, range_m: f64) -> ErrorCode {
    if strength / falloff(range_m) < RETURN_THRESHOLD {
        ErrorCode::DarkSurface
    } else {
        ErrorCode::WeakAtRange
    }
}

/// σ of the range noise at `range_m`: the sensor's specification ([`RangeNoise::URG_04LX`]).
fn noise_sigma_m(range_m: f64) -> f64 {
    RangeNoise::URG_04LX.sigma_m(range_m)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::{BoxShape, Paint, Plane, Pose, Scene, Shape, Surface};

    const URG: UrgGeometry = UrgGeometry::UBG_04LX_F01;
    const TIMING: ScanTiming = ScanTiming {
        step0_time_s: 10.0,
        period_s: 0.025,
    };

    fn level(_: f64) -> f64 {
        0.0
    }

    fn wall(x_m: f64, reflectivity: f64) -> Surface {
        Surface {
            name: format!("wall-{x_m}"),
            reflectivity,
            shape: Shape::Plane(Plane {
                point_m: [x_m, 0.0, 0.0],
                normal: [-1.0, 0.0, 0.0],
                paint: Paint::Color([200; 3]),
            }),
        }
    }

    fn compile(surfaces: Vec<Surface>) -> CompiledScene {
        CompiledScene::new(&Scene {
            surfaces,
            schedule: None,
        })
        .expect("valid")
    }

    /// A wall whose straight-ahead step reads `range_m` at zero tilt.
    fn wall_at_range(range_m: f64, reflectivity: f64) -> CompiledScene {
        compile(vec![wall(
            range_m + ScannerMechanics::nominal().dx_m,
            reflectivity,
        )])
    }

    fn realistic(seed: u64) -> Laser {
        Laser::new(LaserConfig::new(URG, ScannerMechanics::nominal()), seed)
    }

    fn step_truth(scan: &SimScan, step: u32) -> (u32, &StepTruth) {
        let i = (step - scan.first_step) as usize;
        (scan.ranges_mm[i], &scan.steps[i])
    }

    #[test]
    fn ideal_returns_lie_on_the_surface_they_hit_with_a_moving_tilt() {
        let scene = Scene::calibration_area().compile_at(0.0).expect("valid");
        let truth = ScannerMechanics {
            dx_m: 0.085,
            dz_m: 0.027,
            ..ScannerMechanics::nominal()
        };
        let tilt = |t: f64| -0.3 + 8.0 * (t - TIMING.step0_time_s); // 0.2 rad per scan
        let mut laser = Laser::new(LaserConfig::ideal(URG, truth), 1);
        let scan = laser.scan(&scene, TIMING, tilt);
        assert_eq!(scan.steps.len(), 682);
        let mut returns = 0;
        for s in &scan.steps {
            assert_eq!(s.tilt_rad, tilt(s.time_s));
            assert!(!s.mixed);
            let Some(range_m) = s.measured_m else {
                continue;
            };
            let hit = s.hit.expect("a return has a hit");
            assert_eq!(range_m, hit.range_m, "ideal ranges are exact");
            let p = LaserPose::new(&truth, s.tilt_rad).point_m(range_m, s.beam_angle_rad);
            let d = scene.distance_to_surface(hit.surface, p).expect("known");
            assert!(
                d < 1e-6,
                "step {}: {d} m off surface {:?}",
                s.step,
                hit.surface
            );
            returns += 1;
        }
        assert!(returns > 400, "{returns} returns");
    }

    #[test]
    fn steps_are_timed_and_tilted_along_the_scan() {
        let scene = wall_at_range(2.0, 0.8);
        let tilt = |t: f64| 20.0 * (t - TIMING.step0_time_s);
        let scan = Laser::new(LaserConfig::ideal(URG, ScannerMechanics::nominal()), 0)
            .scan(&scene, TIMING, tilt);
        let (first, last) = (scan.steps[0], scan.steps[681]);
        assert!((first.time_s - (10.0 + 44.0 * 0.025 / 1024.0)).abs() < 1e-12);
        assert!((last.time_s - (10.0 + 725.0 * 0.025 / 1024.0)).abs() < 1e-12);
        let expected = 20.0 * 681.0 * 0.025 / 1024.0;
        assert!((last.tilt_rad - first.tilt_rad - expected).abs() < 1e-12);
        // The forward beam rises with the tilt: its hit is higher than at zero tilt.
        let (_, ahead) = step_truth(&scan, URG.afrt);
        let z = ahead.hit.expect("wall ahead").point_m[2];
        assert!((z - (2.09 * ahead.tilt_rad.tan())).abs() < 0.03, "{z}");
        assert!(z > 0.1);
    }

    #[test]
    fn ideal_ranges_round_to_the_nearest_mm() {
        let scene = wall_at_range(1.2345, 0.8);
        let scan = Laser::new(LaserConfig::ideal(URG, ScannerMechanics::nominal()), 0)
            .scan(&scene, TIMING, level);
        let (mm, truth) = step_truth(&scan, URG.afrt);
        assert_eq!(mm, 1235);
        assert!((truth.measured_m.expect("return") - 1.2345).abs() < 1e-12);
        for (mm, s) in scan.ranges_mm.iter().zip(&scan.steps) {
            if let Some(r) = s.measured_m {
                assert_eq!(f64::from(*mm), (r * 1000.0).round());
            }
        }
    }

    /// σ of (reported − true) / σ_model over many scans of steps within ±20° of ahead.
    fn normalised_noise(range_m: f64) -> (f64, f64) {
        let scene = wall_at_range(range_m, 0.9);
        let mut laser = realistic(99);
        let mut residuals = Vec::new();
        for _ in 0..60 {
            let scan = laser.scan(&scene, TIMING, level);
            for step in URG.afrt - 57..=URG.afrt + 57 {
                let (mm, s) = step_truth(&scan, step);
                let true_m = s.hit.expect("wall").range_m;
                assert!(!s.mixed);
                residuals.push((f64::from(mm) / 1000.0 - true_m) / noise_sigma_m(true_m));
            }
        }
        let n = residuals.len() as f64;
        let mean = residuals.iter().sum::<f64>() / n;
        let var = residuals.iter().map(|r| (r - mean).powi(2)).sum::<f64>() / n;
        (mean, var.sqrt())
    }

    #[test]
    fn noise_is_10_mm_near_and_1_percent_far() {
        for range_m in [0.5, 3.0] {
            let (mean, sigma) = normalised_noise(range_m);
            assert!((sigma - 1.0).abs() < 0.1, "σ ratio {sigma} at {range_m} m");
            assert!(mean.abs() < 0.1, "bias {mean} at {range_m} m");
        }
        assert_eq!(noise_sigma_m(0.5), 0.010);
        assert!((noise_sigma_m(3.0) - 0.030).abs() < 1e-15);
    }

    #[test]
    fn error_codes_for_range_and_reflectivity() {
        let ahead = |scene: &CompiledScene| {
            let scan = realistic(5).scan(scene, TIMING, level);
            let (mm, s) = step_truth(&scan, URG.afrt);
            (mm, s.error)
        };
        assert_eq!(
            ahead(&wall_at_range(6.0, 0.9)),
            (0, Some(ErrorCode::NoReturn))
        );
        assert_eq!(ahead(&compile(vec![])), (0, Some(ErrorCode::NoReturn)));
        assert_eq!(
            ahead(&wall_at_range(0.01, 0.9)),
            (6, Some(ErrorCode::TooNear))
        );
        assert_eq!(
            ahead(&wall_at_range(2.0, 0.02)),
            (1, Some(ErrorCode::DarkSurface))
        );
        assert_eq!(
            ahead(&wall_at_range(5.0, 0.07)),
            (2, Some(ErrorCode::WeakAtRange))
        );
        let (mm, error) = ahead(&wall_at_range(2.0, 0.07));
        assert_eq!(error, None);
        assert!((1900..2100).contains(&mm));
        use ErrorCode::*;
        for code in [NoReturn, DarkSurface, WeakAtRange, TooNear] {
            assert!(code.value() < URG.dmin_mm, "{code:?} must sit below DMIN");
        }
    }

    #[test]
    fn grazing_incidence_drops_out_as_a_dark_return() {
        // A bright wall 0.3 m to the left, seen ever more obliquely farther ahead.
        let scene = compile(vec![Surface {
            name: "side".into(),
            reflectivity: 0.6,
            shape: Shape::Plane(Plane {
                point_m: [0.0, 0.3, 0.0],
                normal: [0.0, -1.0, 0.0],
                paint: Paint::Color([100; 3]),
            }),
        }]);
        let scan = Laser::new(LaserConfig::ideal(URG, ScannerMechanics::nominal()), 0)
            .scan(&scene, TIMING, level);
        let (mut dark, mut seen) = (0, 0);
        for s in &scan.steps {
            match s.hit.map(|h| h.range_m) {
                Some(r) if (4.0..5.5).contains(&r) => {
                    assert_eq!(s.error, Some(ErrorCode::DarkSurface), "{s:?}");
                    dark += 1;
                }
                Some(r) if r < 2.0 && s.beam_angle_rad > 0.3 => {
                    assert_eq!(s.error, None, "{s:?}");
                    seen += 1;
                }
                _ => {}
            }
        }
        assert!(dark > 0 && seen > 0, "{dark} dark, {seen} seen");
    }

    /// A box 1.5 m ahead spanning y = 0 … 0.6 m, a wall 3 m ahead behind it.
    fn box_before_wall() -> CompiledScene {
        compile(vec![
            wall(3.09, 0.8),
            Surface {
                name: "box".into(),
                reflectivity: 0.8,
                shape: Shape::Box(BoxShape {
                    pose: Pose::at([1.6, 0.3, 0.0]),
                    size_m: [0.2, 0.6, 1.0],
                    face_colors: [[50; 3]; 6],
                }),
            },
        ])
    }

    /// Steps whose reported range is well away from both the box (≈ 1.41 m) and the wall
    /// (3 m): veiling points.
    fn veiling_steps(laser: &mut Laser) -> Vec<StepTruth> {
        let scene = box_before_wall();
        (0..5)
            .flat_map(|_| {
                let scan = laser.scan(&scene, TIMING, level);
                scan.ranges_mm
                    .into_iter()
                    .zip(scan.steps)
                    .filter(|&(mm, _)| (1600..2850).contains(&mm))
                    .map(|(_, s)| s)
                    .collect::<Vec<_>>()
            })
            .collect()
    }

    #[test]
    fn mixed_returns_appear_at_a_depth_edge_only_when_not_ideal() {
        let veils = veiling_steps(&mut realistic(3));
        assert!(!veils.is_empty(), "no veiling point at the box edge");
        assert!(veils.iter().all(|s| s.mixed), "{veils:?}");
        let ideal = LaserConfig::ideal(URG, ScannerMechanics::nominal());
        assert!(veiling_steps(&mut Laser::new(ideal, 3)).is_empty());
    }

    #[test]
    fn same_seed_same_ranges() {
        let scene = Scene::calibration_area().compile_at(0.0).expect("valid");
        let tilt = |t: f64| 0.2 * (t - 10.0);
        let run = |seed: u64| {
            let mut laser = realistic(seed);
            [0, 1].map(|_| laser.scan(&scene, TIMING, tilt).ranges_mm)
        };
        let [a1, a2] = run(17);
        assert_eq!([a1.clone(), a2.clone()], run(17));
        assert_ne!(a1, run(18)[0]);
        assert_ne!(a1, a2, "each scan draws new noise");
    }

    #[test]
    fn envelope_matches_the_sensor_and_sees_the_default_corners() {
        let e = URG.envelope(ScannerMechanics::nominal(), [-0.7, 0.7]);
        assert_eq!(e.range_m, [0.02, 5.6]);
        assert!((e.beam_angle_rad[0].to_degrees() + 119.53).abs() < 0.01);
        assert!((e.beam_angle_rad[1].to_degrees() - 119.88).abs() < 0.01);
        let scene = Scene::calibration_area().compile_at(0.0).expect("valid");
        let camera = scanrig_core::geometry::RigCamera::from_calibration(
            &scanrig_core::rig::Calibration::nominal(),
        );
        assert!(scene.visible_box_corners(&camera, &e).len() >= 24);
        assert_eq!(UrgGeometry::UTM_30LX.steps().count(), 1081);
    }
}
