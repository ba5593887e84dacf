//! The emulator against the specification, the real captures and the codec: exact reply bytes
//! per command, the state machine's statuses, scan timing and timestamps, pacing, faults and
//! determinism, all on a virtual clock.

use std::path::PathBuf;

use super::*;
use scanrig_urg::scip::{Decoder, Event, Parameters, Reply, Status};

const MS: i64 = 1_000_000;

/// Ranges that say which step they are: step + 100 mm, intensity 2·step.
struct Ramp;

impl RangeSource for Ramp {
    fn scan(&mut self, _: i64, _: &Parameters, first: u32, last: u32) -> ScanValues {
        ScanValues {
            ranges_mm: (first..=last).map(|s| s + 100).collect(),
            intensities: Some((first..=last).map(|s| 2 * s).collect()),
        }
    }
}

/// The first three ranges of the URG-04LX capture, then 1000 mm.
struct Fixture;

impl RangeSource for Fixture {
    fn scan(&mut self, _: i64, _: &Parameters, first: u32, last: u32) -> ScanValues {
        ScanValues {
            ranges_mm: (first..=last)
                .map(|s| {
                    [392, 392, 391]
                        .get((s - first) as usize)
                        .copied()
                        .unwrap_or(1000)
                })
                .collect(),
            intensities: None,
        }
    }
}

fn config(model: Model) -> EmulatorConfig {
    EmulatorConfig {
        model,
        ..EmulatorConfig::default()
    }
}

fn emulator(model: Model) -> UrgEmulator {
    UrgEmulator::new(config(model), Box::new(Ramp), 0).expect("valid config")
}

/// Sends `line` + LF at `now_ns` and returns what came back.
fn ask(emu: &mut UrgEmulator, line: &str, now_ns: i64) -> String {
    let mut request = line.as_bytes().to_vec();
    request.push(b'\n');
    String::from_utf8(emu.feed(&request, now_ns)).expect("ASCII")
}

/// The status line of a single reply.
fn status_of(reply: &str) -> &str {
    reply.lines().nth(1).unwrap_or_default()
}

/// Decodes a byte stream; any decode error fails the test.
fn decode(bytes: &[u8]) -> Vec<Reply> {
    let mut decoder = Decoder::new();
    decoder.push(bytes);
    let replies = decoder
        .events()
        .map(|event| match event {
            Event::Reply(reply) => reply,
            Event::Error(error) => panic!("{error}"),
        })
        .collect();
    assert_eq!(decoder.buffered(), 0, "incomplete reply at the end");
    replies
}

