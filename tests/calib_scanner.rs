//! Scanner-mechanics calibration on the virtual rig: sessions recorded through the real
//! recorder at two nodding speeds, calibrated from the nominal mechanics, compared with the
//! simulator's truth.

mod sweep_support;

use sweep_support::*;

/// The `[sweep]` table body of a nodding sweep over ±30° at `speed_deg_per_s`.
fn nodding(speed_deg_per_s: f64) -> String {
    format!(
        "mode = \"nodding\"\nstart_deg = -30.0\nend_deg = 30.0\nspeed_deg_per_s = {speed_deg_per_s:.1}\n\
         step_deg = 2.0\nsettle_s = 0.2\nscans_per_step = 4"
    )
}

fn realistic(speed_deg_per_s: f64, seconds: f64) -> Session {
    record_session(&SessionConfig {
        ideal: false,
        seconds,
        poll_hz: 100.0,
        sweep: Some(nodding(speed_deg_per_s)),
    })
}

/// Records the two sessions into `$SCANRIG_DEV_DIR` for working on the estimator by hand.
#[test]
#[ignore = "a development helper"]
fn dev_record_sessions() {
    let dir = std::path::PathBuf::from(std::env::var("SCANRIG_DEV_DIR").expect("SCANRIG_DEV_DIR"));
    for speed in [30.0, 60.0] {
        let session = realistic(speed, 9.0);
        std::fs::copy(&session.path, dir.join(format!("nod{speed:.0}.mcap"))).expect("copied");
        session
            .truth
            .calibration()
            .save(&dir.join("truth.toml"))
            .expect("saved");
    }
}
