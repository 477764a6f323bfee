//! The tuned-design section of `rpfc reproduce`: the PFC + NDO design that `rpfc tune`
//! found against `examples/requirements/headline.toml` (docs/tuning.md, "Measured: the
//! headline"), shipped as `examples/scenarios/fig2-tuned.toml` ([`DESIGN`], compiled in),
//! beside the paper's tuning:
//!
//! - flown on each of fig2 ... fig7: the preset with its `[pfc]` and `[ndo]` tables
//!   replaced by the design file's ([`Design::apply`]; everything else the preset's), on
//!   the preset's noise seed, against the paper's PFC + NDO run of the same preset (the
//!   one of the presets' tables);
//! - verified against the headline requirements ([`HEADLINE`], compiled in) by the one
//!   verification job ([`crate::jobs::verify`], on the batch engine), the tuned design on
//!   fig2 with the design's tables and the paper's tuning on fig2, every condition of the
//!   file;
//! - the findings ([`TunedSection::findings`]): what tuning bought and what it cost, each
//!   number computed here from the runs and the two verifications.
//!
//! Nothing of the design is written here: a re-tuned file with the same tables changes
//! every number of the section. The presentation (Markdown, HTML, the files under
//! `tuned/`, the figure) is the sibling `tuned_view`.

use std::sync::atomic::AtomicUsize;

use crate::batch::{invalid, Exec};
use crate::compare::{self, Entry};
use crate::controllers::ControllerKind;
use crate::jobs::reproduce::findings::Finding;
use crate::jobs::reproduce::verification::Requirements;
use crate::jobs::reproduce::{PresetResult, ReportError};
use crate::jobs::verify::{self, per_requirement, Verification};
use crate::metrics::Metrics;
use crate::requirements::{Metric, RunMetric, Value};
use crate::scenario::{replace, Scenario};

/// The tuned design: `examples/scenarios/fig2-tuned.toml` (fig2 with the `[pfc]` and
/// `[ndo]` tables of the headline tuning's `tuned.toml`). Only those two tables are used.
pub const DESIGN: &str = include_str!("../../../../../examples/scenarios/fig2-tuned.toml");

/// Where [`DESIGN`] comes from, as the report names it.
pub const DESIGN_SOURCE: &str = "examples/scenarios/fig2-tuned.toml";

/// The requirements the design was tuned against: `examples/requirements/headline.toml`.
pub const HEADLINE: &str = include_str!("../../../../../examples/requirements/headline.toml");

/// Where [`HEADLINE`] comes from, as the report names it.
pub const HEADLINE_SOURCE: &str = "examples/requirements/headline.toml";

/// Issue 24's target for the tuned design's fig2 IAE, as a multiple of the paper's
/// tuning's: the findings say whether the design meets it.
pub const IAE_TARGET_RATIO: f64 = 1.3;

/// The scenario both designs are verified on.
pub const SCENARIO: &str = "fig2";

/// The controller whose design was tuned.
pub const KIND: ControllerKind = ControllerKind::PfcNdo;

/// A tuned design: the `[pfc]` and `[ndo]` tables of a scenario file.
#[derive(Debug, Clone, PartialEq)]
pub struct Design {
    /// The file's text.
    pub text: String,
    /// Where it comes from.
    pub source: String,
    /// Its `[pfc]` table, every key filled in (the validated file's).
    pub pfc: toml::Value,
    /// Its `[ndo]` table.
    pub ndo: toml::Value,
}

impl Design {
    /// The shipped [`DESIGN`].
    pub fn shipped() -> Result<Self, ReportError> {
        Self::parse(DESIGN, DESIGN_SOURCE)
    }

