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
//! Scheduling ([`crate::schedule`]): told a flight condition, PFC re-evaluates its airframe
//! model (and the NDO's) there when the condition moved, and with a rise-time table over
//! Mach ([`Pfc::set_rise_time_schedule`]) its `T_r` (and `β^h`) at the told Mach.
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
use crate::schedule::{AirData, MachTable, Memo};
use crate::{Matrix3, RowVector3, Vector3};
use nalgebra::SMatrix;

/// Most coincidence points a PFC accepts.
pub const MAX_COINCIDENCE_POINTS: usize = 8;
/// Largest coincidence point (in control periods), which bounds the work per step.
pub const MAX_HORIZON: u16 = 200;

/// A strictly increasing set of coincidence points `H = {h_1 < h_2 < ...}`, each in
/// `1..=MAX_HORIZON` control periods. The paper: `{7, 8}`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CoincidencePoints {
    points: [u16; MAX_COINCIDENCE_POINTS],
    len: usize,
}

impl CoincidencePoints {
    /// Validate and store the points.
    ///
    /// ```
    /// use rpfc_core::control::CoincidencePoints;
    /// assert!(CoincidencePoints::new(&[7, 8]).is_ok());
    /// assert!(CoincidencePoints::new(&[8, 7]).is_err());
    /// ```
    pub fn new(points: &[u16]) -> Result<Self, ParamError> {
        let field = "pfc.coincidence";
        if points.is_empty() || points.len() > MAX_COINCIDENCE_POINTS {
            return Err(ParamError {
                field,
                value: points.len() as f64,
                expected: "between 1 and 8 coincidence points",
            });
        }
        let mut out = [0u16; MAX_COINCIDENCE_POINTS];
        let mut last = 0u16;
        for (slot, &h) in out.iter_mut().zip(points) {
            if !(1..=MAX_HORIZON).contains(&h) {
                return Err(ParamError { field, value: h as f64, expected: "points in 1..=200 control periods" });
            }
            if h <= last {
                return Err(ParamError { field, value: h as f64, expected: "strictly increasing points" });
            }
            *slot = h;
            last = h;
        }
        Ok(Self { points: out, len: points.len() })
    }

    /// The points.
    pub fn as_slice(&self) -> &[u16] {
        self.points.get(..self.len).unwrap_or(&[])
    }

    /// The largest point.
    pub fn max(&self) -> u16 {
        self.as_slice().last().copied().unwrap_or(1)
    }
}

impl Default for CoincidencePoints {
    fn default() -> Self {
        let mut points = [0u16; MAX_COINCIDENCE_POINTS];
        points[0] = 7;
        points[1] = 8;
        Self { points, len: 2 }
    }
}

/// Which base functions span the command over the horizon (eq 9).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum BaseFunctions {
    /// `f_1 = 1` (N_b = 1; the paper's choice).
    #[default]
    Step,
    /// `f_1 = 1, f_2 = i` (N_b = 2).
    Ramp,
    /// `f_1 = 1, f_2 = i, f_3 = i^2` (N_b = 3).
    Parabola,
}

impl BaseFunctions {
    /// From the count N_b (1 to 3).
    pub fn from_count(n: u32) -> Result<Self, ParamError> {
        match n {
            1 => Ok(Self::Step),
            2 => Ok(Self::Ramp),
            3 => Ok(Self::Parabola),
            _ => Err(ParamError { field: "pfc.base_functions", value: n as f64, expected: "1, 2 or 3" }),
        }
    }

    /// N_b.
    pub fn count(self) -> usize {
        match self {
            Self::Step => 1,
            Self::Ramp => 2,
            Self::Parabola => 3,
        }
    }
}

/// PFC parameters. Defaults are the paper's.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PfcParams {
    /// Control period `Ts` (s). The paper: 0.01.
    pub ts: f64,
    /// Settling time of the reference trajectory `T_r` (s); `β = e^{-Ts/T_r}`. The paper: 0.2.
    pub rise_time: f64,
    /// Coincidence points (control periods). The paper: {7, 8}.
    pub coincidence: CoincidencePoints,
    /// Base functions. The paper: the step.
    pub base_functions: BaseFunctions,
    /// Soft limit of the command `|u| <= u_limit` (deg). The paper: 20.
    pub u_limit: f64,
}

