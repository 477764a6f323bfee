//! The verification section of `rpfc reproduce`: the four controllers verified on fig2
//! against a requirements file by the one verification job ([`crate::jobs::verify`], on
//! the batch engine), by default the shipped `examples/requirements/classical.toml`
//! ([`CLASSICAL`], compiled in: the report does not depend on the working directory).
//! Every condition of the file is evaluated; none is thinned for the report.
//!
//! The report gets, under `verification/`: `requirements.toml` (the file as verified)
//! and per controller `<controller>/` with what `rpfc verify` writes (`matrix.csv`,
//! `summary.md`, `index.html`, `requirements.json`, `cases/` with the scenario of every
//! failing cell), so `verification/<controller>/matrix.csv` is byte for byte `rpfc verify
//! verification/requirements.toml -s fig2 -c <controller>`'s. `summary.md` and
//! `index.html` get a section (per controller: each requirement's verdict, worst value,
//! its condition and its margin to the bound, failing cells marked), and the findings
//! one that names what each controller fails, with the numbers.

use std::fmt::Write as _;
use std::sync::atomic::AtomicUsize;

use crate::batch::Exec;
use crate::controllers::ControllerKind;
use crate::jobs::reproduce::findings::Finding;
use crate::jobs::reproduce::html::esc;
use crate::jobs::reproduce::ReportError;
use crate::jobs::verify::{self, per_requirement, Row, Verification};
use crate::output::StagedDir;
use crate::requirements::{self, Requirement};
use crate::scenario::Scenario;
use crate::text::md_cell;

/// The requirements verified by default: `examples/requirements/classical.toml` (GM >= 6
/// dB, PM >= 45 deg, a delay margin of one control period at the plant input and at each
/// sensor, offset <= 0.1 deg, no limit cycle; over the fig2 corners, alpha 0, 5, 10 deg and
/// a 3 x 3 envelope).
pub const CLASSICAL: &str = include_str!("../../../../../examples/requirements/classical.toml");

/// Where [`CLASSICAL`] comes from, as the report names it.
pub const CLASSICAL_SOURCE: &str = "examples/requirements/classical.toml";

/// The scenario the controllers are verified on.
pub const SCENARIO: &str = "fig2";

/// The requirements to verify: their text and where it comes from.
#[derive(Debug, Clone)]
pub struct Requirements {
    /// The file's text.
    pub text: String,
    /// Where it comes from (a path as shown, or [`CLASSICAL_SOURCE`]).
    pub source: String,
    /// The requirements parsed.
    pub parsed: Vec<Requirement>,
}

impl Requirements {
    /// The shipped [`CLASSICAL`] file.
    pub fn classical() -> Result<Self, ReportError> {
        Self::parse(CLASSICAL, CLASSICAL_SOURCE)
    }

    /// The requirements file at `path` (a regular UTF-8 file of at most 1 MiB, as `rpfc
    /// verify` reads it).
    pub fn read(path: &std::path::Path) -> Result<Self, ReportError> {
        let source = crate::output::shown(path);
        let text = crate::de::read_text(path, 1 << 20)
            .map_err(|e| ReportError::Requirements(format!("requirements file {source}: {e}")))?;
        Self::parse(&text, &source)
    }

    /// A requirements file's `text`, from `source`.
    pub fn parse(text: &str, source: &str) -> Result<Self, ReportError> {
        let parsed = requirements::file::parse(text)
            .map_err(|e| ReportError::Requirements(format!("requirements file {source}: {e}")))?;
        Ok(Self { text: text.to_string(), source: source.to_string(), parsed })
    }

    /// The number of evaluations [`run`] makes (every controller), for a progress display;
    /// it checks every condition against the scenario.
    pub fn plan_size(&self) -> Result<usize, ReportError> {
        let scenario = Scenario::load(SCENARIO)?;
        let one = verify::plan_size(&self.parsed, &scenario)
            .map_err(|e| ReportError::Requirements(format!("requirements file {}: {e}", self.source)))?;
        Ok(one * ControllerKind::ALL.len())
    }
}

