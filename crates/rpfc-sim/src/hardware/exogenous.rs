//! Exogenous inputs of the truth plant over one integration step: time-varying external
//! disturbances (`[disturbance] dN = { kind = ... }`) and a vertical gust (`[gust]`).
//!
//! Over each RK4 step `[t, t + h]` they are held: a disturbance signal at the step's
//! midpoint `t + h/2` (second-order accurate in `h`), added to the constant `Δd` of its
//! channel.
//!
//! # Gusts
//! A vertical gust `w_g` (m/s) changes the aerodynamic angle of attack by
//! `alpha_g = w_g / V` (rad, converted to deg). The plant's state `alpha` is the
//! aerodynamic angle (the one a vane measures and the forces depend on), so
//! `alpha = alpha_inertial + alpha_g` and the gust enters eq (1) as the rate `alpha_g'`
//! added to `alpha'` (the forces and moment then follow through `f1(alpha)`, `f2(alpha)`).
//! Over a step the rate is held at its exact mean `(alpha_g(t + h) - alpha_g(t)) / h`,
//! so that at every sample instant the state holds the gust's angle exactly.
//!
//! The Dryden form filter `H(s) = sigma sqrt(L / (pi V)) (1 + sqrt(3) T s) / (1 + T s)^2`,
//! `T = L / V`, is split as `sigma sqrt(T) [sqrt(3) / (1 + T s) + (1 - sqrt(3)) / (1 + T s)^2]`
//! driven by unit-intensity white noise (so that the output variance is `sigma^2`): two
//! cascaded lags `y1' = (n - y1) / T`, `y2' = (y1 - y2) / T`, `w = sigma sqrt(T) (sqrt(3) y1 +
//! (1 - sqrt(3)) y2)`, discretized exactly over `h` (transition `e^{A h}` and the process
//! noise covariance `Q_d = ∫ e^{A s} B B^T e^{A^T s} ds` in closed form, drawn through its
//! Cholesky factor), started in its stationary distribution. The one-sided PSD over
//! angular frequency is `Φ(ω) = sigma^2 (L / (pi V)) (1 + 3 (T ω)^2) / (1 + (T ω)^2)^2`;
//! its half-power frequency is `ω = sqrt(2 + sqrt(5)) / T ≈ 2.058 V / L`.

use super::settings::{DisturbanceSignal, Gust};
use crate::sensor::NoiseStream;

/// The gust's generator.
#[derive(Debug, Clone)]
enum GustState {
    Dryden {
        /// `[y1, y2]`.
        y: [f64; 2],
        /// `e^{-h/T}` and `(h/T) e^{-h/T}`.
        decay: f64,
        cross: f64,
        /// Cholesky factor of `Q_d`: `[l11, l21, l22]`.
        chol: [f64; 3],
        /// `sigma sqrt(T)` (m/s).
        gain: f64,
        noise: Box<NoiseStream>,
    },
    OneMinusCosine {
        amplitude: f64,
        length: f64,
        start: f64,
    },
}

/// The exogenous inputs of one run.
#[derive(Debug, Clone)]
pub struct Exogenous {
    signals: [Option<DisturbanceSignal>; 3],
    gust: Option<GustState>,
    /// `180 / (pi V)`: deg of alpha per m/s of gust.
    deg_per_mps: f64,
    /// `V` (m/s).
    speed: f64,
    /// `alpha_g` at the start of the current step (deg).
    alpha_g: f64,
}

impl Exogenous {
    /// The inputs of `signals` and `gust` at flight speed `speed` (m/s), with RK4 steps of
    /// `h` (s); the Dryden stream is `(seed, stream)` of the gust's own seed.
    pub fn new(
        signals: [Option<DisturbanceSignal>; 3],
        gust: Option<Gust>,
        speed: f64,
        h: f64,
        mut noise: NoiseStream,
    ) -> Self {
        let gust = gust.map(|g| match g {
            Gust::Dryden { sigma, length } => {
                let tc = length / speed;
                let a = h / tc;
                let e = (-a).exp();
                // Q_d for B = [1/T, 0], unit intensity, in closed form (x = s / T):
                // (1/T) ∫_0^a e^{-2x} [[1, x], [x, x^2]] dx
                let i0 = (1.0 - (-2.0 * a).exp()) / 2.0;
                let i1 = (1.0 - (-2.0 * a).exp() * (1.0 + 2.0 * a)) / 4.0;
                let i2 = (1.0 - (-2.0 * a).exp() * (1.0 + 2.0 * a + 2.0 * a * a)) / 4.0;
                let (q11, q21, q22) = (i0 / tc, i1 / tc, i2 / tc);
                let l11 = q11.sqrt();
                let l21 = if l11 > 0.0 { q21 / l11 } else { 0.0 };
                let l22 = (q22 - l21 * l21).max(0.0).sqrt();
                // stationary covariance of [y1, y2]: P = (1/(2T)) [[1, 1/2], [1/2, 1/2]]
                let (p11, p21, p22) = (0.5 / tc, 0.25 / tc, 0.25 / tc);
                let s11 = p11.sqrt();
                let s21 = p21 / s11;
                let s22 = (p22 - s21 * s21).max(0.0).sqrt();
                let (z1, z2) = (noise.standard_normal(), noise.standard_normal());
                GustState::Dryden {
                    y: [s11 * z1, s21 * z1 + s22 * z2],
                    decay: e,
                    cross: a * e,
                    chol: [l11, l21, l22],
                    gain: sigma * tc.sqrt(),
                    noise: Box::new(noise),
                }
            }
            Gust::OneMinusCosine { amplitude, length, start } => GustState::OneMinusCosine { amplitude, length, start },
        });
        let deg_per_mps = 180.0 / (std::f64::consts::PI * speed);
        let mut out = Self { signals, gust, deg_per_mps, speed, alpha_g: 0.0 };
        out.alpha_g = out.gust_angle(0.0);
        out
    }

