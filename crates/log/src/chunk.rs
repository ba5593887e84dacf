//! The chunk codec, without I/O: a chunk's bytes decompressed (none, `zstd` or `lz4`, the three
//! compressions of the MCAP specification), checked against the chunk's CRC, and the records
//! framed inside them.
//!
//! The reader and the damage-tolerant walk share it, so both accept exactly the same chunks
//! and say the same about a broken one.

use std::borrow::Cow;
use std::io::Read as _;

use mcap::records::{ChunkHeader, MessageHeader, Record, op};

/// Bytes of a record's opcode + length prefix.
pub(crate) const RECORD_PREFIX: usize = 9;

/// Bytes of a message record's fixed fields: channel id, sequence, log time, publish time.
const MESSAGE_HEADER: usize = 2 + 4 + 8 + 8;

/// A chunk's records decompressed and CRC-checked: borrowed from the file when the chunk is
/// stored uncompressed, else decompressed into `buffer` (cleared first, its allocation reused).
pub(crate) fn uncompressed<'d>(
    header: &ChunkHeader,
    data: &'d [u8],
    buffer: Vec<u8>,
) -> Result<Cow<'d, [u8]>, String> {
    let expected = usize::try_from(header.uncompressed_size).map_err(|_| {
        format!(
            "uncompressed size {} is too large",
            header.uncompressed_size
        )
    })?;
    let bytes = match header.compression.as_str() {
        "" => Cow::Borrowed(data),
        "zstd" => Cow::Owned(unzstd(data, expected, buffer)?),
        "lz4" => Cow::Owned(unlz4(data, expected, buffer)?),
        other => {
            return Err(format!(
                "compression \"{other}\" is not one of the specification's (zstd, lz4 or none)"
            ));
        }
    };
    if bytes.len() != expected {
        return Err(format!(
            "decompressed to {} bytes, the header says {expected}",
            bytes.len()
        ));
    }
    if header.uncompressed_crc != 0 {
        let crc = crc32fast::hash(&bytes);
        if crc != header.uncompressed_crc {
            return Err(format!(
                "CRC mismatch (stored {:#010x}, computed {crc:#010x})",
                header.uncompressed_crc
            ));
        }
    }
    Ok(bytes)
}

/// Refuses a size no compressed input of `compressed` bytes can expand to, so a lying size
/// field cannot make the reader allocate it. `max_ratio` is the format's own limit.
fn check_bound(expected: usize, compressed: usize, max_ratio: usize) -> Result<(), String> {
    let bound = compressed.saturating_mul(max_ratio).max(1 << 20);
    if expected > bound {
        return Err(format!(
            "uncompressed size {expected} cannot come from {compressed} bytes"
        ));
    }
    Ok(())
}

fn unzstd(data: &[u8], expected: usize, mut buffer: Vec<u8>) -> Result<Vec<u8>, String> {
    // zstd frames cannot expand beyond 32 KiB per input byte.
    check_bound(expected, data.len(), 32_768)?;
    buffer.clear();
    buffer.reserve(expected);
    zstd::bulk::Decompressor::new()
        .and_then(|mut d| d.decompress_to_buffer(data, &mut buffer))
        .map_err(|e| format!("zstd: {e}"))?;
    Ok(buffer)
}

fn unlz4(data: &[u8], expected: usize, mut buffer: Vec<u8>) -> Result<Vec<u8>, String> {
    // An LZ4 sequence expands at most 255-fold.
    check_bound(expected, data.len(), 256)?;
    buffer.clear();
    buffer.reserve(expected);
    let decoder = lz4::Decoder::new(data).map_err(|e| format!("lz4: {e}"))?;
    // One byte beyond the expected size tells a chunk longer than its header says.
    decoder
        .take(expected as u64 + 1)
        .read_to_end(&mut buffer)
        .map_err(|e| format!("lz4: {e}"))?;
    Ok(buffer)
}

/// One record framed inside a chunk (or any run of records).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Framed<'b> {
    pub opcode: u8,
    pub body: &'b [u8],
    /// Where `body` starts in the run of records.
    pub body_start: usize,
}

/// The records of `bytes`, in order; an error ends the run.
pub(crate) fn records(bytes: &[u8]) -> Records<'_> {
    Records {
        rest: bytes,
        offset: 0,
    }
}

pub(crate) struct Records<'b> {
    rest: &'b [u8],
    /// Where `rest` starts in the run.
    offset: usize,
}

impl<'b> Iterator for Records<'b> {
    type Item = Result<Framed<'b>, &'static str>;

    fn next(&mut self) -> Option<Self::Item> {
        if self.rest.is_empty() {
            return None;
        }
        let Some((opcode, body)) = split_record(self.rest) else {
            self.rest = &[];
            return Some(Err("a record inside it is cut short"));
        };
        let body_start = self.offset + RECORD_PREFIX;
        self.rest = &self.rest[RECORD_PREFIX + body.len()..];
        self.offset = body_start + body.len();
        Some(Ok(Framed {
            opcode,
            body,
            body_start,
        }))
    }
}

/// Splits the record at the start of `bytes` into opcode and body, or None if it is cut short.
pub(crate) fn split_record(bytes: &[u8]) -> Option<(u8, &[u8])> {
    let (prefix, after) = bytes.split_first_chunk::<RECORD_PREFIX>()?;
    let (&opcode, length) = prefix.split_first()?;
    let length = u64::from_le_bytes(length.try_into().ok()?);
    let body = usize::try_from(length)
        .ok()
        .and_then(|len| after.get(..len))?;
    Some((opcode, body))
}

