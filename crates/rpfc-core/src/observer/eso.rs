//! Linear extended state observer (ESO) of order 4 on the angle of attack, for IOL + ESO.
//!
//! Neglecting the small `b1 delta` path, alpha has relative degree 3 from `u`:
//! `alpha''' = F + b0 u` with `b0 = b2 / tau` (nominal) and `F` the "total disturbance"
//! (all the rest of the dynamics, uncertainty and disturbances included). With
//! `z = [alpha, alpha', alpha'', F]` the observer is
//!
//! ```text
//! z1' = z2 + β1 e,  z2' = z3 + β2 e,  z3' = z4 + b0 u + β3 e,  z4' = β4 e,  e = y - z1
//! ```
//! with all four observer poles at `-ω_o`: `β = [4 ω_o, 6 ω_o², 4 ω_o³, ω_o⁴]` (Gao's
//! bandwidth parametrization).
//!
//! Discretization: a discrete-time ESO in current-estimator form (Miklosovic & Gao),
//! exact for the chain of integrators with `u` held over the period:
//!
//! ```text
//! predict:  z⁻(k) = Φ z(k-1) + Γ u(k-1)      Φ = e^{A Ts}, Γ = ∫ e^{A t} dt B
//! correct:  z(k)  = z⁻(k) + L (y(k) - z1⁻(k))
//! ```
//! with `L` placing all four poles of the error dynamics `(I - L C) Φ` at
//! `z = e^{-ω_o Ts}`, the discrete image of the continuous design (Ackermann's formula).
//! The estimate used at `k` therefore already contains `y(k)`. The computation runs in
//! the scaled coordinates `w_i = z_i Ts^(i-1)`, where `Φ` has O(1) entries.
//! (Forward Euler of the continuous observer is unstable at `ω_o Ts = 1`.)
//!
//! # Missed samples: the clock keeps running
//! The observer is a fixed-rate design (`Φ`, `Γ`, `L` are those of `Ts`). When its caller
//! skips periods (a rejected measurement, on which the controller holds its command),
//! [`Eso::advance`] advances the estimate by the number `n` of periods elapsed since the
//! last valid sample: `n - 1` pure predictions with the held command (no measurement to
//! correct them with), then the usual predict + correct. The `m = n - 1` predictions are
//! the exact solution of the model over `m Ts` with `u` held, in closed form (bounded
//! work whatever the gap), in the scaled coordinates with `e = w4 + b0 Ts³ u`:
//!
//! ```text
//! w1 += m w2 + m²/2 w3 + m³/6 e,   w2 += m w3 + m²/2 e,   w3 += m e,   w4 unchanged
//! ```
//! (`Φ^m` and `Σ Φ^i Γ` of the chain of integrators.) Before, the estimate stayed where
//! it was at the last valid sample while the airframe moved on: its clock slipped a
//! period, and one NaN at 7 s on fig2 made IOL + ESO's command jump from -3.1 to
//! -12.7 deg. A prediction that overflows (an absurdly long gap) restarts the observer
//! from the measurement, as at the first sample. The caller (the IOL + ESO controller)
//! keeps the time and counts the timing faults (see [`crate::observer::clock`]).

// Indices below are loop variables bounded by the fixed 4x4 / 4x2 / 6x6 sizes.
#![allow(clippy::indexing_slicing)]

use nalgebra::{SMatrix, SVector};

use crate::error::{positive, ParamError};
use crate::linalg::solve;
use crate::math::exp;

/// ESO parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EsoParams {
    /// Observer bandwidth ω_o (rad/s): all four poles at -ω_o.
    pub bandwidth: f64,
    /// Input gain `b0` (deg/s³ per deg).
    pub b0: f64,
    /// Update period (s).
    pub ts: f64,
}