    /// A scenario file's `text` (from `source`): its `[pfc]` and `[ndo]` tables, as the
    /// validated scenario holds them.
    pub fn parse(text: &str, source: &str) -> Result<Self, ReportError> {
        let sc = Scenario::from_toml(text, source, "tuned")?;
        let table = match toml::Value::try_from(&sc.file) {
            Ok(toml::Value::Table(t)) => t,
            _ => {
                return Err(ReportError::Requirements(format!("tuned design {source}: the scenario cannot be written")))
            }
        };
        let get = |k: &str| {
            table.get(k).cloned().ok_or_else(|| ReportError::Requirements(format!("tuned design {source}: no [{k}]")))
        };
        Ok(Self { text: text.to_string(), source: source.to_string(), pfc: get("pfc")?, ndo: get("ndo")? })
    }

    /// `preset` with its `[pfc]` and `[ndo]` tables replaced by the design's, named
    /// `<preset>-tuned`.
    pub fn apply(&self, preset: &Scenario) -> Result<Scenario, ReportError> {
        let description = format!("{} (PFC + NDO: the tuned design of {})", preset.description, self.source);
        Ok(replace::replace(
            preset,
            &[
                ("pfc".into(), Some(self.pfc.clone())),
                ("ndo".into(), Some(self.ndo.clone())),
                ("name".into(), Some(format!("{}-tuned", preset.name).into())),
                ("description".into(), Some(description.into())),
            ],
        )?)
    }

    /// The design's keys as `pfc.rise_time = 0.0529, ..., ndo.gains = [...]` (every key of
    /// both tables, as the file holds them).
    pub fn keys(&self) -> String {
        let mut out = Vec::new();
        for (name, t) in [("pfc", &self.pfc), ("ndo", &self.ndo)] {
            if let toml::Value::Table(t) = t {
                for (k, v) in t {
                    out.push(format!("{name}.{k} = {v}"));
                }
            }
        }
        out.join(", ")
    }
}

impl Requirements {
    /// The shipped [`HEADLINE`] requirements.
    pub fn headline() -> Result<Self, ReportError> {
        Self::parse(HEADLINE, HEADLINE_SOURCE)
    }
}

/// One preset flown by both designs.
#[derive(Debug, Clone)]
pub struct PresetPair {
    /// The preset's name.
    pub preset: String,
    /// The paper's PFC + NDO metrics (the presets' tables').
    pub paper: Metrics,
    /// The preset with the tuned design.
    pub scenario: Scenario,
    /// The tuned design's run.
    pub tuned: Entry,
}

/// The section's numbers.
#[derive(Debug, Clone)]
pub struct TunedSection {
    /// The design flown.
    pub design: Design,
    /// The requirements both designs are verified against.
    pub requirements: Requirements,
    /// Per preset, in the presets' order.
    pub presets: Vec<PresetPair>,
    /// The paper's tuning on [`SCENARIO`], verified.
    pub paper: Verification,
    /// The tuned design on [`SCENARIO`], verified.
    pub tuned: Verification,
}

/// The scenario the designs are verified on: [`SCENARIO`] and the tuned design on it.
fn verified_scenarios(design: &Design) -> Result<(Scenario, Scenario), ReportError> {
    let paper = Scenario::load(SCENARIO)?;
    let tuned = design.apply(&paper)?;
    Ok((paper, tuned))
}

/// The number of evaluations [`run`] makes (the runs and both verifications), for a
/// progress display; it checks every condition against the scenario.
pub fn plan_size(design: &Design, requirements: &Requirements) -> Result<usize, ReportError> {
    let (paper, tuned) = verified_scenarios(design)?;
    let size = |sc: &Scenario| {
        verify::plan_size(&requirements.parsed, sc)
            .map_err(|e| ReportError::Requirements(format!("requirements file {}: {e}", requirements.source)))
    };
    Ok(crate::scenario::presets::PAPER_FIGURES.len() + size(&paper)? + size(&tuned)?)
}

