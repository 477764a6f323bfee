//! The statistics of a campaign: per controller, divergences with their 95 % Wilson score
//! interval, and p50 / p95 / p99 / max (nearest rank) of IAE, max |offset|, max |u| and
//! the total variation of u over the runs that did not diverge; the worst run; the ECDF
//! figure.
//!
//! [`Stats`] accumulates rows one at a time, in run order, keeping only the numbers per
//! run the percentiles and the figure need (not the rows), in bounded memory (past
//! [`values::IN_MEMORY`] runs they go to temporary files and are sorted externally:
//! [`values`]), so a campaign streams its `runs.csv` to disk and a merge gets exactly
//! the numbers one machine had.

use std::fmt::Write as _;

use serde::Serialize;

use super::manifest::Manifest;
use super::records::RunRecord;
use super::sampling::{Mode, PARAMS};
use super::values::{self, Values};
use crate::controllers::ControllerKind;
use crate::plot::ecdf::EcdfPanel;
use crate::timing::percentile_sorted;

/// p50 / p95 / p99 / max of a metric over the runs that did not diverge.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Spread {
    /// Median.
    pub p50: Option<f64>,
    /// 95th percentile.
    pub p95: Option<f64>,
    /// 99th percentile.
    pub p99: Option<f64>,
    /// Maximum.
    pub max: Option<f64>,
}

impl Spread {
    /// The spread of `v` (sorted in place).
    pub fn of(v: &mut [f64]) -> Self {
        v.sort_by(f64::total_cmp);
        Spread {
            p50: percentile_sorted(v, 50.0),
            p95: percentile_sorted(v, 95.0),
            p99: percentile_sorted(v, 99.0),
            max: v.last().copied(),
        }
    }

    /// The spread of `v` (in bounded memory: see [`values`]).
    pub fn of_values(v: &mut Values) -> std::io::Result<Self> {
        let [p50, p95, p99, max] = v.quantiles()?;
        Ok(Spread { p50, p95, p99, max })
    }
}

/// The worst run of a controller: the first diverged run if any diverged, else the run
/// with the largest IAE.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Worst {
    /// Run index.
    pub run: usize,
    /// Corner signs (corner campaigns) or "".
    pub signs: String,
    /// Its parameters, by name.
    pub params: std::collections::BTreeMap<String, f64>,
    /// Its IAE (deg s).
    pub iae: f64,
    /// Whether it diverged.
    pub diverged: bool,
}

/// The statistics of one controller.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ControllerSummary {
    /// Controller name.
    pub controller: String,
    /// Runs.
    pub runs: usize,
    /// Diverged runs.
    pub diverged: usize,
    /// Diverged / runs.
    pub divergence_rate: f64,
    /// 95 % Wilson score interval of the divergence rate.
    pub divergence_ci95: [f64; 2],
    /// IAE (deg s) over the runs that did not diverge.
    pub iae: Spread,
    /// Max |steady offset| (deg).
    pub abs_offset: Spread,
    /// Runs whose command levels cannot all be trimmed within the fin's position limit
    /// (`trim_feasible = false`): their offsets are the fin's authority, not control.
    pub trim_infeasible: usize,
    /// Of the diverged runs, those that cannot be trimmed.
    pub diverged_trim_infeasible: usize,
    /// Max |steady offset| (deg) over the runs that did not diverge and can be trimmed:
    /// the controller's own offsets.
    pub abs_offset_trim_feasible: Spread,
    /// Max |u| (deg).
    pub max_abs_u: Spread,
    /// Total variation of u (deg).
    pub u_total_variation: Spread,
    /// The worst run.
    pub worst: Option<Worst>,
    /// The worst run by each statistic, over the runs that did not diverge.
    pub worst_by: WorstBy,
    /// Runs that limit-cycle (`limit_cycle = true` in runs.csv; diverged ones included).
    pub limit_cycles: usize,
    /// The first of them (run index), if any.
    pub first_limit_cycle: Option<usize>,
}

/// The run with the largest value of one statistic (the earliest of equals).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StatWorst {
    /// Run index (`rpfc campaign show-run DIR <run>` gives its scenario).
    pub run: usize,
    /// Corner signs (corner campaigns) or "".
    pub signs: String,
    /// The statistic's value there.
    pub value: f64,
}

/// The worst run by IAE, by max |steady offset| and by max |u| (`null` when no run
/// completed).
#[derive(Debug, Clone, PartialEq, Default, Serialize)]
pub struct WorstBy {
    /// Largest IAE (deg s).
    pub iae: Option<StatWorst>,
    /// Largest max |steady offset| (deg).
    pub max_abs_offset: Option<StatWorst>,
    /// Largest max |u| (deg).
    pub max_abs_u: Option<StatWorst>,
}

