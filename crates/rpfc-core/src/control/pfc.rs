//! Predictive functional control (PFC), paper eqs (9)-(21), with or without the NDO
//! disturbance estimate (PFC + NDO, the paper's robust PFC).
//!
//! Every control period `k`, at the measured state `x(k)`:
//! 1. Evaluate the SDC matrices `A(x)`, `B`, `C` (eq 5) and discretize them with a
//!    zero-order hold (eq 8): `G`, `H = N B`, `N`.
//! 2. Re-align the internal model to the measurement, `x_m(k) = x(k)` (PAPER-NOTES: an
//!    independent parallel model is unstable because the airframe is), so the error
//!    correction `y(k) - y_m(k)` of eqs (12)-(13) is zero.
//! 3. The command over the horizon is a combination of base functions (eq 9),
//!    `u(k+i) = Σ_l μ_l f_l(i)`, with `f_1 = 1` (step), `f_2 = i` (ramp), `f_3 = i^2`
//!    (parabola); the paper uses the step alone.
//! 4. Predicted output at each coincidence point `h` (eq 11, with eq 16 corrected as in
//!    PAPER-NOTES): `y_m(k+h) = C G^h x + μ·θ(h) + η(h) d`, with
//!    `θ_l(h) = Σ_{j<h} C G^{h-1-j} H f_l(j)` and `η(h) = Σ_{j<h} C G^{h-1-j} N`.
//!    `d` is the NDO estimate for PFC + NDO, zero for plain PFC (eq 10: held constant).
//! 5. Reference trajectory (eq 14): `y_r(k+h) = y_c(k+h) - β^h (y_c(k) - y(k))`,
//!    `β = e^{-Ts/T_r}`, with `y_c(k+h)` the reference at the future instant (it is known
//!    in advance).
//! 6. Minimize `J = Σ_h [M(h) + μ θ(h)]^2` (eq 15): `μ = -M Θ' (Θ Θ')^{-1}` (eq 20), and
//!    apply `u(k) = μ F`, `F = [f_l(0)]` (eq 21), clipped to the soft limit.
//!
//! # A known delay (beyond the paper: [`PfcParams::model_delay`])
//! A flight computer whose command reaches the plant `D = m Ts + θ` late (`0 <= θ < Ts`,
//! `D <= MAX_DELAY_PERIODS Ts`): the plant's input at `t` is `u(j)` for the latest
//! `t_j <= t - D`. The command `u(k)` computed now first acts at `t_k + D`, and everything
//! the plant receives before then is already issued: `u(k-m-1)` over `[t_k, t_k + θ)`,
//! then `u(k-m+i)` over a period each (`i = 0 .. m-1`). PFC keeps those commands (a
//! fixed ring of [`MAX_DELAY_PERIODS`] + 1, no heap) and, in the form of a Smith predictor:
//! 1. propagates its model from the measured `x(k)` over them to `x̂(t_k + D)` (exact
//!    zero-order-hold pieces of lengths `θ`, `Ts`, ..., the SDC model re-evaluated at the
//!    start of each, the disturbance estimate held as in eq 10);
//! 2. solves the undelayed problem of steps 3-6 at `x̂(t_k + D)`, `A(x̂)`, with the
//!    coincidence instants `t_k + D + h Ts` and the reference trajectory from
//!    `y_c(t_k + D) - ŷ(t_k + D)`;
//! 3. gives the NDO the command the plant actually received over the last period,
//!    `(θ/Ts) u(k-m-2) + (1 - θ/Ts) u(k-m-1)` (its finite difference is the mean of `x'`
//!    over the period, so the mean of `g u` is `g` times that mean command).
//!
//! On a plant equal to the model with a pure delay `D = m Ts`, the loop's state is the
//! undelayed loop's shifted by `D` (for the reference advanced by `D`; a frozen reference
//! gives the classical Smith identity `y(t) = y_0(t - D)`): a unit test checks it. With
//! `model_delay = 0` the controller is the paper's, bit for bit. A delay on every
//! measurement channel (`τ_s`) acts on the loop as an input delay: design with
//! `model_delay = D + τ_s`. On a bad sample the held command enters the delay line (it is
//! issued again); across such a gap the NDO uses the last period's applied command.
//!
//! Scheduling ([`crate::schedule`]): told a flight condition, PFC re-evaluates its airframe
//! model (and the NDO's) there when the condition moved, and with a schedule
//! ([`Pfc::set_schedule`]: `T_r` and the NDO's gains over Mach x altitude, or the older
//! [`Pfc::set_rise_time_schedule`] over Mach) re-designs `T_r` (and `β^h`) and the NDO's
//! gains (and its decays) at the told condition: a bounded, allocation-free computation.
//!
//! Robustness of the implementation: a singular `Θ Θ'` (possible with more base functions
//! than informative coincidence points) falls back to the step basis alone; a failed
//! discretization, a non-finite measurement or a non-finite result holds the previous
//! command. Each such event is counted in the telemetry.
//!
//! Time: PFC re-aligns to each measurement and keeps no time itself. PFC + NDO holds its
//! command on a bad sample, and its NDO keeps the time of the last valid sample (it is
//! given `t` with each sample): across the gap it differences and filters over the true
//! elapsed time ([`Ndo::update_at`]); calls off the fixed rate are counted in
//! [`Telemetry::timing_faults`] (see [`crate::control`]).

