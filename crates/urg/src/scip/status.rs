//! The status line of a reply and what each status means for each command family.
//!
//! ```text
//!   MD0044072501000 LF     echo
//!   99 b LF                status: 2 characters + sum      00 = done, 99 = scan data follows
//!   0  LF                  a SCIP 1.1 sensor's 1-character status (no sum)
//! ```
//!
//! The same two characters mean different things per command (`02` is "laser already on" for
//! BM, "end step not numeric" for MD), so [`Status::outcome`] takes the command from the echo.
//! Statuses `0A`–`0I` mean the same for every command (specification p. 23). Later firmware
//! redefines some generic codes; this follows the specification of the URG-04LX family.

use std::fmt;

use thiserror::Error;

use super::checksum::{self, LineFault};
use super::command::CommandCode;

/// The status a sensor answered with.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Status {
    /// A SCIP 2.0 status: two characters, sent with a sum.
    Code([u8; 2]),
    /// A SCIP 1.1 sensor's one-character status (no sum), e.g. `0` to `SCIP2.0`.
    Scip11(u8),
}

/// How a status line can be malformed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum StatusLineFault {
    /// Neither 1 (SCIP 1.1) nor 3 (SCIP 2.0 code + sum) bytes.
    Length(usize),
    Checksum(LineFault),
}

impl Status {
    /// `00`: done.
    pub const OK: Status = Status::Code(*b"00");
    /// `99`: a scan of an MD/MS/ME stream follows.
    pub const SCAN_DATA: Status = Status::Code(*b"99");

    /// Reads a status line (without its LF).
    pub(crate) fn read(line: &[u8]) -> Result<Status, StatusLineFault> {
        match line {
            [single] => Ok(Status::Scip11(*single)),
            [_, _, _] => match checksum::check_line(line).map_err(StatusLineFault::Checksum)? {
                [a, b] => Ok(Status::Code([*a, *b])),
                _ => Err(StatusLineFault::Length(line.len())),
            },
            _ => Err(StatusLineFault::Length(line.len())),
        }
    }

    /// Appends the status line with its LF.
    pub fn write(&self, out: &mut Vec<u8>) {
        match self {
            Status::Code(code) => checksum::push_line(out, code),
            Status::Scip11(byte) => out.extend_from_slice(&[*byte, b'\n']),
        }
    }

    /// `00` or `99`, the statuses after which a reply carries its data.
    pub fn is_ok_or_data(&self) -> bool {
        *self == Status::OK || *self == Status::SCAN_DATA
    }

    /// What this status means as the answer to `command`.
    pub fn outcome(&self, command: CommandCode) -> Result<Success, StatusError> {
        let code = match *self {
            Status::Scip11(b'0') if command == CommandCode::Scip2 => {
                return Ok(Success::SwitchedToScip2);
            }
            Status::Scip11(byte) => return Err(StatusError::Scip11(byte)),
            Status::Code(code) => code,
        };
        match &code {
            b"00" => return Ok(Success::Ok),
            b"99" => return Ok(Success::ScanData),
            b"0E" if command == CommandCode::Scip2 => return Ok(Success::AlreadyScip2),
            b"01" if command == CommandCode::Rb => return Ok(Success::RebootArmed),
            b"98" if command.scan_format().is_some() => return Ok(Success::Resumed),
            _ => {}
        }
        if let Some(generic) = GenericError::from_code(code) {
            return Err(StatusError::Generic(generic));
        }
        let family = match command {
            c if c.scan_format().is_some() => ScanError::from_code(code).map(StatusError::Scan),
            CommandCode::Bm => LaserError::from_code(code).map(StatusError::Laser),
            CommandCode::Tm => TimeError::from_code(code).map(StatusError::Time),
            CommandCode::Ss => BitRateError::from_code(code).map(StatusError::BitRate),
            CommandCode::Cr => MotorSpeedError::from_code(code).map(StatusError::MotorSpeed),
            CommandCode::Hs => SensitivityError::from_code(code).map(StatusError::Sensitivity),
            _ => None,
        };
        Err(family.unwrap_or(StatusError::Undefined {
            command,
            status: *self,
        }))
    }
}

impl fmt::Display for Status {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Status::Code([a, b]) => write!(f, "{}{}", char::from(*a), char::from(*b)),
            Status::Scip11(byte) => write!(f, "{} (SCIP 1.1)", char::from(*byte)),
        }
    }
}

