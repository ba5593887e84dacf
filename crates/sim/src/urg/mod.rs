//! The URG emulator: a virtual Hokuyo URG that answers SCIP 2.0 byte for byte as the real
//! sensor does, for the recorder's tests and the demo.
//!
//! * [`UrgEmulator`]: the sans-IO core. [`feed`](UrgEmulator::feed) takes the host's bytes and
//!   returns the replies due; [`poll`](UrgEmulator::poll) returns streamed scans as they
//!   complete; [`next_due_ns`](UrgEmulator::next_due_ns) says when to poll. Time is passed in
//!   (host ns), so tests run it on a virtual clock, faster than real time.
//! * [`Model`] / [`Profile`]: UBG-04LX-F01 (default), URG-04LX, UTM-30LX: VV/PP/II answers,
//!   commands, interface ([`profile`]).
//! * [`DeviceClock`]: the 24-bit ms counter, `floor(offset + (1 + drift)·host ms) mod 2^24`,
//!   stamping scans at step 0 and answering TM1.
//! * [`RangeSource`]: where ranges come from; [`CircularRoom`] is built in.
//! * [`FaultConfig`]: seeded flipped/dropped bytes, delays, garbage, disconnects; [`Link`]:
//!   RS-232 byte pacing; [`Counters`] / [`ScanLog`]: what was sent.
//! * [`serve`]: real-time runners on a pseudo-terminal or TCP, each on its own thread.
//!
//! Scan timing (`motor.rs`): the mirror turns from power-on, one scan per `60 000 / SCAN` ms
//! of *device* time (configurable, e.g. 28 ms for a UBG sold as such), so the host sees
//! `period / (1 + drift)`; a scan's data goes out when the sweep passes AMAX, `period ·
//! AMAX/ARES` after its step 0, stamped with the counter at step 0. MD/MS/ME start with the
//! first scan whose step 0 follows the request; GD/GS/GE answer with the latest complete one.
//! The SCIP state machine and its modelling choices are documented in `state.rs`.

mod counters;
mod device_clock;
mod emulator;
mod faults;
mod motor;
pub mod profile;
mod range;
pub mod serve;
mod state;
mod wire;

#[cfg(test)]
mod tests;

pub use counters::{Counters, ScanLog, ScanRecord};
pub use device_clock::{COUNTER_MODULUS_MS, ClockConfig, DeviceClock};
pub use emulator::{ConfigError, EmulatorConfig, Link, LinkState, UrgEmulator};
pub use faults::FaultConfig;
pub use profile::{Model, Profile, UnknownModel};
pub use range::{CircularRoom, RangeSource, ScanValues};
pub use state::REBOOT_NS;
