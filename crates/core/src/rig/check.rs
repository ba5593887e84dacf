//! Value checks shared by the `validate` methods, so every type words its errors the same way
//! and names the field it rejects.

use super::Error;

/// Rejects NaN and infinities, which TOML (`nan`, `inf`) and YAML (`.nan`) can both spell.
pub(crate) fn finite(field: &str, value: f64) -> Result<(), Error> {
    if value.is_finite() {
        Ok(())
    } else {
        Err(Error::field(
            field,
            format!("must be a finite number, got {value}"),
        ))
    }
}

/// [`finite`] for every element, naming the element (`distortion[2]`).
pub(crate) fn all_finite(field: &str, values: &[f64]) -> Result<(), Error> {
    values
        .iter()
        .enumerate()
        .try_for_each(|(i, &v)| finite(&format!("{field}[{i}]"), v))
}

/// A finite value greater than zero; `what` says what the value is, for the message.
pub(crate) fn positive(field: &str, what: &str, value: f64) -> Result<(), Error> {
    finite(field, value)?;
    if value > 0.0 {
        Ok(())
    } else {
        Err(Error::field(
            field,
            format!("{what} must be positive, got {value}"),
        ))
    }
}

/// A finite value that is zero or more.
pub(crate) fn non_negative(field: &str, what: &str, value: f64) -> Result<(), Error> {
    finite(field, value)?;
    if value >= 0.0 {
        Ok(())
    } else {
        Err(Error::field(
            field,
            format!("{what} must not be negative, got {value}"),
        ))
    }
}
