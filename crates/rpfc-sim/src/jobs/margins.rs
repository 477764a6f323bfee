//! The margins of one operating point, as `rpfc margins` (one controller, one `--alpha`)
//! and Python's `rpfc.margins` compute them: one function, so both front ends give the
//! same `margins.json`.

use crate::analysis::breaks::BreakPoint;
use crate::analysis::{self, Analysis, AnalysisError, Margins};
use crate::scenario::Scenario;

/// What to compute at the operating point.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct PointOptions {
    /// Where the loop is broken.
    pub at: BreakPoint,
    /// Also fly the nonlinear loop: the 0.8x / 1.25x checks and the bisected margins
    /// (`verification`, `nonlinear_margins`); at the plant input only.
    pub verify: bool,
}

/// The linear analysis of `kind` at the command `alpha` (deg) with its extras (sensitivity,
/// noise prediction) and, with `verify`, the nonlinear checks; the margins as written to
/// `margins.json`.
///
/// # Errors
/// `verify` away from the plant input, and the analysis' own errors.
pub fn point(
    scenario: &Scenario,
    kind: crate::controllers::ControllerKind,
    alpha: f64,
    options: PointOptions,
) -> Result<(Analysis, Margins), AnalysisError> {
    if options.verify && options.at != BreakPoint::PlantInput {
        return Err(AnalysisError::Batch(
            "--verify: the nonlinear checks perturb the plant input; use --loop plant-input".into(),
        ));
    }
    let a = analysis::analyze_loop(scenario, kind, alpha, &analysis::Options { at: options.at, extras: true })?;
    let mut m = a.margins.clone();
    if options.verify {
        m.verification = Some(analysis::verify::verify(scenario, &a)?);
        m.nonlinear_margins = analysis::verify::bisect(scenario, &scenario.plant(), &a)?;
    }
    Ok((a, m))
}
