//! The loop linearized at an operating point, broken at the plant input, in discrete
//! time at the control period `Ts`.
//!
//! # Plant
//! `x(k+1) = Φ(x(k), w(k))`: one control period of the truth plant with its input `w`
//! held, integrated exactly as the simulation integrates it (RK4 sub-steps of the
//! scenario's integration step, the servo's limits). Its Jacobians `A_p = ∂Φ/∂x`,
//! `B_p = ∂Φ/∂w` are taken numerically from that RK4 step, not from the continuous
//! Jacobian discretized by `rpfc_core::linalg::zoh`: the linear loop is then the exact
//! small-signal model of the loop that `rpfc run` and `--verify` fly (the two differ by
//! the RK4 error, about 1e-12 per period at 1 ms steps; a test checks they agree to
//! 1e-8), and it needs no hand-written Jacobian of the truth model (the cosine of
//! alpha, the `|alpha| alpha` terms, every uncertainty).
//!
//! # Controller
//! The real `update` of the controller, from its exported state
//! ([`rpfc_core::control::InternalState`]): `s(k+1) = F(s(k), x(k))`,
//! `u(k) = G(s(k), x(k))`, with the dynamic entries of `s` as the controller's states
//! (the auxiliary ones, which the command does not depend on, held at their values).
//! The measurement is the true state (noise-free).
//!
//! # Jacobians
//! Central differences, `∂f/∂v ≈ (f(v + h) - f(v - h)) / 2h` with
//! `h = STEP max(1, |v|)` in the variable's own unit, `STEP = 1e-5`: the step that
//! balances the truncation error `h^2 f''' / 6` against the rounding error
//! `ε |f| / h` is `(3 ε)^(1/3) ≈ 1e-5` times the scale over which `f` bends, and every
//! nonlinearity here bends over degrees (the aerodynamic polynomials, `cos(alpha)`),
//! while most variables enter linearly (no truncation error at all). Expected accuracy
//! about 1e-10 relative; checked against the hand derivation of the NDO and the closed
//! form of the ESO in the tests. At alpha = 0 the SDC coefficients contain `|alpha|`:
//! the central difference then gives the mean of the two one-sided slopes, which is also
//! the first-harmonic (describing-function) gain of a small sine about 0.
//!
//! # Loop
//! State `[x (3); s_d]`, input `w` (the plant input), output `-u` (negative feedback:
//! `feedback(L, 1)` closes `w = u`):
//! ```text
//! A = [[A_p, 0], [F_x, F_s]],   B = [B_p; 0],   C = -[G_x, G_s],   D = 0
//! ```
//! (`D = 0`: the command computed at `k` reaches the measurement at `k + 1`.)

use nalgebra::{DMatrix, DVector, RowDVector};
use rpfc_core::control::{InternalState, StateError, StateRole, StateVector};
use rpfc_core::{Controller, Matrix3, Measurement, Vector3};

use super::breaks::Assembled;
use super::hardware::{ContinuousModel, LinearHardware};
use super::sampled::Continuous;
use super::statespace::StateSpace;
use super::trim::{advance, OperatingPoint};
use crate::plant::Plant;
use crate::scenario::Scenario;

/// The relative step of the central differences (see the module documentation).
pub const STEP: f64 = 1e-5;

/// Why a loop could not be linearized.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum LinearizeError {
    /// The controller's state could not be exported or imported.
    #[error("controller state: {0}")]
    State(String),
    /// A Jacobian entry is not finite.
    #[error("the linearization is not finite")]
    NonFinite,
}

impl From<StateError> for LinearizeError {
    fn from(e: StateError) -> Self {
        Self::State(e.to_string())
    }
}

/// The step for a variable of value `v`.
pub fn step_for(v: f64) -> f64 {
    STEP * v.abs().max(1.0)
}

