//! The files of a schedule ([`super::schedule`]): `tuned.toml` (the scheduled scenario),
//! `schedule.csv` (one row per tuned point: [`SCHEDULE_HEADER`], then the tuned
//! dimensions, each value as the shortest decimal that reads back to it, so equal to the
//! grid's), `history.csv` (every point's designs: `mach,altitude` then
//! [`super::HISTORY_HEADER`]'s columns), `requirements.toml` and `verification/` (the
//! schedule's verification over the grid and its midpoints), `points/<m>-<a>/summary.md`
//! (each point's tuning summary) and `summary.md`.

use std::fmt::Write as _;

use super::files::{history_csv, summary_md};
use super::schedule::{PointTuned, Scheduled};
use super::Ended;
use crate::batch::BatchError;
use crate::jobs::verify::{self, csv_field, num, Verification};
use crate::output::StagedDir;
use crate::requirements::{fmt_number, Value};
use crate::text::md_cell;

/// The first columns of `schedule.csv`; the tuned dimensions follow (`pfc.rise_time`,
/// `ndo.gains[0]`, ...). `order`: the tuning order; `violation`, `paper_violation`: the
/// tuned design's and the scenario's own design's full verification at the point (0: it
/// passes); `evaluations`: the designs evaluated there.
pub const SCHEDULE_HEADER: &str =
    "mach,altitude,order,pass,objective,violation,evaluations,rounds,paper_pass,paper_violation";

fn objective(p: &PointTuned) -> Option<f64> {
    match p.tuned.history[p.tuned.best].objective {
        Value::Number(x) => Some(x),
        _ => None,
    }
}

/// The directory of a point's files under `points/`: `m<mach>-a<altitude>`.
pub fn point_dir(p: &PointTuned) -> String {
    format!("points/m{}-a{}", fmt_number(p.mach), fmt_number(p.altitude))
}

/// The tuned points in grid order (Mach-major).
fn by_grid(s: &Scheduled) -> Vec<&PointTuned> {
    let mut v: Vec<&PointTuned> = s.points.iter().collect();
    v.sort_by_key(|p| (p.im, p.ia));
    v
}

/// `schedule.csv`.
pub fn schedule_csv(s: &Scheduled) -> String {
    let mut out = String::from(SCHEDULE_HEADER);
    for n in s.problem.tune.names() {
        let _ = write!(out, ",{}", csv_field(&n));
    }
    out.push('\n');
    for p in by_grid(s) {
        let _ = write!(
            out,
            "{},{},{},{},{},{},{},{},{},{}",
            fmt_number(p.mach),
            fmt_number(p.altitude),
            p.order,
            p.pass(),
            num(objective(p)),
            num(Some(p.violation())),
            p.tuned.history.len(),
            p.tuned.rounds.len(),
            p.tuned.paper.pass(),
            num(Some(p.paper_violation())),
        );
        for v in p.values() {
            let _ = write!(out, ",{}", fmt_number(*v));
        }
        out.push('\n');
    }
    out
}

/// `history.csv`: every point's `history.csv` rows, in tuning order, behind its Mach and
/// altitude.
pub fn schedule_history_csv(s: &Scheduled) -> String {
    let mut out = String::new();
    for (k, p) in s.points.iter().enumerate() {
        let h = history_csv(&p.tuned);
        let mut lines = h.lines();
        if let Some(header) = lines.next()
            && k == 0
        {
            let _ = writeln!(out, "mach,altitude,{header}");
        }
        for l in lines {
            let _ = writeln!(out, "{},{},{l}", fmt_number(p.mach), fmt_number(p.altitude));
        }
    }
    out
}

/// The requirements failing in a verification, by name.
fn failing(v: &Verification) -> Vec<String> {
    v.requirements
        .iter()
        .enumerate()
        .filter(|(ri, _)| v.rows.iter().any(|r| r.requirement == *ri && !r.cell.pass))
        .map(|(_, r)| r.name.clone())
        .collect()
}

