//! Requirements: a metric, a bound and the conditions it must hold over, read from a
//! TOML requirements file ([`mod@file`], documented in `docs/requirements.md`), and the one
//! checker ([`Bound::check`], [`Over::combine`]) that `rpfc verify` applies to every cell.
//!
//! A requirement names one metric ([`Metric`]): a linear margin at a break point
//! ([`MarginMetric`], from [`crate::analysis::Margins`]) or a metric of a nonlinear run
//! ([`RunMetric`], from [`crate::metrics::Metrics`]); a bound (`>= 6 dB`, `<= 0.1 deg`,
//! [`Bound`]); a statistic over its conditions ([`Over`]: every condition on its own, the
//! default, or the max / min / mean / a percentile of them); and the conditions
//! ([`Conditions`]: plants, command levels, envelope points, hardware variants, noise
//! seeds), which the verification job expands into cases.
//!
//! # Values
//! A metric's value at a condition is a [`Value`]: a number in the metric's unit,
//! `Unbounded` (a margin with no crossing of its kind: infinitely far, it passes every
//! `>=` bound) or `Unavailable` with the reason (no operating point, an unstable
//! linearized loop, a diverged run, a step metric without a step): a value that cannot be
//! evaluated **fails**, whatever the bound.
//!
//! Layer: pure; it imports the bottom helpers, the linear analysis' results and the run
//! metrics, nothing above them (the verification job, [`crate::jobs::verify`], plans and
//! flies the cases).

pub mod file;
mod metric;

pub use metric::{MarginMetric, Metric, RunMetric, Unit, MARGIN_METRICS, RUN_METRICS};

use serde::Serialize;

/// The comparison of a bound: `>=`, `<=`, and the strict `>`, `<` and `==` that
/// `rpfc campaign --require` has always accepted (so a check written before the
/// requirements file keeps its meaning).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum Op {
    /// The value must be at least the bound.
    #[serde(rename = ">=")]
    AtLeast,
    /// The value must be at most the bound.
    #[serde(rename = "<=")]
    AtMost,
    /// The value must be strictly above the bound.
    #[serde(rename = ">")]
    Above,
    /// The value must be strictly below the bound.
    #[serde(rename = "<")]
    Below,
    /// The value must equal the bound within [`EQUAL_TOLERANCE`] relative
    /// (`|v - b| <= 1e-12 (1 + |b|)`).
    #[serde(rename = "==")]
    Equal,
}

/// The relative tolerance of [`Op::Equal`].
pub const EQUAL_TOLERANCE: f64 = 1e-12;

impl Op {
    /// Every operator, longest symbol first (the order [`Op::split`] tries them in).
    pub const ALL: [Op; 5] = [Op::AtLeast, Op::AtMost, Op::Equal, Op::Above, Op::Below];

    /// `>=`, `<=`, `>`, `<` or `==`.
    pub fn symbol(self) -> &'static str {
        match self {
            Op::AtLeast => ">=",
            Op::AtMost => "<=",
            Op::Above => ">",
            Op::Below => "<",
            Op::Equal => "==",
        }
    }

    /// The operators as a reader is told them: `>=, <=, >, < or ==`.
    pub const ACCEPTED: &'static str = ">=, <=, >, < or ==";

    /// The one parser of a written comparison: the first operator in `text` and the
    /// text before and after it (`pfc.iae_p95 < 30` -> `("pfc.iae_p95 ", <, " 30")`);
    /// `None` without one. `=<`, `=>` and a lone `=` are not operators.
    ///
    /// ```
    /// use rpfc_sim::requirements::Op;
    /// assert_eq!(Op::split(">= 6 dB"), Some(("", Op::AtLeast, " 6 dB")));
    /// assert_eq!(Op::split("sdre.iae_p95<30"), Some(("sdre.iae_p95", Op::Below, "30")));
    /// assert_eq!(Op::split("a == 1"), Some(("a ", Op::Equal, " 1")));
    /// assert_eq!(Op::split("a = 1"), None);
    /// ```
    pub fn split(text: &str) -> Option<(&str, Op, &str)> {
        let pos = text.find(['<', '>', '='])?;
        let rest = &text[pos..];
        let op = Op::ALL.into_iter().find(|op| rest.starts_with(op.symbol()))?;
        Some((&text[..pos], op, &text[pos + op.symbol().len()..]))
    }

    /// Whether `shown` satisfies the operator against `bound`, and its distance to the
    /// bound (positive: inside; for `==`, minus the absolute difference).
    fn test(self, shown: f64, bound: f64) -> (bool, f64) {
        match self {
            Op::AtLeast => (shown >= bound, shown - bound),
            Op::AtMost => (shown <= bound, bound - shown),
            Op::Above => (shown > bound, shown - bound),
            Op::Below => (shown < bound, bound - shown),
            Op::Equal => {
                let d = (shown - bound).abs();
                (d <= EQUAL_TOLERANCE * (1.0 + bound.abs()), -d)
            }
        }
    }

    /// Whether an unbounded value (infinitely large) satisfies the operator.
    fn passes_unbounded(self) -> bool {
        matches!(self, Op::AtLeast | Op::Above)
    }
}