use crate::airframe::Airframe;
use crate::control::state::{auxiliary, check, dynamic};
use crate::control::{
    CommandState, Controller, InternalState, Measurement, Reference, StateEntry, StateError, StateVector, Telemetry,
};
use crate::error::{positive, ParamError};
use crate::linalg::{solve, zoh};
use crate::math::exp;
use crate::observer::{Ndo, NdoParams};
use crate::schedule::{AirData, Grid, MachTable, Memo};
use crate::{Matrix3, RowVector3, Vector3};
use nalgebra::SMatrix;

mod delay;
mod params;

pub use delay::MAX_DELAY_PERIODS;
use delay::{Delay, PAST};
pub use params::{BaseFunctions, CoincidencePoints, PfcParams, MAX_COINCIDENCE_POINTS, MAX_HORIZON};

/// The PFC controller; with an [`Ndo`] it is the paper's robust PFC + NDO.
///
/// ```
/// use rpfc_core::{Airframe, Controller, Measurement};
/// use rpfc_core::control::{Pfc, PfcParams};
/// use rpfc_core::observer::NdoParams;
/// let mut c = Pfc::new(Airframe::default(), PfcParams::default(), Some(NdoParams::default())).unwrap();
/// let u = c.update(0.0, &Measurement::default(), &|_t: f64| 15.0);
/// assert!(u.is_finite() && u.abs() <= 20.0);
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pfc {
    airframe: Airframe,
    params: PfcParams,
    ndo: Option<Ndo>,
    /// `β^h` for each coincidence point.
    beta_powers: [f64; MAX_COINCIDENCE_POINTS],
    state: CommandState,
    /// The last told condition.
    memo: Memo,
    /// `T_r` and the NDO's gains over the flight condition, applied when scheduled.
    schedule: PfcSchedule,
    /// The known delay of [`PfcParams::model_delay`].
    delay: Delay,
    /// The commands issued before `u(k-1)`: `past[i] = u(k-2-i)` (0 before the run).
    past: [f64; PAST],
}

/// PFC's (and its NDO's) parameters over the flight condition ([`Pfc::set_schedule`]).
/// `None`: the parameter stays fixed.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PfcSchedule {
    /// `T_r` (s), 1 number per point.
    pub rise_time: Option<Grid>,
    /// The NDO's gains `[l_alpha, l_q, l_delta]` (1/s), 3 numbers per point (PFC + NDO
    /// only).
    pub ndo_gains: Option<Grid>,
}

/// `β^h` for each coincidence point, `β = e^{-Ts/T_r}`.
fn beta_powers(ts: f64, rise_time: f64, coincidence: &CoincidencePoints) -> [f64; MAX_COINCIDENCE_POINTS] {
    let beta = exp(-ts / rise_time);
    let mut out = [0.0; MAX_COINCIDENCE_POINTS];
    for (bp, &h) in out.iter_mut().zip(coincidence.as_slice()) {
        *bp = crate::math::pow(beta, h as f64);
    }
    out
}

