//! `--margins`: the stability margins at every grid point, per controller.
//!
//! At each point, for each controller and each distinct command level of the scenario's
//! reference ([`super::command_levels`]), the margins of the loop broken at the plant
//! input, linearized at the operating point of that constant command on the point's
//! **nominal** plant (the centre of the uncertainty box) — [`crate::analysis`], as
//! `rpfc margins` computes them. A point's value is the worst over its command levels
//! ([`crate::analysis::files::worst_cases`]: over the levels whose linearized closed
//! loop is stable; the lower gain margin nearest 0 dB, the smallest upper gain, phase and
//! delay margins); empty when no level has one. The cases run on the batch engine
//! ([`crate::batch::for_each_ordered`]), before the point's runs.

use std::sync::atomic::AtomicUsize;

use crate::analysis::files::{worst_cases, Requirements};
use crate::analysis::sweep::{run_case, Case, Corner, BOX_CASES};
use crate::batch::{for_each_ordered, BatchError, Exec};
use crate::controllers::ControllerKind;
use crate::scenario::Scenario;

/// The margin columns of `envelope.csv` (after the others), in order.
pub const MARGIN_COLUMNS: [&str; 4] = ["gm_lower_db", "gm_upper_db", "pm_deg", "dm_s"];

/// The margin heatmaps, with what their colour shows.
pub const MARGIN_METRICS: [(&str, &str); 4] = [
    ("gm_lower_db", "lower gain margin, worst over the command levels (dB)"),
    ("gm_upper_db", "upper gain margin, worst over the command levels (dB)"),
    ("pm_deg", "phase margin, worst over the command levels (deg)"),
    ("dm_s", "delay margin, worst over the command levels (s)"),
];

/// `[gm_lower_db, gm_upper_db, pm_deg, dm_s]` of one controller at one point.
pub type PointMargins = [Option<f64>; 4];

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
    exec: &Exec,
) -> Result<Vec<Vec<PointMargins>>, BatchError> {
    let per_point: Vec<Vec<f64>> = scenarios.iter().map(|s| levels(s)).collect();
    // cases: point-major, then controller, then level
    let mut index: Vec<(usize, Case)> = Vec::new();
    for (p, lv) in per_point.iter().enumerate() {
        for &controller in controllers {
            for &alpha in lv {
                index.push((p, Case { controller, alpha, corner: Corner::Box(BOX_CASES - 1) }));
            }
        }
    }
    // reduced per (point, controller) as soon as its levels are in: memory holds one
    // group's margins, not the grid's
    let mut out: Vec<Vec<PointMargins>> = per_point.iter().map(|_| Vec::with_capacity(controllers.len())).collect();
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
            if group.len() == per_point[p].len() {
                let w = worst_cases(&group, &Requirements::default());
                out[p].push(w.first().map_or([None; 4], |w| {
                    [w.gm_lower.map(|v| v.0), w.gm_upper.map(|v| v.0), w.pm.map(|v| v.0), w.dm.map(|v| v.0)]
                }));
                group.clear();
            }
            Ok(())
        },
    )?;
    Ok(out)
}
