//! `rpfc worst-case`: the worst value of one metric over the continuous uncertainty box,
//! found by search, not only at the corners. A job: it may import every layer below the
//! jobs and its sibling jobs (each point is flown or analysed exactly as a `verify` case,
//! [`crate::jobs::case::Case`]).
//!
//! # The box
//! The scenario's eight uncertainty and disturbance bounds `b = |[Δf1, Δb1, Δf2, Δb2, Δτ,
//! Δd1, Δd2, Δd3]|` (each parameter in `[-b_j, b_j]`) and every `--vary KEY=LO:HI` (in
//! `[LO, HI]`; one of the eight replaces that parameter's range), and, with `--alpha
//! LO:HI` ([`Search::alpha_range`]), the command level, in normalized
//! coordinates `z` in `[-1, 1]^n` (`z = -1`: the low end). Dimensions of zero width are
//! not searched.
//!
//! # The search
//! 1. Every corner of the box (`2^n`, at most [`MAX_CORNERS`]) and its centre, on the
//!    batch engine: the **worst corner**.
//! 2. Nelder-Mead (argmin's, [`argmin::solver::neldermead::NelderMead`]) from the worst
//!    corner and from `starts` random points (ChaCha8 stream `k` of `seed`), the starts in
//!    parallel on the batch engine, each within its share of the evaluation budget. Bounds
//!    by transformation: the simplex moves in `w`, and `z = sin(w)` stays in the box.
//! 3. The metric along the line from the box's centre through the worst point found, to
//!    the box's boundary (the figure).
//!
//! Worse is lower for a margin (higher for `ms` and `mt`) and higher for a run metric; a
//! point that cannot be evaluated (no operating point, an unstable linearized loop, a
//! diverged run) is worse than every number, and is reported as such.
//!
//! The result depends only on the scenario, the settings and the seed (each start is
//! sequential and deterministic, the starts are collected in order), unless the time
//! limit or a stop ends the search first: then the best point so far is kept and said.
//!
//! Why argmin: a maintained, pure-Rust optimization crate (no system library, unlike
//! nlopt) whose Nelder-Mead is derivative-free and needs no gradient of a max-function;
//! with default features off it adds no thread pool or allocator of its own (cmaes, the
//! other candidate, brings a second nalgebra version).

mod files;

use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::Mutex;
use std::time::Instant;

use argmin::core::{CostFunction, Executor};
use argmin::solver::neldermead::NelderMead;
use rand_chacha::rand_core::{Rng, SeedableRng};

pub use files::{write_into, HISTORY_HEADER};

use crate::batch::{for_each_ordered, invalid, BatchError, Exec};
use crate::controllers::ControllerKind;
use crate::jobs::campaign::sampling::bounds;
use crate::jobs::campaign::vary::{self, Vary, PAPER_KEYS};
use crate::jobs::case::{self, Case, Plant};
use crate::requirements::{MarginMetric, Metric, Value};
use crate::scenario::Scenario;
use crate::text::BadValue;

/// The key of the command-level dimension (`--alpha LO:HI`) in `history.csv` and
/// `summary.md`.
pub const ALPHA_KEY: &str = "alpha";

/// `alpha` (`rpfc worst-case --alpha`): one command level `A` or a range `LO:HI` (deg, within ±90, `LO <= HI`),
/// the level then searched as a dimension of the box.
///
/// ```
/// use rpfc_sim::jobs::worst_case::parse_alpha;
/// assert_eq!(parse_alpha("5"), Ok((Some(5.0), None)));
/// assert_eq!(parse_alpha("-2:10"), Ok((None, Some([-2.0, 10.0]))));
/// assert!(parse_alpha("10:2").unwrap_err().to_string().starts_with("alpha = 10:2: expected"));
/// ```
pub fn parse_alpha(text: &str) -> Result<(Option<f64>, Option<[f64; 2]>), BadValue> {
    let max = crate::analysis::files::MAX_ALPHA;
    let bad = || {
        BadValue::new(
            "alpha",
            crate::text::quoted(text),
            format!("a number A or a range LO:HI (deg) with -{max} <= LO <= HI <= {max}"),
        )
    };
    let num = |s: &str| s.trim().parse::<f64>().ok().filter(|v| v.is_finite() && v.abs() <= max).ok_or_else(bad);
    match text.split_once(':') {
        None => Ok((Some(num(text)? + 0.0), None)),
        Some((lo, hi)) => {
            let (lo, hi) = (num(lo)? + 0.0, num(hi)? + 0.0);
            if lo > hi {
                return Err(bad());
            }
            Ok((None, Some([lo, hi])))
        }
    }
}

