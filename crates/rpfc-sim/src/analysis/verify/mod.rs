//! The margins checked on the nonlinear loop (`rpfc margins --verify`).
//!
//! For each margin the linear analysis found (the lower and upper gain margins, the
//! delay margin), the noise-free nonlinear loop is flown at 0.8x and at 1.25x of it,
//! perturbed where the loop was broken ([`Perturbation`]):
//! - at the plant input, the truth plant receives `input_gain * u(t - input_delay)` (the
//!   scenario's `[loop]` table), the delay rounded to a tenth of the integration step
//!   (the delay runs integrate at that finer step, so that the delay is a whole number
//!   of steps);
//! - at a measurement `X` (`alpha-sensor`, `q-sensor`, `delta-sensor`), the delay is
//!   added to the channel's own (`[sensor.X] delay_time`, which the loop flies exactly
//!   at any value: no finer step), rounded to [`SENSOR_GRID`], and the gain acts on the
//!   measurement's deviation from the operating point: the controller receives
//!   `y_op + k (y - y_op)` ([`MeasurementGain`]; a gain on the whole measurement would
//!   move the trim, and the linear margin is about deviations).
//!
//! The gain margins are scaled in dB (0.8x of -8 dB is -6.4 dB: inside; 1.25x is -10 dB:
//! outside), the delays rounded down at 0.8x and up at 1.25x (the factor reported is the
//! one applied). The linear prediction is stable at 0.8x, unstable at 1.25x. The
//! multi-loop break (`sensors`) perturbs every measurement at once: it is verified loop
//! at a time ([`check_break`]).
//!
//! # The run
//! From the operating point (plant state, controller memories, and the command the plant
//! received before), for [`RUN_TIME`] s, without noise; the command steps by +1 deg at
//! `t = 0` and back to alpha at `t = 1` s, so the loop ends at the operating point it
//! was linearized at (around alpha = 0 the airframe's instability changes fast with
//! alpha: a loop left at alpha + 1 would be tested at another operating point).
//!
//! # Stable
//! The run is **stable** when it completes (no state non-finite, |alpha| <= 90 deg) and
//! the oscillation of both error signals of the loop decays, the tracking error
//! `e = alpha - alpha_c` and the command `u` (at the control instants): for each, the
//! peak-to-peak value over the last 2 s, `[8, 10)` s, is at most half of the
//! peak-to-peak value over `[1, 3)` s (just after the command returns), or below 1e-6
//! deg. A growing oscillation, a limit cycle (the servo's limits bound a divergence) and
//! a divergence are all unstable. (The command matters: beyond the upper gain margin the
//! loop oscillates at the Nyquist frequency, which the airframe filters out of alpha; the
//! command then chatters between its limits while `e` looks small.)

use rpfc_core::control::{InternalState, ParamError};
use rpfc_core::schedule::AirData;
use rpfc_core::{Controller, Measurement, Reference, Telemetry};

use super::breaks::BreakPoint;
use super::{Analysis, AnalysisError, Bisected, NonlinearMargins, Verification};
use crate::closed_loop::{simulate_from, Recorder, RunEnd, Sample, Start, Termination};
use crate::plant::Plant;
use crate::reference::{Interpolation, ReferenceSignal};
use crate::scenario::{LoopSettings, Scenario};
use crate::sensor::NoiseStream;

/// Length of a verification run (s).
pub const RUN_TIME: f64 = 10.0;
/// The command pulse: +1 deg for this long (s).
pub const PULSE: f64 = 1.0;
/// The early window (s).
pub const EARLY: [f64; 2] = [1.0, 3.0];
/// The late window (s).
pub const LATE: [f64; 2] = [8.0, 10.0];
/// The oscillation must shrink at least by this factor between the windows.
pub const DECAY: f64 = 0.5;
/// An oscillation this small (deg) counts as settled.
pub const SETTLED: f64 = 1e-6;
/// Delay runs at the plant input integrate at the integration step divided by this.
pub const DELAY_REFINEMENT: f64 = 10.0;
/// The grid of the delays flown at a measurement (s): a tenth of the bisection's
/// resolution (the sensor delay is exact at any value; the grid keeps the numbers short).
pub const SENSOR_GRID: f64 = 1e-5;
/// The factors on each margin.
pub const FACTORS: [f64; 2] = [0.8, 1.25];

