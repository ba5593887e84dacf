//! Writing recordings: a `ros2`-profile MCAP writer with a crash-safety flush policy and
//! optional rotation into numbered parts.
//!
//! MCAP writes each chunk in place and only patches its length when the chunk closes, so a
//! crash loses the open chunk and nothing before it. [`LogWriter`] bounds that loss in time: a
//! background thread closes the open chunk and `fsync`s the file every
//! [`WriterOptions::flush_interval`] whether or not messages keep arriving, so a killed
//! recorder loses at most about one interval of data.
//!
//! Camera images (`sensor_msgs/msg/Image` and `CompressedImage`) are written in chunks that
//! hold no other channel's messages: a message of the other kind closes the open chunk. They
//! are nearly all of a recording's bytes and most readers want few of them (`process` one
//! frame a sweep) or none (the first pass), and the indexed reader decompresses only the
//! chunks that can hold a wanted message. Closing a file writes the images' log times and
//! stamps into its [`image_stamps`](crate::image_stamps) record, so that choosing frames by
//! time needs none of those chunks either.
//!
//! With [`Rotation`], the recording is split into `OUT_0001.mcap`, `OUT_0002.mcap`, … . The
//! check runs before each message is written, so every message lands in exactly one part, and
//! every part is self-describing: it repeats the channels, metadata and attachments.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::marker::PhantomData;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Condvar, Mutex, MutexGuard};
use std::thread::JoinHandle;
use std::time::Duration;

use super::{LogError, MESSAGE_ENCODING, PROFILE, SCHEMA_ENCODING};
use crate::image_stamps;
use crate::msg::builtin_interfaces::Time;
use crate::msg::sensor_msgs::{CompressedImage, Image};
use crate::msg::{self, RosMessage};

/// How a [`LogWriter`] chunks, flushes and rotates.
#[derive(Debug, Clone)]
pub struct WriterOptions {
    /// Uncompressed bytes after which a chunk is closed anyway. Larger chunks compress better;
    /// the flush timer bounds crash loss independently of this.
    pub chunk_size: u64,
    /// The longest an open chunk stays unsynced. The data contract asks for at most 0.5 s.
    pub flush_interval: Duration,
    /// Split the recording into numbered parts.
    pub rotation: Option<Rotation>,
    /// Replace an existing file instead of refusing (outputs, never raw recordings).
    pub overwrite: bool,
    /// How the chunks are compressed. zstd level 3 (zstd's default) keeps up with laser,
    /// servo and compressed images on a small laptop; raw camera frames at high rates outrun
    /// it (zstd manages ~40 MB/s on noisy pixels here), so such recordings are written with
    /// LZ4 or uncompressed and can be compressed later.
    pub compression: ChunkCompression,
    /// The header's profile and library fields: scanrig's own (`ros2`, `scanrig VERSION`)
    /// unless a file written elsewhere is copied (`recover` keeps the input's).
    pub header: FileHeader,
}

/// The compression of a file's chunks: the three the MCAP specification names.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ChunkCompression {
    /// zstd at this level (1 fast ... 22 small).
    Zstd(u32),
    /// LZ4 frames: several times faster than zstd to write and to read, larger files.
    Lz4,
    /// Stored as they are.
    None,
}

impl ChunkCompression {
    /// The `mcap` crate's compression and level for this choice.
    fn mcap(self) -> (Option<mcap::Compression>, u32) {
        match self {
            Self::Zstd(level) => (Some(mcap::Compression::Zstd), level),
            Self::Lz4 => (Some(mcap::Compression::Lz4), 0),
            Self::None => (None, 0),
        }
    }
}

/// The two fields of an MCAP header record.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FileHeader {
    pub profile: String,
    pub library: String,
}

impl FileHeader {
    /// The library field of every file scanrig writes.
    pub const LIBRARY: &str = concat!("scanrig ", env!("CARGO_PKG_VERSION"));

    /// Whether a file with this header was written by scanrig (any version).
    pub fn is_scanrig(&self) -> bool {
        self.library.starts_with("scanrig ")
    }
}

impl Default for FileHeader {
    fn default() -> Self {
        Self {
            profile: PROFILE.to_owned(),
            library: Self::LIBRARY.to_owned(),
        }
    }
}

