//! The one error of the core: an invalid parameter ([`ParamError`]), and the check every
//! constructor shares ([`positive`]).
//!
//! At the bottom of the core (it imports nothing of it), so the controllers, the
//! observers and the scheduling tables all report a bad parameter the same way without
//! importing each other. Public as `rpfc_core::control::ParamError`, its one path.

use core::fmt;

/// An invalid controller or observer parameter: which one, the value given, what is
/// accepted.
#[derive(Debug, Clone, Copy, PartialEq)]
#[non_exhaustive]
pub struct ParamError {
    /// The parameter's name, as in the scenario file (e.g. `pfc.rise_time`).
    pub field: &'static str,
    /// The value given.
    pub value: f64,
    /// What is accepted (e.g. "a finite number > 0").
    pub expected: &'static str,
}

impl fmt::Display for ParamError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{} = {}: expected {}", self.field, self.value, self.expected)
    }
}

impl core::error::Error for ParamError {}

/// Check `value` is finite and `> 0`.
pub(crate) fn positive(field: &'static str, value: f64) -> Result<f64, ParamError> {
    if value.is_finite() && value > 0.0 {
        Ok(value)
    } else {
        Err(ParamError { field, value, expected: "a finite number > 0" })
    }
}
