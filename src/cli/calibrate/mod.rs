//! `scanrig calibrate intrinsics|extrinsics|scanner`: each method parses its inputs, runs the
//! estimator of [`scanrig_calib`], updates the calibration file and prints a summary (or, with
//! `--json`, one object).

mod extrinsics;
mod intrinsics;
mod scanner;

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::Context;
use clap::{Args, Subcommand};

use scanrig_core::rig::Calibration;

#[derive(Debug, Subcommand)]
pub enum CalibrateCommand {
    /// Camera intrinsics from checkerboard views.
    Intrinsics(intrinsics::IntrinsicsArgs),
    /// Rig→camera extrinsics from correspondences or a target.
    Extrinsics(extrinsics::ExtrinsicsArgs),
    /// Scanner mechanics (dx, dz, servo gain/zero/lag) from planar surfaces.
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
    /// Write reprojection overlays (detected vs reprojected points) into this folder.
    #[arg(long)]
    pub overlay: Option<PathBuf>,
}

pub fn run(command: CalibrateCommand) -> anyhow::Result<ExitCode> {
    match command {
        CalibrateCommand::Intrinsics(args) => intrinsics::run(&args),
        CalibrateCommand::Extrinsics(args) => extrinsics::run(&args),
        CalibrateCommand::Scanner(args) => scanner::run(&args),
    }
}

/// Loads the calibration at `path` when it exists (else starts from the nominal rig), lets
/// `apply` set the estimated sections, and saves it atomically. Returns what was saved.
pub(super) fn update_calibration(
    path: &Path,
    apply: impl FnOnce(&mut Calibration),
) -> anyhow::Result<Calibration> {
    let mut calibration = if path.exists() {
        Calibration::load(path).with_context(|| "the calibration file to update")?
    } else {
        Calibration::nominal()
    };
    apply(&mut calibration);
    calibration
        .save(path)
        .with_context(|| format!("writing {}", path.display()))?;
    Ok(calibration)
}
