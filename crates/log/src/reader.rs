//! Reading recordings: messages in log-time order, filtered by topic and time range, across
//! the parts of a rotated recording, decoded into the [`crate::msg`] types.
//!
//! A file with a summary is read through its chunk indexes: only the chunks that can hold
//! wanted messages are decompressed, each once, its CRC checked. A file without one (a recording
//! cut short) is walked linearly with [`super::walk`]; that fallback sorts the wanted messages
//! in memory, and reports any damage as an error after the messages before it.

use std::cmp::Reverse;
use std::collections::{BTreeSet, BinaryHeap, HashMap, VecDeque};
use std::path::{Path, PathBuf};
use std::sync::Arc;

use mcap::records::Record;

use super::walk::{self, Walked, Walker};
use super::{LogError, MESSAGE_ENCODING};
use crate::msg::{self, RosMessage};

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

    fn wants(&self, topic: &str, log_time_ns: u64) -> bool {
        self.topics.as_ref().is_none_or(|t| t.contains(topic))
            && self.start_ns.is_none_or(|s| log_time_ns >= s)
            && self.end_ns.is_none_or(|e| log_time_ns < e)
    }
}

/// One message read from a recording.
#[derive(Debug, Clone)]
pub struct LoggedMessage {
    pub channel: Arc<mcap::Channel<'static>>,
    pub sequence: u32,
    pub log_time_ns: u64,
    pub publish_time_ns: u64,
    pub data: Vec<u8>,
    /// The file (part) it was read from.
    pub path: Arc<Path>,
}

impl LoggedMessage {
    fn new(
        channel: &Arc<mcap::Channel<'static>>,
        header: &mcap::records::MessageHeader,
        data: Vec<u8>,
        path: &Arc<Path>,
    ) -> Self {
        Self {
            channel: Arc::clone(channel),
            sequence: header.sequence,
            log_time_ns: header.log_time,
            publish_time_ns: header.publish_time,
            data,
            path: Arc::clone(path),
        }
    }

    pub fn topic(&self) -> &str {
        &self.channel.topic
    }

    /// The schema name (`pkg/msg/Type`), if the channel has a schema.
    pub fn schema_name(&self) -> Option<&str> {
        self.channel.schema.as_ref().map(|s| s.name.as_str())
    }

    /// Decodes the message as `T`, checking first that its channel says it is one.
    pub fn decode<T: RosMessage>(&self) -> Result<T, LogError> {
        let found = self.schema_name().unwrap_or("");
        if found != T::TYPE_NAME || self.channel.message_encoding != MESSAGE_ENCODING {
            return Err(LogError::SchemaMismatch {
                path: self.path.to_path_buf(),
                topic: self.topic().to_owned(),
                log_time_ns: self.log_time_ns,
                expected: T::TYPE_NAME,
                found: format!("{found} ({})", self.channel.message_encoding),
            });
        }
        msg::decode(&self.data).map_err(|source| LogError::Decode {
            path: self.path.to_path_buf(),
            topic: self.topic().to_owned(),
            log_time_ns: self.log_time_ns,
            source,
        })
    }
}

/// One opened file of a recording.
struct Part {
    path: Arc<Path>,
    map: memmap2::Mmap,
    summary: Option<mcap::Summary>,
}

/// The parts of one recording, opened for reading.
pub struct LogReader {
    parts: Vec<Part>,
}

impl LogReader {
    /// Opens one file or the parts of a rotated recording (in any order).
    pub fn open<P: AsRef<Path>>(paths: &[P]) -> Result<Self, LogError> {
        let parts = paths
            .iter()
            .map(|p| open_part(p.as_ref()))
            .collect::<Result<_, _>>()?;
        Ok(Self { parts })
    }

    /// The paths of every part, in the order given.
    pub fn paths(&self) -> Vec<PathBuf> {
        self.parts.iter().map(|p| p.path.to_path_buf()).collect()
    }

    /// Whether every part has a summary (indexed reading; otherwise the linear fallback).
    pub fn all_indexed(&self) -> bool {
        self.parts.iter().all(|p| p.summary.is_some())
    }

    /// The messages `filter` selects, in log-time order across all parts.
    pub fn messages(&self, filter: &Filter) -> Messages<'_> {
        let sources = self
            .parts
            .iter()
            .map(|part| {
                let source = match &part.summary {
                    Some(summary) => indexed_source(part, summary, filter),
                    None => linear_source(part, filter),
                };
                source.peekable()
            })
            .collect();
        Messages { sources }
    }

    /// Decodes every message of `topic` as `T`, in log-time order.
    pub fn read_topic<T: RosMessage>(&self, topic: &str) -> Result<Vec<(u64, T)>, LogError> {
        self.messages(&Filter::topics([topic]))
            .map(|m| m.and_then(|m| Ok((m.log_time_ns, m.decode::<T>()?))))
            .collect()
    }
}

