//! Configuration errors shared by every validated constructor of the crate.

use std::fmt;

/// A parameter that failed validation: which field, what was expected, what was found.
///
/// The message always has the shape ``field `name`: expected …, found …`` so that the
/// command line and the Python bindings can show it to the user unchanged.
#[derive(Debug, Clone, PartialEq)]
pub struct ConfigError {
    /// Dotted name of the offending field, e.g. `fov.range_m` or `edges[2]`.
    pub field: String,
    /// What a valid value looks like.
    pub expected: String,
    /// What was given.
    pub found: String,
}

impl ConfigError {
    /// Builds an error for `field`.
    pub fn new(
        field: impl Into<String>,
        expected: impl Into<String>,
        found: impl fmt::Display,
    ) -> Self {
        Self {
            field: field.into(),
            expected: expected.into(),
            found: found.to_string(),
        }
    }

    /// Prefixes the field name with `prefix.` (used when a nested section is validated).
    pub fn within(mut self, prefix: &str) -> Self {
        self.field = format!("{prefix}.{}", self.field);
        self
    }
}

impl fmt::Display for ConfigError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "field `{}`: expected {}, found {}",
            self.field, self.expected, self.found
        )
    }
}

impl std::error::Error for ConfigError {}

/// Checks that `value` is finite and strictly positive.
pub fn positive(field: &str, value: f64) -> Result<f64, ConfigError> {
    if value.is_finite() && value > 0.0 {
        Ok(value)
    } else {
        Err(ConfigError::new(field, "a finite number > 0", value))
    }
}

/// Checks that `value` is finite and non-negative.
pub fn non_negative(field: &str, value: f64) -> Result<f64, ConfigError> {
    if value.is_finite() && value >= 0.0 {
        Ok(value)
    } else {
        Err(ConfigError::new(field, "a finite number >= 0", value))
    }
}

/// Checks that `value` is finite.
pub fn finite(field: &str, value: f64) -> Result<f64, ConfigError> {
    if value.is_finite() {
        Ok(value)
    } else {
        Err(ConfigError::new(field, "a finite number", value))
    }
}
