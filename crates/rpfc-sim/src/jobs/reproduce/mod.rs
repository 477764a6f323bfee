//! `rpfc reproduce`: the paper's Section 4 in one call: `fig2` ... `fig7` with all four
//! controllers, figures, tables, claims ([`claims`]), the findings beyond the paper
//! ([`findings`], [`robustness`], [`margins`]), the tuned design beside the paper's
//! ([`tuned`], [`tuned_view`]), and a self-contained HTML page ([`html`]). A job: it may import every layer below the jobs.
//!
//! Layout of the report directory:
//! ```text
//! <preset>/figure.svg, figure.png                 the paper's panel layout
//! <preset>/summary.csv, summary.json              the `rpfc compare` outputs
//! <preset>/<controller>/trace.csv, metrics.json
//! summary.md, summary.csv                         every preset, every controller (and,
//!                                                 in summary.md, the margins table)
//! margins.csv                                     margins at alpha = 0, nominal / fig2 / fig3
//!                                                 (summary.md and index.html also give the
//!                                                 sensor-latency table, [`latency`])
//! claims.md                                       the four claims, PASS / FAIL, and the
//!                                                 findings beyond the paper
//! verification/requirements.toml                  the requirements verified (default: the
//!                                                 shipped classical.toml, [`verification`])
//! verification/<controller>/matrix.csv, ...       `rpfc verify`'s files, per controller
//! tuned/design.toml, tuned/<preset>.toml          the tuned PFC + NDO design (the shipped
//!                                                 examples/scenarios/fig2-tuned.toml) and
//!                                                 each preset flown with it ([`tuned`])
//! tuned/summary.csv, tuned/figure.svg, .png       its runs beside the paper's PFC + NDO
//! tuned/verification/requirements.toml            the headline requirements, and
//! tuned/verification/{paper,tuned}/...            both designs verified against them on fig2
//! index.html                                      all of it, one page, opens from disk
//! provenance.json                                 version, commit, seed, command, date
//! ```

pub mod claims;
pub mod findings;
pub mod html;
pub mod latency;
pub mod margins;
pub mod robustness;
pub mod tuned;
pub mod tuned_view;
pub mod verification;

use std::fmt::Write as _;

use crate::compare::{self, Entry};
use crate::controllers::ControllerKind;
use crate::metrics::Metrics;
use crate::output::{self, OutputError, StagedDir};
use crate::plot::robustness as robustness_plot;
use crate::plot::{self, FigureInput, PlotError};
use crate::scenario::{presets, Scenario, ScenarioError};
use claims::{Claim, PresetRuns};
use html::Provenance;

