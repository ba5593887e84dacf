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
//! the grid; this one rightly does not.) On real photographs (OpenCV's stereo samples,
//! tests/calib_real_photos.rs) it finds all 26 boards OpenCV finds, its corners 0.054 and
//! 0.069 px RMS from OpenCV's `cornerSubPix` (left and right camera).
//!
//! 1. **Saddle response**: the image smoothed (σ = 1.5 px); an X-junction is where the
//!    Hessian's determinant is most negative, so candidates are local maxima of
//!    `Ixy² − Ixx·Iyy`.
//! 2. **Checker test**: on a circle around each candidate the intensity must alternate
//!    dark / light exactly four times with enough contrast — edges, blobs and T-junctions
//!    fail it. The four crossings give the two grid-line directions at the corner.
//! 3. **Grid growing**: from a seed with neighbours along both lines, cells are
//!    added where the grid predicts them (parallelogram from three known neighbours, else
//!    linear extrapolation), taking the nearest candidate within 30 % of the local spacing
//!    that is a corner of the same board: its lines run along the grid's steps and the four
//!    squares around it are two dark and two light in the colour pattern the seed set.
//!    Without that test a grid grows past a real board into the junctions of its frame, the
//!    hand holding it and the background, and is never the asked size. A seed's first steps
//!    go to neighbours whose lines run along its own, and a corner left hanging from the
//!    grid by a single step (blur closing a thin frame can make a true-looking junction of
//!    the background's edges and the outer squares') is taken out again. Every seed not yet
//!    in a grid is grown, so every board in view is seen.
//! 4. **Choice** ([`Rejection`]): the one whole grid of the asked size (either way round)
//!    whose next corners outwards lie inside the image, or where the board's edge visibly
//!    ends before the border (the contrast across a grid line, against the same line's one
//!    step inwards, falls away in the frame); two such grids are ambiguous, and otherwise
//!    the largest grid seen says what is wrong (another size, corners missing, cut by the
//!    border). A found board whose edges are spread over more than a tenth of its squares
//!    is too blurred, and so is a grid with holes whose edges are (blur loses the smallest
//!    squares' corners first).
//! 5. **Ordering**: row by row, COLS per row (OpenCV's layout); columns run left-to-right
//!    and rows top-to-bottom as seen in the image (a right-handed image grid), and of the
//!    two (for a square grid, four) orders that leaves, the one that starts nearest the
//!    image's top-left corner.
//! 6. **Sub-pixel refinement**: Förstner's corner estimate, as OpenCV's `cornerSubPix` —
//!    the point that every gradient in a Gaussian-weighted window is orthogonal to the
//!    line towards — iterated, with the window scaled to the local square size (it stays
//!    inside the four squares at the corner) and capped by the pixel noise measured in the
//!    board's squares: OpenCV's 11 × 11 on a clean image, up to 19 × 19 on a noisy one,
//!    where the larger window averages the noise (the `refine` module says why); and again in
//!    the smallest window where the estimate moved more than a pixel.

mod blur;
mod candidates;
mod cut;
mod float_image;
mod grid;
mod noise;
mod order;
mod refine;
mod stray;
#[cfg(test)]
mod tests;

use image::GrayImage;
use serde::Serialize;

use self::candidates::{RESPONSE_SIGMA_PX, candidates};
use self::float_image::FloatImage;
use self::grid::{Grid, grids};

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

impl Serialize for BoardSize {
    /// As on the command line: `"9x6"`.
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        serializer.collect_str(self)
    }
}

impl std::fmt::Display for BoardSize {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}x{}", self.cols, self.rows)
    }
}

/// Why no board was taken from an image.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error, Serialize)]
#[serde(tag = "reason", rename_all = "snake_case")]
pub enum Rejection {
    /// Nothing in the image looks like a checkerboard corner.
    #[error("no checkerboard corners")]
    NoCorners,
    /// Corner-like points, but no two rows of a grid.
    #[error("{candidates} corner candidates but no checkerboard grid")]
    NoGrid { candidates: usize },
    /// A whole board of another size (the largest grid seen).
    #[error("found {found} inner corners; asked for {asked}")]
    WrongSize { found: BoardSize, asked: BoardSize },
    /// The largest grid seen has holes: corners hidden, in glare or too blurred to find.
    #[error("a {found} grid with {missing} of its corners missing; asked for {asked}")]
    Incomplete {
        found: BoardSize,
        missing: usize,
        asked: BoardSize,
    },
    /// The largest grid seen reaches the image's border, so the board may go on beyond it.
    #[error(
        "the board is cut by the image border ({found} inner corners inside); asked for {asked}"
    )]
    CutByBorder { found: BoardSize, asked: BoardSize },
    /// More than one board of the asked size.
    #[error("{count} {asked} checkerboards in view: ambiguous")]
    Ambiguous { count: usize, asked: BoardSize },
    /// The board's edges are spread over too large a part of its squares for sub-pixel
    /// corners (motion blur, defocus).
    #[error("too blurred: edges spread over {edge_sigma_px:.1} px on {square_px:.0} px squares")]
    TooBlurred { edge_sigma_px: f64, square_px: f64 },
    /// A refined corner lies off both its row's and its column's line, even refined again
    /// from where they put it (its squares' edges lost in blur or glare there).
    #[error("corner {index} (row by row) lies {off_px:.1} px off its row and column")]
    StrayCorner { index: usize, off_px: f64 },
}

