//! The files of a verification: `matrix.csv` (one row per requirement x condition,
//! [`MATRIX_HEADER`]), `summary.md`, `index.html` (the matrix, failing cells first, each
//! linked to the scenario file that reproduces it), `cases/<id>.toml` (those scenario
//! files, for the failing cells) and `requirements.json` (what was checked, with the
//! SHA-256 of the inputs and of every other file).

use std::collections::BTreeSet;
use std::fmt::Write as _;

use serde::Serialize;

use super::{Row, Verification};
use crate::batch::BatchError;
use crate::digest::sha256_hex;
use crate::jobs::campaign::manifest::RPFC_VERSION;
use crate::output::StagedDir;
use crate::requirements::{fmt_number, Metric, Requirement};

/// The files of every verification, `requirements.json` last (written last, it holds the
/// digests of the others); beside them the directory [`CASES_DIR`].
pub const FILES: [&str; 4] = ["matrix.csv", "summary.md", "index.html", "requirements.json"];

/// The directory of the failing cells' scenario files (`cases/case<N>.toml`): which
/// files it holds is known once the verification is evaluated.
pub const CASES_DIR: &str = "cases";

/// The header of `matrix.csv`.
pub const MATRIX_HEADER: &str = "requirement,metric,bound,condition,value,margin_to_bound,pass";

/// A number in a file: rounded to 9 significant digits (no noise of the last bits),
/// in exponent notation below 1e-4 (`2.98712166e-13`), or empty.
pub(crate) fn num(v: Option<f64>) -> String {
    match v.filter(|v| v.is_finite()) {
        Some(v) if v.abs() < f64::MIN_POSITIVE => "0".into(),
        Some(v) => {
            let digits = 9 - 1 - v.abs().log10().floor() as i32;
            let r = if (0..=300).contains(&digits) {
                let p = 10f64.powi(digits);
                (v * p).round() / p
            } else {
                v
            };
            if r.abs() < 1e-4 || r.abs() >= 1e15 {
                format!("{r:e}")
            } else {
                fmt_number(r)
            }
        }
        None => String::new(),
    }
}

fn pass(p: bool) -> &'static str {
    if p {
        "PASS"
    } else {
        "FAIL"
    }
}

pub(crate) fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

fn html(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;").replace('"', "&quot;")
}

/// `matrix.csv`.
pub fn matrix_csv(v: &Verification) -> String {
    let mut out = format!("{MATRIX_HEADER}\n");
    for row in &v.rows {
        let r = &v.requirements[row.requirement];
        let fields = [
            r.name.clone(),
            r.metric.name(),
            r.bound.text(),
            row.condition.clone(),
            num(row.cell.value),
            num(row.cell.margin_to_bound),
            pass(row.cell.pass).to_string(),
        ];
        out.push_str(&fields.iter().map(|f| csv_field(f)).collect::<Vec<_>>().join(","));
        out.push('\n');
    }
    out
}

/// The file of case `c`.
fn case_file(c: usize) -> String {
    format!("{CASES_DIR}/case{c}.toml")
}

/// The command that reproduces a row from its case file.
fn command(v: &Verification, row: &Row) -> Option<String> {
    let c = row.case?;
    let file = case_file(c);
    let kind = v.controller.name();
    Some(match &v.requirements[row.requirement].metric {
        Metric::Margin { at, .. } => {
            let alpha = fmt_number(v.cases[c].alpha.unwrap_or(0.0));
            format!("rpfc margins -s {file} -c {kind} --alpha {alpha} --loop {}", at.name())
        }
        Metric::Run { .. } => format!("rpfc run -s {file} -c {kind}"),
    })
}

/// The worst cell of each requirement: (requirement, cells, failing cells, the worst row:
/// a failing one first, then the smallest margin to the bound).
pub(crate) fn per_requirement(v: &Verification) -> Vec<(usize, usize, usize, Option<&Row>)> {
    (0..v.requirements.len())
        .map(|ri| {
            let rows: Vec<&Row> = v.rows.iter().filter(|r| r.requirement == ri).collect();
            let fails = rows.iter().filter(|r| !r.cell.pass).count();
            let key = |r: &Row| (r.cell.pass, r.cell.margin_to_bound.unwrap_or(f64::INFINITY));
            let worst = rows.iter().copied().min_by(|a, b| key(a).0.cmp(&key(b).0).then(key(a).1.total_cmp(&key(b).1)));
            (ri, rows.len(), fails, worst)
        })
        .collect()
}

