//! Validation errors for parameters and inputs.

use thiserror::Error;

/// A parameter or input that failed validation. Every variant names the field
/// (as a dotted path such as `tensioner.arm_length`) and carries the offending
/// value, so the message alone says what to fix.
#[derive(Debug, Clone, PartialEq, Error)]
#[non_exhaustive]
pub enum ParamError {
    /// NaN or infinite.
    #[error("{field} = {value}: must be finite")]
    NotFinite { field: String, value: f64 },
    /// Zero or negative where only a positive value makes sense.
    #[error("{field} = {value}: must be positive")]
    NotPositive { field: String, value: f64 },
    /// Negative where zero is allowed.
    #[error("{field} = {value}: must not be negative")]
    Negative { field: String, value: f64 },
    /// Finite and of the right sign, but outside what the model supports.
    #[error("{field} = {value}: {reason}")]
    OutOfRange {
        field: String,
        value: f64,
        reason: String,
    },
}

/// Checks `value` is finite and strictly positive.
pub(crate) fn positive(field: &str, value: f64) -> Result<(), ParamError> {
    finite(field, value)?;
    if value <= 0.0 {
        return Err(ParamError::NotPositive {
            field: field.into(),
            value,
        });
    }
    Ok(())
}

/// Checks `value` is finite and not negative.
pub(crate) fn non_negative(field: &str, value: f64) -> Result<(), ParamError> {
    finite(field, value)?;
    if value < 0.0 {
        return Err(ParamError::Negative {
            field: field.into(),
            value,
        });
    }
    Ok(())
}

/// Checks `value` is finite.
pub(crate) fn finite(field: &str, value: f64) -> Result<(), ParamError> {
    if !value.is_finite() {
        return Err(ParamError::NotFinite {
            field: field.into(),
            value,
        });
    }
    Ok(())
}

/// Builds an [`ParamError::OutOfRange`].
pub(crate) fn out_of_range(field: &str, value: f64, reason: impl Into<String>) -> ParamError {
    ParamError::OutOfRange {
        field: field.into(),
        value,
        reason: reason.into(),
    }
}