impl Default for WriterOptions {
    fn default() -> Self {
        Self {
            chunk_size: 4 << 20,
            flush_interval: Duration::from_millis(500),
            rotation: None,
            overwrite: false,
            compression: ChunkCompression::Zstd(3),
            header: FileHeader::default(),
        }
    }
}

/// When to start a new part. Either limit, or both; a part always holds at least one message.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Rotation {
    /// Start a new part once this part's bytes (on disk plus the open chunk) reach this.
    pub max_bytes: Option<u64>,
    /// Start a new part once a message's log time is this far past the part's first message.
    pub max_duration_ns: Option<u64>,
}

/// A channel of a [`LogWriter`], for raw (already encoded) messages.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct ChannelId(usize);

/// A channel of a [`LogWriter`] carrying messages of type `T`.
#[derive(Debug)]
pub struct Channel<T> {
    id: ChannelId,
    _type: PhantomData<fn(&T)>,
}

impl<T> Clone for Channel<T> {
    fn clone(&self) -> Self {
        *self
    }
}
impl<T> Copy for Channel<T> {}

impl<T> Channel<T> {
    /// The untyped channel, e.g. to write bytes already encoded as `T`.
    pub fn id(&self) -> ChannelId {
        self.id
    }
}

/// Log and publish time of a message, ns on the host base, and its sequence number (the
/// writer numbers typed messages itself; raw writes keep theirs, e.g. when recovering).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct MessageTimes {
    pub log_time_ns: u64,
    pub publish_time_ns: u64,
}

/// A channel as registered, so every part can declare it again.
#[derive(Debug, Clone)]
struct ChannelSpec {
    topic: String,
    schema: Option<SchemaSpec>,
    message_encoding: String,
    metadata: BTreeMap<String, String>,
}

impl ChannelSpec {
    /// Whether the channel carries camera images, which get chunks of their own.
    fn carries_images(&self) -> bool {
        self.schema.as_ref().is_some_and(|s| {
            [Image::TYPE_NAME, CompressedImage::TYPE_NAME].contains(&s.name.as_str())
        })
    }
}

#[derive(Debug, Clone)]
struct SchemaSpec {
    name: String,
    encoding: String,
    data: Vec<u8>,
}

#[derive(Debug, Clone)]
struct AttachmentSpec {
    name: String,
    media_type: String,
    times: AttachmentTimes,
    data: Vec<u8>,
}

/// An attachment's two times (ns): when it was recorded and when its contents were created
/// (0: not known).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct AttachmentTimes {
    pub log_time_ns: u64,
    pub create_time_ns: u64,
}

/// A `ros2`-profile MCAP writer with a flush timer and rotation; see the module docs.
///
/// Methods take `&self`: the writer is internally locked so its flush thread can run beside
/// the thread that writes.
pub struct LogWriter {
    shared: Arc<Shared>,
    flusher: Option<JoinHandle<()>>,
}

struct Shared {
    state: Mutex<State>,
    wake: Condvar,
}

struct State {
    base: PathBuf,
    options: WriterOptions,
    part: Option<Part>,
    finished_parts: Vec<PathBuf>,
    next_part_number: u32,
    channels: Vec<ChannelSpec>,
    sequences: Vec<u32>,
    metadata: Vec<mcap::records::Metadata>,
    attachments: Vec<AttachmentSpec>,
    poisoned: Option<String>,
    closing: bool,
    bytes_flushed_before_part: u64,
    scratch: Vec<u8>,
}

/// One open output file.
struct Part {
    path: PathBuf,
    writer: mcap::Writer<BufWriter<File>>,
    /// A second handle on the same file, for `fsync` and its length.
    file: File,
    channel_ids: Vec<u16>,
    first_log_time_ns: Option<u64>,
    bytes_on_disk: u64,
    bytes_since_flush: u64,
    dirty: bool,
    /// Whether the open chunk holds camera images (`None`: no chunk open, or not known).
    open_chunk_images: Option<bool>,
    /// Each image topic's `(log time, stamp)`s so far, for the part's
    /// [`image_stamps`](crate::image_stamps) record; `None` once an image's stamp could not be
    /// read (bytes copied from elsewhere), which leaves the record out.
    image_stamps: Option<BTreeMap<String, image_stamps::Stamps>>,
}