/// The ESO. `Copy`; no heap.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Eso {
    params: EsoParams,
    /// Φ in scaled coordinates.
    phi: SMatrix<f64, 4, 4>,
    /// Γ in scaled coordinates.
    gamma: SVector<f64, 4>,
    /// Correction gain L in scaled coordinates.
    gain: SVector<f64, 4>,
    /// Ts^(i-1): w_i = z_i scale_i.
    scale: [f64; 4],
    /// Scaled estimate.
    w: SVector<f64, 4>,
    started: bool,
}

impl Eso {
    /// A new observer (estimates zero until the first measurement initializes `z1`).
    pub fn new(params: EsoParams) -> Result<Self, ParamError> {
        let w = positive("iol_eso.observer_bandwidth", params.bandwidth)?;
        let ts = positive("control_period", params.ts)?;
        if !params.b0.is_finite() || params.b0 == 0.0 {
            return Err(ParamError { field: "iol_eso.b0", value: params.b0, expected: "a finite non-zero number" });
        }
        // scaled chain of integrators: w = [z1, z2 Ts, z3 Ts², z4 Ts³]
        let phi = SMatrix::<f64, 4, 4>::new(
            1.0,
            1.0,
            0.5,
            1.0 / 6.0, //
            0.0,
            1.0,
            1.0,
            0.5, //
            0.0,
            0.0,
            1.0,
            1.0, //
            0.0,
            0.0,
            0.0,
            1.0,
        );
        let gamma = Self::input_column(params.b0, ts);
        // Ackermann for the pair (Φ, C Φ): L = p(Φ) O^-1 e4, p(s) = (s - λ)^4
        let lambda = exp(-w * ts);
        let c = nalgebra::RowSVector::<f64, 4>::new(1.0, 0.0, 0.0, 0.0);
        let c1 = c * phi;
        let obs = SMatrix::<f64, 4, 4>::from_rows(&[c1, c1 * phi, c1 * phi * phi, c1 * phi * phi * phi]);
        let shifted = phi - SMatrix::<f64, 4, 4>::identity() * lambda;
        let p_phi = shifted * shifted * shifted * shifted;
        let bad = ParamError {
            field: "iol_eso.observer_bandwidth",
            value: w,
            expected: "a bandwidth whose discrete observer gain is finite",
        };
        let oinv_e4 = solve(&obs, &SVector::<f64, 4>::new(0.0, 0.0, 0.0, 1.0)).ok_or(bad)?;
        let gain = p_phi * oinv_e4;
        if !crate::linalg::all_finite(&gain) {
            return Err(bad);
        }
        let scale = [1.0, ts, ts * ts, ts * ts * ts];
        Ok(Self { params, phi, gamma, gain, scale, w: SVector::zeros(), started: false })
    }

    /// Advance one period with the command held since the last update and the newest
    /// measurement `y` (deg). Non-finite inputs are ignored.
    pub fn update(&mut self, y: f64, u_prev: f64) -> [f64; 4] {
        self.advance(1, y, u_prev)
    }

    /// Advance `periods` control periods (at least one) since the last update, the
    /// command `u_prev` held over them, and correct with the newest measurement `y` (deg):
    /// `periods - 1` pure predictions, then predict + correct (see the module docs).
    /// Non-finite inputs are ignored (nothing advances).
    pub fn advance(&mut self, periods: u32, y: f64, u_prev: f64) -> [f64; 4] {
        if !y.is_finite() || !u_prev.is_finite() {
            return self.estimate();
        }
        if !self.started {
            self.w = SVector::from([y, 0.0, 0.0, 0.0]);
            self.started = true;
            return self.estimate();
        }
        if periods > 1 {
            let ahead = self.predict(periods - 1, u_prev);
            if !crate::linalg::all_finite(&ahead) {
                self.w = SVector::from([y, 0.0, 0.0, 0.0]);
                return self.estimate();
            }
            self.w = ahead;
        }
        let pred = self.phi * self.w + self.gamma * u_prev;
        let next = pred + self.gain * (y - pred.x);
        if crate::linalg::all_finite(&next) {
            self.w = next;
        }
        self.estimate()
    }