/// A status that means the command was carried out.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Success {
    /// `00`.
    Ok,
    /// `99`: scan data follows (MD/MS/ME stream).
    ScanData,
    /// MD/MS/ME `98`: the stream resumed after the sensor confirmed its laser works.
    Resumed,
    /// RB `01`: first RB accepted; a second RB within 1 s reboots.
    RebootArmed,
    /// `SCIP2.0` answered `0` by a sensor that booted in SCIP 1.1: it now speaks SCIP 2.0.
    SwitchedToScip2,
    /// `SCIP2.0` answered `0E`: the sensor already speaks SCIP 2.0 and does not know it.
    AlreadyScip2,
}

/// A status that means the command was refused or failed.
#[derive(Clone, Copy, Debug, Error, PartialEq, Eq, Hash)]
pub enum StatusError {
    #[error(transparent)]
    Generic(GenericError),
    #[error(transparent)]
    Scan(ScanError),
    #[error(transparent)]
    Laser(LaserError),
    #[error(transparent)]
    Time(TimeError),
    #[error(transparent)]
    BitRate(BitRateError),
    #[error(transparent)]
    MotorSpeed(MotorSpeedError),
    #[error(transparent)]
    Sensitivity(SensitivityError),
    /// The sensor still speaks SCIP 1.1 (it answers QT with `E`): send `SCIP2.0`.
    #[error("the sensor answered in SCIP 1.1 with status {:?}; send SCIP2.0 first", char::from(*.0))]
    Scip11(u8),
    #[error("status {status} is not defined for {command}")]
    Undefined {
        command: CommandCode,
        status: Status,
    },
}

impl StatusError {
    /// The status line that carries this meaning (what the emulator answers). Where the
    /// specification gives two codes for one meaning, the first (`0C`, `0E`).
    pub fn status(&self) -> Status {
        match *self {
            StatusError::Generic(e) => Status::Code(e.code()),
            StatusError::Scan(e) => Status::Code(e.code()),
            StatusError::Laser(e) => Status::Code(e.code()),
            StatusError::Time(e) => Status::Code(e.code()),
            StatusError::BitRate(e) => Status::Code(e.code()),
            StatusError::MotorSpeed(e) => Status::Code(e.code()),
            StatusError::Sensitivity(e) => Status::Code(e.code()),
            StatusError::Scip11(byte) => Status::Scip11(byte),
            StatusError::Undefined { status, .. } => status,
        }
    }

    /// The sensor was already in the requested state (laser already on, already at that bit
    /// rate or speed, already in or out of time-adjust or high-sensitivity mode): drivers
    /// usually carry on as after `00`.
    pub fn is_no_op(&self) -> bool {
        matches!(
            self,
            StatusError::Laser(LaserError::AlreadyOn)
                | StatusError::Time(TimeError::AlreadyInAdjustMode | TimeError::NotInAdjustMode)
                | StatusError::BitRate(BitRateError::AlreadyAtBitRate)
                | StatusError::MotorSpeed(MotorSpeedError::AlreadyAtSpeed)
                | StatusError::Sensitivity(SensitivityError::AlreadyInMode)
        )
    }
}

/// The statuses one command family defines. `code` is the one table (an exhaustive match);
/// reading a status searches it.
trait Family: Copy + 'static {
    /// Every meaning without a number in it.
    const ALL: &'static [Self];

    fn code(self) -> [u8; 2];

    fn from_code(code: [u8; 2]) -> Option<Self> {
        Self::ALL
            .iter()
            .copied()
            .find(|meaning| meaning.code() == code)
    }
}

/// Statuses `0A`–`0I`, the same for every command.
#[derive(Clone, Copy, Debug, Error, PartialEq, Eq, Hash)]
pub enum GenericError {
    /// `0A`.
    #[error("the sensor could not create the reply")]
    CannotCreateReply,
    /// `0B`.
    #[error("buffer shortage, or the same command is already being processed")]
    BufferShortage,
    /// `0C`, `0F`.
    #[error("insufficient or wrong-length parameters")]
    InsufficientParameters,
    /// `0E`, `0D`; also the answer to QT of a sensor stuck in time-adjust mode (send TM2).
    #[error("undefined command (or not allowed in time-adjust mode)")]
    UndefinedCommand,
    /// `0G`.
    #[error("tag longer than 16 characters")]
    TagTooLong,
    /// `0H`.
    #[error("tag has invalid characters")]
    InvalidTag,
    /// `0I`.
    #[error("the sensor is in firmware-update mode")]
    FirmwareUpdateMode,
}

