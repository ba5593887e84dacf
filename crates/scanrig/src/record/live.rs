//! The recorder's optional live view in rerun (`scanrig record --live spawn|HOST:PORT|FILE.rrd`):
//! each scan as 3D points at the servo's current tilt (nominal mechanics), camera frames (at
//! most 5 per second, so the viewer never slows the writer), and the tilt as a time series.
//!
//! It taps the writer thread after each message is stored, so what it shows is what the file
//! holds; a viewer that goes away is reported once and the recording carries on.

use crate::export::{RerunExporter, RerunTarget, SweepCloud};
use scanrig_core::geometry::LaserPose;
use scanrig_core::rig::ScannerMechanics;
use scanrig_log::msg::sensor_msgs::LaserScan;
use scanrig_sweep::OrganizedSweep;

use super::sink::Item;

/// Shortest time between two frames shown.
const FRAME_INTERVAL_NS: i64 = 200_000_000;

/// See the module docs.
pub struct LiveView {
    exporter: Option<RerunExporter>,
    mechanics: ScannerMechanics,
    tilt_rad: f64,
    last_frame_ns: i64,
    scans: u32,
}

impl LiveView {
    /// Opens the viewer (or the file).
    pub fn open(
        target: RerunTarget,
        mechanics: ScannerMechanics,
    ) -> Result<Self, crate::export::ExportError> {
        Ok(Self {
            exporter: Some(RerunExporter::open(target)?),
            mechanics,
            tilt_rad: mechanics.servo_zero_rad,
            last_frame_ns: i64::MIN,
            scans: 0,
        })
    }

    /// Shows what `item` holds, if it is something the view shows.
    pub fn show(&mut self, item: &Item) {
        let result = match item {
            Item::ServoState(state) => {
                self.tilt_rad = state.angle_rad;
                self.with(|e| e.log_tilt(state.header.stamp.as_nanos(), state.angle_rad))
            }
            Item::Scan(scan) => {
                let cloud = self.scan_cloud(scan);
                self.scans += 1;
                self.with(|e| SweepCloud::new(&cloud, None).and_then(|c| e.log_sweep(&c)))
            }
            Item::Image(image)
                if image.header.stamp.as_nanos() - self.last_frame_ns >= FRAME_INTERVAL_NS =>
            {
                self.last_frame_ns = image.header.stamp.as_nanos();
                self.with(|e| e.log_image(image))
            }
            _ => Ok(()),
        };
        if let Err(error) = result {
            tracing::warn!("live view: {error}; recording goes on without it");
            self.exporter = None;
        }
    }

    /// Flushes the viewer (and writes an .rrd file's footer).
    pub fn finish(self) {
        if let Some(exporter) = self.exporter
            && let Err(error) = exporter.finish()
        {
            tracing::warn!("live view: {error}");
        }
    }

    fn with(
        &self,
        f: impl FnOnce(&RerunExporter) -> Result<(), crate::export::ExportError>,
    ) -> Result<(), crate::export::ExportError> {
        self.exporter.as_ref().map_or(Ok(()), f)
    }

    /// One scan as a one-row sweep at the current tilt.
    fn scan_cloud(&self, scan: &LaserScan) -> OrganizedSweep {
        let pose = LaserPose::new(&self.mechanics, self.tilt_rad);
        let points_m = scan
            .ranges
            .iter()
            .enumerate()
            .map(|(i, &range)| {
                let theta = f64::from(scan.angle_min) + i as f64 * f64::from(scan.angle_increment);
                match range.is_finite() {
                    true => pose.point_m(f64::from(range), theta).map(|v| v as f32),
                    false => [f32::NAN; 3],
                }
            })
            .collect::<Vec<_>>();
        OrganizedSweep {
            index: self.scans,
            width: points_m.len(),
            first_step: 0,
            scan_stamps_ns: vec![scan.header.stamp.as_nanos()],
            time_s: vec![0.0; points_m.len()],
            points_m,
            intensity: None,
        }
    }
}

/// Parses `spawn`, `HOST:PORT` / `rerun+http://…` or `FILE.rrd`.
pub fn target(text: &str) -> RerunTarget {
    match text {
        "spawn" => RerunTarget::Spawn,
        file if file.ends_with(".rrd") => RerunTarget::File(file.into()),
        address => RerunTarget::Connect(address.into()),
    }
}