fn keep_worst(slot: &mut Option<StatWorst>, r: &RunRecord, value: Option<f64>) {
    if let Some(v) = value
        && slot.as_ref().is_none_or(|w| v.total_cmp(&w.value).is_gt())
    {
        *slot = Some(StatWorst { run: r.run, signs: r.signs.clone(), value: v });
    }
}

/// `summary.json`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Summary {
    /// Scenario name.
    pub scenario: String,
    /// Seed.
    pub seed: u64,
    /// What was run.
    pub mode: Mode,
    /// Bounds.
    pub bounds: [f64; 8],
    /// Per controller.
    pub controllers: Vec<ControllerSummary>,
}

/// The 95 % Wilson score interval for `k` successes in `n` trials.
///
/// ```
/// // no divergence in 10 000 runs still allows a rate up to about 3.8e-4
/// let [lo, hi] = rpfc_sim::jobs::campaign::stats::wilson95(0, 10_000);
/// assert_eq!(lo, 0.0);
/// assert!((hi - 3.84e-4).abs() < 1e-6);
/// ```
pub fn wilson95(k: usize, n: usize) -> [f64; 2] {
    if n == 0 {
        return [0.0, 1.0];
    }
    let z = 1.959_963_984_540_054_f64;
    let (k, n) = (k as f64, n as f64);
    let p = k / n;
    let denom = 1.0 + z * z / n;
    let centre = (p + z * z / (2.0 * n)) / denom;
    let half = z * (p * (1.0 - p) / n + z * z / (4.0 * n * n)).sqrt() / denom;
    [(centre - half).max(0.0), (centre + half).min(1.0)]
}

#[derive(Debug, Clone)]
struct WorstRun {
    run: usize,
    signs: String,
    params: [f64; 8],
    iae: f64,
    diverged: bool,
}

/// One controller's numbers.
#[derive(Debug)]
struct Acc {
    kind: ControllerKind,
    runs: usize,
    diverged: usize,
    iae: Values,
    abs_offset: Values,
    abs_offset_trimmable: Values,
    trim_infeasible: usize,
    diverged_trim_infeasible: usize,
    max_abs_u: Values,
    u_total_variation: Values,
    worst: Option<WorstRun>,
    worst_by: WorstBy,
    limit_cycles: usize,
    first_limit_cycle: Option<usize>,
}

/// The statistics being accumulated, row by row in run order.
#[derive(Debug)]
pub struct Stats {
    per: Vec<Acc>,
}

impl Stats {
    /// Start, for these controllers (in the manifest's order).
    pub fn new(controllers: &[ControllerKind]) -> Self {
        Self::with_memory(controllers, values::IN_MEMORY)
    }

    /// [`Stats::new`] holding at most `limit` values of each statistic in memory (the rest
    /// in temporary files): the same numbers whatever `limit`.
    pub fn with_memory(controllers: &[ControllerKind], limit: usize) -> Self {
        let per = controllers
            .iter()
            .map(|&kind| Acc {
                kind,
                runs: 0,
                diverged: 0,
                iae: Values::with_limit(limit),
                abs_offset: Values::with_limit(limit),
                abs_offset_trimmable: Values::with_limit(limit),
                trim_infeasible: 0,
                diverged_trim_infeasible: 0,
                max_abs_u: Values::with_limit(limit),
                u_total_variation: Values::with_limit(limit),
                worst: None,
                worst_by: WorstBy::default(),
                limit_cycles: 0,
                first_limit_cycle: None,
            })
            .collect();
        Self { per }
    }

    /// Count one row (rows of a controller must come in increasing run order; a row of a
    /// controller not given to [`Stats::new`] is ignored).
    pub fn push(&mut self, r: &RunRecord) {
        let Some(a) = self.per.iter_mut().find(|a| a.kind == r.controller) else {
            return;
        };
        a.runs += 1;
        a.trim_infeasible += usize::from(!r.trim_feasible);
        if r.limit_cycle.is_some() {
            a.limit_cycles += 1;
            a.first_limit_cycle.get_or_insert(r.run);
        }
        if r.diverged {
            a.diverged += 1;
            a.diverged_trim_infeasible += usize::from(!r.trim_feasible);
        } else {
            a.iae.push(r.iae);
            if let Some(x) = r.max_abs_offset {
                a.abs_offset.push(x);
                if r.trim_feasible {
                    a.abs_offset_trimmable.push(x);
                }
            }
            a.max_abs_u.push(r.max_abs_u);
            a.u_total_variation.push(r.u_total_variation);
            keep_worst(&mut a.worst_by.iae, r, Some(r.iae));
            keep_worst(&mut a.worst_by.max_abs_offset, r, r.max_abs_offset);
            keep_worst(&mut a.worst_by.max_abs_u, r, Some(r.max_abs_u));
        }
        // the first diverged run, else the largest IAE (the earliest run of equals)
        let replace = match &a.worst {
            None => true,
            Some(w) if w.diverged => false,
            Some(w) => r.diverged || r.iae.total_cmp(&w.iae).is_gt(),
        };
        if replace {
            let (run, signs, params, iae, diverged) = (r.run, r.signs.clone(), r.params, r.iae, r.diverged);
            a.worst = Some(WorstRun { run, signs, params, iae, diverged });
        }
    }