/// The most corners evaluated (the box's dimensions of nonzero width: at most 12).
pub const MAX_CORNERS: usize = 4096;

/// A search to make.
#[derive(Debug, Clone)]
pub struct Search {
    /// The scenario (its bounds are the box).
    pub scenario: Scenario,
    /// The controller.
    pub controller: ControllerKind,
    /// The metric.
    pub metric: Metric,
    /// The command level (deg): a margin's operating point (default 0), a run's step
    /// (`None`: the scenario's reference).
    pub alpha: Option<f64>,
    /// The command level as a dimension of the box instead (`[LO, HI]` deg, the last
    /// dimension, key [`ALPHA_KEY`]); excludes [`Search::alpha`].
    pub alpha_range: Option<[f64; 2]>,
    /// More keys of the box (`--vary`).
    pub vary: Vec<Vary>,
    /// Seed of the random starts.
    pub seed: u64,
    /// Random starts beside the worst corner.
    pub starts: usize,
    /// The most evaluations in all (corners, searches and the line).
    pub max_evaluations: usize,
    /// The most wall-clock time (s) for the search phase.
    pub max_time: Option<f64>,
    /// Points on the line through the worst point.
    pub line_points: usize,
}

/// One dimension of the box.
#[derive(Debug, Clone, PartialEq)]
pub struct Dim {
    /// The scenario key (`uncertainty.f2`, `loop.input_delay`).
    pub key: String,
    /// Its range.
    pub lo: f64,
    /// Its range.
    pub hi: f64,
}

/// One evaluated point.
#[derive(Debug, Clone, PartialEq)]
pub struct Point {
    /// Which phase: `corner`, `start K`, `line`.
    pub phase: String,
    /// The values of the dimensions.
    pub x: Vec<f64>,
    /// The metric's value there.
    pub value: Value,
}

/// How the search ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Ended {
    /// The evaluation budget or the optimizer's convergence.
    Budget,
    /// The time limit.
    Time,
    /// A stop request (Ctrl-C).
    Stopped,
}

/// A search's result.
#[derive(Debug, Clone)]
pub struct Found {
    /// The search.
    pub search: Search,
    /// The dimensions.
    pub dims: Vec<Dim>,
    /// Every evaluation, in order (corners, then each start's, then the line).
    pub history: Vec<Point>,
    /// The worst corner (an index into `history`).
    pub worst_corner: usize,
    /// The worst point (an index into `history`).
    pub worst: usize,
    /// The line: `(t, index into history)`, `t = 0` the centre, `t = 1` the worst point.
    pub line: Vec<(f64, usize)>,
    /// How the search ended.
    pub ended: Ended,
}

/// How bad a value is (larger: worse).
pub fn badness(metric: &Metric, v: &Value) -> f64 {
    let higher_is_worse = match metric {
        Metric::Margin { metric, .. } => matches!(metric, MarginMetric::Ms | MarginMetric::Mt),
        Metric::Run { .. } => true,
    };
    match v {
        Value::Unavailable(_) => f64::INFINITY,
        Value::Unbounded if higher_is_worse => f64::INFINITY,
        Value::Unbounded => f64::NEG_INFINITY,
        Value::Number(x) if higher_is_worse => *x,
        Value::Number(x) => -x,
    }
}

/// A large finite stand-in for the optimizer (it cannot order infinities).
const HUGE: f64 = 1e12;

impl Search {
    /// The dimensions of the box (zero-width ones included), checked.
    pub fn dims(&self) -> Result<Vec<Dim>, BatchError> {
        vary::check(&self.scenario, &self.vary, true)?;
        let b = bounds(&self.scenario);
        let mut dims: Vec<Dim> =
            PAPER_KEYS.iter().zip(b).map(|(k, b)| Dim { key: k.to_string(), lo: -b.abs(), hi: b.abs() }).collect();
        for v in &self.vary {
            match vary::paper_index(&v.key) {
                Some(j) => dims[j] = Dim { key: v.key.clone(), lo: v.lo, hi: v.hi },
                None => dims.push(Dim { key: v.key.clone(), lo: v.lo, hi: v.hi }),
            }
        }
        if let Some([lo, hi]) = self.alpha_range {
            dims.push(Dim { key: ALPHA_KEY.into(), lo, hi });
        }
        Ok(dims)
    }

