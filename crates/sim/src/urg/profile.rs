//! What each emulated sensor model is: its VV/PP answers, its commands, its interface.
//!
//! The values are modelled on real captures (`fixtures/scip/`: URG-04LX firmware 3.1.04 over
//! RS-232, UTM-30LX firmware P.1.05 over USB) and the SCIP 2.0 specification. The
//! UBG-04LX-F01 (the rig's sensor) shares the URG-04LX's geometry but reports 2400 rpm and its
//! own model string; its firmware and serial strings are the emulator's own, in the same form.
//!
//! ```text
//!   model          SCAN   period  steps (AMIN..AMAX, last)  ME/GE  RB  CR  HS  SS      SCIP 1.1 boot
//!   UBG-04LX-F01   2400   25 ms   44..725, 768              no     no  yes yes serial  no
//!   URG-04LX        600  100 ms   44..725, 768              no     no  yes no  serial  optional
//!   UTM-30LX       2400   25 ms    0..1080, 1080            yes    yes no  no  USB     no
//! ```

use std::fmt;
use std::str::FromStr;

use scanrig_urg::scip::{CommandCode, InfoLine, Parameters};

/// An emulated sensor model.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum Model {
    /// The rig's sensor, the "Rapid-URG".
    #[default]
    Ubg04lxF01,
    /// The classic URG-04LX.
    Urg04lx,
    /// The TOP-URG UTM-30LX.
    Utm30lx,
}

impl Model {
    /// Every model, in the order the CLI lists them.
    pub const ALL: [Model; 3] = [Model::Ubg04lxF01, Model::Urg04lx, Model::Utm30lx];

    /// The name the CLI takes (`--profile`).
    pub const fn name(self) -> &'static str {
        match self {
            Model::Ubg04lxF01 => "ubg-04lx-f01",
            Model::Urg04lx => "urg-04lx",
            Model::Utm30lx => "utm-30lx",
        }
    }

    /// The model's fixed description.
    pub const fn profile(self) -> &'static Profile {
        match self {
            Model::Ubg04lxF01 => &UBG_04LX_F01,
            Model::Urg04lx => &URG_04LX,
            Model::Utm30lx => &UTM_30LX,
        }
    }
}

impl fmt::Display for Model {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// A `--profile` name that is not a model.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("unknown URG profile {name:?}; expected one of ubg-04lx-f01, urg-04lx, utm-30lx")]
pub struct UnknownModel {
    pub name: String,
}

impl FromStr for Model {
    type Err = UnknownModel;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Model::ALL
            .into_iter()
            .find(|m| m.name().eq_ignore_ascii_case(s))
            .ok_or_else(|| UnknownModel { name: s.into() })
    }
}