/// Why a report could not be made.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ReportError {
    /// A preset did not load.
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
    /// A controller could not be built.
    #[error("controller parameters: {0}")]
    Param(rpfc_core::control::ParamError),
    /// Writing failed.
    #[error(transparent)]
    Output(#[from] OutputError),
    /// Drawing failed.
    #[error(transparent)]
    Plot(#[from] PlotError),
    /// A margins analysis failed.
    #[error("margins: {0}")]
    Analysis(String),
    /// A requirements file that does not parse, or whose conditions do not fit fig2.
    #[error("{0}")]
    Requirements(String),
    /// The verification job failed.
    #[error("verification: {0}")]
    Verification(crate::batch::BatchError),
    /// A metric was not finite (never written).
    #[error("{0}: a metric is not finite; nothing was written")]
    NonFinite(String),
}

impl ReportError {
    /// Rename the field of a bad setting as a front end calls it
    /// ([`BatchError::rename_field`](crate::batch::BatchError::rename_field)).
    pub fn rename_field(&mut self, name: &dyn Fn(&str) -> Option<String>) {
        if let ReportError::Verification(e) = self {
            e.rename_field(name);
        }
    }
}

/// One preset's scenario and runs.
pub struct PresetResult {
    /// The scenario.
    pub scenario: Scenario,
    /// One entry per controller.
    pub entries: Vec<Entry>,
}

/// Run every paper preset with every controller (presets in parallel threads; each run
/// is independent and deterministic, so the result does not depend on scheduling).
pub fn run_paper(seed: Option<u64>) -> Result<Vec<PresetResult>, ReportError> {
    run_paper_counted(seed, &std::sync::atomic::AtomicUsize::new(0))
}

/// The number of runs [`run_paper`] makes (presets x controllers), for a progress display.
pub fn paper_runs() -> usize {
    presets::PAPER_FIGURES.len() * ControllerKind::ALL.len()
}

/// [`run_paper`], adding each finished preset's runs to `progress`.
pub fn run_paper_counted(
    seed: Option<u64>,
    progress: &std::sync::atomic::AtomicUsize,
) -> Result<Vec<PresetResult>, ReportError> {
    let scenarios: Vec<Scenario> =
        presets::PAPER_FIGURES.iter().map(|p| Scenario::load(p)).collect::<Result<_, _>>()?;
    let results: Vec<Result<PresetResult, ReportError>> = std::thread::scope(|s| {
        let handles: Vec<_> = scenarios
            .into_iter()
            .map(|sc| {
                s.spawn(move || {
                    let seed = seed.unwrap_or(sc.seed);
                    let entries = compare::compare(&sc, &ControllerKind::ALL, seed).map_err(ReportError::Param)?;
                    progress.fetch_add(entries.len(), std::sync::atomic::Ordering::Relaxed);
                    Ok(PresetResult { scenario: sc, entries })
                })
            })
            .collect();
        handles.into_iter().map(|h| h.join().unwrap_or_else(|p| std::panic::resume_unwind(p))).collect()
    });
    results.into_iter().collect()
}

/// The figure of a set of runs.
pub fn figure_input<'a>(scenario: &Scenario, entries: &'a [Entry]) -> FigureInput<'a> {
    let title = if scenario.description.is_empty() {
        scenario.name.clone()
    } else {
        format!("{} ({})", scenario.description, scenario.name)
    };
    FigureInput {
        title,
        start: 0.0,
        duration: scenario.duration,
        runs: entries.iter().map(|e| (e.kind, &e.run)).collect(),
    }
}

/// Write a comparison under `prefix` of a staged directory (`prefix` may be empty):
/// `<controller>/trace.csv`, `<controller>/metrics.json`, `summary.csv`, `summary.json`,
/// and with `plot` `figure.svg` and `figure.png`. Returns the SVG when drawn.
pub fn write_comparison(
    dir: &StagedDir,
    prefix: &str,
    scenario: &Scenario,
    entries: &[Entry],
    plot: bool,
) -> Result<Option<String>, ReportError> {
    let join = |name: &str| if prefix.is_empty() { name.to_string() } else { format!("{prefix}/{name}") };
    for e in entries {
        dir.write(join(&format!("{}/trace.csv", e.kind.name())), output::trace::trace_csv(&e.run))?;
        dir.write(join(&format!("{}/metrics.json", e.kind.name())), output::trace::metrics_json(&e.metrics))?;
    }
    let rows: Vec<Metrics> = entries.iter().map(|e| e.metrics.clone()).collect();
    dir.write(join("summary.csv"), compare::summary_csv(&rows))?;
    dir.write(join("summary.json"), compare::summary_json(&rows))?;
    if plot {
        let input = figure_input(scenario, entries);
        let svg = plot::figure_svg(&input)?;
        dir.write(join("figure.svg"), &svg)?;
        dir.write(join("figure.png"), plot::figure_png(&input)?)?;
        return Ok(Some(svg));
    }
    Ok(None)
}

/// Everything `rpfc reproduce` writes, in a staged directory, with the verifications of
/// [`verification::run`]; the tuned-design section is computed here ([`tuned::run`] with
/// the shipped design and headline requirements, on all cores). Returns the claims.
pub fn write_report(
    dir: &StagedDir,
    results: &[PresetResult],
    verified: &verification::Verifications,
    provenance: &Provenance,
) -> Result<Vec<Claim>, ReportError> {
    let design = tuned::Design::shipped()?;
    let requirements = verification::Requirements::headline()?;
    let exec = crate::batch::Exec::threads(None);
    let section = tuned::run(results, design, requirements, &exec, &std::sync::atomic::AtomicUsize::new(0))?;
    write_report_with(dir, results, verified, &section, provenance)
}

