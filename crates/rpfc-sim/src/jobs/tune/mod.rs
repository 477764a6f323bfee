//! `rpfc tune`: the controller keys ([`params`]) that minimise one objective (a run
//! metric's statistic over its conditions) subject to every requirement of a requirements
//! file ([`crate::requirements`]) at its worst condition. A job: it may import every layer
//! below the jobs and its sibling jobs (a design is verified by [`crate::jobs::verify`],
//! its conditions are [`crate::jobs::case::Case`]s).
//!
//! # The problem
//! A design `x` (the tuned keys' values) costs, lexicographically:
//! 1. its **violation** `V(x) = Σ_r v_r`, over the requirements `r`, of the normalised
//!    distance of `r`'s worst value to its bound (`v_r = -margin_to_bound / |bound|`, `|bound|`
//!    taken as 1 for a bound of 0; [`UNAVAILABLE`] for a value that cannot be evaluated;
//!    0 when it holds);
//! 2. then the objective `J(x)`.
//!
//! as the one number `BIG + V` when `V > 0`, else `J` ([`BIG`]): every feasible design
//! is better than every infeasible one. The linear margins are evaluated first; the
//! nonlinear runs of the run requirements (offset, limit cycle) are flown only for designs
//! that meet every margin requirement. The objective's own runs (usually one: the
//! scenario's plant and reference) are flown for every design, for the Pareto front.
//!
//! # The active set
//! One full verification costs thousands of evaluations (771 cases x 4 break points for
//! the headline requirements). A design is evaluated on the **active** conditions only:
//! at first, for every requirement, its cases at the scenario's own plant (the all-plus
//! corner, the nominal plant, the first Monte Carlo draw) or else its first case. Each
//! round optimises on the active set, then verifies its best design on every condition
//! ([`crate::jobs::verify::verify`]) and adds, for every failing requirement, its
//! [`Tune::add_per_round`] worst failing cases; it ends when the best design passes its
//! full verification (feasible on a superset of the active set and optimal on it: optimal),
//! when no design met the active set, when a round adds nothing, or after
//! [`Tune::max_rounds`] rounds.
//!
//! # The optimizer
//! argmin's Nelder-Mead ([`argmin::solver::neldermead::NelderMead`]), derivative-free
//! (the cost is a max over conditions: nonsmooth), on the unbounded coordinates of
//! [`params`] (every point a valid design). Each round: one start from the best design so
//! far (the scenario's own, the paper's tuning, in round 0) and [`Tune::starts`] random
//! starts (ChaCha8 stream `1000 round + k` of the seed), one after the other, each
//! design's conditions in parallel on the batch engine. Designs repeated within a round
//! (whole-number keys round) are not evaluated twice. The evaluations are bounded by
//! [`Tune::max_evaluations`] and the wall-clock time by [`Tune::max_time`]; a stop request
//! ends the search with the best design so far. Same settings and seed: the same designs
//! in the same order (unless the time limit or a stop ends it).
//!
//! [`schedule`] tunes at every point of a Mach x altitude grid (`rpfc tune --envelope`)
//! and writes the designs as grids the scheduled controllers interpolate.
//!
//! Why argmin (as `rpfc worst-case`): maintained, pure Rust, Nelder-Mead needs no
//! gradient, default features off add no thread pool; cmaes brings a second nalgebra.

mod evaluate;
mod files;
pub mod params;
mod problem;
mod progress;
pub mod schedule;
mod schedule_files;

use std::collections::BTreeMap;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Mutex;
use std::time::Instant;

use argmin::core::Executor;
use argmin::solver::neldermead::NelderMead;
use rand_chacha::rand_core::{Rng, SeedableRng};

pub use evaluate::violation;
pub use files::{write_into, HISTORY_HEADER, PARETO_HEADER};
use params::Param;
pub use progress::Progress;
pub use schedule_files::{write_schedule_into, SCHEDULE_HEADER};

