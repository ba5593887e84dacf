//! `scanrig process`: a raw recording and a calibration into the processed outputs.
//!
//! The raw files are only read. The steps:
//!
//! 1. Hash the inputs and the calibration ([`provenance`]) — the processed file names both.
//! 2. Prepare the replay ([`scanrig_sweep::Replay::prepare_streamed`]) in one pass: the
//!    clock, the servo record, the sweep spans, each scan's header and each camera frame's
//!    instant ([`frames`]), but no scan's values and no image (the instants come from the
//!    files' image-stamps records where they agree with the files, else from the images'
//!    headers); keep the spans inside `--start`/`--end` and choose each sweep's frames.
//! 3. Read the recording a second time ([`stream`]), three stages joined by bounded queues:
//!    the reader gathers each sweep's `/urg/scip` frames and camera frames (its chunks
//!    decompressed ahead of it on a thread of the reader's); each sweep is rebuilt, fused and
//!    encoded as a task of its own on rayon's pool as soon as it is gathered, the task also
//!    writing the sweep's own files (PLY, PCD, depth PNG); the writer writes the encoded
//!    messages into `processed.mcap` in order ([`outputs`]) and drops them. At most a few
//!    sweeps are in memory at a time, however long the recording.
//! 4. Finish the files and report what was made and how fast.
//!
//! `--start` and `--end` are seconds after the recording's first scan; a sweep is kept when
//! its first ray lies in `[start, end)`. With either, only the stretch they need is read
//! ([`window`]).

pub mod frames;
pub mod outputs;
pub mod provenance;
pub mod stages;
pub mod stream;
pub mod window;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use rayon::iter::{ParallelBridge as _, ParallelIterator as _};

use super::images::image_topics;
use super::intrinsics::{IntrinsicsError, IntrinsicsSource};
use super::progress::Progress;
use crate::export::stored_colours;
use crate::fuse::{self, ColourCounts, FuseOptions, Projector, Rectifier, TimedFrame};
use scanrig_core::digest::sha256_hex;
use scanrig_core::rig::{Calibration, PartialCalibration};
use scanrig_devices::camera::rgb::RecordedImage;
use scanrig_log::LogReader;
use scanrig_sweep::{BeamCounts, ClockSource, Replay, Sweep, SweepOptions};
use stages::{Stage, StageClocks};
use stream::{Gatherer, SweepInput, SweepNeeds};

pub use outputs::{EncodedSweep, OutputPaths, PROCESSED_FILE, ProcessedSweep, SweepEncoder};
pub use provenance::{HashedFile, INTRINSICS_KEY, ProcessParameters, Provenance, TOOL_VERSION};
pub use stages::StageSeconds;

/// A sweep is coloured only from frames within this time of it: a still rig barely changes
/// in a second, while a frame from minutes away (the camera stalled) could show anything.
pub const DEFAULT_MAX_FRAME_GAP_NS: u64 = 1_000_000_000;

/// What to process and how.
#[derive(Debug, Clone)]
pub struct ProcessOptions {
    /// The parts of one recording.
    pub inputs: Vec<PathBuf>,
    pub calibration: PathBuf,
    pub output_dir: PathBuf,
    /// Seconds after the first scan.
    pub start_s: Option<f64>,
    pub end_s: Option<f64>,
    pub pcd: bool,
    pub depth_png: bool,
    /// A live viewer besides `scan.rrd`.
    #[cfg(feature = "rerun")]
    pub live: Option<crate::export::RerunTarget>,
    /// The image topic to colour from (`sensor_msgs/Image` or `CompressedImage`); `None`:
    /// scanrig's `/camera/image_raw` and `/camera/image_raw/compressed`.
    pub camera_topic: Option<String>,
    /// Also the laser and tilt sources ([`SweepOptions::laser`], [`SweepOptions::tilt`]).
    pub sweep: SweepOptions,
    pub fuse: FuseOptions,
}

