//! Comparisons of lengths given by their squares, equal to the bit to comparing the square
//! roots, which they take only when the squares are within a hair of the boundary.
//!
//! The mesh rule and the guard radius compare tens of thousands of distances per sweep
//! with a bound; a square root costs as much as the rest of such a test. The root is
//! monotonic and rounded correctly, so away from the boundary by far more than rounding
//! can move it, the squares decide; near it the roots are taken and compared as before.

use scanrig_core::geometry::{Vec3, vec3};

/// Relative margin beyond which rounding cannot change the outcome: the roots of squares
/// this far apart differ by ~10⁶ ulps.
const MARGIN: f64 = 1e-9;

/// |a − b|², summed as [`vec3::distance`] sums it before its root.
#[inline]
pub(crate) fn squared_distance(a: Vec3, b: Vec3) -> f64 {
    let d = vec3::sub(a, b);
    vec3::dot(d, d)
}

/// `a_squared.sqrt() <= b_squared.sqrt()` (false if either is NaN).
#[inline]
pub(crate) fn not_longer(a_squared: f64, b_squared: f64) -> bool {
    // Only a normal bound keeps its relative precision through the margin.
    if b_squared.is_normal() && b_squared > 0.0 {
        if (0.0..=b_squared).contains(&a_squared) {
            return true;
        }
        if a_squared > b_squared * (1.0 + MARGIN) {
            return false;
        }
    }
    a_squared.sqrt() <= b_squared.sqrt()
}

/// `squared.sqrt() <= limit` (false if either is NaN).
#[inline]
pub(crate) fn within(squared: f64, limit: f64) -> bool {
    let bound = limit * limit;
    if limit >= 0.0 && bound.is_normal() {
        if squared >= 0.0 && squared <= bound * (1.0 - MARGIN) {
            return true;
        }
        if squared > bound * (1.0 + MARGIN) {
            return false;
        }
    }
    squared.sqrt() <= limit
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn edge_cases_match_the_roots() {
        let values = [
            0.0,
            -0.0,
            1.0,
            2.0,
            4.0,
            f64::MIN_POSITIVE,
            f64::MAX,
            f64::INFINITY,
            f64::NAN,
            -1.0,
            1.0 + f64::EPSILON,
            1.0 - f64::EPSILON / 2.0,
            1e-320,
            1.5e-154,
            1e154,
        ];
        for a in values {
            for b in values {
                assert_eq!(not_longer(a, b), a.sqrt() <= b.sqrt(), "{a} {b}");
                assert_eq!(within(a, b), a.sqrt() <= b, "{a} {b}");
            }
        }
    }

    proptest! {
        #[test]
        fn any_lengths_compare_as_their_roots(a in 0.0f64..100.0, b in 0.0f64..100.0, ulps in -4i64..4) {
            let near = f64::from_bits((b.to_bits() as i64 + ulps).max(0) as u64);
            for (x, y) in [(a, b), (near, b), (b, near)] {
                prop_assert_eq!(not_longer(x, y), x.sqrt() <= y.sqrt());
                prop_assert_eq!(within(x, y.sqrt()), x.sqrt() <= y.sqrt());
                prop_assert_eq!(within(x, y), x.sqrt() <= y);
            }
        }
    }
}
