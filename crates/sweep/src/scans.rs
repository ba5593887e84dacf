//! The laser's scans as the sweep builder takes them, whichever record they came from: each
//! row a list of beams with their angle, their own time and the filters' verdict.
//!
//! * [`ScipScans`]: scanrig's raw SCIP scans; beam s fires at t(step 0) + s·T/ARES with the
//!   scan's measured period T, at the angle of its step (the centre of its cluster).
//! * [`RosScans`]: `sensor_msgs/LaserScan` messages; ray i fires at `header.stamp` +
//!   i·`time_increment`, at `angle_min` + i·`angle_increment`; values outside
//!   `[range_min, range_max]` and non-finite ones are no return.

use scanrig_core::geometry::StepAngles;
use scanrig_log::msg::sensor_msgs::LaserScan;

use super::filter::{Beam, RangeFilter};
use super::frames::RecordedScan;
use super::timing::ScanTimes;

/// One beam of a row.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct RowBeam {
    /// Beam angle θ in the scan plane.
    pub angle_rad: f64,
    /// Host-base ns it was fired.
    pub time_ns: i64,
    pub beam: Beam,
    /// The measured intensity, when the scan has intensities.
    pub intensity: Option<f32>,
}

/// The rows of a recording, sorted by their reference time (step 0, or the first ray).
pub(crate) enum Scans {
    Scip(ScipScans),
    Ros(RosScans),
}

impl Scans {
    /// Each row's reference time, sorted: spans select rows by it.
    pub fn step0_ns(&self) -> &[i64] {
        match self {
            Scans::Scip(s) => &s.times.step0_ns,
            Scans::Ros(s) => &s.stamps_ns,
        }
    }

    /// The row's beams, in column order.
    pub fn row(&self, row: usize) -> Vec<RowBeam> {
        match self {
            Scans::Scip(s) => s.row(row),
            Scans::Ros(s) => s.row(row),
        }
    }

    /// The record's number of the row (the `/urg/scip` sequence, or the LaserScan's index on
    /// its topic): the provenance of every row.
    pub fn sequence(&self, row: usize) -> u64 {
        match self {
            Scans::Scip(s) => s.scans[row].header.sequence,
            Scans::Ros(s) => s.scans[row].sequence,
        }
    }

    /// The first beam's SCIP step (0 for a LaserScan, which has no steps).
    pub fn first_step(&self, row: usize) -> u32 {
        match self {
            Scans::Scip(s) => s.scans[row].header.first_step,
            Scans::Ros(_) => 0,
        }
    }

    /// Whether the row reports intensities.
    pub fn has_intensity(&self, row: usize) -> bool {
        match self {
            Scans::Scip(s) => s.scans[row].intensities.is_some(),
            Scans::Ros(s) => !s.scans[row].message.intensities.is_empty(),
        }
    }
}

/// scanrig's SCIP scans, stamped by the offline clock.
pub(crate) struct ScipScans {
    /// Sorted by step-0 time, aligned with `times`.
    pub scans: Vec<RecordedScan>,
    pub times: ScanTimes,
    pub angles: StepAngles,
    pub filter: RangeFilter,
}

/// Where a value of a scan looks and when it is measured, relative to step 0.
#[derive(Debug, Clone, Copy)]
struct Column {
    angle_rad: f64,
    /// Steps after step 0 (the centre of a cluster), as a fraction of a turn times ARES.
    steps_after_step0: f64,
}

impl ScipScans {
    fn row(&self, row: usize) -> Vec<RowBeam> {
        let scan = &self.scans[row];
        let period_ns = self.times.period_ns[row];
        let step0_ns = self.times.step0_ns[row];
        let beams = self.filter.classify(&scan.ranges);
        self.columns(scan)
            .into_iter()
            .zip(beams)
            .enumerate()
            .map(|(j, (column, beam))| RowBeam {
                angle_rad: column.angle_rad,
                time_ns: step0_ns
                    + (column.steps_after_step0 * period_ns / f64::from(self.angles.ares)).round()
                        as i64,
                beam,
                intensity: scan
                    .intensities
                    .as_ref()
                    .map(|values| values.get(j).map_or(f32::NAN, |&v| v as f32)),
            })
            .collect()
    }

    /// The columns of `scan`: one per value, at the centre of its cluster.
    fn columns(&self, scan: &RecordedScan) -> Vec<Column> {
        let header = &scan.header;
        let half_cluster = f64::from(header.cluster.saturating_sub(1)) / 2.0;
        (0..scan.ranges.len())
            .map(|j| {
                let start = header.first_step + j as u32 * header.cluster;
                Column {
                    angle_rad: self.angles.angle_rad(start)
                        + half_cluster * self.angles.step_width_rad(),
                    steps_after_step0: f64::from(start) + half_cluster,
                }
            })
            .collect()
    }
}

