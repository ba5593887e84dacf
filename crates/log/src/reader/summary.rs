//! What the reader learns of an MCAP file before reading messages, through a
//! [`ByteSource`]: the summary section (found from the footer), whether the data section
//! holds messages the chunk indexes cannot find, and the metadata records and attachments.
//! A file with a complete summary costs the footer, the summary section, the records between
//! chunks and the indexed metadata records and attachments: a few kilobytes, however large it
//! is.
//!
//! ```text
//! magic | header | … chunks, message indexes, metadata, attachments … | data end
//!       | summary section (schemas, channels, statistics, indexes) | footer | magic
//! ```

use std::ops::Range;

use mcap::records::{Metadata, op};
use mcap::sans_io::summary_reader::{SummaryReadEvent, SummaryReader, SummaryReaderOptions};

use super::side;
use crate::source::ByteSource;
use crate::walk::{self, NotMcap};
use crate::{LogError, chunk};

/// Checks that `source` starts like an MCAP file.
pub(crate) fn check_magic(source: &dyn ByteSource) -> Result<(), LogError> {
    let not_mcap = |reason| LogError::NotMcap {
        path: source.name().to_path_buf(),
        reason,
    };
    if source.is_empty() {
        return Err(not_mcap(NotMcap::Empty));
    }
    let start = source.read(0, (walk::MAGIC.len() as u64).min(source.len()))?;
    if !start.starts_with(walk::MAGIC) {
        return Err(not_mcap(NotMcap::BadMagic));
    }
    Ok(())
}

/// The summary of a finished file (it ends with the magic); None for a file cut short or
/// written without one.
pub(crate) fn read(source: &dyn ByteSource) -> Result<Option<mcap::Summary>, LogError> {
    let size = source.len();
    let magic = walk::MAGIC.len() as u64;
    if size < 2 * magic || *source.read(size - magic, magic)? != walk::MAGIC[..] {
        return Ok(None);
    }
    let mcap_error = |source_error| LogError::Mcap {
        path: source.name().to_path_buf(),
        source: source_error,
    };
    let mut reader =
        SummaryReader::new_with_options(SummaryReaderOptions::default().with_file_size(size));
    let mut pos = 0u64;
    while let Some(event) = reader.next_event() {
        match event.map_err(mcap_error)? {
            SummaryReadEvent::ReadRequest(n) => {
                let len = (n as u64).min(size.saturating_sub(pos));
                let bytes = source.read(pos, len)?;
                reader.insert(n)[..bytes.len()].copy_from_slice(&bytes);
                reader.notify_read(bytes.len());
                pos += bytes.len() as u64;
            }
            SummaryReadEvent::SeekRequest(to) => {
                pos = match to {
                    std::io::SeekFrom::Start(at) => Some(at),
                    std::io::SeekFrom::End(back) => size.checked_add_signed(back),
                    std::io::SeekFrom::Current(by) => pos.checked_add_signed(by),
                }
                .filter(|&at| at <= size)
                .ok_or_else(|| mcap_error(mcap::McapError::UnexpectedEof))?;
                reader.notify_seeked(pos);
            }
        }
    }
    Ok(reader.finish())
}

/// Whether the data section holds messages outside chunks, which chunk indexes cannot find
/// (the specification allows both in one file). Only the stretches between the records the
/// summary indexes (chunks with their message indexes, metadata, attachments) are read —
/// the header, schemas and channels, the data end — and stepped over record by record. A
/// framing error counts as yes, so the record walk reads (and reports) it.
pub(crate) fn messages_outside_chunks(
    source: &dyn ByteSource,
    summary: &mcap::Summary,
    summary_start: u64,
) -> Result<bool, LogError> {
    let gaps = unindexed(summary, walk::MAGIC.len() as u64..summary_start);
    source.plan(&gaps);
    for gap in gaps {
        let bytes = source.read(gap.start, gap.end - gap.start)?;
        for framed in chunk::records(&bytes) {
            match framed {
                Ok(f) if f.opcode == op::MESSAGE => return Ok(true),
                Ok(f) if f.opcode == op::DATA_END || f.opcode == op::FOOTER => break,
                Ok(_) => {}
                Err(_) => return Ok(true),
            }
        }
    }
    Ok(false)
}

