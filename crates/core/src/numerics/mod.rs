//! Numerics shared by the sweep builder, the calibrations and the virtual rig.

pub mod rng;