/// [`write_report`] with the tuned-design section already computed (a front end that
/// shows its progress runs [`tuned::run`] itself).
pub fn write_report_with(
    dir: &StagedDir,
    results: &[PresetResult],
    verified: &verification::Verifications,
    tuned: &tuned::TunedSection,
    provenance: &Provenance,
) -> Result<Vec<Claim>, ReportError> {
    // figures are the slow part: draw the presets in parallel
    let svgs: Vec<Result<Option<String>, ReportError>> = std::thread::scope(|s| {
        let handles: Vec<_> = results
            .iter()
            .map(|r| s.spawn(move || write_comparison(dir, &r.scenario.name, &r.scenario, &r.entries, true)))
            .collect();
        handles.into_iter().map(|h| h.join().unwrap_or_else(|p| std::panic::resume_unwind(p))).collect()
    });
    let svgs: Vec<String> = svgs.into_iter().map(|r| r.map(Option::unwrap_or_default)).collect::<Result<_, _>>()?;
    let runs: Vec<PresetRuns> =
        results.iter().map(|r| PresetRuns { scenario: &r.scenario, entries: &r.entries }).collect();
    let claims = claims::evaluate(&runs);
    let margins = margins::paper_margins()?;
    let robust = robustness::run()?;
    let latency = latency::run()?;
    let mut findings = findings::findings(&runs);
    findings.extend(margins::delay_finding(&margins));
    findings.extend(latency::finding(&latency));
    findings.extend(robust.findings());
    findings.extend(verified.finding());
    findings.extend(tuned.findings());
    verified.write(dir)?;
    let tuned_svg = tuned_view::write(tuned, results, dir)?;
    dir.write("robustness.csv", robust.csv())?;
    dir.write("robustness.svg", robustness_plot::svg(&robust.scan)?)?;
    dir.write("robustness.png", robustness_plot::png(&robust.scan)?)?;
    for (name, toml) in &robust.files {
        dir.write(format!("robustness/{name}.toml"), toml)?;
    }
    let all: Vec<Metrics> = results.iter().flat_map(|r| r.entries.iter().map(|e| e.metrics.clone())).collect();
    dir.write("summary.csv", compare::summary_csv(&all))?;
    let mut summary_md = summary_markdown(results);
    summary_md.push_str(&margins::margins_markdown(&margins));
    summary_md.push_str(&latency::markdown(&latency));
    summary_md.push_str(&robust.markdown());
    summary_md.push_str(&verified.markdown());
    summary_md.push_str(&tuned_view::markdown(tuned));
    dir.write("summary.md", summary_md)?;
    dir.write("margins.csv", margins::margins_csv(&margins))?;
    let mut claims_md = claims::claims_markdown(&claims);
    claims_md.push_str(&findings::findings_markdown(&findings));
    dir.write("claims.md", claims_md)?;
    // the scenario files of failing cells are listed by each verification's index.html
    let mut files: Vec<String> = dir.files().into_iter().filter(|f| !is_case_file(f)).collect();
    files.push("index.html".into());
    files.sort();
    let sections = [
        html::Section { id: "margins", title: "Stability margins", html: margins::margins_section_html(&margins) },
        html::Section { id: "latency", title: "Sensor latency", html: latency::html(&latency) },
        html::Section { id: "robustness", title: "Robustness beyond the paper", html: robust.html() },
        html::Section { id: "verification", title: "Verification against the requirements", html: verified.html() },
        html::Section { id: "tuned", title: "Tuned design", html: tuned_view::html(tuned, &tuned_svg) },
    ];
    dir.write("index.html", html::index_html(results, &svgs, &claims, &findings, &sections, provenance, &files))?;
    dir.write("provenance.json", provenance.json())?;
    Ok(claims)
}

/// `verification/<controller>/cases/...`, `tuned/verification/<design>/cases/...`.
fn is_case_file(f: &str) -> bool {
    let parts: Vec<&str> = f.split('/').collect();
    let parts = if parts.first() == Some(&"tuned") { &parts[1..] } else { &parts[..] };
    parts.len() > 3 && parts[0] == "verification" && parts[2] == "cases"
}

/// `summary.md`: per preset, the metrics table of every controller.
pub fn summary_markdown(results: &[PresetResult]) -> String {
    let mut out = String::from("# rpfc reproduce: the paper's Section 4\n");
    for r in results {
        let rows: Vec<Metrics> = r.entries.iter().map(|e| e.metrics.clone()).collect();
        let _ = write!(out, "\n## {}\n\n{}\n\n{}", r.scenario.name, r.scenario.description, compare::table(&rows));
    }
    out
}