/// The verifications of every controller.
#[derive(Debug, Clone)]
pub struct Verifications {
    /// What was verified.
    pub requirements: Requirements,
    /// One per controller, in [`ControllerKind::ALL`]'s order.
    pub list: Vec<Verification>,
}

/// Verify every controller on [`SCENARIO`] against `requirements` on `exec`, one
/// controller after the other (each on the whole engine); `progress` counts evaluations.
pub fn run(requirements: Requirements, exec: &Exec, progress: &AtomicUsize) -> Result<Verifications, ReportError> {
    let scenario = Scenario::load(SCENARIO)?;
    let list = ControllerKind::ALL
        .iter()
        .map(|&k| verify::verify(&requirements.parsed, &scenario, k, exec, progress))
        .collect::<Result<Vec<_>, _>>()
        .map_err(ReportError::Verification)?;
    Ok(Verifications { requirements, list })
}

/// A value in the bound's unit, or the reason there is none.
pub(super) fn shown(r: &Requirement, row: &Row) -> String {
    match (&row.cell.value, &row.cell.note) {
        (Some(v), _) => format!("{} {}", short(*v), r.bound.unit).trim().to_string(),
        (None, Some(n)) => n.clone(),
        (None, None) => String::new(),
    }
}

/// [`shown`] with a reason cut to its first clause (`no operating point`), for the
/// overview and the finding.
pub(super) fn shown_brief(r: &Requirement, row: &Row) -> String {
    match (&row.cell.value, &row.cell.note) {
        (None, Some(n)) => n.split([':', '(']).next().unwrap_or(n).trim().to_string(),
        _ => shown(r, row),
    }
}

/// Four significant digits at most, no trailing zeros; below 1e-4 in exponent notation.
fn short(v: f64) -> String {
    if v == 0.0 || !v.is_finite() {
        return "0".into();
    }
    if v.abs() < 1e-4 {
        return format!("{v:.2e}");
    }
    let decimals = (3 - v.abs().log10().floor() as i32).clamp(0, 6) as usize;
    let s = format!("{v:.decimals$}");
    let s = if s.contains('.') { s.trim_end_matches('0').trim_end_matches('.').to_string() } else { s };
    if s == "-0" {
        "0".into()
    } else {
        s
    }
}

/// One line of the section: a requirement of one controller.
struct Line<'a> {
    requirement: &'a Requirement,
    cells: usize,
    failing: usize,
    worst: Option<&'a Row>,
}

fn lines(v: &Verification) -> Vec<Line<'_>> {
    per_requirement(v)
        .into_iter()
        .map(|(ri, cells, failing, worst)| Line { requirement: &v.requirements[ri], cells, failing, worst })
        .collect()
}

impl Verifications {
    /// Write `verification/requirements.toml` and `verification/<controller>/...`.
    pub fn write(&self, dir: &StagedDir) -> Result<(), ReportError> {
        dir.write("verification/requirements.toml", &self.requirements.text)?;
        for v in &self.list {
            verify::write_under(v, &self.requirements.text, dir, &format!("verification/{}", v.controller.name()))
                .map_err(ReportError::Verification)?;
        }
        Ok(())
    }

    fn intro(&self) -> String {
        let cases = self.list.first().map_or(0, |v| v.cases.len());
        format!(
            "The four controllers verified on {SCENARIO} against `{}` ({} requirements, {cases} conditions each: \
             every condition of the file, none thinned for the report) by `rpfc verify`'s job. A requirement fails \
             when any of its cells fails; the worst cell is the failing one furthest from the bound (else the one \
             nearest to it).",
            self.requirements.source,
            self.requirements.parsed.len()
        )
    }

