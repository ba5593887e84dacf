//! `scanrig recover`: salvage a recording cut short (power loss, SIGKILL, a full disk) into a
//! valid, indexed MCAP, keeping the input's profile and library fields (scanrig's own for a
//! file scanrig wrote).
//!
//! Everything [`super::walk`] can read — schemas, channels, messages of intact chunks,
//! metadata, attachments — is written again through [`LogWriter`], which gives the new file
//! its summary. What could not be read is reported: a torn tail, chunks whose CRC or
//! compression is broken, messages whose channel record was lost.

use std::collections::HashMap;
use std::path::Path;

use mcap::records::Record;

use super::walk::{Damage, Walked, Walker};
use super::writer::{
    AttachmentTimes, ChannelId, FileHeader, LogWriter, MessageTimes, WriterOptions,
};
use super::{LogError, map_file};

/// What [`recover`] salvaged and what it could not.
#[derive(Debug, Clone, Default, serde::Serialize)]
pub struct RecoveryReport {
    pub messages: u64,
    pub channels: u64,
    pub metadata: u64,
    pub attachments: u64,
    /// Damaged stretches of the input's data section, described.
    pub damage: Vec<String>,
    /// Damage after the data section: only the summary, which the output rebuilds.
    pub summary_damage: Vec<String>,
    /// Bytes of the input that no salvaged record came from.
    pub bytes_lost: u64,
    /// Messages dropped because their channel was never declared in what survived.
    pub orphan_messages: u64,
    /// The input's data section was complete (its DataEnd record survived).
    pub data_end_seen: bool,
}

impl RecoveryReport {
    /// Whether anything of the recording may be missing from the output.
    pub fn lost_anything(&self) -> bool {
        !self.damage.is_empty() || self.orphan_messages > 0 || !self.data_end_seen
    }

    /// Whether the output holds anything at all.
    pub fn salvaged_anything(&self) -> bool {
        self.messages + self.metadata + self.attachments > 0
    }
}

/// Salvages `input` into `output` (which must not exist yet).
pub fn recover(input: &Path, output: &Path) -> Result<RecoveryReport, LogError> {
    let map = map_file(input)?;
    let walker = Walker::new(&map).map_err(|reason| LogError::NotMcap {
        path: input.into(),
        reason,
    })?;
    let options = WriterOptions {
        header: kept_header(&map),
        ..WriterOptions::default()
    };
    let writer = LogWriter::create(output, options)?;
    let mut report = RecoveryReport::default();
    let mut schemas: HashMap<u16, (String, String, Vec<u8>)> = HashMap::new();
    let mut channels: HashMap<u16, ChannelId> = HashMap::new();
    for walked in walker {
        let record = match walked {
            Walked::Record { record, .. } => record,
            Walked::Damage(damage) if report.data_end_seen => {
                report.summary_damage.push(damage.to_string());
                continue;
            }
            Walked::Damage(damage) => {
                report.bytes_lost += damaged_bytes(&damage, map.len() as u64);
                report.damage.push(damage.to_string());
                continue;
            }
        };
        match record {
            Record::Schema { header, data } => {
                schemas.insert(header.id, (header.name, header.encoding, data.into_owned()));
            }
            Record::Channel(c) => {
                if channels.contains_key(&c.id) {
                    continue; // repeated in the summary section
                }
                let schema = schemas
                    .get(&c.schema_id)
                    .map(|(n, e, d)| (n.as_str(), e.as_str(), d.as_slice()));
                let id =
                    writer.add_raw_channel(&c.topic, schema, &c.message_encoding, c.metadata)?;
                channels.insert(c.id, id);
                report.channels += 1;
            }
            Record::Message { header, data } => {
                let Some(&channel) = channels.get(&header.channel_id) else {
                    report.orphan_messages += 1;
                    continue;
                };
                let times = MessageTimes {
                    log_time_ns: header.log_time,
                    publish_time_ns: header.publish_time,
                };
                writer.write_raw(channel, Some(header.sequence), times, &data)?;
                report.messages += 1;
            }
            Record::Metadata(m) => {
                writer.write_metadata(&m.name, m.metadata)?;
                report.metadata += 1;
            }
            Record::Attachment { header, data, .. } => {
                let times = AttachmentTimes {
                    log_time_ns: header.log_time,
                    create_time_ns: header.create_time,
                };
                writer.attach_with_times(&header.name, &header.media_type, times, &data)?;
                report.attachments += 1;
            }
            Record::DataEnd(_) => report.data_end_seen = true,
            // Summary-section records repeat what the data section held; the writer makes
            // them anew.
            _ => {}
        }
    }
    writer.finish()?;
    Ok(report)
}

/// The header the output keeps: the input's profile and library, unless scanrig wrote the
/// input (then this scanrig's), or its header record is lost.
fn kept_header(file: &[u8]) -> FileHeader {
    let first = Walker::new(file).ok().and_then(|mut w| w.next());
    match first {
        Some(Walked::Record {
            record: Record::Header(h),
            ..
        }) => {
            let input = FileHeader {
                profile: h.profile,
                library: h.library,
            };
            if input.is_scanrig() {
                FileHeader::default()
            } else {
                input
            }
        }
        _ => FileHeader::default(),
    }
}

fn damaged_bytes(damage: &Damage, file_len: u64) -> u64 {
    match damage {
        Damage::Truncated { offset, .. } => file_len.saturating_sub(*offset),
        Damage::BadChunk { length, .. } => *length,
        Damage::BadRecord { .. } => 0,
    }
}
