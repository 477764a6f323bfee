//! Metrics of one run (PAPER-NOTES definitions, so results compare).
//!
//! * Tracking error `e = alpha_true - alpha_c` at the control instants:
//!   `IAE = Σ |e| Ts`, `ISE = Σ e² Ts`, RMS, max |e|.
//! * Steady offsets: the mean of `e` over each window `[t0, t1]` (inclusive), windows
//!   that end before the next command step (eq 27: [1.5, 1.9], [3.5, 3.9], [5.5, 5.9] s;
//!   eq 28: [3.5, 3.9], [5.5, 5.9], [9.5, 10] s). `max_abs_offset` is the largest |mean|.
//! * Control activity: max |u|, total variation `Σ |u(k) - u(k-1)|`, and the fraction of
//!   samples with `|u|` at the soft limit (within 1e-9 deg).
//! * Recovery time (when the scenario defines one, eq 28 presets): the time from
//!   `recovery_from` after which `|e|` stays within `recovery_band` until
//!   `recovery_until`; `null` when it never does (or is not applicable).
//! * Every metric is computed online ([`Online`], a [`Recorder`]): memory does not grow
//!   with the run.
//! * NDO error: the RMS over the run of `d_hat - d_eff` per channel, with
//!   `d_eff = x'_true - f_nominal(x) - g u` at the sample instants; `null` without an NDO.
//! * `diverged`, `diverged_at`: see [`crate::closed_loop`].
//! * Time-domain specs of each command step (`steps`, [`StepInfo`]): a step is a jump of
//!   the command at one of the reference's step times (and the run's first command, from
//!   the initial alpha); its segment lasts until 0.1 s before the next step (the
//!   predictive controllers read the command ahead and start moving early, which would
//!   count as leaving the band; the same look-ahead as the recovery time's) or the end of
//!   the run.
//!   With `y = (alpha - from) / (to - from)` the normalized response: rise time from
//!   `y >= 0.1` to `y >= 0.9` (first instants, 10-90 %), overshoot `100 (max y - 1)` %
//!   (0 when none), peak time (from the step) of the largest `y`, settling time (from the
//!   step) after which `|y - 1| <= 0.05` until the segment ends (`null` when the last
//!   sample is outside, or a milestone is never reached). Steps smaller than 1e-9 deg are
//!   not steps.
//! * Limit cycle (`limit_cycle`, its signal, frequency, amplitude, start and end): a
//!   sustained oscillation of one frequency in the tracking error or in the fin
//!   ([`limit_cycle`] defines it).

pub mod limit_cycle;

use serde::Serialize;

use crate::closed_loop::{Recorder, RunEnd, RunOutput, Sample, Termination};
use crate::scenario::Scenario;

/// A steady-offset window and the mean error in it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Offset {
    /// Window start (s).
    pub t0: f64,
    /// Window end (s).
    pub t1: f64,
    /// Mean tracking error in the window (deg); `null` when no sample falls in it (a
    /// diverged run).
    pub mean_error: Option<f64>,
    /// The command in the window (deg; at its midpoint).
    pub command: f64,
    /// The fin that holds the command steady on the truth plant (deg,
    /// [`Plant::trim_delta`](crate::plant::Plant::trim_delta)).
    pub trim_delta: f64,
    /// Whether that fin is within the servo's position limit: if not, an offset in the
    /// window is the fin's authority, not a control failure.
    pub trim_feasible: bool,
}

/// One command step's time-domain response (see the module documentation).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct StepInfo {
    /// When the command stepped (s).
    pub t: f64,
    /// The command before (deg; for the first command, the initial alpha).
    pub from: f64,
    /// The command after (deg).
    pub to: f64,
    /// 10-90 % rise time (s).
    pub rise_time: Option<f64>,
    /// Overshoot beyond `to`, in % of the step (0 when none).
    pub overshoot_percent: Option<f64>,
    /// Time from the step to within 5 % of it for good (s).
    pub settling_time: Option<f64>,
    /// Time from the step to the peak (s).
    pub peak_time: Option<f64>,
}