/// One `sensor_msgs/LaserScan` as replay keeps it.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct RosScan {
    /// Its index among the topic's messages, in log-time order.
    pub sequence: u64,
    pub message: LaserScan,
}

impl RosScan {
    /// The shape rows of one grid share: beams, first angle, angle step.
    pub fn shape(&self) -> (usize, u32, u32) {
        let m = &self.message;
        (
            m.ranges.len(),
            m.angle_min.to_bits(),
            m.angle_increment.to_bits(),
        )
    }
}

/// LaserScan messages, sorted by stamp.
pub(crate) struct RosScans {
    pub scans: Vec<RosScan>,
    pub stamps_ns: Vec<i64>,
    pub filter: RangeFilter,
}

impl RosScans {
    /// The scans (any order) sorted by stamp.
    pub fn new(mut scans: Vec<RosScan>, filter: RangeFilter) -> Self {
        scans.sort_by_key(|s| s.message.header.stamp.as_nanos());
        let stamps_ns = scans
            .iter()
            .map(|s| s.message.header.stamp.as_nanos())
            .collect();
        RosScans {
            scans,
            stamps_ns,
            filter,
        }
    }

    fn row(&self, row: usize) -> Vec<RowBeam> {
        let m = &self.scans[row].message;
        let stamp_ns = self.stamps_ns[row];
        let valid = |r: f32| r.is_finite() && r >= m.range_min && r <= m.range_max;
        let distances: Vec<Option<f64>> = m
            .ranges
            .iter()
            .map(|&r| valid(r).then_some(f64::from(r)))
            .collect();
        let beams = self
            .filter
            .classify_distances(&distances, |_| Beam::NoReturn);
        let has_intensity = !m.intensities.is_empty();
        beams
            .into_iter()
            .enumerate()
            .map(|(i, beam)| RowBeam {
                angle_rad: f64::from(m.angle_min) + i as f64 * f64::from(m.angle_increment),
                time_ns: stamp_ns + (i as f64 * f64::from(m.time_increment) * 1e9).round() as i64,
                beam,
                intensity: has_intensity.then(|| m.intensities.get(i).copied().unwrap_or(f32::NAN)),
            })
            .collect()
    }

    /// The median interval between consecutive stamps, s (`scan_time` when there is one
    /// scan).
    pub fn period_s(&self) -> f64 {
        let mut diffs: Vec<f64> = self
            .stamps_ns
            .windows(2)
            .map(|w| (w[1] - w[0]) as f64 * 1e-9)
            .filter(|&d| d > 0.0)
            .collect();
        scanrig_core::numerics::stats::median(&mut diffs).unwrap_or_else(|| {
            self.scans
                .first()
                .map_or(0.0, |s| f64::from(s.message.scan_time))
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::options::SweepOptions;
    use scanrig_log::msg::std_msgs::Header;

    #[test]
    fn each_ray_has_its_own_time_and_angle_and_values_outside_the_limits_are_no_return() {
        let message = LaserScan {
            header: Header::new(1_000_000_000, "laser"),
            angle_min: -0.5,
            angle_increment: 0.25,
            time_increment: 0.001,
            range_min: 0.1,
            range_max: 4.0,
            ranges: vec![1.0, 0.05, f32::NAN, 4.5, f32::INFINITY, 2.0],
            intensities: vec![10.0, 20.0],
            ..LaserScan::default()
        };
        let options = SweepOptions {
            veil: None,
            ..SweepOptions::default()
        };
        let scans = RosScans::new(
            vec![RosScan {
                sequence: 3,
                message,
            }],
            RangeFilter::for_laser_scan(&options),
        );
        let row = scans.row(0);
        let beams: Vec<Beam> = row.iter().map(|b| b.beam).collect();
        assert_eq!(
            beams,
            [
                Beam::Range(1.0),
                Beam::NoReturn,
                Beam::NoReturn,
                Beam::NoReturn,
                Beam::NoReturn,
                Beam::Range(2.0)
            ]
        );
        assert_eq!(row[5].time_ns, 1_005_000_000);
        assert!((row[5].angle_rad - 0.75).abs() < 1e-12);
        assert_eq!(row[1].intensity, Some(20.0));
        assert!(
            row[5].intensity.is_some_and(f32::is_nan),
            "no intensity sent"
        );
    }
}
