//! Reading a file through its chunk indexes, in log-time order, without a copy per message.
//!
//! Only the chunks that can hold wanted messages are decompressed, each once, its CRC checked
//! (`mcap`'s indexed reader checks none). Chunks are loaded in order of their first message and
//! a message is handed out once no unloaded chunk can hold an earlier one, so chunks that
//! overlap in time, and messages out of order inside a chunk, still come out in log-time
//! order. A message is handed out as a [`MessageView`] into its chunk's bytes; a chunk's
//! buffer is released (and its allocation reused) once its last message has been seen.

use std::borrow::Cow;
use std::cmp::Reverse;
use std::collections::{BinaryHeap, HashMap};
use std::path::Path;
use std::sync::Arc;

use mcap::records::{ChunkHeader, ChunkIndex, Record, op};

use super::prefetch::Prefetch;
use super::{Filter, MessageView};
use crate::LogError;
use crate::chunk;
use crate::source::ByteSource;
use crate::walk::Damage;

/// Bytes of a chunk record's fields before its compression string.
const CHUNK_FIXED: usize = 8 + 8 + 8 + 4;

/// A channel and whether the filter wants its topic.
struct Known {
    channel: Arc<mcap::Channel<'static>>,
    wanted: bool,
}

/// A loaded chunk's bytes and how many of its queued messages are still to be handed out.
struct Slot<'a> {
    bytes: Cow<'a, [u8]>,
    remaining: usize,
}

/// A queued message: where its record body lies in its slot. Ordered by log time, then by
/// the order it was loaded in (so equal log times keep file order).
#[derive(Debug, PartialEq, Eq, PartialOrd, Ord)]
struct Queued {
    log_time_ns: u64,
    order: u64,
    slot: usize,
    body_start: usize,
    body_len: usize,
}

pub(super) struct IndexedCursor<'a> {
    path: &'a Arc<Path>,
    source: &'a Arc<dyn ByteSource>,
    filter: Filter,
    channels: HashMap<u16, Known>,
    schemas: HashMap<u16, Arc<mcap::Schema<'static>>>,
    chunks: Vec<&'a ChunkIndex>,
    next_chunk: usize,
    slots: Vec<Slot<'a>>,
    free_slots: Vec<usize>,
    /// Decompression buffers of released chunks, for the next ones.
    spare: Vec<Vec<u8>>,
    queue: BinaryHeap<Reverse<Queued>>,
    /// Messages queued while loading one chunk, committed only if the whole chunk is sound.
    loading: Vec<Queued>,
    loaded: u64,
    /// The slot of the message handed out last, released at the next step if it is spent.
    handed_out: Option<usize>,
    failed: bool,
    /// Threads decompressing the chunks after the first ([`Prefetch`]), started when the
    /// second is needed (a cursor that reads one chunk, or a part that is only peeked at,
    /// starts none).
    prefetch: Option<Prefetch>,
    /// How many threads [`Self::prefetch`] starts; 0: none, the cursor decompresses alone.
    prefetch_threads: usize,
}

impl<'a> IndexedCursor<'a> {
    pub(super) fn new(
        path: &'a Arc<Path>,
        source: &'a Arc<dyn ByteSource>,
        summary: &'a mcap::Summary,
        filter: &Filter,
        prefetch_threads: usize,
    ) -> Self {
        let channels: HashMap<u16, Known> = summary
            .channels
            .iter()
            .map(|(&id, channel)| {
                let known = Known {
                    wanted: filter.wants_topic(&channel.topic),
                    channel: Arc::clone(channel),
                };
                (id, known)
            })
            .collect();
        let mut chunks: Vec<&ChunkIndex> = summary
            .chunk_indexes
            .iter()
            .filter(|c| filter.start_ns.is_none_or(|s| c.message_end_time >= s))
            .filter(|c| filter.end_ns.is_none_or(|e| c.message_start_time < e))
            .filter(|c| {
                // Chunks written without message indexes may hold any channel, and a channel
                // declared only inside chunks is not known yet.
                c.message_index_offsets.is_empty()
                    || c.message_index_offsets.keys().any(|id| {
                        channels
                            .get(id)
                            .is_none_or(|k| k.wanted && may_hold_pick(filter, k, c))
                    })
            })
            .collect();
        chunks.sort_by_key(|c| (c.message_start_time, c.chunk_start_offset));
        let planned: Vec<_> = chunks
            .iter()
            .map(|c| c.chunk_start_offset..c.chunk_start_offset.saturating_add(c.chunk_length))
            .collect();
        source.plan(&planned);
        Self {
            path,
            source,
            filter: filter.clone(),
            channels,
            schemas: summary.schemas.clone(),
            chunks,
            next_chunk: 0,
            slots: Vec::new(),
            free_slots: Vec::new(),
            spare: Vec::new(),
            queue: BinaryHeap::new(),
            loading: Vec::new(),
            loaded: 0,
            handed_out: None,
            failed: false,
            prefetch: None,
            prefetch_threads,
        }
    }

