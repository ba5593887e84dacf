//! `scanrig info` reports clock-sync quality for files with `/urg/clock` TM1 samples.

mod common;

use common::*;
use scanrig_log::msg::builtin_interfaces::Time;
use scanrig_log::msg::scanrig_msgs::ClockSample;
use scanrig_log::msg::std_msgs::Header;
use scanrig_log::{LogWriter, MessageTimes, WriterOptions};

#[test]
fn info_reports_drift_and_residuals_of_the_tm1_samples() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("clock.mcap");
    let writer = LogWriter::create(&path, WriterOptions::default()).unwrap();
    let channel = writer.add_channel::<ClockSample>("/urg/clock").unwrap();
    // A device clock 5 s ahead running 100 ppm fast; bursts of 10 samples every 60 s for
    // 10 minutes, 1 ms round trips.
    let mut rng = 0x9e37_79b9_7f4a_7c15_u64;
    for burst in 0..11u32 {
        for i in 0..10i64 {
            rng ^= rng << 13;
            rng ^= rng >> 7;
            rng ^= rng << 17;
            let send = T0_NS as i64 + i64::from(burst) * 60_000_000_000 + i * 3_000_000;
            let recv = send + 1_000_000 + (rng % 200_000) as i64;
            let mid_ms = ((send + recv) / 2 - T0_NS as i64) as f64 * 1e-6;
            let device_ms = (5_000.0 + mid_ms * (1.0 + 100e-6)).floor() as u32 & 0xFF_FFFF;
            let msg = ClockSample {
                header: Header::new(recv, "laser"),
                send_time: Time::from_nanos(send),
                receive_time: Time::from_nanos(recv),
                device_ms,
                burst,
                tag: format!("T{burst}x{i}"),
            };
            let times = MessageTimes {
                log_time_ns: recv as u64,
                publish_time_ns: recv as u64,
            };
            writer.write(channel, times, &msg).unwrap();
        }
    }
    writer.finish().unwrap();

    let out = scanrig(&["info", "--json", path.to_str().unwrap()]);
    assert!(out.status.success(), "{out:?}");
    let json: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let clock = &json[0]["clock"];
    assert_eq!(clock["samples"], 110);
    assert_eq!(clock["bursts"], 11);
    let drift = clock["quality"]["drift_ppm"].as_f64().unwrap();
    assert!((drift - 100.0).abs() < 2.0, "drift {drift} ppm");
    assert!(clock["quality"]["tm1_residual_rms_ns"].as_f64().unwrap() < 500_000.0);

    let text =
        String::from_utf8_lossy(&scanrig(&["info", path.to_str().unwrap()]).stdout).into_owned();
    assert!(
        text.contains("clock sync: 110 TM1 samples in 11 bursts"),
        "{text}"
    );
}
