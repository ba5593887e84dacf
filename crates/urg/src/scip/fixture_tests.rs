//! Replays the real sensor captures in `tests/fixtures/scip/` (see its README) through the
//! codec: every reply decodes with every checksum verified, re-encodes to the same bytes, and
//! answers the request the host wrote; the values match what the captures' README records.

use std::path::PathBuf;

use super::checksum::{check_info_line, check_line};
use super::*;

fn fixture(name: &str) -> Vec<u8> {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../tests/fixtures/scip")
        .join(name);
    std::fs::read(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// The payloads of a capture, in the pieces the host read or wrote.
fn records(name: &str) -> Vec<Vec<u8>> {
    let bytes = fixture(name);
    let records = crate::capture::parse_capture(&bytes).unwrap_or_else(|e| panic!("{name}: {e}"));
    records.iter().map(|r| r.payload.to_vec()).collect()
}

/// Decodes a `.logr` capture fed in the pieces the host read; any decode error fails.
fn replies(name: &str) -> Vec<Reply> {
    let mut decoder = Decoder::new();
    let mut replies = Vec::new();
    for piece in records(name) {
        decoder.push(&piece);
        for event in decoder.events() {
            match event {
                Event::Reply(reply) => replies.push(reply),
                Event::Error(error) => panic!("{name}: {error}"),
            }
        }
    }
    assert_eq!(decoder.buffered(), 0, "{name}: incomplete reply at the end");
    assert_eq!(decoder.discarded_bytes(), 0);
    replies
}

/// The requests of a `.logw` capture.
fn requests(name: &str) -> Vec<Request> {
    let stream = records(name).concat();
    stream
        .split(|&b| b == b'\n')
        .filter(|line| !line.is_empty())
        .map(|line| Request::parse(line).unwrap_or_else(|e| panic!("{name}: {e}")))
        .collect()
}

/// The echoes a sensor sends for `requests`: one each, plus one per scan of MD/MS/ME with the
/// remaining count.
fn expected_echoes(requests: &[Request]) -> Vec<Vec<u8>> {
    let mut echoes = Vec::new();
    for request in requests {
        echoes.push(request.echo());
        let scans = request.command.scans().map_or(0, |n| n.get());
        for remaining in (0..scans).rev() {
            let scans = ScanCount::new(remaining).expect("fits");
            echoes.push(request.command.with_scans(scans).echo(request.tag.as_ref()));
        }
    }
    echoes
}

const CAPTURES: [&str; 3] = ["example_urg_04lx", "example_utm_30lx", "example_uxm_30lx_e"];

#[test]
fn every_reply_decodes_reencodes_and_answers_its_request() {
    for capture in CAPTURES {
        let replies = replies(&format!("{capture}.logr"));
        let stream = records(&format!("{capture}.logr")).concat();
        assert_eq!(
            replies
                .iter()
                .flat_map(|r| r.raw.clone())
                .collect::<Vec<_>>(),
            stream,
            "{capture}: replies must cover every byte"
        );
        for reply in &replies {
            assert_eq!(
                Reply::parse(&reply.raw).as_ref(),
                Ok(reply),
                "{capture}: replay"
            );
            assert_eq!(
                encode_reply(&reply.echo.line, reply.status, &reply.body).as_ref(),
                Ok(&reply.raw),
                "{capture}: re-encoding {}",
                String::from_utf8_lossy(&reply.echo.line)
            );
        }
        let echoes: Vec<_> = replies.iter().map(|r| r.echo.line.clone()).collect();
        assert_eq!(
            echoes,
            expected_echoes(&requests(&format!("{capture}.logw"))),
            "{capture}"
        );
    }
}

#[test]
fn every_checksum_verifies() {
    let mut checked = 0;
    for capture in CAPTURES {
        for reply in replies(&format!("{capture}.logr")) {
            let info = matches!(
                reply.echo.code,
                CommandCode::Vv | CommandCode::Pp | CommandCode::Ii
            );
            let lines = reply.raw.split(|&b| b == b'\n').filter(|l| !l.is_empty());
            for (i, line) in lines.enumerate().skip(1) {
                let verified = if info && i > 1 {
                    check_info_line(line).is_ok()
                } else {
                    check_line(line).is_ok()
                };
                assert!(verified, "{capture}: {}", String::from_utf8_lossy(line));
                checked += 1;
            }
        }
    }
    assert!(checked > 300, "only {checked} lines checked");
}

fn find(replies: &[Reply], code: CommandCode) -> Vec<&Reply> {
    replies.iter().filter(|r| r.echo.code == code).collect()
}

fn sensor_info(replies: &[Reply]) -> SensorInfo {
    let first = |code| {
        find(replies, code)
            .into_iter()
            .next()
            .expect("reply present")
    };
    SensorInfo::from_replies(
        first(CommandCode::Vv),
        first(CommandCode::Pp),
        first(CommandCode::Ii),
    )
    .expect("valid info")
}

/// DMIN, DMAX, ARES, AMIN, AMAX, AFRT, SCAN.
fn geometry(pp: &Parameters) -> [u32; 7] {
    [
        pp.dmin_mm,
        pp.dmax_mm,
        pp.ares,
        pp.amin,
        pp.amax,
        pp.afrt,
        pp.scan_rpm,
    ]
}

#[test]
fn urg_04lx_gd_scan_and_info() {
    let replies = replies("example_urg_04lx.logr");
    let info = sensor_info(&replies);
    assert_eq!(info.version.product, "SOKUIKI Sensor URG-04LX");
    assert_eq!(info.version.firmware, "3.1.04(02/Aug./2007)");
    assert_eq!(info.version.serial, "H0706400");
    let pp = &info.parameters;
    assert_eq!(geometry(pp), [20, 5600, 1024, 44, 725, 384, 600]);
    assert_eq!(pp.step_count(), 682);
    assert!(info.status.laser_on);
    assert_eq!(
        info.status.time_ms, 0x6A_5404,
        "hex TIME on firmware 3.1.04"
    );

    let bm = find(&replies, CommandCode::Bm);
    assert_eq!(
        bm.first().map(|r| r.outcome()),
        Some(Err(StatusError::Laser(LaserError::AlreadyOn)))
    );
    let cr = find(&replies, CommandCode::Cr);
    assert_eq!(
        cr.first().map(|r| r.outcome()),
        Some(Err(StatusError::MotorSpeed(
            MotorSpeedError::AlreadyAtSpeed
        )))
    );

    let gd = find(&replies, CommandCode::Gd);
    let [gd] = gd.as_slice() else {
        panic!("one GD reply expected");
    };
    assert_eq!(gd.echo.line, b"GD0044072501");
    let scan = gd.scan().expect("scan");
    assert_eq!(scan.ranges.len(), 682);
    assert_eq!(scan.ranges.get(..3), Some(&[392, 392, 391][..]));
    assert_eq!(scan.timestamp_ms, 6_968_830, "JUGn");
    assert_eq!(scan.intensities, None);
    let classified: Vec<_> = scan.classified(pp.dmin_mm).take(3).collect();
    assert_eq!(
        classified,
        vec![
            Range::Distance(392),
            Range::Distance(392),
            Range::Distance(391)
        ]
    );
    // The second II was answered shortly before the scan.
    let last_ii = find(&replies, CommandCode::Ii).last().copied().expect("II");
    let ii = StatusInfo::from_reply(last_ii).expect("valid");
    assert!(ii.time_ms < scan.timestamp_ms && scan.timestamp_ms - ii.time_ms < 100);
}

#[test]
fn utm_30lx_me_scan() {
    let replies = replies("example_utm_30lx.logr");
    let pp = sensor_info(&replies).parameters;
    assert_eq!(geometry(&pp), [23, 60000, 1440, 0, 1080, 540, 2400]);
    assert_eq!(pp.angle_rad(540), 0.0);
    let cr = find(&replies, CommandCode::Cr);
    assert_eq!(
        cr.first().map(|r| r.outcome()),
        Some(Err(StatusError::MotorSpeed(MotorSpeedError::NotSupported)))
    );

    let me = find(&replies, CommandCode::Me);
    let [start, scan_reply] = me.as_slice() else {
        panic!("ME: expected the 00P reply and one scan");
    };
    assert_eq!(start.outcome(), Ok(Success::Ok));
    assert_eq!(start.body, Body::Empty);
    assert_eq!(start.remaining_scans(), Some(1));
    assert_eq!(scan_reply.outcome(), Ok(Success::ScanData));
    assert_eq!(scan_reply.remaining_scans(), Some(0));
    let scan = scan_reply.scan().expect("scan");
    assert_eq!(scan.ranges.len(), 1081);
    let intensities = scan.intensities.as_ref().expect("ME carries intensities");
    assert_eq!(intensities.len(), 1081);
    assert_eq!(scan.ranges.first(), Some(&45));
    assert_eq!(intensities.first(), Some(&1809));
}

#[test]
fn uxm_30lx_e_time_exchange() {
    let replies = replies("example_uxm_30lx_e.logr");
    let info = sensor_info(&replies);
    assert_eq!(
        geometry(&info.parameters),
        [100, 100_000, 1440, 0, 760, 380, 1200]
    );
    let tm = find(&replies, CommandCode::Tm);
    assert_eq!(tm.len(), 12);
    assert!(tm.iter().all(|r| r.outcome() == Ok(Success::Ok)));
    let times: Vec<u32> = tm.iter().filter_map(|r| r.time_ms()).collect();
    assert_eq!(times.len(), 10, "ten TM1 replies");
    // The counter never goes back; at ~1 ms per round trip it advances 0 or 1 ms per reply
    // (the capture repeats 3292607 once).
    assert!(
        times
            .windows(2)
            .all(|w| matches!(w, [a, b] if b >= a && b - a <= 2))
    );
    assert_eq!(times.first(), Some(&3_292_603));
    assert_eq!(times.last(), Some(&3_292_611));
    assert!(info.status.time_ms < 3_292_603, "II came before TM");

    let gd = find(&replies, CommandCode::Gd);
    let scan = gd.first().and_then(|r| r.scan()).expect("GD scan");
    assert_eq!(scan.ranges.len(), 761);
    assert!(scan.timestamp_ms > 3_292_611);
}
