//! [`ConfigError`]: a rig config that cannot be used, said so that the user finds the spot —
//! the file, the line when the parser knows it, the field's dotted path, what is wrong.

use std::fmt;
use std::ops::Range;
use std::path::{Path, PathBuf};

/// See the module docs. Displays as `FILE: line N: FIELD: MESSAGE`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ConfigError {
    /// The file the text came from, once known.
    pub path: Option<PathBuf>,
    /// 1-based; `None` for checks made after parsing, which name the field instead.
    pub line: Option<usize>,
    /// The dotted path of the offending field (`servo.protocol`); empty for the whole file.
    pub field: String,
    pub message: String,
}

impl ConfigError {
    /// A value of `field` that its type allows but the recorder cannot use.
    pub(super) fn field(field: &str, message: &str) -> Self {
        Self {
            path: None,
            line: None,
            field: field.into(),
            message: message.into(),
        }
    }

    /// The file could not be read.
    pub(super) fn io(path: &Path, error: &std::io::Error) -> Self {
        Self {
            path: Some(path.to_path_buf()),
            line: None,
            field: String::new(),
            message: error.to_string(),
        }
    }

    /// The text is not TOML.
    pub(super) fn syntax(text: &str, error: &toml::de::Error) -> Self {
        Self {
            path: None,
            line: line_of(text, error.span()),
            field: String::new(),
            message: error.message().to_string(),
        }
    }

    /// A field that is unknown, missing, of the wrong type or an unknown choice. serde reports
    /// a missing field at its table (`servo: missing field `port``); it is moved to the field
    /// itself (`servo.port: missing field`) so every error starts with the offending field.
    pub(super) fn from_field(
        text: &str,
        error: serde_path_to_error::Error<toml::de::Error>,
    ) -> Self {
        let table = match error.path().to_string() {
            root if root == "." => String::new(),
            path => path,
        };
        let inner = error.into_inner();
        let missing = inner
            .message()
            .strip_prefix("missing field `")
            .and_then(|rest| rest.strip_suffix('`'));
        let (field, message) = match missing {
            Some(name) if table.is_empty() => (name.to_string(), "missing field".to_string()),
            Some(name) => (format!("{table}.{name}"), "missing field".to_string()),
            None => (table, inner.message().to_string()),
        };
        Self {
            path: None,
            line: line_of(text, inner.span()),
            field,
            message,
        }
    }

    /// Records the file the text came from.
    pub(super) fn in_file(mut self, path: &Path) -> Self {
        self.path = Some(path.to_path_buf());
        self
    }
}

impl fmt::Display for ConfigError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if let Some(path) = &self.path {
            write!(f, "{}: ", path.display())?;
        }
        if let Some(line) = self.line {
            write!(f, "line {line}: ")?;
        }
        if !self.field.is_empty() {
            write!(f, "{}: ", self.field)?;
        }
        f.write_str(&self.message)
    }
}

impl std::error::Error for ConfigError {}

/// The 1-based line where `span` starts.
fn line_of(text: &str, span: Option<Range<usize>>) -> Option<usize> {
    let start = span?.start.min(text.len());
    Some(
        text.as_bytes()[..start]
            .iter()
            .filter(|&&b| b == b'\n')
            .count()
            + 1,
    )
}
