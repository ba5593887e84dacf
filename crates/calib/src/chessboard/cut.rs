//! Whether a grid is a whole board or may go on beyond the image: the next corner outwards
//! from each corner on the grid's edge, and whether the grid line out to it visibly ends in
//! the board's frame.

use super::candidates::{DETECTION_MARGIN_PX, SQUARE_SAMPLE_FRACTION};
use super::float_image::FloatImage;
use super::grid::{Grid, MIN_SPACING_PX};

/// Where the next corner outwards lies inside the image but too near its border for a corner
/// there to have been found, and at least this far inside, px, its place is looked at (is
/// the edge gone just past it?); nearer still, or outside, only the way out to it is.
const NEAR_MARGIN_PX: f64 = 2.0;
/// Just past the next corner's place, the contrast across the line is taken between
/// samples this far to either side of it, px: close enough for the junction a going-on
/// board would have there to dim the edge only briefly.
const NEAR_ACROSS_PX: f64 = 2.0;
/// ...and must stay low over at least this length, px, up to the border: longer than the
/// dip a junction there leaves when its place is predicted a pixel or two short.
const NEAR_RUN_PX: f64 = 2.5;
/// An edge has ended where the contrast across it is below this fraction of the same grid
/// line's contrast one step inwards...
const ENDED_CONTRAST: f32 = 0.3;
/// ...over this length, px (longer than a dip of noise or of JPEG's blocks).
const ENDED_RUN_PX: f64 = 3.0;
/// The next corner's predicted place is good to this fraction of a step (lens distortion
/// bends the line it is extrapolated along).
const NEXT_CORNER_SLACK: f64 = 0.1;

impl Grid {
    /// Whether the board could go on beyond the image: the next corner outwards from a
    /// corner on the grid's edge (one grid step on) lies outside the image or too near its
    /// border for a corner there to have been found ([`LineOut::next_findable`]), and the
    /// grid line out to it does not
    /// visibly end (in the board's frame) before the image does, nor — where that place is
    /// inside — just past it. Where the next corner's place lies well inside, growing
    /// stopped because the squares' pattern ends there: the grid is the whole board.
    pub(super) fn is_cut(&self, smooth: &FloatImage) -> bool {
        let (width, height) = (smooth.width, smooth.height);
        let inside_by = |p: [f64; 2]| {
            p[0].min(p[1])
                .min(width as f64 - 1.0 - p[0])
                .min(height as f64 - 1.0 - p[1])
        };
        let at = |i: i32, j: i32| self.cells.get(&(i, j)).copied();
        let (c, r) = (self.size.cols as i32, self.size.rows as i32);
        let next = |edge: [f64; 2], di: i32, dj: i32, (i, j): (i32, i32)| {
            let inner = at(i + di, j + dj)?;
            let side = at(i + dj, j + di).or_else(|| at(i - dj, j - di));
            Some(LineOut {
                inner,
                edge,
                next: next_on_line(edge, inner, at(i + 2 * di, j + 2 * dj)),
                side: side.map(|n| [n[0] - edge[0], n[1] - edge[1]]),
            })
        };
        self.cells.iter().any(|(&(i, j), &p)| {
            let beyond = [
                (i == 0).then(|| next(p, 1, 0, (i, j))),
                (i == c - 1).then(|| next(p, -1, 0, (i, j))),
                (j == 0).then(|| next(p, 0, 1, (i, j))),
                (j == r - 1).then(|| next(p, 0, -1, (i, j))),
            ];
            beyond.into_iter().flatten().flatten().any(|line| {
                let inside = inside_by(line.next);
                let ended = || {
                    line.visibly_ends(smooth)
                        || (inside >= NEAR_MARGIN_PX && line.ends_past_next(smooth))
                };
                !line.next_findable(inside_by) && !ended()
            })
        })
    }
}

/// A grid line from a corner on the grid's edge outwards, towards the next corner's place.
struct LineOut {
    /// The corner one step inwards on the line.
    inner: [f64; 2],
    /// The corner on the grid's edge.
    edge: [f64; 2],
    /// Where the next corner would be if the board went on.
    next: [f64; 2],
    /// The step from `edge` to its neighbour along the other grid line, if it has one.
    side: Option<[f64; 2]>,
}

