//! Reading recordings: messages in log-time order, filtered by topic and time range, across
//! the parts of a rotated recording or the storage files of a rosbag2 folder, decoded into
//! the [`crate::msg`] types.
//!
//! A file with chunk indexes is read through them ([`indexed`]: each wanted chunk
//! decompressed once and CRC-checked, messages borrowed from it); a file without (a recording
//! cut short, or written unindexed) is walked record by record ([`linear`]), its damage
//! reported after the messages before it; a rosbag2 SQLite file is read in pages of rows
//! ([`crate::rosbag2`]).

mod indexed;
mod linear;
mod merge;
mod message;
mod prefetch;
mod side;
mod stamps;
pub(crate) mod summary;

use std::collections::{BTreeMap, BTreeSet, VecDeque};
use std::path::{Path, PathBuf};
use std::sync::Arc;

use super::LogError;
use crate::msg::RosMessage;
use crate::rosbag2;
use crate::source::{self, ByteSource};
use indexed::IndexedCursor;
pub use merge::{MessageCursor, Messages};
use merge::{OwnedSource, PartSource};
pub use message::{LoggedMessage, MessageView};

/// Threads a cursor decompresses chunks on unless told otherwise
/// ([`LogReader::with_decompress_threads`]): one, so that decompressing overlaps with the
/// reading thread's own work without taking more than one more core.
pub const DEFAULT_DECOMPRESS_THREADS: usize = 1;

/// Which messages to read. The default reads everything.
#[derive(Debug, Clone, Default)]
pub struct Filter {
    /// Only these topics (None: all).
    pub topics: Option<BTreeSet<String>>,
    /// Log time at or after this (ns, host base).
    pub start_ns: Option<u64>,
    /// Log time before this (ns, host base).
    pub end_ns: Option<u64>,
    /// Of these topics, only the messages logged at these times (ns, host base): a few camera
    /// frames out of thousands. An indexed file's chunks that hold none of them (and nothing
    /// else wanted) are not read.
    pub picks: BTreeMap<String, BTreeSet<u64>>,
}

impl Filter {
    /// Only the given topics.
    pub fn topics<I: IntoIterator<Item = S>, S: Into<String>>(topics: I) -> Self {
        Self {
            topics: Some(topics.into_iter().map(Into::into).collect()),
            ..Self::default()
        }
    }

    pub(crate) fn wants_topic(&self, topic: &str) -> bool {
        self.topics.as_ref().is_none_or(|t| t.contains(topic))
    }

    pub(crate) fn wants_time(&self, log_time_ns: u64) -> bool {
        self.start_ns.is_none_or(|s| log_time_ns >= s)
            && self.end_ns.is_none_or(|e| log_time_ns < e)
    }

    /// Whether `picks` lets a message of `topic` logged at `log_time_ns` through.
    pub(crate) fn picked(&self, topic: &str, log_time_ns: u64) -> bool {
        self.picks
            .get(topic)
            .is_none_or(|times| times.contains(&log_time_ns))
    }

    /// Whether a message of `topic` logged at `log_time_ns` is wanted.
    pub(crate) fn wants(&self, topic: &str, log_time_ns: u64) -> bool {
        self.wants_topic(topic) && self.wants_time(log_time_ns) && self.picked(topic, log_time_ns)
    }
}

/// One opened storage file of a recording.
enum Part {
    Mcap(McapPart),
    /// A rosbag2 `.db3` file.
    Sqlite(rosbag2::Db3),
}

struct McapPart {
    path: Arc<Path>,
    source: Arc<dyn ByteSource>,
    summary: Option<mcap::Summary>,
}

/// The parts of one recording, opened for reading.
pub struct LogReader {
    /// The paths as opened: MCAP files and rosbag2 folders.
    inputs: Vec<PathBuf>,
    parts: Vec<Part>,
    /// The rosbag2 folders' `custom_data`, as metadata records.
    bag_metadata: Vec<mcap::records::Metadata>,
    /// Threads each cursor decompresses an indexed file's chunks on, ahead of its reading.
    decompress_threads: usize,
}

