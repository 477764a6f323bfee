//! The operating point: the steady state of the noise-free closed loop under a constant
//! command `alpha_c` (deg), with the scenario's truth plant (its uncertainties and
//! constant disturbances), found by simulation.
//!
//! The loop is flown exactly as [`crate::closed_loop`] flies it (control period `Ts`,
//! command held, RK4 sub-steps of the scenario's integration step, servo limits), without
//! measurement noise, from the nominal trim of the command (`x(0) = [alpha_c, q*,
//! delta*]` with `delta* = -f2(alpha_c) / b2`, `q* = -f1(alpha_c) - b1 delta*`: the
//! SDRE's trim; closer to the operating point than rest, so fewer runs hit a limit on
//! the way) with fresh controller memories. It has **settled** when, for
//! [`TrimSettings::hold`] consecutive periods, every plant state, the command and every
//! dynamic entry of the controller's state change by less than
//! `tolerance (1 + |value|)` per period. It is **feasible** when it settled and neither the
//! servo nor the command sits at a limit there (a saturated loop has no small-signal
//! gain: no margins).
//!
//! A controller designed for a known delay of its command (PFC's `[pfc] model_delay`,
//! [`ControllerKind::model_delay`]) is settled on the loop it was designed for: the plant
//! receives the command that late (exactly: a sub-step the delayed command changes in is
//! integrated in two RK4 steps). The operating point is a fixed point of the loop
//! whatever the delay (a constant command is the same delayed); only the way there
//! differs, and the compensated controller may not settle on an undelayed loop. Every
//! other controller (and PFC without a model delay) is settled as before, without delay,
//! so that a loop unstable with its true delay still gets its (negative) margins.

use rpfc_core::control::{InternalState, StateRole, StateVector};
use rpfc_core::{Controller, Measurement, Vector3};
use serde::Serialize;

use crate::closed_loop::{instant, DIVERGENCE_ALPHA};
use crate::controllers::{AnyController, ControllerKind};
use crate::plant::Plant;
use crate::scenario::Scenario;

/// How the operating point is searched for.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrimSettings {
    /// Longest simulated time (s). Default 60.
    pub max_time: f64,
    /// Relative change per period below which a value counts as settled. Default 1e-10.
    pub tolerance: f64,
    /// Consecutive settled periods required. Default 10.
    pub hold: usize,
}

impl Default for TrimSettings {
    fn default() -> Self {
        Self { max_time: 60.0, tolerance: 1e-10, hold: 10 }
    }
}

/// Why there is no operating point with margins.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "kebab-case")]
pub enum TrimFailure {
    /// The loop diverged (a state not finite or |alpha| > 90 deg) at `t` (s).
    Diverged {
        /// When (s).
        t: f64,
    },
    /// The loop did not settle within the time allowed (a limit cycle, or too slow).
    NotSettled {
        /// The time simulated (s).
        t: f64,
        /// The largest relative change per period at the end.
        change: f64,
        /// The command was at its limit at the end (a limit cycle against it: no trim
        /// within the servo's range).
        at_limit: bool,
    },
    /// The servo position (`delta`) sits at its hard limit.
    ServoAtLimit,
    /// The command `u` sits at its soft limit.
    CommandAtLimit,
}

impl TrimFailure {
    /// A short description.
    pub fn describe(&self) -> String {
        match self {
            Self::Diverged { t } => format!("the loop diverged at t = {t:.2} s"),
            Self::NotSettled { t, change, at_limit } => format!(
                "the loop did not settle in {t:.0} s (relative change {change:.1e} per period{})",
                if *at_limit { "; the command at its limit" } else { "" }
            ),
            Self::ServoAtLimit => "the servo sits at its position limit".into(),
            Self::CommandAtLimit => "the command sits at its limit".into(),
        }
    }
}

/// The operating point: the plant state, the command and the controller (with its
/// memories) at an instant `t` of the settled loop; the controller's next update is at
/// `t` with the measurement `meas`.
#[derive(Debug, Clone)]
pub struct OperatingPoint {
    /// The command alpha_c (deg).
    pub alpha_c: f64,
    /// The plant state `[alpha, q, delta]` (deg, deg/s, deg).
    pub x: Vector3,
    /// The measurement the controller receives there: `x` plus the sensor biases.
    pub meas: Vector3,
    /// The command the controller applies (deg).
    pub u: f64,
    /// The plant input there: `input_gain u` (deg).
    pub w: f64,
    /// The time of the next control update (s).
    pub t: f64,
    /// The controller, its memories at the operating point.
    pub controller: AnyController,
    /// The loop settled.
    pub settled: bool,
    /// Why there are no margins, if so.
    pub failure: Option<TrimFailure>,
}

impl OperatingPoint {
    /// Settled and no limit active.
    pub fn feasible(&self) -> bool {
        self.failure.is_none()
    }
}

