//! The hypothesise-and-score loop of RANSAC and MSAC: draw a minimal sample, make a model of
//! it, score the model on the data, keep the best — a fixed number of times ([`cheapest`]),
//! or adaptively with a local optimisation of each new best ([`search`]).
//!
//! The score is a cost, lower being better: MSAC's sum of truncated squared errors, or
//! RANSAC's inlier count negated. The callers decide what a sample and a model are (three
//! points and a plane, six pairs and a pose) and how a degenerate sample is refused.

use super::rng::SplitMix64;

/// A hypothesis with its score.
#[derive(Debug, Clone, PartialEq)]
pub struct Scored<H> {
    /// Lower is better.
    pub cost: f64,
    /// Data it explains (for [`Draws::Adaptive`]; 0 where unused).
    pub inliers: usize,
    pub hypothesis: H,
}

/// Of `iterations` hypotheses drawn by `draw` (`None`: a degenerate sample, skipped), the one
/// of least `cost`, with its cost; among equals the first drawn. `None` if every sample was
/// degenerate.
pub fn cheapest<H>(
    rng: &mut SplitMix64,
    iterations: usize,
    mut draw: impl FnMut(&mut SplitMix64) -> Option<H>,
    mut cost: impl FnMut(&H) -> f64,
) -> Option<(f64, H)> {
    let scored = |rng: &mut SplitMix64| {
        draw(rng).map(|hypothesis| Scored {
            cost: cost(&hypothesis),
            inliers: 0,
            hypothesis,
        })
    };
    search(rng, Draws::Fixed(iterations), scored, |_| None).map(|s| (s.cost, s.hypothesis))
}

/// How many hypotheses [`search`] draws.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Draws {
    /// This many.
    Fixed(usize),
    /// As many as make it `confidence` likely that one sample of `sample_size` of the
    /// `data` was all inliers, the inlier ratio taken from the best hypothesis so far: at
    /// least `min`, at most `max`.
    Adaptive {
        max: usize,
        min: usize,
        confidence: f64,
        sample_size: usize,
        data: usize,
    },
}

impl Draws {
    /// The draws needed at `iteration`, `needed` so far, with the best explaining `inliers`.
    fn needed(self, needed: usize, iteration: usize, inliers: usize) -> usize {
        let Draws::Adaptive {
            min,
            confidence,
            sample_size,
            data,
            ..
        } = self
        else {
            return needed;
        };
        let all_inlier = (inliers as f64 / data as f64).powi(sample_size as i32);
        if all_inlier >= 1.0 - 1e-12 {
            needed.min(iteration.max(min))
        } else if all_inlier > 0.0 {
            let k = (1.0 - confidence).ln() / (1.0 - all_inlier).ln();
            needed.min((k.ceil() as usize).max(min))
        } else {
            needed
        }
    }
}

/// The search loop: hypotheses drawn and scored by `draw` (`None`: a degenerate sample,
/// skipped) for as many draws as `draws` says; each new best (least cost, the first of
/// equals) offered to `improve` (local optimisation, e.g. a refit on its inliers), whose
/// result replaces it when cheaper. `None` if every sample was degenerate.
pub fn search<H>(
    rng: &mut SplitMix64,
    draws: Draws,
    mut draw: impl FnMut(&mut SplitMix64) -> Option<Scored<H>>,
    mut improve: impl FnMut(&Scored<H>) -> Option<Scored<H>>,
) -> Option<Scored<H>> {
    let mut best: Option<Scored<H>> = None;
    let mut needed = match draws {
        Draws::Fixed(n) => n,
        Draws::Adaptive { max, .. } => max.max(1),
    };
    let mut iteration = 0;
    while iteration < needed {
        iteration += 1;
        let Some(candidate) = draw(rng) else {
            continue;
        };
        if !best.as_ref().is_none_or(|b| candidate.cost < b.cost) {
            continue;
        }
        let new_best = match improve(&candidate) {
            Some(better) if better.cost < candidate.cost => better,
            _ => candidate,
        };
        needed = draws.needed(needed, iteration, new_best.inliers);
        best = Some(new_best);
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

    #[test]
    fn an_all_inlier_hypothesis_ends_the_adaptive_search_at_its_minimum() {
        let draws = Draws::Adaptive {
            max: 100,
            min: 7,
            confidence: 0.99,
            sample_size: 3,
            data: 10,
        };
        let mut drawn = 0;
        let best = search(
            &mut SplitMix64::new(1),
            draws,
            |_| {
                drawn += 1;
                Some(Scored {
                    cost: 10.0 - f64::from(drawn),
                    inliers: 10,
                    hypothesis: drawn,
                })
            },
            |s| {
                Some(Scored {
                    cost: s.cost - 0.5,
                    ..s.clone()
                })
            },
        )
        .expect("drawn");
        assert_eq!(drawn, 7);
        assert_eq!((best.hypothesis, best.cost), (7, 2.5));
    }
}