impl ProcessOptions {
    /// Defaults for everything but the files.
    pub fn new(inputs: Vec<PathBuf>, calibration: PathBuf, output_dir: PathBuf) -> Self {
        ProcessOptions {
            inputs,
            calibration,
            output_dir,
            start_s: None,
            end_s: None,
            pcd: false,
            depth_png: false,
            #[cfg(feature = "rerun")]
            live: None,
            camera_topic: None,
            sweep: SweepOptions::default(),
            fuse: FuseOptions {
                max_frame_gap_ns: Some(DEFAULT_MAX_FRAME_GAP_NS),
                ..FuseOptions::default()
            },
        }
    }
}

impl ProcessOptions {
    /// The settings that shape the outputs, as the provenance records them.
    pub fn parameters(&self) -> ProcessParameters {
        ProcessParameters {
            laser: self.sweep.laser.to_string(),
            tilt: self.sweep.tilt.to_string(),
            camera: self.camera_topic.clone(),
            start_s: self.start_s,
            end_s: self.end_s,
            pcd: self.pcd,
            depth_png: self.depth_png,
            sweep: self.sweep.clone(),
            fuse: self.fuse,
        }
    }
}

/// What `process` made.
#[derive(Debug, Clone, serde::Serialize)]
pub struct ProcessReport {
    pub outputs: OutputPaths,
    pub sweeps: usize,
    /// Returns written (cells with a point).
    pub points: usize,
    /// Returns that took a colour from the camera, and why the others did not.
    pub colour: ColourCounts,
    /// Why cells are empty, over all sweeps.
    pub counts: BeamCounts,
    /// Camera frames used (one per sweep that had one).
    pub frames_used: usize,
    pub period_s: f64,
    pub clock: ClockSource,
    pub projection: String,
    /// Where the camera intrinsics came from: the calibration file, or (when it has no
    /// `[camera]`) the recording's CameraInfo.
    pub intrinsics: IntrinsicsSource,
    pub calibration_sha256: String,
    /// Host-base ns of the recording's first scan: time 0 of `--start` / `--end`.
    pub first_scan_ns: i64,
    /// Bytes of raw input read.
    pub input_bytes: u64,
    /// Wall time of the whole job, s.
    pub elapsed_s: f64,
    /// Where that time went, stage by stage.
    pub stages: StageSeconds,
}

impl ProcessReport {
    /// The fraction of returns that were coloured.
    pub fn coloured_fraction(&self) -> f64 {
        self.colour.coloured as f64 / self.points.max(1) as f64
    }

    /// Returns written per second of wall time.
    pub fn points_per_s(&self) -> f64 {
        self.points as f64 / self.elapsed_s.max(1e-9)
    }
}

/// Why processing failed. Every variant names the file or the setting at fault.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ProcessError {
    #[error("{}: {source}", path.display())]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error(transparent)]
    Log(#[from] scanrig_log::LogError),
    #[error(transparent)]
    Sweep(#[from] scanrig_sweep::SweepError),
    #[error("{0}")]
    Calibration(#[from] scanrig_core::rig::Error),
    #[error(transparent)]
    Intrinsics(#[from] IntrinsicsError),
    #[error(transparent)]
    Export(#[from] crate::export::ExportError),
    #[error(
        "{}: exists; process never overwrites results — choose another output folder or remove it",
        path.display()
    )]
    OutputExists { path: PathBuf },
    #[error("{}: is an input; the raw recording is never written", path.display())]
    OutputIsInput { path: PathBuf },
    #[error(
        "{range}: no sweep starts in that range (the recording's sweeps start between {first_s:.1} s and {last_s:.1} s)",
        range = time_range(*start_s, *end_s)
    )]
    NoSweepsInRange {
        start_s: Option<f64>,
        end_s: Option<f64>,
        first_s: f64,
        last_s: f64,
    },
    #[error("{files}: no sweep in the recording", files = scanrig_sweep::Files(.0.clone()))]
    NoSweeps(Vec<PathBuf>),
    #[error("camera frame stamped {stamp_ns} ns on {topic}: {source}")]
    Frame {
        topic: &'static str,
        stamp_ns: i64,
        source: scanrig_devices::camera::encode::EncodeError,
    },
    #[error("sweep {sweep}: {source}")]
    Fuse {
        sweep: u32,
        source: crate::fuse::FuseError,
    },
    #[error("{topic}: cannot encode a message: {source}")]
    Encode {
        topic: &'static str,
        source: scanrig_log::msg::CdrError,
    },
    #[error("the calibration's camera: {0}")]
    Camera(crate::fuse::FuseError),
    #[error(
        "{files}: no sensor_msgs/msg/Image or CompressedImage messages on {topic} (--camera)",
        files = scanrig_sweep::Files(.files.clone())
    )]
    NoCameraFrames { files: Vec<PathBuf>, topic: String },
    #[error(transparent)]
    Image(#[from] crate::jobs::images::ImageTopicError),
    #[error(
        "{files}: {what}: the files changed while being processed",
        files = scanrig_sweep::Files(.files.clone())
    )]
    RecordingChanged { files: Vec<PathBuf>, what: String },
}

