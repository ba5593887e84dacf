//! `scanrig filter`: a new, indexed recording holding the selected messages of its inputs.
//!
//! The inputs (one file, the parts of a rotated recording, or several recordings) are read in
//! log-time order through [`LogReader`], so rotated parts merge into one file; channels that
//! the parts declare alike become one channel. Messages keep their log and publish times and
//! sequence numbers, and their bytes are copied, never decoded. Metadata records and
//! attachments are kept whole (each once: rotated parts repeat them), and a
//! `scanrig.filter` record names every input by SHA-256 and says what was kept.
//!
//! `--start` and `--end` are seconds after the first scan (the first `/urg/scip` message's
//! log time), as in `process`; in a file without scans, after its first message. As
//! `process` keeps a sweep that starts inside its range whole, so does `filter`: when the
//! last sweep started inside the window (a `/rig/sweep` START) ends after it, the window
//! is extended to that sweep's END event plus [`SWEEP_TAIL_NS`] (the scans and servo polls
//! replay needs up to the end of its beams), and no later `/rig/sweep` event is kept, so the
//! cut holds exactly the sweeps that start inside the window.
//!
//! The laser's clock samples (`/urg/clock`, a few kilobytes per hour) are kept over the whole
//! input whatever the window: replay fits the device clock to them, and a cut that kept only
//! the one or two bursts inside its window would be timed by a clock whose level and drift rest
//! on those few samples, off the original's by tenths of a millisecond at the window's edges.
//! With every sample kept, a window is timed by the same clock as the recording it came from.

use std::collections::{BTreeMap, BTreeSet, HashMap};
use std::path::{Path, PathBuf};
use std::sync::Arc;

use serde::Serialize;

use scanrig_core::contract::{metadata, topics};
use scanrig_log::msg::scanrig_msgs::SweepEvent;
use scanrig_log::{
    AttachmentTimes, ChannelId, ChunkCompression, Filter, LogError, LogReader, LogWriter,
    LoggedMessage, MessageTimes, WriterOptions,
};

/// What a window keeps after the END event of the last sweep it holds: more than the servo
/// lag and the time a scan takes to arrive, so replay has every beam of that sweep.
pub const SWEEP_TAIL_NS: u64 = 500_000_000;

use super::Progress;
use super::process::HashedFile;

/// What to keep, and where.
#[derive(Debug, Clone)]
pub struct FilterOptions {
    pub inputs: Vec<PathBuf>,
    pub output: PathBuf,
    /// Seconds after the first scan; messages logged before it are dropped.
    pub start_s: Option<f64>,
    /// Seconds after the first scan; messages logged at or after it are dropped.
    pub end_s: Option<f64>,
    /// Keep only these topics (empty: every topic).
    pub topics: Vec<String>,
    /// Drop these topics.
    pub exclude_topics: Vec<String>,
    /// Drop every `/camera/…` topic.
    pub no_camera: bool,
    /// How the output's chunks are compressed.
    pub compression: ChunkCompression,
}

/// What `filter` wrote.
#[derive(Debug, Clone, Serialize)]
pub struct FilterReport {
    pub output: PathBuf,
    pub inputs: Vec<HashedFile>,
    /// Messages written, per topic.
    pub topics: BTreeMap<String, u64>,
    pub messages: u64,
    /// Host-base ns of the first scan: time 0 of `--start` / `--end`.
    pub time_zero_ns: Option<u64>,
    /// Log time (ns) after which nothing was kept: `--end`, or the end of the last sweep
    /// that started before it, plus [`SWEEP_TAIL_NS`].
    pub kept_until_ns: Option<u64>,
    pub metadata_records: usize,
    pub attachments: usize,
    pub output_bytes: u64,
}

/// Why filtering failed.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum FilterError {
    #[error(transparent)]
    Log(#[from] LogError),
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("--start {start_s} s is not before --end {end_s} s")]
    EmptyRange { start_s: f64, end_s: f64 },
    #[error("--{flag} {value} s: a time must be a finite number of seconds, 0 or more")]
    BadTime { flag: &'static str, value: f64 },
    #[error("{output}: the output is one of the inputs")]
    OutputIsInput { output: PathBuf },
}

impl FilterOptions {
    fn validate(&self) -> Result<(), FilterError> {
        for (flag, value) in [("start", self.start_s), ("end", self.end_s)] {
            if let Some(value) = value.filter(|v| !v.is_finite() || *v < 0.0) {
                return Err(FilterError::BadTime { flag, value });
            }
        }
        if let (Some(start_s), Some(end_s)) = (self.start_s, self.end_s)
            && start_s >= end_s
        {
            return Err(FilterError::EmptyRange { start_s, end_s });
        }
        let canonical = |p: &Path| std::fs::canonicalize(p).ok();
        let output = canonical(&self.output);
        if output.is_some() && self.inputs.iter().any(|i| canonical(i) == output) {
            return Err(FilterError::OutputIsInput {
                output: self.output.clone(),
            });
        }
        Ok(())
    }

