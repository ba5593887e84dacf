//! The replay job: a recording and a calibration in, sweeps out.
//!
//! [`Replay::prepare`] does the sequential part once — decode `/urg/scip` and fit the clock
//! (or read the LaserScans), load the tilt record (servo, joint or `/tf`), split into
//! sweeps. [`Replay::build`] then turns
//! one sweep into points; it only reads the prepared data, so sweeps can be built in any
//! order, on any thread, one at a time (a sweep's cloud can be written and dropped before the
//! next is built) or all at once. [`reconstruct`] is prepare + build everything (on all cores
//! with [`SweepOptions::parallel`]).
//!
//! A long recording's scans outweigh everything else replay keeps (~100 kB per second
//! recorded), so [`Replay::prepare_streamed`] keeps of each SCIP scan only its
//! [`ScanHeader`] — its stamp and where its frame lies in `/urg/scip` — and
//! [`Replay::build_from`] decodes a sweep's frames again when the caller reads them a second
//! time ([`Replay::frames_to_read`] names them). Memory then holds the per-recording tables
//! (clock, servo record, scan headers) and the sweeps in flight, however long the recording.

use std::collections::BTreeMap;

use rayon::prelude::*;

use scanrig_core::clock;
use scanrig_core::contract::metadata;
use scanrig_core::geometry::StepAngles;
use scanrig_core::rig::{Calibration, ScannerMechanics};
use scanrig_log::msg::scanrig_msgs::{ClockSample, ScipFrame, ServoState, SweepEvent};
use scanrig_log::msg::sensor_msgs::{JointState, LaserScan};
use scanrig_log::msg::tf2_msgs::TfMessage;
use scanrig_log::{Filter, LogReader, MessageView};
use scanrig_urg::scip::Parameters;

use super::build::{BeamCounts, Inputs, RawSweep, Sweep};
use super::filter::RangeFilter;
use super::frames::{DecodedFrames, Keep, RecordedScan, ScanHeader, decode_again};
use super::options::{SplitSource, SweepOptions};
use super::params::parameters_from_metadata;
use super::pose::Poses;
use super::ros;
use super::scans::{Scans, ScipScans};
use super::source::{LaserSource, TiltSource};
use super::split::{self, SweepSpan};
use super::tilt::{Poll, TiltRecord};
use super::timing::{ClockSource, ScanTimes, scan_times};
use super::{Files, SweepError, topics};

/// Everything [`reconstruct`] found, and the sweeps.
#[derive(Debug, Clone)]
pub struct Reconstruction {
    /// In time order.
    pub sweeps: Vec<Sweep>,
    /// The sensor's PP geometry used (`None` for a LaserScan record, which has no PP).
    pub parameters: Option<Parameters>,
    /// The scan period measured from the scan stamps, s.
    pub period_s: f64,
    /// How each scan was placed on the host base (and how well).
    pub clock: ClockSource,
    /// Where the sweep boundaries came from: `Events` or `Reversals`.
    pub split: SplitSource,
    /// Frames in `/urg/scip`.
    pub frames: usize,
    /// Frames that did not decode (torn, garbled, bad checksum).
    pub frames_bad: usize,
    /// Scans decoded from the MD/MS/ME stream.
    pub scans_decoded: usize,
    /// Scans with another step range than the recording's main one, left out.
    pub scans_other_geometry: usize,
    /// Scans that are rows of some sweep.
    pub scans_used: usize,
    /// All sweeps' cells, by outcome.
    pub counts: BeamCounts,
}

/// A recording prepared for building sweeps; see the module docs.
pub struct Replay {
    parameters: Option<Parameters>,
    mechanics: ScannerMechanics,
    /// The recording's files, for messages.
    files: Files,
    scans: Scans,
    /// Whether `scans` hold their values ([`Self::prepare`]) or, from SCIP, only their
    /// headers ([`Self::prepare_streamed`]).
    keep: Keep,
    clock: ClockSource,
    period_s: f64,
    poses: Poses,
    spans: Vec<SweepSpan>,
    split: SplitSource,
    options: SweepOptions,
    frames: usize,
    frames_bad: usize,
    scans_decoded: usize,
    scans_other_geometry: usize,
}

