//! The loop's frequency response measured on the nonlinear closed loop, the check of the
//! linearization.
//!
//! From the operating point, a small sine `d(k) = a sin(ω k Ts)` (deg), held over each
//! control period, is added to the controller's command at the plant input: the plant
//! receives `w = u + d`. After a warm-up, over a window of exactly `m` periods of the
//! sine (`ω = 2π m / (N Ts)`, `N` samples, so the discrete Fourier sums have no
//! leakage), the first harmonics `U(ω)` of `u - u*` and `W(ω)` of `w - u*` give the loop
//! broken at the injection point, `L = -U / W` (negative feedback: `u = -L w`).

use rpfc_core::{Controller, Measurement};

use super::statespace::C64;
use super::trim::{advance, OperatingPoint};
use crate::plant::Plant;
use crate::scenario::Scenario;

/// How the response is measured.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Injection {
    /// Sine amplitude at the plant input (deg).
    pub amplitude: f64,
    /// Samples flown before the window.
    pub warmup: usize,
    /// Samples in the window.
    pub window: usize,
}

impl Default for Injection {
    fn default() -> Self {
        Self { amplitude: 1e-3, warmup: 1500, window: 2000 }
    }
}

impl Injection {
    /// The frequency (rad/s) with exactly `cycles` periods in the window.
    pub fn frequency(&self, cycles: usize, ts: f64) -> f64 {
        2.0 * std::f64::consts::PI * cycles as f64 / (self.window as f64 * ts)
    }
}

/// `L(e^{j ω Ts})` measured on the nonlinear loop of `op` on `plant` with `cycles`
/// periods of the sine in the window (see the module documentation).
pub fn measure(scenario: &Scenario, plant: &Plant, op: &OperatingPoint, cycles: usize, inj: &Injection) -> C64 {
    let ts = scenario.control_period;
    let sub = scenario.substeps();
    let h = ts / sub as f64;
    let omega = inj.frequency(cycles, ts);
    let mut c = op.controller.clone();
    let alpha_c = op.alpha_c;
    let reference = move |_t: f64| alpha_c;
    let mut x = op.x;
    let (mut u_sum, mut w_sum) = (C64::new(0.0, 0.0), C64::new(0.0, 0.0));
    for k in 0..inj.warmup + inj.window {
        let t = op.t + k as f64 * ts;
        let u = c.update(t, &Measurement::from_vector(&x), &reference);
        let phase = omega * ts * k as f64;
        let w = u + inj.amplitude * phase.sin();
        x = advance(plant, &x, w, sub, h);
        if k >= inj.warmup {
            let e = C64::new(0.0, -phase).exp();
            u_sum += e * (u - op.u);
            w_sum += e * (w - op.u);
        }
    }
    -u_sum / w_sum
}
