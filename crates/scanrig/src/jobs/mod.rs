//! The jobs users run, wiring the crates together: [`inspect()`] (what `scanrig info` shows)
//! and [`process`] (a recording and a calibration into processed outputs), with the pieces
//! the calibration jobs share.

pub mod board_frames;
pub mod inspect;
pub mod process;
pub mod target_extrinsics;
pub mod time_offset;

pub use inspect::{Inspection, inspect};
