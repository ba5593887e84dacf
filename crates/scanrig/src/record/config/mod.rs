//! The rig configuration `scanrig record` reads: one TOML file, documented field by field in
//! `tools/rig.example.toml`.
//!
//! * [`RigConfig`]: the whole file, with its sections [`UrgConfig`], [`ServoConfig`],
//!   [`SweepConfig`], [`CameraConfig`] and [`OutputConfig`].
//! * Every choice is an enum ([`ServoProtocol`], [`SweepMode`], [`CameraSourceConfig`],
//!   [`FrameStorage`], [`Compression`]), so the parser refuses a value the recorder does not
//!   know, naming the line and the accepted values; unknown fields are refused too.
//! * [`ConfigError`]: what is wrong, in which field, at which line of which file.

mod camera;
mod error;
#[cfg(test)]
mod tests;

use std::path::{Path, PathBuf};

use scanrig_log::ChunkCompression;
use serde::{Deserialize, Deserializer};

use scanrig_devices::servo::maestro::{DeviceNumber, Framing};
use scanrig_urg::device::Endpoint;

pub use camera::{
    CameraConfig, CameraSourceConfig, FolderSource, FrameStorage, GstreamerSource, SocketSource,
    V4l2Source,
};
pub use error::ConfigError;

/// The whole rig.
#[derive(Debug, Clone, PartialEq, Deserialize)]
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

/// `[urg]`: where the laser is, and how its clock is sampled.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(try_from = "UrgTable")]
pub struct UrgConfig {
    /// A serial `port` at `baud`, or an Ethernet model's `tcp` address.
    pub endpoint: Endpoint,
    /// TM1 exchanges per clock burst.
    pub clock_burst_samples: usize,
    /// Pause the laser for a clock burst this often (between sweeps); 0: only at start.
    pub clock_burst_interval_s: f64,
}

/// `[urg]` as written: `port` and `tcp` are alternatives, resolved into one [`Endpoint`].
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct UrgTable {
    /// Serial device (a udev link such as `/dev/urg`).
    #[serde(default)]
    port: Option<PathBuf>,
    #[serde(default)]
    baud: Option<u32>,
    /// Ethernet models: `host:port`.
    #[serde(default)]
    tcp: Option<String>,
    #[serde(default = "default_burst_samples")]
    clock_burst_samples: usize,
    #[serde(default = "default_burst_interval")]
    clock_burst_interval_s: f64,
}

impl TryFrom<UrgTable> for UrgConfig {
    type Error = String;

    fn try_from(table: UrgTable) -> Result<Self, String> {
        let endpoint = match (table.port, table.tcp, table.baud) {
            (Some(path), None, baud) => Endpoint::Serial {
                path,
                baud: baud.unwrap_or(DEFAULT_BAUD),
            },
            (None, Some(address), None) => Endpoint::Tcp { address },
            (None, Some(_), Some(_)) => {
                return Err("`baud` is for a serial `port`, not for `tcp`".into());
            }
            _ => return Err("give exactly one of `port` or `tcp`".into()),
        };
        Ok(Self {
            endpoint,
            clock_burst_samples: table.clock_burst_samples,
            clock_burst_interval_s: table.clock_burst_interval_s,
        })
    }
}

/// `[servo]`: the Maestro and how often it is polled.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ServoConfig {
    /// The Maestro's command port (a udev link such as `/dev/maestro`).
    pub port: PathBuf,
    #[serde(default = "default_baud")]
    pub baud: u32,
    #[serde(default)]
    pub protocol: ServoProtocol,
    /// The Maestro's address on a shared line (Pololu protocol only).
    #[serde(default, deserialize_with = "device_number")]
    pub device_number: DeviceNumber,
    /// Must match the Maestro's "Enable CRC" setting.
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

/// `servo.protocol`: how commands are framed on the serial line.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ServoProtocol {
    /// A Maestro alone on its line.
    #[default]
    Compact,
    /// Addressed by `device_number`, so several devices can share the line.
    Pololu,
}

impl ServoConfig {
    /// The framing `protocol` and `device_number` ask for.
    pub fn framing(&self) -> Framing {
        match self.protocol {
            ServoProtocol::Compact => Framing::Compact,
            ServoProtocol::Pololu => Framing::Pololu {
                device_number: self.device_number,
            },
        }
    }
}

/// `[sweep]`: how the servo moves the scanner.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SweepConfig {
    pub mode: SweepMode,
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

/// `sweep.mode`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum SweepMode {
    /// Continuous between the two angles at `speed_deg_per_s`.
    Nodding,
    /// Move by `step_deg`, wait `settle_s`, take `scans_per_step` scans, move on.
    Step,
}

impl Default for SweepConfig {
    fn default() -> Self {
        Self {
            mode: SweepMode::Nodding,
            start_deg: -30.0,
            end_deg: 30.0,
            speed_deg_per_s: 30.0,
            step_deg: 2.0,
            settle_s: 0.2,
            scans_per_step: 4,
        }
    }
}

/// `[output]`: how the recording is split and compressed, and the disk it must leave free.
#[derive(Debug, Clone, PartialEq, Deserialize)]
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
    #[serde(default)]
    pub compression: Compression,
    /// For `compression = "zstd"`: 1 (fast) to 22 (small).
    #[serde(default = "default_zstd_level")]
    pub zstd_level: u32,
}