    /// Whether there is anything to add (none: the plant is flown as without this).
    pub fn is_active(&self) -> bool {
        self.gust.is_some() || self.signals.iter().any(Option::is_some)
    }

    /// The gust angle `alpha_g` (deg) at time `t` for the deterministic gusts, or of the
    /// Dryden filter's current state.
    fn gust_angle(&self, t: f64) -> f64 {
        match &self.gust {
            None => 0.0,
            Some(GustState::Dryden { y, gain, .. }) => {
                gain * (3f64.sqrt() * y[0] + (1.0 - 3f64.sqrt()) * y[1]) * self.deg_per_mps
            }
            Some(GustState::OneMinusCosine { amplitude, length, start }) => {
                let s = self.speed * (t - start);
                if s <= 0.0 || s >= *length {
                    0.0
                } else {
                    amplitude / 2.0 * (1.0 - (2.0 * std::f64::consts::PI * s / length).cos()) * self.deg_per_mps
                }
            }
        }
    }

    /// The gust's vertical velocity now (m/s).
    pub fn gust_velocity(&self) -> f64 {
        self.alpha_g / self.deg_per_mps
    }

    /// Advance over the RK4 step `[t, t + h]` and return what it adds to
    /// `[Δd1, Δd2, Δd3]` over it.
    pub fn step(&mut self, t: f64, h: f64) -> [f64; 3] {
        let mid = t + h / 2.0;
        let mut extra = [0.0; 3];
        for (e, s) in extra.iter_mut().zip(&self.signals) {
            if let Some(s) = s {
                *e = s.value(mid);
            }
        }
        if self.gust.is_some() {
            if let Some(GustState::Dryden { y, decay, cross, chol, noise, .. }) = &mut self.gust {
                let (z1, z2) = (noise.standard_normal(), noise.standard_normal());
                let y1 = *decay * y[0] + chol[0] * z1;
                let y2 = *cross * y[0] + *decay * y[1] + chol[1] * z1 + chol[2] * z2;
                *y = [y1, y2];
            }
            let next = self.gust_angle(t + h);
            extra[0] += (next - self.alpha_g) / h;
            self.alpha_g = next;
        }
        extra
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_minus_cosine_integrates_to_its_angle() {
        let v = 947.6;
        let gust = Gust::OneMinusCosine { amplitude: 10.0, length: 200.0, start: 0.1 };
        let mut ex = Exogenous::new([None, None, None], Some(gust), v, 1e-3, NoiseStream::new(1, 0));
        let mut integral = 0.0;
        let mut peak: f64 = 0.0;
        for k in 0..400 {
            let t = k as f64 * 1e-3;
            integral += ex.step(t, 1e-3)[0] * 1e-3;
            peak = peak.max(ex.gust_velocity());
            // the integrated rate is the angle at every step's end
            let want = ex.gust_angle(t + 1e-3);
            assert!((integral - want).abs() < 1e-12, "{integral} vs {want}");
        }
        assert!((peak - 10.0).abs() < 0.01, "peak {peak}");
        assert!(integral.abs() < 1e-12, "the gust is over: {integral}");
    }

    #[test]
    fn signals_are_held_at_the_midpoint() {
        let sine = DisturbanceSignal::Sine { amplitude: 2.0, frequency: 1.0, phase: 0.0 };
        let mut ex = Exogenous::new([None, Some(sine.clone()), None], None, 947.6, 0.01, NoiseStream::new(1, 0));
        assert!(ex.is_active());
        let e = ex.step(0.2, 0.01);
        assert_eq!((e[0], e[2]), (0.0, 0.0));
        assert!((e[1] - sine.value(0.205)).abs() < 1e-12, "{e:?}");
    }
}
