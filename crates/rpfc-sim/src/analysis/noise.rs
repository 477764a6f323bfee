//! The linear prediction of the command's and the fin rate's RMS from the measurement
//! noise: the scenario's `[noise]` levels, white, one sample per control period, added to
//! each measurement the controller receives (the standard deviations the controller gets,
//! [`crate::controllers::ControllerKind::noise_std`]).
//!
//! With the closed loop `z(k+1) = A z + Σ_j b_j n_j(k)` ([`super::breaks::Assembled`]),
//! the command `u = C_u z + Σ_j G_j n_j` and unit-variance noises, the stationary
//! covariance of `z` from channel `j` alone solves `P_j = A P_j A' + b_j b_j'` (doubling:
//! `P <- P + A P A'`, `A <- A²`). Then, per channel and in total (the channels are
//! independent, their variances add):
//! * `Var u = σ_j² (C_u P_j C_u' + G_j²)`;
//! * the fin rate `delta'(t)` over the continuous time, `delta'(t_k + s) = e_δ' (A_c x_c(t) +
//!   B_c w(t))` with `x_c(t)` from the period's exact map ([`super::sampled::Continuous::within`]),
//!   is linear in `z(k)` and `n(k)`; its mean square over a period is the average of
//!   `v(s)' [P, 0; 0, I] v(s)` over `s` (8-point Gauss-Legendre on each piece between
//!   the input's switching times).
//!
//! RMS values are of the noise-driven fluctuation around the operating point (deg, deg/s);
//! `null` when the closed loop is unstable (the variance grows without bound).

use nalgebra::{DMatrix, DVector, RowDVector};
use serde::Serialize;

use super::breaks::Assembled;
use super::sampled::{Continuous, Delays};

/// One channel's share.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ChannelNoise {
    /// The noise's standard deviation (deg, deg/s, deg).
    pub std: f64,
    /// RMS of the command from this noise (deg).
    pub u_rms_deg: f64,
    /// RMS of the fin rate from this noise (deg/s).
    pub fin_rate_rms_deg_s: f64,
    /// RMS of the command per unit standard deviation of this noise (the noise gain).
    pub u_rms_per_std: f64,
    /// RMS of the fin rate per unit standard deviation of this noise.
    pub fin_rate_rms_per_std: f64,
}

/// Per measurement channel.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct BySensor {
    /// Angle-of-attack noise.
    pub alpha: ChannelNoise,
    /// Pitch-rate noise.
    pub q: ChannelNoise,
    /// Fin-position noise.
    pub delta: ChannelNoise,
}

/// The prediction (`margins.json` `noise`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct NoisePrediction {
    /// The noise's sample period: the control period (s).
    pub sample_period_s: f64,
    /// RMS of the command, all noises (deg).
    pub u_rms_deg: f64,
    /// RMS of the fin rate over continuous time, all noises (deg/s).
    pub fin_rate_rms_deg_s: f64,
    /// Each channel's share.
    pub by_sensor: BySensor,
}

/// `Σ_k A^k Q_j A'^k` for each `Q_j = b_j b_j'`, or `None` when `A` is not stable.
pub fn lyapunov(a: &DMatrix<f64>, b: &[DVector<f64>]) -> Option<Vec<DMatrix<f64>>> {
    let mut p: Vec<DMatrix<f64>> = b.iter().map(|b| b * b.transpose()).collect();
    let mut ak = a.clone();
    for _ in 0..64 {
        let norm = ak.norm();
        if !norm.is_finite() {
            return None;
        }
        let mut grown = 0.0_f64;
        for pj in &mut p {
            let add = &ak * &*pj * ak.transpose();
            let g = add.norm() / (1.0 + pj.norm());
            if !g.is_finite() {
                return None;
            }
            grown = grown.max(g);
            *pj += add;
        }
        if grown < 1e-16 {
            return Some(p);
        }
        ak = &ak * &ak;
    }
    None
}

/// Gauss-Legendre nodes and weights on [0, 1] (8 points).
#[allow(clippy::excessive_precision)]
const GAUSS: [(f64, f64); 8] = [
    (0.019855071751231856, 0.05061426814518813),
    (0.10166676129318664, 0.11119051722668724),
    (0.2372337950418355, 0.15685332293894363),
    (0.4082826787521751, 0.18134189168918099),
    (0.5917173212478249, 0.18134189168918099),
    (0.7627662049581645, 0.15685332293894363),
    (0.8983332387068134, 0.11119051722668724),
    (0.9801449282487681, 0.05061426814518813),
];

