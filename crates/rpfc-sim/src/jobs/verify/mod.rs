//! `rpfc verify`: every requirement of a requirements file ([`crate::requirements`])
//! checked over its conditions, one verification matrix. A job: it may import every layer
//! below the jobs and the campaign, envelope and case modules.
//!
//! # Plan
//! Each requirement's conditions expand into cases ([`crate::jobs::case::Case`]): (the scenario's flight
//! condition x its plant sets, then every envelope point (Mach-major) x the envelope's
//! plant sets) x the command levels x the hardware variants x (run metrics only) the
//! noise seeds. A case is one scenario ([`crate::jobs::case::Case::scenario`]), whose
//! file reproduces it.
//!
//! Cases are shared between requirements: each distinct (case, evaluation) pair, an
//! evaluation being a linear analysis at one break point or one nonlinear run, is
//! computed once, on the one batch engine ([`crate::batch::for_each_ordered`]: parallel,
//! results in index order, so the output does not depend on the thread count).
//!
//! # Shards
//! `--shard K/N` evaluates a contiguous block of the evaluations and records their values;
//! the merge assembles the matrix from every block with the same function, so the merged
//! files equal one machine's byte for byte ([`shard()`], [`merge`]).
//!
//! # Cells
//! A requirement `over = "each"` gives one cell per case; any other statistic one cell
//! over all its cases ([`Over::combine`]). A case that cannot be evaluated (the analysis
//! refuses the loop, the controller cannot be built, no operating point, a diverged run)
//! fails its cells with the reason.

mod files;
mod shard;

use std::collections::BTreeMap;
use std::sync::atomic::{AtomicBool, AtomicUsize};

pub(crate) use files::{csv_field, num, per_requirement};
pub use files::{files, write_into, write_under, CASES_DIR, FILES, MATRIX_HEADER};
pub use shard::{merge, shard, Shard, ShardFiles, SHARD_FILES};

use crate::batch::{for_each_ordered, invalid, BatchError, Exec};
use crate::controllers::ControllerKind;
use crate::jobs::campaign::vary::{self, Vary};
use crate::jobs::case::{evaluate, evaluation_of, value_of, Case, Evaluation, Plant, MIN_LEVEL_DURATION};
use crate::jobs::envelope::command_levels;
use crate::jobs::worst_case;
use crate::requirements::{Cell, Metric, Over, PlantSet, Requirement, Value};
use crate::scenario::Scenario;

/// One row of the matrix.
#[derive(Debug, Clone, PartialEq)]
pub struct Row {
    /// The requirement's index in the file.
    pub requirement: usize,
    /// The condition's label (or the statistic's: `max of 771 conditions`).
    pub condition: String,
    /// The case (its index in [`Verification::cases`]) that reproduces the cell: the case
    /// itself, or the statistic's worst.
    pub case: Option<usize>,
    /// The check.
    pub cell: Cell,
}

/// A verification: the requirements, the cases, and the matrix.
#[derive(Debug, Clone)]
pub struct Verification {
    /// The requirements.
    pub requirements: Vec<Requirement>,
    /// The scenario.
    pub scenario: Scenario,
    /// The controller.
    pub controller: ControllerKind,
    /// Every distinct case, in order of first use.
    pub cases: Vec<Case>,
    /// The evaluations made.
    pub evaluations: usize,
    /// The matrix, in requirement order, then case order.
    pub rows: Vec<Row>,
}

impl Verification {
    /// Whether every cell passes.
    pub fn pass(&self) -> bool {
        self.rows.iter().all(|r| r.cell.pass)
    }
}