impl LogWriter {
    /// Creates the recording at `path` (or its first part, with rotation).
    pub fn create(path: impl AsRef<Path>, options: WriterOptions) -> Result<Self, LogError> {
        let flush_interval = options.flush_interval;
        let mut state = State {
            base: path.as_ref().to_path_buf(),
            options,
            part: None,
            finished_parts: Vec::new(),
            next_part_number: 1,
            channels: Vec::new(),
            sequences: Vec::new(),
            metadata: Vec::new(),
            attachments: Vec::new(),
            poisoned: None,
            closing: false,
            bytes_flushed_before_part: 0,
            scratch: Vec::new(),
        };
        state.open_part()?;
        let shared = Arc::new(Shared {
            state: Mutex::new(state),
            wake: Condvar::new(),
        });
        let flusher = {
            let shared = Arc::clone(&shared);
            std::thread::Builder::new()
                .name("mcap-flush".into())
                .spawn(move || shared.flush_periodically(flush_interval))
                .map_err(|source| LogError::Io {
                    path: path.as_ref().to_path_buf(),
                    source,
                })?
        };
        Ok(Self {
            shared,
            flusher: Some(flusher),
        })
    }

    /// Registers a channel for messages of type `T` on `topic`, with `T`'s schema.
    pub fn add_channel<T: RosMessage>(&self, topic: &str) -> Result<Channel<T>, LogError> {
        let schema = SchemaSpec {
            name: T::TYPE_NAME.to_owned(),
            encoding: SCHEMA_ENCODING.to_owned(),
            data: msg::definition(T::TYPE_NAME)?.into_bytes(),
        };
        let id = self.add_raw_channel(
            topic,
            Some((&schema.name, &schema.encoding, &schema.data)),
            MESSAGE_ENCODING,
            BTreeMap::new(),
        )?;
        Ok(Channel {
            id,
            _type: PhantomData,
        })
    }

    /// Registers a channel with any schema (`(name, encoding, data)`) and message encoding, as
    /// a file written elsewhere declares it.
    pub fn add_raw_channel(
        &self,
        topic: &str,
        schema: Option<(&str, &str, &[u8])>,
        message_encoding: &str,
        metadata: BTreeMap<String, String>,
    ) -> Result<ChannelId, LogError> {
        let spec = ChannelSpec {
            topic: topic.to_owned(),
            schema: schema.map(|(name, encoding, data)| SchemaSpec {
                name: name.to_owned(),
                encoding: encoding.to_owned(),
                data: data.to_vec(),
            }),
            message_encoding: message_encoding.to_owned(),
            metadata,
        };
        let mut state = self.shared.lock();
        let part = state.writable()?;
        let mcap_id = declare_channel(&mut part.writer, &spec).map_err(|e| state.poison(e))?;
        if let Some(part) = state.part.as_mut() {
            part.channel_ids.push(mcap_id);
        }
        state.channels.push(spec);
        state.sequences.push(0);
        Ok(ChannelId(state.channels.len() - 1))
    }

    /// Encodes `msg` and writes it to `channel`.
    pub fn write<T: RosMessage>(
        &self,
        channel: Channel<T>,
        times: MessageTimes,
        msg: &T,
    ) -> Result<(), LogError> {
        let mut state = self.shared.lock();
        let mut scratch = std::mem::take(&mut state.scratch);
        let encoded = msg::cdr::encode_into(msg, &mut scratch);
        let result = match encoded {
            Ok(()) => state.write_message(channel.id, None, times, &scratch),
            Err(e) => Err(LogError::Poisoned {
                path: state.base.clone(),
                reason: e.to_string(),
            }),
        };
        state.scratch = scratch;
        result
    }

    /// Writes bytes already encoded for `channel`; `sequence` None numbers it like typed writes.
    pub fn write_raw(
        &self,
        channel: ChannelId,
        sequence: Option<u32>,
        times: MessageTimes,
        data: &[u8],
    ) -> Result<(), LogError> {
        self.shared
            .lock()
            .write_message(channel, sequence, times, data)
    }

