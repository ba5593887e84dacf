//! The jobs users run, wiring the crates together: [`inspect()`] (what `scanrig info` shows),
//! [`process`] (a recording and a calibration into processed outputs) and [`calibrate`] (the
//! calibration jobs), with the pieces they share. A job takes typed options and a
//! [`Progress`], and returns a report that serialises to its command's `--json` object.

pub mod board_frames;
pub mod calibrate;
pub mod filter;
pub mod images;
pub mod inspect;
pub mod intrinsics;
pub mod process;
mod progress;
pub mod target_extrinsics;
mod time_offset;
pub mod urg;

pub use inspect::{Inspection, inspect};
pub use progress::{Progress, Quiet};
