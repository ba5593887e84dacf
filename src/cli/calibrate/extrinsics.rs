//! `scanrig calibrate extrinsics`.

use std::process::ExitCode;

use clap::Args;

use super::CalibrationOutput;

#[derive(Debug, Args)]
pub struct ExtrinsicsArgs {
    #[command(flatten)]
    pub output: CalibrationOutput,
}

pub fn run(_args: &ExtrinsicsArgs) -> anyhow::Result<ExitCode> {
    Ok(crate::cli::not_built("calibrate extrinsics", 7))
}
