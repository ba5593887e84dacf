//! SCIP decoding throughput and end-to-end driver latency, each against a baseline in the same
//! run: `cargo bench --bench urg`.
//!
//! * `decode/*`: 200 MD scans (682 steps, 3-char values, as the UBG-04LX-F01 streams them)
//!   through [`Decoder`] — framing, every checksum, value decoding — against the least any
//!   reader must do: finding the replies' blank-line ends in the same bytes.
//! * `latency/*`: one TM1 exchange through [`UrgDriver`] and the URG emulator over a
//!   pseudo-terminal, against the same request and reply bytes bounced over a pseudo-terminal
//!   by a thread that does nothing else (the transport's own latency).

use std::io::{Read, Write};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use scanrig_core::clock::HostClock;
use scanrig_sim::pty::Pty;
use scanrig_sim::urg::serve::{self, Endpoint as SimEndpoint};
use scanrig_sim::urg::{EmulatorConfig, UrgEmulator};
use scanrig_urg::device::{Endpoint, UrgDriver};
use scanrig_urg::scip::{Command, Decoder, Event, TimeMode};

/// A recorded-looking stream: the emulator's MD output for `scans` scans.
fn md_stream(scans: usize) -> Vec<u8> {
    let mut emulator = UrgEmulator::in_room(EmulatorConfig::default(), 0).unwrap();
    let mut bytes = emulator.feed(b"MD0044072501000\n", 1_000_000);
    let mut now = 1_000_000;
    while emulator.counters().scans < scans as u64 {
        now += 1_000_000;
        bytes.extend(emulator.poll(now));
    }
    bytes
}

fn decode(c: &mut Criterion) {
    let stream = md_stream(200);
    let mut group = c.benchmark_group("decode");
    group.throughput(Throughput::Bytes(stream.len() as u64));
    group.bench_function("baseline_find_reply_ends", |b| {
        b.iter(|| stream.windows(2).filter(|w| w == b"\n\n").count())
    });
    group.bench_function("decoder_md_682_steps", |b| {
        b.iter(|| {
            let mut decoder = Decoder::new();
            decoder.push(&stream);
            let mut values = 0;
            while let Some(event) = decoder.next_event() {
                if let Event::Reply(reply) = event
                    && let Some(scan) = reply.scan()
                {
                    values += scan.ranges.len();
                }
            }
            assert_eq!(values, 682 * 200);
            values
        })
    });
    group.finish();
}

fn latency(c: &mut Criterion) {
    let mut group = c.benchmark_group("latency");
    group.sample_size(30);
    // Baseline: a thread bounces a TM1 reply's bytes back for every request line.
    {
        let mut pty = Pty::open().unwrap();
        let path = pty.path().to_path_buf();
        let reply = b"TM1;x\n00P\nm2@0D\n\n".to_vec();
        let stop = Arc::new(AtomicBool::new(false));
        let stopper = Arc::clone(&stop);
        let echo = std::thread::spawn(move || {
            let mut buf = [0u8; 256];
            while !stopper.load(Ordering::Relaxed) {
                if let Ok(n) = pty.read_timeout(&mut buf, Duration::from_millis(20))
                    && buf[..n].contains(&b'\n')
                {
                    let _ = pty.write_all(&reply);
                }
            }
        });
        let mut port = serialport::new(path.to_string_lossy(), 115_200)
            .timeout(Duration::from_secs(1))
            .open()
            .unwrap();
        group.bench_function("baseline_pty_bounce", |b| {
            b.iter(|| {
                port.write_all(b"TM1;x\n").unwrap();
                let mut got = [0u8; 17];
                port.read_exact(&mut got).unwrap();
            })
        });
        stop.store(true, Ordering::Relaxed);
        echo.join().unwrap();
    }
    // The real thing: driver → pty → emulator → pty → driver, tag matched, checksums checked.
    {
        let clock = HostClock::start();
        let emulator = UrgEmulator::in_room(EmulatorConfig::default(), clock.now_ns()).unwrap();
        let runner = serve::serve_pty(emulator, Arc::new(clock), None).unwrap();
        let SimEndpoint::Pty(path) = runner.endpoint() else {
            unreachable!()
        };
        let mut driver = UrgDriver::open(
            &Endpoint::Serial {
                path,
                baud: 115_200,
            },
            clock,
        )
        .unwrap();
        driver.start_up().unwrap();
        driver.command(Command::Tm(TimeMode::Enter)).unwrap();
        group.bench_function("driver_tm1_exchange", |b| {
            b.iter(|| {
                driver.command(Command::Tm(TimeMode::Read)).unwrap();
                driver.drain().count()
            })
        });
        driver.command(Command::Tm(TimeMode::Leave)).unwrap();
        runner.stop().unwrap();
    }
    group.finish();
}

criterion_group!(benches, decode, latency);
criterion_main!(benches);