    /// Writes a metadata record (into every part). An [`image_stamps`] record copied from
    /// another file is dropped: each file gets its own when it is closed.
    pub fn write_metadata(
        &self,
        name: &str,
        entries: BTreeMap<String, String>,
    ) -> Result<(), LogError> {
        if name == image_stamps::RECORD {
            return Ok(());
        }
        let record = mcap::records::Metadata {
            name: name.to_owned(),
            metadata: entries,
        };
        let mut state = self.shared.lock();
        let part = state.writable()?;
        part.writer
            .write_metadata(&record)
            .map_err(|e| state.poison(e))?;
        state.metadata.push(record);
        Ok(())
    }

    /// Writes an attachment created when it is recorded (into every part).
    pub fn attach(
        &self,
        name: &str,
        media_type: &str,
        log_time_ns: u64,
        data: &[u8],
    ) -> Result<(), LogError> {
        let times = AttachmentTimes {
            log_time_ns,
            create_time_ns: log_time_ns,
        };
        self.attach_with_times(name, media_type, times, data)
    }

    /// Writes an attachment with both its times (into every part).
    pub fn attach_with_times(
        &self,
        name: &str,
        media_type: &str,
        times: AttachmentTimes,
        data: &[u8],
    ) -> Result<(), LogError> {
        let spec = AttachmentSpec {
            name: name.to_owned(),
            media_type: media_type.to_owned(),
            times,
            data: data.to_vec(),
        };
        let mut state = self.shared.lock();
        let part = state.writable()?;
        write_attachment(&mut part.writer, &spec).map_err(|e| state.poison(e))?;
        state.attachments.push(spec);
        Ok(())
    }

    /// Closes the open chunk and syncs it to disk now.
    pub fn flush(&self) -> Result<(), LogError> {
        self.shared.lock().flush()
    }

    /// Bytes on disk so far, over all parts, as of the last flush (at most one flush interval
    /// old). Never decreases, so rates computed from it are never negative.
    pub fn bytes_written(&self) -> u64 {
        let state = self.shared.lock();
        state.bytes_flushed_before_part + state.part.as_ref().map_or(0, |p| p.bytes_on_disk)
    }

    /// Writes the summary and closes the file; returns the paths of every part written.
    pub fn finish(mut self) -> Result<Vec<PathBuf>, LogError> {
        self.stop_flusher();
        let mut state = self.shared.lock();
        state.close_part()?;
        if let Some(reason) = state.poisoned.clone() {
            return Err(LogError::Poisoned {
                path: state.base.clone(),
                reason,
            });
        }
        Ok(std::mem::take(&mut state.finished_parts))
    }

    fn stop_flusher(&mut self) {
        self.shared.lock().closing = true;
        self.shared.wake.notify_all();
        if let Some(flusher) = self.flusher.take() {
            // The flusher only returns; a panic there has already poisoned nothing we need.
            let _ = flusher.join();
        }
    }
}

impl Drop for LogWriter {
    /// A writer dropped without [`LogWriter::finish`] (an early return on error) still writes
    /// its summary, so the file stays indexed.
    fn drop(&mut self) {
        if self.flusher.is_some() {
            self.stop_flusher();
            let _ = self.shared.lock().close_part();
        }
    }
}

impl Shared {
    fn lock(&self) -> MutexGuard<'_, State> {
        // A panic while holding the lock leaves a state whose file is at worst mid-chunk;
        // carrying on to finish it is better than losing the summary.
        self.state
            .lock()
            .unwrap_or_else(|poisoned| poisoned.into_inner())
    }

    fn flush_periodically(&self, interval: Duration) {
        let mut state = self.lock();
        while !state.closing {
            state = match self.wake.wait_timeout(state, interval) {
                Ok((guard, _)) => guard,
                Err(poisoned) => poisoned.into_inner().0,
            };
            if !state.closing && state.poisoned.is_none() {
                // An error poisons the writer; the next write reports it to the caller.
                let _ = state.flush();
            }
        }
    }
}

