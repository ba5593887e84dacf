//! The camera socket's framing: a pure codec (bytes in, frames out; no I/O), shared by the
//! [`super::FrameServer`], the [`super::SocketCamera`] and tests.
//!
//! Each frame is a fixed little-endian header followed by the pixel payload:
//!
//! ```text
//!  0               4       6       8               12              16
//!  +---------------+-------+-------+---------------+---------------+
//!  | magic "SRCF"  |version|hdr len|   width u32   |  height u32   |
//!  +---------------+-------+-------+---------------+---------------+
//!  16              20              24                              32
//!  +---------------+---------------+-------------------------------+
//!  |   step u32    | encoding u32  |   capture_stamp_ns i64        |
//!  +---------------+---------------+-------------------------------+
//!  32                              40              44
//!  +-------------------------------+---------------+----------------
//!  |        sequence u64           |payload_len u32| payload …
//!  +-------------------------------+---------------+----------------
//! ```
//!
//! * `version` (u16) is 1. `hdr len` (u16) counts the bytes before the payload: 44 now; a
//!   later version may append fields, and a reader skips what it does not know.
//! * `width`, `height` in pixels; `step` in bytes per row (`≥ width × bytes per pixel`).
//! * `encoding`: 1 `rgb8`, 2 `bgr8`, 3 `mono8`, 4 `bayer_rggb8`, 5 `bayer_bggr8`,
//!   6 `bayer_gbrg8`, 7 `bayer_grbg8`.
//! * `capture_stamp_ns` (i64): mid-exposure on the *emulator's* clock; the reader maps it to
//!   the host base with the camera's clock offset, as it would a real camera's.
//! * `sequence` (u64): the server's frame counter; a gap means frames it did not send.
//! * `payload_len` (u32) `= step × height`.
//!
//! Headers are checked before anything is allocated, against limits ([`MAX_DIMENSION_PX`],
//! [`MAX_PAYLOAD_BYTES`], [`MAX_HEADER_LEN`]), so a corrupt or hostile stream costs bounded
//! memory and gives an error naming the field.

use thiserror::Error;

use crate::camera::frame::{Frame, Layout, LayoutError, PixelEncoding};

/// The magic that opens every frame header.
pub const MAGIC: [u8; 4] = *b"SRCF";
/// The framing version this build writes and reads.
pub const VERSION: u16 = 1;
/// Bytes of a version-1 header.
pub const HEADER_LEN: usize = 44;
/// The longest header accepted (a newer writer's extension fields are skipped).
pub const MAX_HEADER_LEN: usize = 4096;
/// The largest width or height accepted, px.
pub const MAX_DIMENSION_PX: u32 = 16_384;
/// The largest payload accepted: 64 MiB, a 4K RGB frame with room to spare.
pub const MAX_PAYLOAD_BYTES: u32 = 64 << 20;

// Field offsets, as drawn above.
const MAGIC_AT: usize = 0;
const VERSION_AT: usize = 4;
const HEADER_LEN_AT: usize = 6;
const WIDTH_AT: usize = 8;
const HEIGHT_AT: usize = 12;
const STEP_AT: usize = 16;
const ENCODING_AT: usize = 20;
const STAMP_AT: usize = 24;
const SEQUENCE_AT: usize = 32;
const PAYLOAD_LEN_AT: usize = 40;

/// Wire codes of the pixel encodings; 0 is never used, so a zeroed header is rejected.
const ENCODING_CODES: [(u32, PixelEncoding); 7] = [
    (1, PixelEncoding::Rgb8),
    (2, PixelEncoding::Bgr8),
    (3, PixelEncoding::Mono8),
    (4, PixelEncoding::BayerRggb8),
    (5, PixelEncoding::BayerBggr8),
    (6, PixelEncoding::BayerGbrg8),
    (7, PixelEncoding::BayerGrbg8),
];

fn encoding_code(encoding: PixelEncoding) -> u32 {
    ENCODING_CODES
        .iter()
        .find(|(_, e)| *e == encoding)
        .map_or(0, |(code, _)| *code)
}

fn encoding_from_code(code: u32) -> Option<PixelEncoding> {
    ENCODING_CODES
        .iter()
        .find(|(c, _)| *c == code)
        .map(|(_, e)| *e)
}

/// A header that does not describe a frame this reader will accept.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
pub enum WireError {
    #[error(
        "frame header starts with {found:02x?}, not \"SRCF\": not a scanrig camera stream, \
         or out of step"
    )]
    BadMagic { found: [u8; 4] },
    #[error("frame header version {version} is not supported (this build reads version {VERSION})")]
    UnsupportedVersion { version: u16 },
    #[error("frame header field `{field}` is {value}, outside {min}..={max}")]
    OutOfRange {
        field: &'static str,
        value: u64,
        min: u64,
        max: u64,
    },
    #[error("frame header field `encoding` is {code}, not a known pixel encoding code (1..=7)")]
    UnknownEncoding { code: u32 },
    #[error("frame header fields `width`, `step`, `payload_len` disagree: {0}")]
    Layout(#[from] LayoutError),
}

