//! Which beams of a scan become points: error codes (values below DMIN) never do; ranges
//! outside the chosen limits are dropped; veiling points at depth edges are dropped (see
//! [`VeilFilter`]).
//!
//! The veiling test looks at the measured distances as the sensor reported them, before the
//! range limits, so a user's `max_range_m` does not hide the far side of an edge from it.

use scanrig_urg::scip::{Parameters, Range};

use super::options::{RangeNoise, SweepOptions, VeilFilter};

/// What one beam is after the filters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Beam {
    /// A kept range, m.
    Range(f64),
    /// The sensor reported an error code, not a distance.
    ErrorCode(u32),
    /// A LaserScan value outside its `[range_min, range_max]`, or not finite: no return.
    NoReturn,
    /// A distance outside the range limits.
    OutOfRange,
    /// A mixed return between two surfaces.
    Veiling,
}

/// The filters for scans of one geometry.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RangeFilter {
    dmin_mm: u32,
    min_m: f64,
    max_m: f64,
    veil: Option<VeilFilter>,
    noise: RangeNoise,
}

impl RangeFilter {
    /// The filters `options` ask for, for scans of `parameters`.
    pub fn new(parameters: &Parameters, options: &SweepOptions) -> Self {
        let mm = |v: u32| f64::from(v) / 1000.0;
        Self {
            dmin_mm: parameters.dmin_mm,
            min_m: options.min_range_m.unwrap_or(mm(parameters.dmin_mm)),
            max_m: options.max_range_m.unwrap_or(mm(parameters.dmax_mm)),
            veil: options.veil,
            noise: options.noise,
        }
    }

    /// The filters `options` ask for, for LaserScan messages: their own `[range_min,
    /// range_max]` says which values are returns, `options`' limits apply on top.
    pub fn for_laser_scan(options: &SweepOptions) -> Self {
        Self {
            dmin_mm: 0,
            min_m: options.min_range_m.unwrap_or(0.0),
            max_m: options.max_range_m.unwrap_or(f64::INFINITY),
            veil: options.veil,
            noise: options.noise,
        }
    }

    /// Classifies each raw value of a scan, in order.
    pub fn classify(&self, raw: &[u32]) -> Vec<Beam> {
        let distances: Vec<Option<f64>> = raw
            .iter()
            .map(|&v| match Range::classify(v, self.dmin_mm) {
                Range::Distance(mm) => Some(f64::from(mm) / 1000.0),
                Range::Error(_) => None,
            })
            .collect();
        self.classify_distances(&distances, |i| {
            Beam::ErrorCode(raw.get(i).copied().unwrap_or(0))
        })
    }

    /// Classifies each measured distance of a scan (m; `None`: no return there, which
    /// becomes `no_return(index)`), in order.
    pub fn classify_distances(
        &self,
        distances: &[Option<f64>],
        no_return: impl Fn(usize) -> Beam,
    ) -> Vec<Beam> {
        let at = |i: Option<usize>| i.and_then(|i| distances.get(i).copied().flatten());
        (0..distances.len())
            .map(|i| {
                let Some(range_m) = at(Some(i)) else {
                    return no_return(i);
                };
                let [before2, before, after, after2] =
                    [i.checked_sub(2), i.checked_sub(1), Some(i + 1), Some(i + 2)].map(at);
                let veiling = self
                    .veil
                    .zip(before.zip(after))
                    .is_some_and(|(veil, (b, a))| {
                        self.is_veiling(&veil, [before2, Some(b), Some(range_m), Some(a), after2])
                    });
                if veiling {
                    Beam::Veiling
                } else if range_m < self.min_m || range_m > self.max_m {
                    Beam::OutOfRange
                } else {
                    Beam::Range(range_m)
                }
            })
            .collect()
    }

