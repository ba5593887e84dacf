//! The rig configuration `scanrig record` reads: one TOML file, documented field by field in
//! `tools/rig.example.toml`.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use scanrig_urg::device::Endpoint;

/// The whole rig.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RigConfig {
    pub urg: UrgConfig,
    pub servo: ServoConfig,
    #[serde(default)]
    pub sweep: SweepConfig,
    #[serde(default)]
    pub camera: CameraConfig,
    #[serde(default)]
    pub output: OutputConfig,
    /// A calibration file whose servo model converts angles to pulses (nominal if absent).
    #[serde(default)]
    pub calibration: Option<PathBuf>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct UrgConfig {
    /// Serial device (a udev link such as `/dev/urg`); or use `tcp`.
    #[serde(default)]
    pub port: Option<PathBuf>,
    #[serde(default = "default_urg_baud")]
    pub baud: u32,
    /// Ethernet models: `host:port`.
    #[serde(default)]
    pub tcp: Option<String>,
    /// TM1 exchanges per clock burst.
    #[serde(default = "default_burst_samples")]
    pub clock_burst_samples: usize,
    /// Pause the laser for a clock burst this often (between sweeps); 0: only at start.
    #[serde(default = "default_burst_interval")]
    pub clock_burst_interval_s: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ServoConfig {
    /// The Maestro's command port (a udev link such as `/dev/maestro`).
    pub port: PathBuf,
    #[serde(default = "default_servo_baud")]
    pub baud: u32,
    /// `compact` or `pololu`.
    #[serde(default = "default_protocol")]
    pub protocol: String,
    #[serde(default = "default_device_number")]
    pub device_number: u8,
    #[serde(default)]
    pub crc: bool,
    /// The channel the tilt servo is on.
    #[serde(default)]
    pub channel: u8,
    /// Position polls per second (replay interpolates the tilt from them; ≥ 50).
    #[serde(default = "default_poll_hz")]
    pub poll_hz: f64,
    /// Maestro acceleration limit, (¼ µs)/(10 ms)/(80 ms); 0 = unlimited.
    #[serde(default)]
    pub acceleration: u8,
}

/// How the servo moves the scanner.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SweepConfig {
    /// `nodding` (continuous between the two angles) or `step` (move, settle, scan).
    pub mode: String,
    pub start_deg: f64,
    pub end_deg: f64,
    /// Nodding: tilt rate.
    pub speed_deg_per_s: f64,
    /// Step: angle between steps.
    pub step_deg: f64,
    /// Step: wait after the controller reports the move done, for the shaft to settle.
    pub settle_s: f64,
    /// Step: scans taken at each step.
    pub scans_per_step: u32,
}

