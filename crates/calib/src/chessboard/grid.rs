//! Growing grids of checkerboard corners from the candidates: from a seed, each cell's
//! position is predicted from its known neighbours and the nearest candidate there is
//! taken only when it is a corner of the same board — its lines run along the grid, and
//! the four squares around it are two dark and two light in the colour pattern the seed
//! sets. Junctions just outside a board (its frame, a hand, the background) fail that test,
//! so a grid stops at the board's edge.

use std::collections::BTreeMap;

use super::BoardSize;
use super::candidates::{Candidate, has_line_along, square_parity};
use super::float_image::FloatImage;

/// A grid cell accepts the nearest candidate within this fraction of the local spacing.
const GROW_TOLERANCE: f64 = 0.3;
/// Seeds tried at most on one image (each grid grown takes its corners out of the pool).
const MAX_SEEDS: usize = 300;
/// Nearest distance between two corners of one grid, px: smaller squares are not fully
/// inside the checker test's circle (a checkerboard shown small on a monitor in view).
pub(super) const MIN_SPACING_PX: f64 = 7.0;
/// Grids with more cells are not checkerboards worth calibrating on.
const MAX_CELLS: usize = 4096;

/// A cell of a grid: its candidate and the grid's steps there (to the next column, row).
#[derive(Debug, Clone, Copy)]
struct Cell {
    k: usize,
    du: [f64; 2],
    dv: [f64; 2],
}

/// A grid of corners found in one image.
#[derive(Debug, Clone)]
pub(super) struct Grid {
    /// Cells (column, row) from (0, 0), and the corner at each.
    pub cells: BTreeMap<(i32, i32), [f64; 2]>,
    /// Columns × rows of its bounding box.
    pub size: BoardSize,
}

impl Grid {
    /// Whether every cell of the bounding box holds a corner.
    pub fn is_complete(&self) -> bool {
        self.cells.len() == self.size.corner_count()
    }

    /// Every pair of corners next to each other along a row or a column.
    pub fn neighbour_pairs(&self) -> impl Iterator<Item = [[f64; 2]; 2]> + '_ {
        self.cells.iter().flat_map(move |(&(i, j), &p)| {
            [(i + 1, j), (i, j + 1)]
                .into_iter()
                .filter_map(move |n| self.cells.get(&n).map(|&q| [p, q]))
        })
    }

    /// The corners row by row (`rows[j][i]`), for a complete grid.
    pub fn rows(&self) -> Option<Vec<Vec<[f64; 2]>>> {
        let (c, r) = (self.size.cols as i32, self.size.rows as i32);
        (0..r)
            .map(|j| (0..c).map(|i| self.cells.get(&(i, j)).copied()).collect())
            .collect()
    }
}

/// Every grid of at least 2 × 2 corners grown from the candidates, largest first.
pub(super) fn grids(candidates: &[Candidate], smooth: &FloatImage) -> Vec<Grid> {
    let mut taken = vec![false; candidates.len()];
    let mut found = Vec::new();
    let mut tried = 0;
    for seed in 0..candidates.len() {
        if taken[seed] {
            continue;
        }
        if tried == MAX_SEEDS {
            break;
        }
        tried += 1;
        let grower = Grower {
            candidates,
            smooth,
            taken: &taken,
        };
        let Some(cells) = grower.grow(seed) else {
            continue;
        };
        for cell in cells.values() {
            taken[cell.k] = true;
        }
        if let Some(grid) = normalise(&cells, candidates) {
            found.push(grid);
        }
    }
    found.sort_by_key(|g| std::cmp::Reverse(g.cells.len()));
    found
}

/// The grid moved to start at (0, 0); `None` below 2 × 2.
fn normalise(cells: &BTreeMap<(i32, i32), Cell>, candidates: &[Candidate]) -> Option<Grid> {
    let (i0, i1, j0, j1) = cells.keys().fold(
        (i32::MAX, i32::MIN, i32::MAX, i32::MIN),
        |(a, b, c, d), &(i, j)| (a.min(i), b.max(i), c.min(j), d.max(j)),
    );
    let size = BoardSize {
        cols: (i1 - i0 + 1) as u32,
        rows: (j1 - j0 + 1) as u32,
    };
    (size.cols >= 2 && size.rows >= 2).then(|| Grid {
        cells: cells
            .iter()
            .map(|(&(i, j), c)| ((i - i0, j - j0), candidates[c.k].p))
            .collect(),
        size,
    })
}

