//! The second-order truth servo (`[servo] model = "second-order"`): unmodelled dynamics,
//! since every controller keeps the paper's first-order design model.
//!
//! ```text
//! r'     = wn^2 (u - delta) - 2 zeta wn r            (deg/s^2)
//! delta' = sat_rate(r + Δd3)                          (deg/s)
//! ```
//! with `wn = natural_frequency / (1 + Δτ)` (the time-constant uncertainty scales the
//! servo's time scale, as it scales tau in the first-order model) and the servo's hard
//! limits kept: the fin rate `delta'` is clipped to `rate_limit` (and the velocity state
//! `r` to the same bound, so that it cannot wind up), and at the position limit the fin
//! stops (`delta' = 0` outward; `r` set to 0 after a step that ends on a stop, the stop
//! absorbing the velocity). The state `[alpha, q, delta, r]` is integrated with the same
//! classical RK4 as the first-order plant. A small step (no limit reached) from rest has
//! the closed form `delta(t) = u (1 - e^{-zeta wn t} (cos wd t + zeta / sqrt(1 - zeta^2)
//! sin wd t))`, `wd = wn sqrt(1 - zeta^2)`, that the tests check.

type Vector4 = rpfc_core::nalgebra::Vector4<f64>;
use rpfc_core::Vector3;

use crate::plant::HeldPlant;

/// The servo's constants.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SecondOrder {
    /// `wn^2` (1/s^2).
    wn2: f64,
    /// `2 zeta wn` (1/s).
    two_zeta_wn: f64,
}

impl SecondOrder {
    /// From the natural frequency `wn` (rad/s), the damping `zeta` and the relative
    /// uncertainty `Δτ` of the servo's time scale.
    pub fn new(wn: f64, zeta: f64, delta_tau: f64) -> Self {
        let wn = wn / (1.0 + delta_tau);
        Self { wn2: wn * wn, two_zeta_wn: 2.0 * zeta * wn }
    }

    /// `[alpha', q', delta', r']` of the airframe `held` (built with the command `u`, the
    /// exogenous inputs folded in) and this servo at `y = [alpha, q, delta, r]`.
    #[inline(always)]
    pub fn derivative(&self, held: &HeldPlant, u: f64, y: &Vector4) -> Vector4 {
        let x = Vector3::new(y.x, y.y, y.z);
        let [alpha_dot, q_dot] = held.airframe_rates(&x);
        let (pos, rate) = held.limits();
        let (delta, r) = (y.z, y.w);
        let mut delta_dot = (r + held.servo_disturbance(u)).clamp(-rate, rate);
        if (delta >= pos && delta_dot > 0.0) || (delta <= -pos && delta_dot < 0.0) {
            delta_dot = 0.0;
        }
        let mut r_dot = self.wn2 * (u - delta) - self.two_zeta_wn * r;
        if (r >= rate && r_dot > 0.0) || (r <= -rate && r_dot < 0.0) {
            r_dot = 0.0;
        }
        Vector4::new(alpha_dot, q_dot, delta_dot, r_dot)
    }

    /// One classical RK4 step of length `h`, then the limits (position clamp, velocity
    /// clamp, the stop absorbing the velocity).
    #[inline]
    pub fn rk4_step(&self, held: &HeldPlant, u: f64, y: &Vector4, h: f64) -> Vector4 {
        let f = |v: &Vector4| self.derivative(held, u, v);
        let k1 = f(y);
        let k2 = f(&(y + k1 * (h / 2.0)));
        let k3 = f(&(y + k2 * (h / 2.0)));
        let k4 = f(&(y + k3 * h));
        let mut next = y + (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (h / 6.0);
        let (pos, rate) = held.limits();
        next.w = next.w.clamp(-rate, rate);
        if next.z >= pos {
            next.z = pos;
            next.w = next.w.min(0.0);
        } else if next.z <= -pos {
            next.z = -pos;
            next.w = next.w.max(0.0);
        }
        next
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
            let mut y = Vector4::zeros();
            let wd = wn * (1.0f64 - zeta * zeta).sqrt();
            let mut worst: f64 = 0.0;
            for k in 1..=3000 {
                y = servo.rk4_step(&held, 1.0, &y, h);
                let t = k as f64 * h;
                let exact = 1.0
                    - (-zeta * wn * t).exp() * ((wd * t).cos() + zeta / (1.0 - zeta * zeta).sqrt() * (wd * t).sin());
                worst = worst.max((y.z - exact).abs());
            }
            assert!(worst < 1e-9, "wn {wn} zeta {zeta}: max error {worst:e}");
        }
    }

    /// A large step: the fin never moves faster than the rate limit nor past its stop.
    #[test]
    fn limits_hold() {
        let limits = ServoLimits { rate_limit: 100.0, position_limit: 10.0, ..ServoLimits::default() };
        let plant = Plant::new(Airframe::default(), Uncertainty::default(), Disturbance::default(), limits);
        let servo = SecondOrder::new(150.0, 0.7, 0.0);
        let held = plant.with_command(20.0);
        let h = 1e-3;
        let mut y = Vector4::zeros();
        for _ in 0..500 {
            let next = servo.rk4_step(&held, 20.0, &y, h);
            assert!((next.z - y.z).abs() <= 100.0 * h + 1e-12, "{} -> {}", y.z, next.z);
            assert!(next.z <= 10.0 && next.w.abs() <= 100.0);
            y = next;
        }
        assert_eq!(y.z, 10.0);
    }
}