impl LineOut {
    /// Whether the line stops being an edge between two squares before the image ends: the
    /// outer squares' sides end where the board's frame begins, and a board going on beyond
    /// the image would keep an edge there (every side of a square continues as another's).
    /// The edge counts as ended when the contrast across it falls below [`ENDED_CONTRAST`] of
    /// the contrast across the line between `inner` and `edge`, and stays there for
    /// [`ENDED_RUN_PX`], on the way from the middle of the outer squares' side to the image's
    /// border — and short of the next corner's place, where a going-on board's X-junction
    /// would dim the edge too.
    ///
    /// The reference is taken inwards because the outer squares need not be whole: boards
    /// are printed with narrower outer squares, so half a step out can already be the frame,
    /// and blurred, the frame's far side (the background) narrows the low run from both ends.
    fn visibly_ends(&self, smooth: &FloatImage) -> bool {
        let length = self.length();
        let Some(across) = self.contrast_across(smooth, 0.25 * length) else {
            return false;
        };
        let (p, dir) = (self.edge, across.dir);
        let mut low_run = 0.0;
        let mut s = 0.5 * length;
        while s <= self.reach(length) {
            let Some(c) = across.at([p[0] + s * dir[0], p[1] + s * dir[1]]) else {
                break;
            };
            if c < ENDED_CONTRAST * across.reference {
                low_run += 0.5;
                if low_run >= ENDED_RUN_PX {
                    return true;
                }
            } else {
                low_run = 0.0;
            }
            s += 0.5;
        }
        false
    }

    /// How far out along the line (of `length` to the next corner's place) the edge is
    /// followed, px: short of where the samples across it, a quarter step to either side,
    /// would meet the other grid line through the next corner (on a skewed grid they meet it
    /// before the corner, by a quarter step times the cotangent of the lines' angle), less
    /// [`NEXT_CORNER_SLACK`] of a step for the error of its predicted place.
    fn reach(&self, length: f64) -> f64 {
        length * (1.0 - 0.25 * self.skew() - NEXT_CORNER_SLACK)
    }

    /// Whether the edge is gone just past the next corner's place (inside the image, too
    /// near its border for a corner there to be found): a whole board's outer squares end
    /// there in its frame, whereas a going-on board's line runs on between the next squares.
    /// The contrast across the line between samples [`NEAR_ACROSS_PX`] to either side, from
    /// where a junction there would have dimmed it to the border (at least
    /// [`NEAR_RUN_PX`]), stays below [`ENDED_CONTRAST`] of the same contrast between `inner`
    /// and `edge`.
    fn ends_past_next(&self, smooth: &FloatImage) -> bool {
        let Some(across) = self.contrast_across(smooth, NEAR_ACROSS_PX) else {
            return false;
        };
        let (q, dir) = (self.next, across.dir);
        let mut t = NEAR_ACROSS_PX * self.skew() + 1.0;
        let mut low = 0.0;
        while let Some(c) = across.at([q[0] + t * dir[0], q[1] + t * dir[1]]) {
            if c >= ENDED_CONTRAST * across.reference {
                return false;
            }
            low += 0.5;
            t += 0.5;
        }
        low >= NEAR_RUN_PX
    }

    /// Whether a corner at the next corner's place would have been found, `inside_by` giving
    /// a point's distance inside the image: candidates are looked for
    /// [`DETECTION_MARGIN_PX`] inside the border, and a corner joins the grid only where the
    /// four squares around it, sampled [`SQUARE_SAMPLE_FRACTION`] of the grid's steps out
    /// along both diagonals, are inside. Where it would have been, growing stopped because
    /// the board's pattern ends there.
    fn next_findable(&self, inside_by: impl Fn([f64; 2]) -> f64) -> bool {
        let q = self.next;
        let du = [q[0] - self.edge[0], q[1] - self.edge[1]];
        let dv = self.side.unwrap_or([-du[1], du[0]]);
        let margin = DETECTION_MARGIN_PX as f64 + 1.0;
        inside_by(q) >= margin
            && [(1.0, 1.0), (1.0, -1.0), (-1.0, 1.0), (-1.0, -1.0)]
                .iter()
                .all(|&(su, sv)| {
                    let f = SQUARE_SAMPLE_FRACTION;
                    inside_by([
                        q[0] + f * (su * du[0] + sv * dv[0]),
                        q[1] + f * (su * du[1] + sv * dv[1]),
                    ]) >= 1.0
                })
    }

