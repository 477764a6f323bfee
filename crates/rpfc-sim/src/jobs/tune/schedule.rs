//! `rpfc tune --envelope`: a gain schedule. The tuning of [`super`] at every point of a
//! Mach x altitude grid, each point warm-started from its neighbour's tuned design, the
//! designs written as grids ([`crate::scenario::grid`]) that the scheduled controllers
//! interpolate in flight, and the schedule verified over the envelope like one design.
//!
//! # Points and order
//! Point `(im, ia)` flies the scenario at Mach `mach[im]`, altitude `altitude[ia]`
//! ([`crate::jobs::envelope::scenario_at`], `rpfc envelope`'s function), with every
//! requirement's conditions at that flight condition. The points are tuned in a snake
//! order over the grid (Mach-major, the altitude up at even Mach indices and down at odd
//! ones), so that each point after the first is the grid neighbour of the one before:
//! its round 0 starts from that neighbour's tuned design ([`super::tune_from`]), the first
//! point from the scenario's own design, each with [`Tune::starts`] random starts beside.
//! When that search ends without a design that passes the point's verification, the point
//! is tuned once more from the scenario's own design (`restarted`): a neighbour's design
//! can lead the search away from a region the scenario's design is in. The better of the
//! two is kept (passing first, then the smaller verified violation, then the smaller
//! objective, the first on a tie), with both searches' designs in its history (the
//! restart's rounds after the first's). [`Tune::max_evaluations`] and [`Tune::max_time`]
//! bound each search.
//!
//! # The keys
//! Only the schedulable keys ([`SCHEDULABLE`]): a whole-number key (`pfc.coincidence`,
//! `pfc.base_functions`) cannot be a grid, so it is refused (tune it once without
//! `--envelope`, then schedule the rest on the tuned scenario). A requirement with envelope
//! conditions of its own is refused: the grid is the envelope.
//!
//! # The schedule and its verification
//! The scheduled scenario ([`Scheduled::scenario`], `tuned.toml`) is the scenario with
//! every tuned key a grid over the tuning grid, its values each point's tuned design. A
//! scenario without `[flight]` gets one (a grid over altitude is read at the flight's
//! altitude): its own Mach at the standard altitude of its own density (fig2's v and rho:
//! Mach 3 at 6083.8 m). It is verified ([`crate::jobs::verify::verify`]) with
//! every requirement's conditions at its own flight condition and at every point of the
//! grid refined by the midpoints of its cells (the grid's `2n - 1` values per axis, with the
//! requirement's own plants), which a schedule must pass too: there the controllers
//! interpolate. That requirements file ([`Scheduled::requirements_text`],
//! `requirements.toml`) is written, so `rpfc verify requirements.toml -s tuned.toml`
//! reproduces the verification. At a grid point the scheduled controllers' values are the
//! point's design bit for bit, so there the verification repeats the point's own.
//!
//! # A stop
//! A stop request ends the current point's search with its best design so far (verified);
//! the points not reached take the last tuned design (the start they would have had) and
//! are listed as not tuned; the schedule's envelope verification is not run.

use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

use super::{tune_from, verified_violation, Ended, Progress, Tune, Tuned};
use crate::batch::{invalid, BatchError, Exec};
use crate::jobs::envelope::scenario_at;
use crate::jobs::verify::{verify, Verification};
use crate::requirements::{PlantSet, Requirement};
use crate::scenario::replace::{replace, Change};
use crate::scenario::Scenario;
use rpfc_core::schedule::{MAX_GRID_NODES, MAX_TABLE_POINTS};

/// The keys a schedule can hold (a grid over Mach x altitude).
pub const SCHEDULABLE: [&str; 7] = [
    "pfc.rise_time",
    "ndo.gains",
    "sdre.q",
    "sdre.r",
    "iol_eso.control_bandwidth",
    "iol_eso.observer_bandwidth",
    "iol_eso.prefilter_bandwidth",
];

