//! The Pololu Maestro emulator: the servo controller of the virtual rig.
//!
//! * [`MaestroEmulator`]: the device as a sans-IO state machine — bytes and time in, reply
//!   bytes out — with channels limited as the real one limits them, its error register, Go
//!   Home, and [`ServoModel`](crate::servo::ServoModel)s attached to channels.
//! * [`ShaftHistory`]: the true shaft angles, so the virtual laser can ask for the tilt at
//!   the time of a beam.
//! * [`MaestroRunner`]: the emulator served in real time on a pseudo-terminal, with unplug
//!   and replug.

mod emulator;
#[cfg(test)]
mod end_to_end;
mod runner;
mod truth;

pub use emulator::{Counters, EmulatorError, Home, MaestroConfig, MaestroEmulator};
pub use runner::MaestroRunner;
pub use truth::{ShaftHistory, ShaftSample};
