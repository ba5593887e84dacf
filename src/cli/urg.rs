//! `scanrig urg info|scan`: field bring-up of a URG — who it is, and what it sees; runs
//! [`scanrig::jobs::urg`] and prints its reports.

use std::process::ExitCode;

use super::args::{UrgArgs, UrgCommand};
use scanrig::jobs::urg::{UrgScanReport, connect, read_scans};
use scanrig_urg::device::Endpoint;

pub fn run(command: &UrgCommand) -> anyhow::Result<ExitCode> {
    match command {
        UrgCommand::Info(args) => info(args),
        UrgCommand::Scan { device, scans } => scan(device, *scans),
    }
}

fn endpoint(args: &UrgArgs) -> anyhow::Result<Endpoint> {
    match (&args.port, &args.tcp) {
        (Some(path), None) => Ok(Endpoint::Serial {
            path: path.clone(),
            baud: args.baud,
        }),
        (None, Some(address)) => Ok(Endpoint::Tcp {
            address: address.clone(),
        }),
        _ => anyhow::bail!("give exactly one of --port DEV or --tcp HOST:PORT"),
    }
}

fn info(args: &UrgArgs) -> anyhow::Result<ExitCode> {
    let (_, info) = connect(&endpoint(args)?)?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&info)?);
        return Ok(ExitCode::SUCCESS);
    }
    let v = &info.version;
    let p = &info.parameters;
    let s = &info.status;
    println!(
        "{} ({}), serial {}, firmware {}, {}",
        p.model, v.product, v.serial, v.firmware, v.protocol
    );
    println!(
        "  range {}–{} mm; steps {}–{} of {} per turn, front {} ({} steps, {:.2}° fan)",
        p.dmin_mm,
        p.dmax_mm,
        p.amin,
        p.amax,
        p.ares,
        p.afrt,
        p.step_count(),
        (p.angle_rad(p.amax) - p.angle_rad(p.amin)).to_degrees()
    );
    println!(
        "  motor {} rpm nominal ({:.1} ms/scan nominal; measure it with `urg scan`)",
        p.scan_rpm,
        60_000.0 / f64::from(p.scan_rpm.max(1))
    );
    println!(
        "  laser {}, {}, {}, {}",
        if s.laser_on { "on" } else { "off" },
        s.measurement_mode,
        s.bit_rate,
        s.status
    );
    Ok(ExitCode::SUCCESS)
}

fn scan(args: &UrgArgs, scans: u32) -> anyhow::Result<ExitCode> {
    let (mut driver, info) = connect(&endpoint(args)?)?;
    let report = read_scans(&mut driver, &info, scans)?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        print!("{}", scan_summary(&report));
    }
    Ok(ExitCode::SUCCESS)
}

fn scan_summary(report: &UrgScanReport) -> String {
    use std::fmt::Write as _;
    let mut out = String::new();
    for (i, scan) in report.scans.iter().enumerate() {
        let d = &scan.distances_mm;
        let _ = writeln!(
            out,
            "scan {i}: t = {} ms, {} values, {} errors, range min {} / median {} / max {} mm",
            scan.timestamp_ms,
            scan.ranges_mm.len(),
            scan.ranges_mm.len() - d.len(),
            d.first().unwrap_or(&0),
            d.get(d.len() / 2).unwrap_or(&0),
            d.last().unwrap_or(&0),
        );
    }
    let _ = match report.period_ms {
        Some(ms) => writeln!(out, "measured scan period {ms:.2} ms"),
        None => writeln!(out, "too few scans to measure the period"),
    };
    let _ = writeln!(out, "driver: {:?}", report.driver);
    out
}
