//! `scanrig urg info|scan`: field bring-up of a URG — who it is, and what it sees.

use std::process::ExitCode;
use std::time::{Duration, Instant};

use anyhow::Context;

use super::args::{UrgArgs, UrgCommand};
use scanrig_core::clock::HostClock;
use scanrig_urg::device::{Endpoint, PeriodEstimator, UrgDriver, stream_every_step};
use scanrig_urg::scip::{Range, SensorInfo};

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

fn connect(args: &UrgArgs) -> anyhow::Result<(UrgDriver, SensorInfo)> {
    let endpoint = endpoint(args)?;
    let mut driver = UrgDriver::open(&endpoint, HostClock::start())?;
    let info = driver
        .start_up()
        .with_context(|| format!("starting up the URG at {endpoint}"))?;
    Ok((driver, info))
}

fn info(args: &UrgArgs) -> anyhow::Result<ExitCode> {
    let (_, info) = connect(args)?;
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
    let (mut driver, info) = connect(args)?;
    let p = &info.parameters;
    let stream = stream_every_step(p).context("PP's steps do not fit an MD command")?;
    driver.start_stream(stream)?;
    let mut period = PeriodEstimator::default();
    let mut printed = 0;
    let mut json = Vec::new();
    let deadline = Instant::now() + Duration::from_secs(10) + Duration::from_millis(200) * scans;
    while printed < scans {
        anyhow::ensure!(
            Instant::now() < deadline,
            "only {printed} of {scans} scans arrived"
        );
        driver.poll()?;
        for timed in driver.drain().collect::<Vec<_>>() {
            let Some(scan) = timed.reply.scan() else {
                continue;
            };
            if printed == scans {
                break;
            }
            period.push(scan.timestamp_ms);
            let distances: Vec<u32> = scan
                .classified(p.dmin_mm)
                .filter_map(|r| match r {
                    Range::Distance(mm) => Some(mm),
                    Range::Error(_) => None,
                })
                .collect();
            if args.json {
                json.push(serde_json::json!({
                    "timestamp_ms": scan.timestamp_ms,
                    "host_receive_ns": timed.frame.last_byte_ns,
                    "first_step": p.amin,
                    "ranges_mm": scan.ranges,
                }));
            } else {
                let mut sorted = distances.clone();
                sorted.sort_unstable();
                println!(
                    "scan {printed}: t = {} ms, {} values, {} errors, range min {} / median {} / max {} mm",
                    scan.timestamp_ms,
                    scan.ranges.len(),
                    scan.ranges.len() - distances.len(),
                    sorted.first().unwrap_or(&0),
                    sorted.get(sorted.len() / 2).unwrap_or(&0),
                    sorted.last().unwrap_or(&0),
                );
            }
            printed += 1;
        }
    }
    driver.stop()?;
    let period_ms = period.period_s().map(|s| s * 1e3);
    let stats = driver.stats();
    if args.json {
        println!(
            "{}",
            serde_json::to_string_pretty(&serde_json::json!({
                "scans": json, "period_ms": period_ms, "driver": stats,
            }))?
        );
    } else {
        match period_ms {
            Some(ms) => println!("measured scan period {ms:.2} ms"),
            None => println!("too few scans to measure the period"),
        }
        println!("driver: {stats:?}");
    }
    Ok(ExitCode::SUCCESS)
}
