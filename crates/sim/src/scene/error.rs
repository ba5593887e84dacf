//! [`SceneError`]: what is wrong with a scene, in which field, at which line, in which file.
//!
//! Scene files are written by hand; an error must point at the spot (`surface[3].box.size_m[1]`,
//! line 42) so the user can fix it without reading the source. It is the calibration file's
//! error type ([`scanrig_core::rig::Error`]): both are hand-edited TOML with the same needs.

pub use scanrig_core::rig::{Error as SceneError, ErrorKind as SceneErrorKind};

/// Checks shared by the validators; each names the field it checks.
pub(crate) mod check {
    use super::SceneError;

    pub(crate) fn finite(field: &str, values: &[f64]) -> Result<(), SceneError> {
        match values.iter().position(|v| !v.is_finite()) {
            None => Ok(()),
            Some(_) if values.len() == 1 => Err(SceneError::field(field, "must be finite")),
            Some(i) => Err(SceneError::field(format!("{field}[{i}]"), "must be finite")),
        }
    }

    pub(crate) fn positive(field: &str, values: &[f64]) -> Result<(), SceneError> {
        finite(field, values)?;
        match values.iter().position(|&v| v <= 0.0) {
            None => Ok(()),
            Some(i) => {
                let name = if values.len() == 1 {
                    field.to_string()
                } else {
                    format!("{field}[{i}]")
                };
                Err(SceneError::field(
                    name,
                    format!("must be positive, got {}", values[i]),
                ))
            }
        }
    }

    pub(crate) fn non_negative(field: &str, value: f64) -> Result<(), SceneError> {
        finite(field, &[value])?;
        if value < 0.0 {
            return Err(SceneError::field(
                field,
                format!("must not be negative, got {value}"),
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    use std::path::Path;

    #[test]
    fn display_puts_file_then_field() {
        let e = SceneError::field("size_m[1]", "must be positive, got -1")
            .within("surface[3].box")
            .in_file(Path::new("/tmp/scene.toml"));
        assert_eq!(
            e.to_string(),
            "/tmp/scene.toml: surface[3].box.size_m[1]: must be positive, got -1"
        );
        assert_eq!(
            SceneError::field("[2]", "x").within("colors").field_path(),
            Some("colors[2]")
        );
    }

    #[test]
    fn checks_name_the_element() {
        let e = check::positive("size_m", &[1.0, 0.0]).expect_err("zero");
        assert_eq!(e.field_path(), Some("size_m[1]"));
        let e = check::finite("square_m", &[f64::NAN]).expect_err("nan");
        assert_eq!(e.field_path(), Some("square_m"));
        assert!(check::non_negative("margin_m", -0.1).is_err());
    }
}
