//! The one error type of `rig`: what went wrong, in which field, at which line, in which file.
//!
//! A calibration file is edited by hand and produced by tools, so every message must let a
//! user find the offending spot: a field path such as `camera.fx` for bad values, a line for
//! syntax errors, and the file path when the text came from disk.

use std::fmt;
use std::path::{Path, PathBuf};

/// An error reading, validating or writing rig parameters.
#[derive(Debug)]
pub struct Error {
    path: Option<PathBuf>,
    kind: ErrorKind,
}

/// What kind of error, with its details.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ErrorKind {
    /// Reading or writing the file failed.
    #[error("{0}")]
    Io(#[source] std::io::Error),
    /// The text is not valid TOML.
    #[error("{}{message}", line_prefix(*.line))]
    Syntax {
        line: Option<usize>,
        message: String,
    },
    /// A field is missing, unknown, of the wrong type or has a nonsense value.
    #[error("{}{field}: {message}", line_prefix(*.line))]
    Field {
        /// Dotted path from the document root, e.g. `camera.fx` or `camera_matrix.data`.
        field: String,
        message: String,
        line: Option<usize>,
    },
    /// Serialising to TOML failed (not expected for validated values).
    #[error("cannot write TOML: {0}")]
    TomlWrite(#[source] toml::ser::Error),
    /// The text is not valid YAML or does not have the expected shape (serde_norway's message
    /// names the field and the line).
    #[error("{0}")]
    Yaml(#[source] serde_norway::Error),
}

/// The 1-based line of byte `offset` in `text`, for errors that know an offset.
pub(crate) fn line_at(text: &[u8], offset: usize) -> usize {
    let start = offset.min(text.len());
    text[..start].iter().filter(|&&b| b == b'\n').count() + 1
}

fn line_prefix(line: Option<usize>) -> String {
    line.map(|n| format!("line {n}: ")).unwrap_or_default()
}

impl Error {
    /// A nonsense or missing value in `field` (a dotted path relative to the caller's value).
    pub fn field(field: impl Into<String>, message: impl Into<String>) -> Self {
        ErrorKind::Field {
            field: field.into(),
            message: message.into(),
            line: None,
        }
        .into()
    }

    /// Places a field error inside the section `prefix`, so `fx` becomes `camera.fx` (and
    /// an index `[2]` within `colors` becomes `colors[2]`); the validators of each type name
    /// their own fields and the caller says where they sit.
    pub fn within(self, prefix: &str) -> Self {
        self.rename_field(|field| {
            let separator = if field.starts_with('[') { "" } else { "." };
            format!("{prefix}{separator}{field}")
        })
    }

    /// Rewrites the field path of a field error, e.g. from the model's names to the names a
    /// foreign file format uses for the same value.
    pub(crate) fn rename_field(mut self, rename: impl FnOnce(&str) -> String) -> Self {
        if let ErrorKind::Field { field, .. } = &mut self.kind {
            *field = rename(field);
        }
        self
    }

    /// Records the file the text came from (kept if one is already set).
    pub fn in_file(mut self, path: &Path) -> Self {
        self.path.get_or_insert_with(|| path.to_path_buf());
        self
    }

    /// What went wrong.
    pub fn kind(&self) -> &ErrorKind {
        &self.kind
    }

    /// The file the error is about, when the text came from disk.
    pub fn path(&self) -> Option<&Path> {
        self.path.as_deref()
    }

    /// The dotted path of the offending field, for errors about one field.
    pub fn field_path(&self) -> Option<&str> {
        match &self.kind {
            ErrorKind::Field { field, .. } => Some(field),
            _ => None,
        }
    }
}

impl From<ErrorKind> for Error {
    fn from(kind: ErrorKind) -> Self {
        Error { path: None, kind }
    }
}

impl From<serde_norway::Error> for Error {
    fn from(e: serde_norway::Error) -> Self {
        ErrorKind::Yaml(e).into()
    }
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if let Some(path) = &self.path {
            write!(f, "{}: ", path.display())?;
        }
        self.kind.fmt(f)
    }
}

impl std::error::Error for Error {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        std::error::Error::source(&self.kind)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn error_can_cross_threads_and_into_anyhow() {
        fn assert_send_sync<T: Send + Sync + 'static>() {}
        assert_send_sync::<Error>();
    }

    #[test]
    fn display_puts_file_then_line_then_field() {
        let e = Error::from(ErrorKind::Field {
            field: "fx".into(),
            message: "focal length must be positive, got -3".into(),
            line: Some(7),
        })
        .within("camera")
        .in_file(Path::new("/tmp/calib.toml"));
        assert_eq!(
            e.to_string(),
            "/tmp/calib.toml: line 7: camera.fx: focal length must be positive, got -3"
        );
        assert_eq!(e.field_path(), Some("camera.fx"));
        assert_eq!(e.path(), Some(Path::new("/tmp/calib.toml")));
    }
}