/// One frame header's fields (`hdr len` is implied: written as [`HEADER_LEN`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FrameHeader {
    pub width: u32,
    pub height: u32,
    pub step: u32,
    pub encoding: PixelEncoding,
    pub capture_stamp_ns: i64,
    pub sequence: u64,
    pub payload_len: u32,
}

impl FrameHeader {
    /// The header that announces `frame`: its `capture_stamp_ns` goes on the wire as the
    /// emulator's clock, its `sequence` as the frame counter. Refuses frames a reader would.
    pub fn for_frame(frame: &Frame) -> Result<Self, WireError> {
        frame.check_layout()?;
        let payload_len = u32::try_from(frame.data.len()).unwrap_or(u32::MAX);
        let header = Self {
            width: frame.width,
            height: frame.height,
            step: frame.step,
            encoding: frame.encoding,
            capture_stamp_ns: frame.capture_stamp_ns,
            sequence: frame.sequence,
            payload_len,
        };
        header.check()?;
        Ok(header)
    }

    /// The header's bytes.
    pub fn encode(&self) -> [u8; HEADER_LEN] {
        let mut bytes = [0u8; HEADER_LEN];
        put(&mut bytes, MAGIC_AT, MAGIC);
        put(&mut bytes, VERSION_AT, VERSION.to_le_bytes());
        put(&mut bytes, HEADER_LEN_AT, (HEADER_LEN as u16).to_le_bytes());
        put(&mut bytes, WIDTH_AT, self.width.to_le_bytes());
        put(&mut bytes, HEIGHT_AT, self.height.to_le_bytes());
        put(&mut bytes, STEP_AT, self.step.to_le_bytes());
        put(
            &mut bytes,
            ENCODING_AT,
            encoding_code(self.encoding).to_le_bytes(),
        );
        put(&mut bytes, STAMP_AT, self.capture_stamp_ns.to_le_bytes());
        put(&mut bytes, SEQUENCE_AT, self.sequence.to_le_bytes());
        put(&mut bytes, PAYLOAD_LEN_AT, self.payload_len.to_le_bytes());
        bytes
    }

    /// Parses and checks the first [`HEADER_LEN`] bytes of a header; also returns the whole
    /// header's length (`hdr len`), whose extra bytes the caller skips.
    pub fn decode(bytes: &[u8; HEADER_LEN]) -> Result<(Self, usize), WireError> {
        let magic = get::<4>(bytes, MAGIC_AT);
        if magic != MAGIC {
            return Err(WireError::BadMagic { found: magic });
        }
        let version = u16::from_le_bytes(get(bytes, VERSION_AT));
        if version != VERSION {
            return Err(WireError::UnsupportedVersion { version });
        }
        let header_len = u16::from_le_bytes(get(bytes, HEADER_LEN_AT));
        in_range(
            "hdr len",
            header_len.into(),
            HEADER_LEN as u64,
            MAX_HEADER_LEN as u64,
        )?;
        let code = u32::from_le_bytes(get(bytes, ENCODING_AT));
        let encoding = encoding_from_code(code).ok_or(WireError::UnknownEncoding { code })?;
        let header = Self {
            width: u32::from_le_bytes(get(bytes, WIDTH_AT)),
            height: u32::from_le_bytes(get(bytes, HEIGHT_AT)),
            step: u32::from_le_bytes(get(bytes, STEP_AT)),
            encoding,
            capture_stamp_ns: i64::from_le_bytes(get(bytes, STAMP_AT)),
            sequence: u64::from_le_bytes(get(bytes, SEQUENCE_AT)),
            payload_len: u32::from_le_bytes(get(bytes, PAYLOAD_LEN_AT)),
        };
        header.check()?;
        Ok((header, header_len.into()))
    }

    /// The limits and the layout: what keeps a reader's memory bounded and frames sane.
    fn check(&self) -> Result<(), WireError> {
        let max_px = MAX_DIMENSION_PX.into();
        in_range("width", self.width.into(), 1, max_px)?;
        in_range("height", self.height.into(), 1, max_px)?;
        in_range(
            "payload_len",
            self.payload_len.into(),
            1,
            MAX_PAYLOAD_BYTES.into(),
        )?;
        let layout = Layout {
            width: self.width,
            height: self.height,
            encoding: self.encoding,
            step_bytes: self.step as usize,
        };
        layout.check(self.payload_len as usize)?;
        Ok(())
    }
}