    /// Check the settings (before anything is written).
    pub fn validate(&self) -> Result<(), BatchError> {
        if self.max_evaluations == 0 || self.max_evaluations > 1_000_000 {
            return Err(invalid("evaluations", self.max_evaluations, "1 to 1000000"));
        }
        if self.starts > 1000 {
            return Err(invalid("starts", self.starts, "0 to 1000"));
        }
        if self.line_points < 2 || self.line_points > 1000 {
            return Err(invalid("line_points", self.line_points, "2 to 1000"));
        }
        if let Some(t) = self.max_time {
            if t.is_infinite() {
                // `1e400` reads as infinity: say so rather than print `inf`
                return Err(invalid("time", "a number beyond the range of a double", "a finite number of seconds > 0"));
            }
            if t.is_nan() || t <= 0.0 {
                return Err(invalid("time", t, "a number of seconds > 0"));
            }
        }
        if let Some(a) = self.alpha
            && !(a.is_finite() && a.abs() <= crate::analysis::files::MAX_ALPHA)
        {
            return Err(invalid("alpha", a, "a number within ±90 deg"));
        }
        if let Some([lo, hi]) = self.alpha_range {
            let ok = |v: f64| v.is_finite() && v.abs() <= crate::analysis::files::MAX_ALPHA;
            if !(ok(lo) && ok(hi) && lo <= hi) || self.alpha.is_some() {
                return Err(invalid(
                    "alpha",
                    format!("{}:{}", crate::requirements::fmt_number(lo), crate::requirements::fmt_number(hi)),
                    "one level A, or one range LO:HI with -90 <= LO <= HI <= 90 deg",
                ));
            }
            if let Metric::Run { .. } = self.metric
                && self.scenario.duration < case::MIN_LEVEL_DURATION
            {
                return Err(invalid(
                    "alpha",
                    format!("{}:{}", crate::requirements::fmt_number(lo), crate::requirements::fmt_number(hi)),
                    &format!(
                        "a scenario of at least {} s to fly a command level in (this one lasts {} s)",
                        case::MIN_LEVEL_DURATION,
                        self.scenario.duration
                    ),
                ));
            }
        }
        Ok(())
    }

    /// The case at `x` (the values of the dimensions).
    pub fn case(&self, dims: &[Dim], x: &[f64]) -> Case {
        let mut p = [0.0; 8];
        let mut variant = Vec::new();
        let mut level = self.alpha;
        for (k, (d, v)) in dims.iter().zip(x).enumerate() {
            if k < 8 {
                p[k] = *v;
            } else if self.alpha_range.is_some() && k + 1 == dims.len() {
                // the command level, rounded to 1e-9 deg as every alpha of a case label
                level = Some((*v * 1e9).round() / 1e9 + 0.0);
            } else {
                variant.push((Vary { key: d.key.clone(), lo: d.lo, hi: d.hi, step: None }, *v));
            }
        }
        let alpha = match self.metric {
            Metric::Margin { .. } => Some(level.unwrap_or(0.0)),
            Metric::Run { .. } => level,
        };
        Case { alpha, flight: None, plant: Plant::Point(p), variant, seed: None }
    }

    fn value(&self, dims: &[Dim], x: &[f64]) -> Value {
        case::value_at(&self.scenario, self.controller, &self.metric, &self.case(dims, x))
    }
}

/// The searched dimensions' values of `z` (zero-width dimensions at their value).
fn to_x(dims: &[Dim], active: &[usize], z: &[f64]) -> Vec<f64> {
    let mut x: Vec<f64> = dims.iter().map(|d| 0.5 * (d.lo + d.hi)).collect();
    for (k, &j) in active.iter().enumerate() {
        let d = &dims[j];
        x[j] = match z[k] {
            z if z >= 1.0 => d.hi,
            z if z <= -1.0 => d.lo,
            z => 0.5 * (d.lo + d.hi) + 0.5 * (d.hi - d.lo) * z,
        };
    }
    x
}

