//! Corner candidates: saddle points of the smoothed image whose surroundings alternate dark
//! and light four times (X-junctions), with the directions of their two lines; and the test
//! that a candidate sits where a grid puts a checkerboard corner (four squares of the right
//! colours around it).

use super::float_image::FloatImage;

/// Smoothing of the saddle response, px.
pub(super) const RESPONSE_SIGMA_PX: f32 = 1.5;
/// Radius of the checker test's circle, px: inside the four squares of the smallest boards
/// worth calibrating on (≈ 8 px squares).
const RING_RADIUS_PX: f32 = 3.5;
/// Candidates are looked for this far inside the image's border, px: the checker test's
/// circle and the response's neighbourhood.
pub(super) const DETECTION_MARGIN_PX: usize = RING_RADIUS_PX as usize + 3;
/// Samples on that circle.
const RING_SAMPLES: usize = 32;
/// Minimum dark/light difference on the circle and between a corner's squares, grey levels.
const MIN_CONTRAST: f32 = 20.0;
/// The lighter of a corner's two dark squares must stay this fraction of the contrast below
/// the darker of its two light squares.
const SQUARE_SEPARATION: f32 = 0.4;

/// Where a corner's four squares are sampled: this fraction of the grid steps along each,
/// short of the squares' centres (½) because a foreshortened board's squares shrink from
/// one row to the next.
pub(super) const SQUARE_SAMPLE_FRACTION: f64 = 0.3;

/// A corner candidate: position, saddle strength and the two grid-line directions.
#[derive(Debug, Clone, Copy)]
pub(super) struct Candidate {
    pub p: [f64; 2],
    pub strength: f32,
    /// Unit directions of the two lines crossing at the corner.
    pub lines: [[f64; 2]; 2],
}

/// Saddle-response maxima that pass the checker test, strongest first.
pub(super) fn candidates(smooth: &FloatImage) -> Vec<Candidate> {
    let (w, h) = (smooth.width, smooth.height);
    let mut response = vec![0.0f32; w * h];
    let margin = 2;
    for y in margin..h.saturating_sub(margin) {
        for x in margin..w.saturating_sub(margin) {
            let c = smooth.at(x, y);
            let ixx = smooth.at(x + 1, y) - 2.0 * c + smooth.at(x - 1, y);
            let iyy = smooth.at(x, y + 1) - 2.0 * c + smooth.at(x, y - 1);
            let ixy = 0.25
                * (smooth.at(x + 1, y + 1) - smooth.at(x + 1, y - 1) - smooth.at(x - 1, y + 1)
                    + smooth.at(x - 1, y - 1));
            response[y * w + x] = ixy * ixy - ixx * iyy;
        }
    }
    let max = response.iter().copied().fold(0.0f32, f32::max);
    // An ideal X-corner of contrast C smoothed by σ has Ixy = C/(πσ²): keep those of at least
    // a quarter of MIN_CONTRAST's, and at least 1 % of the strongest.
    let floor = {
        let ixy = MIN_CONTRAST / (std::f32::consts::PI * RESPONSE_SIGMA_PX * RESPONSE_SIGMA_PX);
        (0.25 * ixy * ixy).max(0.01 * max)
    };
    let ring = DETECTION_MARGIN_PX;
    let mut found = Vec::new();
    for y in ring..h.saturating_sub(ring) {
        for x in ring..w.saturating_sub(ring) {
            let r = response[y * w + x];
            if r <= floor {
                continue;
            }
            let is_max = (y - 2..=y + 2).all(|yy| {
                (x - 2..=x + 2).all(|xx| {
                    let o = response[yy * w + xx];
                    o < r || (o == r && (yy, xx) >= (y, x))
                })
            });
            if !is_max {
                continue;
            }
            // Sub-pixel peak of the response (parabola per axis) for the ring's centre.
            let fit = |a: f32, b: f32, c: f32| {
                let d = a - 2.0 * b + c;
                if d < 0.0 {
                    (0.5 * (a - c) / d).clamp(-0.5, 0.5)
                } else {
                    0.0
                }
            };
            let dx = fit(response[y * w + x - 1], r, response[y * w + x + 1]);
            let dy = fit(response[(y - 1) * w + x], r, response[(y + 1) * w + x]);
            let p = [f64::from(x as f32 + dx), f64::from(y as f32 + dy)];
            if let Some(lines) = checker_test(smooth, p) {
                found.push(Candidate {
                    p,
                    strength: r,
                    lines,
                });
            }
        }
    }
    found.sort_by(|a, b| b.strength.total_cmp(&a.strength));
    found
}