impl Pfc {
    /// A PFC; with `ndo = Some(..)` the robust PFC + NDO.
    pub fn new(airframe: Airframe, params: PfcParams, ndo: Option<NdoParams>) -> Result<Self, ParamError> {
        let ts = positive("control_period", params.ts)?;
        let tr = positive("pfc.rise_time", params.rise_time)?;
        positive("servo.command_limit", params.u_limit)?;
        if params.coincidence.as_slice().len() < params.base_functions.count() {
            return Err(ParamError {
                field: "pfc.base_functions",
                value: params.base_functions.count() as f64,
                expected: "no more base functions than coincidence points",
            });
        }
        let ndo = match ndo {
            Some(p) => Some(Ndo::new(airframe, NdoParams { ts, ..p })?),
            None => None,
        };
        let delay = Delay::new(params.model_delay, ts)?;
        let beta_powers = beta_powers(ts, tr, &params.coincidence);
        Ok(Self {
            airframe,
            params,
            ndo,
            beta_powers,
            state: CommandState::default(),
            memo: Memo::default(),
            schedule: PfcSchedule::default(),
            delay,
            past: [0.0; PAST],
        })
    }

    /// The command issued `j >= 1` periods ago, `u(k-j)` (the command before the run, 0,
    /// beyond the memory).
    fn issued(&self, j: usize) -> f64 {
        match j {
            0 | 1 => self.state.last_u,
            j => self.past.get(j - 2).copied().unwrap_or(0.0),
        }
    }

    /// The mean command the plant received over the last period `[t_{k-1}, t_k]`, with the
    /// known delay `m Ts + θ`: `u(k-m-2)` for `θ`, then `u(k-m-1)`. Without a delay,
    /// `u(k-1)` itself.
    fn applied_last_period(&self) -> f64 {
        let (m, frac) = (self.delay.whole, self.delay.frac);
        if frac == 0.0 {
            self.issued(m + 1)
        } else {
            let w = frac / self.params.ts;
            w * self.issued(m + 2) + (1.0 - w) * self.issued(m + 1)
        }
    }

    /// The model state at `t + model_delay` from the measured `x` (with `A(x) = a`) over the
    /// commands already issued but not yet applied (`u(k-m-1)` for `θ`, then `u(k-m) ..
    /// u(k-1)` for a period each), the disturbance `d` held, the SDC model re-evaluated at
    /// the start of each piece; and `A` there. `None` on a failed discretization.
    fn predicted(&self, x: &Vector3, a: &Matrix3, d: &Vector3) -> Option<(Vector3, Matrix3)> {
        let b = self.airframe.sdc_b();
        let step = |x: &Vector3, a: &Matrix3, u: f64, dt: f64| -> Option<Vector3> {
            let z = zoh(a, dt)?;
            Some(z.g * x + z.n * (b * u + d))
        };
        let (m, frac) = (self.delay.whole, self.delay.frac);
        let (mut xp, mut ap) = (*x, *a);
        if frac > 0.0 {
            xp = step(&xp, &ap, self.issued(m + 1), frac)?;
            ap = self.airframe.sdc_a(xp.x);
        }
        for j in (1..=m).rev() {
            xp = step(&xp, &ap, self.issued(j), self.params.ts)?;
            ap = self.airframe.sdc_a(xp.x);
        }
        (crate::linalg::all_finite(&xp) && crate::linalg::all_finite(&ap)).then_some((xp, ap))
    }

    /// Remember the command of this period before it becomes `u(k-1)` of the next one
    /// (only with a delay: the paper's controller keeps no more than `u(k-1)`).
    fn remember_issued(&mut self) {
        if self.delay.is_zero() {
            return;
        }
        self.past.copy_within(0..PAST - 1, 1);
        if let Some(first) = self.past.first_mut() {
            *first = self.state.last_u;
        }
    }

    /// Schedule the rise time `T_r` over Mach: from the next [`schedule`](Controller::schedule)
    /// on, `T_r` is `table.at(mach)` of the told Mach (`None`: `T_r` stays
    /// [`PfcParams::rise_time`]). The current `T_r` is unchanged until then: build the
    /// controller with `rise_time = table.at(design Mach)` for a consistent start.
    pub fn set_rise_time_schedule(&mut self, table: Option<MachTable>) {
        self.schedule.rise_time = table.as_ref().map(Grid::from_mach_table);
    }