use evaluate::{initial_active, Evaluator};
use problem::{Problem, RoundDesigns};

use crate::batch::{invalid, BatchError, Exec};
use crate::controllers::ControllerKind;
use crate::jobs::case::{evaluate, Case, Evaluation, Outcome, Plant};
use crate::jobs::verify::{cases_of, verify, Verification};
use crate::jobs::worst_case::Ended;
use crate::requirements::{Bound, Cell, Conditions, Metric, Op, Over, PlantSet, Requirement, Value};
use crate::scenario::Scenario;

/// The cost of an infeasible design: `BIG + violation`.
pub const BIG: f64 = 1e6;
/// The violation of a requirement whose value cannot be evaluated.
pub const UNAVAILABLE: f64 = 10.0;
/// The cost of a design that is not a valid scenario (never, within the ranges).
const INVALID: f64 = 1e9;

/// What is minimised.
#[derive(Debug, Clone, PartialEq)]
pub struct Objective {
    /// A run metric.
    pub metric: Metric,
    /// The statistic over its conditions: max, mean or a percentile.
    pub over: Over,
    /// Its plants (default: the scenario's own; its reference).
    pub plants: Vec<PlantSet>,
    /// Monte Carlo draws of a `monte-carlo` plant set.
    pub samples: usize,
}

/// A tuning problem.
#[derive(Debug, Clone)]
pub struct Tune {
    /// The hard requirements.
    pub requirements: Vec<Requirement>,
    /// The scenario (its keys are the initial design).
    pub scenario: Scenario,
    /// The controller.
    pub controller: ControllerKind,
    /// The tuned keys.
    pub params: Vec<Param>,
    /// The objective.
    pub objective: Objective,
    /// Seed of the random starts.
    pub seed: u64,
    /// Random starts per round beside the warm start.
    pub starts: usize,
    /// The most design evaluations in all.
    pub max_evaluations: usize,
    /// The most wall-clock time (s) of the search (the verifications are not cut short).
    pub max_time: Option<f64>,
    /// The most rounds (optimise on the active set, verify, extend it).
    pub max_rounds: usize,
    /// Worst failing cases added per failing requirement and round.
    pub add_per_round: usize,
}

/// One evaluated design.
#[derive(Debug, Clone, PartialEq)]
pub struct Design {
    /// The round (0-based).
    pub round: usize,
    /// The start within the round (0: the warm start).
    pub start: usize,
    /// The values, in the order of the params' dimension names.
    pub values: Vec<f64>,
    /// The cost the optimizer saw.
    pub cost: f64,
    /// The violation on the active conditions (0: feasible there).
    pub violation: f64,
    /// The objective's value.
    pub objective: Value,
    /// Each requirement's worst cell on the active conditions (`None`: not evaluated, a
    /// run requirement of a design that fails a margin).
    pub worst: Vec<Option<Cell>>,
    /// The smallest delay margin at the plant input over the active margin conditions (s).
    pub worst_dm: Option<f64>,
    /// The active conditions it was evaluated on.
    pub conditions: usize,
    /// Why it could not be evaluated (not a valid scenario).
    pub invalid: Option<String>,
}

/// One round: its active conditions and its best design's full verification.
#[derive(Debug, Clone)]
pub struct Round {
    /// The active conditions' labels.
    pub active: Vec<String>,
    /// The round's best design (an index into the history).
    pub best: usize,
    /// Its verification over every condition (`None`: no design met the active conditions,
    /// so the search went on without one).
    pub verification: Option<Verification>,
}