/// A bound as written (`>= 10 ms`): the operator, the number in the written unit, and
/// the unit's factor to the metric's own unit.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Bound {
    /// The operator.
    pub op: Op,
    /// The number as written (in [`Bound::unit`]).
    pub value: f64,
    /// The unit as written (`ms`), or the metric's own unit when none was written.
    pub unit: &'static str,
    /// Written unit -> the metric's unit (`ms` for a metric in s: 1e-3).
    #[serde(skip)]
    pub scale: f64,
}

impl Bound {
    /// `>= 10 ms`.
    pub fn text(&self) -> String {
        let v = fmt_number(self.value);
        if self.unit.is_empty() {
            format!("{} {v}", self.op.symbol())
        } else {
            format!("{} {v} {}", self.op.symbol(), self.unit)
        }
    }

    /// Check a value (in the metric's unit): the value and its distance to the bound in
    /// the bound's unit (positive: inside, by that much), and whether it passes.
    ///
    /// ```
    /// use rpfc_sim::requirements::{Bound, Op, Value};
    /// let b = Bound { op: Op::AtLeast, value: 10.0, unit: "ms", scale: 1e-3 };
    /// let c = b.check(&Value::Number(0.0089));
    /// assert!(!c.pass && (c.value.unwrap() - 8.9).abs() < 1e-9 && (c.margin_to_bound.unwrap() + 1.1).abs() < 1e-9);
    /// assert!(b.check(&Value::Unbounded).pass);
    /// assert!(!b.check(&Value::Unavailable("no operating point".into())).pass);
    /// ```
    pub fn check(&self, value: &Value) -> Cell {
        match value {
            Value::Number(v) => {
                let shown = v / self.scale;
                let (pass, margin) = self.op.test(shown, self.value);
                if !(shown.is_finite() && margin.is_finite()) {
                    return Cell {
                        value: None,
                        margin_to_bound: None,
                        pass: false,
                        note: Some("not a finite number".into()),
                    };
                }
                Cell { value: Some(shown), margin_to_bound: Some(margin), pass, note: None }
            }
            Value::Unbounded => Cell {
                value: None,
                margin_to_bound: None,
                pass: self.op.passes_unbounded(),
                note: Some("unbounded (no crossing of this kind)".into()),
            },
            Value::Unavailable(why) => {
                Cell { value: None, margin_to_bound: None, pass: false, note: Some(why.clone()) }
            }
        }
    }
}

/// A metric's value at one condition.
#[derive(Debug, Clone, PartialEq)]
pub enum Value {
    /// A number in the metric's unit.
    Number(f64),
    /// Infinitely far (a margin with no crossing of its kind).
    Unbounded,
    /// It cannot be evaluated, and why (it fails).
    Unavailable(String),
}

/// One cell of the verification matrix.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Cell {
    /// The value in the bound's unit (`None`: unbounded or unavailable).
    pub value: Option<f64>,
    /// Its distance to the bound in the bound's unit, positive inside.
    pub margin_to_bound: Option<f64>,
    /// Whether the requirement holds.
    pub pass: bool,
    /// Why there is no value (unbounded, or the reason it cannot be evaluated).
    pub note: Option<String>,
}

/// Which statistic of the conditions' values is checked.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub enum Over {
    /// Every condition on its own: one cell each (the default).
    #[serde(rename = "each")]
    Each,
    /// The largest value.
    #[serde(rename = "max")]
    Max,
    /// The smallest value.
    #[serde(rename = "min")]
    Min,
    /// The mean.
    #[serde(rename = "mean")]
    Mean,
    /// The nearest-rank percentile `p` (in (0, 100]): the `ceil(p n / 100)`-th smallest.
    #[serde(rename = "percentile")]
    Percentile(f64),
}