/// The response to the current step, followed online.
#[derive(Debug, Clone, Copy)]
struct StepRun {
    t: f64,
    from: f64,
    to: f64,
    /// The segment's end: samples from then on do not count.
    until: f64,
    t10: Option<f64>,
    t90: Option<f64>,
    peak: Option<(f64, f64)>,
    /// The last instant outside the 5 % band, and whether the latest sample was.
    last_out: Option<f64>,
    out_now: bool,
    samples: usize,
}

impl StepRun {
    fn new(t: f64, from: f64, to: f64, until: f64) -> Self {
        Self { t, from, to, until, t10: None, t90: None, peak: None, last_out: None, out_now: false, samples: 0 }
    }

    fn record(&mut self, t: f64, alpha: f64) {
        if t >= self.until - TOL {
            return;
        }
        let y = (alpha - self.from) / (self.to - self.from);
        if y >= 0.1 && self.t10.is_none() {
            self.t10 = Some(t);
        }
        if y >= 0.9 && self.t90.is_none() {
            self.t90 = Some(t);
        }
        if self.peak.is_none_or(|(p, _)| y > p) {
            self.peak = Some((y, t));
        }
        self.out_now = (y - 1.0).abs() > 0.05;
        if self.out_now {
            self.last_out = Some(t);
        }
        self.samples += 1;
    }

    fn finish(&self, ts: f64) -> StepInfo {
        let settling = match (self.samples, self.out_now, self.last_out) {
            (0, _, _) | (_, true, _) => None,
            (_, false, None) => Some(0.0),
            (_, false, Some(t)) => Some(t + ts - self.t),
        };
        let finite = |v: f64| v.is_finite().then_some(v);
        // durations between instants rounded to 1 ns, rounded like the instants
        let ns = |v: f64| (v * 1e9).round() / 1e9;
        StepInfo {
            t: self.t,
            from: self.from,
            to: self.to,
            rise_time: self.t10.zip(self.t90).map(|(a, b)| ns(b - a)),
            overshoot_percent: self.peak.and_then(|(p, _)| finite(100.0 * (p - 1.0).max(0.0))),
            settling_time: settling.map(ns),
            peak_time: self.peak.map(|(_, t)| ns(t - self.t)),
        }
    }
}

