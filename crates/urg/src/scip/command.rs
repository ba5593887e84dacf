//! SCIP 2.0 commands as types, and their wire layout (written and parsed side by side).
//!
//! ```text
//!   request = code params [";" tag] LF        (the sensor also accepts CR or CRLF)
//!
//!   MD 0044 0725 01 0 00      MD|MS|ME  start(4) end(4) cluster(2) interval(1) scans(2)
//!   GD 0044 0725 01           GD|GS|GE  start(4) end(4) cluster(2)
//!   TM 1                      TM0 enter time-adjust, TM1 read time, TM2 leave
//!   CR 00                     motor speed (00 default, 01–10 slower, 99 reset)
//!   SS 115200                 bit rate, 6 digits
//!   HS 1                      high sensitivity on (1) / off (0)
//!   SCIP2.0  VV  PP  II  BM  QT  RS  RB          no parameters
//! ```
//!
//! [`Command::echo`] writes a request line, [`Command::from_parts`] reads its parameters back;
//! both follow the same per-command layout below, so a parsed command re-encodes to the same
//! bytes. Whether a step range suits a particular sensor (status `04`, `05`) is not a matter of
//! syntax: [`Command::check_steps`] does it given the sensor's last step.

use std::fmt;

use super::digits::Digits;
use super::encoding::Width;
use super::request::RequestError;
use super::scan::ScanFormat;
use super::status::{BitRateError, MotorSpeedError, ScanError, SensitivityError, TimeError};
use super::tag::Tag;

/// A step index (4 digits); the sensor's geometry (PP: AMIN, AMAX) bounds it.
pub type Step = Digits<4>;
/// Adjacent steps grouped into one value (2 digits); 0 and 1 both mean no grouping.
pub type ClusterCount = Digits<2>;
/// Scans skipped between two sent scans (1 digit).
pub type ScanInterval = Digits<1>;
/// Scans to send (2 digits); 0 = until QT. In the echo of each scan: the scans still to come.
pub type ScanCount = Digits<2>;
/// CR parameter (2 digits).
pub type MotorSpeed = Digits<2>;
/// SS parameter in bit/s (6 digits).
pub type BitRate = Digits<6>;

/// The command a request or echo line starts with, without its parameters.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum CommandCode {
    /// `SCIP2.0`: switch a SCIP 1.1 sensor to SCIP 2.0.
    Scip2,
    /// `VV`: version information.
    Vv,
    /// `PP`: sensor parameters (geometry).
    Pp,
    /// `II`: sensor state.
    Ii,
    /// `BM`: laser on.
    Bm,
    /// `QT`: laser off, stops MD/MS/ME.
    Qt,
    /// `RS`: reset settings and the timestamp counter.
    Rs,
    /// `TM`: time adjustment (TM0/TM1/TM2).
    Tm,
    /// `MD`: continuous scans, 3-character ranges.
    Md,
    /// `MS`: continuous scans, 2-character ranges.
    Ms,
    /// `ME`: continuous scans, ranges and intensities (UTM-30LX and later).
    Me,
    /// `GD`: one scan, 3-character ranges.
    Gd,
    /// `GS`: one scan, 2-character ranges.
    Gs,
    /// `GE`: one scan, ranges and intensities (UTM-30LX and later).
    Ge,
    /// `CR`: motor speed.
    Cr,
    /// `SS`: serial bit rate.
    Ss,
    /// `HS`: high-sensitivity mode.
    Hs,
    /// `RB`: reboot (sent twice within 1 s).
    Rb,
}

impl CommandCode {
    /// Every command, for lookups.
    pub const ALL: [CommandCode; 18] = [
        CommandCode::Scip2,
        CommandCode::Vv,
        CommandCode::Pp,
        CommandCode::Ii,
        CommandCode::Bm,
        CommandCode::Qt,
        CommandCode::Rs,
        CommandCode::Tm,
        CommandCode::Md,
        CommandCode::Ms,
        CommandCode::Me,
        CommandCode::Gd,
        CommandCode::Gs,
        CommandCode::Ge,
        CommandCode::Cr,
        CommandCode::Ss,
        CommandCode::Hs,
        CommandCode::Rb,
    ];

