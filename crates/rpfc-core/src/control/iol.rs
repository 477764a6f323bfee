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
//! Time: the controller keeps the time of its last valid sample (a [`SampleClock`]). On
//! a bad sample it holds its command; at the next valid one, `n` periods later, the ESO
//! advances `n` periods ([`Eso::advance`]: `n - 1` predictions with the held command, then
//! predict + correct) and so does the prefilter (its input at each missed instant is the
//! command `alpha_c` there, read from the reference), so neither the estimate nor the
//! reference the law tracks slips. A gap of more than [`MAX_CATCH_UP`] periods
//! re-initializes the prefilter to the ESO's estimate instead (as the anti-windup does:
//! the reference restarts from where the airframe is), which bounds the work of a step.
//! A call off the fixed rate is counted in [`Telemetry::timing_faults`] and advances the
//! nearest whole number of periods, at least one; a time that does not advance holds the
//! command and restarts the time origin there (see [`crate::control`]).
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
    CommandState, Controller, InternalState, Measurement, Reference, StateEntry, StateError, StateVector, Telemetry,
};
use crate::error::{positive, ParamError};
use crate::linalg::zoh;
use crate::observer::clock::SampleClock;
use crate::observer::eso::{Eso, EsoParams};
use crate::schedule::{AirData, Grid, Memo};
use crate::{Matrix3, Vector3};

/// Most missed periods the prefilter catches up on one step by one; a longer gap
/// re-initializes it to the ESO's estimate.
pub const MAX_CATCH_UP: u32 = 100;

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
    /// Time of the last valid sample, timing faults.
    clock: SampleClock,
    memo: Memo,
    schedule: IolEsoSchedule,
}

/// IOL + ESO's bandwidths over the flight condition ([`IolEso::set_schedule`]), 1 number
/// per point each. `None`: fixed.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct IolEsoSchedule {
    /// ω_c (rad/s).
    pub control_bandwidth: Option<Grid>,
    /// ω_o (rad/s): the ESO's gain is re-designed (Ackermann on a 4x4, bounded).
    pub observer_bandwidth: Option<Grid>,
    /// ω_f (rad/s): the prefilter's ZOH is recomputed (a 3x3 matrix exponential).
    pub prefilter_bandwidth: Option<Grid>,
}