/// Fly `design` on every preset of `results` (on the preset's seed, as the paper's PFC +
/// NDO run there) and verify it and the paper's tuning on [`SCENARIO`] against
/// `requirements`, on `exec`; `progress` counts runs and evaluations ([`plan_size`]).
pub fn run(
    results: &[PresetResult],
    design: Design,
    requirements: Requirements,
    exec: &Exec,
    progress: &AtomicUsize,
) -> Result<TunedSection, ReportError> {
    let mut jobs = Vec::with_capacity(results.len());
    for r in results {
        let paper = r.entries.iter().find(|e| e.kind == KIND).ok_or_else(|| {
            ReportError::Analysis(format!("tuned design: no {} run of {}", KIND.name(), r.scenario.name))
        })?;
        jobs.push((r.scenario.name.clone(), paper.metrics.clone(), design.apply(&r.scenario)?));
    }
    let mut flown: Vec<Entry> = Vec::with_capacity(jobs.len());
    crate::batch::for_each_ordered(
        exec,
        [0, jobs.len()],
        progress,
        |i| {
            let (_, paper, sc) = &jobs[i];
            let mut e = compare::compare(sc, &[KIND], paper.seed)
                .map_err(|e| invalid("tuned design", &sc.name, &format!("a controller that builds ({e})")))?;
            Ok(e.remove(0))
        },
        |_, e| {
            flown.push(e);
            Ok(())
        },
    )
    .map_err(ReportError::Verification)?;
    let presets = jobs
        .into_iter()
        .zip(flown)
        .map(|((preset, paper, scenario), tuned)| PresetPair { preset, paper, scenario, tuned })
        .collect::<Vec<_>>();
    for p in &presets {
        if !p.tuned.metrics.is_finite() {
            return Err(ReportError::NonFinite(format!("{} / {}", p.scenario.name, KIND.name())));
        }
    }
    let (paper_sc, tuned_sc) = verified_scenarios(&design)?;
    let paper =
        verify::verify(&requirements.parsed, &paper_sc, KIND, exec, progress).map_err(ReportError::Verification)?;
    let tuned =
        verify::verify(&requirements.parsed, &tuned_sc, KIND, exec, progress).map_err(ReportError::Verification)?;
    Ok(TunedSection { design, requirements, presets, paper, tuned })
}

/// One requirement of both verifications: its index, cells, and for the paper's tuning
/// and the tuned design the failing cells and the worst row.
pub struct Compared<'a> {
    /// The requirement's index in the file.
    pub requirement: usize,
    /// Its cells (the same conditions for both).
    pub cells: usize,
    /// Failing cells of the paper's tuning and of the tuned design.
    pub failing: [usize; 2],
    /// The worst rows of both.
    pub worst: [Option<&'a verify::Row>; 2],
}