    /// The section of `summary.md`.
    pub fn markdown(&self) -> String {
        let mut out = format!("\n## Verification against the requirements\n\n{}\n", self.intro());
        for v in &self.list {
            let failed = lines(v).iter().filter(|l| l.failing > 0).count();
            let _ = write!(
                out,
                "\n### {} ({})\n\n{} of {} requirements fail (`verification/{}/matrix.csv`).\n\n\
                 | requirement | metric | bound | verdict | failing cells | worst value | worst condition | margin to bound |\n\
                 |---|---|---|---|---|---|---|---|\n",
                v.controller.label(),
                v.controller.name(),
                failed,
                v.requirements.len(),
                v.controller.name()
            );
            for l in lines(v) {
                let r = l.requirement;
                let (value, cond, margin) = match l.worst {
                    Some(w) => {
                        (shown(r, w), w.condition.clone(), w.cell.margin_to_bound.map(short).unwrap_or_default())
                    }
                    None => Default::default(),
                };
                let _ = writeln!(
                    out,
                    "| {} | {} | {} | {} | {} of {} | {} | {} | {} |",
                    md_cell(&r.name),
                    r.metric.name(),
                    r.bound.text(),
                    if l.failing == 0 { "PASS" } else { "**FAIL**" },
                    l.failing,
                    l.cells,
                    md_cell(&value),
                    md_cell(&cond),
                    margin
                );
            }
        }
        out
    }

    /// The section of `index.html` (its own `<h2 id="verification">`).
    pub fn html(&self) -> String {
        let mut out = format!(
            "<h2 id=\"verification\">Verification against the requirements</h2>\n<p>{} The file as verified: \
             <a href=\"verification/requirements.toml\">verification/requirements.toml</a>. \
             <span class=\"fail\">&#x2717;</span> marks a failing requirement.</p>\n",
            esc(&self.intro()).replace('`', "")
        );
        // the overview: requirements x controllers
        out.push_str("<div class=\"wide\"><table><tr><th>requirement</th><th>bound</th>");
        for v in &self.list {
            let _ = write!(out, "<th>{}</th>", esc(v.controller.label()));
        }
        out.push_str("</tr>\n");
        let all: Vec<Vec<Line>> = self.list.iter().map(lines).collect();
        for (ri, r) in self.requirements.parsed.iter().enumerate() {
            let _ = write!(out, "<tr><td>{}</td><td>{}</td>", esc(&r.name), esc(&r.bound.text()));
            for ls in &all {
                let l = &ls[ri];
                let value = l.worst.map(|w| shown_brief(r, w)).unwrap_or_default();
                if l.failing > 0 {
                    let _ = write!(
                        out,
                        "<td class=\"failcell\">&#x2717; {} ({} of {} cells fail)</td>",
                        esc(&value),
                        l.failing,
                        l.cells
                    );
                } else {
                    let _ = write!(out, "<td>{}</td>", esc(&value));
                }
            }
            out.push_str("</tr>\n");
        }
        out.push_str("</table></div>\n");
        // per controller: the worst cell of each requirement
        for (v, ls) in self.list.iter().zip(&all) {
            let name = v.controller.name();
            let _ = write!(
                out,
                "<h3>{}</h3>\n<p>The whole matrix, failing cells first, each with the scenario that reproduces it: \
                 <a href=\"verification/{name}/index.html\">verification/{name}/index.html</a> \
                 (<a href=\"verification/{name}/matrix.csv\">matrix.csv</a>).</p>\n<div class=\"wide\"><table><tr>\
                 <th>requirement</th><th>metric</th><th>bound</th><th>verdict</th><th>failing cells</th>\
                 <th>worst value</th><th>worst condition</th><th>margin to bound</th></tr>\n",
                esc(v.controller.label())
            );
            for l in ls {
                let r = l.requirement;
                let (value, cond, margin) = match l.worst {
                    Some(w) => {
                        (shown(r, w), w.condition.clone(), w.cell.margin_to_bound.map(short).unwrap_or_default())
                    }
                    None => Default::default(),
                };
                let (verdict, cell) = if l.failing == 0 {
                    ("<td class=\"pass\">PASS</td>", "<td>")
                } else {
                    ("<td class=\"fail\">FAIL</td>", "<td class=\"failcell\">")
                };
                let _ = writeln!(
                    out,
                    "<tr><td>{}</td><td>{}</td><td>{}</td>{verdict}{cell}{} of {}</td>{cell}{}</td><td>{}</td>{cell}{}</td></tr>",
                    esc(&r.name),
                    esc(&r.metric.name()),
                    esc(&r.bound.text()),
                    l.failing,
                    l.cells,
                    esc(&value),
                    esc(&cond),
                    esc(&margin)
                );
            }
            out.push_str("</table></div>\n");
        }
        out
    }