    /// The [`VeilFilter`] test on the middle of five consecutive ranges (the outer two may be
    /// missing: no step is seen there).
    fn is_veiling(&self, veil: &VeilFilter, ranges: [Option<f64>; 5]) -> bool {
        let [Some(before), Some(range_m), Some(after)] = [ranges[1], ranges[2], ranges[3]] else {
            return false;
        };
        let step = |a: Option<f64>, b: f64| a.map_or(0.0, |a| (a - b).abs());
        let steps_around = step(ranges[0], before).max(step(ranges[4], after));
        let threshold_m = veil.sigmas * self.noise.sigma_m(range_m);
        let between = (before < range_m) == (range_m < after);
        between
            && (range_m - before).abs() > threshold_m
            && (range_m - after).abs() > threshold_m
            && (after - before).abs() > veil.edge_ratio * steps_around
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The UBG-04LX-F01's geometry, as its PP reports it.
    fn parameters() -> Parameters {
        scanrig_sim::urg::Model::Ubg04lxF01.profile().parameters()
    }

    fn filter(options: &SweepOptions) -> RangeFilter {
        RangeFilter::new(&parameters(), options)
    }

    #[test]
    fn error_codes_are_never_ranges() {
        let beams = filter(&SweepOptions::default()).classify(&[0, 1, 2, 6, 7, 19, 20, 1000]);
        assert_eq!(
            beams,
            [
                Beam::ErrorCode(0),
                Beam::ErrorCode(1),
                Beam::ErrorCode(2),
                Beam::ErrorCode(6),
                Beam::ErrorCode(7),
                Beam::ErrorCode(19),
                Beam::Range(0.02),
                Beam::Range(1.0),
            ]
        );
    }

    #[test]
    fn range_limits_apply_to_distances() {
        let options = SweepOptions {
            min_range_m: Some(0.5),
            max_range_m: Some(3.0),
            ..SweepOptions::default()
        };
        let beams = filter(&options).classify(&[400, 2000, 2010, 3100]);
        assert_eq!(
            beams,
            [
                Beam::OutOfRange,
                Beam::Range(2.0),
                Beam::Range(2.01),
                Beam::OutOfRange
            ]
        );
    }

    #[test]
    fn a_point_between_two_depths_is_veiling_a_thin_object_is_not() {
        let f = filter(&SweepOptions::default());
        // Box at 2.0 m, wall at 3.6 m: a blend at 2.8 m between them.
        let edge = f.classify(&[2000, 2002, 2800, 3600, 3601]);
        assert_eq!(edge[2], Beam::Veiling);
        assert!(edge.iter().filter(|b| **b == Beam::Veiling).count() == 1);
        // A pole one beam wide in front of the wall: nearer than both, which agree.
        let pole = f.classify(&[3600, 3601, 1500, 3602, 3600]);
        assert!(pole.iter().all(|b| matches!(b, Beam::Range(_))), "{pole:?}");
        // A blend mostly of the near surface, 9 cm off it (5σ), as the virtual rig's board stand gives.
        let board = f.classify(&[1534, 1539, 1536, 1625, 4108, 4142]);
        assert_eq!(board[3], Beam::Veiling);
        // A blend that barely leaves the near surface is kept (it is within its noise).
        let slight = f.classify(&[2000, 2030, 3600]);
        assert_eq!(slight[1], Beam::Range(2.03));
        // Without the filter the blend stays.
        let off = filter(&SweepOptions {
            veil: None,
            ..SweepOptions::default()
        });
        assert_eq!(off.classify(&[2000, 2800, 3600])[1], Beam::Range(2.8));
    }

    #[test]
    fn an_oblique_surface_survives() {
        // A wall seen at 85° in the scan plane: neighbours differ by ρ·Δθ·tan 85° ≈ 140 mm at
        // 2 m, noise-free here.
        let f = filter(&SweepOptions::default());
        let step_m = 2.0 * std::f64::consts::TAU / 1024.0 * 85_f64.to_radians().tan();
        let raw: Vec<u32> = (0..5)
            .map(|i| ((2.0 + step_m * f64::from(i)) * 1000.0).round() as u32)
            .collect();
        assert!(f.classify(&raw).iter().all(|b| matches!(b, Beam::Range(_))));
    }
}