/// `∂Φ/∂x` and `∂Φ/∂w` of one control period of the truth plant at `(x, w)`.
pub fn plant_jacobian(scenario: &Scenario, plant: &Plant, x: &Vector3, w: f64) -> (Matrix3, Vector3) {
    let sub = scenario.substeps();
    let h = scenario.control_period / sub as f64;
    let phi = |x: &Vector3, w: f64| advance(plant, x, w, sub, h);
    let mut a = Matrix3::zeros();
    for j in 0..3 {
        let hj = step_for(x[j]);
        let mut xp = *x;
        let mut xm = *x;
        xp[j] += hj;
        xm[j] -= hj;
        let col = (phi(&xp, w) - phi(&xm, w)) / (xp[j] - xm[j]);
        a.set_column(j, &col);
    }
    let hw = step_for(w);
    let b = (phi(x, w + hw) - phi(x, w - hw)) / ((w + hw) - (w - hw));
    (a, b)
}

/// The controller linearized at the operating point: `s_d(k+1) = F_s s_d + F_x x`,
/// `u = G_s s_d + G_x x` (deviations), over its dynamic state entries.
#[derive(Debug, Clone, PartialEq)]
pub struct ControllerJacobian {
    /// Indices of the dynamic entries in the controller's state vector.
    pub indices: Vec<usize>,
    /// `F_s` (n x n).
    pub fs: DMatrix<f64>,
    /// `F_x` (n x 3).
    pub fx: DMatrix<f64>,
    /// `G_s` (1 x n).
    pub gs: RowDVector<f64>,
    /// `G_x` (1 x 3).
    pub gx: RowDVector<f64>,
    /// How far the operating point is from a fixed point: the largest change of the
    /// dynamic entries and of the command in one unperturbed update.
    pub residual: f64,
}

/// One update of the operating point's controller from the state `s` and the
/// measurement `x`: the next values of the entries `indices` and the command.
pub fn controller_step(
    op: &OperatingPoint,
    s: &StateVector,
    x: &Vector3,
    indices: &[usize],
) -> Result<(Vec<f64>, f64), LinearizeError> {
    let mut c = op.controller.clone();
    c.import_state(s.as_slice())?;
    let alpha_c = op.alpha_c;
    let u = c.update(op.t, &Measurement::from_vector(x), &move |_t: f64| alpha_c);
    let next = c.export_state().ok_or_else(|| LinearizeError::State("not exported after an update".into()))?;
    Ok((indices.iter().map(|&i| next.as_slice()[i]).collect(), u))
}

/// Linearize the operating point's controller (central differences of its `update`).
pub fn controller_jacobian(op: &OperatingPoint) -> Result<ControllerJacobian, LinearizeError> {
    let s0 = op.controller.export_state().ok_or_else(|| LinearizeError::State("no state to export".into()))?;
    let indices: Vec<usize> = op
        .controller
        .state_layout()
        .iter()
        .enumerate()
        .filter(|(_, e)| e.role == StateRole::Dynamic)
        .map(|(i, _)| i)
        .collect();
    let n = indices.len();
    let (next0, u0) = controller_step(op, &s0, &op.meas, &indices)?;
    let mut residual = (u0 - op.u).abs();
    for (k, &i) in indices.iter().enumerate() {
        residual = residual.max((next0[k] - s0.as_slice()[i]).abs());
    }
    let mut fs = DMatrix::zeros(n, n);
    let mut fx = DMatrix::zeros(n, 3);
    let mut gs = RowDVector::zeros(n);
    let mut gx = RowDVector::zeros(3);
    for (col, &i) in indices.iter().enumerate() {
        let v = s0.as_slice()[i];
        let h = step_for(v);
        let (mut sp, mut sm) = (s0, s0);
        sp.as_mut_slice()[i] = v + h;
        sm.as_mut_slice()[i] = v - h;
        let width = sp.as_slice()[i] - sm.as_slice()[i];
        let (np, up) = controller_step(op, &sp, &op.meas, &indices)?;
        let (nm, um) = controller_step(op, &sm, &op.meas, &indices)?;
        for r in 0..n {
            fs[(r, col)] = (np[r] - nm[r]) / width;
        }
        gs[col] = (up - um) / width;
    }
    for j in 0..3 {
        let h = step_for(op.meas[j]);
        let (mut xp, mut xm) = (op.meas, op.meas);
        xp[j] += h;
        xm[j] -= h;
        let width = xp[j] - xm[j];
        let (np, up) = controller_step(op, &s0, &xp, &indices)?;
        let (nm, um) = controller_step(op, &s0, &xm, &indices)?;
        for r in 0..n {
            fx[(r, j)] = (np[r] - nm[r]) / width;
        }
        gx[j] = (up - um) / width;
    }
    let all = fs.iter().chain(fx.iter()).chain(gs.iter()).chain(gx.iter());
    if !all.into_iter().all(|v| v.is_finite()) {
        return Err(LinearizeError::NonFinite);
    }
    Ok(ControllerJacobian { indices, fs, fx, gs, gx, residual })
}