impl Replay {
    /// Reads what every sweep needs from `reader`'s recording, from the sources
    /// [`SweepOptions::laser`] and [`SweepOptions::tilt`] name.
    pub fn prepare(
        reader: &LogReader,
        calibration: &Calibration,
        options: &SweepOptions,
    ) -> Result<Self, SweepError> {
        Self::prepare_within(reader, calibration, options, &Filter::default())
    }

    /// [`Self::prepare`] from the messages logged inside `span`'s times only (its topics are
    /// ignored): the clock is fitted and the sweeps found over that stretch.
    pub fn prepare_within(
        reader: &LogReader,
        calibration: &Calibration,
        options: &SweepOptions,
        span: &Filter,
    ) -> Result<Self, SweepError> {
        let keep = Keep::Values;
        Self::prepare_keeping(reader, calibration, options, span, keep, &[], &mut |_| {})
    }

    /// Like [`Self::prepare_within`], but keeps of each SCIP scan only its header: its sweep
    /// is built by [`Self::build_from`] from the frames [`Self::frames_to_read`] names. (A
    /// LaserScan record is kept whole: its messages are the scans.) The messages of
    /// `also_topics` inside `span` are handed to `observe` as the same pass reads them, in
    /// log-time order.
    pub fn prepare_streamed(
        reader: &LogReader,
        calibration: &Calibration,
        options: &SweepOptions,
        span: &Filter,
        also_topics: &[String],
        observe: &mut dyn FnMut(&MessageView),
    ) -> Result<Self, SweepError> {
        let keep = Keep::Headers;
        Self::prepare_keeping(
            reader,
            calibration,
            options,
            span,
            keep,
            also_topics,
            observe,
        )
    }

    fn prepare_keeping(
        reader: &LogReader,
        calibration: &Calibration,
        options: &SweepOptions,
        span: &Filter,
        keep: Keep,
        also_topics: &[String],
        observe: &mut dyn FnMut(&MessageView),
    ) -> Result<Self, SweepError> {
        let files = Files(reader.paths());
        calibration
            .scanner
            .validate()
            .map_err(|source| SweepError::Calibration(source.within("scanner")))?;
        let mechanics = calibration.scanner;
        let recorded = Recorded::read(reader, options, span, keep, also_topics, observe)?;
        let keep = match options.laser {
            LaserSource::Scip => keep,
            LaserSource::LaserScan { .. } => Keep::Values,
        };
        let laser = match &options.laser {
            LaserSource::Scip => scip_scans(recorded.scip, &recorded.clock, &files, options)?,
            LaserSource::LaserScan { topic } => {
                ros::laser_scans(recorded.laser_scans, &files, topic, options)?
            }
        };
        let poses = match &options.tilt {
            TiltSource::Servo => Poses::Tilt(TiltRecord::new(
                servo_polls(&recorded.servo, &files, options)?,
                mechanics,
                options,
            )),
            TiltSource::Joint { topic, joint } => Poses::Tilt(TiltRecord::from_joint(
                ros::joint_angles(&recorded.joints, &files, topic, joint)?,
                mechanics,
                options,
            )),
            TiltSource::Tf {
                fixed_frame,
                laser_frame,
            } => Poses::Tf(ros::tf_poses(
                &recorded.tf,
                &files,
                [fixed_frame, laser_frame],
                laser.scans.step0_ns(),
                options,
            )?),
        };
        let split = match options.split {
            SplitSource::Auto if recorded.sweeps.is_empty() => SplitSource::Reversals,
            SplitSource::Auto => SplitSource::Events,
            chosen => chosen,
        };
        let nod = poses.nod();
        let spans = match split {
            SplitSource::Reversals => split::from_reversals(&nod, options.reversal_hysteresis_rad),
            _ => split::from_events(&recorded.sweeps, &nod),
        };
        Ok(Self {
            parameters: laser.parameters,
            mechanics,
            files,
            scans: laser.scans,
            keep,
            clock: laser.clock,
            period_s: laser.period_s,
            poses,
            spans,
            split,
            options: options.clone(),
            frames: laser.frames,
            frames_bad: laser.frames_bad,
            scans_decoded: laser.scans_decoded,
            scans_other_geometry: laser.scans_other_geometry,
        })
    }

