//! The files of a tuning: `tuned.toml` (the scenario with the tuned keys, which `rpfc
//! run` flies), `history.csv` (every evaluated design, [`HISTORY_HEADER`], then one column
//! per tuned dimension, then each requirement's worst value on the design's conditions),
//! `pareto.csv` ([`PARETO_HEADER`] then the dimensions: the designs no other beats on
//! both the objective and the worst delay margin), `pareto.svg` / `pareto.png`,
//! `verification/` (the full `rpfc verify` of the tuned design) and `summary.md` (the
//! scenario's own design and the tuned one side by side).

use std::fmt::Write as _;

use super::{Design, Ended, Tuned, BIG};
use crate::batch::BatchError;
use crate::jobs::case::Outcome;
use crate::jobs::verify::{self, csv_field, num, Verification};
use crate::output::StagedDir;
use crate::plot::pareto::{self, ParetoFigure};
use crate::requirements::{fmt_number, Cell, MarginMetric, Metric, RunMetric, Value};
use crate::text::md_cell;

/// The first columns of `history.csv`; the tuned dimensions follow, then one column per
/// requirement (its worst value on the design's conditions, in the bound's unit).
pub const HISTORY_HEADER: &str = "evaluation,round,start,conditions,cost,violation,feasible,objective,worst_dm_ms";

/// The first columns of `pareto.csv`; the tuned dimensions follow.
pub const PARETO_HEADER: &str = "evaluation,worst_dm_ms,objective,feasible";

fn value_num(v: &Value) -> Option<f64> {
    if let Value::Number(x) = v {
        Some(*x)
    } else {
        None
    }
}

/// Whether a design met every requirement on its conditions (and has an objective).
pub fn feasible(d: &Design) -> bool {
    d.violation == 0.0 && d.cost < BIG && d.invalid.is_none()
}

/// `history.csv`.
pub fn history_csv(t: &Tuned) -> String {
    let mut s = String::from(HISTORY_HEADER);
    for n in t.tune.names() {
        let _ = write!(s, ",{}", csv_field(&n));
    }
    for r in &t.tune.requirements {
        let _ = write!(s, ",{}", csv_field(&r.name));
    }
    s.push('\n');
    for (i, d) in t.history.iter().enumerate() {
        let _ = write!(
            s,
            "{i},{},{},{},{},{},{},{},{}",
            d.round,
            d.start,
            d.conditions,
            num(Some(d.cost)),
            num(Some(d.violation)),
            feasible(d),
            num(value_num(&d.objective)),
            num(d.worst_dm.map(|x| 1e3 * x)),
        );
        for v in &d.values {
            let _ = write!(s, ",{}", num(Some(*v)));
        }
        for c in &d.worst {
            let _ = write!(s, ",{}", num(c.as_ref().and_then(|c| c.value)));
        }
        s.push('\n');
    }
    s
}

/// The Pareto front over the evaluated designs: indices, by increasing worst delay
/// margin, of the designs no other has both a larger (or equal) delay margin and a lower
/// (or equal) objective than, one per distinct point.
pub fn front(history: &[Design]) -> Vec<usize> {
    let mut pts: Vec<(usize, f64, f64)> = history
        .iter()
        .enumerate()
        .filter_map(|(i, d)| Some((i, d.worst_dm?, value_num(&d.objective)?)))
        .filter(|p| p.1.is_finite() && p.2.is_finite())
        .collect();
    // by objective, then the larger margin first, then the first evaluated
    pts.sort_by(|a, b| a.2.total_cmp(&b.2).then(b.1.total_cmp(&a.1)).then(a.0.cmp(&b.0)));
    let mut out = Vec::new();
    let mut best_dm = f64::NEG_INFINITY;
    for (i, dm, _) in pts {
        if dm > best_dm {
            out.push(i);
            best_dm = dm;
        }
    }
    out
}

/// `pareto.csv`.
pub fn pareto_csv(t: &Tuned) -> String {
    let mut s = String::from(PARETO_HEADER);
    for n in t.tune.names() {
        let _ = write!(s, ",{}", csv_field(&n));
    }
    s.push('\n');
    for i in front(&t.history) {
        let d = &t.history[i];
        let _ = write!(s, "{i},{},{},{}", num(d.worst_dm.map(|x| 1e3 * x)), num(value_num(&d.objective)), feasible(d));
        for v in &d.values {
            let _ = write!(s, ",{}", num(Some(*v)));
        }
        s.push('\n');
    }
    s
}

fn objective_label(t: &Tuned) -> String {
    let m = &t.tune.objective.metric;
    let unit = m.unit().name();
    let stat = t.tune.objective.over.name();
    if unit.is_empty() {
        format!("{stat} {}", m.name())
    } else {
        format!("{stat} {} ({unit})", m.name())
    }
}