/// Runs the job; see the module docs. `progress` counts the sweeps as they are written.
pub fn process(
    options: &ProcessOptions,
    progress: &dyn Progress,
) -> Result<ProcessReport, ProcessError> {
    let started = Instant::now();
    let paths = OutputPaths::new(&options.output_dir, options.pcd, options.depth_png);
    refuse_inputs_as_outputs(&options.inputs, &paths)?;
    // Read once: what is parsed is what is hashed and embedded in the output.
    let calibration_bytes = scanrig_log::source::read_all(&options.calibration)?;
    let file_calibration =
        PartialCalibration::from_file_bytes(&options.calibration, &calibration_bytes)?;
    let calibration_sha256 = sha256_hex(&calibration_bytes);
    let (calibration, intrinsics) = super::intrinsics::resolve(
        file_calibration,
        &options.calibration,
        &options.inputs,
        options.camera_topic.as_deref(),
    )?;
    if intrinsics != IntrinsicsSource::CalibrationFile {
        progress.status(&format!(
            "{}: no [camera]: camera intrinsics from {intrinsics}",
            options.calibration.display()
        ));
    }
    let clocks = StageClocks::default();
    let hashing = Hashing::start(&options.inputs);
    let prepared = clocks.time(Stage::FirstPass, || {
        LogReader::open(&options.inputs)
            .map_err(ProcessError::from)
            .and_then(|reader| prepare(&reader, &calibration, options))
    })?;
    let (first_scan_ns, selected) = select_spans(&prepared, options)?;
    let Prepared {
        replay,
        instants,
        span,
        ..
    } = prepared;

    options.fuse.validate().map_err(ProcessError::Camera)?;
    let projector = Projector::from_calibration(&calibration);
    let rectifier = match &projector {
        Projector::Camera(camera) => {
            Some(Rectifier::new(&camera.model).map_err(ProcessError::Camera)?)
        }
        Projector::Paper { .. } => None,
    };
    let projection = projector.describe();
    std::fs::create_dir_all(&options.output_dir).map_err(io(&options.output_dir))?;
    let outputs = outputs::Outputs::create(
        paths,
        &calibration,
        &calibration_bytes,
        projector.rectified_model(),
        #[cfg(feature = "rerun")]
        options.live.clone(),
    )?;

    let spans: Vec<_> = selected.iter().map(|&i| replay.spans()[i]).collect();
    let chosen = frames::select(
        &instants.at_ns,
        &spans,
        options.fuse.frame_policy,
        options.fuse.max_frame_gap_ns,
    );
    let needs: Vec<SweepNeeds> = selected
        .iter()
        .zip(chosen)
        .map(|(&span, images)| SweepNeeds {
            span,
            scip: replay.frames_to_read(span),
            images: images
                .into_iter()
                .map(|i| (instants.keys[i], instants.at_ns[i]))
                .collect(),
        })
        .collect();
    drop(instants);
    let fusing = Fusing {
        projector: &projector,
        rectifier: rectifier.as_ref(),
        options: &options.fuse,
        encoder: outputs.encoder(),
    };

    progress.start(selected.len() as u64);
    let writing = Writing {
        outputs,
        camera_from_rig: calibration.camera_from_rig,
        progress,
    };
    let reading = Reading {
        inputs: &options.inputs,
        needs: &needs,
        camera: &calibration.camera,
        image_topics: image_topics(options.camera_topic.as_deref())
            .into_iter()
            .map(Into::into)
            .collect(),
        span,
    };
    let (outputs, totals) = writing.build_and_write(&reading, &replay, &fusing, &clocks)?;
    let Totals {
        sweeps,
        points,
        colour,
        counts: report_counts,
        frames_used,
    } = totals;
    progress.finish();
    let tilts: Vec<(i64, f64)> = replay.tilt_samples().collect();
    let residuals: Vec<(i64, f64)> = replay.scan_clock_residuals().collect();
    let provenance = Provenance {
        inputs: hashing.finish(&clocks)?,
        calibration: options.calibration.clone(),
        calibration_sha256: calibration_sha256.clone(),
        parameters: options.parameters().with_intrinsics(&intrinsics),
        projection: projection.clone(),
    };
    let outputs = clocks.time(Stage::Write, || {
        outputs.write_series(&tilts, &residuals)?;
        outputs.finish(&provenance)
    })?;
    Ok(ProcessReport {
        outputs,
        sweeps,
        points,
        colour,
        counts: report_counts,
        frames_used,
        period_s: replay.period_s(),
        clock: replay.clock(),
        projection,
        intrinsics,
        calibration_sha256,
        first_scan_ns,
        input_bytes: provenance.inputs.iter().map(|f| f.bytes).sum(),
        elapsed_s: started.elapsed().as_secs_f64(),
        stages: clocks.seconds(),
    })
}

