//! The foundation every other scanrig crate stands on: the rig's parameters and calibration
//! file ([`rig`]), frames and kinematics ([`geometry`]), the device clocks ([`clock`]), the
//! numerics several stages share ([`numerics`]), the names of the data contract
//! ([`contract`]), the SHA-256 files are named by ([`digest`]) and scratch folders that
//! outlive no process ([`scratch`]). Pure computation: no device, file format or user
//! interface here but the calibration file's TOML.

pub mod clock;
pub mod contract;
pub mod digest;
pub mod geometry;
pub mod numerics;
pub mod rig;
pub mod scratch;