/// The variants of `vary` (checked against `scenario`): the product of each key's values
/// (its two ends, or every grid value with a step, rounded to 1e-9), first key slowest.
fn variants(scenario: &Scenario, vary: &[String], field: &str) -> Result<Vec<Vec<(Vary, f64)>>, BatchError> {
    let mut keys = Vec::new();
    for (k, text) in vary.iter().enumerate() {
        let v: Vary = text.parse().map_err(|e: String| invalid(&format!("{field}.vary[{k}]"), text, &e))?;
        keys.push(v);
    }
    vary::check(scenario, &keys, true)
        .map_err(|e| invalid(&format!("{field}.vary"), format!("{vary:?}"), &e.to_string()))?;
    let mut out: Vec<Vec<(Vary, f64)>> = vec![vec![]];
    for v in keys {
        let values: Vec<f64> = match v.step {
            Some(s) => {
                let n = ((v.hi - v.lo) / s + 1e-9).floor() as usize;
                if n > 1000 {
                    return Err(invalid(&format!("{field}.vary"), &v, "at most 1001 grid values per key"));
                }
                (0..=n)
                    .map(|k| (v.on_grid(v.lo + k as f64 * s) * 1e9).round() / 1e9 + 0.0)
                    .map(|x| x.clamp(v.lo, v.hi))
                    .collect()
            }
            None if v.hi > v.lo => vec![v.lo, v.hi],
            None => vec![v.lo],
        };
        let v = &v;
        out = out
            .iter()
            .flat_map(|pre| values.iter().map(move |x| [pre.clone(), vec![(v.clone(), *x)]].concat()))
            .collect();
    }
    Ok(out)
}

fn plants(set: PlantSet, samples: usize, seed: u64) -> Vec<Plant> {
    match set {
        PlantSet::Scenario => vec![Plant::Scenario],
        PlantSet::Nominal => vec![Plant::Nominal],
        PlantSet::Corners => (0..=256).map(Plant::Corner).collect(),
        PlantSet::MonteCarlo => (0..samples).map(|i| Plant::Sample { i, of: samples, seed }).collect(),
        // found by search when the verification runs (resolve_worst)
        PlantSet::WorstCase => vec![Plant::Worst([0.0; 8])],
    }
}

/// The most cases of one requirement.
pub const MAX_CASES: usize = 1_000_000;

/// The cases of requirement `r` on `scenario`, in order.
pub fn cases_of(scenario: &Scenario, r: &Requirement, field: &str) -> Result<Vec<Case>, BatchError> {
    let c = &r.conditions;
    let is_run = matches!(r.metric, Metric::Run { .. });
    let alphas: Vec<Option<f64>> = match &c.alpha {
        Some(a) => a.iter().map(|x| Some(*x)).collect(),
        None if is_run => vec![None],
        None => {
            let mut levels = command_levels(&scenario.reference, scenario.duration);
            levels.sort_by(f64::total_cmp);
            levels.dedup_by(|a, b| (*a - *b).abs() < 1e-9);
            levels.into_iter().map(Some).collect()
        }
    };
    if is_run && c.alpha.is_some() && scenario.duration < MIN_LEVEL_DURATION {
        return Err(invalid(
            &format!("{field}.conditions.alpha"),
            format!("{:?}", c.alpha.as_deref().unwrap_or_default()),
            &format!(
                "a scenario of at least {MIN_LEVEL_DURATION} s to fly a command level in (this one lasts {} s)",
                scenario.duration
            ),
        ));
    }
    let mut sites: Vec<(Option<[f64; 2]>, Vec<Plant>)> =
        vec![(None, c.plants.iter().flat_map(|p| plants(*p, c.samples, c.sample_seed)).collect())];
    if let Some(e) = &c.envelope {
        let ps: Vec<Plant> = e.plants.iter().flat_map(|p| plants(*p, c.samples, c.sample_seed)).collect();
        for &m in &e.mach {
            for &h in &e.altitude {
                sites.push((Some([m, h]), ps.clone()));
            }
        }
    }
    let variants = variants(scenario, &c.vary, &format!("{field}.conditions"))?;
    let seeds: Vec<Option<u64>> = match (&c.noise_seeds, is_run) {
        (Some(s), true) => s.iter().map(|x| Some(*x)).collect(),
        _ => vec![None],
    };
    let total = sites.iter().map(|s| s.1.len()).sum::<usize>() * alphas.len() * variants.len() * seeds.len();
    if total > MAX_CASES {
        return Err(invalid(
            &format!("{field}.conditions"),
            format!("{total} cases"),
            &format!("at most {MAX_CASES} cases per requirement"),
        ));
    }
    let mut out = Vec::with_capacity(total);
    for (flight, ps) in &sites {
        for &alpha in &alphas {
            for &plant in ps {
                for variant in &variants {
                    for &seed in &seeds {
                        out.push(Case { alpha, flight: *flight, plant, variant: variant.clone(), seed });
                    }
                }
            }
        }
    }
    Ok(out)
}