impl State {
    fn writable(&mut self) -> Result<&mut Part, LogError> {
        if let Some(reason) = &self.poisoned {
            return Err(LogError::Poisoned {
                path: self.base.clone(),
                reason: reason.clone(),
            });
        }
        let path = self.base.clone();
        self.part.as_mut().ok_or_else(|| LogError::Poisoned {
            path,
            reason: "already finished".into(),
        })
    }

    /// Records the first error: the writer refuses further writes rather than limp on.
    fn poison(&mut self, error: impl std::fmt::Display) -> LogError {
        let path = self
            .part
            .as_ref()
            .map_or_else(|| self.base.clone(), |p| p.path.clone());
        let reason = error.to_string();
        self.poisoned.get_or_insert_with(|| reason.clone());
        LogError::Poisoned { path, reason }
    }

    fn write_message(
        &mut self,
        channel: ChannelId,
        sequence: Option<u32>,
        times: MessageTimes,
        data: &[u8],
    ) -> Result<(), LogError> {
        self.rotate_if_due(times.log_time_ns)?;
        let counter = self
            .sequences
            .get_mut(channel.0)
            .ok_or_else(|| LogError::Poisoned {
                path: self.base.clone(),
                reason: format!("channel {} was not added to this writer", channel.0),
            })?;
        let sequence = sequence.unwrap_or(*counter);
        *counter = counter.wrapping_add(1);
        let images = self.channels[channel.0].carries_images();
        let part = self.writable()?;
        if part.open_chunk_images.is_some_and(|open| open != images)
            && let Err(e) = part.writer.flush()
        {
            return Err(self.poison(e));
        }
        let topic = images.then(|| self.channels[channel.0].topic.clone());
        let part = self.writable()?;
        part.open_chunk_images = Some(images);
        if let Some(topic) = topic {
            part.note_image(topic, times.log_time_ns, data);
        }
        let header = mcap::records::MessageHeader {
            channel_id: part.channel_ids[channel.0],
            sequence,
            log_time: times.log_time_ns,
            publish_time: times.publish_time_ns,
        };
        if let Err(e) = part.writer.write_to_known_channel(&header, data) {
            return Err(self.poison(e));
        }
        part.first_log_time_ns.get_or_insert(times.log_time_ns);
        part.bytes_since_flush += data.len() as u64 + 31;
        part.dirty = true;
        Ok(())
    }

    fn rotate_if_due(&mut self, log_time_ns: u64) -> Result<(), LogError> {
        let Some(rotation) = self.options.rotation else {
            return Ok(());
        };
        let Some(part) = &self.part else {
            return Ok(());
        };
        let Some(first) = part.first_log_time_ns else {
            return Ok(());
        };
        let size = part.bytes_on_disk + part.bytes_since_flush;
        let due = rotation.max_bytes.is_some_and(|max| size >= max)
            || rotation
                .max_duration_ns
                .is_some_and(|max| log_time_ns.saturating_sub(first) >= max);
        if due {
            self.close_part()?;
            self.open_part()?;
        }
        Ok(())
    }

    fn flush(&mut self) -> Result<(), LogError> {
        let part = self.writable()?;
        if !part.dirty {
            return Ok(());
        }
        let flushed = part
            .writer
            .flush()
            .map_err(|e| e.to_string())
            .and_then(|()| part.file.sync_data().map_err(|e| e.to_string()))
            .and_then(|()| {
                part.file
                    .metadata()
                    .map(|m| m.len())
                    .map_err(|e| e.to_string())
            });
        match flushed {
            Ok(len) => {
                part.bytes_on_disk = len;
                part.bytes_since_flush = 0;
                part.dirty = false;
                part.open_chunk_images = None;
                Ok(())
            }
            Err(e) => Err(self.poison(e)),
        }
    }

    fn part_path(&self, number: u32) -> PathBuf {
        if self.options.rotation.is_none() {
            return self.base.clone();
        }
        let name = self
            .base
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        let stem = name.strip_suffix(".mcap").unwrap_or(&name);
        self.base.with_file_name(format!("{stem}_{number:04}.mcap"))
    }

