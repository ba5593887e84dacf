//! The nodding scanner's kinematics: which way a URG step looks, and where a return lies in
//! the rig frame for a given tilt.
//!
//! The laser frame is the scan plane: x along the beam of step AFRT, y to its left, z normal
//! to the plane, origin at the mirror centre. It is the rig frame turned by −φ about +y (a
//! positive rotation about +y pitches down, and positive φ pitches the scan plane up), with the
//! mirror at (dx, 0, dz) from the tilt axis in the turned frame. Hence a return ρ at beam angle
//! θ lies at
//!
//! ```text
//! x = cos φ·(ρ cos θ + dx) − sin φ·dz
//! y = ρ sin θ
//! z = sin φ·(ρ cos θ + dx) + cos φ·dz
//! ```
//!
//! [`LaserPose`] splits this into the mirror's position and the beam's unit direction, so the
//! simulator's ray casting and replay's reconstruction are one formula read two ways.

use std::f64::consts::{PI, TAU};

use super::vec3::{self, Vec3};
use crate::rig::{RigidTransform, ScannerMechanics};

/// How a URG numbers its steps: `ares` steps make a full turn and step `afrt` looks along
/// the laser frame's +x (the SCIP `PP` values ARES and AFRT).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct StepAngles {
    /// Steps per full turn (ARES).
    pub ares: u32,
    /// The step that looks straight ahead (AFRT).
    pub afrt: u32,
}

impl StepAngles {
    /// Beam angle θ of `step`, counter-clockwise seen from above: (step − AFRT)·2π/ARES.
    pub fn angle_rad(&self, step: u32) -> f64 {
        (f64::from(step) - f64::from(self.afrt)) * self.step_width_rad()
    }

    /// The angle between neighbouring steps, 2π/ARES.
    pub fn step_width_rad(&self) -> f64 {
        TAU / f64::from(self.ares)
    }

    /// When the mirror passes `step`: the scan's step-0 time plus step·T/ARES, since the
    /// mirror turns once per period T.
    pub fn step_time_s(&self, step: u32, step0_time_s: f64, period_s: f64) -> f64 {
        step0_time_s + f64::from(step) * period_s / f64::from(self.ares)
    }
}

/// The laser frame at one tilt: the mirror's position and the beams' directions in the rig
/// frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LaserPose {
    tilt_rad: f64,
    cos_tilt: f64,
    sin_tilt: f64,
    origin_m: Vec3,
}

impl LaserPose {
    /// The laser frame of a scanner with `mechanics` at tilt φ = `tilt_rad`.
    pub fn new(mechanics: &ScannerMechanics, tilt_rad: f64) -> Self {
        let (sin_tilt, cos_tilt) = tilt_rad.sin_cos();
        let (dx, dz) = (mechanics.dx_m, mechanics.dz_m);
        LaserPose {
            tilt_rad,
            cos_tilt,
            sin_tilt,
            origin_m: [
                cos_tilt * dx - sin_tilt * dz,
                0.0,
                sin_tilt * dx + cos_tilt * dz,
            ],
        }
    }

    pub fn tilt_rad(&self) -> f64 {
        self.tilt_rad
    }

    /// The mirror centre in the rig frame, where every beam starts.
    pub fn origin_m(&self) -> Vec3 {
        self.origin_m
    }

    /// Unit direction, in the rig frame, of the beam at angle θ = `beam_angle_rad`.
    pub fn beam_direction(&self, beam_angle_rad: f64) -> Vec3 {
        let (sin_beam, cos_beam) = beam_angle_rad.sin_cos();
        [self.cos_tilt * cos_beam, sin_beam, self.sin_tilt * cos_beam]
    }

    /// The rig-frame point of a return `range_m` along the beam at `beam_angle_rad`: the
    /// module's equation, computed as origin + ρ·direction.
    pub fn point_m(&self, range_m: f64, beam_angle_rad: f64) -> Vec3 {
        vec3::along(self.origin_m, self.beam_direction(beam_angle_rad), range_m)
    }

    /// A rig-frame point in the laser frame (x, y in the scan plane, z off it).
    pub fn to_laser_frame(&self, p_rig_m: Vec3) -> Vec3 {
        let [x, y, z] = vec3::sub(p_rig_m, self.origin_m);
        [
            self.cos_tilt * x + self.sin_tilt * z,
            y,
            -self.sin_tilt * x + self.cos_tilt * z,
        ]
    }

    /// T_rig←laser as a rigid transform (rotation −φ about +y, translation = mirror centre),
    /// e.g. for `/tf`.
    pub fn rig_from_laser(&self) -> RigidTransform {
        let (sin_half, cos_half) = (0.5 * self.tilt_rad).sin_cos();
        RigidTransform {
            rotation_xyzw: [0.0, -sin_half, 0.0, cos_half],
            translation_m: self.origin_m,
        }
    }
}

/// The two tilts at which the scan plane passes through `p_rig_m`, the one nearer to zero
/// first, each in (−π, π].
///
/// The plane at tilt φ holds the points with −sin φ·x + cos φ·z = dz: the planes tangent to
/// a cylinder of radius dz about the tilt axis, two through every point outside it (a point
/// behind the scanner can be seen by a forward-tilted backward beam and by a backward-tilted
/// one). `None` for points within dz of the axis in the x–z plane, which no tilt reaches.
pub fn tilts_through_point(mechanics: &ScannerMechanics, p_rig_m: Vec3) -> Option<[f64; 2]> {
    let [x, _, z] = p_rig_m;
    let reach = x.hypot(z);
    let cos_offset = mechanics.dz_m / reach;
    if cos_offset.is_nan() || cos_offset.abs() > 1.0 {
        return None;
    }
    // z·cos φ − x·sin φ = reach·cos(φ + α) with α = atan2(x, z).
    let alpha = x.atan2(z);
    let offset = cos_offset.acos();
    let [a, b] = [offset - alpha, -offset - alpha].map(wrap_angle);
    Some(if a.abs() <= b.abs() { [a, b] } else { [b, a] })
}

