//! State-dependent Riccati equation (SDRE) controller, the paper's first baseline.
//!
//! Every control period, at the measured state `x`:
//! 1. the SDC model `A(x), B` (eq 5) and the CARE
//!    `A' P + P A - P B R^-1 B' P + Q = 0` solved online (warm-started from the previous
//!    period's solution; see [`crate::linalg::care`]), `K = R^-1 B' P`;
//! 2. the nominal trim for the commanded `alpha_c` (PAPER-NOTES):
//!    `delta* = -f2(alpha_c) / b2`, `q* = -f1(alpha_c) - b1(alpha_c) delta*`, `u* = delta*`;
//! 3. `u = delta* - K (x - x*)`, clipped to the soft limit.
//!
//! No integral action, as in the paper: under model uncertainty the trim is wrong and the
//! loop keeps a steady offset. On a solver failure the last good gain is kept and the
//! fallback counted in the telemetry; before any success the gain is zero (`u = u*`).
//! The paper: `Q = diag(100, 4, 1)`, `R = 10`.
//!
//! Scheduling ([`crate::schedule`]): told a flight condition, the airframe model of the
//! SDC form and of the trim is re-evaluated there when the condition moved, and with a
//! schedule ([`Sdre::set_schedule`]) the weights `Q`, `R` are set to their grids' values
//! at the told condition (a bounded, allocation-free change: the next Riccati solve, done
//! every period anyway, uses them and warm-starts from the previous solution as usual).

use nalgebra::Matrix1;

use crate::airframe::Airframe;
use crate::control::state::{auxiliary, check};
use crate::control::{
    CommandState, Controller, InternalState, Measurement, Reference, StateEntry, StateError, StateVector, Telemetry,
};
use crate::error::{positive, ParamError};
use crate::linalg::{solve_care, solve_care_warm};
use crate::schedule::{AirData, Grid, Memo};
use crate::{Matrix3, RowVector3, Vector3};

/// SDRE parameters. Defaults are the paper's.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SdreParams {
    /// State weights `Q = diag(q)` (1/deg², s²/deg², 1/deg²). The paper: [100, 4, 1].
    pub q: [f64; 3],
    /// Input weight `R` (1/deg²). The paper: 10.
    pub r: f64,
    /// Soft limit of the command (deg). The paper: 20.
    pub u_limit: f64,
    /// Warm-start the Riccati solve from the previous period's solution.
    pub warm_start: bool,
}

impl Default for SdreParams {
    fn default() -> Self {
        Self { q: [100.0, 4.0, 1.0], r: 10.0, u_limit: 20.0, warm_start: true }
    }
}

/// The SDRE controller.
///
/// ```
/// use rpfc_core::{Airframe, Controller, Measurement};
/// use rpfc_core::control::{Sdre, SdreParams};
/// let mut c = Sdre::new(Airframe::default(), SdreParams::default()).unwrap();
/// let u = c.update(0.0, &Measurement::default(), &|_t: f64| 15.0);
/// assert!(u.abs() <= 20.0 && c.telemetry().gain.is_some());
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sdre {
    airframe: Airframe,
    params: SdreParams,
    q: Matrix3,
    p: Option<Matrix3>,
    k: RowVector3,
    state: CommandState,
    memo: Memo,
    schedule: SdreSchedule,
}

/// SDRE's weights over the flight condition ([`Sdre::set_schedule`]). `None`: fixed.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SdreSchedule {
    /// The state weights `q` (3 numbers per point).
    pub q: Option<Grid>,
    /// The input weight `R` (1 number per point).
    pub r: Option<Grid>,
}

impl Sdre {
    /// A new SDRE controller.
    pub fn new(airframe: Airframe, params: SdreParams) -> Result<Self, ParamError> {
        positive("sdre.q[0]", params.q[0])?;
        positive("sdre.q[1]", params.q[1])?;
        positive("sdre.q[2]", params.q[2])?;
        positive("sdre.r", params.r)?;
        positive("servo.command_limit", params.u_limit)?;
        let q = Matrix3::from_diagonal(&Vector3::new(params.q[0], params.q[1], params.q[2]));
        Ok(Self {
            airframe,
            params,
            q,
            p: None,
            k: RowVector3::zeros(),
            state: CommandState::default(),
            memo: Memo::default(),
            schedule: SdreSchedule::default(),
        })
    }

    /// The nominal trim `(x*, u*)` holding `alpha_c` (deg).
    pub fn trim(&self, alpha_c: f64) -> (Vector3, f64) {
        let af = &self.airframe;
        let delta = -af.f2(alpha_c) / af.b2();
        let q = -af.f1(alpha_c) - af.b1(alpha_c) * delta;
        (Vector3::new(alpha_c, q, delta), delta)
    }

    /// Schedule the weights over the flight condition: from the next
    /// [`schedule`](Controller::schedule) on, `q` and `R` are their grids' values at the
    /// told (clamped) Mach and altitude (the next told condition applies the schedule even if
    /// it is the last one told). Errors: a grid of the wrong width (3 for `q`, 1
    /// for `r`).
    pub fn set_schedule(&mut self, schedule: SdreSchedule) -> Result<(), ParamError> {
        let q = Grid::checked_width("sdre.q", schedule.q, 3)?;
        let r = Grid::checked_width("sdre.r", schedule.r, 1)?;
        self.schedule = SdreSchedule { q, r };
        // the next told condition applies it, even the same as the last one
        self.memo.clear();
        Ok(())
    }