/// A state of the linear loop: its name and unit.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct LoopState {
    /// `plant.alpha`, `controller.ndo.d_hat[2]`, ...
    pub name: String,
    /// Unit.
    pub unit: String,
}

/// The linearized loop `L(z)` at its break point.
#[derive(Debug, Clone, PartialEq)]
pub struct LinearLoop {
    /// `L`: at the plant input, input the plant input `w` (deg), output `-u` (deg); at a
    /// sensor, input the measurement the controller receives, output minus the sensor's.
    pub ss: StateSpace,
    /// The states, in order.
    pub states: Vec<LoopState>,
    /// The controller part.
    pub controller: ControllerJacobian,
}

/// Linearize the loop of `op` on `plant`, the paper's loop (no hardware) broken at the
/// plant input: the realization written since the first release (its bytes kept).
pub fn linearize(scenario: &Scenario, plant: &Plant, op: &OperatingPoint) -> Result<LinearLoop, LinearizeError> {
    let (ap, bp) = plant_jacobian(scenario, plant, &op.x, op.w);
    if !ap.iter().chain(bp.iter()).all(|v| v.is_finite()) {
        return Err(LinearizeError::NonFinite);
    }
    let cj = controller_jacobian(op)?;
    let ad = DMatrix::from_fn(3, 3, |i, j| ap[(i, j)]);
    let bd = DVector::from_fn(3, |i, _| bp[i]);
    paper_loop(&ad, &bd, cj, op, scenario.control_period)
}

/// The paper's loop ([`linearize`]) from the plant's period map `(ap, bp)` (3 x 3, 3:
/// [`plant_jacobian`]) and the controller's Jacobian `cj` at `op`, sampled at `dt` (s).
pub fn paper_loop(
    ap: &DMatrix<f64>,
    bp: &DVector<f64>,
    cj: ControllerJacobian,
    op: &OperatingPoint,
    dt: f64,
) -> Result<LinearLoop, LinearizeError> {
    let nd = cj.indices.len();
    let n = 3 + nd;
    let mut a = DMatrix::zeros(n, n);
    let mut b = DVector::zeros(n);
    let mut c = RowDVector::zeros(n);
    for i in 0..3 {
        for j in 0..3 {
            a[(i, j)] = ap[(i, j)];
        }
        b[i] = bp[i];
        c[i] = -cj.gx[i];
    }
    for r in 0..nd {
        for j in 0..3 {
            a[(3 + r, j)] = cj.fx[(r, j)];
        }
        for j in 0..nd {
            a[(3 + r, 3 + j)] = cj.fs[(r, j)];
        }
        c[3 + r] = -cj.gs[r];
    }
    let mut states: Vec<LoopState> = [("plant.alpha", "deg"), ("plant.q", "deg/s"), ("plant.delta", "deg")]
        .iter()
        .map(|(n, u)| LoopState { name: n.to_string(), unit: u.to_string() })
        .collect();
    states.extend(controller_states(op, &cj));
    let ss = StateSpace::new(a, b, c, 0.0, dt).ok_or(LinearizeError::NonFinite)?;
    Ok(LinearLoop { ss, states, controller: cj })
}