impl Over {
    /// `each`, `max`, `min`, `mean`, `p95`.
    pub fn name(self) -> String {
        match self {
            Over::Each => "each".into(),
            Over::Max => "max".into(),
            Over::Min => "min".into(),
            Over::Mean => "mean".into(),
            Over::Percentile(p) => format!("p{}", fmt_number(p)),
        }
    }

    /// The statistic of `values` (not [`Over::Each`]): `Unavailable` when any value is
    /// (with the count and the first reason); an unbounded value is larger than every
    /// number.
    ///
    /// ```
    /// use rpfc_sim::requirements::{Over, Value};
    /// let v: Vec<Value> = (1..=20).map(|i| Value::Number(i as f64)).collect();
    /// assert_eq!(Over::Percentile(95.0).combine(&v), Value::Number(19.0));
    /// assert_eq!(Over::Max.combine(&v), Value::Number(20.0));
    /// assert_eq!(Over::Mean.combine(&v), Value::Number(10.5));
    /// ```
    pub fn combine(self, values: &[Value]) -> Value {
        let bad: Vec<&String> =
            values.iter().filter_map(|v| if let Value::Unavailable(w) = v { Some(w) } else { None }).collect();
        if let Some(first) = bad.first() {
            return Value::Unavailable(format!(
                "{} of {} conditions cannot be evaluated ({first})",
                bad.len(),
                values.len()
            ));
        }
        if values.is_empty() {
            return Value::Unavailable("no condition".into());
        }
        let mut nums: Vec<f64> =
            values.iter().filter_map(|v| if let Value::Number(x) = v { Some(*x) } else { None }).collect();
        let unbounded = values.len() - nums.len();
        nums.sort_by(f64::total_cmp);
        let n = values.len();
        // sorted values with the unbounded ones last
        let at = |k: usize| if k < nums.len() { Value::Number(nums[k]) } else { Value::Unbounded };
        match self {
            Over::Each | Over::Max => at(n - 1),
            Over::Min => at(0),
            Over::Mean if unbounded > 0 => Value::Unbounded,
            Over::Mean => Value::Number(nums.iter().sum::<f64>() / n as f64),
            Over::Percentile(p) => at(((p / 100.0 * n as f64).ceil() as usize).clamp(1, n) - 1),
        }
    }
}

/// A plant set of a condition.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum PlantSet {
    /// The scenario's own truth plant.
    #[serde(rename = "scenario")]
    Scenario,
    /// The nominal plant (every uncertainty and disturbance 0).
    #[serde(rename = "nominal")]
    Nominal,
    /// The 256 corners of the scenario's uncertainty box and its centre (the campaigns'
    /// and `margins --corners`' corners).
    #[serde(rename = "corners")]
    Corners,
    /// [`Conditions::samples`] Monte Carlo draws in the box (uniform, the campaigns'
    /// sampling with [`Conditions::sample_seed`]).
    #[serde(rename = "monte-carlo")]
    MonteCarlo,
    /// The worst point of the box for the requirement's metric, found by `rpfc
    /// worst-case`'s search ([`crate::jobs::worst_case`]) at each command level, flight
    /// condition and variant, with [`Conditions::search_evaluations`] evaluations.
    #[serde(rename = "worst-case")]
    WorstCase,
}

impl PlantSet {
    /// Every plant set and its name in the file.
    pub const ALL: [(PlantSet, &'static str); 5] = [
        (PlantSet::Scenario, "scenario"),
        (PlantSet::Nominal, "nominal"),
        (PlantSet::Corners, "corners"),
        (PlantSet::MonteCarlo, "monte-carlo"),
        (PlantSet::WorstCase, "worst-case"),
    ];
}

/// A Mach x altitude grid (every pair), each point flown with its own plant sets.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Envelope {
    /// Mach numbers.
    pub mach: Vec<f64>,
    /// Geometric altitudes (m).
    pub altitude: Vec<f64>,
    /// The plants at each point (default: nominal).
    pub plants: Vec<PlantSet>,
}

