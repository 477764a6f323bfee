//! Controllers: the [`Controller`] trait, its inputs ([`Measurement`], [`Reference`]) and
//! outputs (the command `u` in deg, [`Telemetry`]).
//!
//! A controller is called once per control period with the time, the (noisy) measured
//! state and the reference signal, which it may read ahead (PFC needs `y_c` at its
//! coincidence points). It returns the command `u` (deg), already clipped to its soft
//! limit, and always finite: on a non-finite measurement or an internal numerical failure
//! it holds its last command and counts the fault in its telemetry.
//!
//! # Timing contract
//! The controllers are fixed-rate designs: call `update` once per control period `Ts`,
//! with `t` the sample's time (s) on a clock that advances. A rejected sample (a
//! non-finite measurement) does not stop the observers' clocks: PFC + NDO and IOL + ESO
//! hold their last command, and at the next valid sample their observers account for
//! the whole time elapsed since the last valid one (the NDO differences and filters over
//! the true elapsed time, the ESO and the IOL prefilter advance by the whole number of
//! periods; see [`crate::observer::clock`]). A call whose time since the last valid sample
//! is not a whole number of periods within 1 % of `Ts`, or does not advance, is a
//! contract violation, counted in [`Telemetry::timing_faults`]; the controller proceeds
//! (the NDO with the true elapsed time, the ESO with the nearest whole number of periods,
//! at least one; a time that does not advance restarts the observers' time origin there,
//! the estimates held). Plain PFC and SDRE keep no time (their command depends on the
//! current sample only) and never count one.

pub mod iol;
pub mod pfc;
pub mod sdre;
pub mod state;

pub use crate::error::ParamError;
use crate::schedule::AirData;
use crate::{RowVector3, Vector3};

pub use iol::{IolEso, IolEsoParams, IolEsoSchedule};
pub use pfc::{BaseFunctions, CoincidencePoints, Pfc, PfcParams, PfcSchedule, MAX_DELAY_PERIODS};
pub use sdre::{Sdre, SdreParams, SdreSchedule};
pub use state::{InternalState, StateEntry, StateError, StateRole, StateVector, MAX_STATE};

/// The measured state at a control instant.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Measurement {
    /// Angle of attack (deg).
    pub alpha: f64,
    /// Pitch rate (deg/s).
    pub q: f64,
    /// Rudder (elevator) deflection (deg).
    pub delta: f64,
}

impl Measurement {
    /// From a state vector `[alpha, q, delta]`.
    pub fn from_vector(x: &Vector3) -> Self {
        Self { alpha: x[0], q: x[1], delta: x[2] }
    }

    /// As a state vector `[alpha, q, delta]`.
    pub fn to_vector(&self) -> Vector3 {
        Vector3::new(self.alpha, self.q, self.delta)
    }

    /// `true` when all three values are finite.
    pub fn is_finite(&self) -> bool {
        self.alpha.is_finite() && self.q.is_finite() && self.delta.is_finite()
    }
}

/// A reference signal `alpha_c(t)` (deg), known in advance.
pub trait Reference {
    /// The commanded angle of attack at time `t` (s), in deg.
    fn value(&self, t: f64) -> f64;
}

impl<F: Fn(f64) -> f64> Reference for F {
    fn value(&self, t: f64) -> f64 {
        self(t)
    }
}

/// What a controller exposes for plotting and diagnosis.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Telemetry {
    /// Lumped-disturbance estimate `d_hat = [d1, d2, d3]` (deg/s, deg/s^2, deg/s), for
    /// controllers with a disturbance observer.
    pub d_hat: Option<Vector3>,
    /// Extended-state-observer states, for controllers with an ESO.
    pub eso: Option<[f64; 4]>,
    /// The current state-feedback gain, for gain-based controllers (SDRE).
    pub gain: Option<RowVector3>,
    /// Steps in which a numerical step failed and a fallback was used (last good gain,
    /// reduced basis, or the previous command).
    pub fallbacks: u32,
    /// Steps with a non-finite measurement (the last command was held), and non-finite
    /// air data told to [`Controller::schedule`] (ignored).
    pub bad_measurements: u32,
    /// Calls off the fixed-rate contract (see the module docs): a time since the last
    /// valid sample that is not a whole number of periods within 1 % of `Ts`, or that
    /// does not advance. Counted by the controllers that keep time (PFC + NDO, IOL + ESO).
    pub timing_faults: u32,
}

