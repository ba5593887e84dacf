//! `scanrig sim urg` as users run it: it prints its device, serves a real serial-port client
//! on the stable link, and on SIGTERM stops cleanly, removing the link.

use std::io::{Read, Write};
use std::process::Command;
use std::time::{Duration, Instant};

use scanrig_urg::scip::{Decoder, Event, Parameters};

mod common;

use common::{start_sim, stop_cleanly};

#[test]
fn serves_the_stable_link_until_sigterm() {
    let dir = tempfile::tempdir().unwrap();
    let (sim, printed) = start_sim(&["urg", "--profile", "urg-04lx"], dir.path());
    let link = dir.path().join("scanrig-sim").join("urg");
    assert_eq!(
        printed["path"],
        link.to_string_lossy().as_ref(),
        "{printed}"
    );
    assert_eq!(printed["model"], "urg-04lx");

    let mut port = serialport::new(link.to_string_lossy(), 19_200)
        .timeout(Duration::from_millis(100))
        .open()
        .unwrap();
    port.write_all(b"PP\n").unwrap();
    let mut decoder = Decoder::new();
    let mut buf = [0u8; 512];
    let deadline = Instant::now() + Duration::from_secs(3);
    let reply = loop {
        assert!(Instant::now() < deadline, "no PP reply");
        if let Ok(n) = port.read(&mut buf) {
            decoder.push(&buf[..n]);
        }
        if let Some(Event::Reply(reply)) = decoder.next_event() {
            break reply;
        }
    };
    assert_eq!(Parameters::from_reply(&reply).unwrap().scan_rpm, 600);
    drop(port);

    stop_cleanly(sim);
    assert!(std::fs::symlink_metadata(&link).is_err(), "link removed");
}

#[test]
fn an_unknown_profile_is_a_clear_error() {
    let out = Command::new(env!("CARGO_BIN_EXE_scanrig"))
        .args(["sim", "urg", "--profile", "urg-08"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("unknown URG profile \"urg-08\""),
        "{stderr}"
    );
}
