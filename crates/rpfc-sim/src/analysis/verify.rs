//! The margins checked on the nonlinear loop (`rpfc margins --verify`).
//!
//! For each margin the linear analysis found (the lower and upper gain margins, the
//! delay margin), the noise-free nonlinear loop is flown at 0.8x and at 1.25x of it:
//! the truth plant receives `input_gain * u(t - input_delay)` (the scenario's `[loop]`
//! table), with the gain margins scaled in dB (0.8x of -8 dB is -6.4 dB: inside; 1.25x
//! is -10 dB: outside) and the delay rounded to a tenth of the integration step (the
//! delay runs integrate at that finer step, so that the delay is a whole number of
//! steps), down at 0.8x and up at 1.25x (the factor reported is the one applied). The linear prediction is stable
//! at 0.8x, unstable at 1.25x.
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

use super::{Analysis, AnalysisError, Bisected, NonlinearMargins, Verification};
use crate::closed_loop::{simulate_from, Recorder, Sample, Start, Termination};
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
/// Delay runs integrate at the integration step divided by this.
pub const DELAY_REFINEMENT: f64 = 10.0;
/// The factors on each margin.
pub const FACTORS: [f64; 2] = [0.8, 1.25];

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

/// Fly the loop of `a` on `plant` with the plant-input perturbation `settings` (on top of
/// the scenario's own `[loop]`: the gains multiply, the delays add).
pub fn fly(scenario: &Scenario, plant: &Plant, a: &Analysis, settings: LoopSettings) -> Result<Outcome, ParamError> {
    fly_for(scenario, plant, a, settings, RUN_TIME, [EARLY, LATE], DECAY)
}

