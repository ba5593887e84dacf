//! Numerics shared by the sweep builder, the calibrations and the virtual rig.

pub mod plane;
pub mod ransac;
pub mod rng;
pub mod stats;
