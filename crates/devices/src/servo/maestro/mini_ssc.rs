//! Mini SSC settings: how a device maps `0xFF, address, value` onto a channel and a target.
//!
//! The Maestro obeys addresses `offset..offset + channels` (so several controllers can share a
//! line) and turns the 8-bit value 0–254 into a full target around a neutral point: 127 is
//! neutral, 0 and 254 are neutral ∓ range (user's guide, "Set Target (Mini SSC protocol)").
//! The real Maestro keeps neutral and range per channel; this model uses one pair for all.

use super::command::{CHANNEL_COUNT, MAX_14_BIT};

/// The 8-bit value that means "neutral".
const NEUTRAL_VALUE: i32 = 127;

/// The Mini SSC part of a Maestro's configuration.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct MiniSscSettings {
    /// Address of channel 0 ("Mini SSC offset"), 0 by default.
    pub offset: u8,
    /// Target for the value 127, in ¼ µs (default 1500 µs).
    pub neutral_quarter_us: u16,
    /// Distance from neutral to the target of 0 or 254, in ¼ µs (default 476.25 µs).
    pub range_quarter_us: u16,
}

impl Default for MiniSscSettings {
    /// The factory defaults: neutral 1500 µs, range 476.25 µs (user's guide, "Getting
    /// Started"), which makes each value step exactly 15 ¼ µs.
    fn default() -> Self {
        Self {
            offset: 0,
            neutral_quarter_us: 6000,
            range_quarter_us: 1905,
        }
    }
}

impl MiniSscSettings {
    /// The channel an address selects on this device, if any (other addresses belong to other
    /// controllers on the line).
    pub fn channel(&self, address: u8) -> Option<u8> {
        address
            .checked_sub(self.offset)
            .filter(|&channel| channel < CHANNEL_COUNT)
    }

    /// The target in ¼ µs for an 8-bit value, rounded to the nearest ¼ µs and kept within
    /// 0–16383 however the settings are chosen.
    pub fn target_quarter_us(&self, value: u8) -> u16 {
        let steps = i32::from(value) - NEUTRAL_VALUE;
        let scaled = steps * i32::from(self.range_quarter_us);
        // Round half away from zero; 127 is odd, so there are no exact halves.
        let offset = (scaled + scaled.signum() * (NEUTRAL_VALUE / 2)) / NEUTRAL_VALUE;
        let target = (i32::from(self.neutral_quarter_us) + offset).clamp(0, i32::from(MAX_14_BIT));
        u16::try_from(target).unwrap_or(MAX_14_BIT)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_mapping() {
        let settings = MiniSscSettings::default();
        assert_eq!(settings.target_quarter_us(127), 6000);
        assert_eq!(settings.target_quarter_us(0), 6000 - 1905);
        assert_eq!(settings.target_quarter_us(254), 6000 + 1905);
        assert_eq!(settings.target_quarter_us(128), 6015);
    }

    #[test]
    fn rounds_and_clamps() {
        let settings = MiniSscSettings {
            offset: 0,
            neutral_quarter_us: 100,
            range_quarter_us: 1000,
        };
        // 1000 / 127 = 7.87 → 8
        assert_eq!(settings.target_quarter_us(128), 108);
        assert_eq!(settings.target_quarter_us(126), 92);
        assert_eq!(settings.target_quarter_us(0), 0);
        let high = MiniSscSettings {
            neutral_quarter_us: MAX_14_BIT,
            ..settings
        };
        assert_eq!(high.target_quarter_us(254), MAX_14_BIT);
    }

    #[test]
    fn addresses_outside_the_block_are_for_someone_else() {
        let settings = MiniSscSettings {
            offset: 12,
            ..MiniSscSettings::default()
        };
        assert_eq!(settings.channel(11), None);
        assert_eq!(settings.channel(12), Some(0));
        assert_eq!(settings.channel(35), Some(23));
        assert_eq!(settings.channel(36), None);
    }
}