/// The metrics of one run: the contents of `metrics.json`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Metrics {
    /// Scenario name.
    pub scenario: String,
    /// Controller name.
    pub controller: String,
    /// Noise seed.
    pub seed: u64,
    /// Integral of |e| (deg s).
    pub iae: f64,
    /// Integral of e² (deg² s).
    pub ise: f64,
    /// RMS of e (deg).
    pub rms_error: f64,
    /// Max |e| (deg).
    pub max_abs_error: f64,
    /// Steady offsets per window.
    pub offsets: Vec<Offset>,
    /// Largest |mean error| over the offset windows (deg); `null` with no window.
    pub max_abs_offset: Option<f64>,
    /// Max |u| (deg).
    pub max_abs_u: f64,
    /// Σ |u(k) - u(k-1)| (deg).
    pub u_total_variation: f64,
    /// Fraction of samples with |u| at the soft limit.
    pub u_at_limit_fraction: f64,
    /// Recovery time (s) after saturation; `null` when not applicable or never.
    pub recovery_time: Option<f64>,
    /// RMS of the NDO's error per channel (deg/s, deg/s², deg/s), `d_hat(k)` against the
    /// true disturbance over the period it has seen ([`Sample::d_seen`]), over the run
    /// from the second sample; `null` without an NDO.
    pub ndo_rms_error: Option<[f64; 3]>,
    /// The same RMS over the steady-offset windows only (the whole run's is dominated by
    /// the transients after command steps); `null` without an NDO or without windows.
    pub ndo_rms_error_steady: Option<[f64; 3]>,
    /// Whether the run diverged.
    pub diverged: bool,
    /// When it diverged (s), or `null`.
    pub diverged_at: Option<f64>,
    /// How the run ended, in words.
    pub termination: String,
    /// Control instants recorded.
    pub samples: usize,
    /// Controller steps that used a numerical fallback.
    pub fallbacks: u32,
    /// Controller steps with a non-finite measurement.
    pub bad_measurements: u32,
    /// Whether every command level of the offset windows can be trimmed on the truth plant
    /// (true without windows).
    pub trim_feasible: bool,
    /// The time-domain specs of each command step.
    pub steps: Vec<StepInfo>,
    /// Whether the run limit-cycles ([`limit_cycle`]).
    pub limit_cycle: bool,
    /// The signal that oscillates (`fin` or `tracking_error`), or `null`.
    pub limit_cycle_signal: Option<limit_cycle::Signal>,
    /// The limit cycle's frequency (Hz), or `null`.
    pub limit_cycle_frequency: Option<f64>,
    /// Its amplitude: half its mean peak-to-peak (deg), or `null`.
    pub limit_cycle_amplitude: Option<f64>,
    /// When it starts (s), or `null`.
    pub limit_cycle_start: Option<f64>,
    /// When it ends (s; its last extremum), or `null`.
    pub limit_cycle_end: Option<f64>,
}

fn error(s: &Sample) -> f64 {
    s.x[0] - s.alpha_ref
}

/// A compensated (Neumaier) running sum: the offset windows are differences of running
/// sums, and this keeps them accurate to a few ulps of the window's own sum.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
struct Sum {
    s: f64,
    c: f64,
}

impl Sum {
    fn add(&mut self, v: f64) {
        let t = self.s + v;
        self.c += if self.s.abs() >= v.abs() { (self.s - t) + v } else { (v - t) + self.s };
        self.s = t;
    }
    fn minus(self, earlier: Sum) -> f64 {
        (self.s - earlier.s) + (self.c - earlier.c)
    }
}

/// The metrics of a run computed online, one sample at a time ([`Recorder`]): memory
/// is independent of the run's length, and the offset windows cost O(log W) per window
/// plus O(1) per sample (windows are opened and closed from two sorted lists, their
/// means are differences of a compensated running sum of the error).
#[derive(Debug, Clone)]
pub struct Online<'a> {
    scenario: &'a Scenario,
    /// Per offset window: (command, trim fin, feasible) on the truth plant.
    trims: Vec<(f64, f64, bool)>,
    n: usize,
    iae: f64,
    ise: f64,
    max_e: f64,
    max_u: f64,
    tv: f64,
    last_u: Option<f64>,
    at_limit: usize,
    err_sum: Sum,
    /// window indices by start time, and by end time
    by_start: Vec<usize>,
    by_end: Vec<usize>,
    next_start: usize,
    next_end: usize,
    /// (sum, count) at opening and at closing, per window
    opened: Vec<Option<(Sum, usize)>>,
    closed: Vec<Option<(Sum, usize)>>,
    // recovery
    rec_seen: bool,
    rec_violated: bool,
    rec_last_bad: bool,
    rec_candidate: Option<f64>,
    // NDO error: over the run and inside the offset windows; the previous sample
    ndo_acc: [f64; 3],
    ndo_n: usize,
    ndo_steady_acc: [f64; 3],
    ndo_steady_n: usize,
    previous: Option<Sample>,
    // command steps: the step times, the next one, the last command, the current step
    step_times: Vec<f64>,
    next_step: usize,
    last_ref: Option<f64>,
    step: Option<StepRun>,
    steps: Vec<StepInfo>,
    cycles: limit_cycle::LimitCycles,
}

const TOL: f64 = 1e-9;

