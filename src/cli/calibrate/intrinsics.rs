//! `scanrig calibrate intrinsics`.

use std::process::ExitCode;

use clap::Args;

use super::CalibrationOutput;

#[derive(Debug, Args)]
pub struct IntrinsicsArgs {
    #[command(flatten)]
    pub output: CalibrationOutput,
}

pub fn run(_args: &IntrinsicsArgs) -> anyhow::Result<ExitCode> {
    Ok(crate::cli::not_built("calibrate intrinsics", 7))
}
