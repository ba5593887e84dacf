//! scanrig records and reprocesses data from a low-cost 3D scanning rig: a Hokuyo URG 2D laser
//! range finder nodded by a hobby servo, plus a colour camera.
//!
//! This crate holds the stages above the sweeps and the jobs users run: [`record`] (devices to
//! raw MCAP), [`fuse`] (sweeps and camera frames to colours and depth maps), [`export`]
//! (processed MCAP, rerun, PLY/PCD/PNG) and [`jobs`] (process, inspect, the calibration jobs,
//! the URG's bring-up).
//! The layers below are crates of their own: `scanrig-core`, `scanrig-log`, `scanrig-urg`,
//! `scanrig-devices`, `scanrig-sweep`, `scanrig-calib` (see `docs/architecture.md`).

pub mod export;
pub mod fuse;
pub mod jobs;
pub mod record;