/// One grid's growth: the candidates, the smoothed image, and which candidates other grids
/// took.
struct Grower<'a> {
    candidates: &'a [Candidate],
    smooth: &'a FloatImage,
    taken: &'a [bool],
}

impl Grower<'_> {
    /// The grid grown from candidate `seed`; `None` if the seed is no checkerboard corner
    /// with neighbours along both of its lines.
    fn grow(&self, seed: usize) -> Option<BTreeMap<(i32, i32), Cell>> {
        let s = self.candidates[seed];
        let mut used = self.taken.to_vec();
        used[seed] = true;
        let step = |dir: [f64; 2]| {
            let back = [-dir[0], -dir[1]];
            self.nearest_along(&s, dir, &used)
                .map(|q| [q[0] - s.p[0], q[1] - s.p[1]])
                .or_else(|| {
                    self.nearest_along(&s, back, &used)
                        .map(|q| [s.p[0] - q[0], s.p[1] - q[1]])
                })
        };
        let (du, dv) = (step(s.lines[0])?, step(s.lines[1])?);
        let parity = square_parity(self.smooth, s.p, du, dv)?;
        let mut cells = BTreeMap::new();
        cells.insert((0, 0), Cell { k: seed, du, dv });
        loop {
            let frontier: std::collections::BTreeSet<(i32, i32)> = cells
                .keys()
                .flat_map(|&(i, j)| [(i + 1, j), (i - 1, j), (i, j + 1), (i, j - 1)])
                .filter(|c| !cells.contains_key(c))
                .collect();
            let mut added = false;
            for cell in frontier {
                let Some((pred, du, dv)) = predict(self.candidates, &cells, cell) else {
                    continue;
                };
                let expected = parity ^ ((cell.0 + cell.1).rem_euclid(2) == 1);
                if let Some(k) = self.corner_near(pred, du, dv, expected, &used) {
                    used[k] = true;
                    cells.insert(cell, Cell { k, du, dv });
                    added = true;
                }
            }
            if !added {
                break;
            }
            if cells.len() > MAX_CELLS {
                return None;
            }
        }
        prune_hanging(&mut cells);
        (cells.len() > 1).then_some(cells)
    }

    /// The nearest unused candidate from `seed` within about 25° of `dir` whose lines run
    /// along the seed's: a saddle inside a blurred square or on the board's frame, nearer
    /// than the next corner, would give the grid a wrong step.
    fn nearest_along(&self, seed: &Candidate, dir: [f64; 2], used: &[bool]) -> Option<[f64; 2]> {
        let from = seed.p;
        self.candidates
            .iter()
            .zip(used)
            .filter(|(c, u)| {
                !**u && has_line_along(c, seed.lines[0]) && has_line_along(c, seed.lines[1])
            })
            .filter_map(|(c, _)| {
                let d = [c.p[0] - from[0], c.p[1] - from[1]];
                let dist = d[0].hypot(d[1]);
                let cos = (d[0] * dir[0] + d[1] * dir[1]) / dist;
                (dist >= MIN_SPACING_PX && cos >= 0.9).then_some((c.p, dist))
            })
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .map(|(p, _)| p)
    }

    /// The nearest unused candidate to `pred` that is a corner of this grid there: within
    /// the growth tolerance, lines along `du` and `dv`, squares of parity `expected`.
    fn corner_near(
        &self,
        pred: [f64; 2],
        du: [f64; 2],
        dv: [f64; 2],
        expected: bool,
        used: &[bool],
    ) -> Option<usize> {
        let spacing = du[0].hypot(du[1]).min(dv[0].hypot(dv[1]));
        if spacing < MIN_SPACING_PX {
            return None;
        }
        let tolerance = GROW_TOLERANCE * spacing;
        let mut near: Vec<(usize, f64)> = self
            .candidates
            .iter()
            .enumerate()
            .filter(|(k, _)| !used[*k])
            .map(|(k, c)| (k, (c.p[0] - pred[0]).hypot(c.p[1] - pred[1])))
            .filter(|(_, d)| *d < tolerance)
            .collect();
        near.sort_by(|a, b| a.1.total_cmp(&b.1));
        near.into_iter().map(|(k, _)| k).find(|&k| {
            let c = &self.candidates[k];
            has_line_along(c, du)
                && has_line_along(c, dv)
                && square_parity(self.smooth, c.p, du, dv) == Some(expected)
        })
    }
}