/// What `perturbation` of [`NonlinearMargins`] says at the plant input (published).
pub const PLANT_INPUT_KEYS: &str = "[loop] input_delay, input_gain";

/// One perturbation of the nonlinear loop at a break point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Perturbation {
    /// Where: [`BreakPoint::PlantInput`] or one [`BreakPoint::Sensor`].
    pub at: BreakPoint,
    /// The gain (-): on the plant input, or on the measurement's deviation from the
    /// operating point.
    pub gain: f64,
    /// The extra transport delay (s): of the held command, or of the measurement.
    pub delay: f64,
}

impl Perturbation {
    /// No perturbation at `at`.
    pub fn none(at: BreakPoint) -> Self {
        Self { at, gain: 1.0, delay: 0.0 }
    }
}

/// The break points the nonlinear checks can perturb: the plant input and each
/// measurement alone.
///
/// # Errors
/// `sensors` (every measurement at once), with the break points accepted.
pub fn check_break(at: BreakPoint) -> Result<(), AnalysisError> {
    match at {
        BreakPoint::PlantInput | BreakPoint::Sensor(0..=2) => Ok(()),
        _ => Err(AnalysisError::Batch(format!(
            "--loop = {}: --verify expected plant-input, alpha-sensor, q-sensor or delta-sensor (the multi-loop disk \
             margin perturbs every measurement at once: verify it loop at a time with --loop \
             alpha-sensor|q-sensor|delta-sensor)",
            at.name()
        ))),
    }
}

/// Where the analysis `a` broke the loop (a break point the checks can perturb).
fn break_of(a: &Analysis) -> Result<BreakPoint, AnalysisError> {
    let at = a.margins.loop_at.parse::<BreakPoint>().map_err(AnalysisError::Batch)?;
    check_break(at)?;
    Ok(at)
}

/// What the checks at `at` perturb (the `perturbation` of [`NonlinearMargins`]).
pub fn perturbed_keys(at: BreakPoint) -> String {
    match at {
        BreakPoint::Sensor(c) => {
            format!("[sensor.{}] delay_time + d, gain about the operating point", ["alpha", "q", "delta"][c.min(2)])
        }
        _ => PLANT_INPUT_KEYS.into(),
    }
}

/// A gain on one measurement's deviation from the operating point, between the sensors
/// and the controller: the controller receives `about + gain (y - about)` on `channel`
/// (0: alpha, 1: q, 2: delta), the other channels as they are (a lost sample, NaN, stays
/// lost).
pub struct MeasurementGain<'c, C> {
    /// The controller.
    pub controller: &'c mut C,
    /// The channel.
    pub channel: usize,
    /// The gain (-).
    pub gain: f64,
    /// The channel's value at the operating point (what the controller receives there).
    pub about: f64,
}

impl<C: Controller> Controller for MeasurementGain<'_, C> {
    fn update(&mut self, t: f64, meas: &Measurement, reference: &dyn Reference) -> f64 {
        let mut m = *meas;
        let y = match self.channel {
            0 => &mut m.alpha,
            1 => &mut m.q,
            _ => &mut m.delta,
        };
        *y = self.about + self.gain * (*y - self.about);
        self.controller.update(t, &m, reference)
    }
    fn reset(&mut self) {
        self.controller.reset();
    }
    fn telemetry(&self) -> Telemetry {
        self.controller.telemetry()
    }
    fn schedule(&mut self, air: &AirData) {
        self.controller.schedule(air);
    }
}

/// `scenario` with the delay of perturbation `p` in it: at the plant input added to
/// `[loop] input_delay` (the run integrating at the step refined by
/// [`DELAY_REFINEMENT`]), at a measurement to that channel's delay, as `delay_time =
/// delay Ts + delay_time + d` with `delay = 0`; the plant-input gain multiplies `[loop]
/// input_gain`. No perturbation: the scenario as it is.
pub fn perturbed_scenario(scenario: &Scenario, p: &Perturbation) -> Scenario {
    let mut sc = scenario.clone();
    match p.at {
        BreakPoint::Sensor(c) => {
            if p.delay > 0.0 {
                let slot = match c {
                    0 => &mut sc.sensor.alpha,
                    1 => &mut sc.sensor.q,
                    _ => &mut sc.sensor.delta,
                };
                let mut ch = slot.take().unwrap_or_default();
                ch.delay_time = ch.delay_s(scenario.control_period) + p.delay;
                ch.delay = 0;
                *slot = Some(ch);
            }
        }
        _ => {
            if p.delay > 0.0 {
                sc.integration_step = scenario.integration_step / DELAY_REFINEMENT;
            }
            let own = scenario.loop_settings;
            sc.loop_settings =
                LoopSettings { input_gain: own.input_gain * p.gain, input_delay: own.input_delay + p.delay };
        }
    }
    sc
}