impl TunedSection {
    /// Per requirement, both verifications side by side.
    pub fn compared(&self) -> Vec<Compared<'_>> {
        per_requirement(&self.paper)
            .into_iter()
            .zip(per_requirement(&self.tuned))
            .map(|((ri, cells, fp, wp), (_, _, ft, wt))| Compared {
                requirement: ri,
                cells,
                failing: [fp, ft],
                worst: [wp, wt],
            })
            .collect()
    }

    fn pair(&self, preset: &str) -> Option<&PresetPair> {
        self.presets.iter().find(|p| p.preset == preset)
    }

    /// What tuning bought and what it cost, with the numbers of this run.
    pub fn findings(&self) -> Vec<Finding> {
        let mut out = Vec::new();
        let reqs = &self.requirements.parsed;
        let worst = |c: &Compared, i: usize| {
            c.worst[i].map(|w| super::verification::shown_brief(&reqs[c.requirement], w)).unwrap_or_else(|| "-".into())
        };
        let dist = |c: &Compared, i: usize| c.worst[i].and_then(|w| w.cell.margin_to_bound);
        // margins and run requirements: better or worse at their worst condition
        let (mut bought, mut cost) = (Vec::new(), Vec::new());
        for c in self.compared() {
            let r = &reqs[c.requirement];
            let text = format!(
                "{} ({}) {} -> {}{}",
                r.name,
                r.bound.text(),
                worst(&c, 0),
                worst(&c, 1),
                match c.failing {
                    [0, 0] => String::new(),
                    [p, t] => format!(" (failing cells {p} -> {t} of {})", c.cells),
                }
            );
            // a change under a thousandth of the bound (at least of 1) is no change
            let tiny = 1e-3 * r.bound.value.abs().max(1.0);
            match (dist(&c, 0), dist(&c, 1)) {
                (Some(p), Some(t)) if t > p + tiny => bought.push(text),
                (Some(p), Some(t)) if t < p - tiny => cost.push(text),
                _ => {}
            }
        }
        let tv: Vec<String> = self
            .presets
            .iter()
            .map(|p| {
                format!("{} {:.0} -> {:.0}", p.preset, p.paper.u_total_variation, p.tuned.metrics.u_total_variation)
            })
            .collect();
        let tv_lower =
            self.presets.iter().filter(|p| p.tuned.metrics.u_total_variation < p.paper.u_total_variation).count();
        let conditions = self.tuned.cases.len();
        out.push(Finding {
            title: if tv_lower == self.presets.len() {
                "What tuning bought: margins at the worst condition, less fin activity"
            } else {
                "What tuning bought: margins at the worst condition"
            },
            text: format!(
                "The tuned PFC + NDO ({}: {}) against the paper's tuning, each verified on {SCENARIO} against {} over \
                 {conditions} conditions (worst value, paper -> tuned): {}. The tuned design {} where the paper's tuning \
                 {}. The total variation of u (deg, paper -> tuned) is lower on {tv_lower} of {} presets: {}.",
                self.design.source,
                self.design.keys(),
                self.requirements.source,
                if bought.is_empty() { "no requirement's worst value improves".to_string() } else { bought.join("; ") },
                verdict(&self.tuned),
                verdict(&self.paper),
                self.presets.len(),
                tv.join(", "),
            ),
        });
        // the price: IAE, offsets, and the margins that got worse
        let Some(fig2) = self.pair(SCENARIO) else { return out };
        let ratio = fig2.tuned.metrics.iae / fig2.paper.iae;
        let iae: Vec<String> = self
            .presets
            .iter()
            .map(|p| format!("{} {:.2} -> {:.2}", p.preset, p.paper.iae, p.tuned.metrics.iae))
            .collect();
        let offset = |m: &Metrics| m.max_abs_offset.map_or("-".into(), |v| format!("{v:.3}"));
        let offsets: Vec<String> = self
            .presets
            .iter()
            .map(|p| format!("{} {} -> {}", p.preset, offset(&p.paper), offset(&p.tuned.metrics)))
            .collect();
        // the offset requirement of the file against the offsets of the presets' windows
        let blind = self.compared().into_iter().find_map(|c| {
            let r = &reqs[c.requirement];
            let is_offset = matches!(r.metric, Metric::Run { metric: RunMetric::Offset });
            let over: Vec<&str> = self
                .presets
                .iter()
                .filter(|p| p.tuned.metrics.max_abs_offset.is_some_and(|v| !r.bound.check(&Value::Number(v)).pass))
                .map(|p| p.preset.as_str())
                .collect();
            (is_offset && c.failing[1] == 0 && !over.is_empty()).then(|| {
                format!(
                    " The file's own offset requirement ({}, {}) passes at every one of its {} conditions (worst {}): its \
                     runs step once and take the offset at the end of the run, long after the step, while the presets' \
                     windows ({} exceed the bound) end at the next command step, where the tuned design is still \
                     rejecting the disturbance; the requirement does not see the slow rejection.",
                    r.name,
                    r.bound.text(),
                    c.cells,
                    worst(&c, 1),
                    over.join(", ")
                )
            })
        });
        out.push(Finding {
            title: if ratio > 1.0 {
                "What tuning cost: tracking and disturbance rejection"
            } else {
                "What tuning cost: what got worse (not tracking: fig2's IAE is lower)"
            },
            text: format!(
                "On {SCENARIO} the tuned design's IAE is {ratio:.2} times the paper's ({:.2} against {:.2} deg s; issue 24's \
                 target was {IAE_TARGET_RATIO} times or less: {}). IAE, deg s, paper -> tuned: {}. The largest |steady \
                 offset| in the presets' windows (deg, paper -> tuned): {}.{}{}",
                fig2.tuned.metrics.iae,
                fig2.paper.iae,
                if ratio <= IAE_TARGET_RATIO { "met" } else { "not met" },
                iae.join(", "),
                offsets.join(", "),
                blind.unwrap_or_default(),
                if cost.is_empty() {
                    String::new()
                } else {
                    format!(" Requirements whose worst value got worse (paper -> tuned): {}.", cost.join("; "))
                },
            ),
        });
        out
    }
}

