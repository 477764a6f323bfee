//! Input-output linearization with an extended state observer (IOL + ESO), the paper's
//! second baseline (its reference \[8\]).
//!
//! Output alpha, relative degree 3 from `u` (the `b1 delta` path neglected):
//! `alpha''' = F + b0 u`, `b0 = b2 / tau`. The [`Eso`] estimates
//! `z = [alpha, alpha', alpha'', F]`; the linearizing law places the tracking-error
//! poles at `-ω_c` (triple):
//!
//! ```text
//! v = r''' + 3 ω_c (r'' - z3) + 3 ω_c² (r' - z2) + ω_c³ (r - z1),     u = (v - z4) / b0
//! ```
//!
//! What a careful engineer adds (PAPER-NOTES: designed literally, this loop is not
//! stable under the ±20 deg limit on the 15 deg step):
//! * **Reference prefilter**: `r` and its derivatives come from a third-order filter of
//!   the command with a triple pole at `-ω_f`, so a step asks for a smooth, feasible
//!   trajectory instead of an infinite jerk.
//! * **Anti-windup by reference re-initialization**: when the law asks for more than the
//!   soft limit, the prefilter state is reset to the ESO's estimate of
//!   `[alpha, alpha', alpha'']`, so the reference restarts from where the airframe is
//!   instead of running away from it; the ESO is fed the applied (clipped) command.
//!
//! Scheduling ([`crate::schedule`]): told a flight condition, the airframe model is
//! re-evaluated there when the condition moved and `b0 = b2 / tau` (of the law and of
//! the ESO's prediction) follows it; the ESO's estimates, `F` included, carry over.
//!
//! Bandwidths: the paper gives "10 Hz" (control) and "100 Hz" (ESO) at Ts = 0.01 s. A
//! 100 Hz (628 rad/s) observer lies beyond the 50 Hz Nyquist frequency of a 100 Hz
//! loop, so the values are read as rad/s: `ω_c = 10 rad/s`, `ω_o = 100 rad/s`. Both are
//! configurable.

use crate::airframe::Airframe;
use crate::control::state::{check, dynamic};
use crate::control::{
    positive, CommandState, Controller, InternalState, Measurement, ParamError, Reference, StateEntry, StateError,
    StateVector, Telemetry,
};
use crate::linalg::zoh;
use crate::observer::eso::{Eso, EsoParams};
use crate::schedule::{AirData, Memo};
use crate::{Matrix3, Vector3};

/// IOL + ESO parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IolEsoParams {
    /// Control period (s).
    pub ts: f64,
    /// Tracking-error bandwidth ω_c (rad/s). Default 10.
    pub control_bandwidth: f64,
    /// ESO bandwidth ω_o (rad/s). Default 100.
    pub observer_bandwidth: f64,
    /// Prefilter bandwidth ω_f (rad/s). Default 20 (2 ω_c: the fastest that does not limit-cycle against the ±20 deg limit in fig3).
    pub prefilter_bandwidth: f64,
    /// Anti-windup by reference re-initialization. Default on.
    pub anti_windup: bool,
    /// Soft limit of the command (deg). Default 20.
    pub u_limit: f64,
}

impl Default for IolEsoParams {
    fn default() -> Self {
        Self {
            ts: 0.01,
            control_bandwidth: 10.0,
            observer_bandwidth: 100.0,
            prefilter_bandwidth: 20.0,
            anti_windup: true,
            u_limit: 20.0,
        }
    }
}

/// The IOL + ESO controller.
///
/// ```
/// use rpfc_core::{Airframe, Controller, Measurement};
/// use rpfc_core::control::{IolEso, IolEsoParams};
/// let mut c = IolEso::new(Airframe::default(), IolEsoParams::default()).unwrap();
/// let u = c.update(0.0, &Measurement::default(), &|_t: f64| 15.0);
/// assert!(u.abs() <= 20.0 && c.telemetry().eso.is_some());
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IolEso {
    params: IolEsoParams,
    /// The design model (scheduled).
    airframe: Airframe,
    b0: f64,
    eso: Eso,
    /// prefilter: state [r, r', r''], its ZOH matrices
    filt: Vector3,
    filt_g: Matrix3,
    filt_h: Vector3,
    started: bool,
    state: CommandState,
    memo: Memo,
}

