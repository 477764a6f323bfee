//! The closed loop: sample (with noise), control, hold, integrate, record.
//!
//! At each control instant `t_k = k Ts`, `k = 0 .. N-1` (`N = duration / Ts`):
//! 1. measure `x(t_k)` plus noise;
//! 2. the controller computes `u_k` (clipped to the soft limit by the controller);
//! 3. record the row: true state, measurement, command, the true lumped disturbance
//!    `d_eff(x, u_k)` and the controller's `d_hat`;
//! 4. hold `u_k` and integrate the truth plant over `[t_k, t_k + Ts]` with RK4 sub-steps.
//!
//! With `[flight]`, before step 2 the truth plant is taken at the condition of `t_k` and
//! the controller told the measured condition ([`crate::hardware::flight`]).
//!
//! The truth plant receives the command itself, or with the scenario's `[loop]` table
//! `input_gain * u(t - input_delay)` (stability-margin checks, latency): the input at `t`
//! is `input_gain * u(k)` for the latest control instant `t_k <= t - input_delay`, the
//! command before the run until the first one arrives. Any delay is exact: when the
//! delayed command changes inside an RK4 sub-step (a delay that is not a whole number of
//! sub-steps), the sub-step is integrated in two RK4 steps split at that instant; a whole
//! number of sub-steps integrates exactly as it always has (the same bytes).
//!
//! `x(0) = 0` ([`simulate_from`] starts elsewhere). The run stops early, as a result, when a state becomes non-finite or
//! `|alpha| > 90 deg`, or when any value of a row would be non-finite
//! ([`Termination::Diverged`]); the trace then holds the rows before that instant, all
//! finite.

use rpfc_core::{Controller, Measurement, Telemetry, Vector3};

use crate::reference::Frozen;

use crate::plant::Plant;
use crate::scenario::Scenario;
use crate::sensor::NoiseStream;

/// The angle of attack beyond which a run counts as diverged (deg).
pub const DIVERGENCE_ALPHA: f64 = 90.0;

/// One recorded control instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    /// Time (s).
    pub t: f64,
    /// Command alpha_c (deg).
    pub alpha_ref: f64,
    /// True state `[alpha, q, delta]`.
    pub x: [f64; 3],
    /// Command u (deg).
    pub u: f64,
    /// Measured state.
    pub meas: [f64; 3],
    /// True lumped disturbance d_eff.
    pub d: [f64; 3],
    /// The true lumped disturbance at the end of the period the controller's observer has
    /// just seen: `d_eff(x(t_k), u(k-1))` (at `k = 0`, with the command before the run).
    /// With the previous sample's `d` it gives [`Sample::d_seen`].
    pub d_end: [f64; 3],
    /// The controller's disturbance estimate, if it has one.
    pub d_hat: Option<[f64; 3]>,
}

impl Sample {
    /// The true lumped disturbance over the period `[t_{k-1}, t_k]` that an observer
    /// updated at `t_k` has seen (from `x(k-1)`, `x(k)` and `u(k-1)`): the trapezoid of
    /// `d_eff(x(k-1), u(k-1))` (the previous sample's `d`) and `d_end`. The NDO's `d_hat(k)`
    /// estimates this (filtered), not `d_eff(x(k), u(k))`, which depends on a command it
    /// has not seen. `None` at the first sample.
    pub fn d_seen(&self, previous: Option<&Sample>) -> Option<[f64; 3]> {
        let p = previous?;
        Some([0, 1, 2].map(|i| 0.5 * (p.d[i] + self.d_end[i])))
    }
}

/// Why a divergence was declared.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DivergenceReason {
    /// A state became NaN or infinite.
    NonFinite,
    /// |alpha| exceeded [`DIVERGENCE_ALPHA`].
    AlphaLimit,
}

/// How a run ended.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Termination {
    /// The whole duration was simulated.
    Completed,
    /// The run diverged at time `t` (s).
    Diverged {
        /// When (s).
        t: f64,
        /// Why.
        reason: DivergenceReason,
    },
}

impl Termination {
    /// A short human description.
    pub fn describe(&self) -> String {
        match self {
            Self::Completed => "completed".into(),
            Self::Diverged { t, reason: DivergenceReason::NonFinite } => {
                format!("diverged at t = {t:.3} s (non-finite state)")
            }
            Self::Diverged { t, reason: DivergenceReason::AlphaLimit } => {
                format!("diverged at t = {t:.3} s (|alpha| > {DIVERGENCE_ALPHA} deg)")
            }
        }
    }
}

