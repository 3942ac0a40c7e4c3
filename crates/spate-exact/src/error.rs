//! Error type for invalid parameters.

use std::fmt;

/// Error returned when a solution is constructed with parameters outside its domain of
/// validity (negative depth, non-positive `g`, non-finite input, …).
#[derive(Debug, Clone, PartialEq)]
pub enum ExactError {
    /// A parameter is outside its valid range. `name` is the parameter, `value` what was
    /// given and `valid` a human-readable description of the valid range.
    InvalidParameter {
        /// Parameter name, e.g. `"hl"`.
        name: &'static str,
        /// The value that was passed.
        value: f64,
        /// What would have been valid, e.g. `"finite and > 0"`.
        valid: &'static str,
    },
    /// No steady solution with this discharge: at `x` the specific energy available,
    /// `E − b(x)`, is below the minimum `3d_c/2` (the flow over the bump is choked and a
    /// hydraulic jump would travel upstream).
    Choked {
        /// Where (m): the crest, or the first point found choked.
        x: f64,
        /// `E − b(x)` (m).
        available: f64,
        /// `3d_c/2` (m).
        required: f64,
    },
    /// The radial finite-volume reference failed (non-finite state or too many steps).
    Numerical(String),
}

impl fmt::Display for ExactError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ExactError::InvalidParameter { name, value, valid } => {
                write!(f, "invalid parameter `{name}` = {value}: must be {valid}")
            }
            ExactError::Choked {
                x,
                available,
                required,
            } => write!(
                f,
                "choked flow at x = {x}: specific energy E - b = {available} m is below the minimum 3d_c/2 = {required} m"
            ),
            ExactError::Numerical(msg) => write!(f, "numerical failure: {msg}"),
        }
    }
}

impl std::error::Error for ExactError {}

/// Checks `value` is finite and `> 0`.
pub(crate) fn positive(name: &'static str, value: f64) -> Result<f64, ExactError> {
    if value.is_finite() && value > 0.0 {
        Ok(value)
    } else {
        Err(ExactError::InvalidParameter {
            name,
            value,
            valid: "finite and > 0",
        })
    }
}

/// Checks `value` is finite and `>= 0`.
pub(crate) fn non_negative(name: &'static str, value: f64) -> Result<f64, ExactError> {
    if value.is_finite() && value >= 0.0 {
        Ok(value)
    } else {
        Err(ExactError::InvalidParameter {
            name,
            value,
            valid: "finite and >= 0",
        })
    }
}

/// Checks `value` is finite.
pub(crate) fn finite(name: &'static str, value: f64) -> Result<f64, ExactError> {
    if value.is_finite() {
        Ok(value)
    } else {
        Err(ExactError::InvalidParameter {
            name,
            value,
            valid: "finite",
        })
    }
}
