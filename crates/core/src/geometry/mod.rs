//! Frames and rig kinematics: a laser return to the rig frame, and rig points through the
//! camera model (`docs/architecture.md`, "Frames and geometry").
//!
//! * [`StepAngles`]: the beam angle θ = (s − AFRT)·2π/ARES and time t(s) = t₀ + s·T/ARES of
//!   a URG step.
//! * [`LaserPose`]: the laser frame at tilt φ — the mirror's origin and each beam's direction
//!   in the rig frame, a return ρ as a rig point, and back. Replay reconstructs points with
//!   it; the simulator casts its rays with it, so both read the same equation.
//! * [`tilts_through_point`]: the tilts whose scan planes contain a given point.
//! * [`RigCamera`]: rig → `camera_optical` → pixels, through `rig`'s transform and lens model.
//! * [`vec3`]: the `[f64; 3]` arithmetic the above use.
//!
//! A return ρ at beam angle θ and tilt φ lies at
//!
//! ```text
//! x = cos φ·(ρ cos θ + dx) − sin φ·dz,   y = ρ sin θ,   z = sin φ·(ρ cos θ + dx) + cos φ·dz
//! ```
//!
//! with the mirror at (dx, dz) from the tilt axis in the tilted frame; positive φ pitches the
//! scan plane up. This is a rotation of −φ about +y applied to the laser-frame point
//! (ρ cos θ + dx, ρ sin θ, dz).
//!
//! **The paper's equation (3) is misprinted.** Rimkus, Lipnickas & Kabysh print a form whose
//! y carries a factor cos φ (a tilt about y cannot change y), whose z lacks the cos θ factor
//! (so a sideways beam would rise as much as a forward one) and whose x/z pair is not a
//! rotation (its matrix is not orthogonal, so distances would change with the tilt). The
//! form above is the corrected one; tests check it is a rigid motion of the scan plane.

mod camera;
mod kinematics;
pub mod vec3;

pub use camera::RigCamera;
pub use kinematics::{LaserPose, StepAngles, tilts_through_point};
pub use vec3::{Mat3, Vec3};