    /// Schedule `T_r` and the NDO's gains over the flight condition: from the next
    /// [`schedule`](Controller::schedule) on, each scheduled parameter is its grid's value
    /// at the told (clamped) Mach and altitude. The current design is unchanged until
    /// then: build the controller with the grids' values at the design condition for a
    /// consistent start. Errors: a grid of the wrong width (1 for `rise_time`, 3 for
    /// `ndo_gains`), or NDO gains for a PFC without NDO.
    pub fn set_schedule(&mut self, schedule: PfcSchedule) -> Result<(), ParamError> {
        let rise_time = Grid::checked_width("pfc.rise_time", schedule.rise_time, 1)?;
        let ndo_gains = Grid::checked_width("ndo.gains", schedule.ndo_gains, 3)?;
        if ndo_gains.is_some() && self.ndo.is_none() {
            return Err(ParamError {
                field: "ndo.gains",
                value: 3.0,
                expected: "a schedule of PFC + NDO (this PFC has no NDO)",
            });
        }
        self.schedule = PfcSchedule { rise_time, ndo_gains };
        // the next told condition applies it, even the same as the last one
        self.memo.clear();
        Ok(())
    }

    /// The schedule ([`set_schedule`](Self::set_schedule)).
    pub fn schedule_tables(&self) -> &PfcSchedule {
        &self.schedule
    }

    /// The airframe model the controller currently uses (the scheduled one).
    pub fn airframe(&self) -> &Airframe {
        &self.airframe
    }

    /// The parameters.
    pub fn params(&self) -> &PfcParams {
        &self.params
    }

    /// `true` for PFC + NDO.
    pub fn has_ndo(&self) -> bool {
        self.ndo.is_some()
    }

    /// The unclipped optimal command, or `None` on a numerical failure.
    fn optimal(
        &mut self,
        t: f64,
        x: &Vector3,
        a: &Matrix3,
        d: &Vector3,
        yc0: f64,
        reference: &dyn Reference,
    ) -> Option<f64> {
        let ts = self.params.ts;
        let b = self.airframe.sdc_b();
        let c = self.airframe.sdc_c();
        let z = zoh(a, ts)?;
        let h_vec = z.h(&b);
        let nd = z.n * d;
        let nb = self.params.base_functions.count();

        // Walk r_i = C G^i for i = 0..=h_max, accumulating at each coincidence point h:
        //   free response r_h x, disturbance response η(h) d = Σ_{i<h} r_i N d, and
        //   θ_l(h) = Σ_{j<h} w_{h-1-j} f_l(j), w_i = r_i H, from the running sums
        //   S_p = Σ_{i<h} i^p w_i (p = 0, 1, 2): with m = h - 1,
        //   θ_1 = S0, θ_2 = Σ (m - i) w_i = m S0 - S1, θ_3 = Σ (m - i)^2 w_i = m² S0 - 2 m S1 + S2.
        let mut r: RowVector3 = c;
        let mut eta_d = 0.0;
        let (mut s0, mut s1, mut s2) = (0.0, 0.0, 0.0);
        let y = x.x;
        let mut normal = SMatrix::<f64, 3, 3>::zeros();
        let mut rhs = Vector3::zeros();
        let points = self.params.coincidence.as_slice();
        let mut next = 0usize;
        let h_max = self.params.coincidence.max() as usize;
        for i in 0..=h_max {
            if let Some(&h) = points.get(next)
                && h as usize == i
            {
                let beta_h = self.beta_powers.get(next).copied().unwrap_or(0.0);
                next += 1;
                let m = i as f64 - 1.0;
                let theta = Vector3::new(
                    s0,
                    if nb >= 2 { m * s0 - s1 } else { 0.0 },
                    if nb >= 3 { m * m * s0 - 2.0 * m * s1 + s2 } else { 0.0 },
                );
                let yc = reference.value(t + h as f64 * ts);
                // M(h) of eq (15), with y - y_m = 0 (model re-aligned)
                let mh = r.dot(&x.transpose()) + eta_d - yc + beta_h * (yc0 - y);
                normal += theta * theta.transpose();
                rhs -= theta * mh;
            }
            if i == h_max {
                break;
            }
            let w = r.dot(&h_vec.transpose());
            let fi = i as f64;
            s0 += w;
            s1 += fi * w;
            s2 += fi * fi * w;
            eta_d += r.dot(&nd.transpose());
            r *= z.g;
        }
        // pad the unused base functions so the normal matrix stays regular
        for k in nb..3 {
            if let Some(v) = normal.get_mut((k, k)) {
                *v = 1.0;
            }
        }
        let step_only = |normal: &SMatrix<f64, 3, 3>, rhs: &Vector3| {
            let s = normal.m11;
            (s > 0.0).then(|| Vector3::new(rhs.x / s, 0.0, 0.0))
        };
        if nb == 1 {
            // the paper's case: a scalar least-squares problem, mu = -Σ M θ / Σ θ²
            return step_only(&normal, &rhs).map(|mu| mu.x).filter(|u| u.is_finite());
        }
        let mu = match solve(&normal, &rhs) {
            Some(mu) => mu,
            None => {
                // fall back to the step alone
                self.state.fallback();
                step_only(&normal, &rhs)?
            }
        };
        // u(k) = μ F with F = [f_1(0), f_2(0), f_3(0)] = [1, 0, 0]
        let u = mu.x;
        if u.is_finite() {
            Some(u)
        } else {
            None
        }
    }
}