impl Family for GenericError {
    const ALL: &'static [Self] = &[
        GenericError::CannotCreateReply,
        GenericError::BufferShortage,
        GenericError::InsufficientParameters,
        GenericError::UndefinedCommand,
        GenericError::TagTooLong,
        GenericError::InvalidTag,
        GenericError::FirmwareUpdateMode,
    ];

    fn code(self) -> [u8; 2] {
        *match self {
            GenericError::CannotCreateReply => b"0A",
            GenericError::BufferShortage => b"0B",
            GenericError::InsufficientParameters => b"0C",
            GenericError::UndefinedCommand => b"0E",
            GenericError::TagTooLong => b"0G",
            GenericError::InvalidTag => b"0H",
            GenericError::FirmwareUpdateMode => b"0I",
        }
    }

    fn from_code(code: [u8; 2]) -> Option<Self> {
        match &code {
            b"0F" => Some(GenericError::InsufficientParameters),
            b"0D" => Some(GenericError::UndefinedCommand),
            _ => Self::ALL.iter().copied().find(|m| m.code() == code),
        }
    }
}

/// MD/MS/ME/GD/GS/GE statuses.
#[derive(Clone, Copy, Debug, Error, PartialEq, Eq, Hash)]
pub enum ScanError {
    /// `01`.
    #[error("start step is not numeric")]
    StartNotNumeric,
    /// `02`.
    #[error("end step is not numeric")]
    EndNotNumeric,
    /// `03`.
    #[error("cluster count is not numeric")]
    ClusterNotNumeric,
    /// `04`.
    #[error("end step is out of range")]
    EndOutOfRange,
    /// `05`.
    #[error("end step is before start step")]
    EndBeforeStart,
    /// `06`.
    #[error("scan interval is not numeric")]
    IntervalNotNumeric,
    /// `07`.
    #[error("number of scans is not numeric")]
    ScansNotNumeric,
    /// `10` (GD/GS/GE): send BM first.
    #[error("laser is off (send BM first)")]
    LaserOff,
    /// `21`–`49`.
    #[error("measurement stopped to verify an error (status {0})")]
    StoppedToVerify(u8),
    /// `50`–`97`.
    #[error("hardware trouble (status {0})")]
    Hardware(u8),
}

impl Family for ScanError {
    const ALL: &'static [Self] = &[
        ScanError::StartNotNumeric,
        ScanError::EndNotNumeric,
        ScanError::ClusterNotNumeric,
        ScanError::EndOutOfRange,
        ScanError::EndBeforeStart,
        ScanError::IntervalNotNumeric,
        ScanError::ScansNotNumeric,
        ScanError::LaserOff,
    ];

    fn code(self) -> [u8; 2] {
        match self {
            ScanError::StartNotNumeric => *b"01",
            ScanError::EndNotNumeric => *b"02",
            ScanError::ClusterNotNumeric => *b"03",
            ScanError::EndOutOfRange => *b"04",
            ScanError::EndBeforeStart => *b"05",
            ScanError::IntervalNotNumeric => *b"06",
            ScanError::ScansNotNumeric => *b"07",
            ScanError::LaserOff => *b"10",
            ScanError::StoppedToVerify(n) | ScanError::Hardware(n) => {
                [b'0' + n / 10, b'0' + n % 10]
            }
        }
    }

    fn from_code(code: [u8; 2]) -> Option<Self> {
        let number = match code {
            [a @ b'0'..=b'9', b @ b'0'..=b'9'] => (a - b'0') * 10 + (b - b'0'),
            _ => return None,
        };
        match number {
            21..=49 => Some(ScanError::StoppedToVerify(number)),
            50..=97 => Some(ScanError::Hardware(number)),
            _ => Self::ALL.iter().copied().find(|m| m.code() == code),
        }
    }
}

/// BM statuses.
#[derive(Clone, Copy, Debug, Error, PartialEq, Eq, Hash)]
pub enum LaserError {
    /// `01`.
    #[error("laser malfunction")]
    Malfunction,
    /// `02`.
    #[error("laser is already on")]
    AlreadyOn,
}

impl Family for LaserError {
    const ALL: &'static [Self] = &[LaserError::Malfunction, LaserError::AlreadyOn];

    fn code(self) -> [u8; 2] {
        *match self {
            LaserError::Malfunction => b"01",
            LaserError::AlreadyOn => b"02",
        }
    }
}

/// TM statuses.
#[derive(Clone, Copy, Debug, Error, PartialEq, Eq, Hash)]
pub enum TimeError {
    /// `01`.
    #[error("invalid TM control code")]
    InvalidControlCode,
    /// `02`: TM0 while already in time-adjust mode.
    #[error("already in time-adjust mode")]
    AlreadyInAdjustMode,
    /// `03`: TM2 while not in time-adjust mode.
    #[error("not in time-adjust mode")]
    NotInAdjustMode,
    /// `04`: TM1 outside time-adjust mode (send TM0 first).
    #[error("time requested outside time-adjust mode (send TM0 first)")]
    ReadOutsideAdjustMode,
}