/// `summary.md`.
pub fn schedule_summary_md(s: &Scheduled) -> String {
    let u = &s.problem.tune;
    let total = s.problem.points();
    let mut out = format!(
        "# Schedule: {} on {} over Mach {} x altitude {} m\n\n",
        u.controller.name(),
        md_cell(&u.scenario.name),
        s.problem.mach.iter().map(|x| fmt_number(*x)).collect::<Vec<_>>().join(", "),
        s.problem.altitude.iter().map(|x| fmt_number(*x)).collect::<Vec<_>>().join(", "),
    );
    let passing = s.points.iter().filter(|p| p.pass()).count();
    let paper = s.points.iter().filter(|p| p.tuned.paper.pass()).count();
    let _ = writeln!(
        out,
        "**The schedule {}.** {} of {total} points tuned; {passing} pass their requirements with the tuned design, {paper} with the scenario's own design (seed {}, at most {} evaluations per point, each point warm-started from the one before it in the tuning order).\n",
        if s.pass() { "passes" } else { "does not pass" },
        s.points.len(),
        u.seed,
        u.max_evaluations,
    );
    match &s.verification {
        Some(v) => {
            let _ = writeln!(
                out,
                "The scheduled design (`tuned.toml`) verified over the grid, the midpoints of its cells and its own flight condition (`requirements.toml`, `verification/`): **{}**, {} of {} cells pass over {} conditions{}.\n",
                if v.pass() { "PASS" } else { "FAIL" },
                v.rows.iter().filter(|r| r.cell.pass).count(),
                v.rows.len(),
                v.cases.len(),
                match failing(v).as_slice() {
                    [] => String::new(),
                    f => format!("; failing: {}", md_cell(&f.join(", "))),
                }
            );
        }
        None => {
            let _ = writeln!(
                out,
                "Stopped: the schedule was not verified (`rpfc verify requirements.toml -s tuned.toml -c {}` verifies it); the points not tuned hold the last tuned design.\n",
                u.controller.name()
            );
        }
    }
    let names = u.names();
    let _ = write!(out, "| Mach | altitude (m) | order |");
    for n in &names {
        let _ = write!(out, " `{n}` |");
    }
    let _ = writeln!(out, " {} | tuned | the scenario's design | designs |", md_cell(&u.objective.metric.name()));
    let _ = writeln!(out, "|{}", "---|".repeat(names.len() + 7));
    let verdict = |v: &Verification| {
        if v.pass() {
            "PASS".to_string()
        } else {
            format!("**FAIL** ({})", md_cell(&failing(v).join(", ")))
        }
    };
    for p in by_grid(s) {
        let _ = write!(out, "| {} | {} | {} |", fmt_number(p.mach), fmt_number(p.altitude), p.order);
        for v in p.values() {
            let _ = write!(out, " {} |", num(Some(*v)));
        }
        let _ = writeln!(
            out,
            " {} | {} | {} | {} |",
            num(objective(p)),
            verdict(&p.tuned.verification),
            verdict(&p.tuned.paper),
            p.tuned.history.len()
        );
    }
    if s.points.len() < total {
        let _ = writeln!(out, "\n{} point(s) not tuned (stopped).", total - s.points.len());
    }
    let ended = s.points.iter().filter(|p| p.tuned.ended != Ended::Budget).count();
    if ended > 0 {
        let _ = writeln!(out, "\n{ended} point(s) ended by the time limit or a stop (their best design so far).");
    }
    let _ = writeln!(
        out,
        "\n`schedule.csv` holds every point's design, `history.csv` every design evaluated, `points/*/summary.md` each point's tuning; `rpfc run -s tuned.toml -c {c}` flies the schedule, `rpfc envelope -s tuned.toml -c {c}` flies it over an envelope.",
        c = u.controller.name()
    );
    out
}

/// Write every file into `staged` (commit it afterwards). Returns the file names written.
pub fn write_schedule_into(s: &Scheduled, staged: &StagedDir) -> Result<Vec<String>, BatchError> {
    let u = &s.problem.tune;
    let toml = format!(
        "# `rpfc tune --envelope` of {} on {}: a schedule over Mach x altitude, {}.\n# `rpfc run -s tuned.toml -c {}` flies it.\n{}",
        u.controller.name(),
        u.scenario.name,
        if s.pass() { "every point and the schedule's verification pass" } else { "not every check passes (summary.md)" },
        u.controller.name(),
        s.scenario.to_toml()
    );
    let mut files: Vec<(String, Vec<u8>)> = vec![
        ("tuned.toml".into(), toml.into_bytes()),
        ("schedule.csv".into(), schedule_csv(s).into_bytes()),
        ("history.csv".into(), schedule_history_csv(s).into_bytes()),
        ("requirements.toml".into(), s.requirements_text.clone().into_bytes()),
        ("summary.md".into(), schedule_summary_md(s).into_bytes()),
    ];
    for p in &s.points {
        files.push((format!("{}/summary.md", point_dir(p)), summary_md(&p.tuned).into_bytes()));
    }
    if let Some(v) = &s.verification {
        for (n, b) in verify::files(v, &s.requirements_text)? {
            files.push((format!("verification/{n}"), b));
        }
    }
    for (n, b) in &files {
        staged.write(n, b)?;
    }
    Ok(files.into_iter().map(|f| f.0).collect())
}