/// The controller's dynamic states: `controller.<name>` and unit.
pub fn controller_states(op: &OperatingPoint, cj: &ControllerJacobian) -> Vec<LoopState> {
    let layout = op.controller.state_layout();
    cj.indices
        .iter()
        .map(|&i| LoopState { name: format!("controller.{}", layout[i].name), unit: layout[i].unit.to_string() })
        .collect()
}

/// The continuous model of the plant with the hardware `hw` at the operating point, with
/// the input the controller's command (`B_c` includes the input gain) and, for the
/// paper's three states, the RK4 period map as the full-period map.
pub fn continuous(
    scenario: &Scenario,
    plant: &Plant,
    op: &OperatingPoint,
    hw: &LinearHardware,
) -> Result<Continuous, LinearizeError> {
    let model = ContinuousModel::new(plant, hw);
    let xc = model.equilibrium(&op.x, op.w);
    let (a, b) = model.jacobian(&xc, op.w).map_err(|_| LinearizeError::NonFinite)?;
    let g = hw.input_gain;
    let full = if model.order() == 3 {
        let (ap, bp) = plant_jacobian(scenario, plant, &op.x, op.w);
        if !ap.iter().chain(bp.iter()).all(|v| v.is_finite()) {
            return Err(LinearizeError::NonFinite);
        }
        let ad = DMatrix::from_fn(3, 3, |i, j| ap[(i, j)]);
        let bd = DVector::from_fn(3, |i, _| if g == 1.0 { bp[i] } else { g * bp[i] });
        Some((ad, bd))
    } else {
        None
    };
    let b = if g == 1.0 { b } else { b * g };
    Ok(Continuous { a, b, taps: model.taps(), names: model.names(), full })
}

/// The loop of `op` on `plant` with the hardware `hw`, in parts ([`Assembled`]).
pub fn assemble(
    scenario: &Scenario,
    plant: &Plant,
    op: &OperatingPoint,
    hw: &LinearHardware,
) -> Result<Assembled, LinearizeError> {
    let cont = continuous(scenario, plant, op, hw)?;
    let sampled = cont.sample(scenario.control_period, &hw.delays());
    let ctrl = controller_jacobian(op)?;
    Ok(Assembled { hw: sampled, ctrl, dt: scenario.control_period })
}

#[cfg(test)]
mod tests {
    use super::super::trim::{settle, TrimSettings};
    use super::*;
    use crate::controllers::ControllerKind;

    fn op(name: &str, kind: ControllerKind, alpha: f64) -> (Scenario, OperatingPoint) {
        let sc = Scenario::load(name).unwrap();
        let op = settle(&sc, &sc.plant(), kind, alpha, &TrimSettings::default()).unwrap();
        assert!(op.feasible(), "{kind}: {:?}", op.failure);
        (sc, op)
    }

    /// The plant's RK4 Jacobian equals the continuous Jacobian of the truth model
    /// discretized by rpfc-core's zero-order hold.
    #[test]
    fn plant_jacobian_matches_zoh_of_the_continuous_jacobian() {
        let (sc, op) = op("fig2", ControllerKind::Sdre, 5.0);
        let plant = sc.plant();
        let (ad, bd) = plant_jacobian(&sc, &plant, &op.x, op.u);
        let mut jc = Matrix3::zeros();
        for j in 0..3 {
            let h = 1e-6 * op.x[j].abs().max(1.0);
            let (mut xp, mut xm) = (op.x, op.x);
            xp[j] += h;
            xm[j] -= h;
            jc.set_column(j, &((plant.derivative(&xp, op.u) - plant.derivative(&xm, op.u)) / (2.0 * h)));
        }
        let bc = (plant.derivative(&op.x, op.u + 1e-6) - plant.derivative(&op.x, op.u - 1e-6)) / 2e-6;
        let z = rpfc_core::linalg::zoh(&jc, sc.control_period).unwrap();
        assert!((ad - z.g).norm() < 1e-7 * z.g.norm(), "{ad} vs {}", z.g);
        let hb = z.n * bc;
        assert!((bd - hb).norm() < 1e-7 * hb.norm(), "{bd} vs {hb}");
    }