    fn open_part(&mut self) -> Result<(), LogError> {
        let path = self.part_path(self.next_part_number);
        let io_error = |source| LogError::Io {
            path: path.clone(),
            source,
        };
        let file = if self.options.overwrite {
            File::create(&path)
        } else {
            File::create_new(&path)
        };
        let file = file.map_err(|source| match source.kind() {
            std::io::ErrorKind::AlreadyExists => LogError::Exists { path: path.clone() },
            _ => io_error(source),
        })?;
        let sync_handle = file.try_clone().map_err(io_error)?;
        let mcap_error = |source| LogError::Mcap {
            path: path.clone(),
            source,
        };
        let (compression, level) = self.options.compression.mcap();
        let mut writer = mcap::WriteOptions::new()
            .profile(&self.options.header.profile)
            .library(&self.options.header.library)
            .compression(compression)
            .compression_level(level)
            .chunk_size(Some(self.options.chunk_size))
            .create(BufWriter::new(file))
            .map_err(mcap_error)?;
        let mut channel_ids = Vec::with_capacity(self.channels.len());
        for spec in &self.channels {
            channel_ids.push(declare_channel(&mut writer, spec).map_err(mcap_error)?);
        }
        for record in &self.metadata {
            writer.write_metadata(record).map_err(mcap_error)?;
        }
        for spec in &self.attachments {
            write_attachment(&mut writer, spec).map_err(mcap_error)?;
        }
        self.next_part_number += 1;
        self.part = Some(Part {
            path,
            writer,
            file: sync_handle,
            channel_ids,
            first_log_time_ns: None,
            bytes_on_disk: 0,
            bytes_since_flush: 0,
            dirty: true,
            open_chunk_images: None,
            image_stamps: Some(BTreeMap::new()),
        });
        Ok(())
    }

    /// Writes the open part's summary, syncs it and moves it to the finished list.
    fn close_part(&mut self) -> Result<(), LogError> {
        let Some(mut part) = self.part.take() else {
            return Ok(());
        };
        let stamps = match part.image_stamps.take() {
            Some(topics) if !topics.is_empty() => Some(mcap::records::Metadata {
                name: image_stamps::RECORD.to_owned(),
                metadata: image_stamps::encode(&topics),
            }),
            _ => None,
        };
        let closed = stamps
            .map_or(Ok(()), |record| part.writer.write_metadata(&record))
            .and_then(|()| part.writer.finish().map(|_| ()))
            .map_err(|e| e.to_string())
            .and_then(|()| part.file.sync_all().map_err(|e| e.to_string()));
        self.bytes_flushed_before_part += part.file.metadata().map_or(0, |m| m.len());
        self.finished_parts.push(part.path.clone());
        match closed {
            Ok(()) => Ok(()),
            Err(e) => {
                self.part = None;
                let reason = e.clone();
                self.poisoned.get_or_insert(e);
                Err(LogError::Poisoned {
                    path: part.path,
                    reason,
                })
            }
        }
    }
}

impl Part {
    /// Notes an image written on `topic` for the image-stamps record.
    fn note_image(&mut self, topic: String, log_time_ns: u64, data: &[u8]) {
        let stamp = msg::decode_leading::<Time>(data, Time::TYPE_NAME);
        match (self.image_stamps.as_mut(), stamp) {
            (Some(topics), Ok(stamp)) => topics
                .entry(topic)
                .or_default()
                .push((log_time_ns, stamp.as_nanos())),
            _ => self.image_stamps = None,
        }
    }
}

fn declare_channel(
    writer: &mut mcap::Writer<BufWriter<File>>,
    spec: &ChannelSpec,
) -> mcap::McapResult<u16> {
    let schema_id = match &spec.schema {
        Some(s) => writer.add_schema(&s.name, &s.encoding, &s.data)?,
        None => 0,
    };
    writer.add_channel(
        schema_id,
        &spec.topic,
        &spec.message_encoding,
        &spec.metadata,
    )
}

fn write_attachment(
    writer: &mut mcap::Writer<BufWriter<File>>,
    spec: &AttachmentSpec,
) -> mcap::McapResult<()> {
    writer.attach(&mcap::Attachment {
        log_time: spec.times.log_time_ns,
        create_time: spec.times.create_time_ns,
        name: spec.name.clone(),
        media_type: spec.media_type.clone(),
        data: std::borrow::Cow::Borrowed(&spec.data),
    })
}