impl IolEso {
    /// A new IOL + ESO controller for the nominal `airframe`.
    pub fn new(airframe: Airframe, params: IolEsoParams) -> Result<Self, ParamError> {
        let ts = positive("control_period", params.ts)?;
        positive("iol_eso.control_bandwidth", params.control_bandwidth)?;
        let wf = positive("iol_eso.prefilter_bandwidth", params.prefilter_bandwidth)?;
        positive("servo.command_limit", params.u_limit)?;
        let b0 = airframe.b2() / airframe.tau();
        let eso = Eso::new(EsoParams { bandwidth: params.observer_bandwidth, b0, ts })?;
        let a = Matrix3::new(0.0, 1.0, 0.0, 0.0, 0.0, 1.0, -wf * wf * wf, -3.0 * wf * wf, -3.0 * wf);
        let z = zoh(&a, ts).ok_or(ParamError {
            field: "iol_eso.prefilter_bandwidth",
            value: wf,
            expected: "a bandwidth whose discretization is finite",
        })?;
        let filt_h = z.h(&Vector3::new(0.0, 0.0, wf * wf * wf));
        Ok(Self {
            params,
            airframe,
            b0,
            eso,
            filt: Vector3::zeros(),
            filt_g: z.g,
            filt_h,
            started: false,
            state: CommandState::default(),
            memo: Memo::default(),
        })
    }

    /// The airframe model the controller currently uses (the scheduled one).
    pub fn airframe(&self) -> &Airframe {
        &self.airframe
    }

    /// The input gain `b0 = b2 / tau` of the current model (deg/s³ per deg).
    pub fn b0(&self) -> f64 {
        self.b0
    }
}

impl Controller for IolEso {
    fn update(&mut self, t: f64, meas: &Measurement, reference: &dyn Reference) -> f64 {
        let Some(alpha_c) = self.state.admit(t, meas, reference) else { return self.state.last_u };
        let z = self.eso.update(meas.alpha, self.state.last_u);
        if !self.started {
            self.filt = Vector3::new(meas.alpha, 0.0, 0.0);
            self.started = true;
        }
        let wf = self.params.prefilter_bandwidth;
        let wc = self.params.control_bandwidth;
        let f = self.filt;
        let jerk = wf * wf * wf * (alpha_c - f.x) - 3.0 * wf * wf * f.y - 3.0 * wf * f.z;
        let v = jerk + 3.0 * wc * (f.z - z[2]) + 3.0 * wc * wc * (f.y - z[1]) + wc * wc * wc * (f.x - z[0]);
        let raw = (v - z[3]) / self.b0;
        let u = self.state.apply(Some(raw), self.params.u_limit);
        // advance the prefilter, or re-initialize it on saturation (anti-windup)
        if self.params.anti_windup && raw.abs() > self.params.u_limit {
            self.filt = Vector3::new(z[0], z[1], z[2]);
        } else {
            let next = self.filt_g * self.filt + self.filt_h * alpha_c;
            if crate::linalg::all_finite(&next) {
                self.filt = next;
            }
        }
        u
    }

    fn reset(&mut self) {
        self.eso.reset();
        self.filt = Vector3::zeros();
        self.started = false;
        self.state = CommandState::default();
    }

    fn telemetry(&self) -> Telemetry {
        Telemetry { eso: Some(self.eso.estimate()), ..self.state.telemetry() }
    }

    fn schedule(&mut self, air: &AirData) {
        if !air.is_finite() {
            self.state.bad_air_data();
            return;
        }
        let Some(c) = self.memo.moved(air) else { return };
        let Some(af) = self.airframe.at_condition(&c) else {
            self.state.fallback();
            return;
        };
        let b0 = af.b2() / af.tau();
        if self.eso.set_b0(b0) {
            self.airframe = af;
            self.b0 = b0;
        } else {
            self.state.fallback();
        }
    }
}

/// State layout of IOL + ESO.
const IOL_ESO_LAYOUT: [StateEntry; 8] = [
    dynamic("u_prev", "deg"),
    dynamic("eso.w1 = z1", "deg"),
    dynamic("eso.w2 = z2 Ts", "deg"),
    dynamic("eso.w3 = z3 Ts^2", "deg"),
    dynamic("eso.w4 = z4 Ts^3", "deg"),
    dynamic("prefilter.r", "deg"),
    dynamic("prefilter.r'", "deg/s"),
    dynamic("prefilter.r''", "deg/s^2"),
];

impl InternalState for IolEso {
    fn state_layout(&self) -> &'static [StateEntry] {
        &IOL_ESO_LAYOUT
    }

    fn export_state(&self) -> Option<StateVector> {
        if !self.started {
            return None;
        }
        let mut s = StateVector::default();
        s.push(self.state.last_u);
        s.extend(&self.eso.export_state()?);
        s.extend(self.filt.as_slice());
        Some(s)
    }

    fn import_state(&mut self, state: &[f64]) -> Result<(), StateError> {
        check(state, IOL_ESO_LAYOUT.len())?;
        let get = |i: usize| state.get(i).copied().unwrap_or(0.0);
        self.state.last_u = get(0);
        self.eso.import_state(&[get(1), get(2), get(3), get(4)]);
        self.filt = Vector3::new(get(5), get(6), get(7));
        self.started = true;
        Ok(())
    }
}