    /// The characters that start the request.
    pub const fn mnemonic(self) -> &'static str {
        match self {
            CommandCode::Scip2 => "SCIP2.0",
            CommandCode::Vv => "VV",
            CommandCode::Pp => "PP",
            CommandCode::Ii => "II",
            CommandCode::Bm => "BM",
            CommandCode::Qt => "QT",
            CommandCode::Rs => "RS",
            CommandCode::Tm => "TM",
            CommandCode::Md => "MD",
            CommandCode::Ms => "MS",
            CommandCode::Me => "ME",
            CommandCode::Gd => "GD",
            CommandCode::Gs => "GS",
            CommandCode::Ge => "GE",
            CommandCode::Cr => "CR",
            CommandCode::Ss => "SS",
            CommandCode::Hs => "HS",
            CommandCode::Rb => "RB",
        }
    }

    /// Splits a request or echo line (without tag) into its command and parameter bytes.
    pub fn split(line: &[u8]) -> Option<(CommandCode, &[u8])> {
        Self::ALL.iter().find_map(|&code| {
            line.strip_prefix(code.mnemonic().as_bytes())
                .map(|params| (code, params))
        })
    }

    /// How the reply's scan data is encoded, for the scan commands.
    pub const fn scan_format(self) -> Option<ScanFormat> {
        match self {
            CommandCode::Md | CommandCode::Gd => Some(ScanFormat {
                width: Width::Three,
                intensity: false,
            }),
            CommandCode::Ms | CommandCode::Gs => Some(ScanFormat {
                width: Width::Two,
                intensity: false,
            }),
            CommandCode::Me | CommandCode::Ge => Some(ScanFormat {
                width: Width::Three,
                intensity: true,
            }),
            _ => None,
        }
    }
}

impl fmt::Display for CommandCode {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.mnemonic())
    }
}

/// Which steps a scan command measures, and how many adjacent steps make one value.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct StepRange {
    pub start: Step,
    pub end: Step,
    pub cluster: ClusterCount,
}

impl StepRange {
    /// Characters of the parameters: start(4) end(4) cluster(2).
    const LEN: usize = 10;

    /// Values a scan of this range carries: ⌈(end − start + 1) / cluster⌉ (cluster 0 counts
    /// as 1); 0 when end < start.
    pub fn value_count(&self) -> usize {
        let steps = (self.end.get() + 1).saturating_sub(self.start.get());
        let cluster = self.cluster.get().max(1);
        steps.div_ceil(cluster) as usize
    }

    /// The sensor-side checks: end beyond the last step (status `04`), end before start (`05`).
    pub fn check(&self, max_step: u32) -> Result<(), RequestError> {
        if self.end.get() > max_step {
            return Err(RequestError::EndOutOfRange {
                end: self.end.get(),
                max: max_step,
            });
        }
        if self.end < self.start {
            return Err(RequestError::EndBeforeStart {
                start: self.start.get(),
                end: self.end.get(),
            });
        }
        Ok(())
    }

    fn write(&self, out: &mut Vec<u8>) {
        self.start.write(out);
        self.end.write(out);
        self.cluster.write(out);
    }

    /// `params` is at least [`Self::LEN`] long (the caller checked the length).
    fn parse(params: &[u8]) -> Result<Self, RequestError> {
        Ok(StepRange {
            start: field(params, 0, RequestError::Scan(ScanError::StartNotNumeric))?,
            end: field(params, 4, RequestError::Scan(ScanError::EndNotNumeric))?,
            cluster: field(params, 8, RequestError::Scan(ScanError::ClusterNotNumeric))?,
        })
    }
}

/// Parameters of MD/MS/ME.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Continuous {
    pub range: StepRange,
    pub interval: ScanInterval,
    /// Requested scans; in each scan's echo, the scans still to come (stays 0 when unlimited).
    pub scans: ScanCount,
}

impl Continuous {
    /// Characters of the parameters: range(10) interval(1) scans(2).
    const LEN: usize = StepRange::LEN + 3;

    fn write(&self, out: &mut Vec<u8>) {
        self.range.write(out);
        self.interval.write(out);
        self.scans.write(out);
    }

    fn parse(params: &[u8]) -> Result<Self, RequestError> {
        Ok(Continuous {
            range: StepRange::parse(params)?,
            interval: field(
                params,
                10,
                RequestError::Scan(ScanError::IntervalNotNumeric),
            )?,
            scans: field(params, 11, RequestError::Scan(ScanError::ScansNotNumeric))?,
        })
    }
}

/// TM parameter.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum TimeMode {
    /// TM0: enter time-adjust mode (laser off, other commands refused).
    Enter,
    /// TM1: read the timestamp counter.
    Read,
    /// TM2: leave time-adjust mode.
    Leave,
}

/// HS parameter.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Sensitivity {
    /// HS0.
    Normal,
    /// HS1.
    High,
}

/// A SCIP 2.0 command with its parameters; each variant is named after its [`CommandCode`],
/// which says what it does.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Command {
    Scip2,
    Vv,
    Pp,
    Ii,
    Bm,
    Qt,
    Rs,
    Tm(TimeMode),
    Md(Continuous),
    Ms(Continuous),
    Me(Continuous),
    Gd(StepRange),
    Gs(StepRange),
    Ge(StepRange),
    Cr(MotorSpeed),
    Ss(BitRate),
    Hs(Sensitivity),
    Rb,
}

