//! The loop's frequency response measured on the nonlinear closed loop, the check of the
//! linearization.
//!
//! From the operating point, a small sine `d(k) = a sin(ω k Ts)` (deg), held over each
//! control period, is added to the controller's command at the plant input: the plant
//! receives `w = u + d`. After a warm-up, over a window of exactly `m` periods of the
//! sine (`ω = 2π m / (N Ts)`, `N` samples, so the discrete Fourier sums have no
//! leakage), the first harmonics `U(ω)` of `u - u*` and `W(ω)` of `w - u*` give the loop
//! broken at the injection point, `L = -U / W` (negative feedback: `u = -L w`).
//!
//! [`measure_at`] does the same at any SISO break point on the scenario's own closed
//! loop ([`crate::closed_loop`], its hardware included): a controller wrapper
//! ([`Injected`]) adds the sine to the command it returns or to the measurement it
//! receives.

use rpfc_core::{Controller, Measurement, Reference};

use super::breaks::BreakPoint;
use super::statespace::C64;
use super::trim::{advance, OperatingPoint};
use crate::closed_loop::{simulate_from, Sample, Start};
use crate::plant::Plant;
use crate::reference::{Interpolation, ReferenceSignal};
use crate::scenario::Scenario;
use crate::sensor::NoiseStream;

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

/// A controller with a signal injected at a break point: at the plant input, the
/// command it returns is its own plus `d(k)`; at a sensor, the measurement it receives on
/// that channel is the sensor's plus `d(k)`. The closed loop it is flown in
/// ([`crate::closed_loop::simulate_from`]) is the scenario's, with its hardware: the
/// injection measures the loop the nonlinear code flies, the check of the linear model
/// of the hardware. It also records the first harmonics over the window.
#[derive(Debug, Clone)]
pub struct Injected<C> {
    inner: C,
    at: BreakPoint,
    /// `d(k)` (deg or the channel's unit) as a function of the update index.
    amplitude: f64,
    omega_ts: f64,
    /// Updates before the window, and in it.
    warmup: usize,
    window: usize,
    k: usize,
    /// First harmonic of the loop's own signal and of the signal with the injection.
    own: C64,
    total: C64,
    /// The deviation gain applied at the break point (1: none).
    pub gain: f64,
    /// The operating point's value at the break point (the gain acts on the deviation).
    pub nominal: f64,
}

impl<C: Controller> Injected<C> {
    /// `inner` with the sine of `amplitude` at `omega` (rad/s) injected at `at` (a SISO
    /// break), harmonics over `window` updates after `warmup`.
    pub fn new(inner: C, at: BreakPoint, amplitude: f64, omega: f64, ts: f64, warmup: usize, window: usize) -> Self {
        Self {
            inner,
            at,
            amplitude,
            omega_ts: omega * ts,
            warmup,
            window,
            k: 0,
            own: C64::new(0.0, 0.0),
            total: C64::new(0.0, 0.0),
            gain: 1.0,
            nominal: 0.0,
        }
    }

    /// `L = -own / total` at the injection point.
    pub fn response(&self) -> C64 {
        -self.own / self.total
    }

    fn record(&mut self, own: f64, total: f64, phase: f64) {
        if self.k >= self.warmup && self.k < self.warmup + self.window {
            let e = C64::new(0.0, -phase).exp();
            self.own += e * own;
            self.total += e * total;
        }
    }
}

impl<C: Controller> Controller for Injected<C> {
    fn update(&mut self, t: f64, meas: &Measurement, reference: &dyn Reference) -> f64 {
        let phase = self.omega_ts * self.k as f64;
        let d = self.amplitude * phase.sin();
        let out = match self.at {
            BreakPoint::Sensor(c) => {
                let mut m = meas.to_vector();
                let own = m[c];
                let v = self.nominal + self.gain * (own - self.nominal) + d;
                m[c] = v;
                self.record(own, v, phase);
                self.inner.update(t, &Measurement::from_vector(&m), reference)
            }
            _ => {
                let own = self.inner.update(t, meas, reference);
                let w = self.nominal + self.gain * (own - self.nominal) + d;
                self.record(own, w, phase);
                w
            }
        };
        self.k += 1;
        out
    }
    fn reset(&mut self) {
        self.inner.reset();
    }
    fn telemetry(&self) -> rpfc_core::Telemetry {
        self.inner.telemetry()
    }
    fn schedule(&mut self, air: &rpfc_core::schedule::AirData) {
        self.inner.schedule(air);
    }
}

/// `L` at the SISO break `at`, measured on the scenario's nonlinear closed loop (its
/// hardware included, noise off) from the operating point `op`, with `cycles` periods of
/// the sine in the window (as [`measure`]).
pub fn measure_at(
    scenario: &Scenario,
    plant: &Plant,
    op: &OperatingPoint,
    at: BreakPoint,
    cycles: usize,
    inj: &Injection,
) -> C64 {
    let ts = scenario.control_period;
    let mut sc = scenario.clone();
    sc.duration = (inj.warmup + inj.window) as f64 * ts;
    sc.reference = ReferenceSignal::Table { points: vec![[0.0, op.alpha_c]], interpolation: Interpolation::Hold };
    let omega = inj.frequency(cycles, ts);
    let mut c = Injected::new(restored(op), at, inj.amplitude, omega, ts, inj.warmup, inj.window);
    let start = Start { x: op.x, u_before: op.u };
    let mut none: Option<Vec<Sample>> = None;
    simulate_from(&sc, plant, &mut c, &start, [0.0; 3], &mut NoiseStream::new(0, 0), &mut none);
    c.response()
}

/// The operating point's controller with its own (time-free) snapshot restored, so
/// that a run whose clock restarts at 0 counts its first call as the period after the
/// operating point's last.
pub fn restored(op: &OperatingPoint) -> crate::controllers::AnyController {
    use rpfc_core::control::InternalState;
    let mut controller = op.controller.clone();
    if let Some(s) = controller.export_state() {
        // its own snapshot: the layout matches, the import cannot fail
        let restored = controller.import_state(s.as_slice());
        debug_assert!(restored.is_ok(), "{restored:?}");
    }
    controller
}