    /// The summary, and the figure's panels (the values they need move into them).
    ///
    /// # Errors
    /// An I/O error of a temporary file of a large campaign ([`values`]).
    pub fn finish(mut self, manifest: &Manifest) -> std::io::Result<(Summary, Vec<EcdfPanel>)> {
        let controllers = self.summaries()?;
        let summary = Summary {
            scenario: manifest.scenario.clone(),
            seed: manifest.seed,
            mode: manifest.mode,
            bounds: manifest.bounds,
            controllers,
        };
        let (mut iae, mut offset) = (EcdfPanel::default(), EcdfPanel::default());
        for a in self.per {
            let (v, n) = a.iae.into_figure();
            iae.series.push((a.kind, v));
            iae.runs.push(n);
            let (v, n) = a.abs_offset.into_figure();
            offset.series.push((a.kind, v));
            offset.runs.push(n);
        }
        let panels = vec![
            EcdfPanel { title: "IAE: empirical distribution".into(), x_label: "IAE (deg s)".into(), ..iae },
            EcdfPanel {
                title: "Max |steady offset|: empirical distribution".into(),
                x_label: "max |offset| (deg)".into(),
                ..offset
            },
        ];
        Ok((summary, panels))
    }

    /// The statistics of each controller so far (the envelope's per grid point); the
    /// IAE and offset values stay (sorted) for [`Stats::finish`]'s figure.
    ///
    /// # Errors
    /// An I/O error of a temporary file of a large campaign ([`values`]).
    pub fn summaries(&mut self) -> std::io::Result<Vec<ControllerSummary>> {
        self.per
            .iter_mut()
            .map(|a| {
                Ok(ControllerSummary {
                    controller: a.kind.name().to_string(),
                    runs: a.runs,
                    diverged: a.diverged,
                    divergence_rate: if a.runs == 0 { 0.0 } else { a.diverged as f64 / a.runs as f64 },
                    divergence_ci95: wilson95(a.diverged, a.runs),
                    iae: Spread::of_values(&mut a.iae)?,
                    abs_offset: Spread::of_values(&mut a.abs_offset)?,
                    trim_infeasible: a.trim_infeasible,
                    diverged_trim_infeasible: a.diverged_trim_infeasible,
                    abs_offset_trim_feasible: Spread::of_values(&mut std::mem::take(&mut a.abs_offset_trimmable))?,
                    max_abs_u: Spread::of_values(&mut std::mem::take(&mut a.max_abs_u))?,
                    u_total_variation: Spread::of_values(&mut std::mem::take(&mut a.u_total_variation))?,
                    worst: a.worst.take().map(|w| Worst {
                        run: w.run,
                        signs: w.signs,
                        params: PARAMS.iter().zip(w.params).map(|(n, v)| (n.to_string(), v)).collect(),
                        iae: w.iae,
                        diverged: w.diverged,
                    }),
                    worst_by: std::mem::take(&mut a.worst_by),
                    limit_cycles: a.limit_cycles,
                    first_limit_cycle: a.first_limit_cycle,
                })
            })
            .collect()
    }
}

/// Summarize records held in memory (in the manifest's controller order).
pub fn summarize(manifest: &Manifest, records: &[RunRecord]) -> Summary {
    let kinds: Vec<ControllerKind> = manifest.controllers.iter().filter_map(|n| n.parse().ok()).collect();
    // the records are in memory, so are their values: no temporary file, no I/O error
    let mut stats = Stats::with_memory(&kinds, usize::MAX);
    for r in records {
        stats.push(r);
    }
    stats.finish(manifest).map(|(s, _)| s).expect("values held in memory make no I/O")
}

/// The figure's title.
pub fn figure_title(manifest: &Manifest) -> String {
    match manifest.mode {
        Mode::MonteCarlo { samples, .. } => {
            format!("{}: Monte Carlo campaign, {samples} samples, seed {}", manifest.scenario, manifest.seed)
        }
        Mode::Corners => format!("{}: corner campaign (256 corners + centre)", manifest.scenario),
    }
}

fn f(v: Option<f64>) -> String {
    v.map(|v| format!("{v:.3}")).unwrap_or_else(|| "-".into())
}