/// A tuning's result.
#[derive(Debug, Clone)]
pub struct Tuned {
    /// The problem.
    pub tune: Tune,
    /// Every evaluated design, in order.
    pub history: Vec<Design>,
    /// The rounds.
    pub rounds: Vec<Round>,
    /// The chosen design (an index into the history): the best verified one.
    pub best: usize,
    /// Its scenario (`<name>-tuned`).
    pub scenario: Scenario,
    /// Its full verification.
    pub verification: Verification,
    /// The scenario's own design, verified the same way.
    pub paper: Verification,
    /// The scenario's own run (its plant and reference): the scenario's design, the tuned one.
    pub runs: [Outcome; 2],
    /// How the search ended.
    pub ended: Ended,
    /// No verified design of the search passed its verification and the scenario's own
    /// design does: the result is the scenario's own design (a search never returns a
    /// failing design when it started from a passing one).
    pub kept_start: bool,
}

/// The cases of a problem: every requirement's and the objective's, distinct.
#[derive(Debug, Clone)]
struct Plan {
    cases: Vec<Case>,
    per_req: Vec<Vec<usize>>,
    objective: Vec<usize>,
}

impl Tune {
    /// The objective as a requirement (for its cases).
    fn objective_requirement(&self) -> Requirement {
        Requirement {
            name: "objective".into(),
            metric: self.objective.metric,
            bound: Bound { op: Op::AtMost, value: 0.0, unit: "", scale: 1.0 },
            over: self.objective.over,
            conditions: Conditions {
                plants: self.objective.plants.clone(),
                samples: self.objective.samples,
                ..Conditions::default()
            },
        }
    }

    /// Check the settings (before anything is written).
    pub fn validate(&self) -> Result<(), BatchError> {
        if !matches!(self.objective.metric, Metric::Run { .. }) {
            return Err(invalid(
                "minimize",
                self.objective.metric.name(),
                "a run metric (iae, ise, offset, tv_u, ...: docs/requirements.md)",
            ));
        }
        if matches!(self.objective.over, Over::Each | Over::Min) {
            return Err(invalid("statistic", self.objective.over.name(), "max, mean or pN (p95)"));
        }
        if self.max_evaluations == 0 || self.max_evaluations > 1_000_000 {
            return Err(invalid("max_evaluations", self.max_evaluations, "1 to 1000000"));
        }
        if self.starts > 100 {
            return Err(invalid("starts", self.starts, "0 to 100"));
        }
        if self.max_rounds == 0 || self.max_rounds > 20 {
            return Err(invalid("rounds", self.max_rounds, "1 to 20"));
        }
        if self.add_per_round == 0 || self.add_per_round > 100 {
            return Err(invalid("add_per_round", self.add_per_round, "1 to 100"));
        }
        if let Some(t) = self.max_time
            && !(t.is_finite() && t > 0.0)
        {
            return Err(invalid(
                "max_time",
                if t.is_infinite() { "inf".into() } else { t.to_string() },
                "a finite number of seconds > 0",
            ));
        }
        if self.params.is_empty() {
            return Err(invalid("params", "(none)", "at least one key"));
        }
        self.plan()?;
        Ok(())
    }

    fn plan(&self) -> Result<Plan, BatchError> {
        let mut cases: Vec<Case> = Vec::new();
        let mut by_label: BTreeMap<String, usize> = BTreeMap::new();
        let mut id_of = |c: Case| {
            *by_label.entry(c.label()).or_insert_with(|| {
                cases.push(c);
                cases.len() - 1
            })
        };
        let mut per_req = Vec::new();
        for (i, r) in self.requirements.iter().enumerate() {
            if r.conditions.plants.contains(&PlantSet::WorstCase) {
                return Err(invalid(
                    &format!("requirement[{i}].conditions.plants"),
                    "worst-case",
                    "corners, monte-carlo, nominal or scenario for tuning (verify the tuned design with worst-case)",
                ));
            }
            let ids: Vec<usize> =
                cases_of(&self.scenario, r, &format!("requirement[{i}]"))?.into_iter().map(&mut id_of).collect();
            per_req.push(ids);
        }
        let objective =
            cases_of(&self.scenario, &self.objective_requirement(), "objective")?.into_iter().map(&mut id_of).collect();
        Ok(Plan { cases, per_req, objective })
    }