/// Verify `kind` on `scenario` against `requirements` on `exec`; `progress` counts the
/// evaluations done (of [`plan_size`]).
pub fn verify(
    requirements: &[Requirement],
    scenario: &Scenario,
    kind: ControllerKind,
    exec: &Exec,
    progress: &AtomicUsize,
) -> Result<Verification, BatchError> {
    let p = plan(requirements, scenario, &mut |r, c| resolve_worst(scenario, kind, r, c, exec))?;
    let values = evaluate_range(requirements, scenario, kind, &p, [0, p.evals.len()], exec, progress)?;
    Ok(assemble(requirements, scenario, kind, p, &values))
}

/// The distinct metrics of `requirements` that `what` serves, in order of first use: the
/// values an evaluation keeps ([`evaluate_range`]).
fn metrics_of(requirements: &[Requirement], what: Evaluation) -> Vec<Metric> {
    let mut out: Vec<Metric> = Vec::new();
    for r in requirements {
        if evaluation_of(&r.metric) == what && !out.contains(&r.metric) {
            out.push(r.metric);
        }
    }
    out
}

/// Evaluate the plan's evaluations `range` on `exec`: for each, the value of every metric
/// it serves ([`metrics_of`]), in order.
fn evaluate_range(
    requirements: &[Requirement],
    scenario: &Scenario,
    kind: ControllerKind,
    p: &Plan,
    range: [usize; 2],
    exec: &Exec,
    progress: &AtomicUsize,
) -> Result<Vec<Vec<Value>>, BatchError> {
    let mut values: Vec<Vec<Value>> = Vec::with_capacity(range[1] - range[0]);
    for_each_ordered(
        exec,
        range,
        progress,
        |i| {
            let (case, what) = p.evals[i];
            let o = evaluate(scenario, kind, &p.cases[case], what);
            Ok(metrics_of(requirements, what).iter().map(|m| value_of(m, &o)).collect())
        },
        |_, v| {
            values.push(v);
            Ok(())
        },
    )?;
    Ok(values)
}

/// The matrix from the plan and every evaluation's values (`values[e]`: evaluation `e`'s,
/// as [`evaluate_range`] gives them).
fn assemble(
    requirements: &[Requirement],
    scenario: &Scenario,
    kind: ControllerKind,
    p: Plan,
    values: &[Vec<Value>],
) -> Verification {
    let index: BTreeMap<(usize, Evaluation), usize> = p.evals.iter().enumerate().map(|(k, e)| (*e, k)).collect();
    let mut rows = Vec::new();
    for (ri, (r, case_ids)) in requirements.iter().zip(&p.per_req).enumerate() {
        let what = evaluation_of(&r.metric);
        let slot = metrics_of(requirements, what).iter().position(|m| *m == r.metric).unwrap_or(0);
        let values: Vec<Value> = case_ids.iter().map(|c| values[index[&(*c, what)]][slot].clone()).collect();
        if r.over == Over::Each {
            for (c, v) in case_ids.iter().zip(&values) {
                rows.push(Row {
                    requirement: ri,
                    condition: p.cases[*c].label(),
                    case: Some(*c),
                    cell: r.bound.check(v),
                });
            }
        } else {
            let v = r.over.combine(&values);
            let cell = r.bound.check(&v);
            // the case that reproduces it: the first unavailable one, else the worst
            let worst = values.iter().position(|v| matches!(v, Value::Unavailable(_))).or_else(|| {
                let cells: Vec<Cell> = values.iter().map(|v| r.bound.check(v)).collect();
                (0..cells.len()).min_by(|a, b| {
                    let m = |c: &Cell| c.margin_to_bound.unwrap_or(f64::INFINITY);
                    m(&cells[*a]).total_cmp(&m(&cells[*b]))
                })
            });
            let condition = format!("{} of {} conditions", r.over.name(), values.len());
            rows.push(Row { requirement: ri, condition, case: worst.map(|w| case_ids[w]), cell });
        }
    }
    Verification {
        requirements: requirements.to_vec(),
        scenario: scenario.clone(),
        controller: kind,
        cases: p.cases,
        evaluations: p.evals.len(),
        rows,
    }
}

