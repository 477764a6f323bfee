//! The files of a worst-case search: `worst.toml` (the scenario that flies the worst
//! point), `history.csv` (every evaluation, [`HISTORY_HEADER`] then one column per varied
//! key), `summary.md` (the worst found, the worst corner, how much worse, where) and
//! `line.svg` / `line.png` (the metric along the line from the box's centre through the
//! worst point).

use std::fmt::Write as _;

use super::{badness, Ended, Found};
use crate::batch::BatchError;
use crate::output::StagedDir;
use crate::plot::line::{self, LineFigure};
use crate::requirements::{fmt_number, Metric, Value};

/// The first columns of `history.csv`; the box's dimensions follow, by key.
pub const HISTORY_HEADER: &str = "evaluation,phase,value,status";

fn value_text(v: &Value) -> (String, &'static str) {
    match v {
        Value::Number(x) => (fmt_number(*x), "ok"),
        Value::Unbounded => (String::new(), "unbounded"),
        Value::Unavailable(_) => (String::new(), "unavailable"),
    }
}

fn shown(v: &Value, unit: &str) -> String {
    match v {
        Value::Number(x) => format!("{} {unit}", fmt_number(*x)).trim().to_string(),
        Value::Unbounded => "unbounded (no crossing)".into(),
        Value::Unavailable(why) => format!("cannot be evaluated: {why}"),
    }
}

/// `history.csv`.
pub fn history_csv(f: &Found) -> String {
    let mut s = String::from(HISTORY_HEADER);
    for d in &f.dims {
        s.push(',');
        s.push_str(&d.key);
    }
    s.push('\n');
    for (i, p) in f.history.iter().enumerate() {
        let (v, status) = value_text(&p.value);
        let _ = write!(s, "{i},{},{v},{status}", p.phase);
        for x in &p.x {
            let _ = write!(s, ",{}", fmt_number(*x));
        }
        s.push('\n');
    }
    s
}

/// The command that re-flies or re-analyses `worst.toml`.
pub fn command(f: &Found, file: &str) -> String {
    let kind = f.search.controller.name();
    match &f.search.metric {
        Metric::Margin { at, .. } => format!(
            "rpfc margins -s {file} -c {kind} --alpha {} --loop {}",
            fmt_number(f.search.case(&f.dims, &f.history[f.worst].x).alpha.unwrap_or(0.0)),
            at.name()
        ),
        Metric::Run { .. } => format!("rpfc run -s {file} -c {kind}"),
    }
}

/// `summary.md`.
pub fn summary_md(f: &Found) -> String {
    let s0 = &f.search;
    let unit = s0.metric.unit().name();
    let worst = &f.history[f.worst];
    let corner = &f.history[f.worst_corner];
    let mut s = format!(
        "# Worst case: {} of {} on {}\n\n",
        s0.metric.name(),
        s0.controller.name(),
        crate::text::md_cell(&s0.scenario.name)
    );
    let _ = writeln!(
        s,
        "{} evaluations ({} corners and the centre, {} random starts beside the worst corner, seed {}); ended by {}.\n",
        f.history.len(),
        f.history.iter().filter(|p| p.phase == "corner").count(),
        s0.starts,
        s0.seed,
        match f.ended {
            Ended::Budget => "the evaluation budget or convergence",
            Ended::Time => "the time limit (the result may differ from a run without it)",
            Ended::Stopped => "a stop request (the best point so far)",
        }
    );
    let _ = writeln!(s, "| | value | where |\n|---|---|---|");
    let at = |x: &[f64]| {
        f.dims
            .iter()
            .zip(x)
            .filter(|(d, _)| d.hi > d.lo)
            .map(|(d, v)| format!("{}={}", d.key, fmt_number(*v)))
            .collect::<Vec<_>>()
            .join(" ")
    };
    let _ = writeln!(s, "| worst found | {} | {} |", crate::text::md_cell(&shown(&worst.value, unit)), at(&worst.x));
    let _ = writeln!(s, "| worst corner | {} | {} |", crate::text::md_cell(&shown(&corner.value, unit)), at(&corner.x));
    let (bw, bc) = (badness(&s0.metric, &worst.value), badness(&s0.metric, &corner.value));
    let worse = if bw.is_finite() && bc.is_finite() {
        let d = bw - bc;
        let rel = if bc.abs() > 0.0 {
            format!(" ({:.2} % of the corner's value)", 100.0 * d / bc.abs())
        } else {
            String::new()
        };
        format!("{} {unit}{rel}", fmt_number(d)).replace("  ", " ")
    } else if bw > bc {
        "the worst point cannot be evaluated: worse than every number".into()
    } else {
        "not comparable".into()
    };
    let _ = writeln!(s, "\nHow much worse than the worst corner: {worse}.\n");
    let _ = writeln!(s, "`{}` reproduces the worst value; `line.png` shows the metric from the box's centre (t = 0) through the worst point (t = 1) to the boundary.", command(f, "worst.toml"));
    s
}

/// Write every file into `staged` (commit it afterwards). Returns the file names.
pub fn write_into(f: &Found, staged: &StagedDir) -> Result<Vec<String>, BatchError> {
    let worst = &f.history[f.worst];
    let case = f.search.case(&f.dims, &worst.x);
    let sc = case
        .scenario(&f.search.scenario)
        .map_err(|e| BatchError::Analysis(format!("the worst point's scenario: {e}")))?;
    let toml = format!(
        "# The worst point of `rpfc worst-case` ({} of {} on {}): {}\n# `{}` reproduces it.\n{}",
        f.search.metric.name(),
        f.search.controller.name(),
        f.search.scenario.name,
        shown(&worst.value, f.search.metric.unit().name()),
        command(f, "worst.toml"),
        sc.to_toml()
    );
    let unit = f.search.metric.unit().name();
    let label = if unit.is_empty() { f.search.metric.name() } else { format!("{} ({unit})", f.search.metric.name()) };
    let num = |v: &Value| if let Value::Number(x) = v { Some(*x) } else { None };
    let t_worst = f.line.iter().find(|(_, i)| *i == f.worst).map(|p| p.0).unwrap_or(1.0);
    let title = format!(
        "Worst case of {}: {} on {}",
        f.search.metric.name(),
        f.search.controller.name(),
        f.search.scenario.name
    );
    let fig = LineFigure {
        title: &title,
        subtitle: "the metric from the uncertainty box's centre through the worst point found, to the box's boundary",
        metric: &label,
        points: f.line.iter().map(|(t, i)| (*t, num(&f.history[*i].value))).collect(),
        worst: num(&worst.value).map(|v| (t_worst, v)),
        worst_corner: num(&f.history[f.worst_corner].value),
    };
    let files: Vec<(&str, Vec<u8>)> = vec![
        ("worst.toml", toml.into_bytes()),
        ("history.csv", history_csv(f).into_bytes()),
        ("summary.md", summary_md(f).into_bytes()),
        ("line.svg", line::svg(&fig).map_err(|e| BatchError::Plot(e.to_string()))?.into_bytes()),
        ("line.png", line::png(&fig).map_err(|e| BatchError::Plot(e.to_string()))?),
    ];
    for (n, b) in &files {
        staged.write(n, b)?;
    }
    Ok(files.into_iter().map(|f| f.0.to_string()).collect())
}