/// How the model talks to the host.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Interface {
    /// USB CDC-ACM plus RS-232C at these bit rates (SS accepts them), booting at the first.
    Serial { bit_rates: &'static [u32] },
    /// USB only: SS answers `04`, II reports this string as SBPS.
    UsbOnly { description: &'static str },
}

/// A sensor model's fixed facts.
#[derive(Debug, PartialEq, Eq)]
pub struct Profile {
    pub model: Model,
    /// VV: VEND, PROD, FIRM, PROT, SERI.
    pub vendor: &'static str,
    pub product: &'static str,
    pub firmware: &'static str,
    pub protocol: &'static str,
    pub serial: &'static str,
    /// PP and II: MODL.
    pub model_string: &'static str,
    pub dmin_mm: u32,
    pub dmax_mm: u32,
    pub ares: u32,
    pub amin: u32,
    pub amax: u32,
    pub afrt: u32,
    pub scan_rpm: u32,
    /// The last step a scan command may ask for (step "D" of the specification): status `04`
    /// beyond it.
    pub last_step: u32,
    /// Commands the firmware knows; any other is answered `0E`.
    pub commands: &'static [CommandCode],
    pub interface: Interface,
    /// II: MESM.
    pub measurement_mode: &'static str,
    /// Whether the firmware can be set to boot in SCIP 1.1 (only the URG-04LX family).
    pub scip11_capable: bool,
    /// CR changes the motor speed (else `04`).
    pub motor_speed_control: bool,
    /// HS switches high-sensitivity mode (else `03`).
    pub high_sensitivity: bool,
}

/// Commands of the URG-04LX family (specification C-42-03320B): no ME/GE (this firmware may
/// hang on them; the emulator answers "undefined"), no RB.
const URG_FAMILY_COMMANDS: &[CommandCode] = &[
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
    CommandCode::Gd,
    CommandCode::Gs,
    CommandCode::Cr,
    CommandCode::Ss,
    CommandCode::Hs,
];

/// RS-232C bit rates of the URG-04LX family: the specification's list without 38.4 kbit/s,
/// which the URG-04LX does not support.
const URG_FAMILY_BIT_RATES: &[u32] = &[19_200, 57_600, 115_200, 250_000, 500_000, 750_000];

pub const UBG_04LX_F01: Profile = Profile {
    model: Model::Ubg04lxF01,
    vendor: "Hokuyo Automatic Co.,Ltd.",
    product: "SOKUIKI Sensor UBG-04LX-F01",
    firmware: "3.3.20(20/Oct./2009)",
    protocol: "SCIP 2.0",
    serial: "H0910001",
    model_string: "UBG-04LX-F01[Rapid-URG](Hokuyo Automatic Co., Ltd.)",
    dmin_mm: 20,
    dmax_mm: 5600,
    ares: 1024,
    amin: 44,
    amax: 725,
    afrt: 384,
    scan_rpm: 2400,
    last_step: 768,
    commands: URG_FAMILY_COMMANDS,
    interface: Interface::Serial {
        bit_rates: URG_FAMILY_BIT_RATES,
    },
    measurement_mode: "CLASSIC",
    scip11_capable: false,
    motor_speed_control: true,
    high_sensitivity: true,
};

pub const URG_04LX: Profile = Profile {
    model: Model::Urg04lx,
    vendor: "Hokuyo Automatic Co.,Ltd.",
    product: "SOKUIKI Sensor URG-04LX",
    firmware: "3.1.04(02/Aug./2007)",
    protocol: "SCIP 2.0",
    serial: "H0706400",
    model_string: "URG-04LX(Hokuyo Automatic Co.,Ltd.)",
    dmin_mm: 20,
    dmax_mm: 5600,
    ares: 1024,
    amin: 44,
    amax: 725,
    afrt: 384,
    scan_rpm: 600,
    last_step: 768,
    commands: URG_FAMILY_COMMANDS,
    interface: Interface::Serial {
        bit_rates: URG_FAMILY_BIT_RATES,
    },
    measurement_mode: "CLASSIC",
    scip11_capable: true,
    motor_speed_control: true,
    // HS needs firmware 3.2.00 or later.
    high_sensitivity: false,
};

pub const UTM_30LX: Profile = Profile {
    model: Model::Utm30lx,
    vendor: "Hokuyo Automatic Co.,Ltd.",
    product: "SOKUIKI Sensor TOP-URG UTM-30LX",
    firmware: "P.1.05(17/Apr./2009)",
    protocol: "SCIP 2.0",
    serial: "00903971",
    model_string: "UTM-30LX(Hokuyo Automatic Co.,Ltd.)",
    dmin_mm: 23,
    dmax_mm: 60_000,
    ares: 1440,
    amin: 0,
    amax: 1080,
    afrt: 540,
    scan_rpm: 2400,
    last_step: 1080,
    commands: &CommandCode::ALL,
    interface: Interface::UsbOnly {
        description: "USB Full Speed",
    },
    measurement_mode: "CLASSIC",
    scip11_capable: false,
    motor_speed_control: false,
    high_sensitivity: false,
};

impl Profile {
    /// Whether the firmware knows `code`.
    pub fn supports(&self, code: CommandCode) -> bool {
        self.commands.contains(&code)
    }

    /// The bit rate the serial interface boots at; `None` for USB-only models.
    pub fn default_bit_rate(&self) -> Option<u32> {
        match self.interface {
            Interface::Serial { bit_rates } => bit_rates.first().copied(),
            Interface::UsbOnly { .. } => None,
        }
    }

    /// The geometry as the codec's type (what PP reports).
    pub fn parameters(&self) -> Parameters {
        Parameters {
            model: self.model_string.into(),
            dmin_mm: self.dmin_mm,
            dmax_mm: self.dmax_mm,
            ares: self.ares,
            amin: self.amin,
            amax: self.amax,
            afrt: self.afrt,
            scan_rpm: self.scan_rpm,
            other: Vec::new(),
        }
    }

    /// The VV reply's lines.
    pub(crate) fn version_lines(&self) -> Vec<InfoLine> {
        vec![
            InfoLine::new("VEND", self.vendor),
            InfoLine::new("PROD", self.product),
            InfoLine::new("FIRM", self.firmware),
            InfoLine::new("PROT", self.protocol),
            InfoLine::new("SERI", self.serial),
        ]
    }

    /// The PP reply's lines.
    pub(crate) fn parameter_lines(&self) -> Vec<InfoLine> {
        let number = |key: &str, value: u32| InfoLine::new(key, value.to_string());
        vec![
            InfoLine::new("MODL", self.model_string),
            number("DMIN", self.dmin_mm),
            number("DMAX", self.dmax_mm),
            number("ARES", self.ares),
            number("AMIN", self.amin),
            number("AMAX", self.amax),
            number("AFRT", self.afrt),
            number("SCAN", self.scan_rpm),
        ]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip() {
        for model in Model::ALL {
            assert_eq!(model.name().parse::<Model>(), Ok(model));
            assert_eq!(model.profile().model, model);
        }
        assert_eq!("UTM-30LX".parse::<Model>(), Ok(Model::Utm30lx));
        assert!("urg-08".parse::<Model>().is_err());
    }

    #[test]
    fn geometry_matches_the_reference() {
        let ubg = Model::Ubg04lxF01.profile().parameters();
        assert_eq!(ubg.step_count(), 682);
        assert_eq!(ubg.scan_rpm, 2400);
        let utm = Model::Utm30lx.profile();
        assert!(utm.supports(CommandCode::Me) && utm.supports(CommandCode::Rb));
        assert!(!URG_04LX.supports(CommandCode::Ge));
        assert_eq!(URG_04LX.default_bit_rate(), Some(19_200));
        assert_eq!(utm.default_bit_rate(), None);
    }
}