fn open_part(path: &Path) -> Result<Part, LogError> {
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
    } else {
        None
    };
    Ok(Part {
        path: Arc::from(path),
        map,
        summary,
    })
}

type Source<'a> = Box<dyn Iterator<Item = Result<LoggedMessage, LogError>> + 'a>;

fn indexed_source<'a>(part: &'a Part, summary: &'a mcap::Summary, filter: &Filter) -> Source<'a> {
    let wanted_channels: Option<BTreeSet<u16>> = filter.topics.as_ref().map(|topics| {
        summary
            .channels
            .values()
            .filter(|c| topics.contains(&c.topic))
            .map(|c| c.id)
            .collect()
    });
    let mut chunks: Vec<&mcap::records::ChunkIndex> = summary
        .chunk_indexes
        .iter()
        .filter(|c| filter.start_ns.is_none_or(|s| c.message_end_time >= s))
        .filter(|c| filter.end_ns.is_none_or(|e| c.message_start_time < e))
        .filter(|c| {
            // Chunks written without message indexes may hold any channel.
            c.message_index_offsets.is_empty()
                || wanted_channels
                    .as_ref()
                    .is_none_or(|w| c.message_index_offsets.keys().any(|id| w.contains(id)))
        })
        .collect();
    chunks.sort_by_key(|c| (c.message_start_time, c.chunk_start_offset));
    Box::new(IndexedSource {
        part,
        summary,
        filter: filter.clone(),
        chunks,
        next_chunk: 0,
        ready: VecDeque::new(),
        pending: BinaryHeap::new(),
        loaded: 0,
        failed: false,
    })
}

/// Messages of an indexed file in log-time order: chunks are loaded in order of their first
/// message, and a message is released once no unloaded chunk can hold an earlier one. Each
/// chunk is decompressed once and CRC-checked ([`walk::chunk_at`]) — `mcap`'s indexed reader
/// does not check CRCs.
struct IndexedSource<'a> {
    part: &'a Part,
    summary: &'a mcap::Summary,
    filter: Filter,
    chunks: Vec<&'a mcap::records::ChunkIndex>,
    next_chunk: usize,
    /// Loaded messages already in log-time order (the common case: a recorder writes chunks
    /// in order, each sorted). Only when a chunk breaks that order do pending messages move
    /// into `pending` and come out through the heap; `ready` is empty whenever `pending` is not.
    ready: VecDeque<LoggedMessage>,
    pending: BinaryHeap<Reverse<Pending>>,
    /// Messages loaded so far, to keep file order among equal log times.
    loaded: u64,
    failed: bool,
}

struct Pending {
    log_time_ns: u64,
    order: u64,
    message: LoggedMessage,
}

impl PartialEq for Pending {
    fn eq(&self, other: &Self) -> bool {
        (self.log_time_ns, self.order) == (other.log_time_ns, other.order)
    }
}
impl Eq for Pending {}
impl PartialOrd for Pending {
    fn partial_cmp(&self, other: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(other))
    }
}
impl Ord for Pending {
    fn cmp(&self, other: &Self) -> std::cmp::Ordering {
        (self.log_time_ns, self.order).cmp(&(other.log_time_ns, other.order))
    }
}

