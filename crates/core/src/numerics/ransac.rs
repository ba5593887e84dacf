//! The hypothesise-and-score loop of RANSAC and MSAC: draw a minimal sample, make a model of
//! it, score the model on the data, keep the best.
//!
//! The score is a cost, lower being better: MSAC's sum of truncated squared errors, or
//! RANSAC's inlier count negated. The callers decide what a sample and a model are (three
//! points and a plane, six pairs and a pose) and how a degenerate sample is refused.

use super::rng::SplitMix64;

/// Of `iterations` hypotheses drawn by `draw` (`None`: a degenerate sample, skipped), the one
/// of least `cost`, with its cost; among equals the first drawn. `None` if every sample was
/// degenerate.
pub fn cheapest<H>(
    rng: &mut SplitMix64,
    iterations: usize,
    mut draw: impl FnMut(&mut SplitMix64) -> Option<H>,
    mut cost: impl FnMut(&H) -> f64,
) -> Option<(f64, H)> {
    let mut best: Option<(f64, H)> = None;
    for _ in 0..iterations {
        let Some(hypothesis) = draw(rng) else {
            continue;
        };
        let c = cost(&hypothesis);
        if best.as_ref().is_none_or(|(b, _)| c < *b) {
            best = Some((c, hypothesis));
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keeps_the_first_of_the_cheapest_and_skips_degenerate_samples() {
        let mut rng = SplitMix64::new(3);
        let mut drawn = 0;
        let best = cheapest(
            &mut rng,
            50,
            |rng| {
                drawn += 1;
                let x = rng.below(10);
                (x != 0).then_some((x, drawn))
            },
            |&(x, _)| x as f64,
        );
        let (cost, (x, at)) = best.expect("some sample is not degenerate");
        assert_eq!((cost, x), (1.0, 1));
        let mut replay = SplitMix64::new(3);
        let first_one = (1..=50).find(|_| replay.below(10) == 1).expect("drawn");
        assert_eq!(at, first_one);
        assert!(cheapest(&mut rng, 5, |_| None::<u8>, |_| 0.0).is_none());
    }
}