    /// The sweeps' spans, in time order; [`Self::build`] takes an index into them.
    pub fn spans(&self) -> &[SweepSpan] {
        &self.spans
    }

    /// The tilt record's samples, (host ns, value) in time order: the polled pulses (µs) of
    /// a servo record, a joint's angles as the pulses the calibration's gain turns into them
    /// (`TiltRecord::from_joint`), or the nod angle of a `/tf` record (rad).
    pub fn tilt_samples(&self) -> impl Iterator<Item = (i64, f64)> + '_ {
        self.poses.samples().into_iter()
    }

    /// Every scan's reference stamp (step 0, or a LaserScan's first ray) and what the
    /// scan-train fit moved it by (s; 0 for LaserScan stamps, taken as they are), in time
    /// order.
    pub fn scan_clock_residuals(&self) -> Box<dyn Iterator<Item = (i64, f64)> + '_> {
        match &self.scans {
            Scans::Scip(s) => Box::new(
                s.times
                    .step0_ns
                    .iter()
                    .zip(&s.times.train_residual_ns)
                    .map(|(&t, &r)| (t, r * 1e-9)),
            ),
            Scans::Ros(s) => Box::new(s.stamps_ns.iter().map(|&t| (t, 0.0))),
        }
    }

    /// The sensor's parameters (PP) the scans were decoded with; `None` for LaserScans.
    pub fn parameters(&self) -> Option<&Parameters> {
        self.parameters.as_ref()
    }

    /// The measured scan period, s.
    pub fn period_s(&self) -> f64 {
        self.period_s
    }

    /// How the scans were stamped.
    pub fn clock(&self) -> ClockSource {
        self.clock
    }

    /// Builds sweep `index` (of [`Self::spans`]); `None` if out of range, without scans, or
    /// when the scans' values were not kept ([`Self::prepare_streamed`]: use
    /// [`Self::build_from`]). Takes `&self` only: call it from as many threads as you like.
    pub fn build(&self, index: usize) -> Option<Sweep> {
        match self.keep {
            Keep::Values => self.inputs(&self.scans).build(self.spans.get(index)?),
            Keep::Headers => None,
        }
    }

    /// The places in `/urg/scip` (in log-time order, counting every message of the topic
    /// from 0) of the frames sweep `index`'s rows came from, in row order: what
    /// [`Self::build_from`] takes. Empty when the scans' values were kept.
    pub fn frames_to_read(&self, index: usize) -> Vec<usize> {
        match (&self.scans, self.keep, self.spans.get(index)) {
            (Scans::Scip(s), Keep::Headers, Some(span)) => s.scans
                [self.inputs(&self.scans).rows(span)]
            .iter()
            .map(|scan| scan.header.ordinal)
            .collect(),
            _ => Vec::new(),
        }
    }

    /// Builds sweep `index` from `frames`, the `/urg/scip` frames [`Self::frames_to_read`]
    /// named, in that order (ignored when the scans' values were kept: [`Self::build`]).
    /// `Ok(None)` as for [`Self::build`]; an error when a frame is not the scan it was when
    /// the recording was prepared.
    pub fn build_from(
        &self,
        index: usize,
        frames: &[ScipFrame],
    ) -> Result<Option<Sweep>, SweepError> {
        let (Scans::Scip(all), Keep::Headers, Some(span)) =
            (&self.scans, self.keep, self.spans.get(index))
        else {
            return Ok(self.build(index));
        };
        let rows = self.inputs(&self.scans).rows(span);
        let headers = &all.scans[rows.clone()];
        let changed = |header: &ScanHeader| SweepError::ScanChanged {
            files: self.files.clone(),
            ordinal: header.ordinal,
            sequence: header.sequence,
        };
        if let Some(missing) = headers.get(frames.len()) {
            return Err(changed(&missing.header));
        }
        let scans = headers
            .iter()
            .zip(frames)
            .map(|(scan, frame)| {
                decode_again(frame, &scan.header).ok_or_else(|| changed(&scan.header))
            })
            .collect::<Result<Vec<_>, _>>()?;
        let times = &all.times;
        let sweep_scans = Scans::Scip(ScipScans {
            scans,
            times: ScanTimes {
                step0_ns: times.step0_ns[rows.clone()].to_vec(),
                period_ns: times.period_ns[rows.clone()].to_vec(),
                train_residual_ns: times.train_residual_ns[rows].to_vec(),
                ..*times
            },
            angles: all.angles,
            filter: all.filter,
        });
        Ok(self.inputs(&sweep_scans).build(span))
    }

    /// The beams of sweep `index` with a usable range, before the servo model (see
    /// [`RawBeam`](super::RawBeam)): for re-mapping them through other mechanics without replaying again.
    pub fn raw_beams(&self, index: usize) -> Option<RawSweep> {
        match self.keep {
            Keep::Values => self.inputs(&self.scans).raw_beams(self.spans.get(index)?),
            Keep::Headers => None,
        }
    }

    fn inputs<'a>(&'a self, scans: &'a Scans) -> Inputs<'a> {
        Inputs {
            scans,
            poses: &self.poses,
            mechanics: &self.mechanics,
            max_tilt_uncertainty_rad: self.options.max_tilt_uncertainty_rad,
            voxel_m: self.options.voxel_m,
        }
    }

    /// Builds every sweep (on all cores with [`SweepOptions::parallel`]) and reports.
    pub fn build_all(&self) -> Reconstruction {
        let sweeps: Vec<Sweep> = if self.options.parallel {
            (0..self.spans.len())
                .into_par_iter()
                .filter_map(|i| self.build(i))
                .collect()
        } else {
            (0..self.spans.len())
                .filter_map(|i| self.build(i))
                .collect()
        };
        let mut counts = BeamCounts::default();
        for sweep in &sweeps {
            counts += sweep.counts;
        }
        Reconstruction {
            scans_used: sweeps.iter().map(|s| s.cloud.rows()).sum(),
            sweeps,
            parameters: self.parameters.clone(),
            period_s: self.period_s,
            clock: self.clock,
            split: self.split,
            frames: self.frames,
            frames_bad: self.frames_bad,
            scans_decoded: self.scans_decoded,
            scans_other_geometry: self.scans_other_geometry,
            counts,
        }
    }
}