/// A schedule to tune.
#[derive(Debug, Clone)]
pub struct ScheduleTune {
    /// The problem at every point (its scenario is moved to each point).
    pub tune: Tune,
    /// The requirements file as read (the verification's is derived from it).
    pub requirements_text: String,
    /// The Mach axis (1 to 8 values, increasing).
    pub mach: Vec<f64>,
    /// The altitude axis (m; 1 to 8 values, increasing); at most 32 points in all.
    pub altitude: Vec<f64>,
}

/// One tuned point.
#[derive(Debug, Clone)]
pub struct PointTuned {
    /// Its Mach index.
    pub im: usize,
    /// Its altitude index.
    pub ia: usize,
    /// Its place in the tuning order (0-based).
    pub order: usize,
    /// Mach.
    pub mach: f64,
    /// Altitude (m).
    pub altitude: f64,
    /// Its tuning (at the point's flight condition).
    pub tuned: Tuned,
}

/// The better of a point's first search and its restart from the scenario's own design:
/// the one whose design passes its verification, else the smaller verified violation, else
/// the smaller objective (the first on a tie); its history holds both searches' designs,
/// the restart's rounds numbered after the first's.
fn restarted(first: Tuned, again: Tuned) -> Tuned {
    let key = |t: &Tuned| {
        let objective = match t.history[t.best].objective {
            crate::requirements::Value::Number(v) if v.is_finite() => v,
            _ => f64::INFINITY,
        };
        (!t.verification.pass(), verified_violation(&t.verification), objective)
    };
    let (a, b) = (key(&first), key(&again));
    let keep_again = (a.0, a.1) > (b.0, b.1) || ((a.0, a.1) == (b.0, b.1) && a.2 > b.2);
    let shift = first.rounds.len();
    let offset = first.history.len();
    let mut again = again;
    for d in &mut again.history {
        d.round += shift;
    }
    for r in &mut again.rounds {
        r.best += offset;
    }
    if keep_again {
        let mut out = again;
        let mut history = first.history;
        history.append(&mut out.history);
        let mut rounds = first.rounds;
        rounds.append(&mut out.rounds);
        out.best += offset;
        out.history = history;
        out.rounds = rounds;
        if out.ended == Ended::Budget {
            out.ended = first.ended;
        }
        out
    } else {
        let mut out = first;
        out.history.append(&mut again.history);
        out.rounds.append(&mut again.rounds);
        if again.ended == Ended::Stopped {
            out.ended = Ended::Stopped;
        }
        out
    }
}

impl PointTuned {
    /// The tuned design's values (in [`Tune::names`] order).
    pub fn values(&self) -> &[f64] {
        &self.tuned.history[self.tuned.best].values
    }
    /// Whether its tuned design passes its verification at the point.
    pub fn pass(&self) -> bool {
        self.tuned.verification.pass()
    }
    /// Its full verification's violation (0: passes).
    pub fn violation(&self) -> f64 {
        verified_violation(&self.tuned.verification)
    }
    /// The scenario's own design's verification violation at the point.
    pub fn paper_violation(&self) -> f64 {
        verified_violation(&self.tuned.paper)
    }
}

/// A tuned schedule.
#[derive(Debug, Clone)]
pub struct Scheduled {
    /// The problem.
    pub problem: ScheduleTune,
    /// The tuned points, in tuning order (fewer than the grid's after a stop).
    pub points: Vec<PointTuned>,
    /// The scheduled scenario (`<name>-scheduled`).
    pub scenario: Scenario,
    /// The verification's requirements file (the grid and its midpoints as envelopes).
    pub requirements_text: String,
    /// The schedule's verification (`None` after a stop).
    pub verification: Option<Verification>,
    /// How the search ended (the first point not ended by its budget decides).
    pub ended: Ended,
}

impl Scheduled {
    /// Whether every grid point was tuned, passes, and the schedule's verification passes.
    pub fn pass(&self) -> bool {
        self.points.len() == self.problem.points()
            && self.points.iter().all(PointTuned::pass)
            && self.verification.as_ref().is_some_and(Verification::pass)
    }
}

