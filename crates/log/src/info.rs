//! `scanrig info`: what a recording holds — per topic type, count, rate, bytes, largest gap —
//! plus its metadata, attachments, recorder drop counts and any damage.
//!
//! It walks every record (see [`super::walk`]) rather than trusting the summary, so it reports
//! the same on a file cut short as on a finished one, and says which it is. A rosbag2 folder
//! is reported as one recording over all its storage files. A remote file (a URL, see
//! [`crate::source`]) is reported from its summary alone ([`FileInfo::from_summary`]), a few
//! kilobytes read however large it is.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use mcap::records::Record;
use serde::Serialize;

use super::reader::summary;
use super::walk::{Walked, Walker};
use super::{Filter, LogError};
use crate::chunk;
use crate::rosbag2::{Bag, Db3, Storage};
use crate::source::ByteSource;
use scanrig_core::contract::metadata;

/// The report on one file.
#[derive(Debug, Clone, Serialize)]
pub struct FileInfo {
    pub path: PathBuf,
    /// `mcap` for an MCAP file, `rosbag2 mcap` or `rosbag2 sqlite3` for a rosbag2 folder.
    pub storage: String,
    /// Bytes of every storage file.
    pub file_bytes: u64,
    pub profile: String,
    pub library: String,
    /// Every MCAP file ends with a summary section (indexed reading works); SQLite storage
    /// is indexed by SQLite itself.
    pub has_summary: bool,
    /// Every file was closed properly (MCAP: footer and end magic present) and nothing is
    /// damaged.
    pub complete: bool,
    pub messages: u64,
    pub start_ns: Option<u64>,
    pub end_ns: Option<u64>,
    pub duration_s: f64,
    pub topics: Vec<TopicInfo>,
    pub metadata: Vec<MetadataInfo>,
    pub attachments: Vec<AttachmentInfo>,
    /// Messages the recorder dropped, per topic (from `scanrig.drops`).
    pub drops: BTreeMap<String, u64>,
    /// Every damaged stretch, described.
    pub damage: Vec<String>,
    /// Read from the summary alone (a remote file): per-topic payload bytes, first and last
    /// times and gaps are not known (0 and none), a topic's rate is its count over the
    /// recording's span, and damage is not looked for.
    pub from_summary: bool,
}

/// One topic of a file.
#[derive(Debug, Clone, Serialize)]
pub struct TopicInfo {
    pub topic: String,
    pub schema: String,
    pub message_encoding: String,
    pub count: u64,
    /// Payload bytes (uncompressed).
    pub bytes: u64,
    /// Messages per second between the first and the last.
    pub rate_hz: f64,
    /// The longest time between two consecutive messages, s.
    pub largest_gap_s: f64,
    /// Log time at the start of the largest gap, ns.
    pub largest_gap_at_ns: Option<u64>,
    pub first_ns: Option<u64>,
    pub last_ns: Option<u64>,
}

#[derive(Debug, Clone, Serialize)]
pub struct MetadataInfo {
    pub name: String,
    pub entries: BTreeMap<String, String>,
}

#[derive(Debug, Clone, Serialize)]
pub struct AttachmentInfo {
    pub name: String,
    pub media_type: String,
    pub bytes: u64,
    pub log_time_ns: u64,
}

#[derive(Default)]
struct TopicTally {
    schema: String,
    message_encoding: String,
    bytes: u64,
    log_times_ns: Vec<u64>,
}

/// Reads `path` (an MCAP file, a rosbag2 folder, or a URL of a remote MCAP file) and reports
/// what it holds.
pub fn info(path: &Path) -> Result<FileInfo, LogError> {
    if crate::source::is_url(path) {
        return info_from_summary(crate::source::open(path)?.as_ref());
    }
    let mut tally = Tally::new(path);
    match Bag::open_if_bag(path)? {
        None => {
            tally.report.storage = MCAP_STORAGE.to_owned();
            tally.mcap_file(path)?;
        }
        Some(bag) => {
            tally.report.storage = format!("rosbag2 {}", bag.storage().identifier());
            for record in bag.metadata_records() {
                tally.metadata(record);
            }
            for file in bag.storage_files() {
                match bag.storage() {
                    Storage::Mcap => tally.mcap_file(&file)?,
                    Storage::Sqlite3 => tally.db3_file(&file)?,
                }
            }
        }
    }
    Ok(tally.finish())
}

/// `storage` of a plain MCAP file.
pub const MCAP_STORAGE: &str = "mcap";

/// What one report gathers over the storage files of a recording.
struct Tally {
    report: FileInfo,
    /// Every file so far was closed properly.
    all_complete: bool,
    tallies: BTreeMap<String, TopicTally>,
}