fn in_range(field: &'static str, value: u64, min: u64, max: u64) -> Result<(), WireError> {
    if (min..=max).contains(&value) {
        Ok(())
    } else {
        Err(WireError::OutOfRange {
            field,
            value,
            min,
            max,
        })
    }
}

fn put<const N: usize>(bytes: &mut [u8; HEADER_LEN], at: usize, value: [u8; N]) {
    bytes[at..at + N].copy_from_slice(&value);
}

fn get<const N: usize>(bytes: &[u8; HEADER_LEN], at: usize) -> [u8; N] {
    let mut value = [0u8; N];
    value.copy_from_slice(&bytes[at..at + N]);
    value
}

/// A frame as it came off the wire: header and payload.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct WireFrame {
    pub header: FrameHeader,
    pub payload: Vec<u8>,
}

/// What the decoder is waiting for.
#[derive(Debug)]
enum Part {
    Header,
    /// Header fields of a newer version, skipped.
    Extension {
        header: FrameHeader,
        remaining: usize,
    },
    Payload {
        header: FrameHeader,
    },
}

/// The skip buffer's size: extension fields are read in pieces this big.
const SKIP_CHUNK: usize = 256;

/// Reassembles frames from a byte stream, read straight into its buffers (no copies of the
/// payload): call [`FrameDecoder::unfilled`], read into it, report the count to
/// [`FrameDecoder::advance`]. After an error the stream is out of step: drop it.
#[derive(Debug)]
pub struct FrameDecoder {
    part: Part,
    buf: Vec<u8>,
    filled: usize,
}

impl Default for FrameDecoder {
    fn default() -> Self {
        Self {
            part: Part::Header,
            buf: vec![0; HEADER_LEN],
            filled: 0,
        }
    }
}

impl FrameDecoder {
    /// Where the next bytes of the stream go; never empty.
    pub fn unfilled(&mut self) -> &mut [u8] {
        &mut self.buf[self.filled..]
    }

    /// True between frames (no partial frame held): where a stream may end cleanly.
    pub fn is_between_frames(&self) -> bool {
        matches!(self.part, Part::Header) && self.filled == 0
    }

    /// Takes note that `n` bytes were written into [`FrameDecoder::unfilled`]; returns a frame
    /// when they complete one.
    pub fn advance(&mut self, n: usize) -> Result<Option<WireFrame>, WireError> {
        self.filled = (self.filled + n).min(self.buf.len());
        if self.filled < self.buf.len() {
            return Ok(None);
        }
        match std::mem::replace(&mut self.part, Part::Header) {
            Part::Header => {
                let mut bytes = [0u8; HEADER_LEN];
                bytes.copy_from_slice(&self.buf);
                self.filled = 0;
                let (header, header_len) = FrameHeader::decode(&bytes)?;
                self.after_header(header, header_len - HEADER_LEN);
                Ok(None)
            }
            Part::Extension { header, remaining } => {
                self.after_header(header, remaining);
                Ok(None)
            }
            Part::Payload { header } => {
                let payload = std::mem::replace(&mut self.buf, vec![0; HEADER_LEN]);
                self.filled = 0;
                Ok(Some(WireFrame { header, payload }))
            }
        }
    }