/// Takes out, until none is left, every cell with fewer than two neighbours in the grid. A
/// board's corner has a neighbour along each of its lines (its grid's own corners too);
/// what hangs from a grid by a single step is a junction just outside the board that looks
/// like one of its corners — blur closing a thin frame lets the background's edges continue
/// the outer squares' — or a row of corners with no grid around it.
fn prune_hanging(cells: &mut BTreeMap<(i32, i32), Cell>) {
    loop {
        let hanging: Vec<(i32, i32)> = cells
            .keys()
            .filter(|&&(i, j)| {
                [(i + 1, j), (i - 1, j), (i, j + 1), (i, j - 1)]
                    .iter()
                    .filter(|n| cells.contains_key(n))
                    .count()
                    < 2
            })
            .copied()
            .collect();
        if hanging.is_empty() {
            return;
        }
        for cell in hanging {
            cells.remove(&cell);
        }
    }
}

/// Where the grid puts `cell`, with the grid's steps there (to the next column, row).
fn predict(
    candidates: &[Candidate],
    cells: &BTreeMap<(i32, i32), Cell>,
    (i, j): (i32, i32),
) -> Option<([f64; 2], [f64; 2], [f64; 2])> {
    let p = |c: (i32, i32)| cells.get(&c).map(|cell| candidates[cell.k].p);
    let sub = |a: [f64; 2], b: [f64; 2]| [a[0] - b[0], a[1] - b[1]];
    let scale = |a: [f64; 2], s: i32| [a[0] * f64::from(s), a[1] * f64::from(s)];
    // Parallelogram: two known neighbours of the cell and their common neighbour.
    for (di, dj) in [(1, 1), (1, -1), (-1, 1), (-1, -1)] {
        if let (Some(a), Some(b), Some(c)) = (p((i + di, j)), p((i, j + dj)), p((i + di, j + dj))) {
            let pred = [a[0] + b[0] - c[0], a[1] + b[1] - c[1]];
            return Some((pred, scale(sub(a, pred), di), scale(sub(b, pred), dj)));
        }
    }
    // Linear extrapolation along a row or column.
    for (di, dj) in [(1, 0), (-1, 0), (0, 1), (0, -1)] {
        if let (Some(known), Some(b)) = (cells.get(&(i + di, j + dj)), p((i + 2 * di, j + 2 * dj)))
        {
            let a = candidates[known.k].p;
            let pred = [2.0 * a[0] - b[0], 2.0 * a[1] - b[1]];
            let step = sub(a, pred);
            return Some(if di != 0 {
                (pred, scale(step, di), known.dv)
            } else {
                (pred, known.du, scale(step, dj))
            });
        }
    }
    // One step from a single known neighbour with its steps (the seed's first neighbours).
    for (di, dj) in [(1, 0), (-1, 0), (0, 1), (0, -1)] {
        if let Some(n) = cells.get(&(i + di, j + dj)) {
            let a = candidates[n.k].p;
            let pred = [
                a[0] - f64::from(di) * n.du[0] - f64::from(dj) * n.dv[0],
                a[1] - f64::from(di) * n.du[1] - f64::from(dj) * n.dv[1],
            ];
            return Some((pred, n.du, n.dv));
        }
    }
    None
}