impl<'a> Online<'a> {
    /// Start the metrics of a run of `scenario` on its own truth plant.
    pub fn new(scenario: &'a Scenario) -> Self {
        Self::for_plant(scenario, &scenario.plant())
    }

    /// Start the metrics of a run of `scenario` flown on `plant` (a campaign's draw): the
    /// trim feasibility of each command level is the plant's.
    pub fn for_plant(scenario: &'a Scenario, plant: &crate::plant::Plant) -> Self {
        let trims = scenario
            .offset_windows
            .iter()
            .map(|w| {
                let command = scenario.reference.value(0.5 * (w[0] + w[1]));
                let delta = plant.trim_delta(command);
                (command, delta, plant.trim_feasible(command))
            })
            .collect();
        let w = &scenario.offset_windows;
        let mut by_start: Vec<usize> = (0..w.len()).collect();
        by_start.sort_by(|&a, &b| w[a][0].total_cmp(&w[b][0]));
        let mut by_end: Vec<usize> = (0..w.len()).collect();
        by_end.sort_by(|&a, &b| w[a][1].total_cmp(&w[b][1]));
        Self {
            scenario,
            trims,
            n: 0,
            iae: 0.0,
            ise: 0.0,
            max_e: 0.0,
            max_u: 0.0,
            tv: 0.0,
            last_u: None,
            at_limit: 0,
            err_sum: Sum::default(),
            by_start,
            by_end,
            next_start: 0,
            next_end: 0,
            opened: vec![None; w.len()],
            closed: vec![None; w.len()],
            rec_seen: false,
            rec_violated: false,
            rec_last_bad: false,
            rec_candidate: None,
            ndo_acc: [0.0; 3],
            ndo_n: 0,
            ndo_steady_acc: [0.0; 3],
            ndo_steady_n: 0,
            previous: None,
            step_times: {
                let mut t = scenario.reference.step_times();
                t.sort_by(f64::total_cmp);
                t
            },
            next_step: 0,
            last_ref: None,
            step: None,
            steps: Vec::new(),
            cycles: limit_cycle::LimitCycles::new(
                scenario.control_period,
                limit_cycle::forced_frequencies(scenario),
                scenario.reference.step_times(),
            ),
        }
    }

    /// Follow the command steps: close the current one at a step time, open the next.
    fn track_steps(&mut self, p: &Sample) {
        let from = match self.last_ref {
            // the run's first command, from the initial alpha: a step scheduled at (or
            // before) the first sample is this one, not a later one
            None => {
                while self.step_times.get(self.next_step).is_some_and(|&t| t - TOL <= p.t) {
                    self.next_step += 1;
                }
                Some(p.x[0])
            }
            Some(prev) => {
                let mut stepped = false;
                while let Some(&t) = self.step_times.get(self.next_step) {
                    if t - TOL > p.t {
                        break;
                    }
                    stepped = true;
                    self.next_step += 1;
                }
                stepped.then_some(prev)
            }
        };
        if let Some(from) = from {
            if let Some(done) = self.step.take() {
                self.steps.push(done.finish(self.scenario.control_period));
            }
            if (p.alpha_ref - from).abs() > 1e-9 {
                let until = self
                    .step_times
                    .get(self.next_step)
                    .map_or(f64::INFINITY, |&t| t - crate::scenario::RECOVERY_LOOKAHEAD);
                self.step = Some(StepRun::new(p.t, from, p.alpha_ref, until));
            }
        }
        if let Some(run) = self.step.as_mut() {
            run.record(p.t, p.x[0]);
        }
        self.last_ref = Some(p.alpha_ref);
    }

    fn close_until(&mut self, t: f64) {
        let w = &self.scenario.offset_windows;
        while let Some(&i) = self.by_end.get(self.next_end) {
            if w[i][1] + TOL >= t {
                break;
            }
            self.closed[i] = Some((self.err_sum, self.n));
            self.next_end += 1;
        }
    }

