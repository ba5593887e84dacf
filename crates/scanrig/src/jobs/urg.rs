//! Field bring-up of a URG (`scanrig urg info|scan`): who the sensor is ([`connect`]), and a
//! few scans of what it sees with the scan period measured from them ([`read_scans`]).

use std::time::{Duration, Instant};

use serde::Serialize;

use scanrig_core::clock::HostClock;
use scanrig_urg::device::{
    DriverStats, Endpoint, PeriodEstimator, UrgDriver, UrgError, stream_every_step,
};
use scanrig_urg::scip::{Range, SensorInfo};

/// Why the bring-up failed.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum UrgJobError {
    #[error("starting up the URG at {endpoint}: {source}")]
    StartUp { endpoint: String, source: UrgError },
    #[error(transparent)]
    Urg(#[from] UrgError),
    #[error("the sensor's steps (PP) do not fit an MD command")]
    NoStream,
    #[error("only {arrived} of {wanted} scans arrived")]
    TooFewScans { arrived: u32, wanted: u32 },
}

/// Opens the URG at `endpoint` and starts it up: the driver, and the sensor's identity,
/// parameters and state (`urg info`'s `--json` object).
pub fn connect(endpoint: &Endpoint) -> Result<(UrgDriver, SensorInfo), UrgJobError> {
    let mut driver = UrgDriver::open(endpoint, HostClock::start())?;
    let info = driver.start_up().map_err(|source| UrgJobError::StartUp {
        endpoint: endpoint.to_string(),
        source,
    })?;
    Ok((driver, info))
}

/// What `urg scan` read: its `--json` object.
#[derive(Debug, Clone, Serialize)]
pub struct UrgScanReport {
    pub scans: Vec<ScanRecord>,
    /// The scan period measured from the sensor's timestamps, ms (`None`: too few scans).
    pub period_ms: Option<f64>,
    pub driver: DriverStats,
}

/// One scan as read.
#[derive(Debug, Clone, Serialize)]
pub struct ScanRecord {
    /// The sensor's timestamp, ms.
    pub timestamp_ms: u32,
    /// When its last byte arrived, host ns.
    pub host_receive_ns: i64,
    /// The step of `ranges_mm[0]`.
    pub first_step: u32,
    /// Every step's raw value, mm (error codes included).
    pub ranges_mm: Vec<u32>,
    /// The distances among them (error codes left out), sorted.
    #[serde(skip)]
    pub distances_mm: Vec<u32>,
}

/// Streams every step of the started-up URG until `scans` scans arrived (10 s and 200 ms per
/// scan at most), then stops it.
pub fn read_scans(
    driver: &mut UrgDriver,
    info: &SensorInfo,
    scans: u32,
) -> Result<UrgScanReport, UrgJobError> {
    let p = &info.parameters;
    let stream = stream_every_step(p).ok_or(UrgJobError::NoStream)?;
    driver.start_stream(stream)?;
    let mut period = PeriodEstimator::default();
    let mut records = Vec::new();
    let deadline = Instant::now() + Duration::from_secs(10) + Duration::from_millis(200) * scans;
    while records.len() < scans as usize {
        if Instant::now() >= deadline {
            return Err(UrgJobError::TooFewScans {
                arrived: records.len() as u32,
                wanted: scans,
            });
        }
        driver.poll()?;
        for timed in driver.drain().collect::<Vec<_>>() {
            let Some(scan) = timed.reply.scan() else {
                continue;
            };
            if records.len() == scans as usize {
                break;
            }
            period.push(scan.timestamp_ms);
            let mut distances_mm: Vec<u32> = scan
                .classified(p.dmin_mm)
                .filter_map(|r| match r {
                    Range::Distance(mm) => Some(mm),
                    Range::Error(_) => None,
                })
                .collect();
            distances_mm.sort_unstable();
            records.push(ScanRecord {
                timestamp_ms: scan.timestamp_ms,
                host_receive_ns: timed.frame.last_byte_ns,
                first_step: p.amin,
                ranges_mm: scan.ranges.clone(),
                distances_mm,
            });
        }
    }
    driver.stop()?;
    Ok(UrgScanReport {
        scans: records,
        period_ms: period.period_s().map(|s| s * 1e3),
        driver: driver.stats(),
    })
}
