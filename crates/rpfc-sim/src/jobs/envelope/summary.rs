//! `summary.md` of an envelope: the grid, the points whose trim is infeasible, per
//! controller the worst point, with `--margins` the worst margins and the points failing
//! the linear check, and the points whose runs limit-cycle.

use std::fmt::Write as _;

use super::files::{mode_text, EnvelopeManifest, EnvelopeRow};
use super::margins::MARGIN_COLUMNS;
use crate::analysis::breaks::BreakPoint;
use crate::controllers::ControllerKind;
use crate::jobs::campaign::sampling::Mode;

/// The margin metric `j` of `summary.md`'s table: [`MARGIN_COLUMNS`], then `disk_alpha`.
fn j_name(j: usize) -> &'static str {
    MARGIN_COLUMNS.get(j).copied().unwrap_or("disk_alpha")
}

/// `summary.md`: the grid, the points whose trim is infeasible, and per controller the
/// worst point (the most diverged runs, then the largest IAE max; the first of equals).
pub fn summary_markdown(m: &EnvelopeManifest, controllers: &[ControllerKind], rows: &[EnvelopeRow]) -> String {
    let f = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{v:.4}"));
    let mut s = String::new();
    let _ = writeln!(s, "# Envelope: {}\n", crate::text::md_cell(&m.scenario));
    let points = m.points[1] - m.points[0];
    let _ = writeln!(
        s,
        "Mach {:?}, altitude {:?} m: {} grid points{}, {}, controllers {}.\n",
        m.mach,
        m.altitude,
        m.mach.len() * m.altitude.len(),
        m.shard
            .map(|[k, n]| format!(" (this is shard {k}/{n}: points {}..{}, {points})", m.points[0], m.points[1]))
            .unwrap_or_default(),
        mode_text(m),
        m.controllers.join(", ")
    );
    let first = controllers.first().copied();
    let infeasible: Vec<String> = rows
        .iter()
        .filter(|r| Some(r.controller) == first && !r.trim_feasible)
        .map(|r| format!("(M {}, {} m)", r.mach, r.altitude))
        .collect();
    if infeasible.is_empty() {
        let _ = writeln!(s, "The trim is feasible at every point (every command level within the servo limit).\n");
    } else {
        let _ = writeln!(
            s,
            "The trim is infeasible (a command level's steady fin beyond the servo limit) at {} points: {}.\n",
            infeasible.len(),
            infeasible.join(", ")
        );
    }
    let _ = writeln!(
        s,
        "| controller | points with divergences | runs diverged | worst point (Mach, altitude m) | diverged there | IAE p50 there (deg s) | IAE max there (deg s) | max abs u there (deg) |"
    );
    let _ = writeln!(s, "|---|---:|---:|---|---:|---:|---:|---:|");
    for &k in controllers {
        let mine: Vec<&EnvelopeRow> = rows.iter().filter(|r| r.controller == k).collect();
        let with = mine.iter().filter(|r| r.diverged > 0).count();
        let diverged: usize = mine.iter().map(|r| r.diverged).sum();
        let runs: usize = mine.iter().map(|r| r.runs).sum();
        let worst = mine.iter().copied().reduce(|w, r| {
            let key = |r: &EnvelopeRow| (r.diverged, r.iae_max.unwrap_or(f64::NEG_INFINITY));
            let (a, b) = (key(w), key(r));
            if b.0 > a.0 || (b.0 == a.0 && b.1.total_cmp(&a.1).is_gt()) {
                r
            } else {
                w
            }
        });
        match worst {
            Some(w) => {
                let _ = writeln!(
                    s,
                    "| {} | {with} of {} | {diverged} of {runs} | ({}, {}) | {} of {} | {} | {} | {} |",
                    k.name(),
                    mine.len(),
                    w.mach,
                    w.altitude,
                    w.diverged,
                    w.runs,
                    f(w.iae_p50),
                    f(w.iae_max),
                    f(w.max_abs_u_max)
                );
            }
            None => {
                let _ = writeln!(s, "| {} | 0 of 0 | 0 of 0 | - | - | - | - | - |", k.name());
            }
        }
    }
    if m.margins {
        let _ = writeln!(
            s,
            "\nStability margins (loop broken at {} (`--loop {}`), {}, the worst over the command levels), the worst point of the grid:\n",
            m.margins_loop.parse::<BreakPoint>().map_or("the plant input", |b| b.describe()),
            m.margins_loop,
            if matches!(m.mode, Mode::Corners) { "the worst over the 256 corners of the uncertainty box and its centre" } else { "nominal plant" }
        );
        let _ = writeln!(
            s,
            "| controller | lower GM nearest 0 dB (dB) | smallest upper GM (dB) | smallest PM (deg) | smallest DM (s) | smallest disk alpha | points without margins | points failing the linear check |"
        );
        let _ = writeln!(s, "|---|---|---|---|---|---|---:|---:|");
        for &k in controllers {
            let mine: Vec<&EnvelopeRow> = rows.iter().filter(|r| r.controller == k).collect();
            let at = |j: usize, largest: bool| {
                mine.iter()
                    .filter_map(|r| r.metric(j_name(j)).map(|v| (v, *r)))
                    .reduce(|a, b| if (largest && b.0 > a.0) || (!largest && b.0 < a.0) { b } else { a })
                    .map_or("-".to_string(), |(v, r)| format!("{v:.4} (M {}, {} m)", r.mach, r.altitude))
            };
            let none = mine.iter().filter(|r| r.margins.is_none_or(|v| v.iter().all(Option::is_none))).count();
            let failing = mine.iter().filter(|r| r.failing_linear()).count();
            let _ = writeln!(
                s,
                "| {} | {} | {} | {} | {} | {} | {none} | {failing} |",
                k.name(),
                at(0, true),
                at(1, false),
                at(2, false),
                at(3, false),
                at(4, false)
            );
        }
        let failing: Vec<&EnvelopeRow> = rows.iter().filter(|r| r.failing_linear()).collect();
        if failing.is_empty() {
            let _ = writeln!(s, "\nNo point fails the linear check (every command level has a stable linearized loop at an operating point).");
        } else {
            let _ = writeln!(
                s,
                "\n{} point-controller pairs FAIL the linear check (a command level linearly unstable or without an operating point; marked on every heatmap):\n",
                failing.len()
            );
            for r in failing.iter().take(50) {
                let why = r.check.as_ref().and_then(|c| c.0.as_deref()).unwrap_or("");
                let _ = writeln!(
                    s,
                    "- M {}, {} m, {}: {}",
                    r.mach,
                    r.altitude,
                    r.controller.name(),
                    crate::text::md_cell(why)
                );
            }
            if failing.len() > 50 {
                let _ = writeln!(s, "- and {} more (envelope.csv)", failing.len() - 50);
            }
        }
    }
    let cycling: Vec<&EnvelopeRow> = rows.iter().filter(|r| r.limit_cycles > 0).collect();
    if cycling.is_empty() {
        let _ = writeln!(s, "\nNo run limit-cycles at any point.");
    } else {
        let _ = writeln!(
            s,
            "\n{} point-controller pairs FAIL because runs limit-cycle (`limit_cycles` in envelope.csv; marked on every heatmap):\n",
            cycling.len()
        );
        for r in cycling.iter().take(50) {
            let _ = writeln!(
                s,
                "- M {}, {} m, {}: {} of {} runs limit-cycle",
                r.mach,
                r.altitude,
                r.controller.name(),
                r.limit_cycles,
                r.runs
            );
        }
        if cycling.len() > 50 {
            let _ = writeln!(s, "- and {} more (envelope.csv)", cycling.len() - 50);
        }
    }
    s
}