    /// The metrics (`controller` and `seed` are recorded in them).
    pub fn finish(mut self, controller: &str, seed: u64, end: &RunEnd) -> Metrics {
        self.close_until(f64::INFINITY);
        let scenario = self.scenario;
        let ts = scenario.control_period;
        let n = self.n;
        let offsets: Vec<Offset> = scenario
            .offset_windows
            .iter()
            .enumerate()
            .map(|(i, w)| {
                let mean_error = match (self.opened[i], self.closed[i]) {
                    (Some((s0, c0)), Some((s1, c1))) if c1 > c0 => Some(s1.minus(s0) / (c1 - c0) as f64),
                    _ => None,
                };
                let (command, trim_delta, trim_feasible) = self.trims.get(i).copied().unwrap_or((0.0, 0.0, true));
                Offset { t0: w[0], t1: w[1], mean_error, command, trim_delta, trim_feasible }
            })
            .collect();
        let max_abs_offset = offsets
            .iter()
            .filter_map(|o| o.mean_error)
            .map(f64::abs)
            .fold(None, |m: Option<f64>, v| Some(m.map_or(v, |m| m.max(v))));
        let recovery_time = if !self.rec_seen || self.rec_last_bad {
            None
        } else if !self.rec_violated {
            Some(0.0)
        } else {
            self.rec_candidate
        };
        let ndo_rms_error = (self.ndo_n > 0).then(|| self.ndo_acc.map(|a| (a / self.ndo_n as f64).sqrt()));
        let ndo_rms_error_steady =
            (self.ndo_steady_n > 0).then(|| self.ndo_steady_acc.map(|a| (a / self.ndo_steady_n as f64).sqrt()));
        if let Some(done) = self.step.take() {
            self.steps.push(done.finish(ts));
        }
        let cycle = self.cycles.finish();
        let (diverged, diverged_at) = match end.termination {
            Termination::Completed => (false, None),
            Termination::Diverged { t, .. } => (true, Some(t)),
        };
        Metrics {
            scenario: scenario.name.clone(),
            controller: controller.to_string(),
            seed,
            iae: self.iae,
            ise: self.ise,
            rms_error: if n > 0 { (self.ise / (n as f64 * ts)).sqrt() } else { 0.0 },
            max_abs_error: self.max_e,
            offsets,
            max_abs_offset,
            max_abs_u: self.max_u,
            u_total_variation: self.tv,
            u_at_limit_fraction: if n > 0 { self.at_limit as f64 / n as f64 } else { 0.0 },
            recovery_time,
            ndo_rms_error,
            ndo_rms_error_steady,
            diverged,
            diverged_at,
            termination: end.termination.describe(),
            samples: n,
            fallbacks: end.telemetry.fallbacks,
            bad_measurements: end.telemetry.bad_measurements,
            trim_feasible: self.trims.iter().all(|t| t.2),
            steps: self.steps,
            limit_cycle: cycle.is_some(),
            limit_cycle_signal: cycle.map(|c| c.signal),
            limit_cycle_frequency: cycle.map(|c| c.frequency),
            limit_cycle_amplitude: cycle.map(|c| c.amplitude),
            limit_cycle_start: cycle.map(|c| c.start),
            limit_cycle_end: cycle.map(|c| c.end),
        }
    }
}

