//! VV, PP and II replies as typed descriptions of the sensor.
//!
//! ```text
//!   VV  VEND:Hokuyo Automatic Co.,Ltd.   PP  MODL:URG-04LX(Hokuyo …)   II  MODL:URG-04LX(…)
//!       PROD:SOKUIKI Sensor URG-04LX         DMIN:20      mm               LASR:ON
//!       FIRM:3.1.04(02/Aug./2007)            DMAX:5600    mm               SCSP:Initial(600[rpm])<-…
//!       PROT:SCIP 2.0                        ARES:1024    steps / 360°     MESM:CLASSIC
//!       SERI:H0706400                        AMIN:44      first step       SBPS:19200[bps]<-…
//!                                            AMAX:725     last step        TIME:6A5404  (hex on old
//!                                            AFRT:384     step facing +x         firmware, else 4-char)
//!                                            SCAN:600     rpm              STAT:Sensor works well.
//! ```
//!
//! Keys a firmware adds are kept in `other`, in reply order. Numbers are read without any
//! `<-…` comment. The rig's UBG-04LX-F01 advertises 28 ms per scan while SCAN says 2400 rpm
//! (25 ms): measure the period from scan timestamps rather than trusting SCAN.

use std::f64::consts::TAU;

use thiserror::Error;

use super::command::CommandCode;
use super::encoding::{self, Width};
use super::response::{InfoLine, Reply};
use super::status::StatusError;

/// Why a reply does not describe the sensor.
#[derive(Clone, Debug, Error, PartialEq, Eq)]
pub enum InfoError {
    #[error("expected a {expected} reply, got {actual}")]
    WrongCommand {
        expected: CommandCode,
        actual: CommandCode,
    },
    #[error("{command} refused: {error}")]
    Refused {
        command: CommandCode,
        error: StatusError,
    },
    #[error("{command} reply carries no KEY:value lines")]
    NoInfo { command: CommandCode },
    #[error("{key} is missing")]
    Missing { key: &'static str },
    #[error("{key}: {value:?} is not {what}")]
    BadValue {
        key: &'static str,
        value: String,
        what: &'static str,
    },
}

/// VV: who made the sensor and what it runs.
#[derive(Clone, Debug, PartialEq, Eq, serde::Serialize)]
pub struct VersionInfo {
    /// VEND.
    pub vendor: String,
    /// PROD.
    pub product: String,
    /// FIRM.
    pub firmware: String,
    /// PROT.
    pub protocol: String,
    /// SERI.
    pub serial: String,
    pub other: Vec<InfoLine>,
}

/// PP: the sensor's geometry.
#[derive(Clone, Debug, PartialEq, Eq, serde::Serialize)]
pub struct Parameters {
    /// MODL.
    pub model: String,
    /// DMIN: range values below it are error codes.
    pub dmin_mm: u32,
    /// DMAX.
    pub dmax_mm: u32,
    /// ARES: steps per full turn.
    pub ares: u32,
    /// AMIN: first measurable step.
    pub amin: u32,
    /// AMAX: last measurable step.
    pub amax: u32,
    /// AFRT: the step that faces straight ahead (+x).
    pub afrt: u32,
    /// SCAN: nominal motor speed.
    pub scan_rpm: u32,
    pub other: Vec<InfoLine>,
}

impl Parameters {
    /// Beam angle of `step` in radians, counter-clockwise seen from above, 0 at AFRT:
    /// (step − AFRT)·2π/ARES.
    pub fn angle_rad(&self, step: u32) -> f64 {
        (f64::from(step) - f64::from(self.afrt)) * TAU / f64::from(self.ares)
    }