    /// The scenario of the design `values`.
    pub fn scenario_of(&self, values: &[f64]) -> Result<Scenario, String> {
        params::scenario_of(&self.scenario, &self.params, values, &format!("{}-tuned", self.scenario.name))
    }

    /// The scenario's own design (the initial values).
    pub fn initial(&self) -> Vec<f64> {
        self.params.iter().flat_map(|p| p.initial.iter().map(|v| v.clamp(p.lo, p.hi))).collect()
    }

    /// The names of the design's dimensions.
    pub fn names(&self) -> Vec<String> {
        self.params.iter().flat_map(|p| p.names()).collect()
    }
}

/// The full verification's total violation: each requirement's worst cell.
fn verified_violation(v: &Verification) -> f64 {
    v.requirements
        .iter()
        .enumerate()
        .map(|(ri, r)| {
            v.rows.iter().filter(|row| row.requirement == ri).map(|row| violation(r, &row.cell)).fold(0.0, f64::max)
        })
        .sum()
}

/// The full verification of the design `values`.
fn verify_design(t: &Tune, values: &[f64], exec: &Exec, progress: &Progress) -> Result<Verification, BatchError> {
    let sc = t.scenario_of(values).map_err(|e| invalid("tuned design", format!("{values:?}"), &e))?;
    progress.verifying.store(0, Ordering::Relaxed);
    progress.in_verification.store(true, Ordering::Relaxed);
    let v = verify(&t.requirements, &sc, t.controller, exec, &progress.verifying);
    progress.in_verification.store(false, Ordering::Relaxed);
    v
}

/// Run the tuning on `exec`; `stop` ends the search early (the best design so far is
/// verified and kept).
pub fn tune(t: &Tune, exec: &Exec, progress: &Progress, stop: &AtomicBool) -> Result<Tuned, BatchError> {
    tune_from(t, &t.initial(), exec, progress, stop)
}

