//! Checkerboard detection with sub-pixel corners: the whole grid of inner corners, ordered
//! the same way in every view, or nothing.
//!
//! # Why our own detector
//!
//! Measured on 20 rendered 752×480 views of the virtual rig's 8×6 board (realistic sensor
//! noise, poses 0.9–2.4 m, leaning and turned up to 45°), against the true projections of
//! the board's corners (tests/calib_intrinsics.rs renders them):
//!
//! | detector | full grids | RMS vs truth |
//! |---|---|---|
//! | calib-targets 0.15.5 (`detect_chessboard`, defaults; the crate's code through its Python wheel) | 19 / 20 | 0.184 px |
//! | OpenCV 5.1 `findChessboardCorners` + `cornerSubPix` (5×5 half-window) | 20 / 20 | 0.087 px |
//! | OpenCV 5.1 `findChessboardCornersSB` (`CALIB_CB_ACCURACY`) | 20 / 20 | 0.080 px |
//! | this module | 20 / 20 | 0.046 px (max 0.17 px) |
//!
//! calib-targets (ChESS corners from chess-corners under it) missed a grid and is 4× less
//! accurate than this module and above the 0.1 px the calibration needs, so the grid is
//! found here. (With a box hiding one board corner, OpenCV's classic detector still "finds"
//! the grid; this one rightly does not.)
//!
//! 1. **Saddle response**: the image smoothed (σ = 1.5 px); an X-junction is where the
//!    Hessian's determinant is most negative, so candidates are local maxima of
//!    `Ixy² − Ixx·Iyy`.
//! 2. **Checker test**: on a circle around each candidate the intensity must alternate
//!    dark / light exactly four times with enough contrast — edges, blobs and T-junctions
//!    fail it. The four crossings give the two grid-line directions at the corner.
//! 3. **Grid growing**: from a seed with neighbours along both lines, cells are added where
//!    the grid predicts them (parallelogram from three known neighbours, else linear
//!    extrapolation), accepting the nearest candidate within 30 % of the local spacing. A
//!    seed that does not grow into exactly COLS × ROWS is dropped and the next one tried.
//! 4. **Ordering**: row by row, COLS per row (OpenCV's layout); columns run left-to-right
//!    and rows top-to-bottom as seen in the image (a right-handed image grid), and of the
//!    two (for a square grid, four) orders that leaves, the one that starts nearest the
//!    image's top-left corner.
//! 5. **Sub-pixel refinement**: Förstner's corner estimate, as OpenCV's `cornerSubPix` —
//!    the point that every gradient in a Gaussian-weighted window is orthogonal to the
//!    line towards — iterated, with the window scaled to the local square size (large
//!    windows average the sensor noise; they stay inside the four squares at the corner).

use image::GrayImage;

/// The checkerboard's inner-corner grid, as on the command line (`COLSxROWS`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct BoardSize {
    /// Inner corners per row.
    pub cols: u32,
    /// Inner corner rows.
    pub rows: u32,
}

impl BoardSize {
    pub fn corner_count(self) -> usize {
        self.cols as usize * self.rows as usize
    }

    /// Parses `COLSxROWS` (`8x6`); both at least 2.
    pub fn parse(text: &str) -> Option<BoardSize> {
        let (c, r) = text.trim().split_once(['x', 'X'])?;
        let (cols, rows) = (c.trim().parse().ok()?, r.trim().parse().ok()?);
        (cols >= 2 && rows >= 2).then_some(BoardSize { cols, rows })
    }
}

impl std::fmt::Display for BoardSize {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}x{}", self.cols, self.rows)
    }
}

/// Smoothing of the saddle response, px.
const RESPONSE_SIGMA_PX: f32 = 1.5;
/// Radius of the checker test's circle, px: inside the four squares of the smallest boards
/// worth calibrating on (≈ 8 px squares).
const RING_RADIUS_PX: f32 = 3.5;
/// Samples on that circle.
const RING_SAMPLES: usize = 32;
/// Minimum dark/light difference on the circle, grey levels.
const MIN_CONTRAST: f32 = 20.0;
/// A grid cell accepts the nearest candidate within this fraction of the local spacing.
const GROW_TOLERANCE: f64 = 0.3;
/// Seeds tried before giving up on an image.
const MAX_SEEDS: usize = 40;
/// Förstner window half-size as a fraction of the distance to the nearest grid neighbour.
const REFINE_WINDOW_FRACTION: f64 = 0.4;
const REFINE_MIN_HALF_PX: i64 = 3;
const REFINE_MAX_HALF_PX: i64 = 9;