impl Controller for Pfc {
    fn update(&mut self, t: f64, meas: &Measurement, reference: &dyn Reference) -> f64 {
        let Some(yc0) = self.state.admit(t, meas, reference) else {
            // the held command is issued again: the delay line moves on
            let held = self.state.last_u;
            self.remember_issued();
            return held;
        };
        let x = meas.to_vector();
        let a = self.airframe.sdc_a(x.x);
        // the command the plant received over the last period (u(k-1) without a delay)
        let applied = self.applied_last_period();
        let d = match self.ndo.as_mut() {
            // the SDC factorization is exact: f(x) = A(x) x
            // the NDO spans the time since its last valid sample; the command held over it
            // is the last one (a bad sample holds it)
            Some(ndo) => ndo.update_at(t, &x, &(a * x), applied),
            None => Vector3::zeros(),
        };
        let raw = if self.delay.is_zero() {
            self.optimal(t, &x, &a, &d, yc0, reference)
        } else {
            // Smith-predictor form: the undelayed design at the state predicted at t + delay
            let t_pred = t + self.delay.seconds;
            let yc_pred = reference.value(t_pred);
            match self.predicted(&x, &a, &d) {
                Some((xp, ap)) if yc_pred.is_finite() => self.optimal(t_pred, &xp, &ap, &d, yc_pred, reference),
                _ => None,
            }
        };
        self.remember_issued();
        self.state.apply(raw, self.params.u_limit)
    }

    fn reset(&mut self) {
        if let Some(ndo) = self.ndo.as_mut() {
            ndo.reset();
        }
        self.state = CommandState::default();
        self.past = [0.0; PAST];
    }

    fn telemetry(&self) -> Telemetry {
        Telemetry {
            d_hat: self.ndo.as_ref().map(Ndo::estimate),
            timing_faults: self.ndo.as_ref().map_or(0, Ndo::timing_faults),
            ..self.state.telemetry()
        }
    }

    fn schedule(&mut self, air: &AirData) {
        let Some(af) = self.state.rescheduled(&mut self.memo, &self.airframe, air) else { return };
        self.airframe = af;
        if let Some(ndo) = self.ndo.as_mut() {
            ndo.set_airframe(af);
        }
        let Some(c) = air.clamped() else { return };
        if let Some(table) = &self.schedule.rise_time {
            let [tr, ..] = table.at(c.mach, c.altitude);
            if tr.is_finite() && tr > 0.0 {
                self.params.rise_time = tr;
                self.beta_powers = beta_powers(self.params.ts, tr, &self.params.coincidence);
            }
        }
        if let (Some(table), Some(ndo)) = (&self.schedule.ndo_gains, self.ndo.as_mut())
            && ndo.set_gains(table.at(c.mach, c.altitude)).is_err()
        {
            self.state.fallback();
        }
    }
}

/// State layout of plain PFC.
const PFC_LAYOUT: [StateEntry; 1] = [auxiliary("u_prev", "deg")];