/// `summary.md`.
pub fn summary_markdown(s: &Summary) -> String {
    let mode = match s.mode {
        Mode::MonteCarlo { samples, distribution } => {
            format!("Monte Carlo, {samples} samples, {distribution:?} distribution")
        }
        Mode::Corners => "256 corners of the uncertainty box and its centre".into(),
    };
    let mut out = format!("# Campaign on {}: {mode}, seed {}\n\n", s.scenario, s.seed);
    let _ = writeln!(
        out,
        "Bounds: Δf1 ±{}, Δb1 ±{}, Δf2 ±{}, Δb2 ±{}, Δτ ±{}, Δd1 ±{} deg/s, Δd2 ±{} deg/s², Δd3 ±{} deg/s.\n",
        s.bounds[0], s.bounds[1], s.bounds[2], s.bounds[3], s.bounds[4], s.bounds[5], s.bounds[6], s.bounds[7]
    );
    out.push_str("| controller | runs | diverged | divergence rate (95 % CI) | IAE p50 / p95 / p99 / max (deg s) | abs offset p50 / p95 / p99 / max (deg) | max abs u p50 / p95 / p99 / max (deg) | TV u p50 / p95 / p99 / max (deg) |\n");
    out.push_str("|---|---:|---:|---|---|---|---|---|\n");
    let sp = |x: &Spread| format!("{} / {} / {} / {}", f(x.p50), f(x.p95), f(x.p99), f(x.max));
    for c in &s.controllers {
        let _ = writeln!(
            out,
            "| {} | {} | {} | {:.4} ({:.4} - {:.4}) | {} | {} | {} | {} |",
            c.controller,
            c.runs,
            c.diverged,
            c.divergence_rate,
            c.divergence_ci95[0],
            c.divergence_ci95[1],
            sp(&c.iae),
            sp(&c.abs_offset),
            sp(&c.max_abs_u),
            sp(&c.u_total_variation)
        );
    }
    out.push_str("\nAuthority against control: runs whose command levels the fin cannot trim within its position limit (`trim_feasible = false` in runs.csv) are separated out.\n\n| controller | runs that cannot be trimmed | of them diverged | abs offset of the trimmable runs p50 / p95 / p99 / max (deg) |\n|---|---:|---:|---|\n");
    for c in &s.controllers {
        let _ = writeln!(
            out,
            "| {} | {} | {} | {} |",
            c.controller,
            c.trim_infeasible,
            c.diverged_trim_infeasible,
            sp(&c.abs_offset_trim_feasible)
        );
    }
    out.push_str("\nWorst run per controller (the first diverged run, else the largest IAE):\n\n");
    out.push_str("| controller | run | corner signs (f1 b1 f2 b2 tau d1 d2 d3) | IAE (deg s) | diverged |\n|---|---:|---|---:|---|\n");
    for c in &s.controllers {
        if let Some(w) = &c.worst {
            let _ = writeln!(
                out,
                "| {} | {} | {} | {:.3} | {} |",
                c.controller,
                w.run,
                if w.signs.is_empty() { "-" } else { &w.signs },
                w.iae,
                if w.diverged { "yes" } else { "no" }
            );
        }
    }
    out.push_str("\nWorst run per statistic (runs that did not diverge; `rpfc campaign show-run DIR <run>` prints its scenario):\n\n");
    out.push_str("| controller | largest IAE: run (deg s) | largest max abs offset: run (deg) | largest max abs u: run (deg) |\n|---|---|---|---|\n");
    let cell = |w: &Option<StatWorst>| match w {
        Some(w) if w.signs.is_empty() => format!("{} ({:.3})", w.run, w.value),
        Some(w) => format!("{} {} ({:.3})", w.run, w.signs, w.value),
        None => "-".into(),
    };
    for c in &s.controllers {
        let _ = writeln!(
            out,
            "| {} | {} | {} | {} |",
            c.controller,
            cell(&c.worst_by.iae),
            cell(&c.worst_by.max_abs_offset),
            cell(&c.worst_by.max_abs_u)
        );
    }
    out.push_str("\nLimit cycles (a sustained oscillation of the fin or the tracking error, `limit_cycle` in runs.csv):\n\n| controller | runs that limit-cycle | first of them (run) |\n|---|---:|---:|\n");
    for c in &s.controllers {
        let first = c.first_limit_cycle.map_or("-".to_string(), |r| r.to_string());
        let _ = writeln!(out, "| {} | {} of {} | {first} |", c.controller, c.limit_cycles, c.runs);
    }
    out
}

/// `summary.json` text.
pub fn summary_json(s: &Summary) -> String {
    crate::de::json_text(s, "{}")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wilson_interval_known_values() {
        let [lo, hi] = wilson95(0, 10000);
        assert_eq!(lo, 0.0);
        assert!((hi - 3.8400e-4).abs() < 1e-6, "{hi}");
        let [lo, hi] = wilson95(50, 100);
        assert!((lo - 0.4038).abs() < 1e-4 && (hi - 0.5962).abs() < 1e-4, "{lo} {hi}");
    }
}
