//! The detector on drawn boards with known corners.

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
            let p =
                m * nalgebra::Vector3::new(f64::from(c) * square_px, f64::from(r) * square_px, 1.0);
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

#[test]
fn a_grid_is_said_the_way_it_fits_the_asked_board() {
    let size = |cols, rows| BoardSize { cols, rows };
    let asked = size(9, 6);
    // Three columns of a board cut by the border, whichever way the grid was grown.
    assert_eq!(as_asked(size(3, 6), asked), size(3, 6));
    assert_eq!(as_asked(size(6, 3), asked), size(3, 6));
    // Part of the board fitting only one way round.
    assert_eq!(as_asked(size(4, 8), asked), size(8, 4));
    // Another board: its longer side along the asked one's.
    assert_eq!(as_asked(size(7, 10), asked), size(10, 7));
    assert_eq!(as_asked(size(9, 6), size(8, 6)), size(9, 6));
}