impl Family for TimeError {
    const ALL: &'static [Self] = &[
        TimeError::InvalidControlCode,
        TimeError::AlreadyInAdjustMode,
        TimeError::NotInAdjustMode,
        TimeError::ReadOutsideAdjustMode,
    ];

    fn code(self) -> [u8; 2] {
        *match self {
            TimeError::InvalidControlCode => b"01",
            TimeError::AlreadyInAdjustMode => b"02",
            TimeError::NotInAdjustMode => b"03",
            TimeError::ReadOutsideAdjustMode => b"04",
        }
    }
}

/// SS statuses.
#[derive(Clone, Copy, Debug, Error, PartialEq, Eq, Hash)]
pub enum BitRateError {
    /// `01`.
    #[error("bit rate is not numeric")]
    NotNumeric,
    /// `02`.
    #[error("invalid bit rate")]
    Invalid,
    /// `03`.
    #[error("already at that bit rate")]
    AlreadyAtBitRate,
    /// `04`.
    #[error("bit rate change not supported by this sensor")]
    NotSupported,
}

impl Family for BitRateError {
    const ALL: &'static [Self] = &[
        BitRateError::NotNumeric,
        BitRateError::Invalid,
        BitRateError::AlreadyAtBitRate,
        BitRateError::NotSupported,
    ];

    fn code(self) -> [u8; 2] {
        *match self {
            BitRateError::NotNumeric => b"01",
            BitRateError::Invalid => b"02",
            BitRateError::AlreadyAtBitRate => b"03",
            BitRateError::NotSupported => b"04",
        }
    }
}

/// CR statuses.
#[derive(Clone, Copy, Debug, Error, PartialEq, Eq, Hash)]
pub enum MotorSpeedError {
    /// `01`.
    #[error("motor speed is not numeric")]
    NotNumeric,
    /// `02`.
    #[error("motor speed out of range")]
    OutOfRange,
    /// `03`.
    #[error("motor already at that speed")]
    AlreadyAtSpeed,
    /// `04`.
    #[error("motor speed change not supported by this sensor")]
    NotSupported,
}

impl Family for MotorSpeedError {
    const ALL: &'static [Self] = &[
        MotorSpeedError::NotNumeric,
        MotorSpeedError::OutOfRange,
        MotorSpeedError::AlreadyAtSpeed,
        MotorSpeedError::NotSupported,
    ];

    fn code(self) -> [u8; 2] {
        *match self {
            MotorSpeedError::NotNumeric => b"01",
            MotorSpeedError::OutOfRange => b"02",
            MotorSpeedError::AlreadyAtSpeed => b"03",
            MotorSpeedError::NotSupported => b"04",
        }
    }
}

/// HS statuses.
#[derive(Clone, Copy, Debug, Error, PartialEq, Eq, Hash)]
pub enum SensitivityError {
    /// `01`.
    #[error("invalid HS parameter")]
    ParameterError,
    /// `02`.
    #[error("already in that sensitivity mode")]
    AlreadyInMode,
    /// `03`.
    #[error("high-sensitivity mode not supported by this sensor")]
    NotSupported,
}