impl IndexedSource<'_> {
    fn load(&mut self, chunk: &mcap::records::ChunkIndex) -> Result<(), LogError> {
        let records =
            walk::chunk_at(&self.part.map, chunk.chunk_start_offset).map_err(|reason| {
                LogError::Damaged {
                    path: self.part.path.to_path_buf(),
                    damage: walk::Damage::BadChunk {
                        offset: chunk.chunk_start_offset,
                        length: chunk.chunk_length,
                        reason,
                    },
                }
            })?;
        let mut messages = Vec::with_capacity(records.len());
        for record in records {
            let Record::Message { header, data } = record else {
                continue;
            };
            let Some(channel) = self.summary.channels.get(&header.channel_id) else {
                continue;
            };
            if !self.filter.wants(&channel.topic, header.log_time) {
                continue;
            }
            messages.push(LoggedMessage::new(
                channel,
                &header,
                data.into_owned(),
                &self.part.path,
            ));
        }
        let sorted = messages
            .windows(2)
            .all(|w| w[0].log_time_ns <= w[1].log_time_ns);
        let follows = match (self.ready.back(), messages.first()) {
            (Some(last), Some(first)) => first.log_time_ns >= last.log_time_ns,
            _ => true,
        };
        if self.pending.is_empty() && sorted && follows {
            self.ready.extend(messages);
        } else {
            let ready = std::mem::take(&mut self.ready);
            for message in ready.into_iter().chain(messages) {
                self.loaded += 1;
                let order = self.loaded;
                self.pending.push(Reverse(Pending {
                    log_time_ns: message.log_time_ns,
                    order,
                    message,
                }));
            }
        }
        Ok(())
    }

    /// Log time of the earliest loaded message.
    fn earliest(&self) -> Option<u64> {
        match self.ready.front() {
            Some(m) => Some(m.log_time_ns),
            None => self.pending.peek().map(|Reverse(p)| p.log_time_ns),
        }
    }
}

impl Iterator for IndexedSource<'_> {
    type Item = Result<LoggedMessage, LogError>;

    fn next(&mut self) -> Option<Self::Item> {
        if self.failed {
            return None;
        }
        while let Some(&chunk) = self.chunks.get(self.next_chunk) {
            if self
                .earliest()
                .is_some_and(|t| t < chunk.message_start_time)
            {
                break;
            }
            self.next_chunk += 1;
            if let Err(e) = self.load(chunk) {
                self.failed = true;
                return Some(Err(e));
            }
        }
        match self.ready.pop_front() {
            Some(message) => Some(Ok(message)),
            None => self.pending.pop().map(|Reverse(p)| Ok(p.message)),
        }
    }
}

fn linear_source<'a>(part: &'a Part, filter: &Filter) -> Source<'a> {
    let Ok(walker) = Walker::new(&part.map) else {
        return Box::new(std::iter::empty());
    };
    let mut schemas: HashMap<u16, Arc<mcap::Schema<'static>>> = HashMap::new();
    let mut channels: HashMap<u16, Arc<mcap::Channel<'static>>> = HashMap::new();
    let mut messages = Vec::new();
    let mut damage = Vec::new();
    for walked in walker {
        match walked {
            Walked::Record {
                record: Record::Schema { header, data },
                ..
            } => {
                schemas.insert(
                    header.id,
                    Arc::new(mcap::Schema {
                        id: header.id,
                        name: header.name,
                        encoding: header.encoding,
                        data,
                    }),
                );
            }
            Walked::Record {
                record: Record::Channel(c),
                ..
            } => {
                let schema = schemas.get(&c.schema_id).cloned();
                channels.insert(
                    c.id,
                    Arc::new(mcap::Channel {
                        id: c.id,
                        topic: c.topic,
                        schema,
                        message_encoding: c.message_encoding,
                        metadata: c.metadata,
                    }),
                );
            }
            Walked::Record {
                record: Record::Message { header, data },
                ..
            } => {
                let Some(channel) = channels.get(&header.channel_id) else {
                    continue;
                };
                if filter.wants(&channel.topic, header.log_time) {
                    messages.push(LoggedMessage::new(
                        channel,
                        &header,
                        data.into_owned(),
                        &part.path,
                    ));
                }
            }
            Walked::Record { .. } => {}
            Walked::Damage(d) => damage.push(Err(LogError::Damaged {
                path: part.path.to_path_buf(),
                damage: d,
            })),
        }
    }
    messages.sort_by_key(|m| m.log_time_ns);
    Box::new(messages.into_iter().map(Ok).chain(damage))
}

/// Messages of several parts merged by log time; see [`LogReader::messages`].
pub struct Messages<'a> {
    sources: Vec<std::iter::Peekable<Source<'a>>>,
}

impl Iterator for Messages<'_> {
    type Item = Result<LoggedMessage, LogError>;

    fn next(&mut self) -> Option<Self::Item> {
        let mut earliest: Option<(usize, u64)> = None;
        for (i, source) in self.sources.iter_mut().enumerate() {
            match source.peek() {
                // Errors come out as soon as they are reached.
                Some(Err(_)) => return source.next(),
                Some(Ok(m)) if earliest.is_none_or(|(_, t)| m.log_time_ns < t) => {
                    earliest = Some((i, m.log_time_ns));
                }
                _ => {}
            }
        }
        let (i, _) = earliest?;
        self.sources.get_mut(i)?.next()
    }
}