/// A robust pitch autopilot: one call per control period.
pub trait Controller {
    /// Compute the command `u` (deg) at time `t` (s) from the measured state. The result is
    /// finite and within the controller's soft limit.
    fn update(&mut self, t: f64, meas: &Measurement, reference: &dyn Reference) -> f64;
    /// Return to the initial state (observers and memories cleared, counters zeroed).
    fn reset(&mut self);
    /// Values worth plotting (see [`Telemetry`]).
    fn telemetry(&self) -> Telemetry;
    /// Tell the controller the flight condition (the air data), before its
    /// [`update`](Self::update): a scheduled controller re-evaluates its design model
    /// there when the condition moved (see [`crate::schedule`]). The default ignores it
    /// (a controller designed for one condition).
    fn schedule(&mut self, air: &AirData) {
        let _ = air;
    }
}

/// The fault handling every controller shares: the last command (held on a fault) and
/// the fault counters of [`Telemetry`].
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub(crate) struct CommandState {
    /// The last command returned (deg).
    pub last_u: f64,
    /// Steps that used a fallback.
    pub fallbacks: u32,
    /// Steps with a non-finite time or measurement.
    pub bad_measurements: u32,
}

impl CommandState {
    /// `alpha_c(t)` when the time, the measurement and the reference at `t` are finite;
    /// otherwise the fault is counted and `None` returned (the caller holds the command).
    pub fn admit(&mut self, t: f64, meas: &Measurement, reference: &dyn Reference) -> Option<f64> {
        if !meas.is_finite() || !t.is_finite() {
            self.bad_measurements = self.bad_measurements.saturating_add(1);
            return None;
        }
        let r = reference.value(t);
        if !r.is_finite() {
            self.fallback();
            return None;
        }
        Some(r)
    }

    /// Count a fallback.
    pub fn fallback(&mut self) {
        self.fallbacks = self.fallbacks.saturating_add(1);
    }

    /// The command to apply: `raw` clipped to `limit`, or (no command, or a non-finite
    /// one: counted as a fallback) the last command. Remembered as the last command.
    pub fn apply(&mut self, raw: Option<f64>, limit: f64) -> f64 {
        let u = match raw {
            Some(u) if u.is_finite() => crate::math::clip(u, limit),
            _ => {
                self.fallback();
                self.last_u
            }
        };
        self.last_u = u;
        u
    }

    /// Count a told condition that is not finite (it is ignored).
    pub fn bad_air_data(&mut self) {
        self.bad_measurements = self.bad_measurements.saturating_add(1);
    }

    /// The design model at the told condition `air`, the one step every scheduled
    /// controller shares: `None` when there is nothing to change (the condition did not move
    /// since `memo` last saw it), when the condition is not finite (counted as a bad
    /// measurement, ignored) or when the model cannot be evaluated there (counted as a
    /// fallback: the current model is kept).
    pub fn rescheduled(
        &mut self,
        memo: &mut crate::schedule::Memo,
        airframe: &crate::Airframe,
        air: &AirData,
    ) -> Option<crate::Airframe> {
        if !air.is_finite() {
            self.bad_air_data();
            return None;
        }
        let c = memo.moved(air)?;
        let af = airframe.at_condition(&c);
        if af.is_none() {
            self.fallback();
        }
        af
    }

    /// The counters as telemetry (other fields empty).
    pub fn telemetry(&self) -> Telemetry {
        Telemetry { fallbacks: self.fallbacks, bad_measurements: self.bad_measurements, ..Telemetry::default() }
    }
}
