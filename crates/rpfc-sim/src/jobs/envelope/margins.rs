//! `--margins`: the stability margins at every grid point, per controller.
//!
//! At each point, for each controller and each distinct command level of the scenario's
//! reference ([`super::command_levels`]), the margins of the loop broken at the break
//! point the envelope names (`--loop`, [`BreakPoint`]: the plant input by default; at
//! `sensors` the gain, phase and delay margins are the worst loop-at-a-time ones and the
//! disk margin is the multi-loop one, as in `rpfc margins --loop sensors`), linearized at the operating point of that constant command on the point's
//! **nominal** plant (the centre of the uncertainty box) — [`crate::analysis`], as
//! `rpfc margins` computes them. A point's value is the worst over its command levels
//! ([`crate::jobs::margins::worst_cases`]: over the levels whose linearized closed
//! loop is stable; the lower gain margin nearest 0 dB, the smallest upper gain, phase,
//! delay and disk margins); empty when no level has one. The cases run on the batch engine
//! ([`crate::batch::for_each_ordered`]), before the point's runs.
//!
//! # The envelope never hides instability
//! A point where any command level's linearized closed loop is unstable, or has no
//! operating point (the trim fails), **fails** the linear check ([`PointCheck::failure`]:
//! the reason, e.g. `alpha 0: linearly unstable (spectral radius 1.0213)`), whatever its
//! other levels' margins: `envelope.csv` says so (`margins_failing`, `margins_failure`),
//! `summary.md` counts and lists such points, every heatmap marks them. With `--corners`,
//! each level's margins are those of the 256 corners of the uncertainty box and its
//! centre, the point's the worst over levels and corners, and `gm_lower_at` ... `dm_at`
//! name where (`alpha:corner`).

use std::sync::atomic::AtomicUsize;

use crate::analysis::breaks::BreakPoint;
use crate::batch::{for_each_ordered, BatchError, Exec};
use crate::controllers::ControllerKind;
use crate::jobs::margins::{worst_cases, Requirements};
use crate::jobs::sweep::{run_case, Case, Corner, BOX_CASES};
use crate::scenario::Scenario;

/// The margin columns of `envelope.csv` (after the others), in order.
pub const MARGIN_COLUMNS: [&str; 4] = ["gm_lower_db", "gm_upper_db", "pm_deg", "dm_s"];

/// The margin heatmaps, with what their colour shows.
pub const MARGIN_METRICS: [(&str, &str); 5] = [
    ("gm_lower_db", "lower gain margin, worst over the command levels (dB)"),
    ("gm_upper_db", "upper gain margin, worst over the command levels (dB)"),
    ("pm_deg", "phase margin, worst over the command levels (deg)"),
    ("dm_s", "delay margin, worst over the command levels (s)"),
    ("disk_alpha", "disk margin alpha, worst over the command levels (-)"),
];

/// `[gm_lower_db, gm_upper_db, pm_deg, dm_s]` of one controller at one point.
pub type PointMargins = [Option<f64>; 4];

/// The columns after the margins: the point fails the linear check (some command level
/// linearly unstable or without an operating point), why, and where each worst margin is
/// (`alpha:corner`).
pub const CHECK_COLUMNS: [&str; 6] =
    ["margins_failing", "margins_failure", "gm_lower_at", "gm_upper_at", "pm_at", "dm_at"];

/// The columns after [`CHECK_COLUMNS`]: the break point of the margins (`--loop`, e.g.
/// `plant-input`, `sensors`), the smallest balanced disk margin `α` over the command
/// levels (at `sensors` the multi-loop one) and where it is (`alpha:corner`).
pub const DISK_COLUMNS: [&str; 3] = ["margins_loop", "disk_alpha", "disk_at"];

/// One controller at one point: the worst margins, the failure (if any), where each worst is.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct PointCheck {
    /// `[gm_lower_db, gm_upper_db, pm_deg, dm_s]`.
    pub margins: PointMargins,
    /// Why the point fails (`None`: every level has a stable linearized loop).
    pub failure: Option<String>,
    /// `alpha:corner` of each worst margin.
    pub at: [Option<String>; 4],
    /// The smallest disk margin `α` and its `alpha:corner`.
    pub disk: (Option<f64>, Option<String>),
}