/// State layout of PFC + NDO (the paper's ten entries).
const PFC_NDO_LAYOUT: [StateEntry; 10] = [
    dynamic("u_prev", "deg"),
    dynamic("ndo.x_prev[alpha]", "deg"),
    dynamic("ndo.x_prev[q]", "deg/s"),
    dynamic("ndo.x_prev[delta]", "deg"),
    dynamic("ndo.f_prev[1]", "deg/s"),
    dynamic("ndo.f_prev[2]", "deg/s^2"),
    dynamic("ndo.f_prev[3]", "deg/s"),
    dynamic("ndo.d_hat[1]", "deg/s"),
    dynamic("ndo.d_hat[2]", "deg/s^2"),
    dynamic("ndo.d_hat[3]", "deg/s"),
];

/// The commands issued but not yet applied under a model delay, `u(k-2) .. u(k-9)`.
const PENDING_LAYOUT: [StateEntry; PAST] = [
    dynamic("u(k-2)", "deg"),
    dynamic("u(k-3)", "deg"),
    dynamic("u(k-4)", "deg"),
    dynamic("u(k-5)", "deg"),
    dynamic("u(k-6)", "deg"),
    dynamic("u(k-7)", "deg"),
    dynamic("u(k-8)", "deg"),
    dynamic("u(k-9)", "deg"),
];

/// `head` then `tail`, in a constant (`N` = `A + B`, checked at compile time).
// evaluated only in constants: an index out of range would be a compile error, never a panic
#[allow(clippy::indexing_slicing)]
const fn concat<const A: usize, const B: usize, const N: usize>(
    head: [StateEntry; A],
    tail: [StateEntry; B],
) -> [StateEntry; N] {
    assert!(A + B == N && A > 0);
    let mut out = [head[0]; N];
    let mut i = 0;
    while i < N {
        out[i] = if i < A { head[i] } else { tail[i - A] };
        i += 1;
    }
    out
}

/// State layout of plain PFC with a model delay (its first `1 + extra` entries): the held
/// command is then a dynamic state (the prediction reads it), then the pending commands.
static PFC_DELAYED_LAYOUT: [StateEntry; 1 + PAST] = concat([dynamic("u_prev", "deg")], PENDING_LAYOUT);

/// State layout of PFC + NDO with a model delay (its first `10 + extra` entries): the
/// paper's ten, then the pending commands.
static PFC_NDO_DELAYED_LAYOUT: [StateEntry; 10 + PAST] = concat(PFC_NDO_LAYOUT, PENDING_LAYOUT);

impl InternalState for Pfc {
    fn state_layout(&self) -> &'static [StateEntry] {
        let extra = self.delay.extra();
        match (self.ndo.is_some(), extra) {
            (true, 0) => &PFC_NDO_LAYOUT,
            (false, 0) => &PFC_LAYOUT,
            (true, n) => PFC_NDO_DELAYED_LAYOUT.get(..10 + n).unwrap_or(&PFC_NDO_DELAYED_LAYOUT),
            (false, n) => PFC_DELAYED_LAYOUT.get(..1 + n).unwrap_or(&PFC_DELAYED_LAYOUT),
        }
    }

    fn export_state(&self) -> Option<StateVector> {
        let mut s = StateVector::default();
        s.push(self.state.last_u);
        if let Some(ndo) = &self.ndo {
            s.extend(&ndo.export_state()?);
        }
        s.extend(self.past.get(..self.delay.extra())?);
        Some(s)
    }

    fn import_state(&mut self, state: &[f64]) -> Result<(), StateError> {
        let expected = self.state_layout().len();
        check(state, expected)?;
        let (u, rest) = state.split_first().ok_or(StateError::Length { expected, found: 0 })?;
        let rest = match self.ndo.as_mut() {
            Some(ndo) => {
                let (memory, rest) =
                    rest.split_at_checked(9).ok_or(StateError::Length { expected, found: state.len() })?;
                let memory: &[f64; 9] =
                    memory.try_into().map_err(|_| StateError::Length { expected, found: state.len() })?;
                ndo.import_state(memory);
                rest
            }
            None => rest,
        };
        for (slot, v) in self.past.iter_mut().zip(rest) {
            *slot = *v;
        }
        self.state.last_u = *u;
        Ok(())
    }
}

#[cfg(test)]
mod tests;