/// The conditions a requirement must hold over: (the scenario's flight condition x
/// `plants`, plus every envelope point x its plants) x `alpha` x the hardware variants
/// x the noise seeds (the seeds multiply run metrics only).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Conditions {
    /// The plants at the scenario's own flight condition (default: the scenario's plant).
    pub plants: Vec<PlantSet>,
    /// Monte Carlo draws of `monte-carlo` (default 100).
    pub samples: usize,
    /// The Monte Carlo draws' seed, and the worst-case search's (default 1).
    pub sample_seed: u64,
    /// Evaluations of each worst-case search (default 300).
    pub search_evaluations: usize,
    /// Constant commands (deg). `None`: a margin is checked at each of the scenario
    /// reference's command levels, a run flies the scenario's own reference.
    pub alpha: Option<Vec<f64>>,
    /// Envelope points, if any.
    pub envelope: Option<Envelope>,
    /// Hardware variants: `KEY=LO:HI` (the two ends) or `KEY=LO:HI:STEP` (every grid
    /// value), the product over the keys; checked against the scenario by the job.
    pub vary: Vec<String>,
    /// Noise seeds of the runs (`None`: the scenario's seed).
    pub noise_seeds: Option<Vec<u64>>,
}

impl Default for Conditions {
    fn default() -> Self {
        Self {
            plants: vec![PlantSet::Scenario],
            samples: 100,
            sample_seed: 1,
            search_evaluations: 300,
            alpha: None,
            envelope: None,
            vary: vec![],
            noise_seeds: None,
        }
    }
}

/// One requirement.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Requirement {
    /// Its name (unique in the file).
    pub name: String,
    /// What is measured.
    pub metric: Metric,
    /// The bound.
    pub bound: Bound,
    /// The statistic over the conditions.
    pub over: Over,
    /// The conditions.
    pub conditions: Conditions,
}

impl Requirement {
    /// A requirement written as a command-line shorthand (`--require-pm 45`): the bound
    /// in the metric's own unit, the default conditions.
    ///
    /// ```
    /// use rpfc_sim::requirements::{file, Op, Requirement};
    /// let pm = file::metric("pm", None, &|k| k.to_string()).unwrap();
    /// let r = Requirement::shorthand("require-pm", pm, Op::AtLeast, 45.0);
    /// assert_eq!((r.bound.text(), r.metric.name()), (">= 45 deg".to_string(), "pm@plant-input".to_string()));
    /// ```
    pub fn shorthand(name: &str, metric: Metric, op: Op, value: f64) -> Self {
        let bound = Bound { op, value, unit: metric.unit().name(), scale: 1.0 };
        Self { name: name.into(), metric, bound, over: Over::Each, conditions: Conditions::default() }
    }

    /// Its cell on one margins report, by the one checker (`None`: a run metric, which
    /// a margins report does not have).
    pub fn check_margins(&self, m: &crate::analysis::Margins) -> Option<Cell> {
        match self.metric {
            Metric::Margin { metric, .. } => Some(self.bound.check(&metric.value(m))),
            Metric::Run { .. } => None,
        }
    }
}

/// A number as written in files: the shortest text that reads back to it, `-0` as `0`.
pub fn fmt_number(v: f64) -> String {
    format!("{}", v + 0.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn b(op: Op, value: f64) -> Bound {
        Bound { op, value, unit: "", scale: 1.0 }
    }

    #[test]
    fn every_operator_checks_its_boundary() {
        let at = |op, v: f64| b(op, 2.0).check(&Value::Number(v)).pass;
        // on the bound: the inclusive operators and == pass, the strict ones fail
        assert_eq!(Op::ALL.map(|op| at(op, 2.0)), [true, true, true, false, false]);
        assert_eq!(Op::ALL.map(|op| at(op, 2.5)), [true, false, false, true, false]);
        assert_eq!(Op::ALL.map(|op| at(op, 1.5)), [false, true, false, false, true]);
        assert!(at(Op::Equal, 2.0 + 1e-12) && !at(Op::Equal, 2.0 + 1e-10));
        let c = b(Op::Below, 2.0).check(&Value::Number(1.5));
        assert_eq!(c.margin_to_bound, Some(0.5));
        assert_eq!(b(Op::Equal, 2.0).check(&Value::Number(1.5)).margin_to_bound, Some(-0.5));
        // unbounded: infinitely large
        assert_eq!(Op::ALL.map(|op| b(op, 2.0).check(&Value::Unbounded).pass), [true, false, false, true, false]);
        for op in Op::ALL {
            assert_eq!(Op::split(&format!("x {} 1", op.symbol())), Some(("x ", op, " 1")));
        }
        assert_eq!(Op::split("x => 1"), None);
        assert_eq!(Op::split("x =< 1"), None);
    }
}
