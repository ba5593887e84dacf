//! The jobs users run, wiring the modules together: [`inspect()`] (what `scanrig info` shows)
//! [`process`] (a recording and a calibration into processed outputs), [`demo`] (the pipeline
//! on the virtual rig) and [`snapshot`] (what the virtual rig sees).

pub mod board_frames;
pub mod demo;
pub mod inspect;
pub mod process;
pub mod snapshot;
pub mod target_extrinsics;
pub mod time_offset;

pub use inspect::{Inspection, inspect};
