//! The laser's pose at a beam's time, from whichever tilt record the recording has.
//!
//! * A servo or joint record gives the tilt φ ([`TiltRecord`]); the pose is the rig
//!   kinematics at φ with the calibration's lever arm ([`LaserPose`]).
//! * `/tf` gives the pose itself ([`TransformBuffer`]): T_fixed←laser at the beam's time, the
//!   lever arm included in it; the nod is then the laser's rotation from its first pose, about
//!   the axis it turns about most.

use scanrig_core::geometry::LaserPose;
use scanrig_core::rig::{RigidTransform, ScannerMechanics};

use super::split::NodSignal;
use super::tf_buffer::{TfError, TransformBuffer};
use super::tilt::{Near, NoTilt, TiltRecord};

/// Where each beam's pose comes from.
pub(crate) enum Poses {
    Tilt(TiltRecord),
    Tf(TfPoses),
}

/// The pose of one beam, and how far its tilt may be off.
#[derive(Debug, Clone, Copy)]
pub(crate) struct BeamPose {
    pub pose: Pose,
    pub uncertainty_rad: f64,
}

/// A laser pose in the rig (or fixed) frame.
#[derive(Debug, Clone, Copy)]
pub(crate) enum Pose {
    Tilt(LaserPose),
    Transform(RigidTransform),
}

impl Pose {
    /// The point of a return `range_m` along the beam at `angle_rad`.
    pub fn point_m(&self, range_m: f64, angle_rad: f64) -> [f64; 3] {
        match self {
            Pose::Tilt(pose) => pose.point_m(range_m, angle_rad),
            Pose::Transform(t) => {
                let (sin, cos) = angle_rad.sin_cos();
                t.apply([range_m * cos, range_m * sin, 0.0])
            }
        }
    }

    /// The tilt, for a tilt record.
    pub fn tilt_rad(&self) -> Option<f64> {
        match self {
            Pose::Tilt(pose) => Some(pose.tilt_rad()),
            Pose::Transform(_) => None,
        }
    }

    /// T_rig←laser, for `/tf`.
    pub fn rig_from_laser(&self) -> RigidTransform {
        match self {
            Pose::Tilt(pose) => pose.rig_from_laser(),
            Pose::Transform(t) => *t,
        }
    }
}

impl Poses {
    /// The pose at host-base `t_ns`, or why the record has none; `near` as for
    /// [`TiltRecord::at`] (a sweep's beams asked in order keep one).
    pub fn at(
        &self,
        t_ns: i64,
        mechanics: &ScannerMechanics,
        near: &mut Near,
    ) -> Result<BeamPose, NoTilt> {
        match self {
            Poses::Tilt(record) => record.at(t_ns, near).map(|tilt| BeamPose {
                pose: Pose::Tilt(LaserPose::new(mechanics, tilt.tilt_rad)),
                uncertainty_rad: tilt.uncertainty_rad,
            }),
            Poses::Tf(tf) => tf
                .lookup(t_ns)
                .map(|t| BeamPose {
                    pose: Pose::Transform(t),
                    uncertainty_rad: 0.0,
                })
                .map_err(|_| NoTilt::OutsideRecord),
        }
    }

    /// The nod the sweeps are split on.
    pub fn nod(&self) -> NodSignal {
        match self {
            Poses::Tilt(record) => record.nod(),
            Poses::Tf(tf) => tf.nod.clone(),
        }
    }

    /// The record's samples: (host ns, value) as [`NodSignal`] holds them.
    pub fn samples(&self) -> Vec<(i64, f64)> {
        let nod = self.nod();
        nod.stamps_ns.into_iter().zip(nod.values).collect()
    }
}

/// The laser's poses from `/tf` + `/tf_static`.
pub(crate) struct TfPoses {
    buffer: TransformBuffer,
    fixed_frame: String,
    laser_frame: String,
    nod: NodSignal,
}

impl TfPoses {
    /// Poses of `laser_frame` in `fixed_frame`; refused when no chain links them.
    pub fn new(
        buffer: TransformBuffer,
        fixed_frame: &str,
        laser_frame: &str,
    ) -> Result<Self, TfError> {
        buffer.connects(fixed_frame, laser_frame)?;
        let stamps = buffer.moving_stamps(fixed_frame, laser_frame)?;
        let poses: Vec<(i64, RigidTransform)> = stamps
            .iter()
            .filter_map(|&t| {
                buffer
                    .lookup(fixed_frame, laser_frame, t)
                    .ok()
                    .map(|p| (t, p))
            })
            .collect();
        Ok(TfPoses {
            nod: nod_of(&poses),
            buffer,
            fixed_frame: fixed_frame.into(),
            laser_frame: laser_frame.into(),
        })
    }

    /// T_fixed←laser at `t_ns`.
    pub fn lookup(&self, t_ns: i64) -> Result<RigidTransform, TfError> {
        self.buffer
            .lookup(&self.fixed_frame, &self.laser_frame, t_ns)
    }

    /// The span of host time the chain's motion is on record, if it moves at all.
    pub fn span_ns(&self) -> Option<(i64, i64)> {
        Some((*self.nod.stamps_ns.first()?, *self.nod.stamps_ns.last()?))
    }
}

/// The rotation of each pose from the first, about the axis of the largest one: a signed
/// angle that rises and falls with the nod whatever the laser's mounting.
fn nod_of(poses: &[(i64, RigidTransform)]) -> NodSignal {
    let rotations: Vec<nalgebra::Vector3<f64>> = match poses.first() {
        Some((_, first)) => {
            let inverse = first.rotation().inverse();
            poses
                .iter()
                .map(|(_, p)| (inverse * p.rotation()).scaled_axis())
                .collect()
        }
        None => Vec::new(),
    };
    let axis = rotations
        .iter()
        .max_by(|a, b| a.norm().total_cmp(&b.norm()))
        .and_then(|v| v.try_normalize(1e-12))
        .unwrap_or_else(nalgebra::Vector3::y);
    NodSignal {
        stamps_ns: poses.iter().map(|&(t, _)| t).collect(),
        values: rotations.iter().map(|r| r.dot(&axis)).collect(),
        rad_per_unit: 1.0,
        lag_ns: 0,
    }
}