/// `output.compression`: how MCAP chunks are compressed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Compression {
    /// At `zstd_level`.
    #[default]
    Zstd,
    /// For raw camera frames at rates zstd cannot keep up with: several times faster,
    /// larger files.
    Lz4,
    /// Stored as they are.
    None,
}

impl OutputConfig {
    /// How the recorder compresses its chunks.
    pub fn chunk_compression(&self) -> ChunkCompression {
        match self.compression {
            Compression::Zstd => ChunkCompression::Zstd(self.zstd_level),
            Compression::Lz4 => ChunkCompression::Lz4,
            Compression::None => ChunkCompression::None,
        }
    }
}

impl Default for OutputConfig {
    fn default() -> Self {
        Self {
            rotate_mib: 0,
            rotate_s: 0.0,
            reserve_mib: default_reserve(),
            compression: Compression::default(),
            zstd_level: default_zstd_level(),
        }
    }
}

/// The bit rate of both serial devices unless the config says otherwise.
const DEFAULT_BAUD: u32 = 115_200;

fn default_baud() -> u32 {
    DEFAULT_BAUD
}
fn default_burst_samples() -> usize {
    10
}
fn default_burst_interval() -> f64 {
    60.0
}
fn default_poll_hz() -> f64 {
    100.0
}
fn default_zstd_level() -> u32 {
    3
}
fn default_reserve() -> u64 {
    64
}

/// `servo.device_number`: 0 to 127, as the Pololu protocol carries it in a data byte.
fn device_number<'de, D: Deserializer<'de>>(deserializer: D) -> Result<DeviceNumber, D::Error> {
    DeviceNumber::new(u8::deserialize(deserializer)?).map_err(serde::de::Error::custom)
}

impl RigConfig {
    /// Reads and checks a config file; returns it with its exact text (stored in the recording).
    pub fn load(path: &Path) -> Result<(Self, String), ConfigError> {
        let text = std::fs::read_to_string(path).map_err(|e| ConfigError::io(path, &e))?;
        let mut config = Self::parse(&text).map_err(|e| e.in_file(path))?;
        config.resolve_sim_paths();
        Ok((config, text))
    }

    /// Parses and checks config text.
    pub fn parse(text: &str) -> Result<Self, ConfigError> {
        let deserializer =
            toml::Deserializer::parse(text).map_err(|e| ConfigError::syntax(text, &e))?;
        let config: Self = serde_path_to_error::deserialize(deserializer)
            .map_err(|e| ConfigError::from_field(text, e))?;
        config.check()?;
        Ok(config)
    }

    /// `sim:NAME` device paths point into the virtual rig's runtime folder
    /// ([`scanrig_core::contract::virtual_rig_dir`]), so one config serves whatever that
    /// folder is here.
    fn resolve_sim_paths(&mut self) {
        let resolve = |path: &mut PathBuf| {
            if let Some(name) = path.to_str().and_then(|p| p.strip_prefix("sim:")) {
                *path = scanrig_core::contract::virtual_rig_dir().join(name);
            }
        };
        if let Endpoint::Serial { path, .. } = &mut self.urg.endpoint {
            resolve(path);
        }
        resolve(&mut self.servo.port);
        if let Some(path) = self.camera.source.as_mut().and_then(|s| s.path_mut()) {
            resolve(path);
        }
    }

    /// The checks a field's type cannot make: ranges, and fields that must agree.
    fn check(&self) -> Result<(), ConfigError> {
        let field = |name: &str, why: &str| Err(ConfigError::field(name, why));
        if self.urg.clock_burst_samples == 0 {
            return field("urg.clock_burst_samples", "must be at least 1");
        }
        if self.urg.clock_burst_interval_s.is_nan() || self.urg.clock_burst_interval_s < 0.0 {
            return field("urg.clock_burst_interval_s", "must be 0 or positive");
        }
        if !(self.servo.poll_hz >= 50.0 && self.servo.poll_hz <= 1000.0) {
            return field(
                "servo.poll_hz",
                "must be between 50 and 1000 (replay needs ≥ 50 Hz)",
            );
        }
        self.check_sweep()?;
        self.camera.check()?;
        if !(1..=22).contains(&self.output.zstd_level) {
            return field("output.zstd_level", "must be 1 to 22");
        }
        if self.output.rotate_s.is_nan() || self.output.rotate_s < 0.0 {
            return field("output.rotate_s", "must be 0 or positive");
        }
        Ok(())
    }

    fn check_sweep(&self) -> Result<(), ConfigError> {
        let field = |name: &str, why: &str| Err(ConfigError::field(name, why));
        let s = &self.sweep;
        if !(s.start_deg.is_finite() && s.end_deg.is_finite() && s.start_deg != s.end_deg) {
            return field(
                "sweep.end_deg",
                "the sweep needs two different finite angles",
            );
        }
        match s.mode {
            SweepMode::Nodding if !(s.speed_deg_per_s > 0.0 && s.speed_deg_per_s.is_finite()) => {
                field("sweep.speed_deg_per_s", "must be positive")
            }
            SweepMode::Step if !(s.step_deg > 0.0 && s.settle_s >= 0.0 && s.scans_per_step > 0) => {
                field(
                    "sweep",
                    "step mode needs step_deg > 0, settle_s ≥ 0, scans_per_step ≥ 1",
                )
            }
            SweepMode::Nodding | SweepMode::Step => Ok(()),
        }
    }
}