/// The prefilter's ZOH `(G, H)` at bandwidth `wf` (`None`: not finite).
fn prefilter(wf: f64, ts: f64) -> Option<(Matrix3, Vector3)> {
    let a = Matrix3::new(0.0, 1.0, 0.0, 0.0, 0.0, 1.0, -wf * wf * wf, -3.0 * wf * wf, -3.0 * wf);
    let z = zoh(&a, ts)?;
    let h = z.h(&Vector3::new(0.0, 0.0, wf * wf * wf));
    Some((z.g, h))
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
        let (filt_g, filt_h) = prefilter(wf, ts).ok_or(ParamError {
            field: "iol_eso.prefilter_bandwidth",
            value: wf,
            expected: "a bandwidth whose discretization is finite",
        })?;
        Ok(Self {
            params,
            airframe,
            b0,
            eso,
            filt: Vector3::zeros(),
            filt_g,
            filt_h,
            started: false,
            state: CommandState::default(),
            clock: SampleClock::default(),
            memo: Memo::default(),
            schedule: IolEsoSchedule::default(),
        })
    }

    /// Schedule the bandwidths over the flight condition: from the next
    /// [`schedule`](Controller::schedule) on, each is its grid's value at the told
    /// (clamped) Mach and altitude (the ESO's gain and the prefilter's discretization
    /// re-designed, bounded and allocation-free; a value whose design fails keeps the last
    /// design and counts a fallback). Errors: a grid of the wrong width (1 each).
    pub fn set_schedule(&mut self, schedule: IolEsoSchedule) -> Result<(), ParamError> {
        let control_bandwidth = Grid::checked_width("iol_eso.control_bandwidth", schedule.control_bandwidth, 1)?;
        let observer_bandwidth = Grid::checked_width("iol_eso.observer_bandwidth", schedule.observer_bandwidth, 1)?;
        let prefilter_bandwidth = Grid::checked_width("iol_eso.prefilter_bandwidth", schedule.prefilter_bandwidth, 1)?;
        self.schedule = IolEsoSchedule { control_bandwidth, observer_bandwidth, prefilter_bandwidth };
        // the next told condition applies it, even the same as the last one
        self.memo.clear();
        Ok(())
    }

    /// The schedule ([`set_schedule`](Self::set_schedule)).
    pub fn schedule_tables(&self) -> &IolEsoSchedule {
        &self.schedule
    }

    /// Apply the schedule at the condition `c`.
    fn apply_schedule(&mut self, c: &AirData) {
        let s = self.schedule;
        if let Some(g) = s.control_bandwidth {
            let [w, ..] = g.at(c.mach, c.altitude);
            if w.is_finite() && w > 0.0 {
                self.params.control_bandwidth = w;
            }
        }
        if let Some(g) = s.observer_bandwidth {
            let [w, ..] = g.at(c.mach, c.altitude);
            if w != self.params.observer_bandwidth {
                if self.eso.set_bandwidth(w).is_ok() {
                    self.params.observer_bandwidth = w;
                } else {
                    self.state.fallback();
                }
            }
        }
        if let Some(g) = s.prefilter_bandwidth {
            let [w, ..] = g.at(c.mach, c.altitude);
            if w != self.params.prefilter_bandwidth {
                match prefilter(w, self.params.ts) {
                    Some((fg, fh)) if w.is_finite() && w > 0.0 => {
                        (self.filt_g, self.filt_h) = (fg, fh);
                        self.params.prefilter_bandwidth = w;
                    }
                    _ => self.state.fallback(),
                }
            }
        }
    }

    /// The airframe model the controller currently uses (the scheduled one).
    pub fn airframe(&self) -> &Airframe {
        &self.airframe
    }

    /// The input gain `b0 = b2 / tau` of the current model (deg/s³ per deg).
    pub fn b0(&self) -> f64 {
        self.b0
    }

    /// Advance the prefilter over the `n - 1` periods missed before the sample at `t`
    /// (inputs: the reference at each missed instant, `alpha_c` where it is not finite),
    /// or re-initialize it to the ESO's estimate `z` after a gap longer than
    /// [`MAX_CATCH_UP`] periods.
    fn catch_up(&mut self, t: f64, n: u32, alpha_c: f64, z: &[f64; 4], reference: &dyn Reference) {
        let missed = n.saturating_sub(1);
        if missed > MAX_CATCH_UP {
            self.filt = Vector3::new(z[0], z[1], z[2]);
            return;
        }
        let ts = self.params.ts;
        for j in (1..=missed).rev() {
            let r = reference.value(t - j as f64 * ts);
            let r = if r.is_finite() { r } else { alpha_c };
            let next = self.filt_g * self.filt + self.filt_h * r;
            if crate::linalg::all_finite(&next) {
                self.filt = next;
            }
        }
    }
}

