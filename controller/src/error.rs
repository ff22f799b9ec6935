//! Error types of the control core.

use thiserror::Error;

/// An invalid parameter, naming the field (with its axis), the value and the rule.
pub use protocol::FieldError as ParamError;

/// Why a law step produced a zero command instead of the law's output.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Error)]
pub enum StepFault {
    /// A measured position or velocity was NaN or infinite.
    #[error("non-finite measurement {field}[{axis}]")]
    NonFiniteMeasurement {
        /// `"x"` or `"v"`.
        field: &'static str,
        /// The axis.
        axis: usize,
    },
    /// The reference sample was NaN or infinite.
    #[error("non-finite reference x_ref[{axis}]")]
    NonFiniteReference {
        /// The axis.
        axis: usize,
    },
    /// The time was NaN or infinite.
    #[error("non-finite time")]
    NonFiniteTime,
    /// A measurement or reference had the wrong number of axes.
    #[error("{field} has {got} axes, the law has {expected}")]
    DimensionMismatch {
        /// Which input.
        field: &'static str,
        /// The law's dimension.
        expected: usize,
        /// What was given.
        got: usize,
    },
}

/// Check that a per-axis limit vector is finite and strictly positive.
pub(crate) fn check_positive(field: &str, values: &[f64], n: usize) -> Result<(), ParamError> {
    if values.len() != n {
        return Err(ParamError::new(
            field,
            values.len() as f64,
            format!("has {} axes, expected {n}", values.len()),
        ));
    }
    for (i, &v) in values.iter().enumerate() {
        if !v.is_finite() || v <= 0.0 {
            return Err(ParamError::new(
                format!("{field}[{i}]"),
                v,
                "must be finite and > 0",
            ));
        }
    }
    Ok(())
}