    /// The finding: which requirements each controller fails, with the worst values.
    pub fn finding(&self) -> Option<Finding> {
        let first = self.list.first()?;
        let per: Vec<String> = self
            .list
            .iter()
            .map(|v| {
                let failed: Vec<String> = lines(v)
                    .iter()
                    .filter(|l| l.failing > 0)
                    .map(|l| {
                        let r = l.requirement;
                        let w = l
                            .worst
                            .map(|w| format!(": worst {} at {}", shown_brief(r, w), w.condition))
                            .unwrap_or_default();
                        format!("{} ({}; {} of {} cells fail{w})", r.name, r.bound.text(), l.failing, l.cells)
                    })
                    .collect();
                if failed.is_empty() {
                    format!("{} passes every requirement", v.controller.label())
                } else {
                    format!("{} fails {}", v.controller.label(), failed.join(", "))
                }
            })
            .collect();
        Some(Finding {
            title: "Verified against written requirements",
            text: format!(
                "On {SCENARIO}, against {} ({} requirements over {} conditions each): {}.",
                self.requirements.source,
                self.requirements.parsed.len(),
                first.cases.len(),
                per.join("; ")
            ),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn short_numbers() {
        assert_eq!(short(35.04), "35.04");
        assert_eq!(short(8.912345), "8.912");
        assert_eq!(short(0.0123456), "0.01235");
        assert_eq!(short(-1.5), "-1.5");
        assert_eq!(short(1234.6), "1235");
        assert_eq!(short(-0.00001), "-1.00e-5");
        assert_eq!(short(3.2e-9), "3.20e-9");
    }

    /// A small file through the whole section: the shipped file parses, and a two-line
    /// file on the nominal plant gives one verification per controller, its files, and a
    /// finding naming each failing requirement with its worst value.
    #[test]
    fn section_of_a_small_file() {
        // the shipped file: 8 requirements over 798 conditions, 3990 evaluations a controller
        let classical = Requirements::classical().unwrap();
        assert_eq!((classical.parsed.len(), classical.plan_size().unwrap()), (8, 4 * 3990));
        let text = "[conditions]\nplants = [\"scenario\"]\nalpha = [0.0]\n\n[[requirement]]\nname = \"dm\"\nmetric = \"dm\"\nat = \"plant-input\"\nbound = \">= 10 ms\"\n\n[[requirement]]\nname = \"gm-small\"\nmetric = \"gm\"\nat = \"plant-input\"\nbound = \">= 1 dB\"\n";
        let reqs = Requirements::parse(text, "small.toml").unwrap();
        assert_eq!(reqs.plan_size().unwrap(), 4);
        let v = run(reqs, &Exec::threads(Some(1)), &AtomicUsize::new(0)).unwrap();
        assert_eq!(v.list.len(), 4);
        let f = v.finding().unwrap();
        // PFC + NDO's delay margin at the plant input is under one period (docs/margins.md)
        let ndo = v.list.iter().find(|x| x.controller == ControllerKind::PfcNdo).unwrap();
        let dm = ndo.rows.iter().find(|r| r.requirement == 0).unwrap();
        assert!(!dm.cell.pass, "{dm:?}");
        assert!(
            f.text.contains(&format!(
                "PFC + NDO fails dm (>= 10 ms; 1 of 1 cells fail: worst {} ms",
                short(dm.cell.value.unwrap())
            )),
            "{}",
            f.text
        );
        let html = v.html();
        assert!(html.contains("<td class=\"failcell\">&#x2717; "), "{html}");
        let md = v.markdown();
        assert!(md.contains("| dm | dm@plant-input | >= 10 ms | **FAIL** | 1 of 1 |"), "{md}");
        assert!(Requirements::parse("[[requirement]]\n", "bad.toml").is_err());
    }
}