/// An I/O error on `path`, for `map_err`.
fn io(path: &Path) -> impl FnOnce(std::io::Error) -> ProcessError {
    let path = path.to_path_buf();
    move |source| ProcessError::Io { path, source }
}

/// The replay, where the recording's first scan lies on its clock, and the camera frames'
/// instants ([`frames::FrameIndex`]).
struct Prepared {
    replay: Replay,
    /// Host-base ns of the first scan: time 0 of `--start` / `--end`.
    first_scan_ns: Option<i64>,
    instants: frames::FrameInstants,
    /// The log times read ([`window`]); the second pass reads the same.
    span: scanrig_log::Filter,
}

/// The inputs' SHA-256s, computed on a thread of their own beside the whole job (hashing
/// 200 MB costs about as much as reading it); only the provenance, written last, waits for
/// them. A job that fails earlier leaves the thread to finish on its own.
struct Hashing(std::thread::JoinHandle<(Result<Vec<HashedFile>, scanrig_log::LogError>, Duration)>);

impl Hashing {
    fn start(inputs: &[PathBuf]) -> Self {
        let inputs = inputs.to_vec();
        Hashing(std::thread::spawn(move || {
            let started = Instant::now();
            (HashedFile::recordings(&inputs), started.elapsed())
        }))
    }

    /// The hashes, their time counted to [`Stage::Hash`]; a panic there goes on up.
    fn finish(self, clocks: &StageClocks) -> Result<Vec<HashedFile>, ProcessError> {
        let (hashed, took) = self
            .0
            .join()
            .unwrap_or_else(|panic| std::panic::resume_unwind(panic));
        clocks.add(Stage::Hash, took);
        Ok(hashed?)
    }
}

/// Where the second pass reads from and what it gathers ([`stream`]).
struct Reading<'a> {
    inputs: &'a [PathBuf],
    /// The log times the first pass read: messages are found by their place inside them.
    span: scanrig_log::Filter,
    needs: &'a [SweepNeeds],
    camera: &'a scanrig_core::rig::CameraModel,
    image_topics: Vec<String>,
}

