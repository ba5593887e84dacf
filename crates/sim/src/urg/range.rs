//! Where the emulator's ranges come from, and how a scan command's cluster count groups them.
//!
//! A [`RangeSource`] measures every step of a scan (the virtual rig's ray caster plugs in
//! here); the emulator groups them as the command asks ([`cluster`]) and encodes them.
//! [`CircularRoom`] is the built-in source for standalone use and tests.

use scanrig_urg::scip::Parameters;

/// One scan's raw measurements, one per step from the first to the last step asked for.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct ScanValues {
    /// mm at or above DMIN; below it, the sensor's error codes.
    pub ranges_mm: Vec<u32>,
    /// One per range, if the source models them (ME/GE send 0 where it does not).
    pub intensities: Option<Vec<u32>>,
}

/// Measures scans for the emulator.
pub trait RangeSource: Send {
    /// The measurements of steps `first_step..=last_step` of the scan whose step 0 is at host
    /// time `step0_host_ns` (step `s` is measured `s / ARES` of a period later).
    fn scan(
        &mut self,
        step0_host_ns: i64,
        params: &Parameters,
        first_step: u32,
        last_step: u32,
    ) -> ScanValues;
}

/// The sensor inside a circular room: each beam hits the wall, with a little deterministic
/// noise. Steps outside the measurable area (AMIN..AMAX) read error code 19 ("non-measurable
/// step" on the URG-04LX family), and walls beyond DMAX error code 0 ("possibly beyond").
#[derive(Clone, Debug, PartialEq)]
pub struct CircularRoom {
    pub radius_mm: f64,
    /// Where the sensor stands relative to the room's centre, mm (x forward, y left).
    pub sensor_offset_mm: (f64, f64),
    /// Noise is uniform in ±this, mm.
    pub noise_mm: u32,
    /// Noise seed: the same seed and step-0 times give the same ranges.
    pub seed: u64,
}

impl Default for CircularRoom {
    fn default() -> Self {
        Self {
            radius_mm: 2_000.0,
            sensor_offset_mm: (400.0, -250.0),
            noise_mm: 3,
            seed: 1,
        }
    }
}

/// Error code for steps outside the measurable area.
const NON_MEASURABLE: u32 = 19;
/// Error code for a wall beyond DMAX.
const BEYOND_RANGE: u32 = 0;

impl CircularRoom {
    fn wall_distance_mm(&self, angle_rad: f64) -> f64 {
        // |p + t·u| = R for the sensor position p and beam direction u, t > 0.
        let (px, py) = self.sensor_offset_mm;
        let (ux, uy) = (angle_rad.cos(), angle_rad.sin());
        let along = px * ux + py * uy;
        let disc = along * along - (px * px + py * py) + self.radius_mm * self.radius_mm;
        -along + disc.max(0.0).sqrt()
    }
}

impl RangeSource for CircularRoom {
    fn scan(
        &mut self,
        step0_host_ns: i64,
        params: &Parameters,
        first_step: u32,
        last_step: u32,
    ) -> ScanValues {
        let steps = first_step..=last_step;
        let mut ranges_mm = Vec::with_capacity(steps.clone().count());
        let mut intensities = Vec::with_capacity(ranges_mm.capacity());
        for step in steps {
            let noise = noise(self.seed, step0_host_ns, step, self.noise_mm);
            let range = if step < params.amin || step > params.amax {
                NON_MEASURABLE
            } else {
                let mm = (self.wall_distance_mm(params.angle_rad(step)) + noise).round();
                if mm > f64::from(params.dmax_mm) {
                    BEYOND_RANGE
                } else {
                    // Clamped into the measurable band, so noise never fakes an error code.
                    (mm as u32).max(params.dmin_mm)
                }
            };
            ranges_mm.push(range);
            // A plausible falling intensity: bright near, dim far.
            intensities.push(6_000_u32.saturating_sub(range / 8));
        }
        ScanValues {
            ranges_mm,
            intensities: Some(intensities),
        }
    }
}

/// Uniform noise in ±`amplitude` from a hash of (seed, time, step): deterministic and
/// independent of the order scans are asked for.
fn noise(seed: u64, step0_host_ns: i64, step: u32, amplitude: u32) -> f64 {
    if amplitude == 0 {
        return 0.0;
    }
    let mut z = seed
        ^ (step0_host_ns as u64).rotate_left(17)
        ^ u64::from(step).wrapping_mul(0x9E37_79B9_7F4A_7C15);
    // splitmix64 finaliser.
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^= z >> 31;
    let unit = (z >> 11) as f64 / (1u64 << 53) as f64;
    (2.0 * unit - 1.0) * f64::from(amplitude)
}

/// Groups `values` as a scan command's cluster count asks: each group of `cluster` adjacent
/// steps (0 and 1 mean none; the last group may be shorter) gives the smallest range that is
/// not an error code (below `dmin_mm`), with that step's intensity; a group of only error
/// codes gives its first step's.
pub(crate) fn cluster(values: &ScanValues, cluster: u32, dmin_mm: u32) -> ScanValues {
    let size = cluster.max(1) as usize;
    let mut ranges_mm = Vec::with_capacity(values.ranges_mm.len().div_ceil(size));
    let mut intensities = values.intensities.as_ref().map(|_| Vec::new());
    for (group_index, group) in values.ranges_mm.chunks(size).enumerate() {
        let start = group_index * size;
        let chosen = group
            .iter()
            .enumerate()
            .filter(|(_, r)| **r >= dmin_mm)
            .min_by_key(|(_, r)| **r)
            .map_or(0, |(i, _)| i);
        let at = start + chosen;
        ranges_mm.push(group.get(chosen).copied().unwrap_or_default());
        if let (Some(out), Some(source)) = (intensities.as_mut(), values.intensities.as_ref()) {
            out.push(source.get(at).copied().unwrap_or_default());
        }
    }
    ScanValues {
        ranges_mm,
        intensities,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::urg::profile::Model;

    #[test]
    fn clusters_take_the_minimum_without_errors() {
        let values = ScanValues {
            ranges_mm: vec![500, 7, 400, 1, 2, 3, 900],
            intensities: Some(vec![10, 11, 12, 13, 14, 15, 16]),
        };
        let grouped = cluster(&values, 3, 20);
        assert_eq!(grouped.ranges_mm, vec![400, 1, 900]);
        assert_eq!(grouped.intensities, Some(vec![12, 13, 16]));
        assert_eq!(cluster(&values, 0, 20), values);
        assert_eq!(cluster(&values, 1, 20), values);
    }

    #[test]
    fn the_room_is_round_and_repeatable() {
        let params = Model::Ubg04lxF01.profile().parameters();
        let mut centred = CircularRoom {
            sensor_offset_mm: (0.0, 0.0),
            noise_mm: 0,
            ..CircularRoom::default()
        };
        let scan = centred.scan(0, &params, 0, 768);
        assert_eq!(scan.ranges_mm.len(), 769);
        assert_eq!(scan.ranges_mm.first(), Some(&NON_MEASURABLE));
        assert!(scan.ranges_mm[44..=725].iter().all(|&r| r == 2_000));
        let mut noisy = CircularRoom::default();
        let a = noisy.scan(123, &params, 44, 725);
        let b = noisy.scan(123, &params, 44, 725);
        let c = noisy.scan(124, &params, 44, 725);
        assert_eq!(a, b);
        assert_ne!(a, c);
        // Behind the sensor's offset the wall is farther than in front.
        let front = a.ranges_mm[384 - 44];
        assert!((1_580..=1_590).contains(&front), "{front}");
    }
}
