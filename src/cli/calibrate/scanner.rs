//! `scanrig calibrate scanner`: the scanner mechanics from the planes of recorded sweeps;
//! runs [`scanrig::jobs::calibrate::scanner`] and prints its report.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Args;

use super::{CalibrationOutput, print_report, update_file};
use crate::cli::progress::StderrProgress;
use scanrig::jobs::calibrate::scanner::{ScannerJob, ScannerReport, calibrate_mechanics};
use scanrig_calib::scanner::{MechanicsParameter, ScannerOptions};

#[derive(Debug, Args)]
pub struct ScannerArgs {
    /// Recordings of a still scene with large planes (floor, walls), each a separate
    /// recording; sweeps at two nodding speeds separate the servo lag from its deadband.
    #[arg(long = "mcap", value_name = "FILE", num_args = 1.., required = true)]
    pub mcap: Vec<PathBuf>,
    #[command(flatten)]
    pub endpoint: crate::cli::dataset::EndpointArgs,
    /// Take the floor as level and estimate the servo zero against it (otherwise zero keeps
    /// its start value: planes alone cannot see it).
    #[arg(long)]
    pub floor_level: bool,
    /// Take near-vertical planes (walls, sides of boxes) as plumb: pins dz and, with walls at
    /// different distances, the zero (for indoor scenes; leave off where walls lean).
    #[arg(long)]
    pub walls_plumb: bool,
    /// Keep these at their start values (measured otherwise): names as in the file, with or
    /// without the unit, e.g. `--hold dx,dz`.
    #[arg(long, value_delimiter = ',', value_name = "PARAMETER")]
    pub hold: Vec<MechanicsParameter>,
    /// Start from this calibration's [scanner] (default: the output file's when it exists,
    /// else the nominal rig).
    #[arg(long, value_name = "CALIB")]
    pub start: Option<PathBuf>,
    /// The tilt servo's channel when /servo/state holds several.
    #[arg(long)]
    pub servo_channel: Option<u8>,
    #[command(flatten)]
    pub sources: crate::cli::args::SourceArgs,
    #[command(flatten)]
    pub output: CalibrationOutput,
}

pub fn run(args: &ScannerArgs) -> anyhow::Result<ExitCode> {
    crate::cli::remote::open_urls(&args.mcap, &args.endpoint)?;
    let mut options = ScannerOptions {
        floor_level: args.floor_level,
        walls_plumb: args.walls_plumb,
        hold: args.hold.clone(),
        ..ScannerOptions::default()
    };
    options.sweep.servo_channel = args.servo_channel;
    args.sources.apply(&mut options.sweep);
    let job = ScannerJob {
        recordings: args.mcap.clone(),
        start: args.start.clone(),
        options,
    };
    let progress = StderrProgress::lines();
    let report = update_file(&args.output, |file| {
        calibrate_mechanics(&job, file, &progress)
    })?;
    print_report(&args.output, &report, summary)
}

fn summary(fit: &ScannerReport) -> String {
    use std::fmt::Write;
    let (m, start) = (&fit.mechanics, &fit.start);
    let sd = |p: MechanicsParameter, scale: f64| {
        fit.std_dev
            .get(p.name())
            .copied()
            .flatten()
            .map_or("(not estimated)".to_string(), |s| {
                format!("± {:.3}", s * scale)
            })
    };
    let mut out = String::new();
    let _ = writeln!(
        out,
        "scanner mechanics from {} sweeps, {} beams on {} planes (nodding at {:?} deg/s):",
        fit.sweeps,
        fit.beams,
        fit.planes.len(),
        fit.speeds_deg_per_s
    );
    let rows = [
        (
            "dx",
            m.dx_m * 1e3,
            start.dx_m * 1e3,
            "mm",
            MechanicsParameter::Dx,
            1e3,
        ),
        (
            "dz",
            m.dz_m * 1e3,
            start.dz_m * 1e3,
            "mm",
            MechanicsParameter::Dz,
            1e3,
        ),
        (
            "servo gain",
            m.servo_gain_rad_per_us.to_degrees(),
            start.servo_gain_rad_per_us.to_degrees(),
            "deg/us",
            MechanicsParameter::ServoGain,
            1f64.to_degrees(),
        ),
        (
            "servo zero",
            m.servo_zero_rad.to_degrees(),
            start.servo_zero_rad.to_degrees(),
            "deg",
            MechanicsParameter::ServoZero,
            1f64.to_degrees(),
        ),
        (
            "servo lag",
            m.servo_lag_s * 1e3,
            start.servo_lag_s * 1e3,
            "ms",
            MechanicsParameter::ServoLag,
            1e3,
        ),
        (
            "deadband",
            m.servo_deadband_us,
            start.servo_deadband_us,
            "us",
            MechanicsParameter::ServoDeadband,
            1.0,
        ),
    ];
    for (name, value, was, unit, parameter, scale) in rows {
        let _ = writeln!(
            out,
            "  {name:<11} {value:>10.4} {unit:<6} {:<18} (start {was:.4})",
            sd(parameter, scale)
        );
    }
    let _ = writeln!(
        out,
        "  point-to-plane residuals: RMS {:.1} mm, mean {:.1} mm, max {:.1} mm (inliers RMS {:.1} mm)",
        fit.rms_m * 1e3,
        fit.mean_m * 1e3,
        fit.max_m * 1e3,
        fit.inlier_rms_m * 1e3
    );
    for w in &fit.warnings {
        let _ = writeln!(out, "  warning: {w}");
    }
    let _ = writeln!(out, "written to {}", fit.output);
    out
}