impl Default for PfcParams {
    fn default() -> Self {
        Self {
            ts: 0.01,
            rise_time: 0.2,
            coincidence: CoincidencePoints::default(),
            base_functions: BaseFunctions::Step,
            u_limit: 20.0,
        }
    }
}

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
    /// `T_r` over Mach, applied when scheduled.
    rise_time_schedule: Option<MachTable>,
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
        let beta_powers = beta_powers(ts, tr, &params.coincidence);
        Ok(Self {
            airframe,
            params,
            ndo,
            beta_powers,
            state: CommandState::default(),
            memo: Memo::default(),
            rise_time_schedule: None,
        })
    }

    /// Schedule the rise time `T_r` over Mach: from the next [`schedule`](Controller::schedule)
    /// on, `T_r` is `table.at(mach)` of the told Mach (`None`: `T_r` stays
    /// [`PfcParams::rise_time`]). The current `T_r` is unchanged until then: build the
    /// controller with `rise_time = table.at(design Mach)` for a consistent start.
    pub fn set_rise_time_schedule(&mut self, table: Option<MachTable>) {
        self.rise_time_schedule = table;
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
            if let Some(&h) = points.get(next) {
                if h as usize == i {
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
        let Some(yc0) = self.state.admit(t, meas, reference) else { return self.state.last_u };
        let x = meas.to_vector();
        let a = self.airframe.sdc_a(x.x);
        let d = match self.ndo.as_mut() {
            // the SDC factorization is exact: f(x) = A(x) x
            // the NDO spans the time since its last valid sample; the command held over it
            // is the last one (a bad sample holds it)
            Some(ndo) => ndo.update_at(t, &x, &(a * x), self.state.last_u),
            None => Vector3::zeros(),
        };
        let raw = self.optimal(t, &x, &a, &d, yc0, reference);
        self.state.apply(raw, self.params.u_limit)
    }

    fn reset(&mut self) {
        if let Some(ndo) = self.ndo.as_mut() {
            ndo.reset();
        }
        self.state = CommandState::default();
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
        if let Some(table) = &self.rise_time_schedule {
            let tr = table.at(af.params().mach);
            if tr.is_finite() && tr > 0.0 {
                self.params.rise_time = tr;
                self.beta_powers = beta_powers(self.params.ts, tr, &self.params.coincidence);
            }
        }
    }
}

/// State layout of plain PFC.
const PFC_LAYOUT: [StateEntry; 1] = [auxiliary("u_prev", "deg")];

/// State layout of PFC + NDO.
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

impl InternalState for Pfc {
    fn state_layout(&self) -> &'static [StateEntry] {
        if self.ndo.is_some() {
            &PFC_NDO_LAYOUT
        } else {
            &PFC_LAYOUT
        }
    }

    fn export_state(&self) -> Option<StateVector> {
        let mut s = StateVector::default();
        s.push(self.state.last_u);
        if let Some(ndo) = &self.ndo {
            s.extend(&ndo.export_state()?);
        }
        Some(s)
    }

    fn import_state(&mut self, state: &[f64]) -> Result<(), StateError> {
        check(state, self.state_layout().len())?;
        let (u, rest) = state.split_first().ok_or(StateError::Length { expected: 1, found: 0 })?;
        if let Some(ndo) = self.ndo.as_mut() {
            let memory: &[f64; 9] =
                rest.try_into().map_err(|_| StateError::Length { expected: 10, found: state.len() })?;
            ndo.import_state(memory);
        }
        self.state.last_u = *u;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Brute-force reference for the prediction: simulate the discrete model step by step.
    #[test]
    fn prediction_matches_explicit_simulation() {
        let af = Airframe::default();
        let params = PfcParams { coincidence: CoincidencePoints::new(&[3, 7, 8]).unwrap(), ..PfcParams::default() };
        let mut pfc = Pfc::new(af, params, None).unwrap();
        let x = Vector3::new(3.0, -2.0, 1.0);
        let d = Vector3::new(0.1, 20.0, 0.5);
        let reference = |_t: f64| 5.0;
        let u = pfc.optimal(0.0, &x, &af.sdc_a(x[0]), &d, reference(0.0), &reference).unwrap();
        // J(u) by explicit simulation; u must be its minimizer (dJ/du = 0)
        let z = zoh(&af.sdc_a(x[0]), 0.01).unwrap();
        let hv = z.h(&af.sdc_b());
        let beta = libm::exp(-0.01 / 0.2);
        let cost = |u: f64| {
            let mut xm = x;
            let mut j = 0.0;
            for i in 1..=8 {
                xm = z.g * xm + hv * u + z.n * d;
                if [3, 7, 8].contains(&i) {
                    let yr = 5.0 - libm::pow(beta, i as f64) * (5.0 - x[0]);
                    j += (xm[0] - yr) * (xm[0] - yr);
                }
            }
            j
        };
        let eps = 1e-4;
        let grad = (cost(u + eps) - cost(u - eps)) / (2.0 * eps);
        assert!(grad.abs() < 1e-6, "dJ/du = {grad} at u = {u}");
        assert!(cost(u) <= cost(u + 0.01) && cost(u) <= cost(u - 0.01));
    }

    /// With ramp and parabola bases, u equals μ_1 of the least-squares fit computed by
    /// explicit simulation of each base function's response.
    #[test]
    fn multi_basis_matches_explicit_least_squares() {
        let af = Airframe::default();
        let pts = [3u16, 5, 7, 8];
        for bf in [BaseFunctions::Ramp, BaseFunctions::Parabola] {
            let params = PfcParams {
                coincidence: CoincidencePoints::new(&pts).unwrap(),
                base_functions: bf,
                ..PfcParams::default()
            };
            let mut pfc = Pfc::new(af, params, None).unwrap();
            let x = Vector3::new(2.0, 1.0, -0.5);
            let d = Vector3::new(0.05, 10.0, -0.3);
            let reference = |t: f64| 4.0 + 20.0 * t;
            let u = pfc.optimal(0.0, &x, &af.sdc_a(x[0]), &d, reference(0.0), &reference).unwrap();
            let z = zoh(&af.sdc_a(x[0]), 0.01).unwrap();
            let hv = z.h(&af.sdc_b());
            let beta = libm::exp(-0.01 / 0.2);
            let nb = bf.count();
            // response at each point to x, d and each base function
            let sim = |mu: [f64; 3], with_free: bool| -> std::vec::Vec<f64> {
                let mut xm = if with_free { x } else { Vector3::zeros() };
                let mut out = std::vec::Vec::new();
                for i in 0..8 {
                    let fi = i as f64;
                    let ui = mu[0] + mu[1] * fi + mu[2] * fi * fi;
                    xm = z.g * xm + hv * ui + if with_free { z.n * d } else { Vector3::zeros() };
                    if pts.contains(&((i + 1) as u16)) {
                        out.push(xm[0]);
                    }
                }
                out
            };
            extern crate std;
            let free = sim([0.0; 3], true);
            let mut theta = [[0.0; 4]; 3];
            for l in 0..nb {
                let mut e = [0.0; 3];
                e[l] = 1.0;
                let r = sim(e, false);
                for (k, v) in r.iter().enumerate() {
                    theta[l][k] = *v;
                }
            }
            let target: std::vec::Vec<f64> = pts
                .iter()
                .map(|&h| {
                    let yc = reference(h as f64 * 0.01);
                    yc - libm::pow(beta, h as f64) * (reference(0.0) - x[0])
                })
                .collect();
            let mut nm = nalgebra::Matrix3::<f64>::identity();
            let mut rhs = Vector3::zeros();
            for a in 0..nb {
                rhs[a] = (0..4).map(|k| theta[a][k] * (target[k] - free[k])).sum();
                for b in 0..nb {
                    nm[(a, b)] = (0..4).map(|k| theta[a][k] * theta[b][k]).sum();
                }
            }
            let mu = nm.try_inverse().unwrap() * rhs;
            assert!((u - mu[0]).abs() < 1e-9 * (1.0 + mu[0].abs()), "{bf:?}: u {u} vs {}", mu[0]);
        }
    }

    #[test]
    fn non_finite_measurement_holds_last_command() {
        let mut pfc = Pfc::new(Airframe::default(), PfcParams::default(), Some(NdoParams::default())).unwrap();
        let r = |_t: f64| 10.0;
        let u0 = pfc.update(0.0, &Measurement::default(), &r);
        let u1 = pfc.update(0.01, &Measurement { alpha: f64::NAN, q: 0.0, delta: 0.0 }, &r);
        assert_eq!(u0.to_bits(), u1.to_bits());
        assert_eq!(pfc.telemetry().bad_measurements, 1);
        let u2 = pfc.update(0.02, &Measurement { alpha: 1e300, q: -1e300, delta: f64::INFINITY }, &r);
        assert!(u2.is_finite() && u2.abs() <= 20.0);
        assert_eq!(pfc.telemetry().timing_faults, 0);
    }

    /// A bad sample holds the command and the NDO spans the gap: at the next valid
    /// sample the estimate is the hand formula over two periods,
    /// `d_s = (x(4) - x(2)) / 2Ts - (f(x(2)) + f(x(4))) / 2 - g u(2)`,
    /// `d_hat(4) = e^{-2 L Ts} d_hat(2) + (1 - e^{-2 L Ts}) d_s`.
    #[test]
    fn the_ndo_spans_a_dropped_sample() {
        let af = Airframe::default();
        let mut pfc = Pfc::new(af, PfcParams::default(), Some(NdoParams::default())).unwrap();
        let r = |_t: f64| 10.0;
        let x = |k: usize| Vector3::new(0.3 * k as f64, 1.0 - 0.1 * k as f64, 0.05 * (k * k) as f64);
        let mut us = [0.0_f64; 5];
        let mut d2 = Vector3::zeros();
        for k in 0..5usize {
            let t = k as f64 * 0.01;
            if k == 3 {
                let held = pfc.update(t, &Measurement { alpha: f64::NAN, ..Measurement::from_vector(&x(k)) }, &r);
                assert_eq!(held.to_bits(), us[2].to_bits());
                continue;
            }
            us[k] = pfc.update(t, &Measurement::from_vector(&x(k)), &r);
            if k == 2 {
                d2 = pfc.telemetry().d_hat.unwrap();
            }
        }
        let ds = (x(4) - x(2)) / 0.02 - (af.f(&x(2)) + af.f(&x(4))) * 0.5 - af.g() * us[2];
        let l = NdoParams::default().gains;
        let want = Vector3::from_fn(|i, _| {
            let a = libm::exp(-l[i] * 0.02);
            a * d2[i] + (1.0 - a) * ds[i]
        });
        let got = pfc.telemetry().d_hat.unwrap();
        assert!((got - want).norm() < 1e-9 * (1.0 + want.norm()), "{got} vs {want}");
        let tel = pfc.telemetry();
        assert_eq!((tel.bad_measurements, tel.timing_faults), (1, 0));
        // a late call (half a period off) is counted, the command still finite
        let u = pfc.update(0.055, &Measurement::from_vector(&x(5)), &r);
        assert!(u.is_finite());
        assert_eq!(pfc.telemetry().timing_faults, 1);
        // plain PFC keeps no time
        let mut plain = Pfc::new(af, PfcParams::default(), None).unwrap();
        plain.update(0.0, &Measurement::default(), &r);
        plain.update(0.0, &Measurement::default(), &r);
        assert_eq!(plain.telemetry().timing_faults, 0);
    }

    #[test]
    fn more_base_functions_than_points_rejected() {
        let params = PfcParams {
            coincidence: CoincidencePoints::new(&[8]).unwrap(),
            base_functions: BaseFunctions::Ramp,
            ..PfcParams::default()
        };
        assert!(Pfc::new(Airframe::default(), params, None).is_err());
    }

    #[test]
    fn ramp_and_parabola_run() {
        for bf in [BaseFunctions::Ramp, BaseFunctions::Parabola] {
            let params = PfcParams {
                coincidence: CoincidencePoints::new(&[4, 7, 8]).unwrap(),
                base_functions: bf,
                ..PfcParams::default()
            };
            let mut pfc = Pfc::new(Airframe::default(), params, None).unwrap();
            let u = pfc.update(0.0, &Measurement::default(), &|_t: f64| 5.0);
            assert!(u.is_finite() && u.abs() <= 20.0);
        }
    }
}