/// One control period of the truth plant with the command `u` held: `substeps` RK4 steps
/// of length `h`, the arithmetic of [`crate::closed_loop`].
pub fn advance(plant: &Plant, x: &Vector3, u: f64, substeps: usize, h: f64) -> Vector3 {
    let held = plant.with_command(u);
    let mut x = *x;
    for _ in 0..substeps {
        x = held.rk4_step(&x, h);
    }
    x
}

/// One control period of the truth plant receiving `early` for the first `theta`
/// seconds and `late` after (a delayed command changing `theta` into the period): RK4
/// sub-steps of length `h`, the one that `theta` falls inside split in two.
pub fn advance_split(
    plant: &Plant,
    x: &Vector3,
    early: f64,
    late: f64,
    theta: f64,
    substeps: usize,
    h: f64,
) -> Vector3 {
    let (a, b) = (plant.with_command(early), plant.with_command(late));
    let mut x = *x;
    for j in 0..substeps {
        let (s0, s1) = (j as f64 * h, (j + 1) as f64 * h);
        x = if s1 <= theta + 1e-12 * h {
            a.rk4_step(&x, h)
        } else if s0 >= theta - 1e-12 * h {
            b.rk4_step(&x, h)
        } else {
            b.rk4_step(&a.rk4_step(&x, theta - s0), s1 - theta)
        };
    }
    x
}

/// The plant input of a loop delayed by `delay` (s), from the commands issued so far
/// (`issued[k]` the command of period `k`; before the run, `before`): over period `k`,
/// `(early, late, theta)` for [`advance_split`].
fn delayed_input(issued: &[f64], k: usize, delay: f64, ts: f64, before: f64) -> (f64, f64, f64) {
    let (m, theta) = super::sampled::split(delay, ts);
    let at = |j: Option<usize>| j.and_then(|j| issued.get(j).copied()).unwrap_or(before);
    let late = at(k.checked_sub(m));
    let early = if theta > 0.0 { at(k.checked_sub(m + 1)) } else { late };
    (early, late, theta)
}

/// The nominal trim state for the command `alpha_c` (deg).
pub fn nominal_trim(scenario: &Scenario, alpha_c: f64) -> Vector3 {
    let af = scenario.nominal_airframe();
    let delta = -af.f2(alpha_c) / af.b2();
    let q = -af.f1(alpha_c) - af.b1(alpha_c) * delta;
    Vector3::new(alpha_c, q, delta)
}

/// The largest relative change between two values.
fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / (1.0 + a.abs().max(b.abs()))
}

/// The largest relative change of the dynamic entries of two controller states.
fn state_change(layout: &[rpfc_core::control::StateEntry], a: &StateVector, b: &StateVector) -> f64 {
    layout
        .iter()
        .zip(a.as_slice().iter().zip(b.as_slice()))
        .filter(|(e, _)| e.role == StateRole::Dynamic)
        .map(|(_, (x, y))| rel(*x, *y))
        .fold(0.0, f64::max)
}

/// The static part of the hardware the operating point is searched with: the sensor
/// biases (the controller receives `x + bias`) and the plant-input gain (the plant receives
/// `gain u`). The paper's loop: no bias, gain 1.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StaticHardware {
    /// `[alpha, q, delta]` biases.
    pub bias: [f64; 3],
    /// Plant-input gain.
    pub gain: f64,
    /// The air data a scheduled controller is told, if it is not the design condition.
    pub air_data: Option<rpfc_core::schedule::AirData>,
}

impl StaticHardware {
    /// The paper's loop.
    pub const IDEAL: StaticHardware = StaticHardware { bias: [0.0; 3], gain: 1.0, air_data: None };

    /// What the controller receives from the plant state `x`.
    pub fn measure(&self, x: &Vector3) -> Vector3 {
        if self.bias == [0.0; 3] {
            *x
        } else {
            Vector3::new(x.x + self.bias[0], x.y + self.bias[1], x.z + self.bias[2])
        }
    }

    /// The plant input of the command `u`.
    pub fn input(&self, u: f64) -> f64 {
        if self.gain == 1.0 {
            u
        } else {
            self.gain * u
        }
    }
}

/// Settle the loop of `kind` on `plant` under the constant command `alpha_c` (deg).
pub fn settle(
    scenario: &Scenario,
    plant: &Plant,
    kind: ControllerKind,
    alpha_c: f64,
    settings: &TrimSettings,
) -> Result<OperatingPoint, rpfc_core::control::ParamError> {
    settle_with(scenario, plant, kind, alpha_c, settings, &StaticHardware::IDEAL)
}

