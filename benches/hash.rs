//! SHA-256 of a recording's bytes by each candidate implementation, against reading the same
//! bytes, in the same run: `cargo bench --no-default-features --bench hash`.
//!
//! `process`, `dataset` and `calibrate` hash every input they name, so the digest should run
//! at the speed the bytes arrive. The candidates: `sha2` 0.10 (RustCrypto; on x86-64 it
//! detects the CPU's SHA extensions at run time through `cpufeatures`), `ring` and
//! `aws-lc-rs` (BoringSSL's and AWS-LC's assembly). The baseline is one pass over the bytes
//! in memory (a u64 XOR fold, no hash). The bytes are the file `SCANRIG_HASH_INPUT` names
//! (up to 256 MiB of it — a recording), else 128 MiB generated; SHA-256 costs the same on any
//! bytes. The last lines print each against the baseline and against `sha2`, and the
//! project's helper (`scanrig_core::digest`) on a file in the page cache against reading it.

#[path = "support/interleave.rs"]
mod interleave;

use std::io::Read as _;
use std::time::{Duration, Instant};

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use interleave::interleaved;

const MAX_BYTES: usize = 256 << 20;

/// A digest under test: its name and its SHA-256 of a byte slice.
type Candidate<'a> = (&'a str, &'a dyn Fn(&[u8]) -> [u8; 32]);

fn input() -> Vec<u8> {
    if let Some(path) = std::env::var_os("SCANRIG_HASH_INPUT") {
        let mut bytes = Vec::new();
        std::fs::File::open(&path)
            .expect("SCANRIG_HASH_INPUT opens")
            .take(MAX_BYTES as u64)
            .read_to_end(&mut bytes)
            .expect("SCANRIG_HASH_INPUT reads");
        return bytes;
    }
    let mut state = 0x9e37_79b9_7f4a_7c15u64;
    (0..(128usize << 20) / 8)
        .flat_map(|_| {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            state.to_le_bytes()
        })
        .collect()
}

/// One read of every byte, the cost no digest can go below.
fn xor_fold(bytes: &[u8]) -> u64 {
    bytes
        .chunks_exact(8)
        .map(|c| u64::from_le_bytes(c.try_into().expect("8 bytes")))
        .fold(0, |a, b| a ^ b)
}

fn sha2(bytes: &[u8]) -> [u8; 32] {
    use sha2::Digest as _;
    sha2::Sha256::digest(bytes).into()
}

fn ring(bytes: &[u8]) -> [u8; 32] {
    let digest = ring::digest::digest(&ring::digest::SHA256, bytes);
    digest.as_ref().try_into().expect("32 bytes")
}

fn aws_lc(bytes: &[u8]) -> [u8; 32] {
    let digest = aws_lc_rs::digest::digest(&aws_lc_rs::digest::SHA256, bytes);
    digest.as_ref().try_into().expect("32 bytes")
}

/// A file's bytes read as the helper reads them, with no hash: the disk's (here the page
/// cache's) speed.
fn read_file(path: &std::path::Path) -> usize {
    let mut file = std::fs::File::open(path).expect("opens");
    let mut buf = vec![0u8; 1 << 20];
    let mut total = 0;
    loop {
        let n = file.read(&mut buf).expect("reads");
        if n == 0 {
            return total;
        }
        total += std::hint::black_box(&buf[..n]).len();
    }
}

fn bench(c: &mut Criterion) {
    let bytes = input();
    assert_eq!(sha2(&bytes), ring(&bytes), "ring agrees with sha2");
    assert_eq!(sha2(&bytes), aws_lc(&bytes), "aws-lc-rs agrees with sha2");
    let file = tempfile::NamedTempFile::new().expect("temp file");
    std::fs::write(file.path(), &bytes).expect("written");
    let hex = |d: [u8; 32]| scanrig_core::digest::hex(&d);
    assert_eq!(
        scanrig_core::digest::sha256_file(file.path())
            .expect("hashed")
            .0,
        hex(sha2(&bytes)),
        "the helper agrees with sha2"
    );

    let mut group = c.benchmark_group("hash");
    group.throughput(Throughput::Bytes(bytes.len() as u64));
    group.sample_size(10);
    group.bench_function("read_only", |b| b.iter(|| xor_fold(&bytes)));
    group.bench_function("sha2", |b| b.iter(|| sha2(&bytes)));
    group.bench_function("ring", |b| b.iter(|| ring(&bytes)));
    group.bench_function("aws_lc_rs", |b| b.iter(|| aws_lc(&bytes)));
    group.bench_function("helper_file", |b| {
        b.iter(|| scanrig_core::digest::sha256_file(file.path()).expect("hashed"))
    });
    group.bench_function("read_file", |b| b.iter(|| read_file(file.path())));
    group.finish();

    let mib = bytes.len() as f64 / (1 << 20) as f64;
    let rate = |t: Duration| mib / t.as_secs_f64();
    let candidates: [Candidate; 3] = [("sha2", &sha2), ("ring", &ring), ("aws-lc-rs", &aws_lc)];
    let (read_time, times) = round_robin(&bytes, &candidates);
    for ((name, _), time) in candidates.iter().zip(&times) {
        println!(
            "hash {mib:.0} MiB: {name} {:.0} MiB/s = {:.2}x the read ({:.0} MiB/s), {:.2}x sha2's time",
            rate(*time),
            time.as_secs_f64() / read_time.as_secs_f64(),
            rate(read_time),
            time.as_secs_f64() / times[0].as_secs_f64(),
        );
    }
    let (read_time, helper_time) = interleaved(
        || {
            std::hint::black_box(read_file(file.path()));
        },
        || drop(scanrig_core::digest::sha256_file(file.path())),
    );
    println!(
        "hash {mib:.0} MiB file (page cache): helper {:.0} MiB/s = {:.2}x reading it ({:.0} MiB/s)",
        rate(helper_time),
        helper_time.as_secs_f64() / read_time.as_secs_f64(),
        rate(read_time),
    );
}

/// Mean times of the read and of each candidate, run in turn for about three seconds (three
/// rounds at least), so a machine busy with something else slows all of them alike.
fn round_robin(bytes: &[u8], candidates: &[Candidate]) -> (Duration, Vec<Duration>) {
    let mut read = Duration::ZERO;
    let mut times = vec![Duration::ZERO; candidates.len()];
    let (start, mut rounds) = (Instant::now(), 0u32);
    while start.elapsed() < Duration::from_secs(3) || rounds < 3 {
        let t = Instant::now();
        std::hint::black_box(xor_fold(bytes));
        read += t.elapsed();
        for ((_, hash), time) in candidates.iter().zip(&mut times) {
            let t = Instant::now();
            std::hint::black_box(hash(bytes));
            *time += t.elapsed();
        }
        rounds += 1;
    }
    (
        read / rounds,
        times.into_iter().map(|t| t / rounds).collect(),
    )
}

criterion_group!(benches, bench);
criterion_main!(benches);