/// What [`detect`] saw in one image.
#[derive(Debug, Clone, PartialEq)]
pub struct Detection {
    /// The board's inner corners (see [`detect_board`]), or why there are none.
    pub corners: Result<Vec<[f64; 2]>, Rejection>,
    /// Every grid of corners seen (at least 2 × 2, before sub-pixel refinement), largest
    /// first: what an overlay shows of an image whose board was rejected.
    pub grids: Vec<Vec<[f64; 2]>>,
}

/// Finds the board's inner corners in `image`: `cols × rows` points (u, v) in pixels (pixel
/// centres at integers), row by row as described in the module docs; `None` unless the
/// whole grid is found exactly once ([`detect`] says why not).
pub fn detect_board(image: &GrayImage, board: BoardSize) -> Option<Vec<[f64; 2]>> {
    detect(image, board).corners.ok()
}

/// [`detect_board`] with the reason when there is no board, and every grid seen.
pub fn detect(image: &GrayImage, board: BoardSize) -> Detection {
    let (width, height) = (image.width() as usize, image.height() as usize);
    if width < 16 || height < 16 || board.cols < 2 || board.rows < 2 {
        return Detection {
            corners: Err(Rejection::NoCorners),
            grids: Vec::new(),
        };
    }
    let raw = FloatImage::from_gray(image);
    let smooth = raw.gaussian(RESPONSE_SIGMA_PX);
    let candidates = candidates(&smooth);
    let found = grids(&candidates, &smooth);
    let chosen = choose(&found, board, &smooth, candidates.len()).map_err(|rejection| {
        // Blur loses corners first where the board is farthest or most foreshortened: a
        // grid with holes whose edges are too spread is said to be too blurred.
        match (rejection, found.first()) {
            (Rejection::Incomplete { .. }, Some(largest)) => {
                blur::check(&raw, largest.neighbour_pairs())
                    .err()
                    .unwrap_or(rejection)
            }
            _ => rejection,
        }
    });
    let corners = chosen.and_then(|grid| {
        blur::check(&raw, grid.neighbour_pairs())?;
        let rows = grid.rows().ok_or(Rejection::NoGrid {
            candidates: candidates.len(),
        })?;
        let ordered = order::order(rows, board).ok_or(Rejection::NoGrid {
            candidates: candidates.len(),
        })?;
        let noise =
            noise::board_noise(&raw, &smooth, f64::from(RESPONSE_SIGMA_PX), &ordered, board);
        stray::check(
            refine::refine(&raw, &ordered, board, noise.unwrap_or(0.0)),
            board,
        )
    });
    Detection {
        corners,
        grids: found
            .iter()
            .map(|g| g.cells.values().copied().collect())
            .collect(),
    }
}

/// The one whole grid of `board`'s size inside the image, or why there is none.
fn choose<'a>(
    grids: &'a [Grid],
    board: BoardSize,
    smooth: &FloatImage,
    candidates: usize,
) -> Result<&'a Grid, Rejection> {
    let transposed = BoardSize {
        cols: board.rows,
        rows: board.cols,
    };
    let fits = |g: &&Grid| {
        (g.size == board || g.size == transposed) && g.is_complete() && !g.is_cut(smooth)
    };
    let mut matching = grids.iter().filter(fits);
    match (matching.next(), matching.count()) {
        (Some(grid), 0) => return Ok(grid),
        (Some(_), more) => {
            return Err(Rejection::Ambiguous {
                count: more + 1,
                asked: board,
            });
        }
        (None, _) => {}
    }
    let Some(largest) = grids.first() else {
        return Err(if candidates == 0 {
            Rejection::NoCorners
        } else {
            Rejection::NoGrid { candidates }
        });
    };
    let found = as_asked(largest.size, board);
    Err(if largest.is_cut(smooth) {
        Rejection::CutByBorder {
            found,
            asked: board,
        }
    } else if !largest.is_complete() {
        Rejection::Incomplete {
            found,
            missing: largest.size.corner_count() - largest.cells.len(),
            asked: board,
        }
    } else {
        Rejection::WrongSize {
            found,
            asked: board,
        }
    })
}

/// A grid's size said in the asked board's orientation (a grid's own rows and columns are
/// either way round): the way it fits inside the asked board, and of two that fit, the one
/// as wide or as tall as the board (a board cut by the border is whole the other way);
/// otherwise its longer side along the asked board's longer side.
fn as_asked(size: BoardSize, asked: BoardSize) -> BoardSize {
    let transposed = BoardSize {
        cols: size.rows,
        rows: size.cols,
    };
    let score = |s: BoardSize| {
        let fits = s.cols <= asked.cols && s.rows <= asked.rows;
        let whole_one_way = s.cols == asked.cols || s.rows == asked.rows;
        (fits, fits && whole_one_way)
    };
    let same_way = (size.cols >= size.rows) == (asked.cols >= asked.rows);
    match score(size).cmp(&score(transposed)) {
        std::cmp::Ordering::Greater => size,
        std::cmp::Ordering::Less => transposed,
        std::cmp::Ordering::Equal if same_way => size,
        std::cmp::Ordering::Equal => transposed,
    }
}