    /// The distance from `edge` to the next corner's place, px.
    fn length(&self) -> f64 {
        (self.next[0] - self.edge[0]).hypot(self.next[1] - self.edge[1])
    }

    /// The contrast across the line, between samples `offset` px to either side of it, with
    /// its value at the middle of the line between `inner` and `edge` (between two of the
    /// board's squares) as the reference; `None` for a step under [`MIN_SPACING_PX`] or a
    /// reference outside the image.
    fn contrast_across<'a>(&self, smooth: &'a FloatImage, offset: f64) -> Option<Across<'a>> {
        let length = self.length();
        if length < MIN_SPACING_PX {
            return None;
        }
        let dir = [
            (self.next[0] - self.edge[0]) / length,
            (self.next[1] - self.edge[1]) / length,
        ];
        let mut across = Across {
            smooth,
            dir,
            offset: [-dir[1] * offset, dir[0] * offset],
            reference: 0.0,
        };
        across.reference = across.at([
            0.5 * (self.inner[0] + self.edge[0]),
            0.5 * (self.inner[1] + self.edge[1]),
        ])?;
        Some(across)
    }

    /// The cotangent of the angle between this line and the other grid line through `edge`
    /// (0 where that line is unknown): how far along this line, per pixel across it, the
    /// other grid line through the next corner reaches.
    fn skew(&self) -> f64 {
        let step = [self.next[0] - self.edge[0], self.next[1] - self.edge[1]];
        self.side.map_or(0.0, |side| {
            let dot = (step[0] * side[0] + step[1] * side[1]).abs();
            let cross = (step[0] * side[1] - step[1] * side[0]).abs();
            if cross > 0.0 {
                dot / cross
            } else {
                f64::INFINITY
            }
        })
    }
}

/// The contrast across a line at its points: between samples a fixed offset to either side.
struct Across<'a> {
    smooth: &'a FloatImage,
    /// The line's unit direction outwards.
    dir: [f64; 2],
    /// From a point on the line to the sample on one side.
    offset: [f64; 2],
    /// The contrast between two of the board's squares, inwards on the line.
    reference: f32,
}

impl Across<'_> {
    /// The contrast across the line at `c`; `None` where a sample leaves the image.
    fn at(&self, c: [f64; 2]) -> Option<f32> {
        let o = self.offset;
        let a = self.smooth.sample_at([c[0] + o[0], c[1] + o[1]])?;
        let b = self.smooth.sample_at([c[0] - o[0], c[1] - o[1]])?;
        Some((a - b).abs())
    }
}

/// The next corner on the grid line through `edge`, `inner` and `second` (the corners one
/// and two steps inwards), beyond `edge`: where the perspective that shrinks or grows the
/// squares along the line puts it (the cross-ratio of four equally spaced board points is
/// 4/3), or one step on when only `inner` is known.
fn next_on_line(edge: [f64; 2], inner: [f64; 2], second: Option<[f64; 2]>) -> [f64; 2] {
    let step = [edge[0] - inner[0], edge[1] - inner[1]];
    let linear = [edge[0] + step[0], edge[1] + step[1]];
    let Some(second) = second else {
        return linear;
    };
    // Positions along the line from `edge`, inwards positive: 0, t1, t2; the next one
    // outwards t solves (t − t1)(0 − t2) / ((t − t2)(0 − t1)) = 4/3.
    let length = step[0].hypot(step[1]);
    if length == 0.0 {
        return linear;
    }
    let dir = [-step[0] / length, -step[1] / length];
    let t1 = length;
    let t2 = (second[0] - edge[0]) * dir[0] + (second[1] - edge[1]) * dir[1];
    let (a, b) = (-t2, -t1);
    let denominator = 3.0 * a - 4.0 * b;
    let t = (3.0 * a * t1 - 4.0 * b * t2) / denominator;
    if !t.is_finite() || t >= 0.0 {
        return linear;
    }
    [edge[0] + t * dir[0], edge[1] + t * dir[1]]
}