impl Recorder for Online<'_> {
    fn record(&mut self, p: &Sample) {
        let ts = self.scenario.control_period;
        let e = error(p);
        // offset windows: open those that start by now, close those that ended before now
        let w = &self.scenario.offset_windows;
        while let Some(&i) = self.by_start.get(self.next_start) {
            if w[i][0] - TOL > p.t {
                break;
            }
            self.opened[i] = Some((self.err_sum, self.n));
            self.next_start += 1;
        }
        self.close_until(p.t);
        self.err_sum.add(e);
        self.n += 1;
        self.iae += e.abs() * ts;
        self.ise += e * e * ts;
        self.max_e = self.max_e.max(e.abs());
        self.max_u = self.max_u.max(p.u.abs());
        if let Some(last) = self.last_u {
            self.tv += (p.u - last).abs();
        }
        self.last_u = Some(p.u);
        if p.u.abs() >= self.scenario.servo.command_limit - 1e-9 {
            self.at_limit += 1;
        }
        if let Some(r) = self.scenario.recovery
            && p.t >= r.from - TOL
            && p.t < r.until - TOL
        {
            self.rec_seen = true;
            if e.abs() > r.band {
                self.rec_violated = true;
                self.rec_last_bad = true;
                self.rec_candidate = None;
            } else {
                if self.rec_last_bad {
                    self.rec_candidate = Some(p.t - r.from);
                }
                self.rec_last_bad = false;
            }
        }
        self.track_steps(p);
        self.cycles.record(p.t, e, p.x[2]);
        if let (Some(h), Some(seen)) = (p.d_hat, p.d_seen(self.previous.as_ref())) {
            // inside a window now: opened (start <= t) and not yet closed (end >= t)
            let steady = self.next_start > self.next_end;
            for (i, (h, d)) in h.iter().zip(seen).enumerate() {
                let e2 = (h - d).powi(2);
                self.ndo_acc[i] += e2;
                if steady {
                    self.ndo_steady_acc[i] += e2;
                }
            }
            self.ndo_n += 1;
            self.ndo_steady_n += usize::from(steady);
        }
        self.previous = Some(*p);
    }
}

/// Compute the metrics of a recorded run (the same numbers as [`Online`]).
pub fn compute(scenario: &Scenario, controller: &str, seed: u64, run: &RunOutput) -> Metrics {
    let mut online = Online::new(scenario);
    for s in &run.samples {
        online.record(s);
    }
    online.finish(controller, seed, &RunEnd { termination: run.termination, telemetry: run.telemetry })
}

impl Metrics {
    /// The limit cycle, if the run has one.
    pub fn limit_cycle_summary(&self) -> Option<limit_cycle::LimitCycle> {
        Some(limit_cycle::LimitCycle {
            signal: self.limit_cycle_signal?,
            frequency: self.limit_cycle_frequency?,
            amplitude: self.limit_cycle_amplitude?,
            start: self.limit_cycle_start?,
            end: self.limit_cycle_end?,
        })
    }

    /// Whether every number in the metrics is finite (nothing else is ever written).
    pub fn is_finite(&self) -> bool {
        let opt = |v: Option<f64>| v.is_none_or(f64::is_finite);
        [self.iae, self.ise, self.rms_error, self.max_abs_error, self.max_abs_u, self.u_total_variation]
            .iter()
            .all(|v| v.is_finite())
            && self.u_at_limit_fraction.is_finite()
            && opt(self.max_abs_offset)
            && opt(self.recovery_time)
            && opt(self.diverged_at)
            && [self.limit_cycle_frequency, self.limit_cycle_amplitude, self.limit_cycle_start, self.limit_cycle_end]
                .into_iter()
                .all(opt)
            && self.ndo_rms_error.is_none_or(|e| e.iter().all(|v| v.is_finite()))
            && self.ndo_rms_error_steady.is_none_or(|e| e.iter().all(|v| v.is_finite()))
            && self.offsets.iter().all(|o| {
                o.t0.is_finite()
                    && o.t1.is_finite()
                    && opt(o.mean_error)
                    && o.command.is_finite()
                    && o.trim_delta.is_finite()
            })
            && self.steps.iter().all(|s| {
                [s.t, s.from, s.to].iter().all(|v| v.is_finite())
                    && [s.rise_time, s.overshoot_percent, s.settling_time, s.peak_time].into_iter().all(opt)
            })
    }
}

#[cfg(test)]
mod tests;