impl Command {
    /// The command without parameters.
    pub const fn code(&self) -> CommandCode {
        match self {
            Command::Scip2 => CommandCode::Scip2,
            Command::Vv => CommandCode::Vv,
            Command::Pp => CommandCode::Pp,
            Command::Ii => CommandCode::Ii,
            Command::Bm => CommandCode::Bm,
            Command::Qt => CommandCode::Qt,
            Command::Rs => CommandCode::Rs,
            Command::Tm(_) => CommandCode::Tm,
            Command::Md(_) => CommandCode::Md,
            Command::Ms(_) => CommandCode::Ms,
            Command::Me(_) => CommandCode::Me,
            Command::Gd(_) => CommandCode::Gd,
            Command::Gs(_) => CommandCode::Gs,
            Command::Ge(_) => CommandCode::Ge,
            Command::Cr(_) => CommandCode::Cr,
            Command::Ss(_) => CommandCode::Ss,
            Command::Hs(_) => CommandCode::Hs,
            Command::Rb => CommandCode::Rb,
        }
    }

    /// The request bytes to send: the [`echo`](Self::echo) line and LF.
    pub fn encode(&self, tag: Option<&Tag>) -> Vec<u8> {
        let mut out = self.echo(tag);
        out.push(b'\n');
        out
    }

    /// The request line without terminator, which is also what the sensor echoes.
    pub fn echo(&self, tag: Option<&Tag>) -> Vec<u8> {
        let mut out = self.code().mnemonic().as_bytes().to_vec();
        match self {
            Command::Scip2
            | Command::Vv
            | Command::Pp
            | Command::Ii
            | Command::Bm
            | Command::Qt
            | Command::Rs
            | Command::Rb => {}
            Command::Tm(mode) => out.push(match mode {
                TimeMode::Enter => b'0',
                TimeMode::Read => b'1',
                TimeMode::Leave => b'2',
            }),
            Command::Md(c) | Command::Ms(c) | Command::Me(c) => c.write(&mut out),
            Command::Gd(r) | Command::Gs(r) | Command::Ge(r) => r.write(&mut out),
            Command::Cr(speed) => speed.write(&mut out),
            Command::Ss(rate) => rate.write(&mut out),
            Command::Hs(mode) => out.push(match mode {
                Sensitivity::Normal => b'0',
                Sensitivity::High => b'1',
            }),
        }
        if let Some(tag) = tag {
            out.push(b';');
            out.extend_from_slice(tag.as_str().as_bytes());
        }
        out
    }

    /// Reads the parameters of `code` (the bytes between the command and the tag).
    pub fn from_parts(code: CommandCode, params: &[u8]) -> Result<Command, RequestError> {
        let expected = match code {
            CommandCode::Md | CommandCode::Ms | CommandCode::Me => Continuous::LEN,
            CommandCode::Gd | CommandCode::Gs | CommandCode::Ge => StepRange::LEN,
            CommandCode::Tm | CommandCode::Hs => 1,
            CommandCode::Cr => 2,
            CommandCode::Ss => 6,
            _ => 0,
        };
        if params.len() != expected {
            return Err(RequestError::ParameterLength {
                code,
                expected,
                actual: params.len(),
            });
        }
        Ok(match code {
            CommandCode::Scip2 => Command::Scip2,
            CommandCode::Vv => Command::Vv,
            CommandCode::Pp => Command::Pp,
            CommandCode::Ii => Command::Ii,
            CommandCode::Bm => Command::Bm,
            CommandCode::Qt => Command::Qt,
            CommandCode::Rs => Command::Rs,
            CommandCode::Rb => Command::Rb,
            CommandCode::Tm => Command::Tm(match params {
                b"0" => TimeMode::Enter,
                b"1" => TimeMode::Read,
                b"2" => TimeMode::Leave,
                _ => return Err(RequestError::Time(TimeError::InvalidControlCode)),
            }),
            CommandCode::Hs => Command::Hs(match params {
                b"0" => Sensitivity::Normal,
                b"1" => Sensitivity::High,
                _ => return Err(RequestError::Sensitivity(SensitivityError::ParameterError)),
            }),
            CommandCode::Md => Command::Md(Continuous::parse(params)?),
            CommandCode::Ms => Command::Ms(Continuous::parse(params)?),
            CommandCode::Me => Command::Me(Continuous::parse(params)?),
            CommandCode::Gd => Command::Gd(StepRange::parse(params)?),
            CommandCode::Gs => Command::Gs(StepRange::parse(params)?),
            CommandCode::Ge => Command::Ge(StepRange::parse(params)?),
            CommandCode::Cr => Command::Cr(field(
                params,
                0,
                RequestError::MotorSpeed(MotorSpeedError::NotNumeric),
            )?),
            CommandCode::Ss => Command::Ss(field(
                params,
                0,
                RequestError::BitRate(BitRateError::NotNumeric),
            )?),
        })
    }