/// Finds the board's inner corners in `image`: `cols × rows` points (u, v) in pixels (pixel
/// centres at integers), row by row as described in the module docs; `None` unless the
/// whole grid is found exactly once.
pub fn detect_board(image: &GrayImage, board: BoardSize) -> Option<Vec<[f64; 2]>> {
    let (width, height) = (image.width() as usize, image.height() as usize);
    if width < 16 || height < 16 || board.cols < 2 || board.rows < 2 {
        return None;
    }
    let raw = FloatImage {
        width,
        height,
        data: image.as_raw().iter().map(|&v| f32::from(v)).collect(),
    };
    let smooth = raw.gaussian(RESPONSE_SIGMA_PX);
    let candidates = candidates(&smooth);
    let grid = grow_grid(&candidates, board)?;
    let ordered = order(grid, board)?;
    let gradients = Gradients {
        width,
        height,
        g: raw.gaussian(0.7).gradients(),
    };
    Some(refine(&gradients, &ordered, board))
}

/// A float image.
#[derive(Debug, Clone)]
struct FloatImage {
    width: usize,
    height: usize,
    data: Vec<f32>,
}

impl FloatImage {
    fn at(&self, x: usize, y: usize) -> f32 {
        self.data[y * self.width + x]
    }

    /// Bilinear sample; `None` outside.
    fn sample(&self, x: f32, y: f32) -> Option<f32> {
        if x.is_nan() || y.is_nan() || x < 0.0 || y < 0.0 {
            return None;
        }
        let (x0, y0) = (x.floor() as usize, y.floor() as usize);
        if x0 + 1 >= self.width || y0 + 1 >= self.height {
            return None;
        }
        let (fx, fy) = (x - x0 as f32, y - y0 as f32);
        let top = self.at(x0, y0) * (1.0 - fx) + self.at(x0 + 1, y0) * fx;
        let bottom = self.at(x0, y0 + 1) * (1.0 - fx) + self.at(x0 + 1, y0 + 1) * fx;
        Some(top * (1.0 - fy) + bottom * fy)
    }

    /// Separable Gaussian blur, borders clamped.
    fn gaussian(&self, sigma: f32) -> FloatImage {
        let radius = (3.0 * sigma).ceil() as isize;
        let kernel: Vec<f32> = (-radius..=radius)
            .map(|i| (-(i * i) as f32 / (2.0 * sigma * sigma)).exp())
            .collect();
        let total: f32 = kernel.iter().sum();
        let kernel: Vec<f32> = kernel.iter().map(|k| k / total).collect();
        let (w, h) = (self.width as isize, self.height as isize);
        // Rows padded with their end values, so both passes run the same tap-by-tap loop over
        // whole rows (which vectorises), the taps added in the same order as per pixel.
        let mut tmp = vec![0.0f32; self.data.len()];
        let mut padded = vec![0.0f32; (w + 2 * radius) as usize];
        for y in 0..h {
            let row = &self.data[(y * w) as usize..((y + 1) * w) as usize];
            for (i, p) in padded.iter_mut().enumerate() {
                *p = row[(i as isize - radius).clamp(0, w - 1) as usize];
            }
            let dst = &mut tmp[(y * w) as usize..((y + 1) * w) as usize];
            for (k, &kv) in kernel.iter().enumerate() {
                add_scaled(dst, &padded[k..], kv);
            }
        }
        let mut out = vec![0.0f32; self.data.len()];
        for y in 0..h {
            for (k, &kv) in kernel.iter().enumerate() {
                let yi = (y + k as isize - radius).clamp(0, h - 1);
                let src = &tmp[(yi * w) as usize..((yi + 1) * w) as usize];
                add_scaled(&mut out[(y * w) as usize..((y + 1) * w) as usize], src, kv);
            }
        }
        FloatImage {
            width: self.width,
            height: self.height,
            data: out,
        }
    }

    /// Central-difference gradients (gx, gy); zero on the border.
    fn gradients(&self) -> Vec<[f32; 2]> {
        let (w, h) = (self.width, self.height);
        let mut g = vec![[0.0f32; 2]; w * h];
        for y in 1..h.saturating_sub(1) {
            for x in 1..w - 1 {
                g[y * w + x] = [
                    0.5 * (self.at(x + 1, y) - self.at(x - 1, y)),
                    0.5 * (self.at(x, y + 1) - self.at(x, y - 1)),
                ];
            }
        }
        g
    }
}