impl Family for SensitivityError {
    const ALL: &'static [Self] = &[
        SensitivityError::ParameterError,
        SensitivityError::AlreadyInMode,
        SensitivityError::NotSupported,
    ];

    fn code(self) -> [u8; 2] {
        *match self {
            SensitivityError::ParameterError => b"01",
            SensitivityError::AlreadyInMode => b"02",
            SensitivityError::NotSupported => b"03",
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn outcome(code: &[u8; 2], command: CommandCode) -> Result<Success, StatusError> {
        Status::Code(*code).outcome(command)
    }

    #[test]
    fn success_statuses() {
        assert_eq!(outcome(b"00", CommandCode::Vv), Ok(Success::Ok));
        assert_eq!(outcome(b"99", CommandCode::Md), Ok(Success::ScanData));
        assert_eq!(outcome(b"98", CommandCode::Me), Ok(Success::Resumed));
        assert_eq!(outcome(b"01", CommandCode::Rb), Ok(Success::RebootArmed));
        assert_eq!(
            outcome(b"0E", CommandCode::Scip2),
            Ok(Success::AlreadyScip2)
        );
        assert_eq!(
            Status::Scip11(b'0').outcome(CommandCode::Scip2),
            Ok(Success::SwitchedToScip2)
        );
    }

    #[test]
    fn the_same_code_means_different_things_per_family() {
        assert_eq!(
            outcome(b"02", CommandCode::Bm),
            Err(StatusError::Laser(LaserError::AlreadyOn))
        );
        assert_eq!(
            outcome(b"02", CommandCode::Gd),
            Err(StatusError::Scan(ScanError::EndNotNumeric))
        );
        assert_eq!(
            outcome(b"03", CommandCode::Cr),
            Err(StatusError::MotorSpeed(MotorSpeedError::AlreadyAtSpeed))
        );
        assert_eq!(
            outcome(b"04", CommandCode::Tm),
            Err(StatusError::Time(TimeError::ReadOutsideAdjustMode))
        );
        assert_eq!(
            outcome(b"04", CommandCode::Ss),
            Err(StatusError::BitRate(BitRateError::NotSupported))
        );
        assert_eq!(
            outcome(b"03", CommandCode::Hs),
            Err(StatusError::Sensitivity(SensitivityError::NotSupported))
        );
        assert_eq!(
            outcome(b"10", CommandCode::Gs),
            Err(StatusError::Scan(ScanError::LaserOff))
        );
        assert_eq!(
            outcome(b"35", CommandCode::Md),
            Err(StatusError::Scan(ScanError::StoppedToVerify(35)))
        );
        assert_eq!(
            outcome(b"50", CommandCode::Ms),
            Err(StatusError::Scan(ScanError::Hardware(50)))
        );
    }

    #[test]
    fn generic_statuses() {
        for (code, error) in [
            (b"0A", GenericError::CannotCreateReply),
            (b"0B", GenericError::BufferShortage),
            (b"0C", GenericError::InsufficientParameters),
            (b"0F", GenericError::InsufficientParameters),
            (b"0D", GenericError::UndefinedCommand),
            (b"0E", GenericError::UndefinedCommand),
            (b"0G", GenericError::TagTooLong),
            (b"0H", GenericError::InvalidTag),
            (b"0I", GenericError::FirmwareUpdateMode),
        ] {
            assert_eq!(
                outcome(code, CommandCode::Qt),
                Err(StatusError::Generic(error))
            );
        }
    }

    #[test]
    fn undefined_and_scip11() {
        assert!(matches!(
            outcome(b"01", CommandCode::Vv),
            Err(StatusError::Undefined { .. })
        ));
        assert!(matches!(
            outcome(b"0Z", CommandCode::Md),
            Err(StatusError::Undefined { .. })
        ));
        assert_eq!(
            Status::Scip11(b'E').outcome(CommandCode::Qt),
            Err(StatusError::Scip11(b'E'))
        );
    }

    #[test]
    fn every_meaning_maps_back_to_its_status() {
        let alphabet: Vec<u8> = (b'0'..=b'9').chain(b'A'..=b'Z').collect();
        let mut defined = 0;
        for command in CommandCode::ALL {
            for &a in &alphabet {
                for &b in &alphabet {
                    let status = Status::Code([a, b]);
                    let Err(error) = status.outcome(command) else {
                        continue;
                    };
                    let alias = matches!(&[a, b], b"0D" | b"0F");
                    if !matches!(error, StatusError::Undefined { .. }) && !alias {
                        assert_eq!(error.status(), status, "{command} {status}");
                        defined += 1;
                    }
                }
            }
        }
        // 7 generic codes for each of 18 commands (SCIP2.0's 0E is a success), then per
        // family: 6 scan commands × (8 + 29 stopped + 48 hardware), BM, TM, SS, CR, HS.
        assert_eq!(defined, 7 * 18 - 1 + 6 * (8 + 29 + 48) + 2 + 4 + 4 + 4 + 3);
    }

    #[test]
    fn no_ops() {
        assert!(StatusError::Laser(LaserError::AlreadyOn).is_no_op());
        assert!(!StatusError::Laser(LaserError::Malfunction).is_no_op());
    }

    #[test]
    fn status_lines() {
        assert_eq!(Status::read(b"02R"), Ok(Status::Code(*b"02")));
        assert_eq!(Status::read(b"0"), Ok(Status::Scip11(b'0')));
        assert_eq!(Status::read(b"00"), Err(StatusLineFault::Length(2)));
        assert!(matches!(
            Status::read(b"00Q"),
            Err(StatusLineFault::Checksum(LineFault::Mismatch { .. }))
        ));
        let mut out = Vec::new();
        Status::SCAN_DATA.write(&mut out);
        Status::Scip11(b'0').write(&mut out);
        assert_eq!(out, b"99b\n0\n");
    }
}