    /// The scaled estimate predicted `m` periods ahead with `u` held, no correction:
    /// `Φ^m w + Σ_{i<m} Φ^i Γ u` in closed form.
    fn predict(&self, m: u32, u: f64) -> SVector<f64, 4> {
        let m = m as f64;
        let (m2, m3) = (m * m / 2.0, m * m * m / 6.0);
        let w = self.w;
        // Γ = b0 Ts³ [1/6, 1/2, 1, 0]: its third entry is b0 Ts³
        let e = w.w + self.gamma.z * u;
        SVector::<f64, 4>::new(w.x + m * w.y + m2 * w.z + m3 * e, w.y + m * w.z + m2 * e, w.z + m * e, w.w)
    }

    /// `[alpha, alpha', alpha'', F]` estimates (deg, deg/s, deg/s², deg/s³).
    pub fn estimate(&self) -> [f64; 4] {
        let s = &self.scale;
        [self.w.x, self.w.y / s[1], self.w.z / s[2], self.w.w / s[3]]
    }

    /// Use the input gain `b0` from now on (gain scheduling; the estimate carries over).
    /// Returns `false` (and keeps the old gain) for a `b0` that is not finite and non-zero.
    pub fn set_b0(&mut self, b0: f64) -> bool {
        if !b0.is_finite() || b0 == 0.0 {
            return false;
        }
        let ts = self.params.ts;
        self.gamma = Self::input_column(b0, ts);
        self.params.b0 = b0;
        true
    }

    /// Re-design the observer for the bandwidth `w` (rad/s) from now on (gain scheduling:
    /// the estimate is kept, the correction gain recomputed as in [`new`](Self::new),
    /// bounded and allocation-free). An error (the observer unchanged) for a bandwidth
    /// [`new`](Self::new) refuses.
    pub fn set_bandwidth(&mut self, w: f64) -> Result<(), ParamError> {
        let fresh = Self::new(EsoParams { bandwidth: w, ..self.params })?;
        self.gain = fresh.gain;
        self.params.bandwidth = w;
        Ok(())
    }

    /// Γ in scaled coordinates for `b0` and `ts`.
    fn input_column(b0: f64, ts: f64) -> SVector<f64, 4> {
        SVector::<f64, 4>::new(1.0 / 6.0, 0.5, 1.0, 0.0) * (b0 * ts * ts * ts)
    }

    /// The parameters.
    pub fn params(&self) -> &EsoParams {
        &self.params
    }

    /// The estimate in the scaled coordinates the observer runs in,
    /// `w = [z1, z2 Ts, z3 Ts^2, z4 Ts^3]` (deg), or `None` before the first measurement.
    pub fn export_state(&self) -> Option<[f64; 4]> {
        self.started.then(|| [self.w.x, self.w.y, self.w.z, self.w.w])
    }

    /// Set the scaled estimate exported by [`export_state`](Self::export_state) (the
    /// caller checks that it is finite); the observer counts as started.
    pub fn import_state(&mut self, w: &[f64; 4]) {
        self.w = SVector::from(*w);
        self.started = true;
    }

