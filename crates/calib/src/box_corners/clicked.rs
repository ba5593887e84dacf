//! Clicked corners to correspondences, in two rounds.
//!
//! Each clicked pixel's sight line through the calibration at hand (often the nominal one,
//! a degree or so off) seeds a corner in the sweeps ([`extract_corner_verified`]). A degree is
//! 10 px: where two boxes' corners line up in the image within that, the gate lets the wrong
//! one through (seen on the default scene: a corner 0.4 m behind the clicked one, 14–19 px
//! away in the image). So the pose solved from the first round's corners (PnP, whose RANSAC
//! drops those) draws every sight line again, now within a pixel or two of its corner, and
//! the corners are looked for once more with a gate a third as wide.

use super::extract_corner_verified;
use super::{CornerError, CornerOptions, CornerSeed, ExtractedCorner, SweepReturns};
use crate::pairs::Correspondence;
use crate::pnp::{PnpOptions, solve_pnp};
use scanrig_core::geometry::RigCamera;

/// The second round's gate: off the re-drawn sight line by at most this angle and distance.
pub const RESEEDED_SEED_ANGLE_DEG: f64 = 0.5;
pub const RESEEDED_SEED_DISTANCE_M: f64 = 0.06;
/// PnP's RANSAC inlier threshold for extracted corners, px: they are better than OpenCV's
/// 8 px default allows for, and a corner of another box on the same sight line can be within
/// 8 px of a slightly bent pose.
pub const EXTRACTED_CORNER_INLIER_PX: f64 = 4.0;
/// Two clicks whose corners are nearer than this are one corner clicked twice, m.
const SAME_CORNER_M: f64 = 0.02;

/// What became of one click.
#[derive(Debug, Clone, PartialEq)]
pub enum ClickOutcome {
    Found(ExtractedCorner),
    /// The same 3D corner as the earlier click with this index.
    Duplicate {
        of: usize,
    },
    /// The pixel is outside the lens model's range.
    OutsideLens,
    Missed(CornerError),
}

/// The corners of a list of clicks.
#[derive(Debug, Clone, PartialEq)]
pub struct ClickedCorners {
    /// One per click, in order.
    pub outcomes: Vec<ClickOutcome>,
    /// Whether the second round ran, seeded through the first round's pose.
    pub reseeded: bool,
}

impl ClickedCorners {
    /// The found corners with their clicked pixels.
    pub fn pairs(&self, pixels: &[[f64; 2]]) -> Vec<Correspondence> {
        self.outcomes
            .iter()
            .zip(pixels)
            .filter_map(|(outcome, &pixel)| match outcome {
                ClickOutcome::Found(corner) => Some(Correspondence {
                    point_m: corner.position_m,
                    pixel,
                }),
                _ => None,
            })
            .collect()
    }
}

/// The corners clicked at `pixels` (raw-image), seeded through `camera`, then again through
/// the pose `pnp` solves from them (see the module docs). The second round runs only if the
/// first gives a pose.
pub fn find_clicked_corners(
    returns: &SweepReturns,
    pixels: &[[f64; 2]],
    camera: &RigCamera,
    options: &CornerOptions,
    pnp: &PnpOptions,
) -> ClickedCorners {
    let first = find_round(returns, pixels, camera, options);
    let pairs = first.pairs(pixels);
    let Ok(pose) = solve_pnp(&pairs, &camera.model, pnp) else {
        return first;
    };
    let reseeded_camera = RigCamera {
        model: camera.model,
        camera_from_rig: pose.camera_from_rig,
    };
    let tight = CornerOptions {
        max_seed_angle_deg: RESEEDED_SEED_ANGLE_DEG.min(options.max_seed_angle_deg),
        max_seed_distance_m: RESEEDED_SEED_DISTANCE_M.min(options.max_seed_distance_m),
        ..*options
    };
    ClickedCorners {
        reseeded: true,
        ..find_round(returns, pixels, &reseeded_camera, &tight)
    }
}

/// One round: every click's corner through `camera`.
fn find_round(
    returns: &SweepReturns,
    pixels: &[[f64; 2]],
    camera: &RigCamera,
    options: &CornerOptions,
) -> ClickedCorners {
    let mut outcomes: Vec<ClickOutcome> = Vec::with_capacity(pixels.len());
    for &pixel in pixels {
        let outcome = match CornerSeed::from_pixel(camera, pixel) {
            None => ClickOutcome::OutsideLens,
            Some(seed) => match extract_corner_verified(returns, &seed, options) {
                Err(e) => ClickOutcome::Missed(e),
                Ok(corner) => outcomes
                    .iter()
                    .position(|o| {
                        matches!(o, ClickOutcome::Found(c) if distance_m(c, &corner) < SAME_CORNER_M)
                    })
                    .map_or(ClickOutcome::Found(corner), |of| ClickOutcome::Duplicate { of }),
            },
        };
        outcomes.push(outcome);
    }
    ClickedCorners {
        outcomes,
        reseeded: false,
    }
}

fn distance_m(a: &ExtractedCorner, b: &ExtractedCorner) -> f64 {
    (0..3)
        .map(|k| (a.position_m[k] - b.position_m[k]).powi(2))
        .sum::<f64>()
        .sqrt()
}
