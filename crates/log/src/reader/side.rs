//! A recording's metadata records and attachments, found by stepping over the record framing
//! of each file's data section: chunks are jumped over (they cannot hold either), so this
//! costs one step per top-level record and no decompression.

use mcap::records::{Metadata, Record, op};

use crate::{chunk, walk};

/// The metadata records and attachments of one MCAP file, in file order. A file cut short
/// yields those before the cut (`info` reports the damage).
pub(super) fn side_records(file: &[u8]) -> (Vec<Metadata>, Vec<mcap::Attachment<'static>>) {
    let mut metadata = Vec::new();
    let mut attachments = Vec::new();
    let data = file.get(walk::MAGIC.len()..).unwrap_or_default();
    for framed in chunk::records(data) {
        let Ok(framed) = framed else { break };
        match framed.opcode {
            op::METADATA | op::ATTACHMENT => {}
            op::DATA_END | op::FOOTER => break,
            _ => continue,
        }
        match chunk::parse_record(framed.opcode, framed.body) {
            Ok(Record::Metadata(m)) => metadata.push(m),
            Ok(Record::Attachment { header, data, .. }) => attachments.push(mcap::Attachment {
                log_time: header.log_time,
                create_time: header.create_time,
                name: header.name,
                media_type: header.media_type,
                data: data.into_owned().into(),
            }),
            _ => {}
        }
    }
    (metadata, attachments)
}