/// Where the recorded control instants go, one at a time, in time order: a `Vec`
/// (keep them), the online metrics ([`crate::metrics::Online`]), a streaming CSV writer
/// ([`crate::output::trace::TraceWriter`]), a decimator for figures, or a pair of recorders.
/// Memory then depends on the recorder, not on the run's length.
pub trait Recorder {
    /// One recorded instant (every number in it finite).
    fn record(&mut self, sample: &Sample);
}

impl Recorder for Vec<Sample> {
    fn record(&mut self, sample: &Sample) {
        self.push(*sample);
    }
}

/// Nothing kept (a run whose online metrics are all that is wanted).
impl Recorder for () {
    fn record(&mut self, _: &Sample) {}
}

impl<A: Recorder, B: Recorder> Recorder for (A, B) {
    fn record(&mut self, sample: &Sample) {
        self.0.record(sample);
        self.1.record(sample);
    }
}

impl<R: Recorder + ?Sized> Recorder for &mut R {
    fn record(&mut self, sample: &Sample) {
        (**self).record(sample);
    }
}

impl<R: Recorder> Recorder for Option<R> {
    fn record(&mut self, sample: &Sample) {
        if let Some(r) = self {
            r.record(sample);
        }
    }
}

/// How a run ended, without its samples (they went to a [`Recorder`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RunEnd {
    /// How it ended.
    pub termination: Termination,
    /// The controller's final telemetry (fault counters).
    pub telemetry: Telemetry,
}

/// The result of one closed-loop run.
#[derive(Debug, Clone)]
pub struct RunOutput {
    /// The recorded control instants.
    pub samples: Vec<Sample>,
    /// How it ended.
    pub termination: Termination,
    /// The controller's final telemetry (fault counters).
    pub telemetry: Telemetry,
}

fn diverged(x: &Vector3) -> Option<DivergenceReason> {
    if !x.iter().all(|v| v.is_finite()) {
        Some(DivergenceReason::NonFinite)
    } else if x[0].abs() > DIVERGENCE_ALPHA {
        Some(DivergenceReason::AlphaLimit)
    } else {
        None
    }
}

/// The control instant `k Ts`, rounded to 1 ns so that times print cleanly
/// (`1.89`, not `1.8900000000000001`) and land exactly on the reference's step times.
pub fn instant(k: usize, ts: f64) -> f64 {
    (k as f64 * ts * 1e9).round() / 1e9
}

/// Fly `controller` on `plant` under `scenario`'s timing and reference, with measurement
/// noise `noise_std` (`[alpha, q, delta]`) drawn from `noise`, keeping every sample (see
/// [`simulate_into`] to stream them instead).
///
/// ```
/// use rpfc_sim::{closed_loop, controllers::ControllerKind, scenario::Scenario, sensor::NoiseStream};
/// // fig2's PFC + NDO flown with its plant, but no measurement noise
/// let sc = Scenario::load("fig2").unwrap();
/// let mut controller = ControllerKind::PfcNdo.build(&sc).unwrap();
/// let out = closed_loop::simulate(&sc, &sc.plant(), &mut controller, [0.0; 3], &mut NoiseStream::new(1, 0));
/// assert_eq!(out.termination, closed_loop::Termination::Completed);
/// assert_eq!(out.samples.len(), sc.steps());
/// let last = out.samples.last().unwrap();
/// assert!((last.x[0] - last.alpha_ref).abs() < 0.5); // tracking at the end of the run
/// ```
pub fn simulate(
    scenario: &Scenario,
    plant: &Plant,
    controller: &mut impl Controller,
    noise_std: [f64; 3],
    noise: &mut NoiseStream,
) -> RunOutput {
    // capacity for the whole run, up to a bound (the vector grows beyond it if needed)
    let mut samples = Vec::with_capacity(scenario.steps().min(1 << 16));
    let end = simulate_into(scenario, plant, controller, noise_std, noise, &mut samples);
    RunOutput { samples, termination: end.termination, telemetry: end.telemetry }
}

/// [`simulate`], handing each recorded instant to `recorder` instead of keeping it.
pub fn simulate_into(
    scenario: &Scenario,
    plant: &Plant,
    controller: &mut impl Controller,
    noise_std: [f64; 3],
    noise: &mut NoiseStream,
    recorder: &mut impl Recorder,
) -> RunEnd {
    simulate_from(scenario, plant, controller, &Start::REST, noise_std, noise, recorder)
}