    /// The step range of a scan command.
    pub fn step_range(&self) -> Option<&StepRange> {
        match self {
            Command::Md(c) | Command::Ms(c) | Command::Me(c) => Some(&c.range),
            Command::Gd(r) | Command::Gs(r) | Command::Ge(r) => Some(r),
            _ => None,
        }
    }

    /// MD/MS/ME: the scan count field (requested scans; in a scan's echo, the scans to come).
    pub fn scans(&self) -> Option<ScanCount> {
        match self {
            Command::Md(c) | Command::Ms(c) | Command::Me(c) => Some(c.scans),
            _ => None,
        }
    }

    /// MD/MS/ME with `scans` in the scan count field, as the echo of each scan carries the
    /// scans still to come; other commands unchanged.
    pub fn with_scans(self, scans: ScanCount) -> Command {
        match self {
            Command::Md(c) => Command::Md(Continuous { scans, ..c }),
            Command::Ms(c) => Command::Ms(Continuous { scans, ..c }),
            Command::Me(c) => Command::Me(Continuous { scans, ..c }),
            other => other,
        }
    }

    /// The sensor-side step checks ([`StepRange::check`]) for scan commands; other commands pass.
    pub fn check_steps(&self, max_step: u32) -> Result<(), RequestError> {
        self.step_range().map_or(Ok(()), |r| r.check(max_step))
    }
}

/// The `N`-digit field at `at`, or `error` if it is not `N` ASCII digits.
fn field<const N: usize>(
    params: &[u8],
    at: usize,
    error: RequestError,
) -> Result<Digits<N>, RequestError> {
    params.get(at..at + N).and_then(Digits::parse).ok_or(error)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn digits<const N: usize>(v: u32) -> Digits<N> {
        Digits::new(v).expect("fits")
    }

    fn range(start: u32, end: u32, cluster: u32) -> StepRange {
        StepRange {
            start: digits(start),
            end: digits(end),
            cluster: digits(cluster),
        }
    }

    #[test]
    fn encodes_the_fixture_requests() {
        assert_eq!(
            Command::Gd(range(44, 725, 1)).encode(None),
            b"GD0044072501\n"
        );
        let me = Continuous {
            range: range(0, 1080, 1),
            interval: digits(1),
            scans: digits(1),
        };
        assert_eq!(Command::Me(me).encode(None), b"ME0000108001101\n");
        assert_eq!(Command::Tm(TimeMode::Read).encode(None), b"TM1\n");
        assert_eq!(Command::Cr(digits(0)).encode(None), b"CR00\n");
        assert_eq!(Command::Scip2.encode(None), b"SCIP2.0\n");
    }

    #[test]
    fn encodes_tag_and_the_remaining_parameters() {
        let tag = Tag::new("a1").expect("valid");
        assert_eq!(Command::Vv.encode(Some(&tag)), b"VV;a1\n");
        assert_eq!(Command::Ss(digits(115_200)).encode(None), b"SS115200\n");
        assert_eq!(Command::Hs(Sensitivity::High).encode(None), b"HS1\n");
        assert_eq!(Command::Rb.encode(None), b"RB\n");
    }

    #[test]
    fn value_counts() {
        assert_eq!(range(44, 725, 1).value_count(), 682);
        assert_eq!(range(0, 1080, 0).value_count(), 1081);
        assert_eq!(range(0, 760, 1).value_count(), 761);
        assert_eq!(range(0, 9, 3).value_count(), 4);
        assert_eq!(range(10, 9, 1).value_count(), 0);
    }

    #[test]
    fn step_checks_in_spec_order() {
        assert_eq!(
            range(800, 900, 1).check(768),
            Err(RequestError::EndOutOfRange { end: 900, max: 768 })
        );
        assert_eq!(
            range(100, 90, 1).check(768),
            Err(RequestError::EndBeforeStart {
                start: 100,
                end: 90
            })
        );
        assert_eq!(range(44, 725, 1).check(768), Ok(()));
        assert_eq!(Command::Bm.check_steps(0), Ok(()));
    }

    #[test]
    fn split_finds_scip2_before_two_letter_codes() {
        assert_eq!(
            CommandCode::split(b"SCIP2.0"),
            Some((CommandCode::Scip2, &b""[..]))
        );
        assert_eq!(CommandCode::split(b"SC"), None);
        assert_eq!(
            CommandCode::split(b"MD0000"),
            Some((CommandCode::Md, &b"0000"[..]))
        );
    }
}
