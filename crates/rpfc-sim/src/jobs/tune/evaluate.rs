//! One design evaluated on the active conditions: its violation and objective (the
//! cost of [`super`]'s module docs), the margins first, the runs of the run requirements
//! only when every margin holds; and the initial active set.

use std::collections::{BTreeMap, BTreeSet};
use std::sync::atomic::AtomicUsize;

use super::{Design, Plan, Tune, BIG, INVALID, UNAVAILABLE};
use crate::analysis::breaks::BreakPoint;
use crate::batch::{for_each_ordered, BatchError, Exec};
use crate::jobs::case::{evaluate, evaluation_of, value_of, BreakKey, Evaluation, Outcome, Plant};
use crate::requirements::{Cell, MarginMetric, Metric, Over, Requirement, Value};
use crate::scenario::Scenario;

/// A requirement's violation in a cell (0 when it passes).
pub fn violation(r: &Requirement, cell: &Cell) -> f64 {
    if cell.pass {
        return 0.0;
    }
    let scale = if r.bound.value.abs() > 0.0 { r.bound.value.abs() } else { 1.0 };
    match cell.margin_to_bound {
        Some(m) => (-m / scale).clamp(0.0, UNAVAILABLE),
        None => UNAVAILABLE,
    }
}

/// The worst cell of a requirement over `values` (its statistic's, for a statistic).
fn worst_cell(r: &Requirement, values: &[Value]) -> Cell {
    if r.over != Over::Each {
        return r.bound.check(&r.over.combine(values));
    }
    let cells: Vec<Cell> = values.iter().map(|v| r.bound.check(v)).collect();
    let key = |c: &Cell| {
        if c.pass {
            c.margin_to_bound.unwrap_or(f64::INFINITY)
        } else {
            c.margin_to_bound.unwrap_or(f64::NEG_INFINITY)
        }
    };
    cells.into_iter().min_by(|a, b| key(a).total_cmp(&key(b))).unwrap_or(Cell {
        value: None,
        margin_to_bound: None,
        pass: false,
        note: Some("no condition".into()),
    })
}

/// The evaluator of designs on an active set.
pub(super) struct Evaluator<'a> {
    pub(super) tune: &'a Tune,
    pub(super) plan: &'a Plan,
    pub(super) active: &'a BTreeSet<usize>,
    pub(super) exec: &'a Exec,
}

