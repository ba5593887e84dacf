//! The virtual rig: device emulators that speak the real wire protocols, and the transports
//! they are served on ([`pty`]).
//!
//! Each emulator is a state machine that takes request bytes and the current (real or virtual)
//! time and returns reply bytes; a thin runner serves it on a pseudo-terminal or TCP in real
//! time. Long tests drive the state machines directly on a virtual clock, faster than real
//! time.

pub mod camera;
pub mod laser;
pub mod maestro;
pub mod pty;
pub mod rig;
pub mod scene;
pub mod servo;
pub mod urg;