impl Default for SweepConfig {
    fn default() -> Self {
        Self {
            mode: "nodding".into(),
            start_deg: -30.0,
            end_deg: 30.0,
            speed_deg_per_s: 30.0,
            step_deg: 2.0,
            settle_s: 0.2,
            scans_per_step: 4,
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraConfig {
    /// `none`, `socket` (the virtual rig), `folder`, `v4l2`, `gstreamer`.
    pub source: String,
    /// Socket path, folder, or device, by source.
    #[serde(default)]
    pub path: Option<PathBuf>,
    /// GStreamer launch line ending in `appsink name=sink`.
    #[serde(default)]
    pub pipeline: Option<String>,
    /// Folder source: frames per second.
    #[serde(default = "default_rate")]
    pub rate_hz: f64,
    /// V4L2: frame size and rate to ask for.
    #[serde(default = "default_width")]
    pub width: u32,
    #[serde(default = "default_height")]
    pub height: u32,
    #[serde(default)]
    pub fps: Option<u32>,
    /// `raw` (as delivered), `png` (lossless) or `jpeg`.
    pub storage: String,
    #[serde(default = "default_jpeg_quality")]
    pub jpeg_quality: u8,
    /// The camera's clock minus the host's, s (socket source).
    #[serde(default)]
    pub clock_offset_s: f64,
    /// Frames that may wait for the writer; beyond it frames are dropped (and counted).
    #[serde(default = "default_queue")]
    pub queue_frames: usize,
}

impl Default for CameraConfig {
    fn default() -> Self {
        Self {
            source: "none".into(),
            path: None,
            pipeline: None,
            rate_hz: default_rate(),
            width: default_width(),
            height: default_height(),
            fps: None,
            storage: "raw".into(),
            jpeg_quality: default_jpeg_quality(),
            clock_offset_s: 0.0,
            queue_frames: default_queue(),
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OutputConfig {
    /// Start a new part at this size (MiB); 0: never.
    #[serde(default)]
    pub rotate_mib: u64,
    /// Start a new part after this long (s); 0: never.
    #[serde(default)]
    pub rotate_s: f64,
    /// Stop cleanly when free disk falls to this (MiB), so the summary still fits.
    #[serde(default = "default_reserve")]
    pub reserve_mib: u64,
    /// Chunk compression: `zstd` or `none` (for raw camera frames at rates zstd cannot keep
    /// up with).
    #[serde(default = "default_compression")]
    pub compression: String,
    #[serde(default = "default_zstd_level")]
    pub zstd_level: u32,
}

impl Default for OutputConfig {
    fn default() -> Self {
        Self {
            rotate_mib: 0,
            rotate_s: 0.0,
            reserve_mib: default_reserve(),
            compression: default_compression(),
            zstd_level: default_zstd_level(),
        }
    }
}

fn default_urg_baud() -> u32 {
    115_200
}
fn default_burst_samples() -> usize {
    10
}
fn default_burst_interval() -> f64 {
    60.0
}
fn default_servo_baud() -> u32 {
    115_200
}
fn default_protocol() -> String {
    "compact".into()
}
fn default_device_number() -> u8 {
    12
}
fn default_poll_hz() -> f64 {
    100.0
}
fn default_rate() -> f64 {
    10.0
}
fn default_width() -> u32 {
    752
}
fn default_height() -> u32 {
    480
}
fn default_jpeg_quality() -> u8 {
    90
}
fn default_queue() -> usize {
    8
}
fn default_compression() -> String {
    "zstd".into()
}
fn default_zstd_level() -> u32 {
    3
}
fn default_reserve() -> u64 {
    64
}

/// A config that cannot be used; names the file and field.
#[derive(Debug, thiserror::Error)]
#[error("{path}: {message}")]
pub struct ConfigError {
    pub path: PathBuf,
    pub message: String,
}

impl RigConfig {
    /// Reads and checks a config file; returns it with its exact text (stored in the recording).
    pub fn load(path: &Path) -> Result<(Self, String), ConfigError> {
        let error = |message: String| ConfigError {
            path: path.to_path_buf(),
            message,
        };
        let text = std::fs::read_to_string(path).map_err(|e| error(e.to_string()))?;
        let mut config = Self::parse(&text).map_err(error)?;
        config.resolve_sim_paths();
        Ok((config, text))
    }

    /// `sim:NAME` device paths point into the virtual rig's runtime folder
    /// ([`scanrig_core::contract::virtual_rig_dir`]), so one config serves whatever that folder is here.
    fn resolve_sim_paths(&mut self) {
        let resolve = |path: &mut PathBuf| {
            if let Some(name) = path.to_str().and_then(|p| p.strip_prefix("sim:")) {
                *path = scanrig_core::contract::virtual_rig_dir().join(name);
            }
        };
        if let Some(port) = self.urg.port.as_mut() {
            resolve(port);
        }
        resolve(&mut self.servo.port);
        if let Some(path) = self.camera.path.as_mut() {
            resolve(path);
        }
    }

    /// Parses and checks config text.
    pub fn parse(text: &str) -> Result<Self, String> {
        let config: RigConfig = toml::from_str(text).map_err(|e| e.to_string())?;
        config.check()?;
        Ok(config)
    }

    fn check(&self) -> Result<(), String> {
        let field = |name: &str, why: &str| Err(format!("{name}: {why}"));
        if self.urg.port.is_some() == self.urg.tcp.is_some() {
            return field("urg", "give exactly one of `port` or `tcp`");
        }
        if self.urg.clock_burst_samples == 0 {
            return field("urg.clock_burst_samples", "must be at least 1");
        }
        if self.urg.clock_burst_interval_s.is_nan() || self.urg.clock_burst_interval_s < 0.0 {
            return field("urg.clock_burst_interval_s", "must be 0 or positive");
        }
        if !matches!(self.servo.protocol.as_str(), "compact" | "pololu") {
            return field("servo.protocol", "must be \"compact\" or \"pololu\"");
        }
        if !(self.servo.poll_hz >= 50.0 && self.servo.poll_hz <= 1000.0) {
            return field(
                "servo.poll_hz",
                "must be between 50 and 1000 (replay needs ≥ 50 Hz)",
            );
        }
        let s = &self.sweep;
        if !matches!(s.mode.as_str(), "nodding" | "step") {
            return field("sweep.mode", "must be \"nodding\" or \"step\"");
        }
        if !(s.start_deg.is_finite() && s.end_deg.is_finite() && s.start_deg != s.end_deg) {
            return field(
                "sweep.end_deg",
                "the sweep needs two different finite angles",
            );
        }
        if s.mode == "nodding" && !(s.speed_deg_per_s > 0.0 && s.speed_deg_per_s.is_finite()) {
            return field("sweep.speed_deg_per_s", "must be positive");
        }
        if s.mode == "step" && !(s.step_deg > 0.0 && s.settle_s >= 0.0 && s.scans_per_step > 0) {
            return field(
                "sweep",
                "step mode needs step_deg > 0, settle_s ≥ 0, scans_per_step ≥ 1",
            );
        }
        let c = &self.camera;
        if !matches!(
            c.source.as_str(),
            "none" | "socket" | "folder" | "v4l2" | "gstreamer"
        ) {
            return field(
                "camera.source",
                "must be none, socket, folder, v4l2 or gstreamer",
            );
        }
        if !matches!(c.storage.as_str(), "raw" | "png" | "jpeg") {
            return field("camera.storage", "must be raw, png or jpeg");
        }
        if !(1..=100).contains(&c.jpeg_quality) {
            return field("camera.jpeg_quality", "must be 1 to 100");
        }
        if c.queue_frames == 0 {
            return field("camera.queue_frames", "must be at least 1");
        }
        if !matches!(self.output.compression.as_str(), "zstd" | "none") {
            return field("output.compression", "must be \"zstd\" or \"none\"");
        }
        if !(1..=22).contains(&self.output.zstd_level) {
            return field("output.zstd_level", "must be 1 to 22");
        }
        if self.output.rotate_s.is_nan() || self.output.rotate_s < 0.0 {
            return field("output.rotate_s", "must be 0 or positive");
        }
        Ok(())
    }

    /// Where the URG is.
    pub fn urg_endpoint(&self) -> Endpoint {
        match (&self.urg.port, &self.urg.tcp) {
            (Some(path), _) => Endpoint::Serial {
                path: path.clone(),
                baud: self.urg.baud,
            },
            (None, Some(address)) => Endpoint::Tcp {
                address: address.clone(),
            },
            (None, None) => unreachable!("checked by RigConfig::check"),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_example_configs_parse() {
        for name in ["rig.example.toml", "rig.sim.toml"] {
            let path = Path::new(env!("CARGO_MANIFEST_DIR"))
                .join("tools")
                .join(name);
            if let Err(e) = RigConfig::load(&path) {
                panic!("{e}");
            }
        }
    }

    #[test]
    fn bad_fields_are_named() {
        let base = "[urg]\nport = \"/dev/urg\"\n[servo]\nport = \"/dev/maestro\"\n";
        assert!(RigConfig::parse(base).is_ok());
        let cases = [
            (
                format!(
                    "{base}[sweep]\nmode = \"wobble\"\nstart_deg = 0\nend_deg = 1\nspeed_deg_per_s = 1\nstep_deg = 1\nsettle_s = 0\nscans_per_step = 1\n"
                ),
                "sweep.mode",
            ),
            (
                base.replace("[servo]", "[servo]\nprotocol = \"x\""),
                "servo.protocol",
            ),
            (
                base.replace("[servo]", "[servo]\npoll_hz = 10"),
                "servo.poll_hz",
            ),
            (
                base.replace("port = \"/dev/urg\"", "port = \"/dev/urg\"\ntcp = \"h:1\""),
                "urg",
            ),
            (base.replace("[servo]", "[servo]\nbogus = 1"), "bogus"),
        ];
        for (text, field) in cases {
            let err = RigConfig::parse(&text).unwrap_err();
            assert!(err.contains(field), "{field}: {err}");
        }
    }
}
