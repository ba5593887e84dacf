//! `scanrig calibrate scanner`: the scanner mechanics from the planes of recorded sweeps
//! ([`scanrig_calib::scanner`]), written into `[scanner]` and `[estimation.scanner]`.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::Context;
use clap::Args;

use super::{CalibrationOutput, update_calibration};
use scanrig_calib::scanner::{MechanicsParameter, ScannerFit, ScannerOptions, calibrate_scanner};
use scanrig_core::rig::{Calibration, InputFile, ScannerMechanics, Section};
use scanrig_log::LogReader;
use scanrig_sweep::RawRecording;

#[derive(Debug, Args)]
pub struct ScannerArgs {
    /// Recordings of a still scene with large planes (floor, walls), each a separate
    /// recording; sweeps at two nodding speeds separate the servo lag from its deadband.
    #[arg(long = "mcap", value_name = "FILE", num_args = 1.., required = true)]
    pub mcap: Vec<PathBuf>,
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
    pub output: CalibrationOutput,
}

pub fn run(args: &ScannerArgs) -> anyhow::Result<ExitCode> {
    let start = start_mechanics(args)?;
    let mut options = ScannerOptions {
        floor_level: args.floor_level,
        walls_plumb: args.walls_plumb,
        hold: args.hold.clone(),
        ..ScannerOptions::default()
    };
    options.sweep.servo_channel = args.servo_channel;
    let recordings = args
        .mcap
        .iter()
        .map(|path| {
            let reader =
                LogReader::open(&[path]).with_context(|| format!("opening {}", path.display()))?;
            Ok(RawRecording::read(&reader, &start, &options.sweep)?)
        })
        .collect::<anyhow::Result<Vec<_>>>()?;
    let fit = calibrate_scanner(&recordings, &start, &options)?;
    let inputs = args
        .mcap
        .iter()
        .map(|path| InputFile::from_path(path))
        .collect::<Result<Vec<_>, _>>()?;
    let estimation = fit.estimation(inputs);
    update_calibration(&args.output.output, |calibration| {
        calibration.scanner = fit.mechanics;
        calibration.estimation.insert(Section::Scanner, estimation);
    })?;
    if args.output.json {
        println!(
            "{}",
            serde_json::to_string_pretty(&json(&fit, &args.output.output))?
        );
    } else {
        print!("{}", summary(&fit, &start, &args.output.output));
    }
    Ok(ExitCode::SUCCESS)
}

fn start_mechanics(args: &ScannerArgs) -> anyhow::Result<ScannerMechanics> {
    let from = match &args.start {
        Some(path) => Some(path.as_path()),
        None => Some(args.output.output.as_path()).filter(|p| p.exists()),
    };
    Ok(match from {
        Some(path) => {
            Calibration::load(path)
                .with_context(|| format!("the start calibration {}", path.display()))?
                .scanner
        }
        None => ScannerMechanics::nominal(),
    })
}

fn json(fit: &ScannerFit, output: &Path) -> serde_json::Value {
    let m = &fit.mechanics;
    let std_dev: serde_json::Map<String, serde_json::Value> = MechanicsParameter::ALL
        .iter()
        .map(|p| {
            (
                p.name().to_string(),
                fit.std_dev
                    .get(p.name())
                    .map_or(serde_json::Value::Null, |s| serde_json::json!(s)),
            )
        })
        .collect();
    serde_json::json!({
        "dx_m": m.dx_m,
        "dz_m": m.dz_m,
        "servo_zero_rad": m.servo_zero_rad,
        "servo_gain_rad_per_us": m.servo_gain_rad_per_us,
        "servo_lag_s": m.servo_lag_s,
        "servo_deadband_us": m.servo_deadband_us,
        "rms_m": fit.residuals.rms,
        "mean_m": fit.residuals.mean,
        "max_m": fit.residuals.max,
        "inlier_rms_m": fit.inlier_rms_m,
        "std_dev": std_dev,
        "estimated": fit.estimated,
        "warnings": fit.warnings,
        "planes": fit.planes,
        "speeds_deg_per_s": fit.speeds_deg_per_s,
        "sweeps": fit.sweeps,
        "beams": fit.beams,
        "output": output.display().to_string(),
    })
}

fn summary(fit: &ScannerFit, start: &ScannerMechanics, output: &Path) -> String {
    use std::fmt::Write;
    let m = &fit.mechanics;
    let sd = |p: MechanicsParameter, scale: f64| {
        fit.std_dev
            .get(p.name())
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
        fit.residuals.rms * 1e3,
        fit.residuals.mean * 1e3,
        fit.residuals.max * 1e3,
        fit.inlier_rms_m * 1e3
    );
    for w in &fit.warnings {
        let _ = writeln!(out, "  warning: {w}");
    }
    let _ = writeln!(out, "written to {}", output.display());
    out
}
