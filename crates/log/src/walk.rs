//! A linear walk over the records of an MCAP file that survives damage.
//!
//! `mcap`'s own linear readers stop at the first error. Recovery, `info` and the reader's
//! fallback for files without a summary need more: every intact record with its file offset,
//! and every damaged stretch described (where, how long, why), walking on wherever a record's
//! length is still known. A record is framed as
//!
//! ```text
//! +--------+----------------+---------------------+
//! | opcode | length: u64 LE | body (length bytes) |
//! +--------+----------------+---------------------+
//! ```
//!
//! so a torn tail stops the walk, while a chunk whose CRC or compression is broken is
//! reported and stepped over. A chunk is decompressed and CRC-checked whole before any of its
//! records is yielded, so nothing from a corrupt chunk leaks out.

use std::collections::VecDeque;

use mcap::records::{ChunkHeader, Record, op};

use crate::chunk::{self, RECORD_PREFIX, split_record};

/// The 8 bytes that open and close every MCAP file.
pub const MAGIC: &[u8; 8] = b"\x89MCAP0\r\n";

/// One step of the walk.
#[derive(Debug)]
pub enum Walked {
    /// An intact record. `offset` is where the record (or the chunk holding it) starts.
    Record {
        offset: u64,
        in_chunk: bool,
        record: Record<'static>,
    },
    /// A stretch of the file that yielded nothing. The walk continues after it unless it is
    /// [`Damage::Truncated`].
    Damage(Damage),
}

/// What was wrong with a part of the file.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Damage {
    /// The file ends inside a record: `offset` is where that record starts.
    Truncated { offset: u64, missing_bytes: u64 },
    /// A chunk whose contents cannot be trusted (CRC mismatch, broken compression, a bad record
    /// inside it); all of its messages are lost.
    BadChunk {
        offset: u64,
        length: u64,
        reason: String,
    },
    /// A record outside chunks that does not parse.
    BadRecord {
        offset: u64,
        opcode: u8,
        reason: String,
    },
}

impl Damage {
    /// Where the damage starts.
    pub fn offset(&self) -> u64 {
        match self {
            Damage::Truncated { offset, .. }
            | Damage::BadChunk { offset, .. }
            | Damage::BadRecord { offset, .. } => *offset,
        }
    }
}

impl std::fmt::Display for Damage {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Damage::Truncated {
                offset,
                missing_bytes,
            } => write!(
                f,
                "cut short at byte {offset}: the record there needs {missing_bytes} more bytes"
            ),
            Damage::BadChunk {
                offset,
                length,
                reason,
            } => {
                write!(
                    f,
                    "chunk at byte {offset} ({length} bytes) is unreadable: {reason}"
                )
            }
            Damage::BadRecord {
                offset,
                opcode,
                reason,
            } => {
                write!(
                    f,
                    "record at byte {offset} (opcode {opcode:#04x}) is unreadable: {reason}"
                )
            }
        }
    }
}

/// Why a file cannot be walked at all.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum NotMcap {
    #[error("the file is empty")]
    Empty,
    #[error("not an MCAP file: it does not start with the MCAP magic bytes")]
    BadMagic,
    #[error("a directory, and not a rosbag2 folder (it holds no metadata.yaml)")]
    Directory,
}

/// Walks the records of a whole file held in memory (usually a memory map).
pub struct Walker<'a> {
    file: &'a [u8],
    pos: usize,
    pending: VecDeque<Walked>,
    /// The footer has been read: what follows is the end magic.
    finished: bool,
}

impl<'a> Walker<'a> {
    /// Starts a walk after the opening magic.
    pub fn new(file: &'a [u8]) -> Result<Self, NotMcap> {
        if file.is_empty() {
            return Err(NotMcap::Empty);
        }
        if !file.starts_with(MAGIC) {
            return Err(NotMcap::BadMagic);
        }
        Ok(Self {
            file,
            pos: MAGIC.len(),
            pending: VecDeque::new(),
            finished: false,
        })
    }

    /// Reads the next top-level record into `pending`; None at the end of the file.
    fn step(&mut self) -> Option<()> {
        let rest = self.file.get(self.pos..).unwrap_or_default();
        if self.finished || rest.is_empty() {
            return None;
        }
        let offset = self.pos as u64;
        let Some((opcode, body)) = split_record(rest) else {
            let needed = match rest.split_first_chunk::<RECORD_PREFIX>() {
                Some((prefix, _)) => u64::from_le_bytes(prefix[1..].try_into().unwrap_or_default())
                    .saturating_add(RECORD_PREFIX as u64),
                None => RECORD_PREFIX as u64,
            };
            let missing_bytes = needed.saturating_sub(rest.len() as u64);
            self.pos = self.file.len();
            self.pending.push_back(Walked::Damage(Damage::Truncated {
                offset,
                missing_bytes,
            }));
            return Some(());
        };
        self.pos += RECORD_PREFIX + body.len();
        if opcode == op::FOOTER {
            self.finished = true;
        }
        let walked = match chunk::parse_record(opcode, body) {
            Ok(Record::Chunk { header, data }) => match chunk_records(&header, &data) {
                Ok(records) => {
                    let records = records.into_iter();
                    self.pending.extend(records.map(|record| Walked::Record {
                        offset,
                        in_chunk: true,
                        record,
                    }));
                    return Some(());
                }
                Err(reason) => Walked::Damage(Damage::BadChunk {
                    offset,
                    length: (RECORD_PREFIX + body.len()) as u64,
                    reason,
                }),
            },
            Ok(record) => Walked::Record {
                offset,
                in_chunk: false,
                record: record.into_owned(),
            },
            Err(reason) => Walked::Damage(Damage::BadRecord {
                offset,
                opcode,
                reason,
            }),
        };
        self.pending.push_back(walked);
        Some(())
    }
}

impl Iterator for Walker<'_> {
    type Item = Walked;

    fn next(&mut self) -> Option<Walked> {
        while self.pending.is_empty() {
            self.step()?;
        }
        self.pending.pop_front()
    }
}

/// Decompresses and checks a chunk, returning its records, or why it cannot be trusted.
fn chunk_records(header: &ChunkHeader, data: &[u8]) -> Result<Vec<Record<'static>>, String> {
    let bytes = chunk::uncompressed(header, data, Vec::new())?;
    let mut records = Vec::new();
    for framed in chunk::records(&bytes) {
        let framed = framed?;
        let record = chunk::parse_record(framed.opcode, framed.body)
            .map_err(|e| format!("record {} inside it: {e}", records.len()))?;
        records.push(record.into_owned());
    }
    Ok(records)
}