struct Problem<'a> {
    search: &'a Search,
    dims: &'a [Dim],
    active: &'a [usize],
    budget: usize,
    deadline: Option<Instant>,
    stop: &'a AtomicBool,
    out: &'a Mutex<Vec<(Vec<f64>, Value)>>,
    ended: &'a Mutex<Option<Ended>>,
}

impl CostFunction for Problem<'_> {
    type Param = Vec<f64>;
    type Output = f64;

    fn cost(&self, w: &Vec<f64>) -> Result<f64, argmin::core::Error> {
        let mut out = self.out.lock().unwrap_or_else(|e| e.into_inner());
        let end = if self.stop.load(Ordering::Relaxed) {
            Some(Ended::Stopped)
        } else if self.deadline.is_some_and(|d| Instant::now() > d) {
            Some(Ended::Time)
        } else if out.len() >= self.budget {
            Some(Ended::Budget)
        } else {
            None
        };
        if let Some(e) = end {
            // not an Err: argmin's Nelder-Mead unwraps the costs of its first simplex. The
            // worst cost for the minimizer, nothing evaluated or recorded: the optimizer
            // runs out its few remaining iterations at once.
            *self.ended.lock().unwrap_or_else(|e| e.into_inner()) = Some(e);
            return Ok(HUGE);
        }
        let z: Vec<f64> = w.iter().map(|w| w.sin()).collect();
        let x = to_x(self.dims, self.active, &z);
        let v = self.search.value(self.dims, &x);
        let b = badness(&self.search.metric, &v).clamp(-HUGE, HUGE);
        out.push((x, v));
        // the optimizer minimizes: the worst is the largest badness
        Ok(-b)
    }
}