fn figure(t: &Tuned) -> ParetoFigure {
    let at = |d: &Design| Some((1e3 * d.worst_dm?, value_num(&d.objective)?));
    let front: Vec<(f64, f64)> = front(&t.history).iter().filter_map(|i| at(&t.history[*i])).collect();
    let paper = t.history.first().filter(|d| d.round == 0 && d.start == 0).and_then(at);
    let tuned = at(&t.history[t.best]);
    // designs far above the front squash it: at most 3 x the front's, the paper's and the tuned design's
    let top =
        front.iter().map(|p| p.1).chain(paper.map(|p| p.1)).chain(tuned.map(|p| p.1)).fold(f64::NEG_INFINITY, f64::max);
    let cap = if top.is_finite() { 3.0 * top.abs().max(1e-12) } else { f64::INFINITY };
    let all: Vec<(f64, f64, bool)> = t.history.iter().filter_map(|d| at(d).map(|p| (p.0, p.1, feasible(d)))).collect();
    let shown: Vec<(f64, f64, bool)> = all.iter().copied().filter(|p| p.1 <= cap).collect();
    let hidden = all.len() - shown.len();
    let bound = t
        .tune
        .requirements
        .iter()
        .filter(|r| {
            matches!(
                r.metric,
                Metric::Margin { metric: MarginMetric::Dm, at: crate::analysis::breaks::BreakPoint::PlantInput }
            )
        })
        .map(|r| r.bound.value * r.bound.scale * 1e3)
        .reduce(f64::max);
    let title = format!("The price of robustness: {} on {}", t.tune.controller.name(), t.tune.scenario.name);
    let mut subtitle = format!("{} designs, each at its worst delay margin over its conditions", all.len());
    if hidden > 0 {
        let _ = write!(subtitle, "; {hidden} above {} not shown", fmt_number((cap * 1e3).round() / 1e3));
    }
    ParetoFigure { title, subtitle, objective: objective_label(t), designs: shown, front, paper, tuned, bound }
}

fn shown_cell(c: &Cell, unit: &str) -> String {
    let v = match c.value {
        Some(v) => format!("{} {unit}", num(Some(v))).trim().to_string(),
        None => c.note.clone().unwrap_or_else(|| "no value".into()),
    };
    format!("{v} {}", if c.pass { "(pass)" } else { "**FAIL**" })
}

/// A requirement's worst cell in a verification, and its failing cells.
fn worst_of(v: &Verification, ri: usize) -> (Option<Cell>, usize, usize) {
    let rows: Vec<&verify::Row> = v.rows.iter().filter(|r| r.requirement == ri).collect();
    let fails = rows.iter().filter(|r| !r.cell.pass).count();
    let key = |c: &Cell| match (c.pass, c.margin_to_bound) {
        (_, Some(m)) => m,
        (true, None) => f64::INFINITY,
        (false, None) => f64::NEG_INFINITY,
    };
    let worst = rows.iter().map(|r| r.cell.clone()).min_by(|a, b| key(a).total_cmp(&key(b)));
    (worst, fails, rows.len())
}

fn run_value(o: &Outcome, m: RunMetric) -> String {
    let metric = Metric::Run { metric: m };
    match crate::jobs::case::value_of(&metric, o) {
        Value::Number(x) => format!("{} {}", num(Some(x)), metric.unit().name()).trim().to_string(),
        Value::Unbounded => "unbounded".into(),
        Value::Unavailable(w) => w,
    }
}