    /// Log time of the next message, loading the chunks it may lie in; an error once.
    pub(super) fn peek_time(&mut self) -> Option<Result<u64, LogError>> {
        if self.failed {
            return None;
        }
        self.release_spent();
        while let Some(&chunk) = self.chunks.get(self.next_chunk) {
            if self
                .queue
                .peek()
                .is_some_and(|Reverse(q)| q.log_time_ns < chunk.message_start_time)
            {
                break;
            }
            self.next_chunk += 1;
            if let Err(e) = self.load(chunk) {
                self.failed = true;
                return Some(Err(e));
            }
        }
        self.queue.peek().map(|Reverse(q)| Ok(q.log_time_ns))
    }

    /// Hands out the message [`Self::peek_time`] found.
    pub(super) fn take(&mut self) -> Option<MessageView<'_>> {
        let Reverse(queued) = self.queue.pop()?;
        let slot = self.slots.get_mut(queued.slot)?;
        slot.remaining -= 1;
        self.handed_out = Some(queued.slot);
        let body = slot
            .bytes
            .get(queued.body_start..queued.body_start + queued.body_len)?;
        // Both were checked when the chunk was loaded.
        let (header, data) = chunk::message(body)?;
        let known = self.channels.get(&header.channel_id)?;
        Some(MessageView::new(&known.channel, self.path, &header, data))
    }

    fn release_spent(&mut self) {
        let Some(index) = self.handed_out.take() else {
            return;
        };
        if let Some(slot) = self.slots.get_mut(index)
            && slot.remaining == 0
        {
            let bytes = std::mem::replace(&mut slot.bytes, Cow::Borrowed(&[]));
            self.recycle(index, bytes);
        }
    }

    fn recycle(&mut self, index: usize, bytes: Cow<'a, [u8]>) {
        if let Cow::Owned(buffer) = bytes {
            match &self.prefetch {
                Some(prefetch) => prefetch.recycle(buffer),
                None if self.spare.len() < 2 => self.spare.push(buffer),
                None => {}
            }
        }
        self.free_slots.push(index);
    }

    /// `index`'s records: from the workers once the cursor is past its first chunk, starting
    /// them then, else decompressed here.
    fn chunk(&mut self, index: &ChunkIndex) -> Result<Cow<'a, [u8]>, LoadError> {
        let past_first = self.next_chunk > 1;
        if past_first && self.prefetch.is_none() && self.prefetch_threads > 0 {
            let rest = self.chunks[self.next_chunk - 1..]
                .iter()
                .map(|c| ChunkPlace::of(c))
                .collect();
            self.prefetch = Prefetch::start(self.source, rest, self.prefetch_threads);
        }
        match self.prefetch.as_mut().and_then(Prefetch::take) {
            Some(fetched) => fetched.map(Cow::Owned),
            None => {
                let source: &'a dyn ByteSource = self.source.as_ref();
                let buffer = self.spare.pop().unwrap_or_default();
                chunk_bytes(source, &ChunkPlace::of(index), buffer)
            }
        }
    }

    fn load(&mut self, index: &ChunkIndex) -> Result<(), LogError> {
        let path = self.path;
        let damaged = |reason: String| LogError::Damaged {
            path: path.to_path_buf(),
            damage: Damage::BadChunk {
                offset: index.chunk_start_offset,
                length: index.chunk_length,
                reason,
            },
        };
        let bytes = match self.chunk(index) {
            Ok(bytes) => bytes,
            Err(LoadError::Source(e)) => return Err(e),
            Err(LoadError::Damaged(reason)) => return Err(damaged(reason)),
        };
        let slot = self.free_slots.pop().unwrap_or(self.slots.len());
        self.loading.clear();
        if let Err(reason) = self.queue_records(&bytes, slot) {
            self.loading.clear();
            return Err(damaged(reason));
        }
        let remaining = self.loading.len();
        self.queue.extend(self.loading.drain(..).map(Reverse));
        let filled = Slot { bytes, remaining };
        if slot == self.slots.len() {
            self.slots.push(filled);
        } else if let Some(s) = self.slots.get_mut(slot) {
            *s = filled;
        }
        if remaining == 0 {
            let bytes = std::mem::replace(&mut self.slots[slot].bytes, Cow::Borrowed(&[]));
            self.recycle(slot, bytes);
        }
        Ok(())
    }

    /// Queues the wanted messages of one chunk's records into `loading`, declaring the schemas
    /// and channels it holds; records of other kinds (and unknown opcodes) are skipped, as the
    /// specification requires.
    fn queue_records(&mut self, bytes: &[u8], slot: usize) -> Result<(), String> {
        for (i, framed) in chunk::records(bytes).enumerate() {
            let framed = framed.map_err(str::to_owned)?;
            match framed.opcode {
                op::MESSAGE => {
                    let (header, _) = chunk::message(framed.body).ok_or_else(|| {
                        format!("message record {i} inside it is shorter than its fixed fields")
                    })?;
                    let wanted = self.channels.get(&header.channel_id).is_some_and(|k| {
                        k.wanted && self.filter.picked(&k.channel.topic, header.log_time)
                    });
                    if !wanted || !self.filter.wants_time(header.log_time) {
                        continue;
                    }
                    self.loaded += 1;
                    self.loading.push(Queued {
                        log_time_ns: header.log_time,
                        order: self.loaded,
                        slot,
                        body_start: framed.body_start,
                        body_len: framed.body.len(),
                    });
                }
                op::SCHEMA | op::CHANNEL => {
                    let record = chunk::parse_record(framed.opcode, framed.body)
                        .map_err(|e| format!("record {i} inside it: {e}"))?;
                    self.declare(record.into_owned());
                }
                _ => {}
            }
        }
        Ok(())
    }

    /// Learns a schema or channel that the summary did not repeat.
    fn declare(&mut self, record: Record<'static>) {
        match record {
            Record::Schema { header, data } => {
                self.schemas.entry(header.id).or_insert_with(|| {
                    Arc::new(mcap::Schema {
                        id: header.id,
                        name: header.name,
                        encoding: header.encoding,
                        data,
                    })
                });
            }
            Record::Channel(c) if !self.channels.contains_key(&c.id) => {
                let known = Known {
                    wanted: self.filter.wants_topic(&c.topic),
                    channel: Arc::new(mcap::Channel {
                        id: c.id,
                        topic: c.topic,
                        schema: self.schemas.get(&c.schema_id).cloned(),
                        message_encoding: c.message_encoding,
                        metadata: c.metadata,
                    }),
                };
                self.channels.insert(c.id, known);
            }
            _ => {}
        }
    }
}