/// Run the search on `exec`; `progress` counts evaluations, `stop` ends it early (the
/// best point so far is kept).
pub fn search(s: &Search, exec: &Exec, progress: &AtomicUsize, stop: &AtomicBool) -> Result<Found, BatchError> {
    s.validate()?;
    let dims = s.dims()?;
    let active: Vec<usize> = (0..dims.len()).filter(|&j| dims[j].hi > dims[j].lo).collect();
    if active.len() > 12 {
        return Err(invalid("vary", format!("{} dimensions", active.len()), "at most 12 dimensions of nonzero width"));
    }
    let start = Instant::now();
    let deadline = s.max_time.map(|t| start + std::time::Duration::from_secs_f64(t));
    let mut history: Vec<Point> = Vec::new();

    // 1. the corners and the centre
    let n_corners = 1usize << active.len();
    let corner_z = |i: usize| -> Vec<f64> {
        if i == n_corners {
            return vec![0.0; active.len()];
        }
        (0..active.len()).map(|k| if (i >> k) & 1 == 1 { -1.0 } else { 1.0 }).collect()
    };
    let corner_budget = (n_corners + 1).min(MAX_CORNERS + 1).min(s.max_evaluations);
    for_each_ordered(
        exec,
        [0, corner_budget],
        progress,
        |i| {
            let x = to_x(&dims, &active, &corner_z(i));
            let v = s.value(&dims, &x);
            Ok(Point { phase: if i == n_corners { "centre".into() } else { "corner".into() }, x, value: v })
        },
        |_, p| {
            history.push(p);
            Ok(())
        },
    )?;
    let worse = |a: &Point, b: &Point| badness(&s.metric, &a.value).total_cmp(&badness(&s.metric, &b.value));
    let worst_of = |h: &[Point]| (0..h.len()).max_by(|a, b| worse(&h[*a], &h[*b]).then(b.cmp(a)));
    // the worst corner (the centre only when the box has no corner within the budget)
    let corners: Vec<Point> = history.iter().filter(|p| p.phase == "corner").cloned().collect();
    let worst_corner = match worst_of(&corners) {
        Some(k) => history.iter().position(|p| *p == corners[k]).unwrap_or(0),
        None => worst_of(&history).ok_or_else(|| invalid("evaluations", s.max_evaluations, "at least 1"))?,
    };

    // 2. Nelder-Mead from the worst corner and random starts
    let left = s.max_evaluations.saturating_sub(history.len() + s.line_points);
    let runs = s.starts + 1;
    let per_start = left / runs;
    let mut ended = Ended::Budget;
    if per_start > active.len() + 1 && !active.is_empty() {
        let wc = &history[worst_corner].x;
        let w_corner: Vec<f64> = active
            .iter()
            .map(|&j| {
                let d = &dims[j];
                let z = ((wc[j] - 0.5 * (d.lo + d.hi)) / (0.5 * (d.hi - d.lo))).clamp(-1.0, 1.0);
                z.asin()
            })
            .collect();
        let stop_ref = stop;
        let results = Mutex::new(Vec::new());
        for_each_ordered(
            exec,
            [0, runs],
            progress,
            |k| {
                let w0: Vec<f64> = if k == 0 {
                    w_corner.clone()
                } else {
                    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(s.seed);
                    rng.set_stream(k as u64);
                    (0..active.len())
                        .map(|_| {
                            let u = (rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64;
                            (u * 2.0 - 1.0) * std::f64::consts::FRAC_PI_2
                        })
                        .collect()
                };
                let mut simplex = vec![w0.clone()];
                for i in 0..active.len() {
                    let mut v = w0.clone();
                    // toward the box's inside from a corner
                    v[i] += if w0[i] > 0.0 { -0.4 } else { 0.4 };
                    simplex.push(v);
                }
                let (out, end) = (Mutex::new(Vec::new()), Mutex::new(None));
                let problem = Problem {
                    search: s,
                    dims: &dims,
                    active: &active,
                    budget: per_start,
                    deadline,
                    stop: stop_ref,
                    out: &out,
                    ended: &end,
                };
                let solver = NelderMead::new(simplex)
                    .with_sd_tolerance(1e-9)
                    .map_err(|e| invalid("optimizer", e, "valid settings"))?;
                // what was evaluated is kept, however the optimizer ends
                let _ = Executor::new(problem, solver).configure(|st| st.max_iters(per_start as u64)).run();
                let out = out.into_inner().unwrap_or_else(|e| e.into_inner());
                let end = end.into_inner().unwrap_or_else(|e| e.into_inner());
                Ok((k, out, end))
            },
            |_, r| {
                results.lock().unwrap_or_else(|e| e.into_inner()).push(r);
                Ok(())
            },
        )?;
        for (k, out, end) in results.into_inner().unwrap_or_else(|e| e.into_inner()) {
            if let Some(e @ (Ended::Time | Ended::Stopped)) = end {
                ended = e;
            }
            let phase = if k == 0 { "start 0 (worst corner)".to_string() } else { format!("start {k}") };
            history.extend(out.into_iter().map(|(x, value)| Point { phase: phase.clone(), x, value }));
        }
    }
    let worst = worst_of(&history).unwrap_or(worst_corner);

    // 3. the line from the centre through the worst point, to the box's boundary
    let centre: Vec<f64> = dims.iter().map(|d| 0.5 * (d.lo + d.hi)).collect();
    let xw = history[worst].x.clone();
    let reach = active
        .iter()
        .map(|&j| {
            let half = 0.5 * (dims[j].hi - dims[j].lo);
            ((xw[j] - centre[j]) / half).abs()
        })
        .fold(0.0f64, f64::max);
    let t_max = if reach > 1e-12 { 1.0 / reach } else { 1.0 };
    let mut line = Vec::new();
    if stop.load(Ordering::Relaxed) {
        ended = Ended::Stopped;
    } else {
        let n = s.line_points;
        let ts: Vec<f64> = (0..n).map(|k| t_max * k as f64 / (n - 1) as f64).collect();
        let mut pts = Vec::new();
        for_each_ordered(
            exec,
            [0, n],
            progress,
            |k| {
                let x: Vec<f64> = centre.iter().zip(&xw).map(|(c, w)| c + ts[k] * (w - c)).collect();
                let v = s.value(&dims, &x);
                Ok(Point { phase: "line".into(), x, value: v })
            },
            |k, p| {
                pts.push((ts[k], p));
                Ok(())
            },
        )?;
        for (t, p) in pts {
            history.push(p);
            line.push((t, history.len() - 1));
        }
    }
    // the line may pass a worse point than the search found
    let worst = worst_of(&history).unwrap_or(worst);
    Ok(Found { search: s.clone(), dims, history, worst_corner, worst, line, ended })
}