/// Replays `reader`'s recording through `calibration` into sweeps: [`Replay::prepare`] then
/// [`Replay::build_all`].
pub fn reconstruct(
    reader: &LogReader,
    calibration: &Calibration,
    options: &SweepOptions,
) -> Result<Reconstruction, SweepError> {
    Ok(Replay::prepare(reader, calibration, options)?.build_all())
}

/// A recorded TM1 exchange as the clock estimators take it.
pub fn clock_sample(msg: &ClockSample) -> clock::ClockSample {
    clock::ClockSample {
        host_send_ns: msg.send_time.as_nanos(),
        host_recv_ns: msg.receive_time.as_nanos(),
        device_ms: msg.device_ms,
    }
}

/// The messages of the topics replay reads, in log-time order, from one pass over the
/// recording (each chunk decompressed once).
#[derive(Default)]
struct Recorded {
    scip: DecodedFrames,
    clock: Vec<ClockSample>,
    servo: Vec<ServoState>,
    sweeps: Vec<SweepEvent>,
    laser_scans: Vec<LaserScan>,
    joints: Vec<ros::Logged<JointState>>,
    tf: Vec<(bool, TfMessage)>,
}

impl Recorded {
    /// One pass over the messages logged inside `span`'s times; `/urg/scip` is decoded as
    /// it streams by (keeping the scans' values or only their headers), and `also_topics`
    /// go to `observe`.
    fn read(
        reader: &LogReader,
        options: &SweepOptions,
        span: &Filter,
        keep: Keep,
        also_topics: &[String],
        observe: &mut dyn FnMut(&MessageView),
    ) -> Result<Self, SweepError> {
        let mut recorded = Recorded::default();
        let mut wanted = vec![topics::SWEEP.to_owned()];
        wanted.extend(also_topics.iter().cloned());
        match &options.laser {
            LaserSource::Scip => wanted.extend([topics::SCIP.into(), topics::CLOCK.into()]),
            LaserSource::LaserScan { topic } => wanted.push(topic.clone()),
        }
        match &options.tilt {
            TiltSource::Servo => wanted.push(topics::SERVO_STATE.into()),
            TiltSource::Joint { topic, .. } => wanted.push(topic.clone()),
            TiltSource::Tf { .. } => wanted.extend([ros::TF.into(), ros::TF_STATIC.into()]),
        }
        let laser_topic = match &options.laser {
            LaserSource::LaserScan { topic } => Some(topic.as_str()),
            LaserSource::Scip => None,
        };
        let joint_topic = match &options.tilt {
            TiltSource::Joint { topic, .. } => Some(topic.as_str()),
            _ => None,
        };
        let tf = matches!(options.tilt, TiltSource::Tf { .. });
        let filter = Filter {
            start_ns: span.start_ns,
            end_ns: span.end_ns,
            ..Filter::topics(wanted)
        };
        let mut cursor = reader.cursor(&filter);
        while let Some(message) = cursor.next() {
            let message = message?;
            let topic = message.topic();
            if also_topics.iter().any(|t| t == topic) {
                observe(&message);
            }
            if Some(topic) == laser_topic {
                recorded.laser_scans.push(message.decode()?);
            } else if Some(topic) == joint_topic {
                recorded.joints.push(ros::Logged::decode(&message)?);
            } else if tf && (topic == ros::TF || topic == ros::TF_STATIC) {
                recorded
                    .tf
                    .push((topic == ros::TF_STATIC, message.decode()?));
            } else {
                match topic {
                    topics::SCIP => recorded.scip.push(&message.decode()?, keep),
                    topics::CLOCK => recorded.clock.push(message.decode()?),
                    topics::SERVO_STATE => recorded.servo.push(message.decode()?),
                    topics::SWEEP => recorded.sweeps.push(message.decode()?),
                    _ => {}
                }
            }
        }
        Ok(recorded)
    }
}

