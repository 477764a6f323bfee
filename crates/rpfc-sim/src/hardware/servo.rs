//! The truth servos with unmodelled dynamics, since every controller keeps the paper's
//! first-order design model:
//!
//! * `[servo] model = "second-order"`: a second-order servo **in place of** the lag,
//!   ```text
//!   r'     = wn^2 (u - delta) - 2 zeta wn r            (deg/s^2)
//!   delta' = sat_rate(r + Δd3)                          (deg/s)
//!   ```
//!   with `wn = natural_frequency / (1 + Δτ)` (the time-constant uncertainty scales the
//!   servo's time scale, as it scales tau in the first-order model). At 150 rad/s this
//!   servo is 15 times faster than the 0.1 s design lag: a gross model mismatch, not a
//!   small unmodelled mode (every controller's loop is linearly unstable with it).
//! * `[servo] model = "lag+second-order"`: the design model's first-order lag **in series
//!   with** an unmodelled second-order mode (the honest condition: the model is right at
//!   low frequency, the truth has two more states),
//!   ```text
//!   v'     = (u - v) / tau' + Δd3                       (deg/s, the lag, tau' = (1 + Δτ) tau)
//!   r'     = wn^2 (v - delta) - 2 zeta wn r             (deg/s^2)
//!   delta' = sat_rate(r)                                (deg/s)
//!   ```
//!   with `wn = natural_frequency` (the time-constant uncertainty scales the lag, not the
//!   mode). Its equilibrium is the first-order model's, `delta = v = u + tau' Δd3`.
//!
//! Both keep the servo's hard limits on the fin: the fin rate `delta'` is clipped to
//! `rate_limit` (and the velocity state `r` to the same bound, so that it cannot wind
//! up), and at the position limit the fin stops (`delta' = 0` outward; `r` set to 0 after
//! a step that ends on a stop, the stop absorbing the velocity). The lag's output `v` is
//! the design model's fin command and is not limited. The state `[alpha, q, delta, r, v]`
//! (`v` constant with `"second-order"`) is integrated with the same classical RK4 as the
//! first-order plant. A small step (no limit reached) from rest has the closed form
//! `delta(t) = u (1 - e^{-zeta wn t} (cos wd t + zeta / sqrt(1 - zeta^2) sin wd t))`,
//! `wd = wn sqrt(1 - zeta^2)`, for `"second-order"`, and the convolution of the lag's and
//! the mode's step responses for `"lag+second-order"`, that the tests check.

type Vector5 = rpfc_core::nalgebra::SVector<f64, 5>;
use rpfc_core::Vector3;

use crate::plant::HeldPlant;

/// The servo's constants.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SecondOrder {
    /// `wn^2` (1/s^2).
    wn2: f64,
    /// `2 zeta wn` (1/s).
    two_zeta_wn: f64,
    /// Whether the mode follows the design model's first-order lag (`"lag+second-order"`).
    lag: bool,
}

/// The servo's own states `[r, v]`: the mode's velocity (deg/s) and the lag's output
/// (deg; unused by `"second-order"`).
pub type ServoState = [f64; 2];

impl SecondOrder {
    /// The second-order servo in place of the lag (`"second-order"`), from the natural
    /// frequency `wn` (rad/s), the damping `zeta` and the relative uncertainty `Δτ` of the
    /// servo's time scale.
    pub fn new(wn: f64, zeta: f64, delta_tau: f64) -> Self {
        let wn = wn / (1.0 + delta_tau);
        Self { wn2: wn * wn, two_zeta_wn: 2.0 * zeta * wn, lag: false }
    }

    /// The lag in series with the mode of natural frequency `wn` (rad/s) and damping
    /// `zeta` (`"lag+second-order"`; the lag's time constant and uncertainty are the
    /// plant's).
    pub fn after_lag(wn: f64, zeta: f64) -> Self {
        Self { wn2: wn * wn, two_zeta_wn: 2.0 * zeta * wn, lag: true }
    }

    /// Whether the mode follows the lag.
    pub fn has_lag(&self) -> bool {
        self.lag
    }

    /// The number of the servo's own states (1: `r`; 2: `r`, `v`).
    pub fn states(&self) -> usize {
        1 + usize::from(self.lag)
    }

    /// The servo's states at rest with the fin at `delta` (deg): `r = 0`, `v = delta`.
    pub fn at_rest(delta: f64) -> ServoState {
        [0.0, delta]
    }

