//! Point correspondences for extrinsic calibration: a rig-frame point (metres) and the
//! raw-image pixel where the camera sees it, read from and written to CSV.
//!
//! The format is the one users type or export from a point picker:
//!
//! ```text
//! x,y,z,u,v
//! 1.9012,0.3270,-0.1500,412.3,301.9
//! ```
//!
//! A header is required, so a file with its columns in another order (or with extra columns
//! such as a `label`) still reads correctly; blank lines and lines starting with `#` are
//! skipped. Errors name the file, line and column (1-based) of the offending field, because a
//! hand-edited file is fixed in an editor, not in a debugger.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// One correspondence: where a point is in the rig frame and where the camera sees it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Correspondence {
    /// Rig frame (x forward, y left, z up), metres.
    pub point_m: [f64; 3],
    /// Raw-image pixel (u right, v down; pixel centres at integers, as OpenCV).
    pub pixel: [f64; 2],
}

/// Why a pairs file could not be read.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum PairsError {
    #[error("{}: {source}", path.display())]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{file}: no header line; the first line must name the columns, e.g. `x,y,z,u,v`")]
    NoHeader { file: String },
    #[error("{file}:{line}: the header has no column `{column}`")]
    MissingColumn {
        file: String,
        line: usize,
        column: &'static str,
    },
    #[error("{file}:{line}:{column}: column `{name}` appears twice in the header")]
    DuplicateColumn {
        file: String,
        line: usize,
        column: usize,
        name: String,
    },
    #[error("{file}:{line}: {found} fields, the header has {expected}")]
    FieldCount {
        file: String,
        line: usize,
        found: usize,
        expected: usize,
    },
    #[error("{file}:{line}:{column}: `{name}` must be a finite number, got {text:?}")]
    BadNumber {
        file: String,
        line: usize,
        column: usize,
        name: &'static str,
        text: String,
    },
    #[error("{file}: not UTF-8 text (at byte {offset})")]
    NotText { file: String, offset: usize },
}

const COLUMNS: [&str; 5] = ["x", "y", "z", "u", "v"];

/// Parses pairs CSV `text`; `file` is the name errors use.
pub fn parse_pairs(text: &str, file: &str) -> Result<Vec<Correspondence>, PairsError> {
    Ok(parse_columns(text, file, &COLUMNS)?
        .into_iter()
        .map(|[x, y, z, u, v]| Correspondence {
            point_m: [x, y, z],
            pixel: [u, v],
        })
        .collect())
}

/// Parses a clicked-pixels CSV (header with `u` and `v`, same rules as pairs): the box
/// corners a user picked in a camera frame.
pub fn parse_pixels(text: &str, file: &str) -> Result<Vec<[f64; 2]>, PairsError> {
    parse_columns(text, file, &["u", "v"])
}

/// Reads a clicked-pixels CSV file (see [`parse_pixels`]).
pub fn read_pixels(path: &Path) -> Result<Vec<[f64; 2]>, PairsError> {
    let (text, file) = read_text(path)?;
    parse_pixels(&text, &file)
}

/// The named numeric `columns` of every data row of a CSV with a header.
fn parse_columns<const N: usize>(
    text: &str,
    file: &str,
    columns: &[&'static str; N],
) -> Result<Vec<[f64; N]>, PairsError> {
    let mut lines = text
        .lines()
        .enumerate()
        .map(|(i, l)| (i + 1, l.trim_end_matches('\r')))
        .filter(|(_, l)| !l.trim().is_empty() && !l.trim_start().starts_with('#'));
    let Some((header_line, header)) = lines.next() else {
        return Err(PairsError::NoHeader { file: file.into() });
    };
    let names: Vec<(usize, String)> = fields(header)
        .map(|(col, f)| (col, f.trim().to_ascii_lowercase()))
        .collect();
    for (i, (col, name)) in names.iter().enumerate() {
        if names[..i].iter().any(|(_, n)| n == name) {
            return Err(PairsError::DuplicateColumn {
                file: file.into(),
                line: header_line,
                column: *col,
                name: name.clone(),
            });
        }
    }
    let mut index = [0usize; N];
    for (slot, &column) in index.iter_mut().zip(columns) {
        *slot = names.iter().position(|(_, n)| n == column).ok_or_else(|| {
            PairsError::MissingColumn {
                file: file.into(),
                line: header_line,
                column,
            }
        })?;
    }
    let mut rows = Vec::new();
    for (line, text) in lines {
        let row: Vec<(usize, &str)> = fields(text).collect();
        if row.len() != names.len() {
            return Err(PairsError::FieldCount {
                file: file.into(),
                line,
                found: row.len(),
                expected: names.len(),
            });
        }
        let mut values = [0.0; N];
        for ((value, &at), &name) in values.iter_mut().zip(&index).zip(columns) {
            let (column, field) = row[at];
            let trimmed = field.trim();
            *value = trimmed
                .parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| PairsError::BadNumber {
                    file: file.into(),
                    line,
                    column,
                    name,
                    text: trimmed.to_string(),
                })?;
        }
        rows.push(values);
    }
    Ok(rows)
}