/// The ranges of the error and of the command in the two windows.
struct Windows {
    /// The early and the late window (s).
    windows: [[f64; 2]; 2],
    /// `[error early, error late, command early, command late]` as `(min, max)`.
    ranges: [(f64, f64); 4],
}

fn widen(w: &mut (f64, f64), v: f64) {
    *w = (w.0.min(v), w.1.max(v));
}

impl Recorder for Windows {
    fn record(&mut self, s: &Sample) {
        let e = s.x[0] - s.alpha_ref;
        for (i, w) in self.windows.iter().enumerate() {
            if s.t >= w[0] && s.t < w[1] {
                widen(&mut self.ranges[i], e);
                widen(&mut self.ranges[2 + i], s.u);
            }
        }
    }
}

/// The outcome of one run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Outcome {
    /// Stable (see the module documentation).
    pub stable: bool,
    /// Peak-to-peak `[error early, error late, command early, command late]` (deg);
    /// `None` if the run diverged before the window.
    pub peak_to_peak: [Option<f64>; 4],
    /// The run diverged.
    pub diverged: bool,
}

/// Fly the loop of `a` on `plant` with the perturbation `p` (on top of the scenario's
/// own hardware: the gains multiply, the delays add).
pub fn fly(scenario: &Scenario, plant: &Plant, a: &Analysis, p: Perturbation) -> Result<Outcome, ParamError> {
    fly_for(scenario, plant, a, p, RUN_TIME, [EARLY, LATE], DECAY)
}

/// The noise-free run of the checks from the operating point of `a` for `duration` s
/// with the perturbation `p`, every sample to `recorder` (the command pulse of the
/// module documentation). Without a perturbation it is `simulate_from` of the scenario
/// (the same samples, bit for bit).
pub fn run_perturbed(
    scenario: &Scenario,
    plant: &Plant,
    a: &Analysis,
    p: &Perturbation,
    duration: f64,
    recorder: &mut impl Recorder,
) -> RunEnd {
    let op = &a.operating_point;
    let mut sc = perturbed_scenario(scenario, p);
    sc.duration = duration;
    sc.reference = ReferenceSignal::Table {
        points: vec![[0.0, op.alpha_c + 1.0], [PULSE, op.alpha_c]],
        interpolation: Interpolation::Hold,
    };
    let mut controller = op.controller.clone();
    // the run's clock restarts at 0, behind the operating point's last sample: restore the
    // controller's own (time-free) snapshot, so that its first call counts as the period
    // after the operating point's last, not as a time that went back
    if let Some(s) = controller.export_state() {
        // its own snapshot: the layout matches, the import cannot fail
        let restored = controller.import_state(s.as_slice());
        debug_assert!(restored.is_ok(), "{restored:?}");
    }
    let start = Start { x: op.x, u_before: op.u };
    let mut quiet = NoiseStream::new(0, 0);
    match p.at {
        BreakPoint::Sensor(c) if p.gain != 1.0 => {
            let mut gained =
                MeasurementGain { controller: &mut controller, channel: c, gain: p.gain, about: op.meas[c] };
            simulate_from(&sc, plant, &mut gained, &start, [0.0; 3], &mut quiet, recorder)
        }
        _ => simulate_from(&sc, plant, &mut controller, &start, [0.0; 3], &mut quiet, recorder),
    }
}

