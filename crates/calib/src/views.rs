//! Picking calibration views from a recording: one frame per still board pose, the
//! sharpest of it, and — when there are more poses than wanted — a spread of board
//! positions, sizes and tilts rather than the first N.
//!
//! A person walking a board around the rig holds it still for a while at each pose and
//! moves it in between. Frames taken while it moves are blurred and, with a rolling shutter
//! or a timing offset, geometrically wrong, so only frames whose corners barely moved since
//! the previous detection count as still ([`SelectOptions::still_px`]); a run of still
//! frames is one pose. Pure: the caller detects the board in each frame
//! ([`super::detect_board`]) and measures its sharpness ([`board_sharpness`]).

use image::GrayImage;

use super::chessboard::BoardSize;

/// One frame's detection, in recorded order.
#[derive(Debug, Clone, PartialEq)]
pub struct FrameDetection {
    /// The board's corners, or `None` when no full grid was found.
    pub corners_px: Option<Vec<[f64; 2]>>,
    /// Higher is sharper (see [`board_sharpness`]).
    pub sharpness: f64,
}

/// Knobs of [`select_views`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SelectOptions {
    /// Largest corner motion from the previous detected frame for a frame to count as still,
    /// px.
    pub still_px: f64,
    /// Views to keep at most.
    pub max_views: usize,
}

impl Default for SelectOptions {
    fn default() -> Self {
        SelectOptions {
            still_px: 0.5,
            max_views: 30,
        }
    }
}

/// Indices (into `frames`, ascending) of the frames to calibrate from.
pub fn select_views(
    frames: &[FrameDetection],
    board: BoardSize,
    image_size: [u32; 2],
    options: &SelectOptions,
) -> Vec<usize> {
    // Runs of consecutive still frames.
    let mut runs: Vec<Vec<usize>> = Vec::new();
    let mut current: Vec<usize> = Vec::new();
    for i in 0..frames.len() {
        let still = match (
            i.checked_sub(1).and_then(|p| frames.get(p)),
            &frames[i].corners_px,
        ) {
            (Some(prev), Some(corners)) => prev
                .corners_px
                .as_ref()
                .is_some_and(|p| max_motion(p, corners) <= options.still_px),
            _ => false,
        };
        if still {
            if current.is_empty() {
                // The previous frame was still too (it matches this one).
                current.push(i - 1);
            }
            current.push(i);
        } else if !current.is_empty() {
            runs.push(std::mem::take(&mut current));
        }
    }
    if !current.is_empty() {
        runs.push(current);
    }
    // The sharpest frame of each run.
    let picks: Vec<usize> = runs
        .iter()
        .filter_map(|run| {
            run.iter()
                .copied()
                .max_by(|&a, &b| frames[a].sharpness.total_cmp(&frames[b].sharpness))
        })
        .collect();
    let mut chosen = spread(
        frames,
        &picks,
        board.cols as usize,
        image_size,
        options.max_views,
    );
    chosen.sort_unstable();
    chosen
}

fn max_motion(a: &[[f64; 2]], b: &[[f64; 2]]) -> f64 {
    if a.len() != b.len() {
        return f64::INFINITY;
    }
    a.iter()
        .zip(b)
        .map(|(p, q)| (p[0] - q[0]).hypot(p[1] - q[1]))
        .fold(0.0, f64::max)
}

/// Farthest-point sampling of `picks` in a space of board centre (in image widths), size
/// and foreshortening along both board axes, starting from the largest board.
fn spread(
    frames: &[FrameDetection],
    picks: &[usize],
    cols: usize,
    [w, h]: [u32; 2],
    max: usize,
) -> Vec<usize> {
    if picks.len() <= max {
        return picks.to_vec();
    }
    let scale = f64::from(w.max(h).max(1));
    let features: Vec<[f64; 5]> = picks
        .iter()
        .map(|&i| {
            let c = frames[i].corners_px.as_deref().unwrap_or(&[]);
            describe(c, cols, scale)
        })
        .collect();
    let first = (0..picks.len())
        .max_by(|&a, &b| features[a][2].total_cmp(&features[b][2]))
        .unwrap_or(0);
    let mut chosen = vec![first];
    let distance = |a: &[f64; 5], b: &[f64; 5]| {
        a.iter()
            .zip(b)
            .map(|(x, y)| (x - y) * (x - y))
            .sum::<f64>()
            .sqrt()
    };
    while chosen.len() < max {
        let next = (0..picks.len())
            .filter(|k| !chosen.contains(k))
            .max_by(|&a, &b| {
                let da = chosen
                    .iter()
                    .map(|&c| distance(&features[a], &features[c]))
                    .fold(f64::MAX, f64::min);
                let db = chosen
                    .iter()
                    .map(|&c| distance(&features[b], &features[c]))
                    .fold(f64::MAX, f64::min);
                da.total_cmp(&db)
            });
        match next {
            Some(k) => chosen.push(k),
            None => break,
        }
    }
    chosen.into_iter().map(|k| picks[k]).collect()
}