/// A verification's plan: the distinct cases, each requirement's cases (indices), the
/// distinct evaluations (case, what) in order of first use, and the worst points found
/// for the `worst-case` conditions, in the order they were resolved.
struct Plan {
    cases: Vec<Case>,
    per_req: Vec<Vec<usize>>,
    evals: Vec<(usize, Evaluation)>,
    worst: Vec<[f64; 8]>,
}

/// The worst point of a `worst-case` condition (the search, or a shard's record of it).
type Resolver<'a> = dyn FnMut(&Requirement, &Case) -> Result<[f64; 8], BatchError> + 'a;

/// The plan, every condition checked against the scenario; `resolve` finds each
/// `worst-case` condition's point (`None`: left unresolved, for counting).
fn plan(requirements: &[Requirement], scenario: &Scenario, resolve: &mut Resolver<'_>) -> Result<Plan, BatchError> {
    plan_with(requirements, scenario, Some(resolve))
}

fn plan_with(
    requirements: &[Requirement],
    scenario: &Scenario,
    mut resolve: Option<&mut Resolver<'_>>,
) -> Result<Plan, BatchError> {
    let mut cases: Vec<Case> = Vec::new();
    let mut by_label: BTreeMap<String, usize> = BTreeMap::new();
    let mut per_req = Vec::with_capacity(requirements.len());
    let mut evals: Vec<(usize, Evaluation)> = Vec::new();
    let mut seen: BTreeMap<(usize, Evaluation), ()> = BTreeMap::new();
    let mut worst = Vec::new();
    for (i, r) in requirements.iter().enumerate() {
        let what = evaluation_of(&r.metric);
        let mut ids = Vec::new();
        for mut c in cases_of(scenario, r, &format!("requirement[{i}]"))? {
            if let (Plant::Worst(_), Some(resolve)) = (c.plant, resolve.as_mut()) {
                let x = resolve(r, &c)?;
                worst.push(x);
                c.plant = Plant::Worst(x);
            }
            let label = c.label();
            let id = *by_label.entry(label).or_insert_with(|| {
                cases.push(c);
                cases.len() - 1
            });
            ids.push(id);
            if seen.insert((id, what), ()).is_none() {
                evals.push((id, what));
            }
        }
        per_req.push(ids);
    }
    Ok(Plan { cases, per_req, evals, worst })
}

/// The worst point of the box for `r`'s metric at `c`'s command level, flight condition
/// and variant: `rpfc worst-case`'s search ([`worst_case::search`]) with the
/// requirement's `search_evaluations` and `sample_seed`, 3 random starts.
fn resolve_worst(
    base: &Scenario,
    kind: ControllerKind,
    r: &Requirement,
    c: &Case,
    exec: &Exec,
) -> Result<[f64; 8], BatchError> {
    let site = Case { plant: Plant::Scenario, alpha: None, ..c.clone() }
        .scenario(base)
        .map_err(|e| invalid("worst-case condition", c.label(), &format!("a valid scenario ({e})")))?;
    let search = worst_case::Search {
        scenario: site,
        controller: kind,
        metric: r.metric,
        alpha: c.alpha,
        alpha_range: None,
        vary: vec![],
        seed: r.conditions.sample_seed,
        starts: 3,
        max_evaluations: r.conditions.search_evaluations,
        max_time: None,
        line_points: 2,
    };
    let found = worst_case::search(&search, exec, &AtomicUsize::new(0), &AtomicBool::new(false))?;
    let x = &found.history[found.worst].x;
    let mut p = [0.0; 8];
    p.copy_from_slice(&x[..8]);
    Ok(p)
}

/// The number of evaluations `verify` makes (for a progress bar).
pub fn plan_size(requirements: &[Requirement], scenario: &Scenario) -> Result<usize, BatchError> {
    plan_with(requirements, scenario, None).map(|p| p.evals.len())
}
