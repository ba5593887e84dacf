//! Servo controller: the Pololu Maestro codec ([`maestro`]).
pub mod device;
pub mod maestro;
