//! The URG driver against the emulator, end to end over a pseudo-terminal and over TCP, clean
//! and with every fault the emulator injects: no panic, every scan delivered or counted.

use std::sync::Arc;
use std::time::{Duration, Instant};

use scanrig_core::clock::HostClock;
use scanrig_sim::urg::serve::{self, Endpoint as SimEndpoint, Runner};
use scanrig_sim::urg::{EmulatorConfig, FaultConfig, UrgEmulator};
use scanrig_urg::device::{Endpoint, UrgDriver, UrgError, stream_every_step};

fn start(config: EmulatorConfig, tcp: bool) -> (Runner, HostClock) {
    let clock = HostClock::start();
    let emulator = UrgEmulator::in_room(config, clock.now_ns()).unwrap();
    let runner = if tcp {
        serve::serve_tcp(emulator, Arc::new(clock), "127.0.0.1:0".parse().unwrap()).unwrap()
    } else {
        serve::serve_pty(emulator, Arc::new(clock), None).unwrap()
    };
    (runner, clock)
}

fn endpoint(runner: &Runner) -> Endpoint {
    match runner.endpoint() {
        SimEndpoint::Pty(path) => Endpoint::Serial {
            path,
            baud: 115_200,
        },
        SimEndpoint::Tcp(addr) => Endpoint::Tcp {
            address: addr.to_string(),
        },
    }
}

/// Streams until `scans` scans arrived; returns their timestamps in order.
fn stream(driver: &mut UrgDriver, scans: usize) -> Result<Vec<u32>, UrgError> {
    let info = driver.start_up()?;
    let burst = driver.sync_burst(10)?;
    assert_eq!(burst.len(), 10);
    driver.start_stream(stream_every_step(&info.parameters).unwrap())?;
    let mut stamps = Vec::new();
    let deadline = Instant::now() + Duration::from_secs(30);
    while stamps.len() < scans && Instant::now() < deadline {
        driver.poll()?;
        stamps.extend(
            driver
                .drain()
                .filter_map(|r| r.reply.scan().map(|s| s.timestamp_ms)),
        );
    }
    driver.stop()?;
    stamps.extend(
        driver
            .drain()
            .filter_map(|r| r.reply.scan().map(|s| s.timestamp_ms)),
    );
    Ok(stamps)
}

#[test]
fn every_scan_arrives_over_a_pty_and_over_tcp() {
    for tcp in [false, true] {
        let (runner, clock) = start(EmulatorConfig::default(), tcp);
        let mut driver = UrgDriver::open(&endpoint(&runner), clock).unwrap();
        let stamps = stream(&mut driver, 80).unwrap();
        let sent: Vec<u32> = runner.scan_log().iter().map(|s| s.timestamp_ms).collect();
        assert_eq!(
            stamps, sent,
            "tcp = {tcp}: received scans are exactly the scans sent"
        );
        assert!(stamps.len() >= 80);
        let stats = driver.stats();
        assert_eq!(
            (stats.bad_replies, stats.torn_replies, stats.garbage_bytes),
            (0, 0, 0)
        );
        assert!(
            stamps.windows(2).all(|w| w[1] - w[0] == 25),
            "one scan per 25 ms period"
        );
        runner.stop().unwrap();
    }
}

#[test]
fn faults_are_counted_and_survived() {
    let faults = FaultConfig {
        seed: 7,
        flip_byte_probability: 2e-5,
        drop_byte_probability: 2e-5,
        delay_probability: 0.05,
        max_delay_ns: 5_000_000,
        garbage_probability: 0.02,
        max_garbage_len: 40,
        ..FaultConfig::default()
    };
    for tcp in [false, true] {
        let (runner, clock) = start(
            EmulatorConfig {
                faults,
                ..EmulatorConfig::default()
            },
            tcp,
        );
        let mut driver = UrgDriver::open(&endpoint(&runner), clock).unwrap();
        // Start-up replies can be hit too: a real session retries.
        let mut attempts = 0;
        let stamps = loop {
            attempts += 1;
            match stream(&mut driver, 300) {
                Ok(stamps) => break stamps,
                Err(e) if attempts < 10 => eprintln!("retrying after: {e}"),
                Err(e) => panic!("{e}"),
            }
        };
        let sent: Vec<u32> = runner.scan_log().iter().map(|s| s.timestamp_ms).collect();
        let counters = runner.counters();
        let stats = driver.stats();
        // Nothing is invented: every scan received was sent, in order.
        let mut remaining = sent.iter();
        for stamp in &stamps {
            assert!(
                remaining.any(|s| s == stamp),
                "tcp = {tcp}: {stamp} was never sent"
            );
        }
        // Every scan that was not delivered is accounted for by a fault the driver counted.
        let faults = counters.flipped_bytes + counters.dropped_bytes;
        let missing = sent.len().saturating_sub(stamps.len()) as u64;
        assert!(
            missing <= faults,
            "tcp = {tcp}: {missing} scans lost to {faults} byte faults"
        );
        assert!(
            stats.bad_replies + stats.torn_replies + stats.garbage_bytes > 0,
            "{stats:?}"
        );
        assert!(
            counters.garbage_bytes > 0 && counters.delayed_replies > 0,
            "{counters:?}"
        );
        runner.stop().unwrap();
    }
}

#[test]
fn an_unplugged_sensor_is_a_disconnect_then_reopens() {
    let (runner, clock) = start(EmulatorConfig::default(), false);
    let path = endpoint(&runner);
    let mut driver = UrgDriver::open(&path, clock).unwrap();
    let info = driver.start_up().unwrap();
    driver
        .start_stream(stream_every_step(&info.parameters).unwrap())
        .unwrap();
    runner.unplug();
    let deadline = Instant::now() + Duration::from_secs(5);
    let error = loop {
        match driver.poll() {
            Err(e) => break e,
            Ok(_) => assert!(Instant::now() < deadline, "no disconnect seen"),
        }
    };
    assert!(matches!(error, UrgError::Disconnected { .. }), "{error}");
    runner.replug();
    let SimEndpoint::Pty(new_path) = runner.endpoint() else {
        unreachable!()
    };
    let mut driver = UrgDriver::open(
        &Endpoint::Serial {
            path: new_path,
            baud: 115_200,
        },
        clock,
    )
    .unwrap();
    assert!(stream(&mut driver, 10).unwrap().len() >= 10);
    runner.stop().unwrap();
}
