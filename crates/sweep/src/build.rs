//! One sweep's scans through the rig kinematics, beam by beam, into an [`OrganizedSweep`].
//!
//! Every beam has its own time, t(s) = t(step 0) + s·T/ARES with the scan's measured period T,
//! its own tilt (the servo record at that time, see [`super::tilt`]) and so its own pose
//! ([`LaserPose`]); its range, if the filters keep it, becomes a rig-frame point. A cell whose
//! beam has no usable return or no trustworthy tilt is NaN and counted by reason.

use std::ops::AddAssign;

use scanrig_core::rig::{RigidTransform, ScannerMechanics};

use super::cloud::OrganizedSweep;
use super::filter::Beam;
use super::pose::Poses;
use super::scans::{RowBeam, Scans};
use super::split::SweepSpan;
use super::tilt::{Near, NoTilt};
use super::voxel;

/// How the cells of a sweep (or a recording) came out.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct BeamCounts {
    /// Cells: rows × beams.
    pub beams: usize,
    /// Cells holding a point.
    pub points: usize,
    /// The sensor sent an error code (below DMIN): no return, low intensity, …
    pub error_codes: usize,
    /// Outside the range limits.
    pub out_of_range: usize,
    /// Mixed returns at depth edges.
    pub veiling: usize,
    /// No servo record at the beam's time (before, after, across a gap, pulses off).
    pub outside_servo_record: usize,
    /// The shaft was still catching up with a jump of the command.
    pub servo_unsettled: usize,
    /// The servo record did not pin the tilt down to the requested uncertainty.
    pub tilt_uncertain: usize,
}

impl AddAssign for BeamCounts {
    fn add_assign(&mut self, o: Self) {
        self.beams += o.beams;
        self.points += o.points;
        self.error_codes += o.error_codes;
        self.out_of_range += o.out_of_range;
        self.veiling += o.veiling;
        self.outside_servo_record += o.outside_servo_record;
        self.servo_unsettled += o.servo_unsettled;
        self.tilt_uncertain += o.tilt_uncertain;
    }
}

/// One reconstructed sweep. (Not `PartialEq`: its NaN cells never compare equal.)
#[derive(Debug, Clone)]
pub struct Sweep {
    /// The organized cloud fusion and export take.
    pub cloud: OrganizedSweep,
    /// Both ends of the sweep are in the recording.
    pub complete: bool,
    /// The `/urg/scip` sequence number of each row's frame (provenance of every row).
    pub frame_sequences: Vec<u64>,
    /// The tilt at each row's first ray; `None` where the servo or joint record does not
    /// give one, and under a `/tf` source (which gives poses, not tilts).
    pub scan_tilts_rad: Vec<Option<f64>>,
    /// T_rig←laser at each row's first ray (its `/tf` rig→laser entry); `None` where the
    /// record does not give one.
    pub scan_poses: Vec<Option<RigidTransform>>,
    /// Why cells are empty.
    pub counts: BeamCounts,
    /// Voxel-downsampled points, when [`SweepOptions::voxel_m`](super::SweepOptions) is set.
    pub downsampled: Option<Vec<[f32; 3]>>,
}

/// One beam with a usable range, before any servo model: what a scanner calibration re-maps
/// through candidate mechanics (the tilt is left to the caller, who knows which model to try).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RawBeam {
    /// Its cell in the sweep's grid: `row * width + column` of [`OrganizedSweep`].
    pub cell: usize,
    /// Range, m.
    pub range_m: f64,
    /// Beam angle θ in the scan plane (the centre of its cluster).
    pub angle_rad: f64,
    /// Host-base ns the beam was fired.
    pub time_ns: i64,
}

/// The beams of one sweep with a usable range, and the shape of its grid.
#[derive(Debug, Clone, PartialEq)]
pub struct RawSweep {
    /// Beams per scan (the grid's width).
    pub width: usize,
    /// Scans (the grid's height).
    pub rows: usize,
    /// In cell order.
    pub beams: Vec<RawBeam>,
}

/// Everything a sweep is built from, shared by all sweeps of a recording.
pub(crate) struct Inputs<'a> {
    pub scans: &'a Scans,
    pub poses: &'a Poses,
    pub mechanics: &'a ScannerMechanics,
    pub max_tilt_uncertainty_rad: Option<f64>,
    pub voxel_m: Option<f64>,
}