/// The prediction for the noises `std` (per channel) on the loop `asm` whose plant with
/// hardware is `cont` with the delays `delays`; `None` for an unstable closed loop.
pub fn predict(asm: &Assembled, cont: &Continuous, delays: &Delays, std: [f64; 3]) -> Option<NoisePrediction> {
    let acl = asm.closed_loop();
    let b: Vec<DVector<f64>> = (0..3).map(|j| asm.noise_input(j)).collect();
    let p = lyapunov(&acl, &b)?;
    let (cu, gu) = asm.command();
    let (nh, n) = (asm.nh(), acl.nrows());
    let ts = asm.dt;
    let u_var: Vec<f64> = (0..3).map(|j| (&cu * &p[j] * cu.transpose())[(0, 0)] + gu[j] * gu[j]).collect();
    // the fin rate at t_k + s: v_z(s)' z + v_n(s)' n
    let d = super::hardware::ContinuousModel::DELTA;
    let arow = cont.a.row(d).into_owned();
    let bd = cont.b[d];
    let mut pieces = vec![0.0];
    pieces.extend(cont.switches(ts, delays));
    pieces.push(ts);
    let switches = cont.switches(ts, delays);
    let mut rate_ms = [0.0; 3];
    for w in pieces.windows(2) {
        let (s0, s1) = (w[0], w[1]);
        for (x, wt) in GAUSS {
            let s = s0 + (s1 - s0) * x;
            let (xm, ym) = cont.within(ts, delays, s);
            // x_c(t) = X h + Y u(k): delta' = arow (X h + Y u) + bd w(t), w(t) the command applied
            let mut vz = RowDVector::zeros(n);
            let xh = &arow * &xm;
            for j in 0..nh {
                vz[j] = xh[j];
            }
            let mut on_u = (&arow * &ym)[0];
            // the command applied at t: the line entry or u(k) itself
            match applied_at(cont, ts, delays, s, &switches) {
                Applied::Current => on_u += bd,
                Applied::Line(i) => vz[i] += bd,
            }
            let vz = vz + cu.clone() * on_u;
            for j in 0..3 {
                let v = (&vz * &p[j] * vz.transpose())[(0, 0)] + (on_u * gu[j]).powi(2);
                rate_ms[j] += wt * (s1 - s0) / ts * v;
            }
        }
    }
    let ch = |j: usize| {
        let (ug, rg) = (u_var[j].max(0.0).sqrt(), rate_ms[j].max(0.0).sqrt());
        ChannelNoise {
            std: std[j],
            u_rms_deg: std[j] * ug,
            fin_rate_rms_deg_s: std[j] * rg,
            u_rms_per_std: ug,
            fin_rate_rms_per_std: rg,
        }
    };
    let by = BySensor { alpha: ch(0), q: ch(1), delta: ch(2) };
    let all = [by.alpha, by.q, by.delta];
    let total = |f: fn(&ChannelNoise) -> f64| all.iter().map(|c| f(c).powi(2)).sum::<f64>().sqrt();
    let out = NoisePrediction {
        sample_period_s: ts,
        u_rms_deg: total(|c| c.u_rms_deg),
        fin_rate_rms_deg_s: total(|c| c.fin_rate_rms_deg_s),
        by_sensor: by,
    };
    [out.u_rms_deg, out.fin_rate_rms_deg_s].iter().all(|v| v.is_finite()).then_some(out)
}

enum Applied {
    Current,
    Line(usize),
}

/// Which command reaches the plant at `t_k + s`: `u(k - m)` (the command itself when `m =
/// 0`), or before the switch `u(k - m - 1)`.
fn applied_at(cont: &Continuous, ts: f64, d: &Delays, s: f64, switches: &[f64]) -> Applied {
    let (m, _) = super::sampled::split(d.input, ts);
    let nc = cont.a.nrows();
    let before = switches.first().is_some_and(|&th| s < th);
    match (m, before) {
        (0, false) => Applied::Current,
        (m, false) => Applied::Line(nc + m - 1),
        (m, true) => Applied::Line(nc + m),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `x(k+1) = a x + b n`: the stationary variance `b² / (1 - a²)`.
    #[test]
    fn scalar_lyapunov() {
        let a = DMatrix::from_element(1, 1, 0.9);
        let p = lyapunov(&a, &[DVector::from_element(1, 2.0)]).unwrap();
        assert!((p[0][(0, 0)] - 4.0 / (1.0 - 0.81)).abs() < 1e-9);
        assert!(lyapunov(&DMatrix::from_element(1, 1, 1.01), &[DVector::from_element(1, 1.0)]).is_none());
    }
}
