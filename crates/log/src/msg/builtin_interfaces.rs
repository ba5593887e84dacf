//! `builtin_interfaces`: ROS time.

use serde::{Deserialize, Serialize};

/// `builtin_interfaces/msg/Time`: seconds and nanoseconds, `nanosec` in `[0, 1e9)`.
///
/// scanrig keeps times as `i64` nanoseconds on the host base and converts at the message
/// boundary, so arithmetic never has to deal with the split representation.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Default, Serialize, Deserialize,
)]
#[cfg_attr(any(test, feature = "arbitrary"), derive(proptest_derive::Arbitrary))]
pub struct Time {
    pub sec: i32,
    pub nanosec: u32,
}

impl Time {
    /// The time `ns` nanoseconds after the epoch, normalised so `nanosec < 1e9` (negative times
    /// carry a negative `sec`, as ROS does: -1.7 s is `{sec: -2, nanosec: 3e8}`). Times beyond
    /// the `i32` seconds range (year 2038) saturate.
    pub fn from_nanos(ns: i64) -> Self {
        let sec = ns.div_euclid(1_000_000_000);
        let nanosec = ns.rem_euclid(1_000_000_000) as u32;
        match i32::try_from(sec) {
            Ok(sec) => Self { sec, nanosec },
            Err(_) if sec < 0 => Self {
                sec: i32::MIN,
                nanosec: 0,
            },
            Err(_) => Self {
                sec: i32::MAX,
                nanosec: 999_999_999,
            },
        }
    }

    /// Nanoseconds since the epoch.
    pub fn as_nanos(self) -> i64 {
        i64::from(self.sec) * 1_000_000_000 + i64::from(self.nanosec)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn negative_times_follow_the_ros_convention() {
        assert_eq!(
            Time::from_nanos(-1_700_000_000),
            Time {
                sec: -2,
                nanosec: 300_000_000
            }
        );
        assert_eq!(
            Time::from_nanos(1_700_000_000),
            Time {
                sec: 1,
                nanosec: 700_000_000
            }
        );
    }

    proptest::proptest! {
        #[test]
        fn nanos_round_trip(ns in (i32::MIN as i64 * 1_000_000_000)..(i32::MAX as i64 * 1_000_000_000)) {
            proptest::prop_assert_eq!(Time::from_nanos(ns).as_nanos(), ns);
        }
    }
}