impl LogReader {
    /// Opens one recording: an MCAP file, the parts of a rotated recording (in any order), or
    /// rosbag2 folders (a directory with `metadata.yaml`, in either storage). A URL of remote
    /// storage (`s3://bucket/key`) is read through the installed
    /// [`RemoteOpener`](crate::RemoteOpener); one ending in `/` stands for the `.mcap`
    /// objects under it, the parts of one recording.
    pub fn open<P: AsRef<Path>>(paths: &[P]) -> Result<Self, LogError> {
        let given: Vec<PathBuf> = paths.iter().map(|p| p.as_ref().to_path_buf()).collect();
        let paths = source::expand(&given)?;
        let mut parts = Vec::with_capacity(paths.len());
        let mut bag_metadata = Vec::new();
        for path in &paths {
            if source::is_url(path) {
                parts.push(Part::Mcap(open_mcap(source::open(path)?)?));
                continue;
            }
            match rosbag2::Bag::open_if_bag(path)? {
                Some(bag) => {
                    bag_metadata.extend(bag.metadata_records());
                    for file in bag.storage_files() {
                        parts.push(match bag.storage() {
                            rosbag2::Storage::Mcap => Part::Mcap(open_mcap(source::open(&file)?)?),
                            rosbag2::Storage::Sqlite3 => Part::Sqlite(rosbag2::Db3::open(&file)?),
                        });
                    }
                }
                None => parts.push(Part::Mcap(open_mcap(source::open(path)?)?)),
            }
        }
        Ok(Self {
            inputs: paths,
            parts,
            bag_metadata,
            decompress_threads: DEFAULT_DECOMPRESS_THREADS,
        })
    }

    /// Decompresses the chunks of each indexed file on `threads` threads of their own, ahead
    /// of the cursor reading them (0: on the reading thread, as it reads). A cursor then
    /// holds up to `2 × threads` chunks more.
    pub fn with_decompress_threads(mut self, threads: usize) -> Self {
        self.decompress_threads = threads;
        self
    }

    /// The paths as opened (MCAP files, rosbag2 folders), in the order given: each one is
    /// what [`crate::info()`] reports on.
    pub fn paths(&self) -> Vec<PathBuf> {
        self.inputs.clone()
    }

    /// Whether every part is indexed (an MCAP summary with chunk indexes, or SQLite);
    /// otherwise some are walked linearly.
    pub fn all_indexed(&self) -> bool {
        self.parts.iter().all(|p| match p {
            Part::Mcap(m) => m.summary.is_some(),
            Part::Sqlite(_) => true,
        })
    }

