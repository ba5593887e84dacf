//! Searching a sorted record from where the last search ended.
//!
//! A sweep's beams come in time order, each a few tens of microseconds after the one before,
//! and each looks up the servo record around its own time: a fresh binary search over a
//! recording's tens of thousands of polls per beam costs more than the rest of placing the
//! point. [`partition_point_near`] answers the same question from the previous answer in a
//! step or two when the queries move forward, and no slower than a binary search when they
//! jump.

/// `slice.partition_point(pred)` — the first index where `pred` is false, for a `pred` true
/// on a prefix of `slice` and false after it — searched from `hint`, the answer of a nearby
/// query: forward by doubling steps, or back by a binary search of what lies before.
pub(crate) fn partition_point_near<T>(
    slice: &[T],
    hint: usize,
    pred: impl Fn(&T) -> bool,
) -> usize {
    let len = slice.len();
    let hint = hint.min(len);
    if hint < len && pred(&slice[hint]) {
        // The answer is past `hint`: double the step until `pred` fails, then bisect.
        let mut lo = hint + 1;
        let mut step = 1;
        while lo + step <= len && pred(&slice[lo + step - 1]) {
            lo += step;
            step *= 2;
        }
        let hi = (lo + step - 1).min(len);
        return lo + slice[lo..hi].partition_point(&pred);
    }
    // The answer is at or before `hint`.
    if hint == 0 || pred(&slice[hint - 1]) {
        hint
    } else {
        slice[..hint - 1].partition_point(pred)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #[test]
        fn finds_what_a_binary_search_finds_from_any_hint(
            mut values in proptest::collection::vec(-50i64..50, 0..80),
            threshold in -60i64..60,
            hint in 0usize..100,
        ) {
            values.sort_unstable();
            let pred = |&v: &i64| v <= threshold;
            prop_assert_eq!(
                partition_point_near(&values, hint, pred),
                values.partition_point(pred)
            );
        }
    }

    #[test]
    fn queries_in_order_walk_the_record() {
        let stamps: Vec<i64> = (0..1000).map(|i| i * 10).collect();
        let mut hint = 0;
        for t in (0..10_000).step_by(7) {
            hint = partition_point_near(&stamps, hint, |&s| s <= t);
            assert_eq!(hint, stamps.partition_point(|&s| s <= t), "t = {t}");
        }
    }
}
