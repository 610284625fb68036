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
            expected: tidy_numbers(&expected.into()),
            found: tidy_numbers(&found.to_string()),
        }
    }

    /// Prefixes the field name with `prefix.` (used when a nested section is validated).
    pub fn within(mut self, prefix: &str) -> Self {
        self.field = format!("{prefix}.{}", self.field);
        self
    }
}

/// `text` with every decimal number of more than 20 characters (what `{}` makes of 1e300 or
/// 7e-301: hundreds of digits) written in exponent form, `1e300`, `7e-301`; the value is the
/// same to the last bit. Digit strings of up to 20 characters (any `u64`) stay as they are.
pub fn tidy_numbers(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    let mut run = String::new();
    let flush = |run: &mut String, out: &mut String| {
        let long = run.len() > 20 && (run.contains('.') || run.len() > 24);
        match run.parse::<f64>() {
            Ok(v) if long => out.push_str(&format!("{v:e}")),
            _ => out.push_str(run),
        }
        run.clear();
    };
    for c in text.chars() {
        if c.is_ascii_digit() || c == '.' {
            run.push(c);
        } else {
            flush(&mut run, &mut out);
            out.push(c);
        }
    }
    flush(&mut run, &mut out);
    out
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn long_numbers_are_written_in_exponent_form_with_the_same_value() {
        let e = ConfigError::new("spacing_m", format!("at least {} m", 1e-300), 1e300);
        assert_eq!(e.found, "1e300");
        assert_eq!(e.expected, "at least 1e-300 m");
        let d = 0.7071067811865476e-300;
        let e = ConfigError::new("x", "y", format!("a side distance of {d} m"));
        assert_eq!(e.found, format!("a side distance of {d:e} m"));
        assert_eq!(
            e.found.split(' ').nth(4).unwrap().parse::<f64>().unwrap(),
            d
        );
        // Ordinary numbers, integers up to u64::MAX and text stay as they are.
        let e = ConfigError::new("robots", "between 1 and 10000000", u64::MAX);
        assert_eq!(e.found, "18446744073709551615");
        assert_eq!(e.expected, "between 1 and 10000000");
        assert_eq!(
            tidy_numbers("0.1 s, 2.5e-3, v1.2.3"),
            "0.1 s, 2.5e-3, v1.2.3"
        );
    }
}