/// [`settle`] with the hardware's static part `hw`.
pub fn settle_with(
    scenario: &Scenario,
    plant: &Plant,
    kind: ControllerKind,
    alpha_c: f64,
    settings: &TrimSettings,
    hw: &StaticHardware,
) -> Result<OperatingPoint, rpfc_core::control::ParamError> {
    let mut controller = kind.build(scenario)?;
    if let Some(air) = &hw.air_data {
        controller.schedule(air);
    }
    let reference = move |_t: f64| alpha_c;
    let ts = scenario.control_period;
    let sub = scenario.substeps();
    let h = ts / sub as f64;
    let steps = (settings.max_time / ts).ceil().max(1.0) as usize;
    let layout = controller.state_layout();
    let mut x = nominal_trim(scenario, alpha_c);
    let mut last: Option<(f64, Option<StateVector>)> = None;
    let mut calm = 0usize;
    let mut change = f64::INFINITY;
    let mut failure = None;
    let mut settled = false;
    let mut u = 0.0;
    let mut k = 0usize;
    // the loop the controller was designed for (see the module docs)
    let delay = kind.model_delay(scenario);
    let before = hw.input(x.z);
    let mut issued: Vec<f64> = Vec::new();
    while k < steps {
        let t = instant(k, ts);
        u = controller.update(t, &Measurement::from_vector(&hw.measure(&x)), &reference);
        let next = if delay > 0.0 {
            issued.push(hw.input(u));
            let (early, late, theta) = delayed_input(&issued, k, delay, ts, before);
            advance_split(plant, &x, early, late, theta, sub, h)
        } else {
            advance(plant, &x, hw.input(u), sub, h)
        };
        k += 1;
        if !next.iter().all(|v| v.is_finite()) || next.x.abs() > DIVERGENCE_ALPHA {
            failure = Some(TrimFailure::Diverged { t: instant(k, ts) });
            break;
        }
        let state = controller.export_state();
        change = (0..3).map(|i| rel(next[i], x[i])).fold(0.0, f64::max);
        if let Some((u_prev, s_prev)) = &last {
            change = change.max(rel(u, *u_prev));
            if let (Some(a), Some(b)) = (s_prev, &state) {
                change = change.max(state_change(layout, a, b));
            }
        } else {
            change = f64::INFINITY;
        }
        x = next;
        last = Some((u, state));
        calm = if change < settings.tolerance { calm + 1 } else { 0 };
        if calm >= settings.hold {
            settled = true;
            break;
        }
    }
    if failure.is_none() && !settled {
        let at_limit = u.abs() >= scenario.servo.command_limit * (1.0 - 1e-12);
        failure = Some(TrimFailure::NotSettled { t: instant(k, ts), change, at_limit });
    }
    if failure.is_none() {
        if x.z.abs() >= scenario.servo.position_limit * (1.0 - 1e-9) {
            failure = Some(TrimFailure::ServoAtLimit);
        } else if u.abs() >= scenario.servo.command_limit * (1.0 - 1e-12) {
            failure = Some(TrimFailure::CommandAtLimit);
        }
    }
    Ok(OperatingPoint {
        alpha_c,
        x,
        meas: hw.measure(&x),
        u,
        w: hw.input(u),
        t: instant(k, ts),
        controller,
        settled,
        failure,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// At the operating point the loop is at a fixed point: the next update gives the same
    /// command and one period of the plant leaves the state where it is.
    #[test]
    fn operating_point_is_a_fixed_point() {
        let sc = Scenario::load("fig2").unwrap();
        let plant = sc.plant();
        for kind in ControllerKind::ALL {
            let op = settle(&sc, &plant, kind, 0.0, &TrimSettings::default()).unwrap();
            assert!(op.feasible(), "{kind}: {:?}", op.failure);
            let mut c = op.controller.clone();
            let u = c.update(op.t, &Measurement::from_vector(&op.x), &|_t: f64| 0.0);
            assert!((u - op.u).abs() < 1e-8, "{kind}: {u} vs {}", op.u);
            let next = advance(&plant, &op.x, u, sc.substeps(), sc.integration_step);
            assert!((next - op.x).norm() < 1e-7 * (1.0 + op.x.norm()), "{kind}: {next} vs {}", op.x);
            // PFC + NDO and IOL + ESO track without offset, PFC and SDRE keep one
            let offset = op.x.x.abs();
            match kind {
                ControllerKind::PfcNdo | ControllerKind::IolEso => assert!(offset < 1e-6, "{kind}: {offset}"),
                _ => assert!(offset > 0.05, "{kind}: {offset}"),
            }
        }
    }

    #[test]
    fn unreachable_command_is_infeasible() {
        // 60 deg of angle of attack needs more than the 20 deg fin deflection
        let sc = Scenario::load("nominal").unwrap();
        let op = settle(&sc, &sc.plant(), ControllerKind::Sdre, 60.0, &TrimSettings::default()).unwrap();
        assert!(!op.feasible(), "{:?} at {}", op.failure, op.x);
    }
}
