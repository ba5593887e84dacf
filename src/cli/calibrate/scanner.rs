//! `scanrig calibrate scanner`.

use std::process::ExitCode;

use clap::Args;

use super::CalibrationOutput;

#[derive(Debug, Args)]
pub struct ScannerArgs {
    #[command(flatten)]
    pub output: CalibrationOutput,
}

pub fn run(_args: &ScannerArgs) -> anyhow::Result<ExitCode> {
    Ok(crate::cli::not_built("calibrate scanner", 7))
}
