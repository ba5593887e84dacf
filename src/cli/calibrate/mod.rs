//! `scanrig calibrate intrinsics|extrinsics|scanner`: each method parses its arguments into
//! a job of [`scanrig::jobs::calibrate`], runs it on the calibration file, saves the file and
//! prints the report: a summary, or with `--json` the report as one object.

mod extrinsics;
mod intrinsics;
mod scanner;

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Args, Subcommand};
use serde::Serialize;

use scanrig::jobs::calibrate::{CalibrateError, CalibrationFile};

#[derive(Debug, Subcommand)]
pub enum CalibrateCommand {
    /// Camera intrinsics from checkerboard views.
    Intrinsics(intrinsics::IntrinsicsArgs),
    /// Rig→camera extrinsics from correspondences or a target.
    Extrinsics(extrinsics::ExtrinsicsArgs),
    /// Scanner mechanics (dx, dz, servo gain/zero/lag/deadband) from planar surfaces.
    Scanner(scanner::ScannerArgs),
}

/// What every method writes.
#[derive(Debug, Args)]
pub struct CalibrationOutput {
    /// Calibration file to write, or to update when it exists (other sections are kept).
    #[arg(short, long)]
    pub output: PathBuf,
    /// Print the result as one JSON object instead of the summary.
    #[arg(long)]
    pub json: bool,
}

pub fn run(command: CalibrateCommand) -> anyhow::Result<ExitCode> {
    match command {
        CalibrateCommand::Intrinsics(args) => intrinsics::run(&args),
        CalibrateCommand::Extrinsics(args) => extrinsics::run(&args),
        CalibrateCommand::Scanner(args) => scanner::run(&args),
    }
}

/// Opens the `-o` file, runs `job` on it and saves it; returns the job's report.
fn update_file<R>(
    output: &CalibrationOutput,
    job: impl FnOnce(&mut CalibrationFile) -> Result<R, CalibrateError>,
) -> anyhow::Result<R> {
    let mut file = CalibrationFile::open(&output.output)?;
    let report = job(&mut file)?;
    file.save()?;
    Ok(report)
}

/// Prints `report` as pretty JSON with `--json`, else `summary`'s text.
fn print_report<R: Serialize>(
    output: &CalibrationOutput,
    report: &R,
    summary: impl FnOnce(&R) -> String,
) -> anyhow::Result<ExitCode> {
    if output.json {
        println!("{}", serde_json::to_string_pretty(report)?);
    } else {
        print!("{}", summary(report));
    }
    Ok(ExitCode::SUCCESS)
}