/// [`tune`] with round 0's warm start at `warm` (a design, in [`Tune::names`] order)
/// instead of the scenario's own design (a schedule's neighbour: [`schedule`]).
pub fn tune_from(
    t: &Tune,
    warm: &[f64],
    exec: &Exec,
    progress: &Progress,
    stop: &AtomicBool,
) -> Result<Tuned, BatchError> {
    t.validate()?;
    if warm.len() != params::dimensions(&t.params) {
        return Err(invalid("warm start", format!("{} values", warm.len()), "one per tuned dimension"));
    }
    let plan = t.plan()?;
    let dims = params::dimensions(&t.params);
    let begin = Instant::now();
    let deadline = t.max_time.map(|s| begin + std::time::Duration::from_secs_f64(s));
    let mut active = initial_active(&plan);
    let mut history: Vec<Design> = Vec::new();
    let mut rounds: Vec<Round> = Vec::new();
    let mut ended = Ended::Budget;
    let mut warm = warm.to_vec();
    let first = warm.clone();
    for round in 0..t.max_rounds {
        progress.round.store(round + 1, Ordering::Relaxed);
        let evaluator = Evaluator { tune: t, plan: &plan, active: &active, exec };
        let left = t.max_evaluations.saturating_sub(history.len());
        let last = round + 1 == t.max_rounds;
        // half of what is left (rounds end early once a design passes), enough for every
        // start's simplex a few times over; the last round all of it
        let floor = (t.starts + 1) * (dims + 1) * 4;
        let round_left = if last { left } else { (left / 2).max(floor).min(left) };
        let out: Mutex<RoundDesigns> = Mutex::new((Vec::new(), BTreeMap::new()));
        for k in 0..=t.starts {
            let used_before = out.lock().unwrap_or_else(|e| e.into_inner()).0.len();
            let budget = round_left.saturating_sub(used_before) / (t.starts + 1 - k);
            if budget == 0 || stop.load(Ordering::Relaxed) || deadline.is_some_and(|d| Instant::now() > d) {
                continue;
            }
            let w0: Vec<f64> = if k == 0 {
                params::coordinates(&t.params, &warm)
            } else {
                let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(t.seed);
                rng.set_stream(1000 * round as u64 + k as u64);
                (0..dims)
                    .map(|_| {
                        let u = (rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64;
                        (u * 2.0 - 1.0) * std::f64::consts::FRAC_PI_2
                    })
                    .collect()
            };
            let mut simplex = vec![w0.clone()];
            for i in 0..dims {
                let mut v = w0.clone();
                // a fifth of the range at the centre, toward the inside near an end
                v[i] += if w0[i] > 0.0 { -0.4 } else { 0.4 };
                simplex.push(v);
            }
            let (used, end, error) = (Mutex::new(0), Mutex::new(None), Mutex::new(None));
            let problem = Problem {
                evaluator: &evaluator,
                round,
                start: k,
                budget,
                deadline,
                stop,
                progress,
                out: &out,
                used: &used,
                ended: &end,
                error: &error,
            };
            let solver = NelderMead::new(simplex)
                .with_sd_tolerance(1e-9)
                .map_err(|e| invalid("optimizer", e, "valid settings"))?;
            // what was evaluated is kept however the optimizer ends; repeated designs cost
            // no evaluation, so the iterations are bounded too
            let _ = Executor::new(problem, solver).configure(|st| st.max_iters(4 * budget as u64 + 10)).run();
            if let Some(e) = error.into_inner().unwrap_or_else(|e| e.into_inner()) {
                return Err(e);
            }
            if let Some(e @ (Ended::Time | Ended::Stopped)) = end.into_inner().unwrap_or_else(|e| e.into_inner()) {
                ended = e;
            }
        }
        let mut designs = out.into_inner().unwrap_or_else(|e| e.into_inner()).0;
        if designs.is_empty() && history.is_empty() {
            // stopped (or out of time) before the first design: the warm start is the best so far
            designs.push(evaluator.design(round, 0, first.clone())?);
        }
        if designs.is_empty() {
            break;
        }
        let offset = history.len();
        history.extend(designs);
        let best = (offset..history.len())
            .min_by(|a, b| history[*a].cost.total_cmp(&history[*b].cost).then(a.cmp(b)))
            .unwrap_or(offset);
        // the next round starts from it (evaluated again there, on more conditions)
        warm = history[best].values.clone();
        let labels: Vec<String> = active.iter().map(|c| plan.cases[*c].label()).collect();
        let feasible_here = history[best].violation == 0.0 && history[best].cost < BIG;
        if stop.load(Ordering::Relaxed) {
            ended = Ended::Stopped;
        } else if ended == Ended::Budget && deadline.is_some_and(|d| Instant::now() > d) {
            ended = Ended::Time;
        }
        let out_of_budget = history.len() >= t.max_evaluations || matches!(ended, Ended::Time | Ended::Stopped);
        if !feasible_here && !last && !out_of_budget {
            // nothing met the active conditions: search on (from the best so far, new starts)
            rounds.push(Round { active: labels, best, verification: None });
            continue;
        }
        // verify the round's best on every condition
        let v = verify_design(t, &history[best].values, exec, progress)?;
        let passed = v.pass();
        // the worst failing cases of each failing requirement
        let mut added = 0;
        if !passed && feasible_here {
            let id: BTreeMap<String, usize> = plan.cases.iter().enumerate().map(|(i, c)| (c.label(), i)).collect();
            for ri in 0..t.requirements.len() {
                let mut failing: Vec<(f64, usize)> = v
                    .rows
                    .iter()
                    .filter(|row| row.requirement == ri && !row.cell.pass)
                    .filter_map(|row| row.case.map(|c| (row.cell.margin_to_bound.unwrap_or(f64::NEG_INFINITY), c)))
                    .collect();
                failing.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
                let mut k = 0;
                for (_, c) in failing {
                    if k >= t.add_per_round {
                        break;
                    }
                    if let Some(&i) = id.get(&v.cases[c].label())
                        && active.insert(i)
                    {
                        added += 1;
                        k += 1;
                    }
                }
            }
        }
        rounds.push(Round { active: labels, best, verification: Some(v) });
        if passed || out_of_budget || (feasible_here && added == 0) {
            break;
        }
    }
    if rounds.is_empty() {
        return Err(invalid("max_evaluations", t.max_evaluations, "enough for one design"));
    }
    if stop.load(Ordering::Relaxed) {
        ended = Ended::Stopped;
    }
    if rounds.iter().all(|r| r.verification.is_none()) {
        // stopped before any round was verified: the best design so far
        let best =
            (0..history.len()).min_by(|a, b| history[*a].cost.total_cmp(&history[*b].cost).then(a.cmp(b))).unwrap_or(0);
        let v = verify_design(t, &history[best].values, exec, progress)?;
        if let Some(r) = rounds.last_mut() {
            r.best = best;
            r.verification = Some(v);
        }
    }
    // the best verified design: passing first, then the smallest violation, then the objective
    let key = |r: &Round| {
        let d = &history[r.best];
        let j = if let Value::Number(x) = d.objective { x } else { f64::INFINITY };
        match &r.verification {
            Some(v) => (!v.pass(), verified_violation(v), j),
            None => (true, f64::INFINITY, j),
        }
    };
    let chosen = (0..rounds.len())
        .filter(|r| rounds[*r].verification.is_some())
        .min_by(|a, b| {
            let (ka, kb) = (key(&rounds[*a]), key(&rounds[*b]));
            ka.0.cmp(&kb.0).then(ka.1.total_cmp(&kb.1)).then(ka.2.total_cmp(&kb.2)).then(a.cmp(b))
        })
        .unwrap_or(0);
    let mut best = rounds[chosen].best;
    let mut verification =
        rounds[chosen].verification.clone().ok_or_else(|| invalid("tuned design", "", "a verification"))?;
    progress.verifying.store(0, Ordering::Relaxed);
    progress.in_verification.store(true, Ordering::Relaxed);
    let paper = verify(&t.requirements, &t.scenario, t.controller, exec, &progress.verifying)?;
    progress.in_verification.store(false, Ordering::Relaxed);
    // never worse than the start: when no verified design of the search passes and the
    // scenario's own design does (and was evaluated, in its range), it is the result
    let own_values: Vec<f64> = t.params.iter().flat_map(|p| p.initial.iter().copied()).collect();
    if !verification.pass()
        && paper.pass()
        && own_values == t.initial()
        && let Some(i) = history.iter().position(|d| {
            // the design as evaluated: through the search's coordinates and back, within
            // rounding of the scenario's own values
            d.values.len() == own_values.len()
                && d.values.iter().zip(&own_values).all(|(a, b)| (a - b).abs() <= 1e-12 * (1.0 + b.abs()))
        })
    {
        let v = verify_design(t, &history[i].values, exec, progress)?;
        if v.pass() {
            best = i;
            verification = v;
        }
    }
    let kept_start = best != rounds[chosen].best;
    let scenario = t.scenario_of(&history[best].values).map_err(|e| invalid("tuned design", "", &e))?;
    let own = Case { alpha: None, flight: None, plant: Plant::Scenario, variant: vec![], seed: None };
    let runs = [
        evaluate(&t.scenario, t.controller, &own, Evaluation::Run),
        evaluate(&scenario, t.controller, &own, Evaluation::Run),
    ];
    Ok(Tuned { tune: t.clone(), history, rounds, best, scenario, verification, paper, runs, ended, kept_start })
}

#[cfg(test)]
mod tests;