impl Inputs<'_> {
    /// The rows of `span` (scans whose reference time is inside it).
    pub fn rows(&self, span: &SweepSpan) -> std::ops::Range<usize> {
        let step0 = self.scans.step0_ns();
        let lo = step0.partition_point(|&t| t < span.start_ns);
        let hi = span
            .end_ns
            .map_or(step0.len(), |end| step0.partition_point(|&t| t < end));
        lo..hi.max(lo)
    }

    /// Builds the sweep `span`; `None` if it has no scans.
    pub fn build(&self, span: &SweepSpan) -> Option<Sweep> {
        let rows = self.rows(span);
        let first_row = self.scans.row(rows.clone().next()?);
        let width = first_row.len();
        let sweep_start_ns = first_row.first()?.time_ns;
        let capacity = rows.len() * width;
        let mut cloud = OrganizedSweep {
            index: span.index,
            width,
            first_step: self.scans.first_step(rows.start),
            scan_stamps_ns: Vec::with_capacity(rows.len()),
            points_m: Vec::with_capacity(capacity),
            time_s: Vec::with_capacity(capacity),
            intensity: self
                .scans
                .has_intensity(rows.start)
                .then(|| Vec::with_capacity(capacity)),
        };
        let mut counts = BeamCounts::default();
        let mut scan_tilts_rad = Vec::with_capacity(rows.len());
        let mut scan_poses = Vec::with_capacity(rows.len());
        // Rows and their beams come in time order: each lookup starts where the last ended.
        let mut near = Near::default();
        for row in rows.clone() {
            let beams = self.scans.row(row);
            let stamp_ns = beams.first().map_or(sweep_start_ns, |b| b.time_ns);
            cloud.scan_stamps_ns.push(stamp_ns);
            let pose = self.poses.at(stamp_ns, self.mechanics, &mut near).ok();
            scan_tilts_rad.push(pose.and_then(|p| p.pose.tilt_rad()));
            scan_poses.push(pose.map(|p| p.pose.rig_from_laser()));
            // Rows of another width than the first (a LaserScan driver that changed its
            // range) are cut or padded to the grid.
            for j in 0..width {
                let Some(b) = beams.get(j) else {
                    cloud.time_s.push(f32::NAN);
                    cloud.points_m.push([f32::NAN; 3]);
                    if let Some(out) = &mut cloud.intensity {
                        out.push(f32::NAN);
                    }
                    continue;
                };
                cloud
                    .time_s
                    .push(((b.time_ns - sweep_start_ns) as f64 * 1e-9) as f32);
                let point = self.point(b, &mut near, &mut counts);
                cloud.points_m.push(point.unwrap_or([f32::NAN; 3]));
                if let Some(out) = &mut cloud.intensity {
                    out.push(b.intensity.unwrap_or(f32::NAN));
                }
            }
        }
        counts.beams = cloud.points_m.len();
        let downsampled = self
            .voxel_m
            .map(|size| voxel::downsample(&cloud.points_m, size));
        Some(Sweep {
            cloud,
            complete: span.complete,
            frame_sequences: rows.map(|i| self.scans.sequence(i)).collect(),
            scan_tilts_rad,
            scan_poses,
            counts,
            downsampled,
        })
    }

    /// The beams of sweep `span` that have a usable range (the filters' verdict), with their
    /// cells, angles and times; `None` if it has no scans.
    pub fn raw_beams(&self, span: &SweepSpan) -> Option<RawSweep> {
        let rows = self.rows(span);
        let width = self.scans.row(rows.clone().next()?).len();
        let mut beams = Vec::new();
        for (r, row) in rows.clone().enumerate() {
            for (j, b) in self.scans.row(row).into_iter().take(width).enumerate() {
                if let Beam::Range(range_m) = b.beam {
                    beams.push(RawBeam {
                        cell: r * width + j,
                        range_m,
                        angle_rad: b.angle_rad,
                        time_ns: b.time_ns,
                    });
                }
            }
        }
        Some(RawSweep {
            width,
            rows: rows.len(),
            beams,
        })
    }

    /// The rig-frame point of one beam, or why there is none.
    fn point(&self, beam: &RowBeam, near: &mut Near, counts: &mut BeamCounts) -> Option<[f32; 3]> {
        let range_m = match beam.beam {
            Beam::Range(r) => r,
            Beam::ErrorCode(_) | Beam::NoReturn => {
                counts.error_codes += 1;
                return None;
            }
            Beam::OutOfRange => {
                counts.out_of_range += 1;
                return None;
            }
            Beam::Veiling => {
                counts.veiling += 1;
                return None;
            }
        };
        let pose = match self.poses.at(beam.time_ns, self.mechanics, near) {
            Ok(pose) => pose,
            Err(NoTilt::OutsideRecord) => {
                counts.outside_servo_record += 1;
                return None;
            }
            Err(NoTilt::Unsettled) => {
                counts.servo_unsettled += 1;
                return None;
            }
        };
        if self
            .max_tilt_uncertainty_rad
            .is_some_and(|max| pose.uncertainty_rad > max)
        {
            counts.tilt_uncertain += 1;
            return None;
        }
        counts.points += 1;
        let p = pose.pose.point_m(range_m, beam.angle_rad);
        Some(p.map(|c| c as f32))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::filter::RangeFilter;
    use crate::frames::{RecordedScan, ScanHeader};
    use crate::options::SweepOptions;
    use crate::scans::ScipScans;
    use crate::tilt::{Poll, TiltRecord};
    use crate::timing::{ClockSource, ScanTimes};
    use scanrig_core::geometry::{LaserPose, StepAngles};
    use scanrig_urg::scip::Parameters;

    const MS: i64 = 1_000_000;

    /// The UBG-04LX-F01's geometry, as its PP reports it.
    fn parameters() -> Parameters {
        scanrig_sim::urg::Model::Ubg04lxF01.profile().parameters()
    }

    fn scan(sequence: u64, ranges: Vec<u32>, intensities: Option<Vec<u32>>) -> RecordedScan {
        RecordedScan {
            header: ScanHeader {
                sequence,
                ordinal: sequence as usize,
                device_ms: 0,
                received_ns: 0,
                first_step: 384,
                cluster: 1,
                values: ranges.len(),
            },
            ranges,
            intensities,
        }
    }

    #[test]
    fn every_beam_has_its_time_and_tilt() {
        let mechanics = ScannerMechanics {
            servo_lag_s: 0.0,
            ..ScannerMechanics::nominal()
        };
        // The command ramps 1500 → 1600 µs over 100 ms: 1 µs per ms.
        let polls = (0..=10)
            .map(|k| Poll {
                request_ns: 10 * k * MS - 10_000,
                stamp_ns: 10 * k * MS,
                position_quarter_us: 6000 + 40 * k as u16,
            })
            .collect();
        let options = SweepOptions::default();
        let record = TiltRecord::new(polls, mechanics, &options);
        let scans = vec![
            scan(7, vec![1000, 3, 2000], Some(vec![11, 12, 13])),
            scan(8, vec![1500, 1500, 1500], Some(vec![21, 22, 23])),
        ];
        let times = ScanTimes {
            step0_ns: vec![20 * MS, 45 * MS],
            period_ns: vec![25.6 * MS as f64; 2],
            period_s: 0.0256,
            train_residual_ns: vec![0.0; 2],
            clock: ClockSource::ReceiveTimes { delay_s: 0.0 },
        };
        let params = parameters();
        let scans = Scans::Scip(ScipScans {
            scans,
            times,
            angles: StepAngles {
                ares: 1024,
                afrt: 384,
            },
            filter: RangeFilter::new(&params, &options),
        });
        let poses = Poses::Tilt(record);
        let inputs = Inputs {
            scans: &scans,
            poses: &poses,
            mechanics: &mechanics,
            max_tilt_uncertainty_rad: None,
            voxel_m: Some(10.0),
        };
        let span = SweepSpan {
            index: 3,
            start_ns: 0,
            end_ns: Some(50 * MS),
            complete: true,
        };
        let sweep = inputs.build(&span).expect("two rows");
        let cloud = &sweep.cloud;
        assert_eq!(
            (cloud.index, cloud.rows(), cloud.width, cloud.first_step),
            (3, 2, 3, 384)
        );
        assert_eq!(sweep.frame_sequences, [7, 8]);
        // Step 384 fires 384/1024 of a 25.6 ms turn after step 0: 9.6 ms.
        assert_eq!(cloud.scan_stamps_ns, [29_600_000, 54_600_000]);
        assert_eq!(cloud.time_s[1], 25e-6);
        assert!((cloud.time_s[3] - 0.025).abs() < 1e-7);
        // Row 0, beam 0 (straight ahead) at 29.6 ms: pulse 1529.6 µs.
        let expected = LaserPose::new(&mechanics, mechanics.tilt_rad(1529.6)).point_m(1.0, 0.0);
        let got = cloud.point(0, 0).expect("a return");
        for (g, e) in got.iter().zip(expected) {
            assert!((f64::from(*g) - e).abs() < 1e-6, "{got:?} vs {expected:?}");
        }
        assert_eq!(cloud.point(0, 1), None, "error code 3");
        assert_eq!(
            cloud.intensity.as_deref(),
            Some(&[11.0, 12.0, 13.0, 21.0, 22.0, 23.0][..])
        );
        assert_eq!(
            sweep.counts,
            BeamCounts {
                beams: 6,
                points: 5,
                error_codes: 1,
                ..BeamCounts::default()
            }
        );
        assert_eq!(sweep.downsampled.map(|d| d.len()), Some(1));
    }
}