impl Reading<'_> {
    /// Reads the recording again (opened anew: a reader belongs to one thread) and hands
    /// each sweep's messages to `send`, in order; its time but `send`'s counts to
    /// [`Stage::Read`].
    fn run(
        &self,
        mut send: impl FnMut(SweepInput) -> bool,
        clocks: &StageClocks,
    ) -> Result<(), ProcessError> {
        let started = Instant::now();
        let mut waited = std::time::Duration::ZERO;
        let reader = LogReader::open(self.inputs)?;
        let read = Gatherer::new(self.needs, self.camera, self.image_topics.clone()).run(
            &reader,
            &self.span,
            |input| {
                let sending = Instant::now();
                let sent = send(input);
                waited += sending.elapsed();
                sent
            },
        );
        clocks.add(Stage::Read, started.elapsed().saturating_sub(waited));
        read
    }
}

/// The replay of the whole recording, or of the stretch `--start` / `--end` need. A window's
/// replay starts later than the recording, so its time 0 is the first scan's log time moved
/// by the window's first scan's stamp − log time (the same within the clock's drift).
fn prepare(
    reader: &LogReader,
    calibration: &Calibration,
    options: &ProcessOptions,
) -> Result<Prepared, ProcessError> {
    let window = window::window(reader, options.start_s, options.end_s)?;
    let span = window
        .as_ref()
        .map_or_else(scanrig_log::Filter::default, |w| w.filter.clone());
    let topic = options.camera_topic.as_deref();
    let mut index = frames::FrameIndex::new(&calibration.camera);
    let image_topics: Vec<String> = image_topics(topic).into_iter().map(Into::into).collect();
    // The images' stamps from the files' records where they have them: then this pass reads
    // no image chunk at all.
    let recorded_stamps = reader.image_stamps(&image_topics, &span)?;
    let read_images: &[String] = match &recorded_stamps {
        Some(stamps) => {
            for &(log_ns, stamp_ns) in stamps {
                index.note(log_ns, stamp_ns);
            }
            &[]
        }
        None => &image_topics,
    };
    let replay = Replay::prepare_streamed(
        reader,
        calibration,
        &options.sweep,
        &span,
        read_images,
        &mut |message| index.observe(message),
    )?;
    let instants = index.finish(reader, topic)?;
    let first_stamp = replay.scan_clock_residuals().next().map(|(t, _)| t);
    let first_scan_ns = match window {
        None => first_stamp,
        Some(window) => first_stamp.map(|stamp| {
            stamp - window.first_scan_inside_log_ns as i64 + window.first_scan_log_ns as i64
        }),
    };
    Ok(Prepared {
        replay,
        first_scan_ns,
        instants,
        span,
    })
}

/// Where the built sweeps go.
struct Writing<'a> {
    outputs: outputs::Outputs,
    camera_from_rig: scanrig_core::rig::RigToCamera,
    progress: &'a dyn Progress,
}

/// One sweep rebuilt, fused and encoded, or `None` when its span held no sweep.
type Built = Result<Option<(ProcessedSweep, EncodedSweep, ColourCounts)>, ProcessError>;