/// What a running schedule tuning shows.
#[derive(Debug, Default)]
pub struct ScheduleProgress {
    /// The point being tuned (1-based; 0 before the first).
    pub point: AtomicUsize,
    /// The current point's tuning.
    pub tune: Progress,
    /// Whether the schedule's verification is running.
    pub verifying_schedule: AtomicBool,
}

/// The tuning order: `(im, ia)`, Mach-major, the altitude reversed at odd Mach indices.
pub fn snake(n_mach: usize, n_alt: usize) -> Vec<(usize, usize)> {
    (0..n_mach).flat_map(|im| (0..n_alt).map(move |k| (im, if im % 2 == 0 { k } else { n_alt - 1 - k }))).collect()
}

/// An axis with the midpoint of every interval added (rounded to 1e-9).
pub fn with_midpoints(axis: &[f64]) -> Vec<f64> {
    let mut out = Vec::with_capacity(2 * axis.len());
    for (i, x) in axis.iter().enumerate() {
        if i > 0 {
            out.push(((0.5 * (axis[i - 1] + x)) * 1e9).round() / 1e9 + 0.0);
        }
        out.push(*x);
    }
    out
}

/// The standard altitude (m, to 0.1 m) whose density is `rho`, clamped to the atmosphere.
fn altitude_of_density(rho: f64) -> f64 {
    use rpfc_core::atmosphere::{standard, MAX_ALTITUDE, MIN_ALTITUDE};
    let density = |h: f64| standard(h).map_or(f64::NAN, |s| s.density);
    let (mut lo, mut hi) = (MIN_ALTITUDE, MAX_ALTITUDE);
    for _ in 0..80 {
        let mid = 0.5 * (lo + hi);
        // density falls with altitude
        if density(mid) > rho {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    ((0.5 * (lo + hi)) * 10.0).round() / 10.0
}

impl ScheduleTune {
    /// The grid's points.
    pub fn points(&self) -> usize {
        self.mach.len() * self.altitude.len()
    }

    /// Check the settings, the grid, the keys and every point's scenario (before
    /// anything is written).
    pub fn validate(&self) -> Result<(), BatchError> {
        self.tune.validate()?;
        for (field, axis) in [("mach", &self.mach), ("altitude", &self.altitude)] {
            if axis.is_empty() || axis.len() > MAX_TABLE_POINTS {
                return Err(invalid(
                    field,
                    format!("{} values", axis.len()),
                    &format!("1 to {MAX_TABLE_POINTS} values for a schedule (a grid of the controllers)"),
                ));
            }
            if axis.windows(2).any(|w| w[0] >= w[1]) {
                return Err(invalid(field, format!("{axis:?}"), "strictly increasing values"));
            }
        }
        if self.points() > MAX_GRID_NODES {
            return Err(invalid(
                "grid points",
                format!("{} x {} = {}", self.mach.len(), self.altitude.len(), self.points()),
                &format!("at most {MAX_GRID_NODES} points for a schedule (8 x 4, 5 x 5, 6 x 5, ...)"),
            ));
        }
        for p in &self.tune.params {
            if !SCHEDULABLE.contains(&p.key.as_str()) {
                return Err(invalid(
                    "params",
                    &p.key,
                    &format!(
                        "a schedulable key with --envelope ({}): a whole-number key cannot be a grid; tune it once without --envelope, then schedule the rest on its tuned.toml",
                        SCHEDULABLE.join(", ")
                    ),
                ));
            }
        }
        for (i, r) in self.tune.requirements.iter().enumerate() {
            if r.conditions.envelope.is_some() {
                return Err(invalid(
                    &format!("requirement[{i}].conditions.envelope"),
                    &r.name,
                    "no envelope conditions with --envelope (the tuning grid is the envelope)",
                ));
            }
        }
        for &m in &self.mach {
            for &h in &self.altitude {
                let t = Tune { scenario: scenario_at(&self.tune.scenario, m, h)?, ..self.tune.clone() };
                t.validate()?;
            }
        }
        // a grid of the ranges' ends is a valid schedule (so every tuned one is)
        let dims = super::params::dimensions(&self.tune.params);
        for end in [-std::f64::consts::FRAC_PI_2, std::f64::consts::FRAC_PI_2] {
            let design = super::params::design(&self.tune.params, &vec![end; dims]);
            self.grid_scenario(&|_, _| design.clone())?;
        }
        verification_requirements(&self.requirements_text, &self.tune.requirements, &self.mach, &self.altitude)?;
        Ok(())
    }

    /// The scenario the schedule is written into: the scenario itself with `[flight]`,
    /// else at its own Mach and the standard altitude of its density.
    fn schedule_base(&self) -> Result<Scenario, BatchError> {
        let s = &self.tune.scenario;
        if s.flight.is_some() {
            return Ok(s.clone());
        }
        scenario_at(s, s.airframe.mach, altitude_of_density(s.airframe.rho))
    }

    /// The scheduled scenario of `points` (tuned in order; a point not among them takes
    /// the last one's design).
    pub fn scheduled_scenario(&self, points: &[PointTuned]) -> Result<Scenario, BatchError> {
        let last = points.last().ok_or_else(|| invalid("grid points", "none tuned", "at least one tuned point"))?;
        self.grid_scenario(&|im, ia| {
            points.iter().find(|p| p.im == im && p.ia == ia).map_or(last.values(), PointTuned::values).to_vec()
        })
    }

    /// The scheduled scenario whose design at grid node `(im, ia)` is `at(im, ia)`.
    fn grid_scenario(&self, at: &dyn Fn(usize, usize) -> Vec<f64>) -> Result<Scenario, BatchError> {
        let floats = |v: &[f64]| toml::Value::Array(v.iter().map(|x| toml::Value::Float(*x)).collect());
        let mut changes: Vec<Change> = Vec::new();
        let mut k = 0;
        for p in &self.tune.params {
            let rows: Vec<toml::Value> = (0..self.altitude.len())
                .map(|ia| {
                    toml::Value::Array(
                        (0..self.mach.len())
                            .map(|im| {
                                let v = &at(im, ia)[k..k + p.len];
                                if p.array {
                                    floats(v)
                                } else {
                                    toml::Value::Float(v[0])
                                }
                            })
                            .collect(),
                    )
                })
                .collect();
            let mut grid = toml::Table::new();
            grid.insert("mach".into(), floats(&self.mach));
            grid.insert("altitude".into(), floats(&self.altitude));
            grid.insert("values".into(), toml::Value::Array(rows));
            changes.push((p.key.clone(), Some(toml::Value::Table(grid))));
            k += p.len;
        }
        let name = format!("{}-scheduled", self.tune.scenario.name);
        changes.push(("name".into(), Some(toml::Value::String(name))));
        replace(&self.schedule_base()?, &changes).map_err(|e| invalid("schedule", "the tuned grids", &e.to_string()))
    }
}

/// The verification's requirements: the file `text` with, for every requirement, its
/// conditions at every point of the grid `mach` x `altitude` refined by the midpoints
/// (with the requirement's own plants). Returns the file and its requirements.
pub fn verification_requirements(
    text: &str,
    requirements: &[Requirement],
    mach: &[f64],
    altitude: &[f64],
) -> Result<(String, Vec<Requirement>), BatchError> {
    let bad = |e: String| invalid("requirements", "the schedule's verification", &e);
    let mut file: toml::Table = toml::from_str(text).map_err(|e| bad(e.to_string()))?;
    let list = file
        .get_mut("requirement")
        .and_then(toml::Value::as_array_mut)
        .ok_or_else(|| bad("a [[requirement]] array".into()))?;
    if list.len() != requirements.len() {
        return Err(bad(format!("{} requirements", requirements.len())));
    }
    let floats = |v: &[f64]| toml::Value::Array(v.iter().map(|x| toml::Value::Float(*x)).collect());
    for (item, r) in list.iter_mut().zip(requirements) {
        let table = item.as_table_mut().ok_or_else(|| bad("a table per requirement".into()))?;
        let conditions = table.entry("conditions").or_insert_with(|| toml::Value::Table(toml::Table::new()));
        let conditions = conditions.as_table_mut().ok_or_else(|| bad("a conditions table".into()))?;
        let plants: Vec<toml::Value> = r
            .conditions
            .plants
            .iter()
            .filter_map(|p| PlantSet::ALL.iter().find(|a| a.0 == *p).map(|a| toml::Value::String(a.1.into())))
            .collect();
        let mut envelope = toml::Table::new();
        envelope.insert("mach".into(), floats(&with_midpoints(mach)));
        envelope.insert("altitude".into(), floats(&with_midpoints(altitude)));
        envelope.insert("plants".into(), toml::Value::Array(plants));
        conditions.insert("envelope".into(), toml::Value::Table(envelope));
    }
    let body = toml::to_string(&file).map_err(|e| bad(e.to_string()))?;
    let text = format!(
        "# The verification of a schedule written by `rpfc tune --envelope`: the tuned requirements with\n# every requirement's conditions also at each point of the tuning grid and the midpoints of its cells.\n{body}"
    );
    let parsed = crate::requirements::file::parse(&text).map_err(|e| bad(e.to_string()))?;
    Ok((text, parsed))
}

/// Tune the schedule on `exec`: every point in snake order ([`snake`]), then the scheduled
/// scenario and its verification. `on_point` is called after each point; `stop` ends the
/// search early (the current point's best design so far is kept, see the module docs).
pub fn tune_schedule(
    s: &ScheduleTune,
    exec: &Exec,
    progress: &ScheduleProgress,
    stop: &AtomicBool,
    on_point: &(dyn Fn(&PointTuned, usize) + Sync),
) -> Result<Scheduled, BatchError> {
    s.validate()?;
    let total = s.points();
    let mut points: Vec<PointTuned> = Vec::with_capacity(total);
    let mut ended = Ended::Budget;
    let initial = s.tune.initial();
    let mut warm = initial.clone();
    for (order, (im, ia)) in snake(s.mach.len(), s.altitude.len()).into_iter().enumerate() {
        if stop.load(Ordering::Relaxed) {
            ended = Ended::Stopped;
            break;
        }
        let (mach, altitude) = (s.mach[im], s.altitude[ia]);
        let t = Tune { scenario: scenario_at(&s.tune.scenario, mach, altitude)?, ..s.tune.clone() };
        progress.point.store(order + 1, Ordering::Relaxed);
        progress.tune.reset();
        let mut tuned = tune_from(&t, &warm, exec, &progress.tune, stop)?;
        if !tuned.verification.pass() && tuned.ended != Ended::Stopped && warm != initial {
            progress.tune.reset();
            let again = tune_from(&t, &initial, exec, &progress.tune, stop)?;
            tuned = restarted(tuned, again);
        }
        if ended == Ended::Budget {
            ended = tuned.ended;
        }
        let p = PointTuned { im, ia, order, mach, altitude, tuned };
        warm = p.values().to_vec();
        on_point(&p, total);
        let stopped = p.tuned.ended == Ended::Stopped;
        points.push(p);
        if stopped {
            ended = Ended::Stopped;
            break;
        }
    }
    if points.is_empty() {
        return Err(invalid("grid points", "none tuned", "a first point (stopped before it began)"));
    }
    let scenario = s.scheduled_scenario(&points)?;
    let (requirements_text, requirements) =
        verification_requirements(&s.requirements_text, &s.tune.requirements, &s.mach, &s.altitude)?;
    let verification = if ended == Ended::Stopped {
        None
    } else {
        progress.verifying_schedule.store(true, Ordering::Relaxed);
        progress.tune.verifying.store(0, Ordering::Relaxed);
        let v = verify(&requirements, &scenario, s.tune.controller, exec, &progress.tune.verifying)?;
        progress.verifying_schedule.store(false, Ordering::Relaxed);
        Some(v)
    };
    Ok(Scheduled { problem: s.clone(), points, scenario, requirements_text, verification, ended })
}
