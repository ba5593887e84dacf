//! Camera images' log times and stamps from a file's [`image_stamps`] record, checked
//! against the file's own message indexes, without reading an image.

use std::collections::BTreeSet;

use mcap::records::{Record, op};

use super::{Filter, McapPart};
use crate::chunk::{self, RECORD_PREFIX};
use crate::{LogError, image_stamps};

/// `(log time, stamp)` of the images on `topics` that `filter`'s times select, in the order
/// the reader hands them out; `None` when the part has no record that agrees with its
/// message indexes, or images of two topics share a log time (their order would be the
/// chunks', which the record does not hold).
pub(super) fn part_stamps(
    part: &McapPart,
    topics: &BTreeSet<&str>,
    filter: &Filter,
) -> Result<Option<Vec<(u64, i64)>>, LogError> {
    let Some(summary) = &part.summary else {
        return Ok(None);
    };
    let mut indexed: Vec<(&str, Vec<u64>)> = Vec::new();
    for channel in summary.channels.values() {
        if topics.contains(channel.topic.as_str()) {
            let Some(times) = logged_times(part, summary, channel.id, filter)? else {
                return Ok(None);
            };
            indexed.push((channel.topic.as_str(), times));
        }
    }
    if indexed.iter().all(|(_, times)| times.is_empty()) {
        return Ok(Some(Vec::new()));
    }
    let (metadata, _) = part.side_records()?;
    for record in metadata.iter().filter(|m| m.name == image_stamps::RECORD) {
        if let Some(stamps) = agreeing(&record.metadata, &indexed, filter) {
            return Ok(Some(stamps));
        }
    }
    Ok(None)
}

/// The record's stamps of every indexed topic, if each topic's log times are the message
/// indexes' (as multisets), merged in log-time order.
fn agreeing(
    record: &std::collections::BTreeMap<String, String>,
    indexed: &[(&str, Vec<u64>)],
    filter: &Filter,
) -> Option<Vec<(u64, i64)>> {
    let mut merged: Vec<(u64, i64, usize)> = Vec::new();
    for (rank, (topic, times)) in indexed.iter().enumerate() {
        let mut stamps = match record.get(*topic) {
            Some(text) => image_stamps::decode(text)?,
            None => Vec::new(),
        };
        stamps.retain(|&(log_ns, _)| filter.wants_time(log_ns));
        let mut logged: Vec<u64> = stamps.iter().map(|&(log_ns, _)| log_ns).collect();
        logged.sort_unstable();
        if logged != *times {
            return None;
        }
        merged.extend(stamps.into_iter().map(|(log, stamp)| (log, stamp, rank)));
    }
    // Written order within a topic, log-time order over all: the reader's.
    merged.sort_by_key(|&(log_ns, ..)| log_ns);
    let tie_across_topics = merged
        .windows(2)
        .any(|w| w[0].0 == w[1].0 && w[0].2 != w[1].2);
    (!tie_across_topics).then(|| {
        merged
            .into_iter()
            .map(|(log, stamp, _)| (log, stamp))
            .collect()
    })
}

/// The log times `filter` selects of every message of `channel`, ascending, from the message
/// index records the chunk indexes point at (no chunk is read); `None` if one of those is
/// no message index record (the chunks themselves then tell what is wrong).
fn logged_times(
    part: &McapPart,
    summary: &mcap::Summary,
    channel: u16,
    filter: &Filter,
) -> Result<Option<Vec<u64>>, LogError> {
    let mut times = Vec::new();
    for chunk in &summary.chunk_indexes {
        let Some(&offset) = chunk.message_index_offsets.get(&channel) else {
            continue;
        };
        let prefix = part.source.read(offset, RECORD_PREFIX as u64)?;
        let length = u64::from_le_bytes(prefix[1..].try_into().unwrap_or_default());
        let body = part.source.read(offset + RECORD_PREFIX as u64, length)?;
        let entries = match chunk::parse_record(prefix[0], &body) {
            Ok(Record::MessageIndex(index)) if prefix[0] == op::MESSAGE_INDEX => index.records,
            _ => return Ok(None),
        };
        times.extend(
            entries
                .iter()
                .map(|e| e.log_time)
                .filter(|&t| filter.wants_time(t)),
        );
    }
    times.sort_unstable();
    Ok(Some(times))
}