/// Where a run starts: the plant state, and the command the plant received before
/// `t = 0` (what a delayed plant input replays first).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Start {
    /// `x(0)` (deg, deg/s, deg).
    pub x: Vector3,
    /// The command before `t = 0` (deg).
    pub u_before: f64,
}

impl Start {
    /// At rest: `x(0) = 0`, no command before.
    pub const REST: Start = Start { x: Vector3::new(0.0, 0.0, 0.0), u_before: 0.0 };
}

/// The plant input `input_gain * u(t - input_delay)` of the scenario's `[loop]` table, per
/// RK4 sub-step: the commands of the last periods it still needs.
///
/// The delay is `delay` whole sub-steps plus `frac` seconds (`0 <= frac < h`; 0 when the
/// delay is a whole number of sub-steps, within 1e-9 relative: then every sub-step holds
/// one command, as it always has). With `frac > 0`, the delayed command changes inside
/// the sub-steps `n` with `n - delay` a multiple of the sub-steps per period, `frac` after
/// their start: [`PlantInput::split`] says where, and the loop integrates the sub-step in
/// two RK4 steps, to that instant and on.
struct PlantInput {
    gain: f64,
    /// The whole part of the delay in sub-steps.
    delay: usize,
    /// The rest of the delay (s), in `[0, h)`.
    frac: f64,
    sub: usize,
    before: f64,
    /// `(period, command)` of the recent periods, oldest first.
    past: std::collections::VecDeque<(usize, f64)>,
}

impl PlantInput {
    fn new(scenario: &Scenario, before: f64) -> Self {
        let lp = &scenario.loop_settings;
        let sub = scenario.substeps();
        let h = scenario.control_period / sub as f64;
        let steps = lp.input_delay / h;
        let (delay, frac) = if (steps - steps.round()).abs() <= 1e-9 * steps.max(1.0) {
            (lp.delay_steps(h), 0.0)
        } else {
            let whole = steps.floor().max(0.0) as usize;
            (whole, (lp.input_delay - whole as f64 * h).clamp(0.0, h))
        };
        Self { gain: lp.input_gain, delay, frac, sub, before, past: std::collections::VecDeque::new() }
    }

    /// The plant receives the command itself.
    fn is_identity(&self) -> bool {
        self.gain == 1.0 && self.delay == 0 && self.frac == 0.0
    }

    /// Remember the command of period `k`.
    fn push(&mut self, k: usize, u: f64) {
        self.past.push_back((k, u));
        let keep = self.delay / self.sub + 3;
        while self.past.len() > keep {
            self.past.pop_front();
        }
    }

    /// `input_gain` times the command of period `p` (`None`: before the run).
    fn command(&self, p: Option<usize>) -> f64 {
        let u =
            p.map_or(self.before, |p| self.past.iter().rev().find(|(q, _)| *q == p).map_or(self.before, |(_, u)| *u));
        self.gain * u
    }

    /// The plant input at the start of sub-step `j` of period `k` (after
    /// [`push`](Self::push) of period `k`).
    fn at(&self, k: usize, j: usize) -> f64 {
        let n = k * self.sub + j;
        let p = match n.checked_sub(self.delay) {
            None => None,
            // a change `frac` into this sub-step: the command before it holds at its start
            Some(m) if self.frac > 0.0 && m % self.sub == 0 => (m / self.sub).checked_sub(1),
            Some(m) => Some(m / self.sub),
        };
        self.command(p)
    }

    /// Where the delayed command changes inside sub-step `j` of period `k`, if it does:
    /// `(frac, the input from then on)`.
    fn split(&self, k: usize, j: usize) -> Option<(f64, f64)> {
        if self.frac == 0.0 {
            return None;
        }
        let m = (k * self.sub + j).checked_sub(self.delay)?;
        (m % self.sub == 0).then(|| (self.frac, self.command(Some(m / self.sub))))
    }
}

