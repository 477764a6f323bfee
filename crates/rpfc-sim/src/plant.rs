//! The truth plant: the airframe of eq (1) with every uncertainty and disturbance of the
//! paper, and the servo's hard limits.
//!
//! ```text
//! alpha' = (1+Δf1) f1(alpha) + q + (1+Δb1) b1(alpha) delta + Δd1          (deg/s)
//! q'     = (1+Δf2) f2(alpha) + (1+Δb2) b2 delta + Δd2                     (deg/s^2)
//! delta' = sat_rate[(u - delta)/((1+Δτ) τ) + Δd3]                          (deg/s)
//! ```
//! Servo hard limits (PAPER-NOTES): `|delta| <= position_limit` (at the limit `delta` is
//! held: no motion outward) and `|delta'| <= rate_limit`, the rate limit applying to the
//! whole servo rate, `Δd3` included. The state is integrated with classical RK4; after
//! each step `delta` is clamped to the position limit (RK4 may overshoot a stop by a
//! fraction of a step).
//!
//! The lumped disturbance the NDO is meant to estimate is reported as
//! `d_eff = x'_true - f_nominal(x) - g u` (PAPER-NOTES), equal to eq (3) except while a
//! servo limit is active.

use rpfc_core::{Airframe, Vector3};
use serde::{Deserialize, Serialize};

/// Relative parameter uncertainties (fractions, e.g. 0.3 = +30 %), each in (-1, 10].
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Uncertainty {
    /// Δf1 (-): on f1(alpha).
    pub f1: f64,
    /// Δb1 (-): on b1(alpha).
    pub b1: f64,
    /// Δf2 (-): on f2(alpha).
    pub f2: f64,
    /// Δb2 (-): on b2.
    pub b2: f64,
    /// Δτ (-): on the servo time constant.
    pub tau: f64,
}

/// Constant external disturbances.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Disturbance {
    /// Δd1 (deg/s), on the alpha channel, within ±1000 in a scenario. The paper: ±0.0686
    /// (5000 N).
    pub d1: f64,
    /// Δd2 (deg/s^2), on the pitch-rate channel, within ±10000 in a scenario. The paper:
    /// ±232 (1000 N m).
    pub d2: f64,
    /// Δd3 (deg/s), on the servo channel, within ±1000 in a scenario. The paper: ±1.
    pub d3: f64,
}

/// The servo's limits.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ServoLimits {
    /// Hard position limit `|delta| <= position_limit` (deg), in (0, 90] in a scenario.
    /// The paper: 20.
    pub position_limit: f64,
    /// Hard rate limit `|delta'| <= rate_limit` (deg/s), in (0, 1e5] in a scenario. The
    /// paper: 250.
    pub rate_limit: f64,
    /// Soft limit of the command, `|u| <= command_limit` (deg), applied by every
    /// controller, in (0, 90] in a scenario. The paper: 20.
    pub command_limit: f64,
    /// The truth servo's dynamics (the controllers keep their first-order design model).
    /// Default: the paper's first-order lag.
    #[serde(skip_serializing_if = "ServoModel::is_first_order")]
    pub model: ServoModel,
    /// Natural frequency of the second-order servo or mode (rad/s), in (0, 1e4] with
    /// `natural_frequency * integration_step <= 0.5`; only with `model = "second-order"` or
    /// `"lag+second-order"`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub natural_frequency: Option<f64>,
    /// Damping ratio of the second-order servo or mode (-), in (0, 10]; only with
    /// `model = "second-order"` or `"lag+second-order"`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub damping: Option<f64>,
}

impl Default for ServoLimits {
    fn default() -> Self {
        Self {
            position_limit: 20.0,
            rate_limit: 250.0,
            command_limit: 20.0,
            model: ServoModel::FirstOrder,
            natural_frequency: None,
            damping: None,
        }
    }
}