    /// The schedule ([`set_schedule`](Self::set_schedule)).
    pub fn schedule_tables(&self) -> &SdreSchedule {
        &self.schedule
    }

    /// The airframe model the controller currently uses (the scheduled one).
    pub fn airframe(&self) -> &Airframe {
        &self.airframe
    }

    /// The current gain `K`.
    pub fn gain(&self) -> RowVector3 {
        self.k
    }

    fn update_gain(&mut self, alpha: f64) {
        let a = self.airframe.sdc_a(alpha);
        let b = self.airframe.sdc_b();
        let r = Matrix1::new(self.params.r);
        let solved = match (self.params.warm_start, self.p) {
            (true, Some(p0)) => solve_care_warm(&a, &b, &self.q, &r, &p0),
            _ => solve_care(&a, &b, &self.q, &r),
        };
        match solved {
            Ok(p) => {
                let k = b.transpose() * p / self.params.r;
                if crate::linalg::all_finite(&k) {
                    self.p = Some(p);
                    self.k = k;
                } else {
                    self.state.fallback();
                }
            }
            Err(_) => self.state.fallback(),
        }
    }
}

impl Controller for Sdre {
    fn update(&mut self, t: f64, meas: &Measurement, reference: &dyn Reference) -> f64 {
        let Some(alpha_c) = self.state.admit(t, meas, reference) else { return self.state.last_u };
        let x = meas.to_vector();
        self.update_gain(meas.alpha);
        let (xs, us) = self.trim(alpha_c);
        let raw = us - self.k.dot(&(x - xs).transpose());
        self.state.apply(Some(raw), self.params.u_limit)
    }

    fn reset(&mut self) {
        self.p = None;
        self.k = RowVector3::zeros();
        self.state = CommandState::default();
    }

    fn telemetry(&self) -> Telemetry {
        Telemetry { gain: Some(self.k), ..self.state.telemetry() }
    }

    fn schedule(&mut self, air: &AirData) {
        let Some(af) = self.state.rescheduled(&mut self.memo, &self.airframe, air) else { return };
        self.airframe = af;
        let Some(c) = air.clamped() else { return };
        if let Some(g) = &self.schedule.q {
            let [a, b, d] = g.at(c.mach, c.altitude);
            if [a, b, d].iter().all(|v| v.is_finite() && *v > 0.0) {
                self.params.q = [a, b, d];
                self.q = Matrix3::from_diagonal(&Vector3::new(a, b, d));
            }
        }
        if let Some(g) = &self.schedule.r {
            let [r, ..] = g.at(c.mach, c.altitude);
            if r.is_finite() && r > 0.0 {
                self.params.r = r;
            }
        }
    }
}

/// State layout of SDRE: every entry auxiliary (the gain is recomputed from the measured
/// state every period; see [`crate::control::state`]).
const SDRE_LAYOUT: [StateEntry; 13] = [
    auxiliary("u_prev", "deg"),
    auxiliary("k[alpha]", "deg/deg"),
    auxiliary("k[q]", "deg/(deg/s)"),
    auxiliary("k[delta]", "deg/deg"),
    auxiliary("p[0,0]", ""),
    auxiliary("p[0,1]", ""),
    auxiliary("p[0,2]", ""),
    auxiliary("p[1,0]", ""),
    auxiliary("p[1,1]", ""),
    auxiliary("p[1,2]", ""),
    auxiliary("p[2,0]", ""),
    auxiliary("p[2,1]", ""),
    auxiliary("p[2,2]", ""),
];

impl InternalState for Sdre {
    fn state_layout(&self) -> &'static [StateEntry] {
        &SDRE_LAYOUT
    }

    fn export_state(&self) -> Option<StateVector> {
        let p = self.p?;
        let mut s = StateVector::default();
        s.push(self.state.last_u);
        s.extend(self.k.as_slice());
        for i in 0..3 {
            s.extend(p.row(i).transpose().as_slice());
        }
        Some(s)
    }

    fn import_state(&mut self, state: &[f64]) -> Result<(), StateError> {
        check(state, SDRE_LAYOUT.len())?;
        let get = |i: usize| state.get(i).copied().unwrap_or(0.0);
        self.state.last_u = get(0);
        self.k = RowVector3::new(get(1), get(2), get(3));
        self.p = Some(Matrix3::from_fn(|i, j| get(4 + 3 * i + j)));
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn trim_is_an_equilibrium_of_the_nominal_model() {
        let c = Sdre::new(Airframe::default(), SdreParams::default()).unwrap();
        for alpha in [-10.0, 0.0, 15.0] {
            let (x, u) = c.trim(alpha);
            assert!(Airframe::default().derivative(&x, u).norm() < 1e-9);
        }
    }

    #[test]
    fn non_finite_measurement_holds_command() {
        let mut c = Sdre::new(Airframe::default(), SdreParams::default()).unwrap();
        let r = |_t: f64| 5.0;
        let u0 = c.update(0.0, &Measurement::default(), &r);
        let u1 = c.update(0.01, &Measurement { alpha: f64::INFINITY, q: 0.0, delta: 0.0 }, &r);
        assert_eq!(u0.to_bits(), u1.to_bits());
        let u2 = c.update(0.02, &Measurement { alpha: 1e300, q: 0.0, delta: 0.0 }, &r);
        assert!(u2.is_finite() && u2.abs() <= 20.0);
    }
}
