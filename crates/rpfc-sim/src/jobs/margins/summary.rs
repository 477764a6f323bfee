//! `summary.md` of `rpfc margins`: the worst case per controller over a sweep and the
//! requirements' verdicts (computed from [`super::Requirements`], the shorthands of the
//! one requirement type). The envelope's margins report reads the same worst cases.

use std::fmt::Write as _;

use super::Requirements;
use crate::analysis::Margins;

/// The worst case of one controller over a sweep.
#[derive(Debug, Clone, PartialEq)]
pub struct Worst<'a> {
    /// The controller.
    pub controller: String,
    /// Cases, feasible cases, stable cases.
    pub counts: [usize; 3],
    /// The lower gain margin nearest 0 dB, and its case.
    pub gm_lower: Option<(f64, &'a Margins)>,
    /// The smallest upper gain margin.
    pub gm_upper: Option<(f64, &'a Margins)>,
    /// The smallest phase margin.
    pub pm: Option<(f64, &'a Margins)>,
    /// The smallest delay margin.
    pub dm: Option<(f64, &'a Margins)>,
    /// The smallest disk margin.
    pub disk: Option<(f64, &'a Margins)>,
    /// Cases that fail the requirements.
    pub failing: Vec<(&'a Margins, Vec<String>)>,
}

fn extreme<'a>(
    rows: &[&'a Margins],
    value: impl Fn(&Margins) -> Option<f64>,
    largest: bool,
) -> Option<(f64, &'a Margins)> {
    rows.iter().filter_map(|m| value(m).map(|v| (v, *m))).reduce(|a, b| {
        let better = if largest { b.0 > a.0 } else { b.0 < a.0 };
        if better {
            b
        } else {
            a
        }
    })
}

/// The worst case per controller, in the order the controllers first appear.
pub fn worst_cases<'a>(rows: &'a [Margins], req: &Requirements) -> Vec<Worst<'a>> {
    let mut names: Vec<&str> = vec![];
    for m in rows {
        if !names.contains(&m.controller.as_str()) {
            names.push(&m.controller);
        }
    }
    names
        .into_iter()
        .map(|name| {
            let mine: Vec<&Margins> = rows.iter().filter(|m| m.controller == name).collect();
            let ok: Vec<&Margins> = mine.iter().copied().filter(|m| m.stable == Some(true)).collect();
            Worst {
                controller: name.to_string(),
                counts: [mine.len(), mine.iter().filter(|m| m.trim_feasible).count(), ok.len()],
                gm_lower: extreme(&ok, |m| m.gain_margin.lower_db, true),
                gm_upper: extreme(&ok, |m| m.gain_margin.upper_db, false),
                pm: extreme(&ok, |m| m.phase_margin.deg, false),
                dm: extreme(&ok, |m| m.delay_margin.s, false),
                disk: extreme(&ok, |m| m.disk_margin.alpha, false),
                failing: mine.iter().map(|m| (*m, req.failures(m))).filter(|(_, f)| !f.is_empty()).collect(),
            }
        })
        .collect()
}

fn at(v: Option<(f64, &Margins)>, digits: usize, scale: f64) -> String {
    match v {
        Some((x, m)) => format!("{:.*} ({}, {})", digits, x * scale, m.alpha, m.signs),
        None => "-".into(),
    }
}

/// `summary.md`; the second value is `false` when a requirement fails.
pub fn summary_md(scenario: &str, rows: &[Margins], req: &Requirements) -> (String, bool) {
    let worst = worst_cases(rows, req);
    let mut out = String::new();
    let _ = writeln!(out, "# Stability margins: {}\n", crate::text::md_cell(scenario));
    let point = rows.first().map_or("plant-input", |m| m.loop_at);
    let broken = point.parse::<crate::analysis::breaks::BreakPoint>().map_or("the plant input", |b| b.describe());
    let _ = writeln!(
        out,
        "Loop broken at {broken}, discrete time. Worst case per controller over {} case{} (each value: the worst, then its `(alpha, corner)`); margins over the cases whose linearized closed loop is stable.\n",
        rows.len(),
        if rows.len() == 1 { "" } else { "s" }
    );
    out.push_str("| controller | cases / feasible / stable | lower GM (dB) | upper GM (dB) | PM (deg) | DM (ms) | disk alpha |\n");
    out.push_str("|---|---|---|---|---|---|---|\n");
    for w in &worst {
        let _ = writeln!(
            out,
            "| {} | {} / {} / {} | {} | {} | {} | {} | {} |",
            w.controller,
            w.counts[0],
            w.counts[1],
            w.counts[2],
            at(w.gm_lower, 2, 1.0),
            at(w.gm_upper, 2, 1.0),
            at(w.pm, 2, 1.0),
            at(w.dm, 2, 1e3),
            at(w.disk, 3, 1.0),
        );
    }
    let mut pass = true;
    if !req.is_empty() {
        let mut parts = vec![];
        if let Some(g) = req.gm_db {
            parts.push(format!("gain margins >= {g} dB"));
        }
        if let Some(p) = req.pm_deg {
            parts.push(format!("phase margin >= {p} deg"));
        }
        if let Some(d) = req.dm_s {
            parts.push(format!("delay margin >= {} ms", d * 1e3));
        }
        let _ = writeln!(out, "\n## Requirements: {}\n", parts.join(", "));
        out.push_str("| controller | verdict | failing cases | first failure |\n|---|---|---|---|\n");
        for w in &worst {
            let verdict = if w.failing.is_empty() { "PASS" } else { "FAIL" };
            pass &= w.failing.is_empty();
            let first = w
                .failing
                .first()
                .map(|(m, f)| format!("alpha {} {}: {}", m.alpha, m.signs, f.join("; ")))
                .unwrap_or_else(|| "-".into());
            let _ = writeln!(
                out,
                "| {} | {verdict} | {} | {} |",
                w.controller,
                w.failing.len(),
                crate::text::md_cell(&first)
            );
        }
    }
    (out, pass)
}
