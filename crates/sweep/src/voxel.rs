//! Voxel downsampling: one point per occupied cube of a grid, the centroid of the points in it.
//!
//! For viewers and coarse registration, where an organized sweep's density (a point every few
//! millimetres near the rig) is more than needed. The result is unorganized and sorted by
//! cell (x, then y, then z index), so it is the same on every run.

use std::collections::HashMap;

/// A cube's index along x, y, z.
type Cell = [i64; 3];
/// The sum of a cube's points and their number.
type Accumulated = ([f64; 3], u32);

/// The centroids of `points` (NaN ones skipped) per cube of side `voxel_m`; empty for a
/// non-positive or non-finite size.
pub fn downsample<'a>(
    points: impl IntoIterator<Item = &'a [f32; 3]>,
    voxel_m: f64,
) -> Vec<[f32; 3]> {
    if !(voxel_m.is_finite() && voxel_m > 0.0) {
        return Vec::new();
    }
    let mut cells: HashMap<Cell, Accumulated> = HashMap::new();
    for p in points {
        if !p.iter().all(|c| c.is_finite()) {
            continue;
        }
        // `as` saturates: points absurdly far away share the outermost cells.
        let key = p.map(|c| (f64::from(c) / voxel_m).floor() as i64);
        let (sum, n) = cells.entry(key).or_insert(([0.0; 3], 0));
        for (s, c) in sum.iter_mut().zip(p) {
            *s += f64::from(*c);
        }
        *n += 1;
    }
    let mut sorted: Vec<(Cell, Accumulated)> = cells.into_iter().collect();
    sorted.sort_unstable_by_key(|(key, _)| *key);
    sorted
        .into_iter()
        .map(|(_, (sum, n))| sum.map(|s| (s / f64::from(n)) as f32))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_centroid_per_cell_sorted_nan_skipped() {
        let points = [
            [0.01, 0.01, 0.01],
            [0.03, 0.03, 0.03],
            [f32::NAN, 0.0, 0.0],
            [-0.01, 0.0, 0.0],
            [0.11, 0.0, 0.0],
        ];
        let out = downsample(&points, 0.1);
        assert_eq!(out.len(), 3);
        assert_eq!(out[0], [-0.01, 0.0, 0.0]);
        assert!((out[1][0] - 0.02).abs() < 1e-7);
        assert_eq!(out[2], [0.11, 0.0, 0.0]);
        assert!(downsample(&points, 0.0).is_empty());
    }
}
