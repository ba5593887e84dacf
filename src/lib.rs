//! The `scanrig` command line ([`cli`]) and the jobs that need the virtual rig: the demo
//! ([`demo`]) and the snapshot of what the rig sees ([`snapshot`]). Only this package depends
//! on `scanrig-sim`; the library crates never do.

pub mod cli;
pub mod demo;
pub mod snapshot;