/// The truth servo's model.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ServoModel {
    /// `delta' = (u - delta) / tau` (eq 1, the paper).
    #[default]
    FirstOrder,
    /// `delta'' = wn^2 (u - delta) - 2 zeta wn delta'`, with `wn` and `zeta` of
    /// `[servo] natural_frequency` and `damping` (see [`crate::hardware::servo`]), in
    /// place of the lag: 150 rad/s is a servo 15 times faster than the design model.
    SecondOrder,
    /// The design model's first-order lag in series with an unmodelled second-order mode
    /// of `[servo] natural_frequency` and `damping` (`"lag+second-order"`, see
    /// [`crate::hardware::servo`]).
    #[serde(rename = "lag+second-order")]
    LagSecondOrder,
}

impl ServoModel {
    /// The paper's model.
    pub fn is_first_order(&self) -> bool {
        *self == Self::FirstOrder
    }
}

/// The truth model. Built with [`Plant::new`], which folds the uncertainties into
/// precomputed coefficients (the derivative is the hot path of every simulation).
///
/// ```
/// use rpfc_sim::plant::{Disturbance, Plant, ServoLimits, Uncertainty};
/// use rpfc_sim::rpfc_core::{Airframe, Vector3};
/// let plant = Plant::new(Airframe::default(), Uncertainty::default(), Disturbance::default(), ServoLimits::default());
/// // the command 5 deg held for one 10 ms control period of ten 1 ms RK4 steps
/// let held = plant.with_command(5.0);
/// let mut x = Vector3::zeros();
/// for _ in 0..10 {
///     x = held.rk4_step(&x, 0.001);
/// }
/// // the servo (tau = 0.1 s, Table 1) has moved 1 - e^-0.1 of the way to 5 deg
/// assert!((x.z - 5.0 * (1.0 - (-0.1f64).exp())).abs() < 1e-9);
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Plant {
    airframe: Airframe,
    uncertainty: Uncertainty,
    disturbance: Disturbance,
    servo: ServoLimits,
    /// `(1+Δf1) K1 [a_n, b_n, c_n (2 - M/3)]`
    c1: [f64; 3],
    /// `(1+Δb1) K1 d_n`
    bb1: f64,
    /// `(1+Δf2) K2 [a_m, b_m, c_m (-7 + 8M/3)]`
    c2: [f64; 3],
    /// `(1+Δb2) b2`
    bb2: f64,
    /// `1 / ((1+Δτ) τ)`
    inv_tau: f64,
    /// The nominal counterparts of `c1, bb1, c2, bb2, inv_tau` (for `d_eff`).
    nominal: ([f64; 3], f64, [f64; 3], f64, f64),
}

impl Plant {
    /// The truth plant: `airframe` with `uncertainty`, `disturbance` and `servo` limits.
    pub fn new(airframe: Airframe, uncertainty: Uncertainty, disturbance: Disturbance, servo: ServoLimits) -> Self {
        let p = airframe.params();
        let (k1, k2) = (airframe.k1(), airframe.k2());
        let f1 = (1.0 + uncertainty.f1) * k1;
        let f2 = (1.0 + uncertainty.f2) * k2;
        Self {
            airframe,
            uncertainty,
            disturbance,
            servo,
            c1: [f1 * p.a_n, f1 * p.b_n, f1 * p.c_n * (2.0 - p.mach / 3.0)],
            bb1: (1.0 + uncertainty.b1) * k1 * p.d_n,
            c2: [f2 * p.a_m, f2 * p.b_m, f2 * p.c_m * (-7.0 + 8.0 * p.mach / 3.0)],
            bb2: (1.0 + uncertainty.b2) * airframe.b2(),
            inv_tau: 1.0 / ((1.0 + uncertainty.tau) * airframe.tau()),
            nominal: (
                [k1 * p.a_n, k1 * p.b_n, k1 * p.c_n * (2.0 - p.mach / 3.0)],
                k1 * p.d_n,
                [k2 * p.a_m, k2 * p.b_m, k2 * p.c_m * (-7.0 + 8.0 * p.mach / 3.0)],
                airframe.b2(),
                1.0 / airframe.tau(),
            ),
        }
    }