/// Parses one record's body with `mcap`, first refusing what `mcap` 0.26 would panic on
/// rather than reject: an attachment whose body ends before its CRC (it slices the body
/// at its length minus four).
pub(crate) fn parse_record(opcode: u8, body: &[u8]) -> Result<Record<'_>, String> {
    if opcode == op::ATTACHMENT && !attachment_holds_its_crc(body) {
        return Err("the attachment ends before its CRC".into());
    }
    mcap::parse_record(opcode, body).map_err(|e| e.to_string())
}

/// Whether an attachment body is long enough for its fields up to the data length, the data
/// and the CRC: log and create time, name, media type, data length, data, CRC.
fn attachment_holds_its_crc(body: &[u8]) -> bool {
    let string_end = |at: usize| -> Option<usize> {
        let len = body.get(at..at + 4)?;
        let len = u32::from_le_bytes(len.try_into().ok()?) as usize;
        at.checked_add(4)?.checked_add(len)
    };
    let fields_end = string_end(16)
        .and_then(string_end)
        .and_then(|at| at.checked_add(8));
    fields_end.is_some_and(|end| end.saturating_add(4) <= body.len())
}

/// A message record's fixed fields and its payload, read in place (the hot path of reading:
/// no allocation, no copy). None if the body is shorter than the fixed fields.
pub(crate) fn message(body: &[u8]) -> Option<(MessageHeader, &[u8])> {
    let (fixed, data) = body.split_first_chunk::<MESSAGE_HEADER>()?;
    let (channel_id, fixed) = fixed.split_first_chunk::<2>()?;
    let (sequence, fixed) = fixed.split_first_chunk::<4>()?;
    let (log_time, publish_time) = fixed.split_first_chunk::<8>()?;
    let header = MessageHeader {
        channel_id: u16::from_le_bytes(*channel_id),
        sequence: u32::from_le_bytes(*sequence),
        log_time: u64::from_le_bytes(*log_time),
        publish_time: u64::from_le_bytes(publish_time.try_into().ok()?),
    };
    Some((header, data))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn header(compression: &str, data: &[u8], uncompressed: &[u8]) -> ChunkHeader {
        ChunkHeader {
            message_start_time: 0,
            message_end_time: 0,
            uncompressed_size: uncompressed.len() as u64,
            uncompressed_crc: crc32fast::hash(uncompressed),
            compression: compression.to_owned(),
            compressed_size: data.len() as u64,
        }
    }

    fn lz4_frame(bytes: &[u8]) -> Vec<u8> {
        let mut encoder = lz4::EncoderBuilder::new().build(Vec::new()).unwrap();
        std::io::Write::write_all(&mut encoder, bytes).unwrap();
        let (out, result) = encoder.finish();
        result.unwrap();
        out
    }

    #[test]
    fn lz4_zstd_and_stored_chunks_give_the_same_bytes() {
        let plain: Vec<u8> = (0..100_000u32).map(|i| (i % 251) as u8).collect();
        let lz4 = lz4_frame(&plain);
        let zstd = zstd::bulk::compress(&plain, 3).unwrap();
        for (compression, data) in [("", &plain), ("lz4", &lz4), ("zstd", &zstd)] {
            let out = uncompressed(&header(compression, data, &plain), data, Vec::new()).unwrap();
            assert_eq!(&*out, &plain[..], "{compression:?}");
        }
    }

    #[test]
    fn a_flipped_byte_fails_the_crc_check() {
        let mut plain = vec![7u8; 4096];
        let h = header("", &plain, &plain);
        plain[100] = 8;
        let e = uncompressed(&h, &plain, Vec::new()).unwrap_err();
        assert!(e.contains("CRC mismatch"), "{e}");
    }

    #[test]
    fn a_size_field_beyond_the_format_bound_is_refused_before_allocating() {
        let plain = vec![0u8; 1000];
        let lz4 = lz4_frame(&plain);
        let mut h = header("lz4", &lz4, &plain);
        h.uncompressed_size = 1 << 40;
        let e = uncompressed(&h, &lz4, Vec::new()).unwrap_err();
        assert!(e.contains("cannot come from"), "{e}");
    }

    #[test]
    fn an_attachment_cut_before_its_crc_is_refused_not_a_panic() {
        let mut body = Vec::new();
        body.extend_from_slice(&[0u8; 16]); // log and create time
        for s in [&b"a.txt"[..], b"text/plain"] {
            body.extend_from_slice(&(s.len() as u32).to_le_bytes());
            body.extend_from_slice(s);
        }
        body.extend_from_slice(&0u64.to_le_bytes()); // no data
        let e = parse_record(op::ATTACHMENT, &body).unwrap_err();
        assert!(e.contains("before its CRC"), "{e}");
        body.extend_from_slice(&0u32.to_le_bytes());
        assert!(matches!(
            parse_record(op::ATTACHMENT, &body),
            Ok(Record::Attachment { .. })
        ));
    }

    #[test]
    fn an_unknown_compression_is_named() {
        let e = uncompressed(&header("brotli", b"x", b"x"), b"x", Vec::new()).unwrap_err();
        assert!(e.contains("\"brotli\""), "{e}");
    }

    #[test]
    fn a_message_body_shorter_than_its_fixed_fields_is_refused() {
        assert!(message(&[0u8; 21]).is_none());
        let (h, data) = message(&[
            1, 0, 2, 0, 0, 0, 3, 0, 0, 0, 0, 0, 0, 0, 4, 0, 0, 0, 0, 0, 0, 0, 9,
        ])
        .unwrap();
        assert_eq!(
            (h.channel_id, h.sequence, h.log_time, h.publish_time),
            (1, 2, 3, 4)
        );
        assert_eq!(data, [9]);
    }
}