impl Writing<'_> {
    /// The stages of the second pass, joined by bounded queues: `reading` gathers each
    /// sweep's messages on a thread of its own; each of rayon's workers (the caller's pool)
    /// takes the next sweep as soon as it is free, rebuilds, fuses and encodes it and writes
    /// its own files; the writer (MCAP chunks, rerun) takes them as they are done and writes
    /// them in order. A sweep is taken only when one of `in_flight` places is free, and the writer
    /// frees a place per sweep written, so at most that many sweeps are being built or wait to
    /// be written, and as many wait to be built; no stage waits for a batch to fill.
    fn build_and_write(
        self,
        reading: &Reading,
        replay: &Replay,
        fusing: &Fusing,
        clocks: &StageClocks,
    ) -> Result<(outputs::Outputs, Totals), ProcessError> {
        // Every worker busy, and one more sweep done while the writer writes another.
        let in_flight = 2 * rayon::current_num_threads().max(1) + 1;
        let (input_sender, input_receiver) = crossbeam_channel::bounded::<SweepInput>(in_flight);
        let (built_sender, built_receiver) =
            crossbeam_channel::bounded::<(usize, Built)>(in_flight);
        let (free_sender, free_receiver) = crossbeam_channel::bounded::<()>(in_flight);
        for _ in 0..in_flight {
            let _ = free_sender.send(()); // cannot fail: the queue has room and a receiver
        }
        let Writing {
            mut outputs,
            camera_from_rig,
            progress,
        } = self;
        std::thread::scope(|scope| {
            let reader =
                scope.spawn(move || reading.run(|input| input_sender.send(input).is_ok(), clocks));
            let writer = scope.spawn(move || -> Result<_, ProcessError> {
                let mut totals = Totals::default();
                let mut done: BTreeMap<usize, Built> = BTreeMap::new();
                let mut next = 0;
                for (place, built) in built_receiver {
                    done.insert(place, built);
                    while let Some(built) = done.remove(&next) {
                        next += 1;
                        if let Some((processed, encoded, counts)) = built? {
                            clocks.time(Stage::Write, || {
                                outputs.write_sweep(&processed, &encoded, &camera_from_rig)
                            })?;
                            totals.add(&processed, counts);
                        }
                        progress.advance(1);
                        let _ = free_sender.send(()); // the builder may have stopped
                    }
                }
                Ok((outputs, totals))
            });
            input_receiver
                .iter()
                .enumerate()
                // A place frees when the writer writes a sweep; none comes once it stopped on
                // an error, which its join returns.
                .take_while(|_| free_receiver.recv().is_ok())
                .par_bridge()
                .for_each(|(place, input)| {
                    let built = build_one(&input, replay, fusing, clocks);
                    let _ = built_sender.send((place, built)); // the writer may have stopped
                });
            drop(input_receiver); // the reader stops at its next sweep
            drop(built_sender);
            let read = joined(reader);
            let written = joined(writer);
            read?;
            written
        })
    }
}

/// Rebuilds, fuses and encodes one sweep.
fn build_one(input: &SweepInput, replay: &Replay, fusing: &Fusing, clocks: &StageClocks) -> Built {
    let sweep = clocks.time(Stage::Build, || replay.build_from(input.span, &input.scip))?;
    let Some(sweep) = sweep else {
        return Ok(None);
    };
    let (processed, counts) = clocks.time(Stage::Fuse, || fusing.fuse(sweep, &input.frames))?;
    let encoded = clocks.time(Stage::Write, || fusing.encoder.encode(&processed))?;
    Ok(Some((processed, encoded, counts)))
}

/// A scoped thread's result; its panic goes on up.
fn joined<T>(handle: std::thread::ScopedJoinHandle<'_, T>) -> T {
    handle
        .join()
        .unwrap_or_else(|panic| std::panic::resume_unwind(panic))
}

/// What the written sweeps add up to.
#[derive(Default)]
struct Totals {
    sweeps: usize,
    points: usize,
    colour: ColourCounts,
    counts: BeamCounts,
    frames_used: usize,
}

impl Totals {
    fn add(&mut self, processed: &ProcessedSweep, colour: ColourCounts) {
        self.sweeps += 1;
        self.points += processed.sweep.counts.points;
        self.colour += colour;
        self.frames_used += usize::from(processed.image.is_some());
        self.counts += processed.sweep.counts;
    }
}

/// What every sweep is fused and encoded with.
struct Fusing<'a> {
    projector: &'a Projector,
    /// `None` under the paper model, which has no distortion-free camera to rectify to.
    rectifier: Option<&'a Rectifier>,
    options: &'a FuseOptions,
    encoder: outputs::SweepEncoder,
}