/// [`fly`] for `duration` s, stable when the oscillation in `windows[1]` is at most
/// `decay` times that in `windows[0]`.
fn fly_for(
    scenario: &Scenario,
    plant: &Plant,
    a: &Analysis,
    p: Perturbation,
    duration: f64,
    windows: [[f64; 2]; 2],
    decay: f64,
) -> Result<Outcome, ParamError> {
    let mut w = Windows { windows, ranges: [(f64::INFINITY, f64::NEG_INFINITY); 4] };
    let end = run_perturbed(scenario, plant, a, &p, duration, &mut w);
    let pp = |(lo, hi): (f64, f64)| (hi >= lo).then_some(hi - lo);
    let peak_to_peak = w.ranges.map(pp);
    let diverged = !matches!(end.termination, Termination::Completed);
    let decays = |early: Option<f64>, late: Option<f64>| match (early, late) {
        (Some(early), Some(late)) => late <= SETTLED || late <= decay * early,
        _ => false,
    };
    let [e0, e1, u0, u1] = peak_to_peak;
    let stable = !diverged && decays(e0, e1) && decays(u0, u1);
    Ok(Outcome { stable, peak_to_peak, diverged })
}

/// The grid of the delays flown at `at` (s).
fn delay_grid(scenario: &Scenario, at: BreakPoint) -> f64 {
    match at {
        BreakPoint::Sensor(_) => SENSOR_GRID,
        _ => scenario.integration_step / DELAY_REFINEMENT,
    }
}

/// The verification runs of an operating point (none without margins).
pub fn verify(scenario: &Scenario, a: &Analysis) -> Result<Vec<Verification>, AnalysisError> {
    verify_on(scenario, &scenario.plant(), a)
}

/// [`verify`] on a given truth plant (a corner's), at the break point of `a`.
///
/// # Errors
/// A break point the checks cannot perturb ([`check_break`]).
pub fn verify_on(scenario: &Scenario, plant: &Plant, a: &Analysis) -> Result<Vec<Verification>, AnalysisError> {
    let at = break_of(a)?;
    let m = &a.margins;
    let mut out = vec![];
    if !m.trim_feasible || m.stable != Some(true) {
        return Ok(out);
    }
    let h = delay_grid(scenario, at);
    for (name, db) in [("gain-lower", m.gain_margin.lower_db), ("gain-upper", m.gain_margin.upper_db)] {
        let Some(db) = db else { continue };
        for factor in FACTORS {
            let gain = 10f64.powf(db * factor / 20.0);
            let o = fly(scenario, plant, a, Perturbation { gain, ..Perturbation::none(at) })?;
            out.push(Verification {
                perturbation: name.into(),
                factor,
                value: gain,
                stable: o.stable,
                predicted_stable: factor < 1.0,
            });
        }
    }
    if let Some(dm) = m.delay_margin.s {
        for factor in FACTORS {
            let steps = dm * factor / h;
            let steps = if factor < 1.0 { steps.floor() } else { steps.ceil() };
            let delay = steps * h;
            // at most the 1 s a scenario accepts
            if delay > 1.0 {
                continue;
            }
            let o = fly(scenario, plant, a, Perturbation { delay, ..Perturbation::none(at) })?;
            let applied = delay / dm;
            out.push(Verification {
                perturbation: "delay".into(),
                factor: applied,
                value: delay,
                stable: o.stable,
                predicted_stable: applied < 1.0,
            });
        }
    }
    Ok(out)
}

/// Length of a bisection run (s): the growth is judged between its last two windows,
/// where the fast modes the pulse excites have died out.
pub const BISECT_RUN: f64 = 20.0;
/// The bisection's windows (s): just after the pulse, and the last 5 s.
pub const BISECT_WINDOWS: [[f64; 2]; 2] = [[1.0, 3.0], [15.0, 20.0]];
/// The resolution of the bisected delay (s) and gains (dB).
pub const RESOLUTION: (f64, f64) = (1e-4, 0.1);

