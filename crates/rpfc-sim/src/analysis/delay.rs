//! The exact delay margin of the sampled-data loop: the smallest continuous transport
//! delay at the break point that puts a pole of the closed loop on the unit circle.
//!
//! A delay `τ` at the plant input delays the held command (the plant receives
//! `u(t - τ)`), at a sensor it delays that sensor's continuous output (the controller
//! receives it at `t_k - τ`); the delay-augmented loop is the sampled-data model of
//! [`super::sampled`] with `τ` added to the delay at that point (a fractional delay splits
//! the period exactly). The classical estimate `PM / ω_c` of the discrete loop
//! (`pm_over_omega_s`) treats the delay as a phase lag `e^{-j ω τ}` of the discrete
//! response, which it is only for whole periods: a fraction of a period also changes the
//! magnitude of the sampled response (the hold is shifted against the samples), by up to
//! about 1 % here.
//!
//! # Search
//! With `ρ(τ)` the spectral radius of the delay-augmented closed loop (continuous in
//! `τ`, also across whole periods, where one state is added with a pole at 0):
//! 1. the closed loop without delay is stable (`ρ(0) < 1`), else there is no margin;
//! 2. scan `τ` at [`SCAN`] times the estimate `PM / ω_c` until `ρ >= 1` (no gain
//!    crossing: no estimate, no margin, the delay cannot destabilize the loop);
//! 3. between the last stable and the first unstable point, the root of `ρ(τ) = 1` by
//!    the Illinois variant of regula falsi (bisection steps where it stalls) to a
//!    relative width of 1e-11.
//!
//! The reported frequency is that of the critical pole on the unit circle, `|arg p| /
//! Ts`. The check: at that frequency the delay-augmented loop's response is -1
//! (the tests; `scripts/check_margins.py` rebuilds the loop and the search in Python).

use super::linearize::ControllerJacobian;
use super::sampled::{Continuous, Delays};
use super::statespace::{eigenvalues, C64};

/// The scan, in multiples of the `PM / ω_c` estimate.
pub const SCAN: [f64; 12] = [0.25, 0.5, 0.75, 0.9, 1.1, 1.25, 1.5, 2.0, 3.0, 4.0, 6.0, 8.0];
/// The largest delay searched (s): what a scenario's `input_delay` accepts.
pub const MAX_DELAY: f64 = 1.0;

/// Where the delay is added.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DelayAt {
    /// The plant input.
    Input,
    /// One measurement channel.
    Sensor(usize),
}

/// The delay-augmented loop of one break point.
pub struct DelayLoop<'a> {
    /// The continuous model of the plant with its hardware.
    pub cont: &'a Continuous,
    /// The controller.
    pub ctrl: &'a ControllerJacobian,
    /// The control period (s).
    pub ts: f64,
    /// The hardware's own delays.
    pub base: Delays,
    /// Where the margin's delay is added.
    pub at: DelayAt,
}

