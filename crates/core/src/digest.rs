//! SHA-256, the digest every provenance record, calibration estimate, dataset manifest and
//! transfer names its files by: one implementation for all of them, [`Sha256`], and the two
//! forms callers want, [`sha256_hex`] of bytes in memory and [`sha256_file`] of a file
//! streamed from disk.
//!
//! The implementation is `ring`'s, chosen by measurement (`benches/hash.rs`, docs/decisions.md
//! "Hashing"): its assembly, which uses the CPU's SHA extensions when it has them, hashed a
//! recording in about three quarters of the time of `sha2`'s and `aws-lc-rs`'s.

use std::fmt::Write as _;
use std::fs::File;
use std::io::{self, Read};
use std::path::Path;

/// Bytes read per call when hashing a file: large enough that the system calls cost nothing
/// beside the digest, small enough to stay in the cache between the read and the hash.
const READ_BYTES: usize = 1 << 20;

/// A SHA-256 being computed over bytes fed in pieces.
#[derive(Clone)]
pub struct Sha256(ring::digest::Context);

impl Default for Sha256 {
    fn default() -> Self {
        Sha256(ring::digest::Context::new(&ring::digest::SHA256))
    }
}

impl Sha256 {
    pub fn new() -> Self {
        Self::default()
    }

    pub fn update(&mut self, bytes: &[u8]) {
        self.0.update(bytes);
    }

    /// The digest as 64 lowercase hex digits (the form the files record).
    pub fn finish_hex(self) -> String {
        hex(self.0.finish().as_ref())
    }
}

impl io::Write for Sha256 {
    fn write(&mut self, bytes: &[u8]) -> io::Result<usize> {
        self.update(bytes);
        Ok(bytes.len())
    }

    fn flush(&mut self) -> io::Result<()> {
        Ok(())
    }
}

/// SHA-256 of `bytes` as 64 lowercase hex digits.
pub fn sha256_hex(bytes: &[u8]) -> String {
    let mut hasher = Sha256::new();
    hasher.update(bytes);
    hasher.finish_hex()
}

/// SHA-256 of a file's bytes as 64 lowercase hex digits, and how many bytes it has —
/// streamed, so recordings larger than memory work.
pub fn sha256_file(path: &Path) -> io::Result<(String, u64)> {
    let mut file = File::open(path)?;
    let mut hasher = Sha256::new();
    let mut buf = vec![0u8; READ_BYTES];
    let mut bytes = 0u64;
    loop {
        let n = file.read(&mut buf)?;
        if n == 0 {
            break;
        }
        hasher.update(&buf[..n]);
        bytes += n as u64;
    }
    Ok((hasher.finish_hex(), bytes))
}

/// A digest as lowercase hex.
pub fn hex(digest: &[u8]) -> String {
    digest.iter().fold(String::with_capacity(64), |mut s, b| {
        let _ = write!(s, "{b:02x}"); // writing to a String cannot fail
        s
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// FIPS 180-2's examples: one block, two blocks, and a million `a`s fed in odd pieces.
    #[test]
    fn the_standards_examples_hash_to_their_digests() {
        assert_eq!(
            sha256_hex(b"abc"),
            "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad"
        );
        assert_eq!(
            sha256_hex(b"abcdbcdecdefdefgefghfghighijhijkijkljklmklmnlmnomnopnopq"),
            "248d6a61d20638b8e5c026930c3e6039a33ce45964ff2167f6ecedd419db06c1"
        );
        let mut hasher = Sha256::new();
        let million = vec![b'a'; 1_000_000];
        for piece in million.chunks(4093) {
            hasher.update(piece);
        }
        assert_eq!(
            hasher.finish_hex(),
            "cdc76e5c9914fb9281a1c7e284d73e67f1809a48a497200e046d39ccc7112cd0"
        );
    }

    #[test]
    fn a_file_hashes_as_its_bytes_do_and_reports_its_length() {
        let dir = tempfile::tempdir().expect("tempdir");
        let path = dir.path().join("raw.mcap");
        let bytes: Vec<u8> = (0..(3 * READ_BYTES as u32 + 17))
            .map(|i| (i % 251) as u8)
            .collect();
        std::fs::write(&path, &bytes).expect("write");
        assert_eq!(
            sha256_file(&path).expect("hash"),
            (sha256_hex(&bytes), bytes.len() as u64)
        );
    }
}
