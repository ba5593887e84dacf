//! A recording's metadata records and attachments: [`SideRecords`] collects them, owned, from
//! whichever records a reader finds them in. [`side_records`] finds them by stepping over
//! the record framing of a file's data section: chunks are jumped over (they cannot hold
//! either), so this costs one step per top-level record and no decompression.

use mcap::records::{Metadata, Record, op};

use crate::{chunk, walk};

/// Metadata records and attachments, in the order they were added.
#[derive(Default)]
pub(super) struct SideRecords {
    pub metadata: Vec<Metadata>,
    pub attachments: Vec<mcap::Attachment<'static>>,
}

impl SideRecords {
    /// Keeps `record` (an owned copy of an attachment's bytes) if it is a metadata record or
    /// an attachment; false for any other record.
    pub fn add(&mut self, record: Record<'_>) -> bool {
        match record {
            Record::Metadata(m) => self.metadata.push(m),
            Record::Attachment { header, data, .. } => self.attachments.push(mcap::Attachment {
                log_time: header.log_time,
                create_time: header.create_time,
                name: header.name,
                media_type: header.media_type,
                data: data.into_owned().into(),
            }),
            _ => return false,
        }
        true
    }
}

/// The metadata records and attachments of one MCAP file, in file order. A file cut short
/// yields those before the cut (`info` reports the damage).
pub(super) fn side_records(file: &[u8]) -> SideRecords {
    let mut found = SideRecords::default();
    let data = file.get(walk::MAGIC.len()..).unwrap_or_default();
    for framed in chunk::records(data) {
        let Ok(framed) = framed else { break };
        match framed.opcode {
            op::METADATA | op::ATTACHMENT => {}
            op::DATA_END | op::FOOTER => break,
            _ => continue,
        }
        if let Ok(record) = chunk::parse_record(framed.opcode, framed.body) {
            found.add(record);
        }
    }
    found
}