impl Fusing<'_> {
    /// Colours `sweep` from its frames and makes its depth map and output image (the frame
    /// used at the sweep's middle, rectified).
    fn fuse(
        &self,
        sweep: Sweep,
        frames: &frames::SweepFrames,
    ) -> Result<(ProcessedSweep, ColourCounts), ProcessError> {
        let decoded: Vec<(i64, image::RgbImage)> = frames
            .frames
            .iter()
            .map(|(at_ns, f)| Ok((*at_ns, decode(f)?)))
            .collect::<Result<_, ProcessError>>()?;
        let timed = TimedFrame::all(&decoded);
        let fusion = fuse::fuse_sweep(&sweep.cloud, &timed, self.projector, self.options).map_err(
            |source| ProcessError::Fuse {
                sweep: sweep.cloud.index,
                source,
            },
        )?;
        let middle = fusion
            .frames
            .per_row
            .get(sweep.cloud.rows() / 2)
            .copied()
            .flatten();
        let image = match (middle, decoded.get(middle.unwrap_or(usize::MAX))) {
            (Some(_), Some((stamp_ns, raw))) => Some((
                *stamp_ns,
                match self.rectifier {
                    Some(r) => r.rectify(raw).map_err(|source| ProcessError::Fuse {
                        sweep: sweep.cloud.index,
                        source,
                    })?,
                    None => raw.clone(),
                },
            )),
            _ => None,
        };
        let depth = image.as_ref().map(|_| fusion.depth);
        let counts = fusion.counts;
        Ok((
            ProcessedSweep {
                colours: Some(stored_colours(&fusion.colours)),
                sweep,
                image,
                depth,
            },
            counts,
        ))
    }
}

fn decode(frame: &RecordedImage) -> Result<image::RgbImage, ProcessError> {
    frame.to_rgb().map_err(|source| ProcessError::Frame {
        topic: frame.topic(),
        stamp_ns: frame.stamp_ns(),
        source,
    })
}

/// `--start` / `--end` as the user gave them, for messages.
fn time_range(start_s: Option<f64>, end_s: Option<f64>) -> String {
    let flag = |name: &str, value: Option<f64>| value.map(|s| format!("--{name} {s} s"));
    [flag("start", start_s), flag("end", end_s)]
        .into_iter()
        .flatten()
        .collect::<Vec<_>>()
        .join(" ")
}

/// The indices of the sweeps whose first ray is inside the requested time range.
fn select_spans(
    prepared: &Prepared,
    options: &ProcessOptions,
) -> Result<(i64, Vec<usize>), ProcessError> {
    let spans = prepared.replay.spans();
    let Some(t0_ns) = prepared.first_scan_ns else {
        return Err(ProcessError::NoSweeps(options.inputs.clone()));
    };
    let seconds = |ns: i64| (ns - t0_ns) as f64 * 1e-9;
    let inside = |s: f64| {
        options.start_s.is_none_or(|start| s >= start) && options.end_s.is_none_or(|end| s < end)
    };
    let selected: Vec<usize> = (0..spans.len())
        .filter(|&i| inside(seconds(spans[i].start_ns)))
        .collect();
    if selected.is_empty() {
        let (Some(first), Some(last)) = (spans.first(), spans.last()) else {
            return Err(ProcessError::NoSweeps(options.inputs.clone()));
        };
        return Err(ProcessError::NoSweepsInRange {
            start_s: options.start_s,
            end_s: options.end_s,
            first_s: seconds(first.start_ns),
            last_s: seconds(last.start_ns),
        });
    }
    Ok((t0_ns, selected))
}

/// The raw recording is never written: refuse outputs that are inputs.
fn refuse_inputs_as_outputs(inputs: &[PathBuf], paths: &OutputPaths) -> Result<(), ProcessError> {
    let canonical = |p: &Path| std::fs::canonicalize(p).ok();
    let Some(processed) = paths
        .processed
        .parent()
        .and_then(canonical)
        .zip(paths.processed.file_name())
        .map(|(dir, name)| dir.join(name))
    else {
        return Ok(());
    };
    match inputs
        .iter()
        .find(|p| canonical(p).as_ref() == Some(&processed))
    {
        Some(path) => Err(ProcessError::OutputIsInput { path: path.clone() }),
        None => Ok(()),
    }
}