/// Whether `chunk`'s time range can hold a message of `known`'s channel that the filter's
/// picks let through (any, for a channel without picks).
fn may_hold_pick(filter: &Filter, known: &Known, chunk: &ChunkIndex) -> bool {
    filter.picks.get(&known.channel.topic).is_none_or(|times| {
        times
            .range(chunk.message_start_time..=chunk.message_end_time)
            .next()
            .is_some()
    })
}

/// Where a chunk record lies in its file, as its chunk index says.
#[derive(Debug, Clone, Copy)]
pub(super) struct ChunkPlace {
    offset: u64,
    length: u64,
}

impl ChunkPlace {
    fn of(index: &ChunkIndex) -> Self {
        ChunkPlace {
            offset: index.chunk_start_offset,
            length: index.chunk_length,
        }
    }
}

/// Why a chunk's records could not be had.
#[derive(Debug)]
pub(super) enum LoadError {
    /// The source could not read its bytes.
    Source(LogError),
    /// Its bytes are not a sound chunk: the reason.
    Damaged(String),
}

/// The records of the chunk at `place`, decompressed (into `buffer`, its allocation reused)
/// and CRC-checked. A chunk stored uncompressed stays borrowed from a memory-mapped file; one
/// fetched into memory is decompressed into (or copied to) `buffer`.
pub(super) fn chunk_bytes<'s>(
    source: &'s dyn ByteSource,
    place: &ChunkPlace,
    buffer: Vec<u8>,
) -> Result<Cow<'s, [u8]>, LoadError> {
    if place
        .offset
        .checked_add(place.length)
        .is_none_or(|end| end > source.len())
    {
        return Err(LoadError::Damaged("the chunk is cut short".into()));
    }
    let record = source
        .read(place.offset, place.length)
        .map_err(LoadError::Source)?;
    match record {
        Cow::Borrowed(file) => {
            let (header, data) = chunk_record(file).map_err(LoadError::Damaged)?;
            chunk::uncompressed(&header, data, buffer).map_err(LoadError::Damaged)
        }
        Cow::Owned(fetched) => {
            let (header, data) = chunk_record(&fetched).map_err(LoadError::Damaged)?;
            chunk::uncompressed(&header, data, buffer)
                .map(|bytes| Cow::Owned(bytes.into_owned()))
                .map_err(LoadError::Damaged)
        }
    }
}

/// The chunk record in `record` (the bytes a chunk index says it spans): its header and its
/// compressed records, borrowed from it.
fn chunk_record(record: &[u8]) -> Result<(ChunkHeader, &[u8]), String> {
    let (opcode, body) = chunk::split_record(record).ok_or("the chunk is cut short")?;
    let Ok(Record::Chunk { header, .. }) = chunk::parse_record(opcode, body) else {
        return Err(format!(
            "the record there is not a readable chunk (opcode {opcode:#04x})"
        ));
    };
    // The records follow the compression string and the compressed size; padding may follow.
    let data_start = CHUNK_FIXED + 4 + header.compression.len() + 8;
    let data = usize::try_from(header.compressed_size)
        .ok()
        .and_then(|len| body.get(data_start..data_start.checked_add(len)?))
        .ok_or("the chunk's records are cut short")?;
    Ok((header, data))
}