    /// `[alpha, q, delta, r, v]` from the plant state and the servo's states.
    #[inline(always)]
    pub fn pack(x: &Vector3, s: &ServoState) -> Vector5 {
        Vector5::new(x.x, x.y, x.z, s[0], s[1])
    }

    /// The plant state and the servo's states of `y`.
    #[inline(always)]
    pub fn unpack(y: &Vector5) -> (Vector3, ServoState) {
        (Vector3::new(y[0], y[1], y[2]), [y[3], y[4]])
    }

    /// `[alpha', q', delta', r', v']` of the airframe `held` (built with the command `u`,
    /// the exogenous inputs folded in) and this servo at `y = [alpha, q, delta, r, v]`.
    #[inline(always)]
    pub fn derivative(&self, held: &HeldPlant, u: f64, y: &Vector5) -> Vector5 {
        let x = Vector3::new(y[0], y[1], y[2]);
        let [alpha_dot, q_dot] = held.airframe_rates(&x);
        let (pos, rate) = held.limits();
        let (delta, r, v) = (y[2], y[3], y[4]);
        // the mode's input and the fin's drive beyond r, per model
        let (target, drive, v_dot) =
            if self.lag { (v, 0.0, held.lag_rate(v)) } else { (u, held.servo_disturbance(u), 0.0) };
        let mut delta_dot = (r + drive).clamp(-rate, rate);
        if (delta >= pos && delta_dot > 0.0) || (delta <= -pos && delta_dot < 0.0) {
            delta_dot = 0.0;
        }
        let mut r_dot = self.wn2 * (target - delta) - self.two_zeta_wn * r;
        if (r >= rate && r_dot > 0.0) || (r <= -rate && r_dot < 0.0) {
            r_dot = 0.0;
        }
        Vector5::new(alpha_dot, q_dot, delta_dot, r_dot, v_dot)
    }

