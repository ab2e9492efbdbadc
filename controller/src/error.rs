//! The controller crate's one error type: every refusal names the field,
//! the value and what was expected (as `models::ModelError` does).

use crate::profile::ProfileError;

/// Why a controller, a tuning, a problem instance or a measurement cannot be
/// used, or why a controller could not decide.
#[derive(Debug, thiserror::Error)]
pub enum ControllerError {
    /// A value is out of its valid range: a tuning or setting field, a
    /// problem's data, a measured value.
    #[error("`{field}` = {value}: expected {expected}")]
    Invalid {
        /// Path of the field, such as `sqp.tolerance`, `weights.comfort` or
        /// `measurement.temps_k[3]`.
        field: String,
        /// The offending value, in its shortest form.
        value: String,
        /// What a valid value looks like.
        expected: String,
    },
    /// Two sizes that must agree do not.
    #[error("{what}: {found}, expected {expected}")]
    Size {
        /// What was counted, such as `set-point profiles`.
        what: String,
        /// How many there are.
        found: usize,
        /// How many there must be.
        expected: usize,
    },
    /// The network is not valid.
    #[error(transparent)]
    Network(Box<models::ModelError>),
    /// A profile could not be evaluated.
    #[error(transparent)]
    Profile(#[from] ProfileError),
    /// An operation that needs a decision was called before the first one.
    #[error("no decision has been made yet")]
    NoDecision,
}

impl From<models::ModelError> for ControllerError {
    fn from(e: models::ModelError) -> Self {
        ControllerError::Network(Box::new(e))
    }
}

impl ControllerError {
    /// An [`ControllerError::Invalid`] value.
    pub fn invalid(
        field: impl Into<String>,
        value: impl std::fmt::Display,
        expected: impl Into<String>,
    ) -> Self {
        ControllerError::Invalid {
            field: field.into(),
            value: value.to_string(),
            expected: expected.into(),
        }
    }

    /// A [`ControllerError::Size`] mismatch.
    pub fn size(what: impl Into<String>, found: usize, expected: usize) -> Self {
        ControllerError::Size {
            what: what.into(),
            found,
            expected,
        }
    }

    /// The same error with its field placed inside `prefix`: an invalid
    /// `tolerance` of the `sqp` settings becomes `sqp.tolerance`.
    #[must_use]
    pub fn within(self, prefix: &str) -> Self {
        match self {
            ControllerError::Invalid {
                field,
                value,
                expected,
            } => ControllerError::Invalid {
                field: format!("{prefix}.{field}"),
                value,
                expected,
            },
            ControllerError::Size {
                what,
                found,
                expected,
            } => ControllerError::Size {
                what: format!("{prefix}: {what}"),
                found,
                expected,
            },
            other => other,
        }
    }
}

/// Checks that `value` is finite and at least `min` (inclusive).
pub(crate) fn at_least(field: &str, value: f64, min: f64) -> Result<(), ControllerError> {
    if value.is_finite() && value >= min {
        Ok(())
    } else {
        Err(ControllerError::invalid(
            field,
            value,
            format!("a finite number >= {min}"),
        ))
    }
}

/// Checks that `value` is finite and strictly positive.
pub(crate) fn positive(field: &str, value: f64) -> Result<(), ControllerError> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(ControllerError::invalid(
            field,
            value,
            "a finite number > 0",
        ))
    }
}

/// Checks that every value of `values` is finite; names the first that is
/// not as `field[i]`.
pub(crate) fn all_finite(field: &str, values: &[f64]) -> Result<(), ControllerError> {
    match values.iter().position(|v| !v.is_finite()) {
        None => Ok(()),
        Some(i) => Err(ControllerError::invalid(
            format!("{field}[{i}]"),
            values[i],
            "a finite number",
        )),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_nested_field_is_named_by_its_path() {
        let e = ControllerError::invalid("tolerance", 2.0, "a number in (0, 1)").within("sqp");
        assert_eq!(
            e.to_string(),
            "`sqp.tolerance` = 2: expected a number in (0, 1)"
        );
        let e = all_finite("ambient_k", &[1.0, f64::NAN]).expect_err("NaN");
        assert_eq!(
            e.to_string(),
            "`ambient_k[1]` = NaN: expected a finite number"
        );
    }
}
