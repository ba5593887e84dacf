//! The one error type of `export`: what could not be written, and where.

use std::path::PathBuf;

/// Why an export failed. File errors name the file; shape errors name the sweep or image and
/// the array that does not fit, so a bug upstream is found from the message alone.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ExportError {
    /// Writing an output file failed.
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    /// An input array's length does not match its grid (`what` names the array and its owner).
    #[error("{what}: {found} {unit}, expected {expected}")]
    Shape {
        what: String,
        /// What is counted: `values`, `bytes`, … .
        unit: &'static str,
        expected: usize,
        found: usize,
    },
    /// A count beyond what the output format can store.
    #[error("{what}: {value} is more than {limit}")]
    TooLarge {
        what: String,
        value: usize,
        limit: usize,
    },
    /// A `sensor_msgs/PointCloud2` this module cannot read back (a missing or mistyped field,
    /// data shorter than its header says, big-endian data).
    #[error("PointCloud2: {0}")]
    PointCloud(String),
    /// A `sensor_msgs/Image` whose encoding a writer does not take.
    #[cfg(feature = "rerun")]
    #[error("image encoding {encoding:?} is not supported here (expected one of {expected})")]
    ImageEncoding {
        encoding: String,
        expected: &'static str,
    },
    /// Encoding a PNG failed.
    #[error("{path}: PNG: {source}")]
    Png {
        path: PathBuf,
        source: image::ImageError,
    },
    /// The rerun recording stream could not be opened or refused a log call; `target` is the
    /// .rrd file or viewer address.
    #[cfg(feature = "rerun")]
    #[error("rerun {target}: {source}")]
    Rerun {
        target: String,
        source: Box<dyn std::error::Error + Send + Sync>,
    },
}

impl ExportError {
    /// An I/O error on `path`.
    pub(crate) fn io(path: impl Into<PathBuf>) -> impl FnOnce(std::io::Error) -> Self {
        let path = path.into();
        move |source| ExportError::Io { path, source }
    }

    /// Checks that `what` holds `expected` values.
    pub(crate) fn check_len(
        what: impl FnOnce() -> String,
        expected: usize,
        found: usize,
    ) -> Result<(), Self> {
        if expected == found {
            Ok(())
        } else {
            Err(ExportError::Shape {
                what: what(),
                unit: "values",
                expected,
                found,
            })
        }
    }
}

/// Writes a finished output file in one go; the error names the file.
pub(crate) fn write_file(path: &std::path::Path, bytes: &[u8]) -> Result<(), ExportError> {
    std::fs::write(path, bytes).map_err(ExportError::io(path))
}