/// `summary.md`.
pub fn summary_md(v: &Verification) -> String {
    let fails = v.rows.iter().filter(|r| !r.cell.pass).count();
    let mut s = format!(
        "# Verification: {} on {}\n\n**{}**: {} of {} cells pass ({} requirements, {} cases, {} evaluations).\n\n",
        v.controller.name(),
        crate::text::md_cell(&v.scenario.name),
        pass(fails == 0),
        v.rows.len() - fails,
        v.rows.len(),
        v.requirements.len(),
        v.cases.len(),
        v.evaluations
    );
    s.push_str("| requirement | metric | bound | cells | failing | verdict | worst condition | worst value | margin to bound |\n");
    s.push_str("|---|---|---|---|---|---|---|---|---|\n");
    for (ri, n, f, worst) in per_requirement(v) {
        let r = &v.requirements[ri];
        let (cond, value, margin) = match worst {
            Some(w) => (
                w.condition.clone(),
                match (&w.cell.value, &w.cell.note) {
                    (Some(x), _) => format!("{} {}", num(Some(*x)), r.bound.unit).trim().to_string(),
                    (None, Some(n)) => n.clone(),
                    (None, None) => String::new(),
                },
                num(w.cell.margin_to_bound),
            ),
            None => Default::default(),
        };
        let _ = writeln!(
            s,
            "| {} | {} | {} | {n} | {f} | {} | {} | {} | {} |",
            crate::text::md_cell(&r.name),
            r.metric.name(),
            r.bound.text(),
            pass(f == 0),
            crate::text::md_cell(&cond),
            crate::text::md_cell(&value),
            margin
        );
    }
    // the reasons, without their numbers in parentheses (one line per kind of reason)
    let kind = |why: &str| why.split(" (").next().unwrap_or(why).to_string();
    let reasons: BTreeSet<String> =
        v.rows.iter().filter(|r| !r.cell.pass).filter_map(|r| r.cell.note.as_deref().map(kind)).collect();
    if !reasons.is_empty() {
        s.push_str("\n## Cells that cannot be evaluated (they fail)\n\n");
        for why in reasons {
            let n = v
                .rows
                .iter()
                .filter(|r| !r.cell.pass && r.cell.note.as_deref().map(kind).as_ref() == Some(&why))
                .count();
            let _ =
                writeln!(s, "- {n} cells: {} (each cell's reason in full: `index.html`)", crate::text::md_cell(&why));
        }
    }
    s.push_str(
        "\nEvery failing cell's scenario is in `cases/` (see `index.html` for the command that reproduces it).\n",
    );
    s
}

/// `index.html`.
pub fn index_html(v: &Verification) -> String {
    let fails = v.rows.iter().filter(|r| !r.cell.pass).count();
    let mut s = String::from("<!DOCTYPE html>\n<html><head><meta charset=\"utf-8\"><title>rpfc verify</title><style>\nbody{font-family:sans-serif;margin:2em}table{border-collapse:collapse}td,th{border:1px solid #ccc;padding:2px 6px;font-size:13px}td.FAIL{background:#f6c6c6}td.PASS{background:#cdeccd}code{font-size:12px}\n</style></head><body>\n");
    let _ = writeln!(
        s,
        "<h1>Verification: {} on {}: {}</h1>\n<p>{} of {} cells pass; failing cells first, each with the scenario file and the command that reproduces it.</p>",
        v.controller.name(),
        html(&v.scenario.name),
        pass(fails == 0),
        v.rows.len() - fails,
        v.rows.len()
    );
    s.push_str("<table>\n<tr><th>requirement</th><th>metric</th><th>bound</th><th>condition</th><th>value</th><th>margin to bound</th><th>pass</th><th>reproduce</th></tr>\n");
    let order = v.rows.iter().filter(|r| !r.cell.pass).chain(v.rows.iter().filter(|r| r.cell.pass));
    for row in order {
        let r = &v.requirements[row.requirement];
        let value = match (&row.cell.value, &row.cell.note) {
            (Some(x), _) => num(Some(*x)),
            (None, Some(n)) => n.clone(),
            (None, None) => String::new(),
        };
        let repro = match (row.cell.pass, row.case, command(v, row)) {
            (false, Some(c), Some(cmd)) => {
                format!("<a href=\"{}\">{}</a> <code>{}</code>", case_file(c), case_file(c), html(&cmd))
            }
            _ => String::new(),
        };
        let _ = writeln!(
            s,
            "<tr><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td class=\"{p}\">{p}</td><td>{}</td></tr>",
            html(&r.name),
            html(&r.metric.name()),
            html(&r.bound.text()),
            html(&row.condition),
            html(&value),
            num(row.cell.margin_to_bound),
            repro,
            p = pass(row.cell.pass)
        );
    }
    s.push_str("</table>\n</body></html>\n");
    s
}

