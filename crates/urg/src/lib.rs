//! Hokuyo URG laser range finders over SCIP 2.0.
//!
//! [`scip`] is a pure codec (bytes in, typed frames out; no I/O); [`device`] drives a sensor
//! over a serial port or TCP with it; [`capture`] reads byte captures of real sessions.

pub mod capture;
pub mod device;
pub mod noise;
pub mod scip;