    /// Skips `remaining` header extension bytes (if any), then waits for the payload.
    fn after_header(&mut self, header: FrameHeader, remaining: usize) {
        self.filled = 0;
        if remaining > 0 {
            let chunk = remaining.min(SKIP_CHUNK);
            self.buf = vec![0; chunk];
            self.part = Part::Extension {
                header,
                remaining: remaining - chunk,
            };
        } else {
            // Bounded by `FrameHeader::check`: at most MAX_PAYLOAD_BYTES.
            self.buf = vec![0; header.payload_len as usize];
            self.part = Part::Payload { header };
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn header() -> FrameHeader {
        FrameHeader {
            width: 4,
            height: 2,
            step: 12,
            encoding: PixelEncoding::Rgb8,
            capture_stamp_ns: -5,
            sequence: 7,
            payload_len: 24,
        }
    }

    /// Feeds `stream` in pieces of `chunk` bytes; returns the frames and the first error.
    fn feed(stream: &[u8], chunk: usize) -> (Vec<WireFrame>, Option<WireError>) {
        let mut decoder = FrameDecoder::default();
        let mut frames = Vec::new();
        let mut rest = stream;
        while !rest.is_empty() {
            let space = decoder.unfilled();
            let n = space.len().min(chunk).min(rest.len());
            space[..n].copy_from_slice(&rest[..n]);
            rest = &rest[n..];
            match decoder.advance(n) {
                Ok(Some(frame)) => frames.push(frame),
                Ok(None) => {}
                Err(e) => return (frames, Some(e)),
            }
        }
        (frames, None)
    }

    #[test]
    fn header_bytes_follow_the_drawing() {
        let bytes = header().encode();
        assert_eq!(&bytes[0..4], b"SRCF");
        assert_eq!(&bytes[4..8], &[1, 0, 44, 0]);
        assert_eq!(&bytes[8..12], &[4, 0, 0, 0]);
        assert_eq!(&bytes[16..24], &[12, 0, 0, 0, 1, 0, 0, 0]);
        assert_eq!(&bytes[24..32], &(-5i64).to_le_bytes());
        assert_eq!(&bytes[32..44], &[7, 0, 0, 0, 0, 0, 0, 0, 24, 0, 0, 0]);
    }

    #[test]
    fn extension_bytes_of_a_newer_header_are_skipped() {
        let mut stream = header().encode().to_vec();
        stream[6..8].copy_from_slice(&(44u16 + 300).to_le_bytes());
        stream.extend(std::iter::repeat_n(0xEE, 300));
        stream.extend(0..24u8);
        let (frames, err) = feed(&stream, 1000);
        assert_eq!(err, None);
        assert_eq!(frames.len(), 1);
        assert_eq!(frames[0].payload, (0..24u8).collect::<Vec<_>>());
    }

    #[test]
    fn bad_headers_name_the_field() {
        let cases: [(usize, &[u8], &str); 6] = [
            (0, b"JUNK", "not \"SRCF\""),
            (4, &[2, 0], "version 2"),
            (6, &[10, 0], "`hdr len` is 10"),
            (8, &[0, 0, 1, 0], "`width` is 65536"),
            (20, &[9, 0, 0, 0], "`encoding` is 9"),
            (40, &[0, 0, 0, 0x7f], "`payload_len` is 2130706432"),
        ];
        for (at, patch, expected) in cases {
            let mut bytes = header().encode();
            bytes[at..at + patch.len()].copy_from_slice(patch);
            let err = FrameHeader::decode(&bytes).unwrap_err();
            assert!(err.to_string().contains(expected), "{err} vs {expected}");
        }
        let mut bytes = header().encode();
        bytes[40] = 25;
        let err = FrameHeader::decode(&bytes).unwrap_err();
        assert!(matches!(err, WireError::Layout(_)), "{err}");
    }

    fn arb_header() -> impl Strategy<Value = FrameHeader> {
        (
            1u32..64,
            1u32..64,
            0u32..8,
            any::<PixelEncoding>(),
            any::<i64>(),
            any::<u64>(),
        )
            .prop_map(|(width, height, pad, encoding, stamp, sequence)| {
                let step = width * encoding.bytes_per_pixel() as u32 + pad;
                FrameHeader {
                    width,
                    height,
                    step,
                    encoding,
                    capture_stamp_ns: stamp,
                    sequence,
                    payload_len: step * height,
                }
            })
    }

    proptest! {
        #[test]
        fn frames_round_trip_in_any_pieces(
            headers in proptest::collection::vec(arb_header(), 1..4),
            chunk in 1usize..5000,
        ) {
            let mut stream = Vec::new();
            let mut expected = Vec::new();
            for (i, header) in headers.iter().enumerate() {
                let payload: Vec<u8> = (0..header.payload_len).map(|b| (b as usize + i) as u8).collect();
                stream.extend(header.encode());
                stream.extend(&payload);
                expected.push(WireFrame { header: *header, payload });
            }
            let (frames, err) = feed(&stream, chunk);
            prop_assert_eq!(err, None);
            prop_assert_eq!(frames, expected);
        }

        #[test]
        fn garbage_never_panics_or_overallocates(
            stream in proptest::collection::vec(any::<u8>(), 0..2000),
            chunk in 1usize..100,
        ) {
            let mut decoder = FrameDecoder::default();
            let mut rest = &stream[..];
            while !rest.is_empty() {
                prop_assert!(decoder.unfilled().len() <= MAX_PAYLOAD_BYTES as usize);
                let space = decoder.unfilled();
                let n = space.len().min(chunk).min(rest.len());
                space[..n].copy_from_slice(&rest[..n]);
                rest = &rest[n..];
                if decoder.advance(n).is_err() {
                    break;
                }
            }
        }

        #[test]
        fn headers_with_magic_and_random_fields_never_panic(tail in any::<[u8; 40]>()) {
            let mut bytes = [0u8; HEADER_LEN];
            bytes[..4].copy_from_slice(b"SRCF");
            bytes[4..].copy_from_slice(&tail);
            let _ = FrameHeader::decode(&bytes);
        }
    }
}