    /// The same plant (uncertainties, disturbances, servo limits) on the airframe `params`
    /// (another flight condition: Mach, V, rho; see [`crate::hardware::flight`]).
    pub fn at_params(&self, params: rpfc_core::AirframeParams) -> Plant {
        Plant::new(Airframe::new(params), self.uncertainty, self.disturbance, self.servo)
    }

    /// The nominal airframe.
    pub fn airframe(&self) -> &Airframe {
        &self.airframe
    }

    /// The parameter uncertainties.
    pub fn uncertainty(&self) -> &Uncertainty {
        &self.uncertainty
    }

    /// The external disturbances.
    pub fn disturbance(&self) -> &Disturbance {
        &self.disturbance
    }

    /// The servo limits.
    pub fn servo(&self) -> &ServoLimits {
        &self.servo
    }

    /// The plant with the command `u` held (over a control period): the form the
    /// integrator uses.
    #[inline(always)]
    pub fn with_command(&self, u: f64) -> HeldPlant {
        HeldPlant::new(self, u)
    }

    /// [`with_command`](Self::with_command) with the exogenous inputs `extra` added to the
    /// constant disturbances `[Δd1, Δd2, Δd3]` (time-varying disturbances and gusts, held
    /// over one integration step: [`crate::hardware`]).
    #[inline(always)]
    pub fn with_command_plus(&self, u: f64, extra: &[f64; 3]) -> HeldPlant {
        let mut held = HeldPlant::new(self, u);
        held.d1 += extra[0];
        held.d2 += extra[1];
        held.servo_drive += extra[2];
        held
    }

    /// The true state derivative `x' = F(x, u)` with the servo limits.
    #[inline]
    pub fn derivative(&self, x: &Vector3, u: f64) -> Vector3 {
        self.with_command(u).derivative(x)
    }

    /// One classical RK4 step of length `h` with `u` held; `delta` clamped to its limit.
    #[inline]
    pub fn rk4_step(&self, x: &Vector3, u: f64, h: f64) -> Vector3 {
        self.with_command(u).rk4_step(x, h)
    }

    /// The fin deflection that holds `alpha` steady on this truth plant (deg): `q' = 0`,
    /// `delta = -((1+Δf2) f2(alpha) + Δd2) / ((1+Δb2) b2)`. Beyond the position limit the
    /// command `alpha` cannot be trimmed: an offset there is the fin's authority, not the
    /// controller's failure.
    pub fn trim_delta(&self, alpha: f64) -> f64 {
        let c2 = &self.c2;
        let f2 = (c2[0] * alpha * alpha + c2[1] * alpha.abs() + c2[2]) * alpha;
        -(f2 + self.disturbance.d2) / self.bb2
    }

    /// Whether `alpha` can be held within the servo's position limit ([`trim_delta`](Self::trim_delta)).
    pub fn trim_feasible(&self, alpha: f64) -> bool {
        self.trim_delta(alpha).abs() <= self.servo.position_limit
    }

    /// The lumped disturbance `d_eff = x'_true - f_nominal(x) - g u` (deg/s, deg/s^2, deg/s).
    pub fn lumped_disturbance(&self, x: &Vector3, u: f64) -> Vector3 {
        self.lumped_disturbance_from(x, &self.derivative(x, u), u)
    }

    /// [`lumped_disturbance`](Self::lumped_disturbance) given `x'_true = derivative(x, u)`.
    pub fn lumped_disturbance_from(&self, x: &Vector3, xdot: &Vector3, u: f64) -> Vector3 {
        xdot - self.nominal_derivative(x, u)
    }