    /// Measurable steps, AMIN through AMAX.
    pub fn step_count(&self) -> u32 {
        (self.amax + 1).saturating_sub(self.amin)
    }
}

/// II: the sensor's current state.
#[derive(Clone, Debug, PartialEq, Eq, serde::Serialize)]
pub struct StatusInfo {
    /// MODL.
    pub model: String,
    /// LASR: ON / OFF.
    pub laser_on: bool,
    /// SCSP, as sent (`Initial(600[rpm])<-Default setting by user`).
    pub scan_speed: String,
    /// MESM, as sent.
    pub measurement_mode: String,
    /// SBPS, as sent (`19200[bps]…`, `USB Full Speed`).
    pub bit_rate: String,
    /// TIME: the timestamp counter when II was answered, ms (hex on URG-04LX firmware 3.1.04,
    /// 4-character encoded on later firmware).
    pub time_ms: u32,
    /// STAT, as sent (`Sensor works well.`).
    pub status: String,
    pub other: Vec<InfoLine>,
}

/// Everything VV, PP and II tell about a sensor.
#[derive(Clone, Debug, PartialEq, Eq, serde::Serialize)]
pub struct SensorInfo {
    pub version: VersionInfo,
    pub parameters: Parameters,
    pub status: StatusInfo,
}

impl SensorInfo {
    /// Reads the three replies.
    pub fn from_replies(vv: &Reply, pp: &Reply, ii: &Reply) -> Result<Self, InfoError> {
        Ok(SensorInfo {
            version: VersionInfo::from_reply(vv)?,
            parameters: Parameters::from_reply(pp)?,
            status: StatusInfo::from_reply(ii)?,
        })
    }
}

impl VersionInfo {
    /// Reads a VV reply.
    pub fn from_reply(reply: &Reply) -> Result<Self, InfoError> {
        Self::from_lines(info_lines(reply, CommandCode::Vv)?)
    }

    /// Reads VV's lines.
    pub fn from_lines(lines: &[InfoLine]) -> Result<Self, InfoError> {
        let mut fields = Fields::new(lines);
        Ok(VersionInfo {
            vendor: fields.text("VEND")?,
            product: fields.text("PROD")?,
            firmware: fields.text("FIRM")?,
            protocol: fields.text("PROT")?,
            serial: fields.text("SERI")?,
            other: fields.rest(),
        })
    }
}

impl Parameters {
    /// Reads a PP reply.
    pub fn from_reply(reply: &Reply) -> Result<Self, InfoError> {
        Self::from_lines(info_lines(reply, CommandCode::Pp)?)
    }

    /// Reads PP's lines.
    pub fn from_lines(lines: &[InfoLine]) -> Result<Self, InfoError> {
        let mut fields = Fields::new(lines);
        let parameters = Parameters {
            model: fields.text("MODL")?,
            dmin_mm: fields.number("DMIN")?,
            dmax_mm: fields.number("DMAX")?,
            ares: fields.number("ARES")?,
            amin: fields.number("AMIN")?,
            amax: fields.number("AMAX")?,
            afrt: fields.number("AFRT")?,
            scan_rpm: fields.number("SCAN")?,
            other: Vec::new(),
        };
        if parameters.ares == 0 {
            return Err(InfoError::BadValue {
                key: "ARES",
                value: "0".into(),
                what: "a positive step count",
            });
        }
        Ok(Parameters {
            other: fields.rest(),
            ..parameters
        })
    }
}

impl StatusInfo {
    /// Reads an II reply.
    pub fn from_reply(reply: &Reply) -> Result<Self, InfoError> {
        Self::from_lines(info_lines(reply, CommandCode::Ii)?)
    }

    /// Reads II's lines.
    pub fn from_lines(lines: &[InfoLine]) -> Result<Self, InfoError> {
        let mut fields = Fields::new(lines);
        Ok(StatusInfo {
            model: fields.text("MODL")?,
            laser_on: fields.parsed("LASR", "ON or OFF", |v| match v {
                "ON" => Some(true),
                "OFF" => Some(false),
                _ => None,
            })?,
            scan_speed: fields.text("SCSP")?,
            measurement_mode: fields.text("MESM")?,
            bit_rate: fields.text("SBPS")?,
            time_ms: fields.parsed("TIME", "6 hex digits or 4 SCIP characters", parse_time)?,
            status: fields.text("STAT")?,
            other: fields.rest(),
        })
    }
}

/// TIME: 6 hex digits (URG-04LX firmware 3.1.04 and others of its age) or 4-character encoded.
fn parse_time(value: &str) -> Option<u32> {
    match value.len() {
        6 if value.bytes().all(|b| b.is_ascii_hexdigit()) => u32::from_str_radix(value, 16).ok(),
        4 => encoding::decode_value(value.as_bytes(), Width::Four).ok(),
        _ => None,
    }
}

/// The info lines of a successful reply to `command`.
fn info_lines(reply: &Reply, command: CommandCode) -> Result<&[InfoLine], InfoError> {
    if reply.echo.code != command {
        return Err(InfoError::WrongCommand {
            expected: command,
            actual: reply.echo.code,
        });
    }
    reply
        .outcome()
        .map_err(|error| InfoError::Refused { command, error })?;
    reply.info().ok_or(InfoError::NoInfo { command })
}

/// Lines not yet taken; each getter takes the first line with its key.
struct Fields(Vec<InfoLine>);

impl Fields {
    fn new(lines: &[InfoLine]) -> Self {
        Fields(lines.to_vec())
    }

