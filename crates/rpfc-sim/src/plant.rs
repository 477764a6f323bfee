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

/// Relative parameter uncertainties (fractions, e.g. 0.3 = +30 %), each > -1.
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
    /// Δd1 (deg/s), on the alpha channel. The paper: ±0.0686 (5000 N).
    pub d1: f64,
    /// Δd2 (deg/s^2), on the pitch-rate channel. The paper: ±232 (1000 N m).
    pub d2: f64,
    /// Δd3 (deg/s), on the servo channel. The paper: ±1.
    pub d3: f64,
}

/// The servo's limits.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ServoLimits {
    /// Hard position limit `|delta| <= position_limit` (deg). The paper: 20.
    pub position_limit: f64,
    /// Hard rate limit `|delta'| <= rate_limit` (deg/s). The paper: 250.
    pub rate_limit: f64,
    /// Soft limit of the command, `|u| <= command_limit` (deg), applied by every
    /// controller. The paper: 20.
    pub command_limit: f64,
}

impl Default for ServoLimits {
    fn default() -> Self {
        Self { position_limit: 20.0, rate_limit: 250.0, command_limit: 20.0 }
    }
}

/// The truth model.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Plant {
    /// The nominal airframe.
    pub airframe: Airframe,
    /// Parameter uncertainties.
    pub uncertainty: Uncertainty,
    /// External disturbances.
    pub disturbance: Disturbance,
    /// Servo limits.
    pub servo: ServoLimits,
}

impl Plant {
    /// The true state derivative `x' = F(x, u)` with the servo limits.
    pub fn derivative(&self, x: &Vector3, u: f64) -> Vector3 {
        let af = &self.airframe;
        let un = &self.uncertainty;
        let di = &self.disturbance;
        let (alpha, q, delta) = (x[0], x[1], x[2]);
        let alpha_dot = (1.0 + un.f1) * af.f1(alpha) + q + (1.0 + un.b1) * af.b1(alpha) * delta + di.d1;
        let q_dot = (1.0 + un.f2) * af.f2(alpha) + (1.0 + un.b2) * af.b2() * delta + di.d2;
        let mut delta_dot = (u - delta) / ((1.0 + un.tau) * af.tau()) + di.d3;
        let rate = self.servo.rate_limit;
        delta_dot = delta_dot.clamp(-rate, rate);
        let pos = self.servo.position_limit;
        if (delta >= pos && delta_dot > 0.0) || (delta <= -pos && delta_dot < 0.0) {
            delta_dot = 0.0;
        }
        Vector3::new(alpha_dot, q_dot, delta_dot)
    }

    /// One classical RK4 step of length `h` with `u` held; `delta` clamped to its limit.
    pub fn rk4_step(&self, x: &Vector3, u: f64, h: f64) -> Vector3 {
        let mut next = rk4(|y| self.derivative(y, u), x, h);
        let pos = self.servo.position_limit;
        next[2] = next[2].clamp(-pos, pos);
        next
    }

    /// The lumped disturbance `d_eff = x'_true - f_nominal(x) - g u` (deg/s, deg/s^2, deg/s).
    pub fn lumped_disturbance(&self, x: &Vector3, u: f64) -> Vector3 {
        self.derivative(x, u) - self.airframe.derivative(x, u)
    }
}

/// One classical fourth-order Runge-Kutta step of `y' = f(y)` (autonomous over the step).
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
        Plant {
            airframe: Airframe::default(),
            uncertainty: Uncertainty { f1: 0.3, b1: 0.3, f2: 0.3, b2: 0.3, tau: 0.1 },
            disturbance: Disturbance { d1: 0.0686, d2: 232.0, d3: 1.0 },
            servo: ServoLimits::default(),
        }
    }

    /// d_eff equals the corrected eq (3) while no servo limit is active.
    #[test]
    fn lumped_disturbance_is_eq3() {
        let p = paper_plant();
        let af = p.airframe;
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
