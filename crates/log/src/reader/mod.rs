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
mod side;

use std::collections::{BTreeSet, VecDeque};
use std::path::{Path, PathBuf};
use std::sync::Arc;

use mcap::records::op;

use super::LogError;
use super::walk::{self, Walker};
use crate::chunk;
use crate::msg::RosMessage;
use crate::rosbag2;
use indexed::IndexedCursor;
pub use merge::{MessageCursor, Messages};
use merge::{OwnedSource, PartSource};
pub use message::{LoggedMessage, MessageView};

/// Which messages to read. The default reads everything.
#[derive(Debug, Clone, Default)]
pub struct Filter {
    /// Only these topics (None: all).
    pub topics: Option<BTreeSet<String>>,
    /// Log time at or after this (ns, host base).
    pub start_ns: Option<u64>,
    /// Log time before this (ns, host base).
    pub end_ns: Option<u64>,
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
}

/// One opened storage file of a recording.
enum Part {
    Mcap(McapPart),
    /// A rosbag2 `.db3` file.
    Sqlite(rosbag2::Db3),
}

struct McapPart {
    path: Arc<Path>,
    map: memmap2::Mmap,
    summary: Option<mcap::Summary>,
}

/// The parts of one recording, opened for reading.
pub struct LogReader {
    /// The paths as opened: MCAP files and rosbag2 folders.
    inputs: Vec<PathBuf>,
    parts: Vec<Part>,
    /// The rosbag2 folders' `custom_data`, as metadata records.
    bag_metadata: Vec<mcap::records::Metadata>,
}

impl LogReader {
    /// Opens one recording: an MCAP file, the parts of a rotated recording (in any order), or
    /// rosbag2 folders (a directory with `metadata.yaml`, in either storage).
    pub fn open<P: AsRef<Path>>(paths: &[P]) -> Result<Self, LogError> {
        let mut parts = Vec::with_capacity(paths.len());
        let mut bag_metadata = Vec::new();
        for path in paths {
            let path = path.as_ref();
            match rosbag2::Bag::open_if_bag(path)? {
                Some(bag) => {
                    bag_metadata.extend(bag.metadata_records());
                    for file in bag.storage_files() {
                        parts.push(match bag.storage() {
                            rosbag2::Storage::Mcap => Part::Mcap(open_mcap(&file)?),
                            rosbag2::Storage::Sqlite3 => Part::Sqlite(rosbag2::Db3::open(&file)?),
                        });
                    }
                }
                None => parts.push(Part::Mcap(open_mcap(path)?)),
            }
        }
        Ok(Self {
            inputs: paths.iter().map(|p| p.as_ref().to_path_buf()).collect(),
            parts,
            bag_metadata,
        })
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
                        &m.path, &m.map, summary, filter,
                    ))),
                    None => PartSource::Owned(OwnedSource::new(
                        linear::messages(&m.path, &m.map, filter),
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
    pub fn metadata(&self) -> Vec<mcap::records::Metadata> {
        let mut records: Vec<mcap::records::Metadata> = Vec::new();
        let from_files = self.mcap_parts().flat_map(|m| side::side_records(&m.map).0);
        for record in from_files.chain(self.bag_metadata.iter().cloned()) {
            if !records.contains(&record) {
                records.push(record);
            }
        }
        records
    }

    /// Every distinct attachment of the MCAP files, in file order (each once, like
    /// [`Self::metadata`]).
    pub fn attachments(&self) -> Vec<mcap::Attachment<'static>> {
        let mut attachments: Vec<mcap::Attachment<'static>> = Vec::new();
        for attachment in self.mcap_parts().flat_map(|m| side::side_records(&m.map).1) {
            if !attachments.contains(&attachment) {
                attachments.push(attachment);
            }
        }
        attachments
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

fn open_mcap(path: &Path) -> Result<McapPart, LogError> {
    let map = super::map_file(path)?;
    Walker::new(&map).map_err(|reason| LogError::NotMcap {
        path: path.to_path_buf(),
        reason,
    })?;
    let summary = if map.ends_with(walk::MAGIC) {
        mcap::Summary::read(&map)
            .map_err(|source| LogError::Mcap {
                path: path.to_path_buf(),
                source,
            })?
            .filter(|s| {
                !s.chunk_indexes.is_empty()
                    || s.stats.as_ref().is_some_and(|st| st.message_count == 0)
            })
            .filter(|_| !messages_outside_chunks(&map))
    } else {
        None
    };
    Ok(McapPart {
        path: Arc::from(path),
        map,
        summary,
    })
}

/// Whether the data section holds messages outside chunks, which chunk indexes cannot find
/// (the specification allows both in one file). Steps over record framing only: a chunk is
/// one jump, never decompressed. A framing error counts as yes, so the record walk reads
/// (and reports) it.
fn messages_outside_chunks(file: &[u8]) -> bool {
    let data = file.get(walk::MAGIC.len()..).unwrap_or_default();
    for framed in chunk::records(data) {
        match framed {
            Ok(f) if f.opcode == op::MESSAGE => return true,
            Ok(f) if f.opcode == op::DATA_END || f.opcode == op::FOOTER => return false,
            Ok(_) => {}
            Err(_) => return true,
        }
    }
    false
}