impl DelayLoop<'_> {
    /// The delays with `tau` added at the break point.
    pub fn delays(&self, tau: f64) -> Delays {
        let mut d = self.base;
        match self.at {
            DelayAt::Input => d.input += tau,
            DelayAt::Sensor(c) => d.sensors[c] += tau,
        }
        d
    }

    /// The spectral radius of the closed loop with `tau` added, and its critical pole.
    pub fn radius(&self, tau: f64) -> Option<(f64, C64)> {
        let hw = self.cont.sample(self.ts, &self.delays(tau));
        let cl = super::breaks::closed_loop(&hw, self.ctrl);
        let ev = eigenvalues(&cl)?;
        ev.first().map(|p| (p.norm(), *p))
    }

    /// The exact delay margin `(s, frequency rad/s)` from the estimate `guess` (s), or
    /// `None` (unstable without delay, no estimate, or stable up to [`MAX_DELAY`]).
    pub fn margin(&self, guess: Option<f64>) -> Option<(f64, f64)> {
        self.margin_from(self.radius(0.0)?, guess)
    }

    /// [`DelayLoop::margin`] given [`DelayLoop::radius`] at `tau = 0` (the closed loop's
    /// spectral radius and critical pole, when the caller has them already).
    pub fn margin_from(&self, radius0: (f64, C64), guess: Option<f64>) -> Option<(f64, f64)> {
        let (r0, _) = radius0;
        if r0 >= 1.0 {
            return None;
        }
        let guess = guess.filter(|g| g.is_finite() && *g > 0.0)?;
        let f = |tau: f64| self.radius(tau).map(|(r, p)| (r - 1.0, p));
        let (mut lo, mut flo) = (0.0, r0 - 1.0);
        let mut hi = None;
        for k in SCAN {
            let tau = (k * guess).min(MAX_DELAY);
            let (v, p) = f(tau)?;
            if v >= 0.0 {
                hi = Some((tau, v, p));
                break;
            }
            (lo, flo) = (tau, v);
            if tau >= MAX_DELAY {
                break;
            }
        }
        let (mut hi, mut fhi, mut pole) = hi?;
        // Illinois: regula falsi, halving the weight of an end point kept twice
        let mut side = 0i8;
        for _ in 0..200 {
            if hi - lo <= 1e-11 * hi {
                break;
            }
            let mut t = (lo * fhi - hi * flo) / (fhi - flo);
            if !(t > lo && t < hi) {
                t = 0.5 * (lo + hi);
            }
            let (v, p) = f(t)?;
            if v >= 0.0 {
                (hi, fhi, pole) = (t, v, p);
                if side == 1 {
                    flo *= 0.5;
                }
                side = 1;
            } else {
                (lo, flo) = (t, v);
                if side == -1 {
                    fhi *= 0.5;
                }
                side = -1;
            }
        }
        Some((hi, pole.arg().abs() / self.ts))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{DMatrix, DVector, RowDVector};

    /// The integrator `x' = k w` under `u(k) = -x(k)` with an input delay `θ < Ts`:
    /// `x(k+1) = x - k (Ts - θ) x(k) - k θ x(k-1)`, characteristic `z² - (1 - k (Ts - θ)) z
    /// + k θ`, whose complex roots reach the unit circle at `k θ = 1`: the exact margin
    /// is `1 / k` (here 6.67 ms), where the continuous loop's is `π / (2k)` (10.5 ms) and
    /// the discrete loop's `PM / ω_c` about 7.3 ms.
    #[test]
    fn integrator_loop_has_the_closed_form() {
        let (k, ts) = (150.0, 0.01);
        let cont = Continuous {
            a: DMatrix::zeros(1, 1),
            b: DVector::from_element(1, k),
            taps: [0, 0, 0],
            names: vec![("x".into(), "-".into())],
            full: None,
        };
        // the controller: no state, u = -alpha
        let ctrl = ControllerJacobian {
            indices: vec![],
            fs: DMatrix::zeros(0, 0),
            fx: DMatrix::zeros(0, 3),
            gs: RowDVector::zeros(0),
            gx: RowDVector::from_row_slice(&[-1.0, 0.0, 0.0]),
            residual: 0.0,
        };
        let dl = DelayLoop { cont: &cont, ctrl: &ctrl, ts, base: Delays::default(), at: DelayAt::Input };
        let (dm, w) = dl.margin(Some(0.0073)).unwrap();
        assert!((dm - 1.0 / k).abs() < 1e-12, "{dm}");
        // the critical pair at z = e^{±jφ}, cos φ = (1 - k (Ts - θ)) / 2
        let phi = ((1.0 - k * (ts - 1.0 / k)) / 2.0).acos();
        assert!((w - phi / ts).abs() < 1e-6, "{w} vs {}", phi / ts);
        // the same delay at the sensor of the only channel: the same loop
        let ds = DelayLoop { at: DelayAt::Sensor(0), ..dl };
        let (dms, _) = ds.margin(Some(0.0073)).unwrap();
        assert!((dms - dm).abs() < 1e-9, "{dms} vs {dm}");
    }
}