/// [`simulate_into`] from `start`, with the controller in whatever state it is given (a
/// snapshot at an operating point, say).
pub fn simulate_from(
    scenario: &Scenario,
    plant: &Plant,
    controller: &mut impl Controller,
    start: &Start,
    noise_std: [f64; 3],
    noise: &mut NoiseStream,
    recorder: &mut impl Recorder,
) -> RunEnd {
    let ts = scenario.control_period;
    let n = scenario.steps();
    let sub = scenario.substeps();
    let h = ts / sub as f64;
    let reference = &scenario.reference;
    let mut x = start.x;
    let mut input = PlantInput::new(scenario, start.u_before);
    // the realism tables, if the scenario has any (none: the paper's loop, unchanged)
    let mut hw = scenario.hardware(plant, noise);
    // the truth servo's own states [r, v] (crate::hardware::servo), from rest at the fin
    let mut servo_state = crate::hardware::servo::SecondOrder::at_rest(x[2]);
    let mut termination = Termination::Completed;
    // d_eff(x(t_k), u(k-1)), from the derivative the last sub-step's plant gives at x(t_k)
    let mut d_end = plant.lumped_disturbance(&x, start.u_before);
    let mut flight = scenario.flight.as_ref().map(|plan| crate::hardware::flight::FlightRun::new(plan, plant, noise));
    'outer: for k in 0..n {
        let t = instant(k, ts);
        let z = noise.triple();
        let (meas, measured) = match hw.as_mut() {
            None => {
                let m = [x[0] + noise_std[0] * z[0], x[1] + noise_std[1] * z[1], x[2] + noise_std[2] * z[2]];
                (m, m)
            }
            Some(hw) => {
                let v = [noise_std[0] * z[0], noise_std[1] * z[1], noise_std[2] * z[2]];
                let s = hw.sensors.sample(k, &[x[0], x[1], x[2]], &v);
                (s.received, s.output)
            }
        };
        let meas = Measurement { alpha: meas[0], q: meas[1], delta: meas[2] };
        // [flight] (crate::hardware::flight): the truth plant at the condition of t, the controller
        // scheduled on the measured condition
        let flown = flight.as_mut().map(|f| f.at(t));
        let plant = match &flown {
            Some((Some(moved), _)) => *moved,
            _ => plant,
        };
        if let Some((_, air)) = &flown {
            controller.schedule(air);
        }
        let u = if scenario.preview {
            controller.update(t, &meas, reference)
        } else {
            controller.update(t, &meas, &Frozen { reference, now: t })
        };
        let nominal = input.is_identity();
        if !nominal {
            input.push(k, u);
        }
        // the plant's input now: the command itself, or input_gain * u(t - input_delay)
        let u0 = if nominal { u } else { input.at(k, 0) };
        let extra0 = hw.as_mut().map(|hw| hw.exogenous.step(t, h));
        let held = match &extra0 {
            None => plant.with_command(u0),
            Some(e) => plant.with_command_plus(u0, e),
        };
        let servo2 = hw.as_ref().and_then(|hw| hw.servo);
        let xdot = match &servo2 {
            None => held.derivative(&x),
            Some(s) => s.plant_rates(&held, u0, &x, &servo_state),
        };
        let d = plant.lumped_disturbance_from(&x, &xdot, u);
        let sample = Sample {
            t,
            alpha_ref: reference.value(t),
            x: [x[0], x[1], x[2]],
            u,
            meas: measured,
            d: [d[0], d[1], d[2]],
            d_end: [d_end[0], d_end[1], d_end[2]],
            d_hat: controller.telemetry().d_hat.map(|v| [v[0], v[1], v[2]]),
        };
        // a row with a non-finite number is never recorded: the run ends here instead
        let finite = [sample.t, sample.alpha_ref, sample.u]
            .iter()
            .chain(&sample.x)
            .chain(&sample.meas)
            .chain(&sample.d)
            .all(|v| v.is_finite())
            && sample.d_hat.is_none_or(|h| h.iter().all(|v| v.is_finite()));
        if !finite {
            termination = Termination::Diverged { t, reason: DivergenceReason::NonFinite };
            break;
        }
        recorder.record(&sample);
        let mut last = (held, u0);
        for j in 0..sub {
            let before = x;
            let split = if nominal { None } else { input.split(k, j) };
            // sensors with a fractional delay that take their input inside this sub-step
            let mut cuts = [(0usize, 0.0f64); 3];
            let mut n_cuts = 0;
            if let Some(hw) = hw.as_mut()
                && hw.sensors.has_cuts()
            {
                let mut here = [(0usize, 0.0f64); 3];
                let mut n = 0;
                for c in hw.sensors.cut_in(j) {
                    here[n] = c;
                    n += 1;
                }
                for &(i, r) in &here[..n] {
                    if r == 0.0 {
                        hw.sensors.capture(i, x[i]);
                    } else {
                        cuts[n_cuts] = (i, r);
                        n_cuts += 1;
                    }
                }
            }
            x = if let Some(hw) = hw.as_mut().filter(|_| n_cuts > 0) {
                // the sub-step in pieces, split at each sensor's instant (and where the
                // delayed command changes); the filters advanced piece by piece
                let (u_first, change) = match split {
                    Some((r, u_after)) => (input.at(k, j), Some((r, u_after))),
                    None => (if nominal { u } else { input.at(k, j) }, None),
                };
                let extra = if j == 0 { extra0 } else { Some(hw.exogenous.step(t + j as f64 * h, h)) };
                let held_of = |u: f64| match &extra {
                    None => plant.with_command(u),
                    Some(e) => plant.with_command_plus(u, e),
                };
                // (offset, channel; None: the command changes), in time order
                let mut marks: Vec<(f64, Option<usize>)> = cuts[..n_cuts].iter().map(|&(i, r)| (r, Some(i))).collect();
                marks.extend(change.map(|(r, _)| (r, None)));
                marks.sort_by(|a, b| a.0.total_cmp(&b.0));
                let (mut pos, mut cur, mut u_now) = (0.0, x, u_first);
                let mut held_now = held_of(u_first);
                let piece_to =
                    |held: &crate::plant::HeldPlant,
                     u: f64,
                     x: &Vector3,
                     len: f64,
                     st: &mut crate::hardware::servo::ServoState| match &servo2 {
                        None => held.rk4_step(x, len),
                        Some(s) => s.step(held, u, x, st, len),
                    };
                for (r, what) in marks.into_iter().chain([(h, None)]) {
                    if r > pos {
                        let next = piece_to(&held_now, u_now, &cur, r - pos, &mut servo_state);
                        hw.sensors.integrate_piece(&[cur[0], cur[1], cur[2]], &[next[0], next[1], next[2]], r - pos);
                        (cur, pos) = (next, r);
                    }
                    match (what, change) {
                        (Some(i), _) => hw.sensors.capture(i, cur[i]),
                        (None, Some((_, u_after))) if r < h => {
                            u_now = u_after;
                            held_now = held_of(u_after);
                        }
                        (None, _) => {}
                    }
                }
                last = (held_now, u_now);
                cur
            } else if let Some((r, u_after)) = split {
                // the delayed command changes r into this sub-step: integrate to that
                // instant and on (the exogenous inputs held over the whole sub-step)
                let u_first = input.at(k, j);
                let extra = match hw.as_mut() {
                    None => None,
                    Some(_) if j == 0 => extra0,
                    Some(hw) => Some(hw.exogenous.step(t + j as f64 * h, h)),
                };
                let held_of = |u: f64| match &extra {
                    None => plant.with_command(u),
                    Some(e) => plant.with_command_plus(u, e),
                };
                let (first, then) = (held_of(u_first), held_of(u_after));
                let mut piece = |held: &crate::plant::HeldPlant, u: f64, x: &Vector3, len: f64| match &servo2 {
                    None => held.rk4_step(x, len),
                    Some(s) => s.step(held, u, x, &mut servo_state, len),
                };
                let mid = piece(&first, u_first, &x, r);
                let end = piece(&then, u_after, &mid, h - r);
                last = (then, u_after);
                end
            } else {
                match hw.as_mut() {
                    // the first stage of the first sub-step is the derivative recorded above
                    None if j == 0 => held.rk4_step_from(&x, &xdot, h),
                    None if nominal => held.rk4_step(&x, h),
                    None => {
                        let uj = input.at(k, j);
                        last = (plant.with_command(uj), uj);
                        last.0.rk4_step(&x, h)
                    }
                    Some(hw) => {
                        let uj = if nominal { u } else { input.at(k, j) };
                        let held_j = if j == 0 {
                            held
                        } else {
                            plant.with_command_plus(uj, &hw.exogenous.step(t + j as f64 * h, h))
                        };
                        last = (held_j, uj);
                        match &servo2 {
                            None if j == 0 => held_j.rk4_step_from(&x, &xdot, h),
                            None => held_j.rk4_step(&x, h),
                            Some(s) => s.step(&held_j, uj, &x, &mut servo_state, h),
                        }
                    }
                }
            };
            if let Some(hw) = hw.as_mut()
                && hw.sensors.filters()
                && n_cuts == 0
            {
                hw.sensors.integrate(&[before[0], before[1], before[2]], &[x[0], x[1], x[2]]);
            }
            if let Some(reason) = diverged(&x) {
                termination = Termination::Diverged { t: t + (j + 1) as f64 * h, reason };
                break 'outer;
            }
        }
        let (held_end, u_end) = last;
        let xdot_end = match &servo2 {
            None => held_end.derivative(&x),
            Some(s) => s.plant_rates(&held_end, u_end, &x, &servo_state),
        };
        d_end = plant.lumped_disturbance_from(&x, &xdot_end, u);
    }
    RunEnd { termination, telemetry: controller.telemetry() }
}