    /// PFC + NDO: the NDO rows of the controller Jacobian equal the hand derivation of
    /// `d_hat(k+1) = a d_hat + (1 - a) [(x - x_prev) / Ts - (f_prev + f(x)) / 2 - g u_prev]`,
    /// `x_prev(k+1) = x`, `f_prev(k+1) = f(x)`, `u_prev(k+1) = u`, with the Jacobian of
    /// the nominal `f` written out from eq (2).
    #[test]
    fn ndo_rows_match_the_hand_derivation() {
        let (sc, op) = op("fig2", ControllerKind::PfcNdo, 4.0);
        let cj = controller_jacobian(&op).unwrap();
        assert_eq!(cj.indices, (0..10).collect::<Vec<_>>());
        assert!(cj.residual < 1e-8, "{}", cj.residual);
        let af = sc.nominal_airframe();
        let p = af.params();
        let (alpha, delta) = (op.x.x, op.x.z);
        let d2r = std::f64::consts::PI / 180.0;
        let (c, s) = ((alpha * d2r).cos(), (alpha * d2r).sin());
        let cn = p.c_n * (2.0 - p.mach / 3.0);
        let cm = p.c_m * (-7.0 + 8.0 * p.mach / 3.0);
        let poly1 = p.a_n * alpha.powi(3) + p.b_n * alpha.abs() * alpha + cn * alpha;
        let dpoly1 = 3.0 * p.a_n * alpha * alpha + 2.0 * p.b_n * alpha.abs() + cn;
        let df1 = af.k1() * (dpoly1 * c - poly1 * s * d2r) - af.k1() * p.d_n * s * d2r * delta;
        let df2 = af.k2() * (3.0 * p.a_m * alpha * alpha + 2.0 * p.b_m * alpha.abs() + cm);
        let jf = Matrix3::new(df1, 1.0, af.b1(alpha), df2, 0.0, af.b2(), 0.0, 0.0, -1.0 / af.tau());
        let ts = sc.control_period;
        let gains = sc.ndo_params().gains;
        for ch in 0..3 {
            let a = (-gains[ch] * ts).exp();
            let row = 7 + ch;
            // d d_hat / d x(k) = (1 - a) (e_ch / Ts - J_f[ch, :] / 2)
            for j in 0..3 {
                let want = (1.0 - a) * ((if j == ch { 1.0 / ts } else { 0.0 }) - 0.5 * jf[(ch, j)]);
                let got = cj.fx[(row, j)];
                assert!((got - want).abs() < 1e-7 * (1.0 + want.abs()), "d d_hat[{ch}]/dx[{j}]: {got} vs {want}");
            }
            // wrt the memories: x_prev -> -(1-a)/Ts, f_prev -> -(1-a)/2, d_hat -> a, u_prev -> -(1-a) g
            let want_u = -(1.0 - a) * af.g()[ch];
            let checks = [(0, want_u), (1 + ch, -(1.0 - a) / ts), (4 + ch, -(1.0 - a) / 2.0), (7 + ch, a)];
            for (col, want) in checks {
                let got = cj.fs[(row, col)];
                assert!((got - want).abs() < 1e-7 * (1.0 + want.abs()), "d d_hat[{ch}]/ds[{col}]: {got} vs {want}");
            }
        }
        // x_prev(k+1) = x(k), f_prev(k+1) = f(x(k)), u_prev(k+1) = u(k)
        for j in 0..3 {
            for r in 0..3 {
                let want = if r == j { 1.0 } else { 0.0 };
                assert!((cj.fx[(1 + r, j)] - want).abs() < 1e-9);
                assert!((cj.fx[(4 + r, j)] - jf[(r, j)]).abs() < 1e-7 * (1.0 + jf[(r, j)].abs()));
            }
            assert!((cj.fx[(0, j)] - cj.gx[j]).abs() < 1e-12);
        }
    }