    fn take(&mut self, key: &'static str) -> Result<InfoLine, InfoError> {
        let at = self
            .0
            .iter()
            .position(|line| line.key == key)
            .ok_or(InfoError::Missing { key })?;
        Ok(self.0.remove(at))
    }

    fn text(&mut self, key: &'static str) -> Result<String, InfoError> {
        self.take(key).map(|line| line.value)
    }

    fn parsed<T>(
        &mut self,
        key: &'static str,
        what: &'static str,
        parse: impl FnOnce(&str) -> Option<T>,
    ) -> Result<T, InfoError> {
        let line = self.take(key)?;
        parse(line.value_without_comment().trim()).ok_or_else(|| InfoError::BadValue {
            key,
            value: line.value.clone(),
            what,
        })
    }

    fn number(&mut self, key: &'static str) -> Result<u32, InfoError> {
        self.parsed(key, "a decimal number", |v| v.parse().ok())
    }

    fn rest(self) -> Vec<InfoLine> {
        self.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lines(pairs: &[(&str, &str)]) -> Vec<InfoLine> {
        pairs.iter().map(|(k, v)| InfoLine::new(*k, *v)).collect()
    }

    fn ubg_pp() -> Vec<InfoLine> {
        lines(&[
            (
                "MODL",
                "UBG-04LX-F01[Rapid-URG](Hokuyo Automatic Co., Ltd.)",
            ),
            ("DMIN", "20"),
            ("DMAX", "5600"),
            ("ARES", "1024"),
            ("AMIN", "44"),
            ("AMAX", "725"),
            ("AFRT", "384"),
            ("SCAN", "2400"),
            ("XTRA", "kept"),
        ])
    }

    #[test]
    fn parameters_and_angles() {
        let pp = Parameters::from_lines(&ubg_pp()).expect("valid");
        assert_eq!(pp.dmin_mm, 20);
        assert_eq!(pp.scan_rpm, 2400);
        assert_eq!(pp.step_count(), 682);
        assert_eq!(pp.angle_rad(384), 0.0);
        assert!((pp.angle_rad(384 + 256) - TAU / 4.0).abs() < 1e-12);
        assert!((pp.angle_rad(44).to_degrees() + 119.53125).abs() < 1e-9);
        assert_eq!(pp.other, lines(&[("XTRA", "kept")]));
    }

    #[test]
    fn missing_and_bad_values() {
        let mut pp = ubg_pp();
        pp.retain(|l| l.key != "AFRT");
        assert_eq!(
            Parameters::from_lines(&pp),
            Err(InfoError::Missing { key: "AFRT" })
        );
        let mut pp = ubg_pp();
        if let Some(line) = pp.iter_mut().find(|l| l.key == "DMIN") {
            line.value = "twenty".into();
        }
        assert!(matches!(
            Parameters::from_lines(&pp),
            Err(InfoError::BadValue { key: "DMIN", .. })
        ));
    }

    #[test]
    fn time_in_both_forms() {
        assert_eq!(parse_time("6A5404"), Some(0x6A_5404));
        assert_eq!(parse_time("JUGn"), Some(6_968_830));
        assert_eq!(parse_time("+A5404"), None);
        assert_eq!(parse_time("12345"), None);
    }

    #[test]
    fn status_info() {
        let ii = lines(&[
            ("MODL", "URG-04LX(Hokuyo Automatic Co.,Ltd.)"),
            ("LASR", "OFF"),
            ("SCSP", "Initial(600[rpm])<-Default setting by user"),
            ("MESM", "CLASSIC"),
            ("SBPS", "19200[bps]<-Default setting by user"),
            ("TIME", "6A55F8"),
            ("STAT", "Sensor works well."),
        ]);
        let info = StatusInfo::from_lines(&ii).expect("valid");
        assert!(!info.laser_on);
        assert_eq!(info.time_ms, 0x6A_55F8);
        assert_eq!(info.bit_rate, "19200[bps]<-Default setting by user");
        assert!(info.other.is_empty());
    }
}
