//! `scanrig info`: what a recording holds — per topic type, count, rate, bytes, largest gap —
//! plus its metadata, attachments, recorder drop counts and any damage.
//!
//! It walks every record (see [`super::walk`]) rather than trusting the summary, so it reports
//! the same on a file cut short as on a finished one, and says which it is.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use mcap::records::Record;
use serde::Serialize;

use super::LogError;
use super::walk::{Walked, Walker};
use scanrig_core::contract::metadata;

/// The report on one file.
#[derive(Debug, Clone, Serialize)]
pub struct FileInfo {
    pub path: PathBuf,
    pub file_bytes: u64,
    pub profile: String,
    pub library: String,
    /// The file ends with a summary section (indexed reading works).
    pub has_summary: bool,
    /// The file was closed properly: footer and end magic present, no damage.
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

/// Reads `path` and reports what it holds.
pub fn info(path: &Path) -> Result<FileInfo, LogError> {
    let bytes = super::map_file(path)?;
    let walker = Walker::new(&bytes).map_err(|reason| LogError::NotMcap {
        path: path.into(),
        reason,
    })?;
    let mut report = FileInfo {
        path: path.to_path_buf(),
        file_bytes: bytes.len() as u64,
        profile: String::new(),
        library: String::new(),
        has_summary: false,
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
    };
    let mut schemas = BTreeMap::new();
    let mut channels: BTreeMap<u16, String> = BTreeMap::new();
    let mut tallies: BTreeMap<String, TopicTally> = BTreeMap::new();
    let mut footer_seen = false;
    for walked in walker {
        let record = match walked {
            Walked::Record { record, .. } => record,
            Walked::Damage(damage) => {
                report.damage.push(damage.to_string());
                continue;
            }
        };
        match record {
            Record::Header(h) => {
                report.profile = h.profile;
                report.library = h.library;
            }
            Record::Schema { header, .. } => {
                schemas.insert(header.id, header.name);
            }
            Record::Channel(c) => {
                let tally = tallies.entry(c.topic.clone()).or_default();
                tally.schema = schemas.get(&c.schema_id).cloned().unwrap_or_default();
                tally.message_encoding = c.message_encoding;
                channels.insert(c.id, c.topic);
            }
            Record::Message { header, data } => {
                let Some(tally) = channels
                    .get(&header.channel_id)
                    .and_then(|t| tallies.get_mut(t))
                else {
                    report.damage.push(format!(
                        "a message names channel {} that the file never declares",
                        header.channel_id
                    ));
                    continue;
                };
                tally.bytes += data.len() as u64;
                tally.log_times_ns.push(header.log_time);
            }
            Record::Metadata(m) => {
                if m.name == metadata::DROPS {
                    for (topic, count) in &m.metadata {
                        *report.drops.entry(topic.clone()).or_default() +=
                            count.parse().unwrap_or(0);
                    }
                }
                report.metadata.push(MetadataInfo {
                    name: m.name,
                    entries: m.metadata,
                });
            }
            Record::Attachment { header, data, .. } => report.attachments.push(AttachmentInfo {
                name: header.name,
                media_type: header.media_type,
                bytes: data.len() as u64,
                log_time_ns: header.log_time,
            }),
            Record::Footer(f) => {
                footer_seen = true;
                report.has_summary = f.summary_start != 0;
            }
            _ => {}
        }
    }
    report.complete =
        footer_seen && report.damage.is_empty() && bytes.ends_with(super::walk::MAGIC);
    report.topics = tallies
        .into_iter()
        .map(|(topic, tally)| topic_info(topic, tally))
        .collect();
    report.messages = report.topics.iter().map(|t| t.count).sum();
    report.start_ns = report.topics.iter().filter_map(|t| t.first_ns).min();
    report.end_ns = report.topics.iter().filter_map(|t| t.last_ns).max();
    if let (Some(start), Some(end)) = (report.start_ns, report.end_ns) {
        report.duration_s = (end - start) as f64 * 1e-9;
    }
    Ok(report)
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