    /// One classical RK4 step of length `h`, then the limits (position clamp, velocity
    /// clamp, the stop absorbing the velocity).
    #[inline]
    pub fn rk4_step(&self, held: &HeldPlant, u: f64, y: &Vector5, h: f64) -> Vector5 {
        let f = |v: &Vector5| self.derivative(held, u, v);
        let k1 = f(y);
        let k2 = f(&(y + k1 * (h / 2.0)));
        let k3 = f(&(y + k2 * (h / 2.0)));
        let k4 = f(&(y + k3 * h));
        let mut next = y + (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (h / 6.0);
        let (pos, rate) = held.limits();
        next[3] = next[3].clamp(-rate, rate);
        if next[2] >= pos {
            next[2] = pos;
            next[3] = next[3].min(0.0);
        } else if next[2] <= -pos {
            next[2] = -pos;
            next[3] = next[3].max(0.0);
        }
        next
    }

    /// One step from the plant state `x` and the servo's states `s` (updated in place).
    #[inline]
    pub fn step(&self, held: &HeldPlant, u: f64, x: &Vector3, s: &mut ServoState, h: f64) -> Vector3 {
        let (x, next) = Self::unpack(&self.rk4_step(held, u, &Self::pack(x, s), h));
        *s = next;
        x
    }

    /// The plant state's derivative at `x` with the servo's states `s`.
    #[inline]
    pub fn plant_rates(&self, held: &HeldPlant, u: f64, x: &Vector3, s: &ServoState) -> Vector3 {
        let d = self.derivative(held, u, &Self::pack(x, s));
        Vector3::new(d[0], d[1], d[2])
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::plant::{Disturbance, Plant, ServoLimits, Uncertainty};
    use rpfc_core::Airframe;

    /// A 1 deg step from rest (far from the limits) against the closed form, for an
    /// underdamped and an overdamped servo.
    #[test]
    fn step_response_is_the_closed_form() {
        let plant =
            Plant::new(Airframe::default(), Uncertainty::default(), Disturbance::default(), ServoLimits::default());
        for &(wn, zeta) in &[(150.0, 0.7), (60.0, 0.3)] {
            let servo = SecondOrder::new(wn, zeta, 0.0);
            let held = plant.with_command(1.0);
            let h = 1e-4;
            let mut y = Vector5::zeros();
            let wd = wn * (1.0f64 - zeta * zeta).sqrt();
            let mut worst: f64 = 0.0;
            for k in 1..=3000 {
                y = servo.rk4_step(&held, 1.0, &y, h);
                let t = k as f64 * h;
                let exact = 1.0
                    - (-zeta * wn * t).exp() * ((wd * t).cos() + zeta / (1.0 - zeta * zeta).sqrt() * (wd * t).sin());
                worst = worst.max((y[2] - exact).abs());
            }
            assert!(worst < 1e-9, "wn {wn} zeta {zeta}: max error {worst:e}");
        }
    }

    /// `"lag+second-order"`: a 1 deg step from rest (far from the limits) against the
    /// closed form of `a wn^2 / ((s + a)(s^2 + 2 zeta wn s + wn^2))`, `a = 1 / tau`:
    /// `1 - A e^{-a t} - e^{-zeta wn t} (B cos wd t + C sin wd t)` with
    /// `A = wn^2 / (a^2 - 2 zeta wn a + wn^2)` (the residue at `-a`), `B = 1 - A` and
    /// `C = (a A + zeta wn B) / wd` (the response and its slope start at 0); the lag's
    /// output is the first-order model's `1 - e^{-a t}`.
    #[test]
    fn lag_then_mode_step_response_is_the_closed_form() {
        let plant =
            Plant::new(Airframe::default(), Uncertainty::default(), Disturbance::default(), ServoLimits::default());
        let a = 1.0 / Airframe::default().tau();
        for &(wn, zeta) in &[(150.0, 0.7), (40.0, 0.3)] {
            let servo = SecondOrder::after_lag(wn, zeta);
            assert_eq!(servo.states(), 2);
            let held = plant.with_command(1.0);
            let h = 1e-4;
            let mut y = Vector5::zeros();
            let wd = wn * (1.0f64 - zeta * zeta).sqrt();
            let big_a = wn * wn / (a * a - 2.0 * zeta * wn * a + wn * wn);
            let (b, c) = (1.0 - big_a, (a * big_a + zeta * wn * (1.0 - big_a)) / wd);
            let (mut worst, mut worst_lag): (f64, f64) = (0.0, 0.0);
            for k in 1..=5000 {
                y = servo.rk4_step(&held, 1.0, &y, h);
                let t = k as f64 * h;
                let exact =
                    1.0 - big_a * (-a * t).exp() - (-zeta * wn * t).exp() * (b * (wd * t).cos() + c * (wd * t).sin());
                worst = worst.max((y[2] - exact).abs());
                worst_lag = worst_lag.max((y[4] - (1.0 - (-a * t).exp())).abs());
            }
            assert!(worst < 1e-9 && worst_lag < 1e-12, "wn {wn} zeta {zeta}: max error {worst:e}, lag {worst_lag:e}");
        }
    }

    /// `"lag+second-order"` under `Δd3` and `Δτ`: the equilibrium is the first-order
    /// model's, `delta = v = u + tau' d3`, with `r = 0`.
    #[test]
    fn lag_then_mode_rests_at_the_first_order_equilibrium() {
        let unc = Uncertainty { tau: 0.3, ..Uncertainty::default() };
        let dist = Disturbance { d3: 0.8, ..Disturbance::default() };
        let plant = Plant::new(Airframe::default(), unc, dist, ServoLimits::default());
        let servo = SecondOrder::after_lag(150.0, 0.7);
        let u = 2.0;
        let delta = u + 1.3 * Airframe::default().tau() * 0.8;
        let held = plant.with_command(u);
        let d = servo.derivative(&held, u, &Vector5::new(0.0, 0.0, delta, 0.0, delta));
        assert!(d[2].abs() < 1e-12 && d[3].abs() < 1e-9 && d[4].abs() < 1e-12, "{d}");
    }

    /// A large step: the fin never moves faster than the rate limit nor past its stop.
    #[test]
    fn limits_hold() {
        let limits = ServoLimits { rate_limit: 100.0, position_limit: 10.0, ..ServoLimits::default() };
        let plant = Plant::new(Airframe::default(), Uncertainty::default(), Disturbance::default(), limits);
        let servo = SecondOrder::new(150.0, 0.7, 0.0);
        let held = plant.with_command(20.0);
        let h = 1e-3;
        let mut y = Vector5::zeros();
        for _ in 0..500 {
            let next = servo.rk4_step(&held, 20.0, &y, h);
            assert!((next[2] - y[2]).abs() <= 100.0 * h + 1e-12, "{} -> {}", y[2], next[2]);
            assert!(next[2] <= 10.0 && next[3].abs() <= 100.0);
            y = next;
        }
        assert_eq!(y[2], 10.0);
    }
}
