//! The one field error type shared by every crate of the fleet.

/// An invalid parameter: names the field (with its axis), the offending value and the rule.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{field} = {value}: {reason}")]
pub struct FieldError {
    /// The field, with axis index where it has one, e.g. `q_x[1]` or `tau_bar[0]`.
    pub field: String,
    /// The value that was given (the length, for a dimension mismatch; NaN where no number applies).
    pub value: f64,
    /// What the value must satisfy.
    pub reason: String,
}

impl FieldError {
    /// A new error.
    pub fn new(field: impl Into<String>, value: f64, reason: impl Into<String>) -> Self {
        Self {
            field: field.into(),
            value,
            reason: reason.into(),
        }
    }

    /// The same error with `prefix.` in front of the field name.
    pub fn within(mut self, prefix: &str) -> Self {
        self.field = format!("{prefix}.{}", self.field);
        self
    }
}
