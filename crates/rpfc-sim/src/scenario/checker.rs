//! The checks every scenario field goes through: finite, within its documented range,
//! and a one-line error naming the field, the value and what is accepted.

use super::error::{clip, num, MAX_VALUE_CHARS};
use super::ScenarioError;

/// A bound of an accepted interval.
#[derive(Clone, Copy)]
pub(super) enum B {
    /// Included.
    In(f64),
    /// Excluded.
    Ex(f64),
}

pub(super) struct Checker<'a> {
    pub(super) origin: &'a str,
}

impl Checker<'_> {
    pub(super) fn fail(&self, field: &str, value: impl std::fmt::Display, expected: &str) -> ScenarioError {
        ScenarioError::Invalid {
            origin: self.origin.to_string(),
            field: field.to_string(),
            value: clip(&value.to_string(), MAX_VALUE_CHARS),
            expected: expected.to_string(),
        }
    }
    /// `v` finite and within `[lo, hi]` (each bound included or not); `unit` ends the
    /// message.
    pub(super) fn range(&self, field: &str, v: f64, lo: B, hi: B, unit: &str) -> Result<f64, ScenarioError> {
        let above = match lo {
            B::In(l) => v >= l,
            B::Ex(l) => v > l,
        };
        let below = match hi {
            B::In(h) => v <= h,
            B::Ex(h) => v < h,
        };
        if v.is_finite() && above && below {
            return Ok(v);
        }
        let (open, l) = match lo {
            B::In(l) => ('[', l),
            B::Ex(l) => ('(', l),
        };
        let (close, h) = match hi {
            B::In(h) => (']', h),
            B::Ex(h) => (')', h),
        };
        let unit = if unit.is_empty() { String::new() } else { format!(" {unit}") };
        Err(self.fail(field, num(v), &format!("a number in {open}{}, {}{close}{unit}", num(l), num(h))))
    }
    /// `v` finite with `|v| <= max`.
    pub(super) fn within(&self, field: &str, v: f64, max: f64, unit: &str) -> Result<f64, ScenarioError> {
        if v.is_finite() && v.abs() <= max {
            Ok(v)
        } else {
            let unit = if unit.is_empty() { String::new() } else { format!(" {unit}") };
            Err(self.fail(field, num(v), &format!("a number within ±{}{unit}", num(max))))
        }
    }
    /// `v` in (0, max].
    pub(super) fn positive(&self, field: &str, v: f64, max: f64, unit: &str) -> Result<f64, ScenarioError> {
        self.range(field, v, B::Ex(0.0), B::In(max), unit)
    }
    /// A relative uncertainty: in (-1, 10].
    pub(super) fn fraction(&self, field: &str, v: f64) -> Result<f64, ScenarioError> {
        if v.is_finite() && v > -1.0 && v <= 10.0 {
            Ok(v)
        } else {
            Err(self.fail(field, num(v), "a fraction in (-1, 10] (e.g. 0.3 for +30 %)"))
        }
    }
    /// A label: no control characters, at most `max` characters.
    pub(super) fn label(&self, field: &str, s: &str, max: usize) -> Result<(), ScenarioError> {
        let n = s.chars().count();
        if n > max {
            return Err(self.fail(
                field,
                format!("{:?} ({n} characters)", clip(s, 40)),
                &format!("at most {max} characters"),
            ));
        }
        if s.chars().any(crate::text::is_hazard) {
            return Err(self.fail(field, format!("{:?}", clip(s, 60)), "text without control characters (one line)"));
        }
        Ok(())
    }
}
