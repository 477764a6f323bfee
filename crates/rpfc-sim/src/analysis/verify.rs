//! (in progress)
use super::{Analysis, AnalysisError, Verification};
use crate::scenario::Scenario;

/// Placeholder.
pub fn verify(_scenario: &Scenario, _a: &Analysis) -> Result<Vec<Verification>, AnalysisError> {
    Ok(vec![])
}