/// The stretches of `data` that no index of `summary` covers, in file order.
fn unindexed(summary: &mcap::Summary, data: Range<u64>) -> Vec<Range<u64>> {
    let mut covered: Vec<Range<u64>> = summary
        .chunk_indexes
        .iter()
        .map(|c| {
            let end = c.chunk_start_offset.saturating_add(c.chunk_length);
            c.chunk_start_offset..end.saturating_add(c.message_index_length)
        })
        .chain(
            summary
                .metadata_indexes
                .iter()
                .map(|m| m.offset..m.offset.saturating_add(m.length)),
        )
        .chain(
            summary
                .attachment_indexes
                .iter()
                .map(|a| a.offset..a.offset.saturating_add(a.length)),
        )
        .collect();
    covered.sort_by_key(|r| r.start);
    let mut gaps = Vec::new();
    let mut at = data.start;
    for range in covered {
        if range.start > at {
            gaps.push(at..range.start.min(data.end));
        }
        at = at.max(range.end);
    }
    if at < data.end {
        gaps.push(at..data.end);
    }
    gaps.retain(|g| g.start < g.end);
    gaps
}

/// Where the summary section starts, from the footer (0: none).
pub(crate) fn summary_start(source: &dyn ByteSource) -> Result<u64, LogError> {
    // Footer: opcode, length, summary start, summary offset start, CRC; then the magic.
    const FOOTER_AND_MAGIC: u64 = 1 + 8 + 8 + 8 + 4 + 8;
    let Some(at) = source.len().checked_sub(FOOTER_AND_MAGIC) else {
        return Ok(0);
    };
    let footer = source.read(at, FOOTER_AND_MAGIC)?;
    Ok(footer
        .get(9..17)
        .and_then(|field| field.try_into().ok())
        .map_or(0, u64::from_le_bytes))
}

/// The metadata records and attachments of one file, in file order: through the summary's
/// indexes when it indexes every one (its statistics say how many there are), else by
/// stepping over the record framing of the whole data section.
pub(crate) fn side_records(
    source: &dyn ByteSource,
    summary: Option<&mcap::Summary>,
) -> Result<(Vec<Metadata>, Vec<mcap::Attachment<'static>>), LogError> {
    let indexed = summary.filter(|s| {
        s.stats.as_ref().is_some_and(|st| {
            st.metadata_count as usize == s.metadata_indexes.len()
                && st.attachment_count as usize == s.attachment_indexes.len()
        })
    });
    let Some(summary) = indexed else {
        let found = side::side_records(&source.read(0, source.len())?);
        return Ok((found.metadata, found.attachments));
    };
    let mut ranges: Vec<(Range<u64>, u8)> = summary
        .metadata_indexes
        .iter()
        .map(|m| (m.offset..m.offset.saturating_add(m.length), op::METADATA))
        .chain(
            summary
                .attachment_indexes
                .iter()
                .map(|a| (a.offset..a.offset.saturating_add(a.length), op::ATTACHMENT)),
        )
        .collect();
    ranges.sort_by_key(|(r, _)| r.start);
    source.plan(&ranges.iter().map(|(r, _)| r.clone()).collect::<Vec<_>>());
    let mut found = side::SideRecords::default();
    for (range, expected) in ranges {
        let bytes = source.read(range.start, range.end - range.start)?;
        let record = chunk::split_record(&bytes)
            .filter(|(opcode, _)| *opcode == expected)
            .and_then(|(opcode, body)| chunk::parse_record(opcode, body).ok());
        if !record.is_some_and(|r| found.add(r)) {
            return Err(LogError::Damaged {
                path: source.name().to_path_buf(),
                damage: walk::Damage::BadRecord {
                    offset: range.start,
                    opcode: expected,
                    reason: "not the record the summary's index says is there".into(),
                },
            });
        }
    }
    Ok((found.metadata, found.attachments))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_stretches_between_indexed_records_are_found() {
        let mut summary = mcap::Summary::default();
        summary.chunk_indexes.push(mcap::records::ChunkIndex {
            message_start_time: 0,
            message_end_time: 0,
            chunk_start_offset: 100,
            chunk_length: 50,
            message_index_offsets: Default::default(),
            message_index_length: 10,
            compression: String::new(),
            compressed_size: 0,
            uncompressed_size: 0,
        });
        summary.metadata_indexes.push(mcap::records::MetadataIndex {
            offset: 160,
            length: 40,
            name: "m".into(),
        });
        assert_eq!(unindexed(&summary, 8..300), vec![8..100, 200..300]);
        assert_eq!(unindexed(&summary, 8..200), vec![8..100]);
    }
}