impl Tally {
    fn new(path: &Path) -> Self {
        Self {
            report: FileInfo {
                path: path.to_path_buf(),
                storage: String::new(),
                file_bytes: 0,
                profile: String::new(),
                library: String::new(),
                has_summary: true,
                complete: false,
                messages: 0,
                start_ns: None,
                end_ns: None,
                duration_s: 0.0,
                topics: Vec::new(),
                metadata: Vec::new(),
                attachments: Vec::new(),
                drops: BTreeMap::new(),
                damage: Vec::new(),
                from_summary: false,
            },
            all_complete: true,
            tallies: BTreeMap::new(),
        }
    }

    /// Walks every record of one MCAP file.
    fn mcap_file(&mut self, path: &Path) -> Result<(), LogError> {
        let bytes = super::map_file(path)?;
        let walker = Walker::new(&bytes).map_err(|reason| LogError::NotMcap {
            path: path.into(),
            reason,
        })?;
        self.report.file_bytes += bytes.len() as u64;
        let damage_before = self.report.damage.len();
        let mut schemas = BTreeMap::new();
        let mut channels: BTreeMap<u16, String> = BTreeMap::new();
        let mut footer_seen = false;
        let mut summary_seen = false;
        for walked in walker {
            let record = match walked {
                Walked::Record { record, .. } => record,
                Walked::Damage(damage) => {
                    self.report.damage.push(damage.to_string());
                    continue;
                }
            };
            match record {
                // A bag's files share one header; the first one's stands for all.
                Record::Header(h)
                    if self.report.profile.is_empty() && self.report.library.is_empty() =>
                {
                    self.report.profile = h.profile;
                    self.report.library = h.library;
                }
                Record::Schema { header, .. } => {
                    schemas.insert(header.id, header.name);
                }
                Record::Channel(c) => {
                    let tally = self.tallies.entry(c.topic.clone()).or_default();
                    tally.schema = schemas.get(&c.schema_id).cloned().unwrap_or_default();
                    tally.message_encoding = c.message_encoding;
                    channels.insert(c.id, c.topic);
                }
                Record::Message { header, data } => {
                    let Some(topic) = channels.get(&header.channel_id) else {
                        self.report.damage.push(format!(
                            "a message names channel {} that the file never declares",
                            header.channel_id
                        ));
                        continue;
                    };
                    self.message(topic, data.len(), header.log_time);
                }
                Record::Metadata(m) => self.metadata(m),
                Record::Attachment { header, data, .. } => {
                    self.report.attachments.push(AttachmentInfo {
                        name: header.name,
                        media_type: header.media_type,
                        bytes: data.len() as u64,
                        log_time_ns: header.log_time,
                    })
                }
                Record::Footer(f) => {
                    footer_seen = true;
                    summary_seen = f.summary_start != 0;
                }
                _ => {}
            }
        }
        self.report.has_summary &= summary_seen;
        self.all_complete &= footer_seen
            && self.report.damage.len() == damage_before
            && bytes.ends_with(super::walk::MAGIC);
        Ok(())
    }

    /// Reads every row of one rosbag2 `.db3` file.
    fn db3_file(&mut self, path: &Path) -> Result<(), LogError> {
        let db = Db3::open(path)?;
        self.report.file_bytes += std::fs::metadata(path)
            .map_err(|source| LogError::Io {
                path: path.to_path_buf(),
                source,
            })?
            .len();
        for channel in db.channels() {
            let tally = self.tallies.entry(channel.topic.clone()).or_default();
            tally.schema = channel
                .schema
                .as_ref()
                .map(|s| s.name.clone())
                .unwrap_or_default();
            tally.message_encoding = channel.message_encoding.clone();
        }
        let mut pages = db.pages(&Filter::default());
        loop {
            let page = pages.next_page();
            if page.is_empty() {
                return Ok(());
            }
            for message in page {
                match message {
                    Ok(m) => self.message(m.topic(), m.data.len(), m.log_time_ns),
                    Err(e) => {
                        self.report.damage.push(e.to_string());
                        self.all_complete = false;
                    }
                }
            }
        }
    }

    fn message(&mut self, topic: &str, bytes: usize, log_time_ns: u64) {
        if let Some(tally) = self.tallies.get_mut(topic) {
            tally.bytes += bytes as u64;
            tally.log_times_ns.push(log_time_ns);
        }
    }

    fn metadata(&mut self, m: mcap::records::Metadata) {
        if m.name == metadata::DROPS {
            for (topic, count) in &m.metadata {
                *self.report.drops.entry(topic.clone()).or_default() += count.parse().unwrap_or(0);
            }
        }
        self.report.metadata.push(MetadataInfo {
            name: m.name,
            entries: m.metadata,
        });
    }

    fn finish(self) -> FileInfo {
        let mut report = self.report;
        report.complete = self.all_complete && report.damage.is_empty();
        report.topics = self
            .tallies
            .into_iter()
            .map(|(topic, tally)| topic_info(topic, tally))
            .collect();
        report.messages = report.topics.iter().map(|t| t.count).sum();
        report.start_ns = report.topics.iter().filter_map(|t| t.first_ns).min();
        report.end_ns = report.topics.iter().filter_map(|t| t.last_ns).max();
        if let (Some(start), Some(end)) = (report.start_ns, report.end_ns) {
            report.duration_s = (end - start) as f64 * 1e-9;
        }
        report
    }
}