/// An angle in (−π, π].
fn wrap_angle(a: f64) -> f64 {
    let w = a.rem_euclid(TAU);
    if w > PI { w - TAU } else { w }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::vec3::distance;
    use proptest::prelude::*;

    const URG: StepAngles = StepAngles {
        ares: 1024,
        afrt: 384,
    };

    /// The documented equation (`docs/architecture.md`, "Frames and geometry"), written out term by term.
    fn documented_equation(m: &ScannerMechanics, range: f64, theta: f64, phi: f64) -> Vec3 {
        let (dx, dz) = (m.dx_m, m.dz_m);
        [
            phi.cos() * (range * theta.cos() + dx) - phi.sin() * dz,
            range * theta.sin(),
            phi.sin() * (range * theta.cos() + dx) + phi.cos() * dz,
        ]
    }

    #[test]
    fn afrt_looks_ahead_and_steps_turn_counter_clockwise() {
        assert_eq!(URG.angle_rad(384), 0.0);
        assert!((URG.angle_rad(640) - PI / 2.0).abs() < 1e-15);
        assert!((URG.angle_rad(44) - (-340.0 * TAU / 1024.0)).abs() < 1e-15);
        assert!((URG.step_time_s(512, 10.0, 0.025) - 10.0125).abs() < 1e-12);
    }

    #[test]
    fn zero_tilt_is_the_planar_scan_lifted_by_the_lever_arm() {
        let m = ScannerMechanics::nominal();
        let pose = LaserPose::new(&m, 0.0);
        let theta = URG.angle_rad(500);
        let p = pose.point_m(2.0, theta);
        let expected = [2.0 * theta.cos() + m.dx_m, 2.0 * theta.sin(), m.dz_m];
        assert!(distance(p, expected) < 1e-15);
    }

    #[test]
    fn positive_tilt_raises_a_forward_beam() {
        let m = ScannerMechanics::nominal();
        let level = LaserPose::new(&m, 0.0).point_m(3.0, 0.0);
        let up = LaserPose::new(&m, 0.2).point_m(3.0, 0.0);
        let down = LaserPose::new(&m, -0.2).point_m(3.0, 0.0);
        assert!(up[2] > level[2] + 0.5 && down[2] < level[2] - 0.5);
        assert!(LaserPose::new(&m, 0.2).beam_direction(0.0)[2] > 0.0);
    }

    #[test]
    fn rig_from_laser_transform_agrees_with_the_equation() {
        let m = ScannerMechanics::nominal();
        let pose = LaserPose::new(&m, 0.35);
        let (range, theta) = (1.7f64, -0.8f64);
        let in_laser = [range * theta.cos(), range * theta.sin(), 0.0];
        let p = pose.rig_from_laser().apply(in_laser);
        assert!(distance(p, pose.point_m(range, theta)) < 1e-12);
    }

    proptest! {
        #[test]
        fn ray_point_matches_the_documented_equation(
            range in 0.0f64..60.0, theta in -2.2f64..2.2, phi in -1.2f64..1.2,
            dx in -0.2f64..0.2, dz in -0.2f64..0.2,
        ) {
            let m = ScannerMechanics { dx_m: dx, dz_m: dz, ..ScannerMechanics::nominal() };
            let p = LaserPose::new(&m, phi).point_m(range, theta);
            prop_assert!(distance(p, documented_equation(&m, range, theta, phi)) < 1e-12);
        }

        #[test]
        fn point_maps_back_to_range_and_angle(
            range in 0.02f64..60.0, theta in -2.2f64..2.2, phi in -1.2f64..1.2,
        ) {
            let pose = LaserPose::new(&ScannerMechanics::nominal(), phi);
            let [x, y, z] = pose.to_laser_frame(pose.point_m(range, theta));
            prop_assert!((x.hypot(y) - range).abs() < 1e-12);
            prop_assert!((y.atan2(x) - theta).abs() < 1e-12);
            prop_assert!(z.abs() < 1e-12);
            let d = pose.beam_direction(theta);
            prop_assert!((vec3::norm(d) - 1.0).abs() < 1e-15);
        }

        #[test]
        fn tilt_through_point_puts_the_point_in_the_scan_plane(
            range in 0.2f64..6.0, theta in -2.0f64..2.0, phi in -1.0f64..1.0,
        ) {
            let m = ScannerMechanics::nominal();
            let p = LaserPose::new(&m, phi).point_m(range, theta);
            let found = tilts_through_point(&m, p).expect("reachable");
            prop_assert!(found.iter().any(|t| (t - phi).abs() < 1e-9), "{found:?} vs {phi}");
            prop_assert!(found[0].abs() <= found[1].abs());
        }
    }

    #[test]
    fn points_on_the_tilt_axis_are_unreachable() {
        let m = ScannerMechanics::nominal();
        assert_eq!(tilts_through_point(&m, [0.0, 1.0, 0.0]), None);
        assert_eq!(tilts_through_point(&m, [f64::NAN, 1.0, 0.0]), None);
    }
}