/// The laser's record, ready for building: its scans and what replay learnt of them.
pub(crate) struct LaserRecord {
    pub scans: Scans,
    pub parameters: Option<Parameters>,
    pub clock: ClockSource,
    pub period_s: f64,
    pub frames: usize,
    pub frames_bad: usize,
    pub scans_decoded: usize,
    pub scans_other_geometry: usize,
}

/// `/urg/scip` decoded again and stamped through the offline clock.
fn scip_scans(
    decoded: DecodedFrames,
    clock: &[ClockSample],
    files: &Files,
    options: &SweepOptions,
) -> Result<LaserRecord, SweepError> {
    if decoded.frames == 0 {
        return Err(SweepError::NoScipFrames {
            files: files.clone(),
        });
    }
    if let Some((sequence, reason)) = &decoded.first_bad {
        tracing::warn!(
            "{files}: {} of {} {} frames do not decode; the first, sequence {sequence}: {reason}",
            decoded.bad,
            decoded.frames,
            topics::SCIP
        );
    }
    if decoded.scans.is_empty() {
        return Err(SweepError::NoScans {
            files: files.clone(),
            frames: decoded.frames,
            bad: decoded.bad,
        });
    }
    let parameters = match decoded.parameters {
        Some(p) => p,
        None => parameters_from_files(files)?,
    };
    let scans_decoded = decoded.scans.len();
    let scans = main_geometry(decoded.scans);
    let scans_other_geometry = scans_decoded - scans.len();

    let samples: Vec<clock::ClockSample> = clock.iter().map(clock_sample).collect();
    let headers: Vec<ScanHeader> = scans.iter().map(|s| s.header).collect();
    let times = scan_times(
        &headers,
        &samples,
        &parameters,
        &options.clock,
        options.fallback_delay_s,
        options.scan_train_half_window,
    )
    .map_err(|source| SweepError::Clock {
        files: files.clone(),
        source,
    })?;
    if let ClockSource::ReceiveTimes { delay_s } = times.clock {
        tracing::warn!(
            "{files}: no TM1 samples on {}: scans stamped at their receive time minus {:.1} ms",
            topics::CLOCK,
            delay_s * 1e3
        );
    }
    let (scans, times) = sorted_by_time(scans, times);
    Ok(LaserRecord {
        clock: times.clock,
        period_s: times.period_s,
        scans: Scans::Scip(ScipScans {
            scans,
            times,
            angles: StepAngles {
                ares: parameters.ares,
                afrt: parameters.afrt,
            },
            filter: RangeFilter::new(&parameters, options),
        }),
        parameters: Some(parameters),
        frames: decoded.frames,
        frames_bad: decoded.bad,
        scans_decoded,
        scans_other_geometry,
    })
}