impl Evaluator<'_> {
    fn outcomes(&self, sc: &Scenario, evals: &[(usize, Evaluation)]) -> Result<Vec<Outcome>, BatchError> {
        let mut out = Vec::with_capacity(evals.len());
        let kind = self.tune.controller;
        for_each_ordered(
            self.exec,
            [0, evals.len()],
            &AtomicUsize::new(0),
            |i| Ok(evaluate(sc, kind, &self.plan.cases[evals[i].0], evals[i].1)),
            |_, o| {
                out.push(o);
                Ok(())
            },
        )?;
        Ok(out)
    }

    pub(super) fn design(&self, round: usize, start: usize, values: Vec<f64>) -> Result<Design, BatchError> {
        let t = self.tune;
        let n = t.requirements.len();
        let mut d = Design {
            round,
            start,
            values,
            cost: INVALID,
            violation: 0.0,
            objective: Value::Unavailable("not evaluated".into()),
            worst: vec![None; n],
            worst_dm: None,
            conditions: self.active.len(),
            invalid: None,
        };
        let sc = match t.scenario_of(&d.values) {
            Ok(sc) => sc,
            Err(e) => {
                d.invalid = Some(e);
                return Ok(d);
            }
        };
        let active_of = |r: usize| -> Vec<usize> {
            self.plan.per_req[r].iter().copied().filter(|c| self.active.contains(c)).collect()
        };
        let is_margin = |r: usize| matches!(t.requirements[r].metric, Metric::Margin { .. });
        // 1. the margins at the active conditions (and the plant input's, for the delay margin)
        let input = Evaluation::Margins(BreakKey::of(BreakPoint::PlantInput));
        let mut first: Vec<(usize, Evaluation)> = Vec::new();
        let mut seen = BTreeSet::new();
        for r in (0..n).filter(|r| is_margin(*r)) {
            for c in active_of(r) {
                for e in [evaluation_of(&t.requirements[r].metric), input] {
                    if seen.insert((c, e)) {
                        first.push((c, e));
                    }
                }
            }
        }
        // the objective's runs
        for &c in &self.plan.objective {
            if seen.insert((c, Evaluation::Run)) {
                first.push((c, Evaluation::Run));
            }
        }
        let mut done: BTreeMap<(usize, Evaluation), Outcome> = BTreeMap::new();
        for (k, o) in first.iter().zip(self.outcomes(&sc, &first)?) {
            done.insert(*k, o);
        }
        let dm = Metric::Margin { metric: MarginMetric::Dm, at: BreakPoint::PlantInput };
        d.worst_dm = done
            .iter()
            .filter(|(k, _)| k.1 == input)
            .filter_map(|(_, o)| if let Value::Number(x) = value_of(&dm, o) { Some(x) } else { None })
            .reduce(f64::min);
        let check = |r: usize, done: &BTreeMap<(usize, Evaluation), Outcome>, d: &mut Design| {
            let req = &t.requirements[r];
            let what = evaluation_of(&req.metric);
            let values: Vec<Value> = active_of(r).iter().map(|c| value_of(&req.metric, &done[&(*c, what)])).collect();
            let cell = worst_cell(req, &values);
            d.violation += violation(req, &cell);
            d.worst[r] = Some(cell);
        };
        for r in (0..n).filter(|r| is_margin(*r)) {
            check(r, &done, &mut d);
        }
        // 2. the run requirements, only for a design that meets every margin
        if d.violation == 0.0 {
            let mut second: Vec<(usize, Evaluation)> = Vec::new();
            for r in (0..n).filter(|r| !is_margin(*r)) {
                for c in active_of(r) {
                    if seen.insert((c, Evaluation::Run)) {
                        second.push((c, Evaluation::Run));
                    }
                }
            }
            for (k, o) in second.iter().zip(self.outcomes(&sc, &second)?) {
                done.insert(*k, o);
            }
            for r in (0..n).filter(|r| !is_margin(*r)) {
                check(r, &done, &mut d);
            }
        }
        let values: Vec<Value> =
            self.plan.objective.iter().map(|c| value_of(&t.objective.metric, &done[&(*c, Evaluation::Run)])).collect();
        d.objective = t.objective.over.combine(&values);
        let j = match &d.objective {
            Value::Number(x) if x.is_finite() => Some(x.clamp(-BIG / 10.0, BIG / 10.0)),
            _ => None,
        };
        d.cost = match j {
            Some(j) if d.violation == 0.0 => j,
            Some(_) => BIG + d.violation,
            None => BIG + d.violation + UNAVAILABLE,
        };
        Ok(d)
    }
}

/// The initial active set: each requirement's cases at the scenario's own plant, the
/// all-plus corner, the nominal plant or the first draw (at the scenario's flight
/// condition), else its first case.
pub(super) fn initial_active(plan: &Plan) -> BTreeSet<usize> {
    let mut active = BTreeSet::new();
    for ids in &plan.per_req {
        let own: Vec<usize> = ids
            .iter()
            .copied()
            .filter(|c| {
                let case = &plan.cases[*c];
                case.flight.is_none()
                    && matches!(
                        case.plant,
                        Plant::Scenario | Plant::Nominal | Plant::Corner(0) | Plant::Sample { i: 0, .. }
                    )
            })
            .collect();
        match own.is_empty() {
            true => active.extend(ids.first()),
            false => active.extend(own),
        }
    }
    active
}