/// Centre (x, y), size and the two foreshortening ratios of a grid of rows of `cols`.
fn describe(corners: &[[f64; 2]], cols: usize, scale: f64) -> [f64; 5] {
    let n = corners.len().max(1) as f64;
    let (cx, cy) = corners
        .iter()
        .fold((0.0, 0.0), |(a, b), p| (a + p[0] / n, b + p[1] / n));
    let (min, max) = corners
        .iter()
        .fold(([f64::MAX; 2], [f64::MIN; 2]), |(lo, hi), p| {
            (
                [lo[0].min(p[0]), lo[1].min(p[1])],
                [hi[0].max(p[0]), hi[1].max(p[1])],
            )
        });
    let size = ((max[0] - min[0]) * (max[1] - min[1])).max(0.0).sqrt() / scale;
    // Opposite outer edges differ in length when the board is tilted about the other axis.
    let ratio = |a: f64, b: f64| {
        if a > 0.0 && b > 0.0 {
            (a / b).ln()
        } else {
            0.0
        }
    };
    let len = |a: [f64; 2], b: [f64; 2]| (a[0] - b[0]).hypot(a[1] - b[1]);
    let outer = (
        corners.first(),
        corners.get(cols.wrapping_sub(1)),
        corners.len().checked_sub(cols).and_then(|i| corners.get(i)),
        corners.last(),
    );
    let (tilt_a, tilt_b) = match outer {
        (Some(&tl), Some(&tr), Some(&bl), Some(&br)) if cols >= 2 => (
            ratio(len(tl, tr), len(bl, br)),
            ratio(len(tl, bl), len(tr, br)),
        ),
        _ => (0.0, 0.0),
    };
    [cx / scale, cy / scale, size, tilt_a, tilt_b]
}

/// Sharpness of the board in `image`: the mean squared gradient over the grid's bounding
/// box. Motion blur and defocus lower it; comparing frames of one still pose picks the best.
pub fn board_sharpness(image: &GrayImage, corners: &[[f64; 2]]) -> f64 {
    let (w, h) = (image.width() as i64, image.height() as i64);
    let (min, max) = corners
        .iter()
        .fold(([f64::MAX; 2], [f64::MIN; 2]), |(lo, hi), p| {
            (
                [lo[0].min(p[0]), lo[1].min(p[1])],
                [hi[0].max(p[0]), hi[1].max(p[1])],
            )
        });
    let x0 = (min[0].floor() as i64).clamp(1, w - 2);
    let x1 = (max[0].ceil() as i64).clamp(1, w - 2);
    let y0 = (min[1].floor() as i64).clamp(1, h - 2);
    let y1 = (max[1].ceil() as i64).clamp(1, h - 2);
    let px = |x: i64, y: i64| f64::from(image.get_pixel(x as u32, y as u32)[0]);
    let mut sum = 0.0;
    let mut n = 0usize;
    for y in y0..=y1 {
        for x in x0..=x1 {
            let gx = px(x + 1, y) - px(x - 1, y);
            let gy = px(x, y + 1) - px(x, y - 1);
            sum += gx * gx + gy * gy;
            n += 1;
        }
    }
    if n == 0 { 0.0 } else { sum / n as f64 }
}

#[cfg(test)]
mod tests {
    use super::*;

    const BOARD: BoardSize = BoardSize { cols: 8, rows: 6 };

    fn grid(dx: f64, dy: f64, scale: f64) -> Vec<[f64; 2]> {
        (0..6)
            .flat_map(|r| {
                (0..8).map(move |c| {
                    [
                        100.0 + dx + c as f64 * 20.0 * scale,
                        100.0 + dy + r as f64 * 20.0 * scale,
                    ]
                })
            })
            .collect()
    }

    fn frame(corners: Option<Vec<[f64; 2]>>, sharpness: f64) -> FrameDetection {
        FrameDetection {
            corners_px: corners,
            sharpness,
        }
    }

    #[test]
    fn one_sharp_frame_per_still_pose_and_none_while_moving() {
        let frames = vec![
            frame(Some(grid(0.0, 0.0, 1.0)), 1.0),
            frame(Some(grid(0.1, 0.0, 1.0)), 3.0),
            frame(Some(grid(0.1, 0.1, 1.0)), 2.0),
            frame(Some(grid(5.0, 0.0, 1.0)), 9.0),  // moving
            frame(Some(grid(12.0, 0.0, 1.0)), 9.0), // moving
            frame(None, 0.0),
            frame(Some(grid(40.0, 10.0, 1.2)), 1.0),
            frame(Some(grid(40.0, 10.1, 1.2)), 5.0),
            frame(Some(grid(90.0, 10.1, 1.2)), 5.0), // alone: never still
        ];
        assert_eq!(
            select_views(&frames, BOARD, [752, 480], &SelectOptions::default()),
            vec![1, 7]
        );
    }

    #[test]
    fn a_cap_keeps_a_spread_of_poses() {
        // Poses at 10 positions, the first 8 nearly alike.
        let mut frames = Vec::new();
        let shifts = [0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 300.0, 150.0];
        for s in shifts {
            frames.push(frame(Some(grid(s, s / 3.0, 1.0)), 1.0));
            frames.push(frame(Some(grid(s, s / 3.0, 1.0)), 1.0));
            frames.push(frame(None, 0.0));
        }
        let chosen = select_views(
            &frames,
            BOARD,
            [752, 480],
            &SelectOptions {
                max_views: 3,
                ..SelectOptions::default()
            },
        );
        assert_eq!(chosen.len(), 3);
        // The two distinct poses are in.
        assert!(chosen.iter().any(|&i| i / 3 == 8), "{chosen:?}");
        assert!(chosen.iter().any(|&i| i / 3 == 9), "{chosen:?}");
    }

    #[test]
    fn sharpness_drops_with_blur() {
        let sharp = GrayImage::from_fn(64, 64, |x, y| {
            image::Luma([if (x / 8 + y / 8) % 2 == 0 { 20 } else { 230 }])
        });
        let blurred = image::imageops::blur(&sharp, 2.0);
        let corners = [[8.0, 8.0], [56.0, 56.0]];
        assert!(board_sharpness(&sharp, &corners) > 2.0 * board_sharpness(&blurred, &corners));
    }
}