    /// The nominal `f(x) + g u` (eq 23), as [`Airframe::derivative`] but with the
    /// precomputed coefficients.
    pub fn nominal_derivative(&self, x: &Vector3, u: f64) -> Vector3 {
        let (c1, bb1, c2, bb2, inv_tau) = &self.nominal;
        let (alpha, q, delta) = (x.x, x.y, x.z);
        let c = rpfc_core::math::cos_deg(alpha);
        let aa = alpha.abs();
        Vector3::new(
            (c1[0] * alpha * alpha + c1[1] * aa + c1[2]) * alpha * c + q + bb1 * c * delta,
            (c2[0] * alpha * alpha + c2[1] * aa + c2[2]) * alpha + bb2 * delta,
            (u - delta) * inv_tau,
        )
    }
}

/// The plant's derivative with the command `u` held: the coefficients copied by value
/// and the servo's constant `u / τ' + Δd3` folded once, so that the four RK4 stages of
/// every sub-step of a control period run from registers (the hot path of every
/// simulation). Made by [`Plant::with_command`]; an autonomous system `x' = F(x)`
/// (DESIGN: continuous dynamics are pure functions, here of `x` with `u` fixed).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HeldPlant {
    c1: [f64; 3],
    bb1: f64,
    d1: f64,
    c2: [f64; 3],
    bb2: f64,
    d2: f64,
    inv_tau: f64,
    /// `u / τ' + Δd3`
    servo_drive: f64,
    rate: f64,
    pos: f64,
}

impl HeldPlant {
    #[inline(always)]
    fn new(p: &Plant, u: f64) -> Self {
        Self {
            c1: p.c1,
            bb1: p.bb1,
            d1: p.disturbance.d1,
            c2: p.c2,
            bb2: p.bb2,
            d2: p.disturbance.d2,
            inv_tau: p.inv_tau,
            servo_drive: u * p.inv_tau + p.disturbance.d3,
            rate: p.servo.rate_limit,
            pos: p.servo.position_limit,
        }
    }

    /// `[alpha', q']` at `x` (deg/s, deg/s^2): the airframe's part of the derivative.
    #[inline(always)]
    pub fn airframe_rates(&self, x: &Vector3) -> [f64; 2] {
        let (alpha, q, delta) = (x.x, x.y, x.z);
        let c = rpfc_core::math::cos_deg(alpha);
        let aa = alpha.abs();
        let a2 = alpha * alpha;
        let alpha_dot =
            ((self.c1[0] * a2 + self.c1[1] * aa + self.c1[2]) * alpha + self.bb1 * delta) * c + (q + self.d1);
        let q_dot = (self.c2[0] * a2 + self.c2[1] * aa + self.c2[2]) * alpha + (self.bb2 * delta + self.d2);
        [alpha_dot, q_dot]
    }

    /// The servo's disturbance input `Δd3` plus any exogenous part (deg/s), given the
    /// command it was built with: `servo_drive - u / tau'`.
    #[inline(always)]
    pub fn servo_disturbance(&self, u: f64) -> f64 {
        self.servo_drive - u * self.inv_tau
    }

    /// The first-order lag's rate at its output `v` (deg/s): `(u - v) / tau' + Δd3` plus any
    /// exogenous part, unlimited (the lag of `"lag+second-order"`,
    /// [`crate::hardware::servo`]).
    #[inline(always)]
    pub fn lag_rate(&self, v: f64) -> f64 {
        self.servo_drive - v * self.inv_tau
    }

    /// The hard limits `(position, rate)` (deg, deg/s).
    #[inline(always)]
    pub fn limits(&self) -> (f64, f64) {
        (self.pos, self.rate)
    }

    /// The true state derivative `x' = F(x, u)` with the servo limits.
    #[inline(always)]
    pub fn derivative(&self, x: &Vector3) -> Vector3 {
        let [alpha_dot, q_dot] = self.airframe_rates(x);
        let delta = x.z;
        let mut delta_dot = self.servo_drive - delta * self.inv_tau;
        delta_dot = if delta_dot > self.rate {
            self.rate
        } else if delta_dot < -self.rate {
            -self.rate
        } else {
            delta_dot
        };
        if (delta >= self.pos && delta_dot > 0.0) || (delta <= -self.pos && delta_dot < 0.0) {
            delta_dot = 0.0;
        }
        Vector3::new(alpha_dot, q_dot, delta_dot)
    }