    fn keeps(&self, topic: &str) -> bool {
        (self.topics.is_empty() || self.topics.iter().any(|t| t == topic))
            && !self.exclude_topics.iter().any(|t| t == topic)
            && !(self.no_camera && topic.starts_with("/camera/"))
    }

    /// The `scanrig.filter` record.
    fn record(&self, inputs: &[HashedFile], time_zero_ns: Option<u64>) -> BTreeMap<String, String> {
        let json = |v: serde_json::Value| v.to_string();
        BTreeMap::from([
            ("tool".into(), "scanrig".into()),
            ("tool_version".into(), env!("CARGO_PKG_VERSION").into()),
            (
                "filtered_at".into(),
                scanrig_core::rig::rfc3339_utc(std::time::SystemTime::now()),
            ),
            // Plain data (paths, strings, integers) always serialises.
            (
                "inputs".into(),
                serde_json::to_string(inputs).unwrap_or_default(),
            ),
            ("start_s".into(), json(serde_json::json!(self.start_s))),
            ("end_s".into(), json(serde_json::json!(self.end_s))),
            ("time_zero_ns".into(), json(serde_json::json!(time_zero_ns))),
            ("topics".into(), json(serde_json::json!(self.topics))),
            (
                "exclude_topics".into(),
                json(serde_json::json!(self.exclude_topics)),
            ),
            ("no_camera".into(), self.no_camera.to_string()),
        ])
    }
}

/// Runs the job; see the module docs. `progress` counts input bytes as messages are copied.
pub fn filter(
    options: &FilterOptions,
    progress: &dyn Progress,
) -> Result<FilterReport, FilterError> {
    options.validate()?;
    let inputs = HashedFile::recordings(&options.inputs)?;
    let reader = LogReader::open(&options.inputs)?;
    let time_zero_ns = first_scan_ns(&reader)?;
    let seconds_after_zero = |s: Option<f64>| {
        s.zip(time_zero_ns)
            .map(|(s, t0)| t0 + (s * 1e9).round() as u64)
    };
    let requested = Filter {
        start_ns: seconds_after_zero(options.start_s),
        end_ns: seconds_after_zero(options.end_s),
        ..Filter::default()
    };
    let (window, dropped_sweep_events) = whole_sweeps(&reader, requested)?;

    let writer = LogWriter::create(
        &options.output,
        WriterOptions {
            compression: options.compression,
            ..WriterOptions::default()
        },
    )?;
    let metadata_records = reader.metadata()?;
    let attachments = reader.attachments()?;
    for m in &metadata_records {
        writer.write_metadata(&m.name, m.metadata.clone())?;
    }
    for a in &attachments {
        let times = AttachmentTimes {
            log_time_ns: a.log_time,
            create_time_ns: a.create_time,
        };
        writer.attach_with_times(&a.name, &a.media_type, times, &a.data)?;
    }
    progress.start(inputs.iter().map(|f| f.bytes).sum());
    let mut channels = Channels::default();
    let mut counts: BTreeMap<String, u64> = BTreeMap::new();
    for message in with_every_clock_sample(&reader, &window) {
        let message = message?;
        if !options.keeps(message.topic())
            || (message.topic() == topics::SWEEP
                && dropped_sweep_events.contains(&(message.log_time_ns, message.sequence)))
        {
            continue;
        }
        let id = channels.id_for(&writer, &message.channel)?;
        writer.write_raw(
            id,
            Some(message.sequence),
            MessageTimes {
                log_time_ns: message.log_time_ns,
                publish_time_ns: message.publish_time_ns,
            },
            &message.data,
        )?;
        progress.advance(message.data.len() as u64);
        *counts.entry(message.topic().to_owned()).or_default() += 1;
    }
    writer.write_metadata(metadata::FILTER, options.record(&inputs, time_zero_ns))?;
    writer.finish()?;
    progress.finish();
    let output_bytes = std::fs::metadata(&options.output)
        .map_err(|source| FilterError::Io {
            path: options.output.clone(),
            source,
        })?
        .len();
    Ok(FilterReport {
        output: options.output.clone(),
        inputs,
        messages: counts.values().sum(),
        topics: counts,
        time_zero_ns,
        kept_until_ns: window.end_ns,
        metadata_records: metadata_records.len() + 1,
        attachments: attachments.len(),
        output_bytes,
    })
}