/// The nonlinear loop's own margins at the break point of `a` (the plant input or one
/// measurement, perturbed as in [`verify`]), bisected: the first failing delay (to 0.1
/// ms; at the plant input on the integration grid refined tenfold, at a measurement on
/// [`SENSOR_GRID`]) and gains (to 0.1 dB), each from a bracket around the linear margin
/// (0.8x stable, 1.25x unstable, widened when not).
/// Stable: as in [`fly`], the oscillation of `[15, 20)` s of a 20 s run at most half that
/// of `[1, 3)` s (a growth criterion alone takes a rate-limited limit cycle for stable);
/// near the margin a slowly decaying loop then counts as unstable, so the nonlinear value
/// errs low by the delay that decays by half in 14 s.
///
/// # Errors
/// A break point the checks cannot perturb ([`check_break`]).
pub fn bisect(scenario: &Scenario, plant: &Plant, a: &Analysis) -> Result<Option<NonlinearMargins>, AnalysisError> {
    let at = break_of(a)?;
    let m = &a.margins;
    if !m.trim_feasible || m.stable != Some(true) {
        return Ok(None);
    }
    let stable = |p: Perturbation| -> Result<bool, AnalysisError> {
        Ok(fly_for(scenario, plant, a, p, BISECT_RUN, BISECT_WINDOWS, DECAY)?.stable)
    };
    if !stable(Perturbation::none(at))? {
        let none = |linear| Bisected {
            linear,
            nonlinear: None,
            bracket: [None, None],
            resolution: 0.0,
            note: Some("the nonlinear loop is not stable without a perturbation"),
        };
        return Ok(Some(NonlinearMargins {
            delay_s: none(m.delay_margin.s),
            gain_upper_db: none(m.gain_margin.upper_db),
            gain_lower_db: none(m.gain_margin.lower_db),
            perturbation: perturbed_keys(at),
        }));
    }
    let step = delay_grid(scenario, at);
    let delay = search(
        m.delay_margin.s,
        RESOLUTION.0,
        1.0,
        |d| (d / step).round() * step,
        |delay| stable(Perturbation { delay, ..Perturbation::none(at) }),
    )?;
    let gain = |sign: f64, linear: Option<f64>| {
        search(
            linear.map(f64::abs),
            RESOLUTION.1,
            60.0,
            |g| g,
            |g| stable(Perturbation { gain: 10f64.powf(sign * g / 20.0), ..Perturbation::none(at) }),
        )
        .map(|b| Bisected {
            linear,
            nonlinear: b.nonlinear.map(|v| sign * v),
            bracket: b.bracket.map(|v| v.map(|v| sign * v)),
            ..b
        })
    };
    Ok(Some(NonlinearMargins {
        delay_s: delay,
        gain_upper_db: gain(1.0, m.gain_margin.upper_db)?,
        gain_lower_db: gain(-1.0, m.gain_margin.lower_db)?,
        perturbation: perturbed_keys(at),
    }))
}

/// Bisect the first failing value of a perturbation of size `x >= 0` (`stable(0)` holds)
/// around `linear`, to `resolution`, at most `max`; `round` puts a value on the grid the
/// loop can fly.
fn search(
    linear: Option<f64>,
    resolution: f64,
    max: f64,
    round: impl Fn(f64) -> f64,
    mut stable: impl FnMut(f64) -> Result<bool, AnalysisError>,
) -> Result<Bisected, AnalysisError> {
    let Some(lin) = linear.filter(|v| v.is_finite() && *v > 0.0) else {
        return Ok(Bisected {
            linear,
            nonlinear: None,
            bracket: [None, None],
            resolution: 0.0,
            note: Some("no linear margin to bracket"),
        });
    };
    let (mut lo, mut hi) = (0.0, None);
    let low = round(0.8 * lin);
    if low > 0.0 {
        if stable(low)? {
            lo = low;
        } else {
            hi = Some(low);
        }
    }
    let mut x = round(1.25 * lin);
    while hi.is_none() {
        if x > max {
            return Ok(Bisected {
                linear,
                nonlinear: None,
                bracket: [Some(lo), None],
                resolution: 0.0,
                note: Some("stable up to the largest value tried"),
            });
        }
        if stable(x)? {
            lo = x;
            x = round(x * 1.5);
        } else {
            hi = Some(x);
        }
    }
    let mut hi = hi.unwrap_or(x);
    while hi - lo > resolution * (1.0 + 1e-9) {
        let mid = round(0.5 * (lo + hi));
        if mid <= lo || mid >= hi {
            break;
        }
        if stable(mid)? {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    Ok(Bisected { linear, nonlinear: Some(hi), bracket: [Some(lo), Some(hi)], resolution: hi - lo, note: None })
}

#[cfg(test)]
mod tests;