/// The two line directions at `p` if the circle around it alternates dark/light 4 times.
fn checker_test(smooth: &FloatImage, p: [f64; 2]) -> Option<[[f64; 2]; 2]> {
    let mut values = [0.0f32; RING_SAMPLES];
    for (k, v) in values.iter_mut().enumerate() {
        let a = k as f32 * std::f32::consts::TAU / RING_SAMPLES as f32;
        *v = smooth.sample(
            p[0] as f32 + RING_RADIUS_PX * a.cos(),
            p[1] as f32 + RING_RADIUS_PX * a.sin(),
        )?;
    }
    let (lo, hi) = values
        .iter()
        .fold((f32::MAX, f32::MIN), |(lo, hi), &v| (lo.min(v), hi.max(v)));
    if hi - lo < MIN_CONTRAST {
        return None;
    }
    let mid = 0.5 * (lo + hi);
    let band = 0.15 * (hi - lo);
    // States with hysteresis: +1 light, −1 dark, starting from the first decided sample.
    let start = values.iter().position(|v| (v - mid).abs() > band)?;
    let mut state = if values[start] > mid { 1 } else { -1 };
    let mut crossings = Vec::new();
    for step in 1..=RING_SAMPLES {
        let k = (start + step) % RING_SAMPLES;
        let v = values[k];
        let next = if v > mid + band {
            1
        } else if v < mid - band {
            -1
        } else {
            state
        };
        if next != state {
            // Crossing between the previous sample and this one, at the mid level.
            let prev = values[(k + RING_SAMPLES - 1) % RING_SAMPLES];
            let frac = if (v - prev).abs() > 1e-6 {
                ((mid - prev) / (v - prev)).clamp(0.0, 1.0)
            } else {
                0.5
            };
            let index = (k + RING_SAMPLES - 1) % RING_SAMPLES;
            crossings.push((index as f32 + frac) * std::f32::consts::TAU / RING_SAMPLES as f32);
            state = next;
        }
    }
    if crossings.len() != 4 {
        return None;
    }
    crossings.sort_by(f32::total_cmp);
    // Crossings 0 and 2 lie on one line, 1 and 3 on the other.
    let line = |a: f32, b: f32| {
        // Average direction of a and b − π (both point along the line, opposite ways).
        let (x, y) = (f64::from(a.cos() - b.cos()), f64::from(a.sin() - b.sin()));
        let n = x.hypot(y);
        (n > 1e-6).then(|| [x / n, y / n])
    };
    let l0 = line(crossings[0], crossings[2])?;
    let l1 = line(crossings[1], crossings[3])?;
    // Nearly parallel lines are no corner.
    if (l0[0] * l1[1] - l0[1] * l1[0]).abs() < 0.25 {
        return None;
    }
    Some([l0, l1])
}

/// The colour parity of a checkerboard corner at `p` whose grid steps are `du` (to the next
/// column) and `dv` (to the next row): `Some(true)` when the squares towards `+du+dv` and
/// `−du−dv` are the light pair, `Some(false)` when they are the dark pair, `None` when the
/// four squares around `p` are not two dark and two light diagonally opposite (a junction
/// on a board's frame, clutter, a point off the board).
pub(super) fn square_parity(
    smooth: &FloatImage,
    p: [f64; 2],
    du: [f64; 2],
    dv: [f64; 2],
) -> Option<bool> {
    let centre = |su: f64, sv: f64| {
        smooth.sample_at([
            p[0] + SQUARE_SAMPLE_FRACTION * (su * du[0] + sv * dv[0]),
            p[1] + SQUARE_SAMPLE_FRACTION * (su * du[1] + sv * dv[1]),
        ])
    };
    let diagonal = [centre(1.0, 1.0)?, centre(-1.0, -1.0)?];
    let anti = [centre(1.0, -1.0)?, centre(-1.0, 1.0)?];
    let mean = |pair: [f32; 2]| 0.5 * (pair[0] + pair[1]);
    let (diagonal_light, light, dark) = if mean(diagonal) > mean(anti) {
        (true, diagonal, anti)
    } else {
        (false, anti, diagonal)
    };
    let contrast = mean(light) - mean(dark);
    let gap = light[0].min(light[1]) - dark[0].max(dark[1]);
    (contrast >= MIN_CONTRAST && gap >= SQUARE_SEPARATION * contrast).then_some(diagonal_light)
}

/// Whether one of the candidate's lines runs along `step` within about 25°.
pub(super) fn has_line_along(candidate: &Candidate, step: [f64; 2]) -> bool {
    let n = step[0].hypot(step[1]);
    n > 0.0
        && candidate
            .lines
            .iter()
            .any(|l| (l[0] * step[0] + l[1] * step[1]).abs() >= 0.9 * n)
}
