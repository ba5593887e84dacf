//! Byte captures of a serial session in the HokuyoAIST driver's log format (`.logr` holds
//! what the sensor sent, `.logw` what the host wrote): a sequence of records, each
//! `u32 seconds, u32 microseconds, u32 length` (big-endian) and then `length` bytes, the time
//! being the host's clock at that read or write. A pure codec: bytes in, records out.

use thiserror::Error;

/// One read or write of a captured session.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct CaptureRecord<'a> {
    /// The host's clock at the read or write, in microseconds.
    pub time_us: u64,
    /// The bytes read or written.
    pub payload: &'a [u8],
}

/// A capture that ends inside a record.
#[derive(Debug, Error, PartialEq, Eq)]
#[error("capture cut short at byte {offset}: {needed} more bytes needed for the record there")]
pub struct CaptureError {
    /// Where the incomplete record starts.
    pub offset: usize,
    /// How many bytes it lacks.
    pub needed: usize,
}

const HEADER_LEN: usize = 12;

/// The records of a capture, in order.
pub fn parse_capture(bytes: &[u8]) -> Result<Vec<CaptureRecord<'_>>, CaptureError> {
    let mut records = Vec::new();
    let mut offset = 0;
    while offset < bytes.len() {
        let rest = &bytes[offset..];
        let short = |needed| CaptureError { offset, needed };
        let header = rest
            .get(..HEADER_LEN)
            .ok_or_else(|| short(HEADER_LEN - rest.len()))?;
        let word =
            |i: usize| u32::from_be_bytes([header[i], header[i + 1], header[i + 2], header[i + 3]]);
        let len = word(8) as usize;
        let payload = rest
            .get(HEADER_LEN..HEADER_LEN + len)
            .ok_or_else(|| short(HEADER_LEN + len - rest.len()))?;
        records.push(CaptureRecord {
            time_us: u64::from(word(0)) * 1_000_000 + u64::from(word(4)),
            payload,
        });
        offset += HEADER_LEN + len;
    }
    Ok(records)
}

/// The whole stream of a capture in one direction: its payloads concatenated.
pub fn capture_stream(bytes: &[u8]) -> Result<Vec<u8>, CaptureError> {
    Ok(parse_capture(bytes)?
        .iter()
        .flat_map(|r| r.payload)
        .copied()
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn record(s: u32, us: u32, payload: &[u8]) -> Vec<u8> {
        let mut out = Vec::new();
        for word in [s, us, payload.len() as u32] {
            out.extend_from_slice(&word.to_be_bytes());
        }
        out.extend_from_slice(payload);
        out
    }

    #[test]
    fn records_come_back_in_order_with_their_times() {
        let bytes = [
            record(1, 5, b"VV\n"),
            record(2, 0, b""),
            record(2, 7, b"00P\n"),
        ]
        .concat();
        let records = parse_capture(&bytes).unwrap();
        assert_eq!(records.len(), 3);
        assert_eq!(records[0].time_us, 1_000_005);
        assert_eq!(records[2].payload, b"00P\n");
        assert_eq!(capture_stream(&bytes).unwrap(), b"VV\n00P\n");
    }

    #[test]
    fn a_cut_record_is_an_error_naming_where() {
        let bytes = [record(1, 0, b"abc"), record(1, 1, b"defg")].concat();
        let cut = &bytes[..bytes.len() - 2];
        assert_eq!(
            parse_capture(cut),
            Err(CaptureError {
                offset: 15,
                needed: 2
            })
        );
        assert_eq!(
            parse_capture(&bytes[..20]),
            Err(CaptureError {
                offset: 15,
                needed: 7
            })
        );
    }
}