/// `passes every requirement (N of N cells)` or `fails K requirements (...)`.
fn verdict(v: &Verification) -> String {
    let cells = v.rows.len();
    let failing = v.rows.iter().filter(|r| !r.cell.pass).count();
    let names: Vec<&str> = per_requirement(v)
        .into_iter()
        .filter(|(_, _, f, _)| *f > 0)
        .map(|(ri, ..)| v.requirements[ri].name.as_str())
        .collect();
    if names.is_empty() {
        format!("passes every requirement ({cells} of {cells} cells)")
    } else {
        format!("fails {} ({failing} of {cells} cells fail)", names.join(", "))
    }
}

#[cfg(test)]
pub(super) mod tests {
    use super::*;

    /// The `[name]` table of a TOML text, as written: from its header to the next header.
    pub(in crate::jobs::reproduce) fn table_text<'a>(text: &'a str, name: &str) -> &'a str {
        let head = format!("\n[{name}]");
        let start = text.find(&head).map(|i| i + 1).expect("the table is in the file");
        let end = text[start + 1..].find("\n[").map_or(text.len(), |i| start + 2 + i);
        &text[start..end]
    }

    /// The preset's text with its `[pfc]` and `[ndo]` tables cut out and the design
    /// file's appended, renamed: the substitution docs/tuning.md's table made by hand.
    pub(in crate::jobs::reproduce) fn edited(preset: &str) -> Scenario {
        let text = crate::scenario::presets::get(preset).unwrap();
        let mut out = text.replace(table_text(text, "pfc"), "").replace(table_text(text, "ndo"), "");
        out = out.replacen(&format!("name = \"{preset}\""), &format!("name = \"{preset}-tuned\""), 1);
        out.push('\n');
        out.push_str(table_text(DESIGN, "pfc"));
        out.push_str(table_text(DESIGN, "ndo"));
        Scenario::from_toml(&out, preset, preset).unwrap()
    }

    /// The shipped design is fig2 with its `[pfc]` and `[ndo]` changed and nothing else,
    /// so `rpfc run -s examples/scenarios/fig2-tuned.toml` flies the report's tuned fig2.
    #[test]
    fn the_shipped_design_is_fig2_with_two_tables_replaced() {
        let d = Design::shipped().unwrap();
        let fig2 = Scenario::load("fig2").unwrap();
        let applied = d.apply(&fig2).unwrap();
        let file = Scenario::from_toml(DESIGN, DESIGN_SOURCE, "x").unwrap();
        assert_eq!(applied.name, "fig2-tuned");
        assert_eq!(file.name, "fig2-tuned", "the file is named as `rpfc tune` names it");
        let mut a = applied.file.clone();
        a.description = file.file.description.clone();
        assert_eq!(a, file.file, "the shipped file differs from fig2 outside [pfc] and [ndo]");
        assert_ne!(fig2.file.pfc, file.file.pfc, "the design is not the paper's tuning");
        assert!(d.keys().starts_with("pfc.") && d.keys().contains("ndo.gains = ["), "{}", d.keys());
        for p in crate::scenario::presets::PAPER_FIGURES {
            let e = edited(p);
            let mut a = d.apply(&Scenario::load(p).unwrap()).unwrap().file;
            a.description = e.file.description.clone();
            assert_eq!(a, e.file, "{p}");
        }
        assert!(Design::parse("[pfc]\nrise_time = -1\n", "bad.toml").is_err());
    }
}