/// `dst += weight · src` over `dst`'s length: one tap of a blur over a whole row, in a loop
/// that vectorises.
fn add_scaled(dst: &mut [f32], src: &[f32], weight: f32) {
    for (d, s) in dst.iter_mut().zip(src) {
        *d += weight * s;
    }
}

/// A corner candidate: position, saddle strength and the two grid-line directions.
#[derive(Debug, Clone, Copy)]
struct Candidate {
    p: [f64; 2],
    strength: f32,
    /// Unit directions of the two lines crossing at the corner.
    lines: [[f64; 2]; 2],
}

/// Saddle-response maxima that pass the checker test, strongest first.
fn candidates(smooth: &FloatImage) -> Vec<Candidate> {
    let (w, h) = (smooth.width, smooth.height);
    let mut response = vec![0.0f32; w * h];
    let margin = 2;
    for y in margin..h - margin {
        for x in margin..w - margin {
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
    let ring = RING_RADIUS_PX.ceil() as usize + 2;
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

/// Grid cells (i, j) → candidate index.
type Grid = std::collections::BTreeMap<(i32, i32), usize>;

/// Grows a grid from successive seeds until one becomes exactly the board.
fn grow_grid(candidates: &[Candidate], board: BoardSize) -> Option<Vec<Vec<[f64; 2]>>> {
    for seed in 0..candidates.len().min(MAX_SEEDS) {
        let Some(grid) = grow_from(candidates, seed) else {
            continue;
        };
        let (i0, i1, j0, j1) = grid.keys().fold(
            (i32::MAX, i32::MIN, i32::MAX, i32::MIN),
            |(a, b, c, d), &(i, j)| (a.min(i), b.max(i), c.min(j), d.max(j)),
        );
        let (w, h) = ((i1 - i0 + 1) as u32, (j1 - j0 + 1) as u32);
        let fits = (w, h) == (board.cols, board.rows) || (w, h) == (board.rows, board.cols);
        if !fits || grid.len() != board.corner_count() {
            continue;
        }
        // rows[j][i]
        let rows: Vec<Vec<[f64; 2]>> = (j0..=j1)
            .map(|j| {
                (i0..=i1)
                    .filter_map(|i| grid.get(&(i, j)).map(|&k| candidates[k].p))
                    .collect()
            })
            .collect();
        return Some(rows);
    }
    None
}

/// The grid grown from candidate `seed`; `None` if the seed has no neighbours on both lines.
fn grow_from(candidates: &[Candidate], seed: usize) -> Option<Grid> {
    let s = candidates[seed];
    let neighbour = |from: [f64; 2], dir: [f64; 2], used: &[bool]| -> Option<usize> {
        let mut best: Option<(usize, f64)> = None;
        for (k, c) in candidates.iter().enumerate() {
            if used[k] {
                continue;
            }
            let d = [c.p[0] - from[0], c.p[1] - from[1]];
            let dist = d[0].hypot(d[1]);
            if dist < 4.0 {
                continue;
            }
            let cos = (d[0] * dir[0] + d[1] * dir[1]) / dist;
            if cos < 0.9 {
                continue;
            }
            if best.is_none_or(|(_, b)| dist < b) {
                best = Some((k, dist));
            }
        }
        best.map(|(k, _)| k)
    };
    let mut used = vec![false; candidates.len()];
    used[seed] = true;
    let mut grid = Grid::new();
    grid.insert((0, 0), seed);
    let [a, b] = s.lines;
    for (cell, dir) in [
        ((1, 0), a),
        ((-1, 0), [-a[0], -a[1]]),
        ((0, 1), b),
        ((0, -1), [-b[0], -b[1]]),
    ] {
        if let Some(k) = neighbour(s.p, dir, &used) {
            used[k] = true;
            grid.insert(cell, k);
        }
    }
    if !(grid.contains_key(&(1, 0)) || grid.contains_key(&(-1, 0)))
        || !(grid.contains_key(&(0, 1)) || grid.contains_key(&(0, -1)))
    {
        return None;
    }
    loop {
        let mut added = false;
        let frontier: Vec<(i32, i32)> = grid
            .keys()
            .flat_map(|&(i, j)| [(i + 1, j), (i - 1, j), (i, j + 1), (i, j - 1)])
            .filter(|c| !grid.contains_key(c))
            .collect::<std::collections::BTreeSet<_>>()
            .into_iter()
            .collect();
        for cell in frontier {
            if grid.contains_key(&cell) {
                continue;
            }
            let Some((pred, spacing)) = predict(candidates, &grid, cell) else {
                continue;
            };
            let tolerance = GROW_TOLERANCE * spacing;
            let mut best: Option<(usize, f64)> = None;
            for (k, c) in candidates.iter().enumerate() {
                if used[k] {
                    continue;
                }
                let d = (c.p[0] - pred[0]).hypot(c.p[1] - pred[1]);
                if d < tolerance && best.is_none_or(|(_, b)| d < b) {
                    best = Some((k, d));
                }
            }
            if let Some((k, _)) = best {
                used[k] = true;
                grid.insert(cell, k);
                added = true;
            }
        }
        if !added {
            break;
        }
        if grid.len() > 4096 {
            return None;
        }
    }
    Some(grid)
}

/// Where the grid puts `cell`, and the local spacing there.
fn predict(candidates: &[Candidate], grid: &Grid, (i, j): (i32, i32)) -> Option<([f64; 2], f64)> {
    let p = |c: (i32, i32)| grid.get(&c).map(|&k| candidates[k].p);
    let dist = |a: [f64; 2], b: [f64; 2]| (a[0] - b[0]).hypot(a[1] - b[1]);
    // Parallelogram: two known neighbours of the cell and their common neighbour.
    for (di, dj) in [(1, 1), (1, -1), (-1, 1), (-1, -1)] {
        if let (Some(a), Some(b), Some(c)) = (p((i + di, j)), p((i, j + dj)), p((i + di, j + dj))) {
            let pred = [a[0] + b[0] - c[0], a[1] + b[1] - c[1]];
            let spacing = dist(a, c).min(dist(b, c));
            return Some((pred, spacing));
        }
    }
    // Linear extrapolation along a row or column.
    for (di, dj) in [(1, 0), (-1, 0), (0, 1), (0, -1)] {
        if let (Some(a), Some(b)) = (p((i + di, j + dj)), p((i + 2 * di, j + 2 * dj))) {
            let pred = [2.0 * a[0] - b[0], 2.0 * a[1] - b[1]];
            return Some((pred, dist(a, b)));
        }
    }
    None
}

/// Orders the grid (`rows[j][i]`) as the module docs say; flat, row by row.
fn order(mut grid: Vec<Vec<[f64; 2]>>, board: BoardSize) -> Option<Vec<[f64; 2]>> {
    let transpose = |g: &Vec<Vec<[f64; 2]>>| -> Vec<Vec<[f64; 2]>> {
        let cols = g.first().map_or(0, Vec::len);
        (0..cols)
            .map(|i| g.iter().map(|r| r[i]).collect())
            .collect()
    };
    let dims = |g: &Vec<Vec<[f64; 2]>>| (g.first().map_or(0, Vec::len) as u32, g.len() as u32);
    if dims(&grid) != (board.cols, board.rows) {
        grid = transpose(&grid);
    }
    if dims(&grid) != (board.cols, board.rows) || grid.iter().any(|r| r.len() != grid[0].len()) {
        return None;
    }
    // Right-handed in the image (x right, y down): column step × row step > 0.
    let handed = |g: &Vec<Vec<[f64; 2]>>| {
        let o = g[0][0];
        let c = [g[0][1][0] - o[0], g[0][1][1] - o[1]];
        let r = [g[1][0][0] - o[0], g[1][0][1] - o[1]];
        c[0] * r[1] - c[1] * r[0]
    };
    if handed(&grid) < 0.0 {
        for row in &mut grid {
            row.reverse();
        }
    }
    let rotate180 = |g: &Vec<Vec<[f64; 2]>>| -> Vec<Vec<[f64; 2]>> {
        g.iter()
            .rev()
            .map(|r| r.iter().rev().copied().collect())
            .collect()
    };
    let mut options = vec![grid.clone(), rotate180(&grid)];
    if board.cols == board.rows {
        // A quarter turn keeps it right-handed: new[r][c] = old[n−1−c][r].
        let n = grid.len();
        let quarter: Vec<Vec<[f64; 2]>> = (0..n)
            .map(|r| (0..n).map(|c| grid[n - 1 - c][r]).collect())
            .collect();
        options.push(rotate180(&quarter));
        options.push(quarter);
    }
    let start = |g: &Vec<Vec<[f64; 2]>>| g[0][0][0] + g[0][0][1];
    let best = options
        .into_iter()
        .min_by(|a, b| start(a).total_cmp(&start(b)))?;
    Some(best.into_iter().flatten().collect())
}

/// Förstner refinement of every corner (see the module docs).
fn refine(gradients: &Gradients, corners: &[[f64; 2]], board: BoardSize) -> Vec<[f64; 2]> {
    let cols = board.cols as usize;
    corners
        .iter()
        .enumerate()
        .map(|(k, &p)| {
            let (r, c) = (k / cols, k % cols);
            let mut nearest = f64::MAX;
            for (dr, dc) in [(0i64, 1i64), (0, -1), (1, 0), (-1, 0)] {
                let (rr, cc) = (r as i64 + dr, c as i64 + dc);
                if rr >= 0 && cc >= 0 && (cc as usize) < cols && (rr as u32) < board.rows {
                    let q = corners[rr as usize * cols + cc as usize];
                    nearest = nearest.min((q[0] - p[0]).hypot(q[1] - p[1]));
                }
            }
            let half = ((REFINE_WINDOW_FRACTION * nearest).round() as i64)
                .clamp(REFINE_MIN_HALF_PX, REFINE_MAX_HALF_PX);
            forstner(gradients, p, half)
        })
        .collect()
}

/// Image gradients on the pixel grid.
struct Gradients {
    width: usize,
    height: usize,
    g: Vec<[f32; 2]>,
}

/// Iterates q ← (Σ w·g·gᵀ)⁻¹ Σ w·g·gᵀ·x over the pixels x of a (2·half+1)² window around q,
/// w Gaussian in the distance to q; stops when q moves < 0.001 px, keeps the start if the
/// normal matrix is singular or q wanders off more than `half`.
fn forstner(gradients: &Gradients, start: [f64; 2], half: i64) -> [f64; 2] {
    let (w, h) = (gradients.width as i64, gradients.height as i64);
    let sigma = half as f64 / 1.5;
    let mut q = start;
    for _ in 0..20 {
        let (cx, cy) = (q[0].round() as i64, q[1].round() as i64);
        if cx - half < 1 || cy - half < 1 || cx + half >= w - 1 || cy + half >= h - 1 {
            return q;
        }
        let (mut a, mut b, mut c, mut bx, mut by) = (0.0, 0.0, 0.0, 0.0, 0.0);
        for y in cy - half..=cy + half {
            for x in cx - half..=cx + half {
                let [gx, gy] = gradients.g[(y * w + x) as usize];
                let (gx, gy) = (f64::from(gx), f64::from(gy));
                let (dx, dy) = (x as f64 - q[0], y as f64 - q[1]);
                let wt = (-(dx * dx + dy * dy) / (2.0 * sigma * sigma)).exp();
                let (gxx, gxy, gyy) = (wt * gx * gx, wt * gx * gy, wt * gy * gy);
                a += gxx;
                b += gxy;
                c += gyy;
                bx += gxx * x as f64 + gxy * y as f64;
                by += gxy * x as f64 + gyy * y as f64;
            }
        }
        let det = a * c - b * b;
        if det.is_nan() || det.abs() <= 1e-12 * (a * c).abs().max(1e-30) {
            return q;
        }
        let next = [(c * bx - b * by) / det, (a * by - b * bx) / det];
        let moved = (next[0] - q[0]).hypot(next[1] - q[1]);
        if (next[0] - start[0]).hypot(next[1] - start[1]) > half as f64 {
            return start;
        }
        q = next;
        if moved < 1e-3 {
            break;
        }
    }
    q
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A board of `cols+1 × rows+1` squares of `square_px` seen through the homography
    /// `h` (board px → image px), 4×4 supersampled, dark 30 / light 220, grey 128 around.
    fn synthetic(board: BoardSize, square_px: f64, h: [[f64; 3]; 3]) -> (GrayImage, Vec<[f64; 2]>) {
        let inv = nalgebra::Matrix3::from_row_slice(&h.concat())
            .try_inverse()
            .expect("invertible");
        let (w, hgt) = (320u32, 240u32);
        let (nx, ny) = (f64::from(board.cols + 1), f64::from(board.rows + 1));
        let image = GrayImage::from_fn(w, hgt, |x, y| {
            let mut sum = 0.0f64;
            for sy in 0..4 {
                for sx in 0..4 {
                    let u = f64::from(x) - 0.375 + 0.25 * f64::from(sx);
                    let v = f64::from(y) - 0.375 + 0.25 * f64::from(sy);
                    let b = inv * nalgebra::Vector3::new(u, v, 1.0);
                    let (bx, by) = (b[0] / b[2] / square_px, b[1] / b[2] / square_px);
                    let margin = 0.5;
                    sum += if bx < -margin || by < -margin || bx > nx + margin || by > ny + margin {
                        128.0
                    } else if bx < 0.0 || by < 0.0 || bx >= nx || by >= ny {
                        220.0
                    } else if (bx.floor() as i64 + by.floor() as i64) % 2 == 0 {
                        30.0
                    } else {
                        220.0
                    };
                }
            }
            image::Luma([(sum / 16.0).round() as u8])
        });
        let m = nalgebra::Matrix3::from_row_slice(&h.concat());
        let corners = (1..=board.rows)
            .flat_map(|r| (1..=board.cols).map(move |c| (c, r)))
            .map(|(c, r)| {
                let p = m * nalgebra::Vector3::new(
                    f64::from(c) * square_px,
                    f64::from(r) * square_px,
                    1.0,
                );
                [p[0] / p[2], p[1] / p[2]]
            })
            .collect();
        (image, corners)
    }

    #[test]
    fn finds_a_tilted_board_in_row_order_to_a_fraction_of_a_pixel() {
        let board = BoardSize { cols: 7, rows: 5 };
        let h = [
            [0.95, 0.25, 60.0],
            [-0.2, 0.9, 50.0],
            [0.0004, -0.0003, 1.0],
        ];
        let (image, truth) = synthetic(board, 20.0, h);
        let found = detect_board(&image, board).expect("board");
        assert_eq!(found.len(), 35);
        // Row by row, starting near the top-left, columns to the right: the truth's order
        // (this board is drawn upright enough for both to agree).
        let worst = found
            .iter()
            .zip(&truth)
            .map(|(a, b)| (a[0] - b[0]).hypot(a[1] - b[1]))
            .fold(0.0, f64::max);
        assert!(worst < 0.1, "worst corner {worst} px");
    }

    #[test]
    fn a_mirrored_view_keeps_the_same_layout() {
        let board = BoardSize { cols: 7, rows: 5 };
        // Board x runs right-to-left in the image: the detector still reads left-to-right.
        let h = [[-0.95, 0.1, 250.0], [0.1, 0.95, 40.0], [0.0, 0.0, 1.0]];
        let (image, truth) = synthetic(board, 20.0, h);
        let found = detect_board(&image, board).expect("board");
        assert!(found[1][0] > found[0][0], "columns run right");
        assert!(found[7][1] > found[0][1], "rows run down");
        let nearest = |p: &[f64; 2]| {
            truth
                .iter()
                .map(|t| (p[0] - t[0]).hypot(p[1] - t[1]))
                .fold(f64::MAX, f64::min)
        };
        assert!(found.iter().all(|p| nearest(p) < 0.1));
    }

    #[test]
    fn no_board_wrong_size_or_a_cut_board_is_none() {
        let flat = GrayImage::from_pixel(320, 240, image::Luma([128]));
        assert_eq!(detect_board(&flat, BoardSize { cols: 7, rows: 5 }), None);
        let h = [[1.0, 0.0, 60.0], [0.0, 1.0, 50.0], [0.0, 0.0, 1.0]];
        let (image, _) = synthetic(BoardSize { cols: 7, rows: 5 }, 20.0, h);
        assert_eq!(detect_board(&image, BoardSize { cols: 6, rows: 5 }), None);
        assert!(
            detect_board(&image, BoardSize { cols: 5, rows: 7 }).is_some(),
            "transposed"
        );
        // Half the board off the image.
        let h = [[1.0, 0.0, 220.0], [0.0, 1.0, 50.0], [0.0, 0.0, 1.0]];
        let (cut, _) = synthetic(BoardSize { cols: 7, rows: 5 }, 20.0, h);
        assert_eq!(detect_board(&cut, BoardSize { cols: 7, rows: 5 }), None);
        assert_eq!(
            detect_board(&GrayImage::new(8, 8), BoardSize { cols: 7, rows: 5 }),
            None
        );
        assert_eq!(
            BoardSize::parse("8x6"),
            Some(BoardSize { cols: 8, rows: 6 })
        );
        assert_eq!(BoardSize::parse("8x1"), None);
        assert_eq!(BoardSize::parse("eight"), None);
    }
}