/// The captured replies of a fixture session, as byte strings.
fn captured(name: &str) -> Vec<Vec<u8>> {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../tests/fixtures/scip")
        .join(name);
    let bytes = std::fs::read(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let stream =
        scanrig_urg::capture::capture_stream(&bytes).unwrap_or_else(|e| panic!("{name}: {e}"));
    decode(&stream).into_iter().map(|r| r.raw).collect()
}

#[test]
fn vv_pp_ii_are_those_of_the_captures() {
    for (model, capture) in [
        (Model::Urg04lx, "example_urg_04lx.logr"),
        (Model::Utm30lx, "example_utm_30lx.logr"),
    ] {
        let replies = captured(capture);
        let mut emu = emulator(model);
        assert_eq!(ask(&mut emu, "BM", 0), "BM\n00P\n\n");
        let vv = ask(&mut emu, "VV", MS);
        let pp = ask(&mut emu, "PP", MS);
        let ii = ask(&mut emu, "II", MS);
        assert_eq!(vv.as_bytes(), replies[0].as_slice(), "{model} VV");
        assert_eq!(pp.as_bytes(), replies[2].as_slice(), "{model} PP");
        // II as captured (laser on) but for the time.
        let captured_ii = String::from_utf8(replies[3].clone()).expect("ASCII");
        let without_time = |s: &str| {
            s.lines()
                .filter(|l| !l.starts_with("TIME:"))
                .collect::<Vec<_>>()
                .join("\n")
        };
        assert_eq!(without_time(&ii), without_time(&captured_ii), "{model} II");
        assert!(ii.contains("TIME:000001;"), "{ii}");
    }
    let ubg = ask(&mut emulator(Model::Ubg04lxF01), "PP", 0);
    assert!(ubg.starts_with("PP\n00P\nMODL:UBG-04LX-F01[Rapid-URG](Hokuyo Automatic Co., Ltd.);"));
    assert!(ubg.contains("\nSCAN:2400;") && ubg.contains("\nAMAX:725;o\n"));
}

#[test]
fn gd_reply_is_exact() {
    // Step 0 of the scan GD gets (k = 3, at 75 ms) reads the capture's 6 968 830 ms (`JUGn`).
    let urg = EmulatorConfig {
        clock: ClockConfig {
            offset_ms: 6_968_755.0,
            drift: 0.0,
        },
        scan_period_ms: Some(25.0),
        ..config(Model::Urg04lx)
    };
    let mut emu = UrgEmulator::new(urg, Box::new(Fixture), 0).expect("valid");
    assert_eq!(ask(&mut emu, "GD0044004601", 0), "GD0044004601\n10Q\n\n");
    assert_eq!(ask(&mut emu, "BM", 0), "BM\n00P\n\n");
    assert_eq!(
        ask(&mut emu, "GD0044004601", 100 * MS),
        "GD0044004601\n00P\nJUGnD\n068068067I\n\n"
    );
    // Cluster 2: min of (392, 392), then 391 alone.
    assert_eq!(
        ask(&mut emu, "GS0044004602;x", 100 * MS),
        "GS0044004602;x\n00P\nJUGnD\n6867K\n\n"
    );
}

#[test]
fn md_streams_with_countdown_and_64_char_blocks() {
    let mut emu = emulator(Model::Ubg04lxF01);
    assert_eq!(ask(&mut emu, "BM", 0), "BM\n00P\n\n");
    assert_eq!(
        ask(&mut emu, "MD0044072501003;md", 2 * MS),
        "MD0044072501003;md\n00P\n\n"
    );
    // Step 0 of the first scan is at 25 ms, its data ready 25·725/1024 ms later.
    assert_eq!(emu.next_due_ns(), Some(25 * MS + 17_700_195));
    assert!(emu.poll(25 * MS + 17_700_194).is_empty());
    let mut stream = emu.poll(25 * MS + 17_700_195);
    stream.extend(emu.poll(200 * MS));
    assert!(emu.poll(400 * MS).is_empty(), "three scans, then nothing");
    let text = String::from_utf8(stream.clone()).expect("ASCII");
    let scans: Vec<&str> = text.split_terminator("\n\n").collect();
    assert_eq!(scans.len(), 3);
    for (scan, remaining) in scans.iter().zip(["02", "01", "00"]) {
        let lines: Vec<&str> = scan.lines().collect();
        assert_eq!(lines[0], format!("MD00440725010{remaining};md"));
        assert_eq!(lines[1], "99b");
        assert_eq!(lines[2].len(), 5, "timestamp + sum");
        // 682 values · 3 = 2046 characters: 31 blocks of 64, then 62.
        let blocks = &lines[3..];
        assert_eq!(blocks.len(), 32);
        assert!(blocks[..31].iter().all(|b| b.len() == 65));
        assert_eq!(blocks[31].len(), 63);
    }
    let replies = decode(&stream);
    let stamps: Vec<u32> = replies
        .iter()
        .map(|r| r.scan().expect("scan").timestamp_ms)
        .collect();
    assert_eq!(stamps, vec![25, 50, 75]);
    assert_eq!(
        replies
            .iter()
            .map(|r| r.remaining_scans())
            .collect::<Vec<_>>(),
        vec![Some(2), Some(1), Some(0)]
    );
    let ranges = &replies[0].scan().expect("scan").ranges;
    assert_eq!(ranges.first(), Some(&144));
    assert_eq!(ranges.last(), Some(&825));
    // The laser was on before MD, so it stays on.
    assert_eq!(status_of(&ask(&mut emu, "BM", 400 * MS)), "02R");
    let counters = emu.counters();
    assert_eq!((counters.scans, counters.replies), (3, 6));
    let log: Vec<_> = emu.scan_log().records().copied().collect();
    assert_eq!(log.len(), 3);
    assert_eq!(log[2].sequence, 2);
    assert_eq!(log[2].remaining, Some(0));
    assert_eq!(log[2].step0_host_ns, 75 * MS);
}

#[test]
fn unlimited_streams_keep_00_and_stop_on_qt() {
    let mut emu = emulator(Model::Ubg04lxF01);
    // MD switches the laser on by itself.
    assert_eq!(status_of(&ask(&mut emu, "MS0100010102000", 0)), "00P");
    let bytes = emu.poll(130 * MS);
    let replies = decode(&bytes);
    assert_eq!(
        replies.len(),
        4,
        "scans at 25, 50, 75, 100 ms (step 0 at 0 is not after the MD)"
    );
    for reply in &replies {
        assert_eq!(reply.echo.line, b"MS0100010102000");
        assert_eq!(reply.remaining_scans(), Some(0));
        // Cluster 2 of steps 100..=101: min(200, 201).
        assert_eq!(reply.scan().expect("scan").ranges, vec![200]);
    }
    assert_eq!(ask(&mut emu, "QT", 130 * MS), "QT\n00P\n\n");
    assert!(emu.poll(1_000 * MS).is_empty());
    assert_eq!(status_of(&ask(&mut emu, "GD0044072501", 1_000 * MS)), "10Q");
}

#[test]
fn scan_interval_skips_scans() {
    let mut emu = emulator(Model::Utm30lx);
    ask(&mut emu, "ME0000000000200", 0);
    emu.poll(300 * MS);
    let step0: Vec<i64> = emu.scan_log().records().map(|r| r.step0_host_ns).collect();
    assert_eq!(step0, vec![25 * MS, 100 * MS, 175 * MS, 250 * MS]);
}

#[test]
fn me_carries_intensities_on_the_utm_and_is_undefined_on_the_urg_family() {
    let mut utm = emulator(Model::Utm30lx);
    ask(&mut utm, "ME0000108001101", 0);
    let replies = decode(&utm.poll(100 * MS));
    let scan = replies[0].scan().expect("scan");
    assert_eq!(replies[0].echo.line, b"ME0000108001100");
    assert_eq!(scan.ranges.len(), 1081);
    assert_eq!(scan.intensities.as_ref().map(|i| i[10]), Some(20));
    for model in [Model::Urg04lx, Model::Ubg04lxF01] {
        let mut emu = emulator(model);
        assert_eq!(
            ask(&mut emu, "ME0044072501000", 0),
            "ME0044072501000\n0Ee\n\n"
        );
        assert_eq!(ask(&mut emu, "GE0044072501", 0), "GE0044072501\n0Ee\n\n");
        assert_eq!(ask(&mut emu, "RB", 0), "RB\n0Ee\n\n");
    }
}

#[test]
fn state_machine_statuses() {
    let mut emu = emulator(Model::Ubg04lxF01);
    let mut t = 0;
    let mut status = |line: &str| {
        t += MS;
        let reply = ask(&mut emu, line, t);
        status_of(&reply).to_string()
    };
    assert_eq!(status("BM"), "00P");
    assert_eq!(status("BM"), "02R");
    assert_eq!(status("TM1"), "04T");
    assert_eq!(status("TM2"), "03S");
    assert_eq!(status("TM0"), "00P");
    assert_eq!(status("TM0"), "02R");
    // Time-adjust refuses everything else, QT included (the "stuck in TM" sign).
    assert_eq!(status("QT"), "0Ee");
    assert_eq!(status("VV"), "0Ee");
    assert_eq!(status("TM1"), "00P");
    assert_eq!(status("TM2"), "00P");
    // TM0 switched the laser off.
    assert_eq!(status("GD0044072501"), "10Q");
    assert_eq!(status("SCIP2.0"), "0Ee");
    assert_eq!(status("CR00"), "03S");
    assert_eq!(status("CR05"), "00P");
    assert_eq!(status("CR05"), "03S");
    assert_eq!(status("CR11"), "02R");
    assert_eq!(status("CR99"), "00P");
    assert_eq!(status("SS019200"), "03S");
    assert_eq!(status("SS038400"), "02R");
    assert_eq!(status("SS115200"), "00P");
    assert_eq!(status("HS1"), "00P");
    assert_eq!(status("HS1"), "02R");
    assert_eq!(status("RS"), "00P");
    assert_eq!(status("SS019200"), "03S");
    assert_eq!(status("HS0"), "02R");
    let mut utm = emulator(Model::Utm30lx);
    assert_eq!(status_of(&ask(&mut utm, "CR00", 0)), "04T");
    assert_eq!(status_of(&ask(&mut utm, "SS115200", 0)), "04T");
    assert_eq!(status_of(&ask(&mut utm, "HS1", 0)), "03S");
    let mut urg = emulator(Model::Urg04lx);
    assert_eq!(status_of(&ask(&mut urg, "HS1", 0)), "03S");
}

#[test]
fn bad_requests_get_their_statuses() {
    let mut emu = emulator(Model::Ubg04lxF01);
    for (line, status) in [
        ("MDx044072501000", "01Q"),
        ("MD00440x2501000", "02R"),
        ("MD004407250x000", "03S"),
        ("MD0044072501x00", "06V"),
        ("MD00440725010x0", "07W"),
        ("GD0000076901", "04T"),
        ("GD0100009001", "05U"),
        ("GD004407250", "0Cc"),
        ("BM0", "0Cc"),
        ("TM3", "01Q"),
        ("CRx0", "01Q"),
        ("SS11520x", "01Q"),
        ("HS2", "01Q"),
        ("VV;0123456789abcdefg", "0Gg"),
        ("VV;a-b", "0Hh"),
    ] {
        let reply = ask(&mut emu, line, 0);
        assert_eq!(reply, format!("{line}\n{status}\n\n"), "{line}");
    }
    // Commands the codec does not know are echoed and refused the same way.
    assert_eq!(ask(&mut emu, "%ST", 0), "%ST\n0Ee\n\n");
    assert_eq!(ask(&mut emu, "XX", 0), "XX\n0Ee\n\n");
    // A line too long to be a request is dropped.
    assert!(emu.feed(&[b'A'; 100], 0).is_empty());
    assert_eq!(emu.feed(b"\nQT\r\n", 0), b"QT\n00P\n\n");
    let counters = emu.counters();
    assert_eq!(counters.overlong_lines, 1);
    assert_eq!(counters.refusals, 17);
}

#[test]
fn scip11_boot_until_scip2() {
    let scip11 = EmulatorConfig {
        boot_in_scip11: true,
        ..config(Model::Urg04lx)
    };
    let mut emu = UrgEmulator::new(scip11, Box::new(Ramp), 0).expect("valid");
    assert_eq!(ask(&mut emu, "QT", 0), "QT\nE\n\n");
    assert_eq!(ask(&mut emu, "V", 0), "V\nE\n\n");
    assert_eq!(ask(&mut emu, "SCIP2.0", 0), "SCIP2.0\n0\n\n");
    assert_eq!(ask(&mut emu, "QT", 0), "QT\n00P\n\n");
    assert_eq!(ask(&mut emu, "SCIP2.0", 0), "SCIP2.0\n0Ee\n\n");
    let ubg = EmulatorConfig {
        boot_in_scip11: true,
        ..config(Model::Ubg04lxF01)
    };
    assert_eq!(
        UrgEmulator::in_room(ubg, 0).err(),
        Some(ConfigError::NoScip11(Model::Ubg04lxF01))
    );
}

#[test]
fn timestamps_follow_offset_and_drift_and_wrap() {
    let offset_ms = (COUNTER_MODULUS_MS - 60) as f64 + 0.25;
    let drift = 1e-3;
    let drifting = EmulatorConfig {
        clock: ClockConfig { offset_ms, drift },
        ..config(Model::Ubg04lxF01)
    };
    let start_ns = 5_000 * MS;
    let mut emu = UrgEmulator::new(drifting, Box::new(Ramp), start_ns).expect("valid");
    ask(&mut emu, "MD0044072501000", start_ns);
    emu.poll(start_ns + 500 * MS);
    let log: Vec<ScanRecord> = emu.scan_log().records().copied().collect();
    assert_eq!(log.len(), 19);
    for record in &log {
        let host_ms = (record.step0_host_ns - start_ns) as f64 / 1e6;
        let expected = (offset_ms + (1.0 + drift) * host_ms).floor() as i64;
        assert_eq!(
            i64::from(record.timestamp_ms),
            expected.rem_euclid(COUNTER_MODULUS_MS)
        );
    }
    assert!(log.iter().any(|r| r.timestamp_ms < 100), "wrapped");
    // The motor turns by the device's crystal: 25 ms of device time per scan.
    for pair in log.windows(2) {
        let host_period_ns = pair[1].step0_host_ns - pair[0].step0_host_ns;
        assert!((host_period_ns - 24_975_025).abs() <= 1, "{host_period_ns}");
        let device_period = (i64::from(pair[1].timestamp_ms) - i64::from(pair[0].timestamp_ms))
            .rem_euclid(COUNTER_MODULUS_MS);
        assert!((24..=26).contains(&device_period));
    }
    // TM1 reads the same counter.
    ask(&mut emu, "TM0", start_ns + 600 * MS);
    let tm1 = decode(ask(&mut emu, "TM1;t", start_ns + 600 * MS).as_bytes());
    assert_eq!(
        tm1[0].time_ms(),
        Some(emu.device_counter_ms(start_ns + 600 * MS))
    );
}

#[test]
fn the_scan_period_is_the_profiles_or_the_configured_one() {
    for (setup, period_ns) in [
        (config(Model::Ubg04lxF01), 25 * MS),
        (config(Model::Urg04lx), 100 * MS),
        (config(Model::Utm30lx), 25 * MS),
        (
            EmulatorConfig {
                scan_period_ms: Some(28.0),
                ..config(Model::Ubg04lxF01)
            },
            28 * MS,
        ),
    ] {
        let mut emu = UrgEmulator::new(setup, Box::new(Ramp), 0).expect("valid");
        ask(&mut emu, "MD0044072501000", 0);
        emu.poll(1_000 * MS);
        let step0: Vec<i64> = emu.scan_log().records().map(|r| r.step0_host_ns).collect();
        assert!(step0.len() >= 9);
        assert!(step0.windows(2).all(|w| w[1] - w[0] == period_ns));
    }
}

#[test]
fn rs_resets_the_counter_and_cr_slows_the_motor() {
    let late = EmulatorConfig {
        clock: ClockConfig {
            offset_ms: 1e6,
            drift: 0.0,
        },
        ..config(Model::Ubg04lxF01)
    };
    let mut emu = UrgEmulator::new(late, Box::new(Ramp), 0).expect("valid");
    assert_eq!(emu.device_counter_ms(10 * MS), 1_000_010);
    ask(&mut emu, "RS", 10 * MS);
    assert_eq!(emu.device_counter_ms(52 * MS), 42);
    ask(&mut emu, "CR10", 100 * MS);
    assert!(ask(&mut emu, "II", 100 * MS).contains("SCSP:10%Down(2160[rpm])"));
    ask(&mut emu, "MD0044072501002", 100 * MS);
    emu.poll(1_000 * MS);
    let step0: Vec<i64> = emu.scan_log().records().map(|r| r.step0_host_ns).collect();
    assert_eq!(step0, vec![100 * MS + 27_777_778, 100 * MS + 55_555_556]);
}

#[test]
fn rb_twice_reboots() {
    let mut emu = emulator(Model::Utm30lx);
    ask(&mut emu, "BM", 0);
    assert_eq!(ask(&mut emu, "RB", MS), "RB\n01Q\n\n");
    assert_eq!(
        ask(&mut emu, "RB", 2_000 * MS),
        "RB\n01Q\n\n",
        "too late: armed again"
    );
    assert_eq!(ask(&mut emu, "RB", 2_500 * MS), "RB\n00P\n\n");
    assert_eq!(ask(&mut emu, "VV", 3_000 * MS), "", "rebooting");
    assert_eq!(emu.next_due_ns(), Some(3_500 * MS));
    assert!(emu.poll(3_500 * MS).is_empty());
    assert_eq!(emu.device_counter_ms(3_600 * MS), 100);
    assert_eq!(status_of(&ask(&mut emu, "BM", 3_600 * MS)), "00P");
}

#[test]
fn gd_right_after_bm_waits_for_the_first_full_scan() {
    let mut emu = emulator(Model::Ubg04lxF01);
    ask(&mut emu, "BM", 10 * MS);
    assert_eq!(ask(&mut emu, "GD0044072501", 11 * MS), "");
    // Scan 1 (step 0 at 25 ms) is the first after the laser came on.
    assert_eq!(emu.next_due_ns(), Some(25 * MS + 17_700_195));
    let replies = decode(&emu.poll(50 * MS));
    assert_eq!(replies.len(), 1);
    assert_eq!(replies[0].scan().map(|s| s.timestamp_ms), Some(25));
}

#[test]
fn pacing_at_19200_takes_10_bit_times_per_byte() {
    let serial = EmulatorConfig {
        link: Link::Serial { bit_rate: None },
        ..config(Model::Ubg04lxF01)
    };
    let mut emu = UrgEmulator::new(serial, Box::new(Ramp), 0).expect("valid");
    assert!(emu.feed(b"BM\n", 0).is_empty());
    assert_eq!(emu.next_due_ns(), Some(520_833));
    assert_eq!(emu.poll(520_833), b"B");
    // "BM\n00P\n\n" is 8 bytes: 8 · 10 / 19 200 s.
    assert_eq!(emu.poll(4_166_665), b"M\n00P\n");
    assert_eq!(emu.poll(4_166_666), b"\n");
    // SS: its own reply at the old rate, later ones at the new.
    assert!(emu.feed(b"SS115200\n", 10 * MS).is_empty());
    assert_eq!(emu.poll(10 * MS + 7_291_666), b"SS115200\n00P\n\n");
    assert!(emu.feed(b"QT\n", 20 * MS).is_empty());
    // 8 bytes at 115 200 bit/s: 694 444 ns.
    assert_eq!(emu.poll(20 * MS + 694_443), b"QT\n00P\n");
    assert_eq!(emu.poll(20 * MS + 694_444), b"\n");
    let usb = EmulatorConfig {
        link: Link::Serial { bit_rate: None },
        ..config(Model::Utm30lx)
    };
    assert_eq!(
        UrgEmulator::in_room(usb, 0).err(),
        Some(ConfigError::NoSerial(Model::Utm30lx))
    );
}

/// A session touching every command, on a virtual clock.
fn session(emu: &mut UrgEmulator) -> Vec<u8> {
    let mut out = Vec::new();
    let mut t = 0;
    for line in [
        "VV",
        "PP",
        "II",
        "TM0",
        "TM1;a",
        "TM1;b",
        "TM2",
        "BM",
        "MD0044072501000;s",
        "GD0044072503",
    ] {
        t += 3 * MS;
        out.extend(emu.feed(format!("{line}\n").as_bytes(), t));
    }
    while t < 2_000 * MS {
        t += MS;
        out.extend(emu.poll(t));
    }
    for line in ["II", "QT", "MS0044072501005", "RS", "BM", "GS0044072502"] {
        t += 30 * MS;
        out.extend(emu.feed(format!("{line}\n").as_bytes(), t));
    }
    out.extend(emu.poll(t + 1_000 * MS));
    out
}

#[test]
fn everything_sent_decodes_without_error() {
    let mut emu = UrgEmulator::in_room(config(Model::Ubg04lxF01), 0).expect("valid");
    let bytes = session(&mut emu);
    let replies = decode(&bytes);
    let counters = emu.counters();
    assert_eq!(replies.len() as u64, counters.replies);
    assert_eq!(bytes.len() as u64, counters.bytes);
    assert!(counters.scans > 70, "{counters:?}");
    assert_eq!(counters.refusals, 0);
    assert!(replies.iter().all(|r| r.outcome().is_ok()));
}

#[test]
fn faults_are_counted_and_repeat_with_the_seed() {
    let faulty = |seed| EmulatorConfig {
        faults: FaultConfig {
            seed,
            flip_byte_probability: 1e-3,
            drop_byte_probability: 1e-3,
            delay_probability: 0.1,
            max_delay_ns: 10 * MS,
            garbage_probability: 0.05,
            max_garbage_len: 30,
            ..FaultConfig::default()
        },
        ..config(Model::Ubg04lxF01)
    };
    let run = |seed| {
        let mut emu = UrgEmulator::in_room(faulty(seed), 0).expect("valid");
        let bytes = session(&mut emu);
        (bytes, emu.counters())
    };
    let (a, counts) = run(7);
    let (b, _) = run(7);
    let (c, _) = run(8);
    assert_eq!(a, b, "same seed, same bytes");
    assert_ne!(a, c);
    assert!(
        counts.flipped_bytes > 0 && counts.dropped_bytes > 0,
        "{counts:?}"
    );
    assert!(
        counts.delayed_replies > 0 && counts.garbage_bytes > 0,
        "{counts:?}"
    );
    assert_eq!(a.len() as u64, counts.bytes);
    // The decoder notices the damage.
    let mut decoder = Decoder::new();
    decoder.push(&a);
    assert!(decoder.events().any(|e| matches!(e, Event::Error(_))));
}

#[test]
fn disconnects_lose_output_and_come_back() {
    let flaky = EmulatorConfig {
        faults: FaultConfig {
            seed: 3,
            disconnect_probability: 0.2,
            reconnect_after_ns: 100 * MS,
            ..FaultConfig::default()
        },
        ..config(Model::Ubg04lxF01)
    };
    let mut emu = UrgEmulator::in_room(flaky, 0).expect("valid");
    emu.feed(b"MD0044072501000\n", 0);
    let mut downs = 0;
    let mut was_up = true;
    for t in (0..5_000).map(|ms| ms * MS) {
        emu.poll(t);
        let up = emu.link() == LinkState::Up;
        downs += usize::from(was_up && !up);
        was_up = up;
    }
    let counters = emu.counters();
    assert_eq!(counters.injected_disconnects, counters.unplugs);
    assert!(downs > 3 && counters.lost_bytes > 0, "{counters:?}");
    // Explicit unplug: input is not heard until replug.
    emu.unplug(6_000 * MS, None);
    assert!(emu.feed(b"QT\n", 6_001 * MS).is_empty());
    emu.replug();
    assert_eq!(emu.feed(b"QT\n", 6_002 * MS), b"QT\n00P\n\n");
}

#[test]
fn host_disconnect_stops_the_stream() {
    let mut emu = emulator(Model::Utm30lx);
    emu.feed(b"MD0000108001000\n", 0);
    assert!(!emu.poll(100 * MS).is_empty());
    emu.host_disconnected();
    assert!(emu.poll(1_000 * MS).is_empty());
    assert_eq!(status_of(&ask(&mut emu, "BM", 1_000 * MS)), "02R");
}

#[test]
fn out_of_range_values_and_status_sums() {
    // UTM ranges above 4095 mm cannot travel in MS's 12 bits: they go as 0.
    struct Far;
    impl RangeSource for Far {
        fn scan(&mut self, _: i64, _: &Parameters, first: u32, last: u32) -> ScanValues {
            ScanValues {
                ranges_mm: (first..=last).map(|_| 30_000).collect(),
                intensities: None,
            }
        }
    }
    let mut emu = UrgEmulator::new(config(Model::Utm30lx), Box::new(Far), 0).expect("valid");
    ask(&mut emu, "BM", 0);
    let gs = decode(ask(&mut emu, "GS0000000101", 50 * MS).as_bytes());
    assert_eq!(gs[0].scan().map(|s| s.ranges.clone()), Some(vec![0, 0]));
    let ge = decode(ask(&mut emu, "GE0000000101", 50 * MS).as_bytes());
    assert_eq!(
        ge[0].scan().and_then(|s| s.intensities.clone()),
        Some(vec![0, 0])
    );
    assert_eq!(ge[0].status, Status::OK);
}

proptest::proptest! {
    #![proptest_config(proptest::prelude::ProptestConfig::with_cases(48))]

    /// Whatever the host sends (valid, refused, badly timed), every byte the emulator emits
    /// decodes, one reply per counted reply.
    #[test]
    fn any_session_decodes(
        model in proptest::sample::select(Model::ALL.to_vec()),
        steps in proptest::collection::vec((0usize..REQUESTS.len(), 0i64..60), 1..40),
    ) {
        let mut emu = UrgEmulator::in_room(config(model), 0).expect("valid");
        let mut bytes = Vec::new();
        let mut t = 0;
        for (request, wait_ms) in steps {
            t += wait_ms * MS;
            bytes.extend(emu.feed(REQUESTS[request].as_bytes(), t));
        }
        bytes.extend(emu.poll(t + 3_000 * MS));
        let replies = decode(&bytes);
        proptest::prop_assert_eq!(replies.len() as u64, emu.counters().replies);
    }
}

/// Requests for the property test: every command, valid and not, with tags and terminators.
const REQUESTS: &[&str] = &[
    "VV\n",
    "PP\n",
    "II;i\n",
    "BM\n",
    "QT\n",
    "RS\n",
    "TM0\n",
    "TM1;t\n",
    "TM2\n",
    "MD0044072501003\n",
    "MS0000076802100\r\n",
    "ME0000108001000\n",
    "GD0044072501\r",
    "GS0100020005\n",
    "GE0000000010\n",
    "CR05\n",
    "CR00\n",
    "SS115200\n",
    "HS1\n",
    "RB\n",
    "SCIP2.0\n",
    "MD9999000001000\n",
    "GD00440x2501\n",
    "VV;bad-tag\n",
    "TM5\n",
    "BM1\n",
];
