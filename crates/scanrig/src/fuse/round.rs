//! `floor`, `ceil` and `round` of pixel coordinates without a call into libm.
//!
//! The x86-64 baseline has no rounding instruction (SSE4.1's `roundsd` is not assumed), so
//! `f64::floor` and its kin are calls into libm, and fusion rounds several coordinates per
//! triangle and per return. Within ±2³¹ the conversion to `i32` truncates exactly, and each
//! function follows from the truncation by one comparison; the sign is copied from the
//! argument, as IEEE rounding keeps it (`ceil(-0.3)` is −0). Outside that range, and for
//! NaN, they are the std functions. Equal to std's to the bit everywhere.

/// The largest magnitude the fast path takes.
const FAST_LIMIT: f64 = 2_147_483_647.0;

/// `x.floor()`.
#[inline]
pub(crate) fn floor(x: f64) -> f64 {
    let in_range = x.abs() < FAST_LIMIT;
    if !in_range {
        return x.floor();
    }
    let t = f64::from(x as i32);
    (if t > x { t - 1.0 } else { t }).copysign(x)
}

/// `x.ceil()`.
#[inline]
pub(crate) fn ceil(x: f64) -> f64 {
    let in_range = x.abs() < FAST_LIMIT;
    if !in_range {
        return x.ceil();
    }
    let t = f64::from(x as i32);
    (if t < x { t + 1.0 } else { t }).copysign(x)
}

/// `x.round()`: half-way cases away from zero.
#[inline]
pub(crate) fn round(x: f64) -> f64 {
    let in_range = x.abs() < FAST_LIMIT;
    if !in_range {
        return x.round();
    }
    let t = f64::from(x as i32);
    // Exact: x and its truncation share their leading bits.
    let fraction = x - t;
    let rounded = if fraction >= 0.5 {
        t + 1.0
    } else if fraction <= -0.5 {
        t - 1.0
    } else {
        t
    };
    rounded.copysign(x)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn same(a: f64, b: f64) -> bool {
        a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan())
    }

    #[test]
    fn edge_cases_match_std_to_the_bit() {
        let cases = [
            0.0,
            -0.0,
            0.3,
            -0.3,
            0.5,
            -0.5,
            1.5,
            -1.5,
            2.5,
            -2.5,
            0.49999999999999994,
            -0.49999999999999994,
            4503599627370495.5,
            2147483646.5,
            -2147483646.5,
            2147483647.0,
            1e300,
            -1e300,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NAN,
            f64::MIN_POSITIVE,
            -f64::MIN_POSITIVE,
        ];
        for x in cases {
            assert!(same(floor(x), x.floor()), "floor {x}");
            assert!(same(ceil(x), x.ceil()), "ceil {x}");
            assert!(same(round(x), x.round()), "round {x}");
        }
    }

    proptest! {
        #[test]
        fn any_value_matches_std_to_the_bit(x in any::<f64>(), pixel in -5000.0f64..5000.0) {
            for x in [x, pixel] {
                prop_assert!(same(floor(x), x.floor()));
                prop_assert!(same(ceil(x), x.ceil()));
                prop_assert!(same(round(x), x.round()));
            }
        }
    }
}