    /// IOL + ESO: the ESO rows are the closed form of a linear update, `w(k) = (I - L e1')
    /// (Φ w(k-1) + Γ u(k-1)) + L y(k)`, in the scaled coordinates the ESO runs in.
    #[test]
    fn eso_rows_match_the_closed_form() {
        let (sc, op) = op("fig3", ControllerKind::IolEso, 2.0);
        let cj = controller_jacobian(&op).unwrap();
        let ts = sc.control_period;
        let af = sc.nominal_airframe();
        let b0 = af.b2() / af.tau();
        let phi = nalgebra::Matrix4::new(
            1.0,
            1.0,
            0.5,
            1.0 / 6.0,
            0.0,
            1.0,
            1.0,
            0.5,
            0.0,
            0.0,
            1.0,
            1.0,
            0.0,
            0.0,
            0.0,
            1.0,
        );
        let gamma = nalgebra::Vector4::new(1.0 / 6.0, 0.5, 1.0, 0.0) * (b0 * ts * ts * ts);
        // the correction gain from the Jacobian wrt the measured alpha, then check the rest
        let l = nalgebra::Vector4::new(cj.fx[(1, 0)], cj.fx[(2, 0)], cj.fx[(3, 0)], cj.fx[(4, 0)]);
        let lambda = (-sc.iol_eso_params().observer_bandwidth * ts).exp();
        let e1 = nalgebra::RowVector4::new(1.0, 0.0, 0.0, 0.0);
        let m = (nalgebra::Matrix4::identity() - l * e1) * phi;
        // all four error poles at e^{-ω_o Ts}: (M - λ I)^4 = 0
        let shifted = m - nalgebra::Matrix4::identity() * lambda;
        assert!((shifted * shifted * shifted * shifted).norm() < 1e-9, "{}", shifted.pow(4));
        let g = (nalgebra::Matrix4::identity() - l * e1) * gamma;
        for r in 0..4 {
            for c in 0..4 {
                assert!((cj.fs[(1 + r, 1 + c)] - m[(r, c)]).abs() < 1e-8 * (1.0 + m[(r, c)].abs()), "M[{r},{c}]");
            }
            assert!((cj.fs[(1 + r, 0)] - g[r]).abs() < 1e-8 * (1.0 + g[r].abs()), "G[{r}]");
            for c in 1..3 {
                assert!(cj.fx[(1 + r, c)].abs() < 1e-9, "the ESO sees alpha only");
            }
        }
    }

    /// The auxiliary entries (SDRE's gain and Riccati warm start, PFC's held command) do
    /// not move the command or the next state: their Jacobian columns are zero.
    #[test]
    fn auxiliary_entries_have_zero_columns() {
        for kind in [ControllerKind::Pfc, ControllerKind::Sdre] {
            let (_, op) = op("fig2", kind, 3.0);
            let s0 = op.controller.export_state().unwrap();
            let (_, u0) = controller_step(&op, &s0, &op.x, &[]).unwrap();
            for i in 0..s0.len() {
                let mut s = s0;
                s.as_mut_slice()[i] *= 1.0 + 1e-3;
                s.as_mut_slice()[i] += 1e-3;
                let (_, u) = controller_step(&op, &s, &op.x, &[]).unwrap();
                assert!((u - u0).abs() < 1e-11 * (1.0 + u0.abs()), "{kind} entry {i}: {u} vs {u0}");
            }
        }
    }
}