    /// One classical RK4 step of length `h` given its first stage `k1 = derivative(x)`;
    /// `delta` clamped to its limit.
    #[inline(always)]
    pub fn rk4_step_from(&self, x: &Vector3, k1: &Vector3, h: f64) -> Vector3 {
        // `rk4` written out, so that the four stages inline into one block
        let k2 = self.derivative(&(x + k1 * (h / 2.0)));
        let k3 = self.derivative(&(x + k2 * (h / 2.0)));
        let k4 = self.derivative(&(x + k3 * h));
        let mut next = x + (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (h / 6.0);
        next.z = next.z.clamp(-self.pos, self.pos);
        next
    }

    /// One classical RK4 step of length `h`; `delta` clamped to its limit.
    #[inline(always)]
    pub fn rk4_step(&self, x: &Vector3, h: f64) -> Vector3 {
        self.rk4_step_from(x, &self.derivative(x), h)
    }
}

/// One classical fourth-order Runge-Kutta step of `y' = f(y)` (autonomous over the step):
/// the textbook form, the reference [`HeldPlant::rk4_step`] is tested against.
pub fn rk4(f: impl Fn(&Vector3) -> Vector3, y: &Vector3, h: f64) -> Vector3 {
    let k1 = f(y);
    let k2 = f(&(y + k1 * (h / 2.0)));
    let k3 = f(&(y + k2 * (h / 2.0)));
    let k4 = f(&(y + k3 * h));
    y + (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (h / 6.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn paper_plant() -> Plant {
        Plant::new(
            Airframe::default(),
            Uncertainty { f1: 0.3, b1: 0.3, f2: 0.3, b2: 0.3, tau: 0.1 },
            Disturbance { d1: 0.0686, d2: 232.0, d3: 1.0 },
            ServoLimits::default(),
        )
    }

    /// d_eff equals the corrected eq (3) while no servo limit is active.
    #[test]
    fn nominal_derivative_is_the_airframe_model() {
        let p = paper_plant();
        for &(a, q, d, u) in &[(7.0, 3.0, -4.0, -3.0), (-35.0, -20.0, 12.0, 19.0), (120.0, 1.0, 2.0, 3.0)] {
            let x = Vector3::new(a, q, d);
            let want = p.airframe().derivative(&x, u);
            assert!((p.nominal_derivative(&x, u) - want).norm() < 1e-12 * (1.0 + want.norm()));
        }
    }

    #[test]
    fn lumped_disturbance_is_eq3() {
        let p = paper_plant();
        let af = *p.airframe();
        let (alpha, q, delta, u) = (7.0, 3.0, -4.0, -3.0);
        let x = Vector3::new(alpha, q, delta);
        let d = p.lumped_disturbance(&x, u);
        let d1 = 0.3 * af.f1(alpha) + 0.3 * af.b1(alpha) * delta + 0.0686;
        let d2 = 0.3 * af.f2(alpha) + 0.3 * af.b2() * delta + 232.0;
        let d3 = (u - delta) / (1.1 * af.tau()) - (u - delta) / af.tau() + 1.0;
        assert!((d - Vector3::new(d1, d2, d3)).norm() < 1e-10);
    }

    /// RK4 is fourth order: halving the step divides the error by ~16.
    #[test]
    fn rk4_fourth_order() {
        // y' = A y with a known exponential solution
        let a = rpfc_core::Matrix3::new(-1.0, 2.0, 0.0, -2.0, -1.0, 0.5, 0.0, 0.0, -3.0);
        let y0 = Vector3::new(1.0, -0.5, 2.0);
        let t_end = 1.0;
        let exact = rpfc_core::linalg::expm(&(a * t_end)).unwrap() * y0;
        let err = |n: usize| {
            let h = t_end / n as f64;
            let mut y = y0;
            for _ in 0..n {
                y = rk4(|v| a * v, &y, h);
            }
            (y - exact).norm()
        };
        let (e1, e2, e3) = (err(20), err(40), err(80));
        let r1 = (e1 / e2).log2();
        let r2 = (e2 / e3).log2();
        assert!((r1 - 4.0).abs() < 0.1 && (r2 - 4.0).abs() < 0.1, "orders {r1} {r2}");
    }

    #[test]
    fn fast_cosine_matches_the_library() {
        let mut worst: f64 = 0.0;
        for i in -200_000..=200_000 {
            let a = i as f64 * 120.0 / 200_000.0;
            let exact = a.to_radians().cos();
            worst = worst.max((rpfc_core::math::cos_deg(a) - exact).abs());
        }
        assert!(worst < 4.0 * f64::EPSILON, "max error {worst:e}");
    }

    /// The precomputed derivative equals eq (1) written out with the airframe's functions.
    #[test]
    fn derivative_is_eq1() {
        let p = paper_plant();
        let af = *p.airframe();
        for &(alpha, q, delta, u) in &[(7.0, 3.0, -4.0, -3.0), (-35.0, -20.0, 12.0, 19.0), (0.0, 0.0, 0.0, 0.0)] {
            let x = Vector3::new(alpha, q, delta);
            let d = p.derivative(&x, u);
            let a_dot = 1.3 * af.f1(alpha) + q + 1.3 * af.b1(alpha) * delta + 0.0686;
            let q_dot = 1.3 * af.f2(alpha) + 1.3 * af.b2() * delta + 232.0;
            let d_dot = ((u - delta) / (1.1 * af.tau()) + 1.0).clamp(-250.0, 250.0);
            let scale = 1.0 + a_dot.abs() + q_dot.abs();
            assert!((d - Vector3::new(a_dot, q_dot, d_dot)).norm() < 1e-12 * scale, "{d} vs {a_dot} {q_dot} {d_dot}");
        }
    }

    /// The plant's written-out RK4 is the classical [`rk4`] (itself checked to be fourth
    /// order above) on the plant's derivative, followed by the position clamp: on a grid of
    /// states inside and at the limits, and with the rate limit active.
    #[test]
    fn plant_rk4_is_classical_rk4() {
        let p = paper_plant();
        for &(alpha, q, delta) in &[(7.0, 3.0, -4.0), (-35.0, -20.0, 12.0), (0.0, 0.0, 20.0), (28.0, 150.0, -19.99)] {
            for &u in &[-20.0, -3.0, 0.0, 5.0, 20.0, 1000.0] {
                for &h in &[1e-4, 1e-3, 5e-3] {
                    let x = Vector3::new(alpha, q, delta);
                    let mut want = rk4(|y| p.derivative(y, u), &x, h);
                    want.z = want.z.clamp(-20.0, 20.0);
                    let got = p.rk4_step(&x, u, h);
                    assert!((got - want).norm() <= 1e-14 * (1.0 + want.norm()), "{got} vs {want}");
                    let held = p.with_command(u);
                    assert_eq!(held.rk4_step(&x, h), got);
                    assert_eq!(held.derivative(&x), p.derivative(&x, u));
                }
            }
        }
    }

    #[test]
    fn servo_limits_hold() {
        let p = paper_plant();
        // drive hard against the stop
        let mut x = Vector3::new(0.0, 0.0, 19.9);
        for _ in 0..100 {
            let next = p.rk4_step(&x, 1000.0, 0.001);
            assert!(next[2] <= 20.0);
            assert!((next[2] - x[2]).abs() <= 250.0 * 0.001 + 1e-12);
            x = next;
        }
        assert_eq!(x[2], 20.0);
    }
}