/// `summary.md`.
pub fn summary_md(t: &Tuned) -> String {
    let u = &t.tune;
    let pass = t.verification.pass();
    let mut s = format!("# Tuning: {} on {}\n\n", u.controller.name(), md_cell(&u.scenario.name));
    let _ = writeln!(
        s,
        "**The tuned design {}** its full verification: {} of {} cells pass over {} conditions ({} evaluations; `verification/`).\n",
        if pass { "passes" } else { "fails" },
        t.verification.rows.iter().filter(|r| r.cell.pass).count(),
        t.verification.rows.len(),
        t.verification.cases.len(),
        t.verification.evaluations,
    );
    let _ = writeln!(
        s,
        "Objective: {} over {} condition(s), minimised subject to {} requirements. {} designs evaluated in {} round(s) (seed {}, {} random starts per round beside the warm start); ended by {}.\n",
        objective_label(t),
        t.tune.plan().map(|p| p.objective.len()).unwrap_or(0),
        u.requirements.len(),
        t.history.len(),
        t.rounds.len(),
        u.seed,
        u.starts,
        match t.ended {
            Ended::Budget => "the evaluation budget, convergence or the active set's verdict",
            Ended::Time => "the time limit (the result may differ from a run without it)",
            Ended::Stopped => "a stop request (the best design so far)",
        }
    );
    if t.kept_start {
        let _ = writeln!(
            s,
            "No design the search verified passes; the scenario's own design does, and is kept as the tuned design.\n"
        );
    }
    let _ = writeln!(s, "## The design\n\n| key | range | the scenario's | tuned |\n|---|---|---|---|");
    let initial = u.initial();
    let tuned = &t.history[t.best].values;
    let mut k = 0;
    for p in &u.params {
        for n in p.names() {
            let _ = writeln!(
                s,
                "| `{n}` | {} to {} | {} | {} |",
                fmt_number(p.lo),
                fmt_number(p.hi),
                num(Some(initial[k])),
                num(Some(tuned[k]))
            );
            k += 1;
        }
    }
    let _ = writeln!(
        s,
        "\n## Requirements, worst over every condition\n\n| requirement | bound | the scenario's design | tuned | failing cells (scenario's, tuned) |\n|---|---|---|---|---|"
    );
    let mut binding: Vec<(f64, String)> = Vec::new();
    for (ri, r) in u.requirements.iter().enumerate() {
        let (pw, pf, pn) = worst_of(&t.paper, ri);
        let (tw, tf, tn) = worst_of(&t.verification, ri);
        let cell = |c: &Option<Cell>| c.as_ref().map(|c| shown_cell(c, r.bound.unit)).unwrap_or_default();
        let _ = writeln!(
            s,
            "| {} ({}) | {} | {} | {} | {pf} of {pn}, {tf} of {tn} |",
            md_cell(&r.name),
            r.metric.name(),
            r.bound.text(),
            md_cell(&cell(&pw)),
            md_cell(&cell(&tw)),
        );
        if let Some(c) = &tw {
            let v = super::violation(r, c);
            if v > 0.0 {
                binding.push((v, r.name.clone()));
            }
        }
    }
    let _ = writeln!(
        s,
        "\n## The scenario's own run (its plant, its reference)\n\n| metric | the scenario's design | tuned |\n|---|---|---|"
    );
    for (m, name) in [
        (RunMetric::Iae, "IAE"),
        (RunMetric::Ise, "ISE"),
        (RunMetric::Offset, "offset"),
        (RunMetric::TvU, "TV(u)"),
        (RunMetric::MaxAbsU, "max \\|u\\|"),
    ] {
        let _ =
            writeln!(s, "| {name} | {} | {} |", md_cell(&run_value(&t.runs[0], m)), md_cell(&run_value(&t.runs[1], m)));
    }
    let _ = writeln!(
        s,
        "\n## Rounds\n\n| round | active conditions | its best design | objective | violation there | full verification |\n|---|---|---|---|---|---|"
    );
    for (i, r) in t.rounds.iter().enumerate() {
        let d = &t.history[r.best];
        let fails = r.verification.as_ref().map(|v| v.rows.iter().filter(|x| !x.cell.pass).count());
        let _ = writeln!(
            s,
            "| {} | {} | evaluation {} | {} | {} | {} |",
            i,
            r.active.len(),
            r.best,
            md_cell(&num(value_num(&d.objective))),
            num(Some(d.violation)),
            match fails {
                None => "not verified (no design met the active conditions)".to_string(),
                Some(0) => "PASS".to_string(),
                Some(f) => format!("{f} failing cells"),
            }
        );
    }
    if !binding.is_empty() {
        binding.sort_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)));
        let list: Vec<String> =
            binding.iter().map(|(v, n)| format!("{} (normalised violation {})", md_cell(n), num(Some(*v)))).collect();
        let _ =
            writeln!(s, "\nBinding (the tuned design's violated requirements, largest first): {}.", list.join(", "));
    }
    let _ = writeln!(
        s,
        "\n`pareto.png` shows every design's objective against its worst delay margin; `history.csv` every design; `rpfc run -s tuned.toml -c {}` flies the tuned design.",
        u.controller.name()
    );
    s
}

/// Write every file into `staged` (commit it afterwards); `requirements_text` is the
/// requirements file as read. Returns the file names written.
pub fn write_into(t: &Tuned, requirements_text: &str, staged: &StagedDir) -> Result<Vec<String>, BatchError> {
    let pass = t.verification.pass();
    let toml = format!(
        "# `rpfc tune` of {} on {}: {} its full verification ({} requirements).\n# `rpfc run -s tuned.toml -c {}` flies it.\n{}",
        t.tune.controller.name(),
        t.tune.scenario.name,
        if pass { "passes" } else { "fails" },
        t.tune.requirements.len(),
        t.tune.controller.name(),
        t.scenario.to_toml()
    );
    let fig = figure(t);
    let plot = |e: crate::plot::PlotError| BatchError::Plot(e.to_string());
    let mut files: Vec<(String, Vec<u8>)> = vec![
        ("tuned.toml".into(), toml.into_bytes()),
        ("history.csv".into(), history_csv(t).into_bytes()),
        ("pareto.csv".into(), pareto_csv(t).into_bytes()),
        ("pareto.svg".into(), pareto::svg(&fig).map_err(plot)?.into_bytes()),
        ("pareto.png".into(), pareto::png(&fig).map_err(plot)?),
        ("summary.md".into(), summary_md(t).into_bytes()),
    ];
    for (n, b) in verify::files(&t.verification, requirements_text)? {
        files.push((format!("verification/{n}"), b));
    }
    for (n, b) in &files {
        staged.write(n, b)?;
    }
    Ok(files.into_iter().map(|f| f.0).collect())
}