/// [`fly`] for `duration` s, stable when the oscillation in `windows[1]` is at most
/// `decay` times that in `windows[0]`.
fn fly_for(
    scenario: &Scenario,
    plant: &Plant,
    a: &Analysis,
    settings: LoopSettings,
    duration: f64,
    windows: [[f64; 2]; 2],
    decay: f64,
) -> Result<Outcome, ParamError> {
    let op = &a.operating_point;
    let mut sc = scenario.clone();
    sc.duration = duration;
    if settings.input_delay > 0.0 {
        sc.integration_step = scenario.integration_step / DELAY_REFINEMENT;
    }
    let own = scenario.loop_settings;
    sc.loop_settings = LoopSettings {
        input_gain: own.input_gain * settings.input_gain,
        input_delay: own.input_delay + settings.input_delay,
    };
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
    let mut w = Windows { windows, ranges: [(f64::INFINITY, f64::NEG_INFINITY); 4] };
    let start = Start { x: op.x, u_before: op.u };
    let end = simulate_from(&sc, plant, &mut controller, &start, [0.0; 3], &mut NoiseStream::new(0, 0), &mut w);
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

/// The verification runs of an operating point (none without margins).
pub fn verify(scenario: &Scenario, a: &Analysis) -> Result<Vec<Verification>, AnalysisError> {
    verify_on(scenario, &scenario.plant(), a)
}

/// [`verify`] on a given truth plant (a corner's).
pub fn verify_on(scenario: &Scenario, plant: &Plant, a: &Analysis) -> Result<Vec<Verification>, AnalysisError> {
    let m = &a.margins;
    let mut out = vec![];
    if !m.trim_feasible || m.stable != Some(true) {
        return Ok(out);
    }
    let h = scenario.integration_step / DELAY_REFINEMENT;
    for (name, db) in [("gain-lower", m.gain_margin.lower_db), ("gain-upper", m.gain_margin.upper_db)] {
        let Some(db) = db else { continue };
        for factor in FACTORS {
            let gain = 10f64.powf(db * factor / 20.0);
            let o = fly(scenario, plant, a, LoopSettings { input_gain: gain, input_delay: 0.0 })?;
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
            let o = fly(scenario, plant, a, LoopSettings { input_gain: 1.0, input_delay: delay })?;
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

/// The nonlinear loop's own margins at the plant input, bisected: the first failing
/// delay (to 0.1 ms, on the integration grid refined tenfold) and gains (to 0.1 dB), each
/// from a bracket around the linear margin (0.8x stable, 1.25x unstable, widened when not).
/// Stable: as in [`fly`], the oscillation of `[15, 20)` s of a 20 s run at most half that
/// of `[1, 3)` s (a growth criterion alone takes a rate-limited limit cycle for stable);
/// near the margin a slowly decaying loop then counts as unstable, so the nonlinear value
/// errs low by the delay that decays by half in 14 s.
pub fn bisect(scenario: &Scenario, plant: &Plant, a: &Analysis) -> Result<Option<NonlinearMargins>, AnalysisError> {
    let m = &a.margins;
    if !m.trim_feasible || m.stable != Some(true) {
        return Ok(None);
    }
    let stable = |s: LoopSettings| -> Result<bool, AnalysisError> {
        Ok(fly_for(scenario, plant, a, s, BISECT_RUN, BISECT_WINDOWS, DECAY)?.stable)
    };
    if !stable(LoopSettings::default())? {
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
            perturbation: "[loop] input_delay, input_gain".into(),
        }));
    }
    let step = scenario.integration_step / DELAY_REFINEMENT;
    let delay = search(
        m.delay_margin.s,
        RESOLUTION.0,
        1.0,
        |d| (d / step).round() * step,
        |d| stable(LoopSettings { input_gain: 1.0, input_delay: d }),
    )?;
    let gain = |sign: f64, linear: Option<f64>| {
        search(
            linear.map(f64::abs),
            RESOLUTION.1,
            60.0,
            |g| g,
            |g| stable(LoopSettings { input_gain: 10f64.powf(sign * g / 20.0), input_delay: 0.0 }),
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
        perturbation: "[loop] input_delay, input_gain".into(),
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
mod tests {
    use super::super::trim::advance;
    use super::*;
    use crate::controllers::ControllerKind;
    use rpfc_core::{Controller, Measurement};

    /// The `[loop]` perturbation in the closed loop is `input_gain * u(t - input_delay)`:
    /// the same as flying the plant by hand with the delayed, scaled commands.
    #[test]
    fn plant_input_gain_and_delay() {
        let sc0 = Scenario::load("fig2").unwrap();
        let plant = sc0.plant();
        let h = sc0.integration_step;
        for (gain, delay_steps) in [(1.7, 0usize), (1.0, 7), (0.6, 23)] {
            let mut sc = sc0.clone();
            sc.duration = 0.5;
            sc.loop_settings = LoopSettings { input_gain: gain, input_delay: delay_steps as f64 * h };
            let mut c = ControllerKind::PfcNdo.build(&sc).unwrap();
            let out = crate::closed_loop::simulate(&sc, &plant, &mut c, [0.0; 3], &mut NoiseStream::new(1, 0));
            // by hand
            let mut c = ControllerKind::PfcNdo.build(&sc).unwrap();
            let mut x = rpfc_core::Vector3::zeros();
            let mut commands: Vec<f64> = vec![];
            let sub = sc.substeps();
            for (k, s) in out.samples.iter().enumerate() {
                assert_eq!(s.x, [x[0], x[1], x[2]], "gain {gain} delay {delay_steps}: step {k}");
                let u = c.update(s.t, &Measurement::from_vector(&x), &sc.reference);
                commands.push(u);
                for j in 0..sub {
                    let n = (k * sub + j) as i64 - delay_steps as i64;
                    let w = if n < 0 { 0.0 } else { commands[n as usize / sub] };
                    x = advance(&plant, &x, gain * w, 1, h);
                }
            }
        }
    }

    /// `--verify` agrees with the linear margins for all four controllers on fig2 at
    /// alpha = 0: stable at 0.8x of each margin, unstable at 1.25x.
    #[test]
    fn nonlinear_loop_agrees_with_the_margins_on_fig2() {
        let sc = Scenario::load("fig2").unwrap();
        for kind in ControllerKind::ALL {
            let a = super::super::analyze(&sc, kind, 0.0).unwrap();
            let v = verify(&sc, &a).unwrap();
            let kinds: Vec<&str> = v.iter().map(|r| r.perturbation.as_str()).collect();
            assert!(kinds.contains(&"gain-upper") && kinds.contains(&"delay"), "{kind}: {kinds:?}");
            for r in &v {
                assert_eq!(r.stable, r.predicted_stable, "{kind}: {r:?}");
            }
        }
    }
}
