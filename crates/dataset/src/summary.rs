//! An MCAP file's summary read with ranged requests: the footer, the summary section and the
//! metadata records it indexes — a few kilobytes however large the file, so the catalogue
//! describes recordings in a bucket without downloading them.
//!
//! ```text
//! … data … | summary section (schemas, channels, statistics, indexes) | footer | magic
//!                                                                        ↑ 29 bytes, then 8
//! ```

use std::collections::BTreeMap;

use mcap::records::{Metadata, Record};
use object_store::ObjectStoreExt;
use object_store::path::Path as ObjectPath;

use crate::error::DatasetError;
use crate::store::Store;

/// The MCAP magic bytes that end a finished file.
const MAGIC: &[u8; 8] = b"\x89MCAP0\r\n";
/// Opcode, length and body (summary start, summary offset start, CRC) of the footer.
const FOOTER_BYTES: u64 = 1 + 8 + 8 + 8 + 4;
const OP_FOOTER: u8 = 0x02;

/// What a recording's summary says.
#[derive(Debug, Clone, Default)]
pub struct RecordingSummary {
    pub messages: u64,
    pub start_ns: Option<u64>,
    pub end_ns: Option<u64>,
    /// Messages per topic.
    pub topics: BTreeMap<String, u64>,
    /// Every metadata record, read through the summary's metadata index.
    pub metadata: Vec<Metadata>,
}

impl RecordingSummary {
    /// The entries of the first metadata record named `name`.
    pub fn entries(&self, name: &str) -> Option<&BTreeMap<String, String>> {
        self.metadata
            .iter()
            .find(|m| m.name == name)
            .map(|m| &m.metadata)
    }
}

/// Reads the summary of the `size`-byte MCAP object; None when the file has none (it was
/// cut short, or written without one).
pub async fn read(
    store: &Store,
    object: &ObjectPath,
    size: u64,
) -> Result<Option<RecordingSummary>, DatasetError> {
    let bad = |reason: String| DatasetError::Store {
        location: store.location.to_string(),
        message: format!("{object}: {reason}"),
    };
    let Some(footer_start) = size.checked_sub(FOOTER_BYTES + MAGIC.len() as u64) else {
        return Ok(None);
    };
    let range = |r| async {
        store
            .store
            .get_range(object, r)
            .await
            .map_err(|e| store.error(Some(object.as_ref()), e))
    };
    let tail = range(footer_start..size).await?;
    if !tail.ends_with(MAGIC) || tail.first() != Some(&OP_FOOTER) {
        return Ok(None);
    }
    let summary_start = u64_at(&tail, 9).ok_or_else(|| bad("a footer too short".into()))?;
    if summary_start == 0 || summary_start >= footer_start {
        return Ok(None);
    }
    let section = range(summary_start..footer_start).await?;
    let mut summary = RecordingSummary::default();
    let mut channels: BTreeMap<u16, String> = BTreeMap::new();
    let mut metadata_ranges = Vec::new();
    let mut counts = BTreeMap::new();
    let mut at = 0usize;
    while at < section.len() {
        let op = section[at];
        let length = u64_at(&section, at + 1).ok_or_else(|| {
            bad(format!(
                "summary record at byte {} cut short",
                summary_start + at as u64
            ))
        })?;
        let body_start = at + 9;
        let body_end = usize::try_from(length)
            .ok()
            .and_then(|l| body_start.checked_add(l))
            .filter(|&end| end <= section.len())
            .ok_or_else(|| {
                bad(format!(
                    "summary record at byte {} overruns the section",
                    summary_start + at as u64
                ))
            })?;
        let record = mcap::parse_record(op, &section[body_start..body_end]).map_err(|e| {
            bad(format!(
                "summary record at byte {}: {e}",
                summary_start + at as u64
            ))
        })?;
        match record {
            Record::Channel(c) => {
                channels.insert(c.id, c.topic);
            }
            Record::Statistics(s) => {
                summary.messages = s.message_count;
                if s.message_count > 0 {
                    summary.start_ns = Some(s.message_start_time);
                    summary.end_ns = Some(s.message_end_time);
                }
                counts = s.channel_message_counts;
            }
            Record::MetadataIndex(index) => {
                metadata_ranges.push(index.offset..index.offset + index.length)
            }
            _ => {}
        }
        at = body_end;
    }
    for (id, topic) in channels {
        *summary.topics.entry(topic).or_default() += counts.get(&id).copied().unwrap_or(0);
    }
    let records = store
        .store
        .get_ranges(object, &metadata_ranges)
        .await
        .map_err(|e| store.error(Some(object.as_ref()), e))?;
    for (bytes, range) in records.iter().zip(&metadata_ranges) {
        let parsed = match bytes.first() {
            Some(&op) if bytes.len() >= 9 => mcap::parse_record(op, &bytes[9..]).ok(),
            _ => None,
        };
        match parsed {
            Some(Record::Metadata(m)) => summary.metadata.push(m),
            _ => {
                return Err(bad(format!(
                    "no metadata record at byte {} as the index says",
                    range.start
                )));
            }
        }
    }
    Ok(Some(summary))
}

fn u64_at(bytes: &[u8], at: usize) -> Option<u64> {
    let field: [u8; 8] = bytes.get(at..at + 8)?.try_into().ok()?;
    Some(u64::from_le_bytes(field))
}