    /// Forget the past.
    pub fn reset(&mut self) {
        self.w = SVector::zeros();
        self.started = false;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// On the exact chain alpha''' = F + b0 u with constant F, the ESO converges to the
    /// true state and F.
    #[test]
    fn converges_on_a_triple_integrator() {
        let ts = 0.01;
        let b0 = -1310.9;
        let mut eso = Eso::new(EsoParams { bandwidth: 100.0, b0, ts }).unwrap();
        let f = 250.0;
        let mut x = [0.0_f64; 3];
        let mut u = 0.0;
        let h = 1e-4;
        for k in 0..300 {
            let t = k as f64 * ts;
            let est = eso.update(x[0], u);
            if t > 2.0 {
                assert!((est[0] - x[0]).abs() < 1e-4 * (1.0 + x[0].abs()), "{est:?} {x:?}");
                assert!((est[3] - f).abs() < 1e-2 * f, "F estimate {}", est[3]);
            }
            u = 0.1 * (3.0 * t).sin();
            for _ in 0..100 {
                // exact enough: explicit Euler at 1e-4 with a smooth input
                let acc = f + b0 * u;
                x = [x[0] + h * x[1], x[1] + h * x[2], x[2] + h * acc];
            }
        }
    }

    /// The closed-form prediction over m periods is Φ^m w + Σ Φ^i Γ u, the matrices
    /// multiplied out.
    #[test]
    fn closed_form_prediction_is_the_matrix_power() {
        let mut eso = Eso::new(EsoParams { bandwidth: 100.0, b0: -1310.9, ts: 0.01 }).unwrap();
        eso.import_state(&[1.5, -0.3, 0.02, 0.004]);
        let u = 2.5;
        for m in [1u32, 2, 3, 7, 40] {
            let mut w = eso.w;
            for _ in 0..m {
                w = eso.phi * w + eso.gamma * u;
            }
            let p = eso.predict(m, u);
            assert!((p - w).abs().max() < 1e-12 * (1.0 + w.abs().max()), "m {m}: {p} vs {w}");
        }
    }

    /// The exact chain (alpha, alpha', alpha'') under `F + b0 u` constant over `dt`.
    fn chain(x: [f64; 3], f: f64, b0: f64, u: f64, dt: f64) -> [f64; 3] {
        let a = f + b0 * u;
        [
            x[0] + dt * x[1] + dt * dt / 2.0 * x[2] + dt * dt * dt / 6.0 * a,
            x[1] + dt * x[2] + dt * dt / 2.0 * a,
            x[2] + dt * a,
        ]
    }

    /// One skipped update on the exact chain with constant F and the command held over
    /// each period: advancing the two periods keeps the estimate on the trajectory (error
    /// as small as without the skip); treating the late sample as one period (the clock
    /// slipping, the code before the fix) does not.
    #[test]
    fn a_skipped_update_stays_on_the_trajectory() {
        let (ts, b0, f) = (0.01, -1310.9, 250.0);
        let params = EsoParams { bandwidth: 100.0, b0, ts };
        let mut x = [0.0_f64; 3];
        let mut u = 0.0;
        let (mut eso, mut slipped) = (Eso::new(params).unwrap(), Eso::new(params).unwrap());
        let skip = 200usize;
        let (mut worst, mut worst_slipped) = (0.0_f64, 0.0_f64);
        let mut periods = 1;
        for k in 0..260usize {
            let t = k as f64 * ts;
            if k == skip {
                // the sample is lost: the command is held, the observer not called
                periods = 2;
            } else {
                let est = eso.advance(periods, x[0], u);
                let est_slipped = slipped.update(x[0], u);
                if k > skip {
                    worst = worst.max((est[0] - x[0]).abs());
                    worst_slipped = worst_slipped.max((est_slipped[0] - x[0]).abs());
                } else if k > 150 {
                    // converged before the skip: on the trajectory
                    assert!((est[0] - x[0]).abs() < 1e-9 * (1.0 + x[0].abs()), "{est:?} {x:?}");
                    assert!((est[3] - f).abs() < 1e-6 * f, "F estimate {}", est[3]);
                }
                periods = 1;
                u = 0.1 * libm::sin(3.0 * t);
            }
            x = chain(x, f, b0, u, ts);
        }
        assert!(worst < 1e-9 * (1.0 + x[0].abs()), "error after the skip {worst}");
        assert!(worst_slipped > 1e-3, "the slipped clock was expected to lose the trajectory: {worst_slipped}");
    }

    #[test]
    fn an_absurd_gap_restarts_from_the_measurement() {
        let mut eso = Eso::new(EsoParams { bandwidth: 100.0, b0: -1310.9, ts: 0.01 }).unwrap();
        eso.import_state(&[1.0, 0.1, 1e100, 1e200]);
        let est = eso.advance(u32::MAX, 3.0, 1e300);
        assert_eq!(est, [3.0, 0.0, 0.0, 0.0]);
        assert_eq!(eso.advance(2, f64::NAN, 0.0), est);
    }
}