#[derive(Serialize)]
struct Checked<'a> {
    #[serde(flatten)]
    requirement: &'a Requirement,
    bound_text: String,
    metric_name: String,
    cells: usize,
    failing: usize,
    pass: bool,
}

#[derive(Serialize)]
struct Manifest<'a> {
    rpfc_version: &'a str,
    scenario: &'a str,
    scenario_sha256: String,
    controller: &'a str,
    requirements_sha256: String,
    pass: bool,
    cells: usize,
    failing: usize,
    cases: usize,
    evaluations: usize,
    requirements: Vec<Checked<'a>>,
    digests: std::collections::BTreeMap<String, String>,
}

/// Write every file into `staged` (commit it afterwards); `requirements_text` is the
/// requirements file as read (its digest is recorded). Returns the file names written.
pub fn write_into(v: &Verification, requirements_text: &str, staged: &StagedDir) -> Result<Vec<String>, BatchError> {
    write_under(v, requirements_text, staged, "")
}

/// [`write_into`] under the subdirectory `prefix` of `staged` (`""`: its root; `rpfc
/// reproduce` writes one verification per controller under `verification/<controller>`).
/// The names returned, and those in `requirements.json`, are relative to `prefix`.
pub fn write_under(
    v: &Verification,
    requirements_text: &str,
    staged: &StagedDir,
    prefix: &str,
) -> Result<Vec<String>, BatchError> {
    let files = files(v, requirements_text)?;
    for (name, bytes) in &files {
        if prefix.is_empty() {
            staged.write(name, bytes)?;
        } else {
            staged.write(format!("{prefix}/{name}"), bytes)?;
        }
    }
    Ok(files.into_iter().map(|f| f.0).collect())
}

/// Every file of [`write_into`], by name (relative to the output directory).
pub fn files(v: &Verification, requirements_text: &str) -> Result<Vec<(String, Vec<u8>)>, BatchError> {
    let [matrix, summary, index, manifest_file] = FILES;
    let mut files: Vec<(String, Vec<u8>)> = vec![
        (matrix.into(), matrix_csv(v).into_bytes()),
        (summary.into(), summary_md(v).into_bytes()),
        (index.into(), index_html(v).into_bytes()),
    ];
    let failing: BTreeSet<usize> = v.rows.iter().filter(|r| !r.cell.pass).filter_map(|r| r.case).collect();
    for c in failing {
        let sc = v.cases[c]
            .scenario(&v.scenario)
            .map(|s| s.to_toml())
            .unwrap_or_else(|e| format!("# this case's scenario is invalid: {}\n", e.replace('\n', " ")));
        let text = format!(
            "# Case {c} of `rpfc verify` ({} on {}): {}\n{sc}",
            v.controller.name(),
            v.scenario.name,
            v.cases[c].label()
        );
        files.push((case_file(c), text.into_bytes()));
    }
    let fails = v.rows.iter().filter(|r| !r.cell.pass).count();
    let per = per_requirement(v);
    let manifest = Manifest {
        rpfc_version: RPFC_VERSION,
        scenario: &v.scenario.name,
        scenario_sha256: sha256_hex(v.scenario.to_toml().as_bytes()),
        controller: v.controller.name(),
        requirements_sha256: sha256_hex(requirements_text.as_bytes()),
        pass: fails == 0,
        cells: v.rows.len(),
        failing: fails,
        cases: v.cases.len(),
        evaluations: v.evaluations,
        requirements: v
            .requirements
            .iter()
            .zip(&per)
            .map(|(r, p)| Checked {
                requirement: r,
                bound_text: r.bound.text(),
                metric_name: r.metric.name(),
                cells: p.1,
                failing: p.2,
                pass: p.2 == 0,
            })
            .collect(),
        digests: files.iter().map(|(n, b)| (n.clone(), sha256_hex(b))).collect(),
    };
    let json = serde_json::to_string_pretty(&manifest).map_err(|e| BatchError::Analysis(e.to_string()))? + "\n";
    files.push((manifest_file.into(), json.into_bytes()));
    Ok(files)
}