fn read_text(path: &Path) -> Result<(String, String), PairsError> {
    let bytes = std::fs::read(path).map_err(|source| PairsError::Io {
        path: path.into(),
        source,
    })?;
    let file = path.display().to_string();
    let text = String::from_utf8(bytes).map_err(|e| PairsError::NotText {
        file: file.clone(),
        offset: e.utf8_error().valid_up_to(),
    })?;
    Ok((text, file))
}

/// Reads a pairs CSV file (see the module docs).
pub fn read_pairs(path: &Path) -> Result<Vec<Correspondence>, PairsError> {
    let (text, file) = read_text(path)?;
    parse_pairs(&text, &file)
}

/// The CSV text of `pairs` (header `x,y,z,u,v`; metres to 0.1 mm-free precision, pixels to
/// 1/1000 px), as [`read_pairs`] reads it back.
pub fn format_pairs(pairs: &[Correspondence]) -> String {
    let mut out = String::from("x,y,z,u,v\n");
    for p in pairs {
        let [x, y, z] = p.point_m;
        let [u, v] = p.pixel;
        // Writing to a String cannot fail.
        let _ = writeln!(out, "{x:.6},{y:.6},{z:.6},{u:.3},{v:.3}");
    }
    out
}

/// Writes `pairs` to `path` atomically (see [`format_pairs`]).
pub fn write_pairs(path: &Path, pairs: &[Correspondence]) -> Result<(), scanrig_core::rig::Error> {
    scanrig_core::rig::write_file_atomic(path, format_pairs(pairs).as_bytes())
}

/// The comma-separated fields of `line` with the 1-based character column each starts at.
fn fields(line: &str) -> impl Iterator<Item = (usize, &str)> {
    let mut column = 1;
    line.split(',').map(move |f| {
        let at = column;
        column += f.chars().count() + 1;
        (at, f)
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_columns_by_header_name() {
        let text = "# picked by hand\nu, v ,label,x,y,z\n\n10.5,20,a,1,2,3\n";
        let pairs = parse_pairs(text, "p.csv").expect("valid");
        assert_eq!(
            pairs,
            vec![Correspondence {
                point_m: [1.0, 2.0, 3.0],
                pixel: [10.5, 20.0]
            }]
        );
    }

    #[test]
    fn reads_clicked_pixels() {
        let text = "# frame 12\nu,v\n10,20\n\n# a second one\n30.5,40\n";
        assert_eq!(
            parse_pixels(text, "c.csv").expect("valid"),
            vec![[10.0, 20.0], [30.5, 40.0]]
        );
        let e = parse_pixels("# x\nu,v\n1,zz\n", "c.csv").expect_err("bad");
        assert_eq!(
            e.to_string(),
            "c.csv:3:3: `v` must be a finite number, got \"zz\""
        );
    }

    #[test]
    fn round_trips_through_format() {
        let pairs = vec![Correspondence {
            point_m: [1.25, -0.5, 0.125],
            pixel: [371.5, 12.25],
        }];
        assert_eq!(parse_pairs(&format_pairs(&pairs), "f").expect("ok"), pairs);
    }

    #[test]
    fn errors_name_file_line_and_column() {
        let e = parse_pairs("x,y,z,u,v\n1,2,3,4,5\n1,2,abc,4,5\n", "p.csv").expect_err("bad");
        assert_eq!(
            e.to_string(),
            "p.csv:3:5: `z` must be a finite number, got \"abc\""
        );
        let e = parse_pairs("x,y,z,u\n", "p.csv").expect_err("no v");
        assert_eq!(e.to_string(), "p.csv:1: the header has no column `v`");
        let e = parse_pairs("x,y,z,u,v\n1,2,3,4\n", "p.csv").expect_err("short");
        assert!(e.to_string().starts_with("p.csv:2: 4 fields"), "{e}");
        let e = parse_pairs("1,2,3,4,5\n", "p.csv").expect_err("no header");
        assert!(matches!(e, PairsError::MissingColumn { .. }), "{e}");
        let e = parse_pairs("", "p.csv").expect_err("empty");
        assert!(matches!(e, PairsError::NoHeader { .. }), "{e}");
        let e = parse_pairs("x,y,z,u,v\n1,2,3,4,NaN\n", "p.csv").expect_err("nan");
        assert!(e.to_string().starts_with("p.csv:2:9:"), "{e}");
    }
}
