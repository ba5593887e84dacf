//! The grid's order: row by row, COLS per row, columns left-to-right and rows top-to-bottom
//! as seen in the image, starting nearest the image's top-left corner.

use super::BoardSize;

/// Orders the grid (`rows[j][i]`) as the module docs say; flat, row by row.
pub(super) fn order(mut grid: Vec<Vec<[f64; 2]>>, board: BoardSize) -> Option<Vec<[f64; 2]>> {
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
