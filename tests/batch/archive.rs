//! The archive every test of this binary reads: made once from the virtual rig.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use super::{common, path};

/// A short nodding sweep (±15° at 30°/s: a second a sweep) with the camera.
const RIG: &str = r#"
[urg]
port = "sim:urg"
clock_burst_samples = 10
clock_burst_interval_s = 30.0

[servo]
port = "sim:maestro"
channel = 0
poll_hz = 100.0

[sweep]
mode = "nodding"
start_deg = -15.0
end_deg = 15.0
speed_deg_per_s = 30.0
step_deg = 2.0
settle_s = 0.2
scans_per_step = 4

[camera]
source = "socket"
path = "sim:camera.sock"
storage = "png"
"#;

pub struct Archive {
    _tmp: tempfile::TempDir,
    /// The recordings: `a.mcap`, `site/r_0001.mcap`…, `filtered.mcap`, `copies/a.mcap`,
    /// `damaged.mcap` (cut short).
    pub dir: PathBuf,
    /// The rig's true calibration, and a second one (another servo zero).
    pub calibration: PathBuf,
    pub second_calibration: PathBuf,
    /// Where tests put their outputs.
    pub scratch: PathBuf,
}

/// The recordings that process (every one but the damaged).
pub const GOOD: [&str; 4] = ["a", "copies/a", "filtered", "site/r"];

/// Each recording's status when every good one ends as `good` (the damaged one fails).
pub fn expected_statuses(good: &str) -> std::collections::BTreeMap<String, String> {
    let mut expected: std::collections::BTreeMap<String, String> =
        GOOD.iter().map(|r| (r.to_string(), good.into())).collect();
    expected.insert("damaged".into(), "failed".into());
    expected
}

pub fn archive() -> &'static Archive {
    static ARCHIVE: OnceLock<Archive> = OnceLock::new();
    ARCHIVE.get_or_init(make)
}

fn make() -> Archive {
    let tmp = crate::common::shared_fixture_dir();
    let dir = tmp.path().join("archive");
    let truth = tmp.path().join("truth");
    let runtime = tmp.path().join("runtime");
    for d in [
        &dir,
        &truth,
        &runtime,
        &dir.join("site"),
        &dir.join("copies"),
    ] {
        std::fs::create_dir_all(d).unwrap();
    }
    let (sim, _) = common::start_sim(&["--truth", path(&truth)], &runtime);
    let rig = tmp.path().join("rig.toml");
    std::fs::write(&rig, RIG).unwrap();
    let rotated = tmp.path().join("rotated.toml");
    std::fs::write(&rotated, format!("{RIG}\n[output]\nrotate_s = 1.5\n")).unwrap();
    record(&runtime, &rig, &dir.join("a.mcap"));
    record(&runtime, &rotated, &dir.join("site/r.mcap"));
    common::stop_cleanly(sim);
    assert!(dir.join("site/r_0002.mcap").exists(), "rotated into parts");
    let filtered = common::scanrig(&[
        "filter",
        path(&dir.join("a.mcap")),
        "-o",
        path(&dir.join("filtered.mcap")),
        "--start",
        "0.5",
    ]);
    assert!(filtered.status.success(), "{filtered:?}");
    std::fs::copy(dir.join("a.mcap"), dir.join("copies/a.mcap")).unwrap();
    let bytes = std::fs::read(dir.join("a.mcap")).unwrap();
    std::fs::write(dir.join("damaged.mcap"), &bytes[..bytes.len() / 3]).unwrap();

    let calibration = truth.join("calibration.toml");
    let text = std::fs::read_to_string(&calibration).unwrap();
    let second_calibration = tmp.path().join("second.toml");
    let changed = text.replacen("servo_zero_rad = ", "servo_zero_rad = 0.002 + ", 1);
    let changed = rewrite_zero(&changed);
    assert_ne!(changed, text);
    std::fs::write(&second_calibration, changed).unwrap();
    let scratch = tmp.path().join("out");
    Archive {
        _tmp: tmp,
        dir,
        calibration,
        second_calibration,
        scratch,
    }
}

/// `servo_zero_rad = 0.002 + X` written as one number.
fn rewrite_zero(text: &str) -> String {
    text.lines()
        .map(
            |line| match line.strip_prefix("servo_zero_rad = 0.002 + ") {
                Some(x) => format!(
                    "servo_zero_rad = {}",
                    0.002 + x.trim().parse::<f64>().expect("a number")
                ),
                None => line.to_owned(),
            },
        )
        .collect::<Vec<_>>()
        .join("\n")
        + "\n"
}

fn record(runtime: &Path, config: &Path, out: &Path) {
    let status = std::process::Command::new(env!("CARGO_BIN_EXE_scanrig"))
        .args([
            "record",
            "-c",
            path(config),
            "-o",
            path(out),
            "--sweeps",
            "3",
        ])
        .env("XDG_RUNTIME_DIR", runtime)
        .output()
        .expect("scanrig record runs");
    assert!(status.status.success(), "{status:?}");
}