/// The report on the MCAP file `source` from its header record and summary alone, never its
/// chunks: a few requests however large the file, for a file in object storage or a
/// catalogue of many. A file without a summary (cut short, or written without one) is
/// reported with `has_summary` false and nothing else known.
pub fn info_from_summary(source: &dyn ByteSource) -> Result<FileInfo, LogError> {
    let path = source.name();
    summary::check_magic(source)?;
    let mut tally = Tally::new(path);
    tally.report.storage = MCAP_STORAGE.to_owned();
    tally.report.file_bytes = source.len();
    tally.report.from_summary = true;
    if let Some(Record::Header(h)) = header_record(source)? {
        tally.report.profile = h.profile;
        tally.report.library = h.library;
    }
    let Some(found) = summary::read(source)? else {
        tally.report.has_summary = false;
        tally.all_complete = false;
        return Ok(tally.finish());
    };
    let (metadata, _) = summary::side_records(source, Some(&found))?;
    for record in metadata {
        tally.metadata(record);
    }
    tally.report.attachments = found
        .attachment_indexes
        .iter()
        .map(|a| AttachmentInfo {
            name: a.name.clone(),
            media_type: a.media_type.clone(),
            bytes: a.data_size,
            log_time_ns: a.log_time,
        })
        .collect();
    let mut report = tally.finish();
    let stats = found.stats.unwrap_or_default();
    if stats.message_count > 0 {
        report.messages = stats.message_count;
        report.start_ns = Some(stats.message_start_time);
        report.end_ns = Some(stats.message_end_time);
        report.duration_s = stats
            .message_end_time
            .saturating_sub(stats.message_start_time) as f64
            * 1e-9;
    }
    let mut topics: BTreeMap<String, TopicInfo> = BTreeMap::new();
    for (id, channel) in &found.channels {
        let count = stats.channel_message_counts.get(id).copied().unwrap_or(0);
        let topic = topics
            .entry(channel.topic.clone())
            .or_insert_with(|| TopicInfo {
                topic: channel.topic.clone(),
                schema: channel
                    .schema
                    .as_ref()
                    .map(|s| s.name.clone())
                    .unwrap_or_default(),
                message_encoding: channel.message_encoding.clone(),
                count: 0,
                bytes: 0,
                rate_hz: 0.0,
                largest_gap_s: 0.0,
                largest_gap_at_ns: None,
                first_ns: None,
                last_ns: None,
            });
        topic.count += count;
    }
    report.topics = topics.into_values().collect();
    for topic in &mut report.topics {
        if report.duration_s > 0.0 {
            topic.rate_hz = topic.count as f64 / report.duration_s;
        }
    }
    Ok(report)
}

/// The header record, the first after the opening magic.
fn header_record(source: &dyn ByteSource) -> Result<Option<Record<'static>>, LogError> {
    let at = super::walk::MAGIC.len() as u64;
    let prefix = chunk::RECORD_PREFIX as u64;
    if source.len() < at + prefix {
        return Ok(None);
    }
    let framing = source.read(at, prefix)?;
    let length = framing
        .get(1..9)
        .and_then(|l| l.try_into().ok())
        .map_or(0, u64::from_le_bytes);
    if framing.first() != Some(&mcap::records::op::HEADER) || at + prefix + length > source.len() {
        return Ok(None);
    }
    let body = source.read(at + prefix, length)?;
    Ok(chunk::parse_record(mcap::records::op::HEADER, &body)
        .ok()
        .map(Record::into_owned))
}

fn topic_info(topic: String, mut tally: TopicTally) -> TopicInfo {
    tally.log_times_ns.sort_unstable();
    let times = &tally.log_times_ns;
    let (largest_gap_ns, gap_at) = times
        .windows(2)
        .map(|w| (w[1] - w[0], w[0]))
        .max_by_key(|(gap, _)| *gap)
        .map_or((0, None), |(gap, at)| (gap, Some(at)));
    let span_s = match (times.first(), times.last()) {
        (Some(first), Some(last)) if last > first => (last - first) as f64 * 1e-9,
        _ => 0.0,
    };
    TopicInfo {
        topic,
        schema: tally.schema,
        message_encoding: tally.message_encoding,
        count: times.len() as u64,
        bytes: tally.bytes,
        rate_hz: if span_s > 0.0 {
            (times.len() - 1) as f64 / span_s
        } else {
            0.0
        },
        largest_gap_s: largest_gap_ns as f64 * 1e-9,
        largest_gap_at_ns: gap_at,
        first_ns: times.first().copied(),
        last_ns: times.last().copied(),
    }
}