impl Controller for IolEso {
    fn update(&mut self, t: f64, meas: &Measurement, reference: &dyn Reference) -> f64 {
        let Some(alpha_c) = self.state.admit(t, meas, reference) else { return self.state.last_u };
        // periods since the last valid sample (a time that does not advance: hold)
        let Some(n) = self.clock.tick(t, self.params.ts).periods() else { return self.state.last_u };
        let z = self.eso.advance(n, meas.alpha, self.state.last_u);
        if !self.started {
            self.filt = Vector3::new(meas.alpha, 0.0, 0.0);
            self.started = true;
        } else if n > 1 {
            self.catch_up(t, n, alpha_c, &z, reference);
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
        self.clock.reset();
    }

    fn telemetry(&self) -> Telemetry {
        Telemetry { eso: Some(self.eso.estimate()), timing_faults: self.clock.faults(), ..self.state.telemetry() }
    }

    fn schedule(&mut self, air: &AirData) {
        let Some(af) = self.state.rescheduled(&mut self.memo, &self.airframe, air) else { return };
        let b0 = af.b2() / af.tau();
        if self.eso.set_b0(b0) {
            self.airframe = af;
            self.b0 = b0;
        } else {
            self.state.fallback();
        }
        if let Some(c) = air.clamped() {
            self.apply_schedule(&c);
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
        // the snapshot carries no time: the next update counts as one period later
        self.clock.forget();
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The eq (27)-like command, and a measured alpha moving smoothly.
    fn reference(t: f64) -> f64 {
        if t < 0.3 {
            5.0
        } else {
            5.0 + 10.0 * libm::sin(2.0 * t)
        }
    }

    fn meas(k: usize) -> Measurement {
        let t = k as f64 * 0.01;
        Measurement { alpha: 3.0 * libm::sin(1.5 * t) + t, q: 0.0, delta: 0.0 }
    }

    /// A bad sample at k = 40: the command is held, and at k = 41 the ESO advances two
    /// periods with the held command (a standalone ESO given the same inputs; its
    /// prediction is checked against the exact chain in the ESO's tests) and the
    /// prefilter runs over the missed instant with the reference there (by hand).
    #[test]
    fn a_dropped_sample_advances_the_observer_and_the_prefilter() {
        let af = Airframe::default();
        // open loop (the measurements do not answer the command): no limit, no anti-windup
        let p = IolEsoParams { u_limit: 1e9, anti_windup: false, ..IolEsoParams::default() };
        let mut c = IolEso::new(af, p).unwrap();
        let mut eso =
            Eso::new(EsoParams { bandwidth: p.observer_bandwidth, b0: af.b2() / af.tau(), ts: p.ts }).unwrap();
        let mut u = 0.0_f64;
        for k in 0..60usize {
            let t = k as f64 * 0.01;
            if k == 40 {
                let bad = Measurement { alpha: f64::NAN, ..meas(k) };
                assert_eq!(c.update(t, &bad, &reference).to_bits(), u.to_bits());
                continue;
            }
            let filt_before = c.filt;
            let want = eso.advance(if k == 41 { 2 } else { 1 }, meas(k).alpha, u);
            u = c.update(t, &meas(k), &reference);
            assert_eq!(c.eso.estimate(), want, "k {k}");
            if k == 41 {
                // the prefilter ran over 0.40 (missed) and 0.41
                let mut f = filt_before;
                for tk in [0.40, 0.41] {
                    f = c.filt_g * f + c.filt_h * reference(tk);
                }
                assert!((c.filt - f).norm() < 1e-12 * (1.0 + f.norm()), "{} vs {f}", c.filt);
            }
        }
        let tel = c.telemetry();
        assert_eq!((tel.bad_measurements, tel.timing_faults), (1, 0));
    }

    /// Jitter beyond 1 % of Ts is counted; a time that does not advance holds the command.
    #[test]
    fn a_jittered_call_is_counted() {
        let mut c = IolEso::new(Airframe::default(), IolEsoParams::default()).unwrap();
        c.update(0.0, &meas(0), &reference);
        c.update(0.01, &meas(1), &reference);
        c.update(0.02005, &meas(2), &reference); // 0.5 % late: within the contract
        assert_eq!(c.telemetry().timing_faults, 0);
        let u = c.update(0.0326, &meas(3), &reference); // 25.5 % late
        assert!(u.is_finite());
        assert_eq!(c.telemetry().timing_faults, 1);
        let held = c.update(0.0326, &meas(4), &reference); // no time passed
        assert_eq!(held.to_bits(), u.to_bits());
        assert_eq!(c.telemetry().timing_faults, 2);
        // a snapshot restored: the next call counts as one period later, whatever its time
        let s = c.export_state().unwrap();
        c.import_state(s.as_slice()).unwrap();
        c.update(100.0, &meas(5), &reference);
        assert_eq!(c.telemetry().timing_faults, 2);
        c.reset();
        assert_eq!(c.telemetry().timing_faults, 0);
    }
}