/// PP from the `scanrig.urg` metadata of the recording's files.
fn parameters_from_files(files: &Files) -> Result<Parameters, SweepError> {
    for path in &files.0 {
        let info = scanrig_log::info(path)?;
        for record in info.metadata.iter().filter(|m| m.name == metadata::URG) {
            let entries: &BTreeMap<String, String> = &record.entries;
            match parameters_from_metadata(entries) {
                Ok(Some(p)) => return Ok(p),
                Ok(None) => {}
                Err(source) => {
                    return Err(SweepError::BadParameters {
                        path: path.clone(),
                        source,
                    });
                }
            }
        }
    }
    Err(SweepError::NoParameters {
        files: files.clone(),
    })
}

/// The scans of the most common step range (a recorder that changed its command mid-way
/// leaves a few of another shape, which cannot share the sweep's grid).
fn main_geometry(scans: Vec<RecordedScan>) -> Vec<RecordedScan> {
    let shape = |s: &RecordedScan| s.header.shape();
    let mut tally: BTreeMap<(u32, u32, usize), usize> = BTreeMap::new();
    for s in &scans {
        *tally.entry(shape(s)).or_default() += 1;
    }
    let Some(main) = tally.into_iter().max_by_key(|&(_, n)| n).map(|(k, _)| k) else {
        return scans;
    };
    scans.into_iter().filter(|s| shape(s) == main).collect()
}

/// Scans and their times reordered by step-0 time (a clock reset can put a later epoch's
/// scans out of order).
fn sorted_by_time(scans: Vec<RecordedScan>, times: ScanTimes) -> (Vec<RecordedScan>, ScanTimes) {
    let mut order: Vec<usize> = (0..scans.len()).collect();
    order.sort_by_key(|&i| times.step0_ns[i]);
    let mut slots: Vec<Option<RecordedScan>> = scans.into_iter().map(Some).collect();
    let scans = order.iter().filter_map(|&i| slots[i].take()).collect();
    let times = ScanTimes {
        step0_ns: order.iter().map(|&i| times.step0_ns[i]).collect(),
        period_ns: order.iter().map(|&i| times.period_ns[i]).collect(),
        train_residual_ns: order.iter().map(|&i| times.train_residual_ns[i]).collect(),
        ..times
    };
    (scans, times)
}

/// The tilt servo's polls from `/servo/state`.
fn servo_polls(
    states: &[ServoState],
    files: &Files,
    options: &SweepOptions,
) -> Result<Vec<Poll>, SweepError> {
    let channels: std::collections::BTreeSet<u8> = states.iter().map(|s| s.channel).collect();
    let channel = match (options.servo_channel, channels.len()) {
        (Some(c), _) => c,
        (None, 0) => {
            return Err(SweepError::NoServoRecord {
                files: files.clone(),
                channel: None,
            });
        }
        (None, 1) => channels.first().copied().unwrap_or_default(),
        (None, _) => {
            return Err(SweepError::AmbiguousServoChannel {
                files: files.clone(),
                channels: channels.into_iter().collect(),
            });
        }
    };
    let polls: Vec<Poll> = states
        .iter()
        .filter(|s| s.channel == channel)
        .map(|s| Poll {
            request_ns: s.request_time.as_nanos(),
            stamp_ns: s.header.stamp.as_nanos(),
            position_quarter_us: s.position_quarter_us,
        })
        .collect();
    if polls.is_empty() {
        return Err(SweepError::NoServoRecord {
            files: files.clone(),
            channel: Some(channel),
        });
    }
    Ok(polls)
}
