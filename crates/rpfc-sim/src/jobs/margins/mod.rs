//! The margins job: one operating point, as `rpfc margins` (one controller, one
//! `--alpha`) and Python's `rpfc.margins` compute it (one function, so both front ends
//! give the same `margins.json`), and the files of a point and of a sweep with their
//! figures (the job draws them: the analysis below it knows no figure); a sweep's
//! `summary.md` with its worst cases ([`summary_md`], [`worst_cases`]) and the
//! `--require-*` thresholds ([`Requirements`], shorthands of the one requirement type).

mod requirements;
mod run;
mod summary;

pub use requirements::Requirements;
pub use run::{run, Job, MarginsError, Outcome};
pub use summary::{summary_md, worst_cases, Worst};

use crate::analysis::breaks::BreakPoint;
use crate::analysis::{self, files, Analysis, AnalysisError, Margins};
use crate::scenario::Scenario;

/// What to compute at the operating point.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct PointOptions {
    /// Where the loop is broken.
    pub at: BreakPoint,
    /// Also fly the nonlinear loop: the 0.8x / 1.25x checks and the bisected margins
    /// (`verification`, `nonlinear_margins`), perturbed at the break point (the plant
    /// input or one measurement; not `sensors`: [`analysis::verify::check_break`]).
    pub verify: bool,
}

/// The linear analysis of `kind` at the command `alpha` (deg) with its extras (sensitivity,
/// noise prediction) and, with `verify`, the nonlinear checks; the margins as written to
/// `margins.json`.
///
/// # Errors
/// `verify` at the multi-loop break `sensors` (before any analysis), and the analysis'
/// own errors.
pub fn point(
    scenario: &Scenario,
    kind: crate::controllers::ControllerKind,
    alpha: f64,
    options: PointOptions,
) -> Result<(Analysis, Margins), AnalysisError> {
    if options.verify {
        analysis::verify::check_break(options.at)?;
    }
    let a = analysis::analyze_loop(scenario, kind, alpha, &analysis::Options { at: options.at, extras: true })?;
    let mut m = a.margins.clone();
    if options.verify {
        m.verification = Some(analysis::verify::verify(scenario, &a)?);
        m.nonlinear_margins = analysis::verify::bisect(scenario, &scenario.plant(), &a)?;
    }
    Ok((a, m))
}

/// The files of one operating point: `margins.json` (from `m`, which may carry a
/// verification), and for a feasible trim `loop.json`, `sensitivity.csv` with its figure,
/// `freq.csv` and the Bode, Nichols and Nyquist figures (SVG and PNG).
pub fn single_point_files(a: &Analysis, m: &Margins) -> Result<Vec<(&'static str, Vec<u8>)>, crate::plot::PlotError> {
    use crate::plot::margins as mp;
    let mut out = vec![("margins.json", files::margins_json(m).into_bytes())];
    let broken = m.loop_at.parse::<BreakPoint>().map_or("the plant input", |b| b.describe());
    if let (None, Some(model)) = (&a.linear, &a.model) {
        out.push(("loop.json", files::mimo_loop_json(model).into_bytes()));
    }
    if let Some(s) = &a.sensitivity {
        out.push(("sensitivity.csv", files::sensitivity_csv(s).into_bytes()));
        let kind = m.controller.parse().unwrap_or(crate::controllers::ControllerKind::PfcNdo);
        let fig = crate::plot::sensitivity::SensitivityFigure {
            title: format!("{} / {} at alpha = {} deg: sensitivity at {broken}", m.scenario, kind.label(), m.alpha),
            sensitivity: s,
            margins: m,
        };
        out.push(("sensitivity.svg", crate::plot::sensitivity::sensitivity_svg(&fig)?.into_bytes()));
        out.push(("sensitivity.png", crate::plot::sensitivity::sensitivity_png(&fig)?));
    }
    if let (Some(linear), Some(resp)) = (&a.linear, &a.response) {
        out.push(("loop.json", files::loop_json(linear).into_bytes()));
        out.push(("freq.csv", files::freq_csv(resp).into_bytes()));
        let kind = m.controller.parse().unwrap_or(crate::controllers::ControllerKind::PfcNdo);
        let fig = mp::LoopFigure {
            title: format!("{} / {} at alpha = {} deg: loop broken at {broken}", m.scenario, kind.label(), m.alpha),
            controller: kind,
            response: resp,
            margins: m,
        };
        out.push(("bode.svg", mp::bode_svg(&fig)?.into_bytes()));
        out.push(("bode.png", mp::bode_png(&fig)?));
        out.push(("nichols.svg", mp::nichols_svg(&fig)?.into_bytes()));
        out.push(("nichols.png", mp::nichols_png(&fig)?));
        out.push(("nyquist.svg", mp::nyquist_svg(&fig)?.into_bytes()));
        out.push(("nyquist.png", mp::nyquist_png(&fig)?));
    }
    Ok(out)
}

/// The files of a sweep: `margins.csv` and the sweep figure (`summary.md` is written by
/// the caller, with its requirements).
pub fn sweep_files(scenario: &str, rows: &[Margins]) -> Result<Vec<(&'static str, Vec<u8>)>, crate::plot::PlotError> {
    use crate::plot::margins as mp;
    let title = format!("{scenario}: stability margins against the command (loop broken at the plant input)");
    Ok(vec![
        ("margins.csv", files::margins_csv(rows).into_bytes()),
        ("margins.svg", mp::sweep_svg(&title, rows)?.into_bytes()),
        ("margins.png", mp::sweep_png(&title, rows)?),
    ])
}