/// `window` extended to the END of the last sweep that starts inside it (see the module
/// docs), and the `/rig/sweep` events to leave out: (log time, sequence) of every event
/// after that sweep's START but its own END.
fn whole_sweeps(
    reader: &LogReader,
    window: Filter,
) -> Result<(Filter, BTreeSet<(u64, u32)>), LogError> {
    let Some(end_ns) = window.end_ns else {
        return Ok((window, BTreeSet::new()));
    };
    let events: Vec<(u64, u32, SweepEvent)> = reader
        .messages(&Filter::topics([topics::SWEEP]))
        .map(|m| m.and_then(|m| Ok((m.log_time_ns, m.sequence, m.decode::<SweepEvent>()?))))
        .collect::<Result<_, _>>()?;
    let last_start = events.iter().rposition(|(t, _, e)| {
        e.event == SweepEvent::EVENT_START && *t < end_ns && window.start_ns.is_none_or(|s| *t >= s)
    });
    let Some(last_start) = last_start else {
        return Ok((window, BTreeSet::new()));
    };
    let index = events[last_start].2.sweep_index;
    let later = &events[last_start + 1..];
    let end = later
        .iter()
        .position(|(_, _, e)| e.event == SweepEvent::EVENT_END && e.sweep_index == index);
    let Some(end) = end.filter(|&i| later[i].0 >= end_ns) else {
        return Ok((window, BTreeSet::new()));
    };
    let dropped = later
        .iter()
        .enumerate()
        .filter(|&(i, _)| i != end)
        .map(|(_, (t, sequence, _))| (*t, *sequence))
        .collect();
    let extended = Filter {
        end_ns: Some(later[end].0 + SWEEP_TAIL_NS),
        ..window
    };
    Ok((extended, dropped))
}

/// The messages inside `window`, and the clock samples before and after it, in log-time order.
fn with_every_clock_sample<'r>(
    reader: &'r LogReader,
    window: &Filter,
) -> impl Iterator<Item = Result<LoggedMessage, LogError>> + 'r {
    let clock = |start_ns, end_ns| Filter {
        start_ns,
        end_ns,
        ..Filter::topics([topics::CLOCK])
    };
    let before = window.start_ns.map(|start| clock(None, Some(start)));
    let after = window.end_ns.map(|end| clock(Some(end), None));
    let parts = [before, Some(window.clone()), after];
    parts
        .into_iter()
        .flatten()
        .flat_map(move |part| reader.messages(&part))
}

/// Log time of the first `/urg/scip` message, else of the first message; None when empty.
fn first_scan_ns(reader: &LogReader) -> Result<Option<u64>, LogError> {
    for filter in [Filter::topics([topics::SCIP]), Filter::default()] {
        if let Some(first) = reader.messages(&filter).next() {
            return Ok(Some(first?.log_time_ns));
        }
    }
    Ok(None)
}

/// The output's channels: one per distinct (topic, schema, encoding, metadata) of the inputs.
#[derive(Default)]
struct Channels {
    /// By the reader's channel object: each part's channels are shared by its messages.
    by_source: HashMap<*const mcap::Channel<'static>, ChannelId>,
    by_declaration: HashMap<ChannelKey, ChannelId>,
    /// Keeps the source channels alive, so their addresses are not reused.
    sources: Vec<Arc<mcap::Channel<'static>>>,
}

#[derive(PartialEq, Eq, Hash)]
struct ChannelKey {
    topic: String,
    schema: Option<(String, String, Vec<u8>)>,
    message_encoding: String,
    metadata: BTreeSet<(String, String)>,
}

impl Channels {
    fn id_for(
        &mut self,
        writer: &LogWriter,
        channel: &Arc<mcap::Channel<'static>>,
    ) -> Result<ChannelId, LogError> {
        if let Some(&id) = self.by_source.get(&Arc::as_ptr(channel)) {
            return Ok(id);
        }
        let schema = channel
            .schema
            .as_ref()
            .map(|s| (s.name.clone(), s.encoding.clone(), s.data.to_vec()));
        let key = ChannelKey {
            topic: channel.topic.clone(),
            schema,
            message_encoding: channel.message_encoding.clone(),
            metadata: channel.metadata.clone().into_iter().collect(),
        };
        let id = match self.by_declaration.get(&key) {
            Some(&id) => id,
            None => {
                let id = writer.add_raw_channel(
                    &key.topic,
                    key.schema.as_ref().map(|(name, encoding, data)| {
                        (name.as_str(), encoding.as_str(), &data[..])
                    }),
                    &key.message_encoding,
                    channel.metadata.clone(),
                )?;
                self.by_declaration.insert(key, id);
                id
            }
        };
        self.by_source.insert(Arc::as_ptr(channel), id);
        self.sources.push(Arc::clone(channel));
        Ok(id)
    }
}
