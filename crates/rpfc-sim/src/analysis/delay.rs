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
//! 2. scan `τ` at [`SCAN`] times the estimate `PM / ω_c` (0.98, 1.02, 1.1, ... 8) until
//!    `ρ >= 1` (no gain crossing: no estimate, no margin, the delay cannot destabilize the
//!    loop); if the loop is already unstable at the first point, down at [`SCAN_BELOW`]
//!    times the estimate (0.9 ... 0.25, then 0) to the first stable point;
//! 3. between the last stable and the first unstable point, the root of `ρ(τ) = 1` by
//!    the Illinois variant of regula falsi ([`super::roots`]) to a relative width of
//!    1e-11 (or an exact `ρ = 1`).
//!
//! The scan starts 2 % either side of the estimate because the exact margin is close to
//! it: over the sweep of fig2 (4 controllers, alpha -15..15, the corners; 6620 loops) the
//! ratio exact / estimate is 0.990 to 1.056. It assumes, as the estimate does, that the
//! delay first destabilizes the loop near a gain crossing: a loop that a delay well below
//! the estimate destabilizes and a larger one stabilizes again (an interval of unstable
//! delays below 0.98 x the estimate) is not searched for. (Until session 13 the scan
//! started at 0.25 x the estimate, which only sampled such an interval at three points.)
//!
//! The reported frequency is that of the critical pole on the unit circle, `|arg p| /
//! Ts`. The check: at that frequency the delay-augmented loop's response is -1
//! (the tests).

use super::linearize::ControllerJacobian;
use super::sampled::{Continuous, Delays, Pieces};
use super::statespace::{eigenvalues, C64};
use std::cell::RefCell;

/// The scan, in multiples of the `PM / ω_c` estimate: the first bracket is 2 % either side
/// of it (the exact margin is within 1 % of the estimate at most of fig2's points).
pub const SCAN: [f64; 10] = [0.98, 1.02, 1.1, 1.25, 1.5, 2.0, 3.0, 4.0, 6.0, 8.0];
/// Below the estimate, when the loop is unstable at its first scan point.
pub const SCAN_BELOW: [f64; 4] = [0.9, 0.75, 0.5, 0.25];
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
    /// The pieces of the period discretized so far (a delay search changes one or two).
    pieces: RefCell<Pieces>,
}

impl<'a> DelayLoop<'a> {
    /// The loop of `cont` under `ctrl` at the period `ts`, with the hardware's delays
    /// `base`, the margin's delay added `at`.
    pub fn new(cont: &'a Continuous, ctrl: &'a ControllerJacobian, ts: f64, base: Delays, at: DelayAt) -> Self {
        Self { cont, ctrl, ts, base, at, pieces: RefCell::default() }
    }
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
        let hw = self.cont.sample_with(self.ts, &self.delays(tau), &mut self.pieces.borrow_mut());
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
        let (mut hi, mut below) = (None, true);
        for k in SCAN {
            let tau = (k * guess).min(MAX_DELAY);
            let (v, p) = f(tau)?;
            if v >= 0.0 {
                hi = Some((tau, v, p));
                break;
            }
            (lo, flo, below) = (tau, v, false);
            if tau >= MAX_DELAY {
                break;
            }
        }
        let (mut hi, mut fhi, mut pole) = hi?;
        if below {
            // unstable at the first point: the largest stable point below it
            for k in SCAN_BELOW {
                let tau = (k * guess).min(MAX_DELAY);
                let (v, p) = f(tau)?;
                if v < 0.0 {
                    (lo, flo) = (tau, v);
                    break;
                }
                (hi, fhi, pole) = (tau, v, p);
            }
        }
        let root = super::roots::illinois((lo, flo), (hi, fhi), 1e-11, f)?;
        let (hi, pole) = (root.b, root.at_b.unwrap_or(pole));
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
        let dl = DelayLoop::new(&cont, &ctrl, ts, Delays::default(), DelayAt::Input);
        let (dm, w) = dl.margin(Some(0.0073)).unwrap();
        assert!((dm - 1.0 / k).abs() < 1e-12, "{dm}");
        // the estimate 9 % high: unstable at its first scan point, the bracket from below;
        // an estimate three times too high or seven times too low finds the same margin
        for guess in [0.02, 0.001] {
            let (g, _) = dl.margin(Some(guess)).unwrap();
            assert!((g - 1.0 / k).abs() < 1e-12, "{guess}: {g}");
        }
        // the critical pair at z = e^{±jφ}, cos φ = (1 - k (Ts - θ)) / 2
        let phi = ((1.0 - k * (ts - 1.0 / k)) / 2.0).acos();
        assert!((w - phi / ts).abs() < 1e-6, "{w} vs {}", phi / ts);
        // the same delay at the sensor of the only channel: the same loop
        let ds = DelayLoop { at: DelayAt::Sensor(0), ..dl };
        let (dms, _) = ds.margin(Some(0.0073)).unwrap();
        assert!((dms - dm).abs() < 1e-9, "{dms} vs {dm}");
    }
}