    /// The messages `filter` selects, in log-time order across all parts, owned.
    pub fn messages(&self, filter: &Filter) -> Messages<'_> {
        Messages::new(self.cursor(filter))
    }

    /// The messages `filter` selects, in log-time order across all parts, each borrowed from
    /// its decompressed chunk: the reading path without a copy or allocation per message.
    pub fn cursor(&self, filter: &Filter) -> MessageCursor<'_> {
        let sources = self
            .parts
            .iter()
            .map(|part| match part {
                Part::Mcap(m) => match &m.summary {
                    Some(summary) => PartSource::Indexed(Box::new(IndexedCursor::new(
                        &m.path,
                        &m.source,
                        summary,
                        filter,
                        self.decompress_threads,
                    ))),
                    None => PartSource::Owned(OwnedSource::new(
                        match m.source.read(0, m.source.len()) {
                            Ok(file) => linear::messages(&m.path, &file, filter),
                            Err(e) => VecDeque::from([Err(e)]),
                        },
                        None,
                    )),
                },
                Part::Sqlite(db) => {
                    let mut pages = db.pages(filter);
                    PartSource::Owned(OwnedSource::new(
                        VecDeque::new(),
                        Some(Box::new(move || pages.next_page())),
                    ))
                }
            })
            .collect();
        MessageCursor::new(sources)
    }

    /// Every distinct metadata record: the MCAP files' in file order (a rotated recording
    /// repeats them in every part; each comes once), then the rosbag2 folders' `custom_data`
    /// records. A file cut short gives those before the cut.
    pub fn metadata(&self) -> Result<Vec<mcap::records::Metadata>, LogError> {
        let mut records: Vec<mcap::records::Metadata> = Vec::new();
        let mut from_files = Vec::new();
        for part in self.mcap_parts() {
            from_files.extend(part.side_records()?.0);
        }
        for record in from_files
            .into_iter()
            .chain(self.bag_metadata.iter().cloned())
        {
            if !records.contains(&record) {
                records.push(record);
            }
        }
        Ok(records)
    }

    /// Every distinct attachment of the MCAP files, in file order (each once, like
    /// [`Self::metadata`]).
    pub fn attachments(&self) -> Result<Vec<mcap::Attachment<'static>>, LogError> {
        let mut attachments: Vec<mcap::Attachment<'static>> = Vec::new();
        for part in self.mcap_parts() {
            for attachment in part.side_records()?.1 {
                if !attachments.contains(&attachment) {
                    attachments.push(attachment);
                }
            }
        }
        Ok(attachments)
    }

    /// `(log time, header stamp)` of every image on `topics` that `filter`'s times select, in
    /// the order [`Self::cursor`] hands them out, from each file's
    /// [`image_stamps`](crate::image_stamps) record, without reading an image; `None` unless
    /// every part is an indexed MCAP file with a record that agrees with its message indexes
    /// (then the images themselves must be read for their stamps).
    pub fn image_stamps(
        &self,
        topics: &[String],
        filter: &Filter,
    ) -> Result<Option<Vec<(u64, i64)>>, LogError> {
        let topics: BTreeSet<&str> = topics.iter().map(String::as_str).collect();
        let mut all = Vec::new();
        for part in &self.parts {
            let Part::Mcap(part) = part else {
                return Ok(None);
            };
            match stamps::part_stamps(part, &topics, filter)? {
                Some(stamps) => all.extend(stamps),
                None => return Ok(None),
            }
        }
        // Parts in order, each in its own order: the cursor's merge gives equal times to the
        // first part first.
        all.sort_by_key(|&(log_ns, _)| log_ns);
        Ok(Some(all))
    }

    fn mcap_parts(&self) -> impl Iterator<Item = &McapPart> {
        self.parts.iter().filter_map(|p| match p {
            Part::Mcap(m) => Some(m),
            Part::Sqlite(_) => None,
        })
    }

    /// Decodes every message of `topic` as `T`, in log-time order.
    pub fn read_topic<T: RosMessage>(&self, topic: &str) -> Result<Vec<(u64, T)>, LogError> {
        let mut cursor = self.cursor(&Filter::topics([topic]));
        let mut decoded = Vec::new();
        while let Some(m) = cursor.next() {
            let m = m?;
            decoded.push((m.log_time_ns, m.decode::<T>()?));
        }
        Ok(decoded)
    }
}

impl McapPart {
    fn side_records(
        &self,
    ) -> Result<(Vec<mcap::records::Metadata>, Vec<mcap::Attachment<'static>>), LogError> {
        summary::side_records(self.source.as_ref(), self.summary.as_ref())
    }
}

/// Opens one MCAP file: its summary when it has a usable one (chunk indexes that find every
/// message), else None and it is walked record by record.
fn open_mcap(source: Box<dyn ByteSource>) -> Result<McapPart, LogError> {
    summary::check_magic(source.as_ref())?;
    let usable = match summary::read(source.as_ref())? {
        Some(s)
            if !s.chunk_indexes.is_empty()
                || s.stats.as_ref().is_some_and(|st| st.message_count == 0) =>
        {
            let start = summary::summary_start(source.as_ref())?;
            (!summary::messages_outside_chunks(source.as_ref(), &s, start)?).then_some(s)
        }
        _ => None,
    };
    Ok(McapPart {
        path: Arc::from(source.name()),
        source: Arc::from(source),
        summary: usable,
    })
}