/// Why the levels `group` fail, one phrase each (no comma: a CSV field).
fn failures(group: &[crate::analysis::Margins]) -> Option<String> {
    let mut out: Vec<String> = Vec::new();
    for m in group {
        let corner =
            if m.signs == "centre" || m.signs == "scenario" { String::new() } else { format!(" corner {}", m.signs) };
        if !m.trim_feasible {
            let why = m.trim.failure.as_deref().unwrap_or("no operating point");
            out.push(format!("alpha {}{corner}: no trim ({why})", m.alpha));
        } else if m.stable != Some(true) {
            let r = m.closed_loop_poles.first().map_or(f64::NAN, |p| p[0].hypot(p[1]));
            out.push(format!("alpha {}{corner}: linearly unstable (spectral radius {r:.4})", m.alpha));
        }
    }
    if out.is_empty() {
        return None;
    }
    let n = out.len();
    out.truncate(3);
    let mut text = out.join("; ");
    if n > 3 {
        text.push_str(&format!("; and {} more", n - 3));
    }
    Some(text.replace([',', '\n', '\r', '"'], " "))
}

/// The distinct command levels of a scenario (first occurrence order).
pub fn levels(scenario: &Scenario) -> Vec<f64> {
    let mut out: Vec<f64> = Vec::new();
    for v in super::command_levels(&scenario.reference, scenario.duration) {
        let v = (v * 1e9).round() / 1e9 + 0.0;
        if !out.iter().any(|w| w.to_bits() == v.to_bits()) {
            out.push(v);
        }
    }
    out
}

/// The margins of every point (`scenarios`, one per point) and controller:
/// `out[point][controller]`.
pub fn point_margins(
    scenarios: &[&Scenario],
    controllers: &[ControllerKind],
    corners: bool,
    at: BreakPoint,
    exec: &Exec,
) -> Result<Vec<Vec<PointCheck>>, BatchError> {
    let per_point: Vec<Vec<f64>> = scenarios.iter().map(|s| levels(s)).collect();
    let plants: Vec<Corner> =
        if corners { (0..BOX_CASES).map(Corner::Box).collect() } else { vec![Corner::Box(BOX_CASES - 1)] };
    // cases: point-major, then controller, then level, then corner
    let mut index: Vec<(usize, Case)> = Vec::new();
    for (p, lv) in per_point.iter().enumerate() {
        for &controller in controllers {
            for &alpha in lv {
                for &corner in &plants {
                    index.push((p, Case { controller, alpha, corner, at }));
                }
            }
        }
    }
    // reduced per (point, controller) as soon as its levels are in: memory holds one
    // group's margins, not the grid's
    let mut out: Vec<Vec<PointCheck>> = per_point.iter().map(|_| Vec::with_capacity(controllers.len())).collect();
    let mut group = Vec::new();
    for_each_ordered(
        exec,
        [0, index.len()],
        &AtomicUsize::new(0),
        |i| {
            let (p, case) = &index[i];
            run_case(scenarios[*p], case).map_err(|e| BatchError::Analysis(e.to_string()))
        },
        |i, m| {
            group.push(m);
            let p = index[i].0;
            if group.len() == per_point[p].len() * plants.len() {
                let w = worst_cases(&group, &Requirements::default());
                let check = w.first().map_or_else(PointCheck::default, |w| {
                    let at = |v: Option<(f64, &crate::analysis::Margins)>| {
                        v.map(|(_, m)| format!("{}:{}", m.alpha, m.signs))
                    };
                    PointCheck {
                        margins: [
                            w.gm_lower.map(|v| v.0),
                            w.gm_upper.map(|v| v.0),
                            w.pm.map(|v| v.0),
                            w.dm.map(|v| v.0),
                        ],
                        failure: None,
                        at: [at(w.gm_lower), at(w.gm_upper), at(w.pm), at(w.dm)],
                        disk: (w.disk.map(|v| v.0), at(w.disk)),
                    }
                });
                out[p].push(PointCheck { failure: failures(&group), ..check });
                group.clear();
            }
            Ok(())
        },
    )?;
    Ok(out)
}
