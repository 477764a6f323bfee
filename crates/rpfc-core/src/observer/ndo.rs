//! Nonlinear disturbance observer (NDO), paper eqs (22)-(25).
//!
//! Model (eq 22): `x' = f(x) + g u + d`, with the nominal `f`, `g` of eq (23) and the lumped
//! disturbance `d` (deg/s, deg/s^2, deg/s). The continuous observer (eq 24) with
//! `p(x) = L x`, `L = diag(l1, l2, l3)` (eq 25; the paper: 20, 30, 40 1/s):
//!
//! ```text
//! z'    = -L z - L [f(x) + g u + L x]
//! d_hat = z + L x
//! ```
//! is, eliminating `z`, the first-order filter `d_hat' = L (d - d_hat)` of the true
//! disturbance `d = x' - f(x) - g u`.
//!
//! # Discretization (the trap PAPER-NOTES warns about)
//! Integrating `z` exactly over a period with `x` frozen is inconsistent with the `L x`
//! term: the observer then sees the state jump at each sample and `d_hat` is biased by
//! about `L Ts / 2` of `x'` (10 % for `l = 20`, `Ts = 0.01`). We discretize the
//! eliminated form consistently, once per control period `Ts`, from the two latest
//! measured states and the command held between them:
//!
//! ```text
//! d_s(k)     = (x(k) - x(k-1)) / Ts - (f(x(k-1)) + f(x(k))) / 2 - g u(k-1)
//! d_hat(k)   = a d_hat(k-1) + (1 - a) d_s(k),      a = e^{-L Ts} (per channel)
//! ```
//! `d_s` is the disturbance averaged over the last period (the finite difference is the
//! exact mean of `x'`; the trapezoid is a second-order mean of `f`), and the filter is the
//! exact zero-order-hold discretization of `d_hat' = L (d - d_hat)`. A constant
//! disturbance is therefore recovered exactly when the plant is at rest, with error
//! decaying as `e^{-l t}`, and a plant in steady sinusoidal motion gives an unbiased
//! estimate (error O(Ts^2)). The forward-Euler scheme suggested by PAPER-NOTES is the same
//! filter with `a = 1 - l Ts` and `f(x(k-1))` in place of the trapezoid.
//!
//! The first update only stores the state (`d_hat = 0` until a period has passed).
//! Non-finite inputs are ignored (the estimate is held).
//!
//! # Time between samples (a dropped sample)
//! [`Ndo::update`] is the fixed-rate form: one period `Ts` since the previous update.
//! [`Ndo::update_at`], what the controllers call, takes the sample's time `t` and uses
//! the time `dt` elapsed since the last *valid* sample (the observer's
//! [`SampleClock`]): after a rejected sample (a non-finite measurement, on which the
//! controller holds its command) the next valid one is differenced over the true `dt`,
//!
//! ```text
//! d_s(k)   = (x(k) - x(j)) / dt - (f(x(j)) + f(x(k))) / 2 - g u(j),     dt = t(k) - t(j)
//! d_hat(k) = e^{-L dt} d_hat(j) + (1 - e^{-L dt}) d_s(k)
//! ```
//! with `j` the last valid sample. This is still the exact mean of `x'` over the gap and
//! the exact filter for a disturbance held over it; `u(j)`, the command computed at `j`,
//! is the command held over the whole gap since the controllers hold their command on a
//! bad sample. (Before, the difference over two periods was divided by one: a single NaN
//! at 7 s on fig2 moved `d1_hat` by 1.8 deg/s.) When `dt` is within
//! [`SNAP_TOLERANCE`](super::clock::SNAP_TOLERANCE) of a whole number `n` of periods the
//! observer uses exactly `n Ts` and, for `n = 1`, the precomputed `e^{-L Ts}`: at a regular
//! rate its outputs are bit for bit those of the fixed-rate form. Any other `dt > 0`
//! (jitter) is used as it is; jitter beyond
//! [`JITTER_TOLERANCE`](super::clock::JITTER_TOLERANCE) is counted as a timing fault
//! ([`Ndo::timing_faults`]): the estimate is right, but the PFC that uses it predicts
//! with commands held for `Ts`. A time that does not advance (`dt <= 0`) or is not
//! finite is counted too; the estimate is then held and the sample becomes the new
//! origin of the difference.

use crate::airframe::Airframe;
use crate::error::{positive, ParamError};
use crate::math::exp;
use crate::observer::clock::{Elapsed, SampleClock};
use crate::Vector3;

/// NDO parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NdoParams {
    /// Observer gains `l = [l_alpha, l_q, l_delta]` (1/s), the diagonal of `L`.
    /// The paper: `[20, 30, 40]`.
    pub gains: [f64; 3],
    /// Update period `Ts` (s), the control period. The paper: 0.01.
    pub ts: f64,
}

impl Default for NdoParams {
    fn default() -> Self {
        Self { gains: [20.0, 30.0, 40.0], ts: 0.01 }
    }
}

/// The nonlinear disturbance observer. `Copy`; no heap.
///
/// ```
/// use rpfc_core::{Airframe, Vector3, observer::{Ndo, NdoParams}};
/// let af = Airframe::default();
/// let mut ndo = Ndo::new(af, NdoParams::default()).unwrap();
/// // a plant at rest under a constant disturbance d: x' = 0 = f(x) + g u + d
/// let x = Vector3::new(2.0, 0.0, 0.5);
/// let u = 0.5; // delta at rest: u = delta
/// let d = -af.derivative(&x, u);
/// for _ in 0..200 { ndo.update(&x, u); }
/// assert!((ndo.estimate() - d).norm() < 1e-6);
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ndo {
    airframe: Airframe,
    params: NdoParams,
    decay: Vector3,
    prev_x: Option<Vector3>,
    prev_f: Vector3,
    d_hat: Vector3,
    /// Time of the last valid sample of [`update_at`](Self::update_at), timing faults.
    clock: SampleClock,
}

/// The time a difference spans.
#[derive(Debug, Clone, Copy)]
enum Span {
    /// Whole control periods.
    Periods(u32),
    /// Seconds, not a whole number of periods.
    Seconds(f64),
}

impl Ndo {
    /// A new observer with `d_hat = 0`.
    pub fn new(airframe: Airframe, params: NdoParams) -> Result<Self, ParamError> {
        positive("ndo.gains[0]", params.gains[0])?;
        positive("ndo.gains[1]", params.gains[1])?;
        positive("ndo.gains[2]", params.gains[2])?;
        let ts = positive("control_period", params.ts)?;
        let decay = Vector3::new(exp(-params.gains[0] * ts), exp(-params.gains[1] * ts), exp(-params.gains[2] * ts));
        Ok(Self {
            airframe,
            params,
            decay,
            prev_x: None,
            prev_f: Vector3::zeros(),
            d_hat: Vector3::zeros(),
            clock: SampleClock::default(),
        })
    }

    /// Use `airframe` as the nominal model from now on (gain scheduling: the memory of
    /// the last period, `f(x(k-1))`, stays as evaluated then).
    pub fn set_airframe(&mut self, airframe: Airframe) {
        self.airframe = airframe;
    }

    /// Use the gains `gains` from now on (gain scheduling: the estimate and the memory are
    /// kept; the decays `e^{-l Ts}` are recomputed, three exponentials). An error (the
    /// gains unchanged) unless each gain is finite and > 0.
    pub fn set_gains(&mut self, gains: [f64; 3]) -> Result<(), ParamError> {
        positive("ndo.gains[0]", gains[0])?;
        positive("ndo.gains[1]", gains[1])?;
        positive("ndo.gains[2]", gains[2])?;
        let ts = self.params.ts;
        self.decay = Vector3::new(exp(-gains[0] * ts), exp(-gains[1] * ts), exp(-gains[2] * ts));
        self.params.gains = gains;
        Ok(())
    }

    /// The parameters.
    pub fn params(&self) -> &NdoParams {
        &self.params
    }

    /// Feed the state measured now and the command held since the previous update, one
    /// control period after the previous update (the fixed-rate form; see
    /// [`update_at`](Self::update_at) for samples at given times); returns the new
    /// estimate.
    pub fn update(&mut self, x: &Vector3, u_prev: f64) -> Vector3 {
        self.update_with_drift(x, &self.airframe.f(x), u_prev)
    }

    /// [`update`](Self::update) given the nominal drift `fx = f(x)` (a caller that has
    /// the SDC matrix has it as `A(x) x`, since the SDC factorization is exact).
    pub fn update_with_drift(&mut self, x: &Vector3, fx: &Vector3, u_prev: f64) -> Vector3 {
        if !Self::valid(x, fx, u_prev) {
            return self.d_hat;
        }
        self.step(x, fx, u_prev, Span::Periods(1))
    }

    /// The sample `x` (with its drift `fx = f(x)`) taken at time `t` (s), and the command
    /// held since the last valid sample: the difference and the filter span the time
    /// elapsed since that sample (see the module docs). A non-finite input is ignored (the
    /// estimate is held, the time origin kept); a time that does not advance is counted as
    /// a timing fault, the estimate held and the sample taken as the new origin.
    ///
    /// ```
    /// use rpfc_core::{Airframe, Vector3, observer::{Ndo, NdoParams}};
    /// let af = Airframe::default();
    /// let mut ndo = Ndo::new(af, NdoParams::default()).unwrap();
    /// // a plant at rest under a constant disturbance, one sample in ten lost
    /// let x = Vector3::new(2.0, 0.0, 0.5);
    /// let d = -af.derivative(&x, 0.5);
    /// for k in (0..300).filter(|k| k % 10 != 5) {
    ///     ndo.update_at(k as f64 * 0.01, &x, &af.f(&x), 0.5);
    /// }
    /// assert!((ndo.estimate() - d).norm() < 1e-6);
    /// assert_eq!(ndo.timing_faults(), 0);
    /// ndo.update_at(2.995, &x, &af.f(&x), 0.5); // half a period late: off the rate
    /// assert_eq!(ndo.timing_faults(), 1);
    /// ```
    pub fn update_at(&mut self, t: f64, x: &Vector3, fx: &Vector3, u_prev: f64) -> Vector3 {
        if !Self::valid(x, fx, u_prev) {
            return self.d_hat;
        }
        let span = match self.clock.tick(t, self.params.ts) {
            Elapsed::Periods(n) => Span::Periods(n),
            Elapsed::Off { dt, .. } => Span::Seconds(dt),
            Elapsed::Invalid => {
                if t.is_finite() {
                    // the time did not advance: hold the estimate, restart the difference here
                    self.prev_x = Some(*x);
                    self.prev_f = *fx;
                }
                return self.d_hat;
            }
        };
        self.step(x, fx, u_prev, span)
    }

    /// All inputs finite.
    fn valid(x: &Vector3, fx: &Vector3, u_prev: f64) -> bool {
        crate::linalg::all_finite(x) && crate::linalg::all_finite(fx) && u_prev.is_finite()
    }

    /// One update over `span` (the inputs are finite).
    fn step(&mut self, x: &Vector3, fx: &Vector3, u_prev: f64, span: Span) -> Vector3 {
        let fx = *fx;
        if let Some(px) = self.prev_x {
            let ts = self.params.ts;
            let (dt, decay) = match span {
                // the fixed-rate case, bit for bit as it always was
                Span::Periods(1) => (ts, self.decay),
                Span::Periods(n) => self.decay_over(n as f64 * ts),
                Span::Seconds(dt) => self.decay_over(dt),
            };
            let sample = (x - px) / dt - (self.prev_f + fx) * 0.5 - self.airframe.g() * u_prev;
            let one = Vector3::repeat(1.0);
            let next = decay.component_mul(&self.d_hat) + (one - decay).component_mul(&sample);
            if crate::linalg::all_finite(&next) {
                self.d_hat = next;
            }
        }
        self.prev_x = Some(*x);
        self.prev_f = fx;
        self.d_hat
    }

    /// `(dt, e^{-L dt})`.
    fn decay_over(&self, dt: f64) -> (f64, Vector3) {
        let g = self.params.gains;
        (dt, Vector3::new(exp(-g[0] * dt), exp(-g[1] * dt), exp(-g[2] * dt)))
    }

    /// Calls of [`update_at`](Self::update_at) off the fixed rate: a time that did not
    /// advance or was not finite, or jitter beyond
    /// [`JITTER_TOLERANCE`](super::clock::JITTER_TOLERANCE) of `Ts`.
    pub fn timing_faults(&self) -> u32 {
        self.clock.faults()
    }

    /// The current estimate `d_hat` (deg/s, deg/s^2, deg/s).
    pub fn estimate(&self) -> Vector3 {
        self.d_hat
    }

    /// The observer's memory `[x(k-1) (3), f(x(k-1)) (3), d_hat (3)]`, or `None` before
    /// the first update (no previous state yet).
    pub fn export_state(&self) -> Option<[f64; 9]> {
        let px = self.prev_x?;
        let (f, d) = (self.prev_f, self.d_hat);
        Some([px.x, px.y, px.z, f.x, f.y, f.z, d.x, d.y, d.z])
    }

    /// Set the memory exported by [`export_state`](Self::export_state) (the caller checks
    /// that it is finite). The memory carries no time: the next
    /// [`update_at`](Self::update_at) counts as one period after the sample `x(k-1)`.
    pub fn import_state(&mut self, s: &[f64; 9]) {
        self.clock.forget();
        let [a, q, de, f1, f2, f3, d1, d2, d3] = *s;
        self.prev_x = Some(Vector3::new(a, q, de));
        self.prev_f = Vector3::new(f1, f2, f3);
        self.d_hat = Vector3::new(d1, d2, d3);
    }

    /// Forget the past (estimate back to 0, no time origin, no timing fault).
    pub fn reset(&mut self) {
        self.clock.reset();
        self.prev_x = None;
        self.prev_f = Vector3::zeros();
        self.d_hat = Vector3::zeros();
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::sin;

    /// Plant at rest at a trim point under a constant disturbance: the estimate converges as
    /// e^{-l t}; after 1 s the error is below 1e-6.
    #[test]
    fn recovers_constant_disturbance_at_rest() {
        let af = Airframe::default();
        let mut ndo = Ndo::new(af, NdoParams::default()).unwrap();
        let d = Vector3::new(0.0686 + 0.3, 232.0, 1.0);
        // choose delta so that q' = 0 with q = 0 at alpha = 5 deg
        let alpha = 5.0;
        let delta = -(af.f2(alpha) + d[1]) / af.b2();
        let q = -(af.f1(alpha) + af.b1(alpha) * delta + d[0]);
        let u = delta - af.tau() * d[2];
        let x = Vector3::new(alpha, q, delta);
        assert!((af.derivative(&x, u) + d).norm() < 1e-9);
        for _ in 0..=100 {
            ndo.update(&x, u);
        }
        let err = (ndo.estimate() - d).abs();
        assert!(err.max() < 1e-6, "error after 1 s: {err:?}");
        // and it decays at the rate l sets: after 0.1 s the alpha channel error is e^{-2} d1
        let mut ndo = Ndo::new(af, NdoParams::default()).unwrap();
        for _ in 0..=10 {
            ndo.update(&x, u);
        }
        let e1 = (d[0] - ndo.estimate()[0]) / d[0];
        assert!((e1 - libm::exp(-2.0)).abs() < 1e-12, "{e1}");
    }

    /// The servo channel in steady sinusoidal motion under a constant disturbance, with
    /// the exact solution of `delta' = (u - delta)/tau + d3` for a held command: the
    /// estimate is unbiased (mean error over whole periods ~ 0) and its error is far below
    /// the 10 %-of-x' bias of the inconsistent scheme. (The full three-channel check on the
    /// closed loop is in rpfc-sim's tests.)
    #[test]
    fn unbiased_in_steady_sinusoidal_motion() {
        let af = Airframe::default();
        let ts = 0.01;
        let tau = af.tau();
        let mut ndo = Ndo::new(af, NdoParams { gains: [20.0, 30.0, 40.0], ts }).unwrap();
        let d3 = 2.0;
        let w = 2.0 * core::f64::consts::PI / 3.0; // the paper's 1/3 Hz sine
        let decay = libm::exp(-ts / tau);
        let mut delta = 0.0;
        let mut u_prev = 0.0;
        let (mut sum_err, mut n, mut worst, mut max_rate) = (0.0, 0, 0.0_f64, 0.0_f64);
        let steps_per_period = 300;
        for k in 0..(6 * steps_per_period) {
            let t = k as f64 * ts;
            let est = ndo.update(&Vector3::new(0.0, 0.0, delta), u_prev);
            let u = 10.0 * sin(w * t);
            if k >= 3 * steps_per_period {
                let e = est[2] - d3;
                sum_err += e;
                n += 1;
                worst = worst.max(e.abs());
                max_rate = max_rate.max(((u - delta) / tau + d3).abs());
            }
            delta = delta * decay + (u + tau * d3) * (1.0 - decay);
            u_prev = u;
        }
        let mean = sum_err / n as f64;
        assert!(mean.abs() < 1e-6, "bias {mean}");
        assert!(worst < 0.01 * max_rate, "worst error {worst} vs max |x'| {max_rate}");
    }

    /// At rest under a constant disturbance, from `d_hat = 0`, the estimate is the closed
    /// form `(1 - e^{-l (t - t0)}) d` whatever samples are lost (the filter decays over
    /// the true elapsed time); treating each late sample as one period (the code before
    /// the fix) lags behind it.
    #[test]
    fn at_rest_the_estimate_follows_the_closed_form_across_gaps() {
        let af = Airframe::default();
        let l = NdoParams::default().gains;
        let x = Vector3::new(4.0, -1.0, 0.7);
        let u = 0.3;
        let d = -af.derivative(&x, u);
        let mut timed = Ndo::new(af, NdoParams::default()).unwrap();
        let mut fixed = Ndo::new(af, NdoParams::default()).unwrap();
        let mut lag = 0.0_f64;
        for k in (0..40usize).filter(|k| ![5, 12, 13, 14, 30].contains(k)) {
            let t = k as f64 * 0.01;
            let est = timed.update_at(t, &x, &af.f(&x), u);
            let old = fixed.update(&x, u);
            for i in 0..3 {
                let want = (1.0 - libm::exp(-l[i] * t)) * d[i];
                assert!((est[i] - want).abs() < 1e-12 * (1.0 + d[i].abs()), "k {k} ch {i}: {} vs {want}", est[i]);
                lag = lag.max((old[i] - want).abs() / d[i].abs());
            }
        }
        assert!(lag > 0.03, "the fixed-rate form was expected to lag: {lag}");
        assert_eq!(timed.timing_faults(), 0);
    }

    /// The servo channel under a constant disturbance, a sinusoidal command held over each
    /// period and the exact solution of `delta' = (u - delta)/tau + d3`: one lost sample
    /// (its command not computed: the last one held for two periods) leaves the estimate
    /// as close to `d3` as it is without the loss; the code before the fix (the late
    /// sample taken as one period) is off by about `delta'`.
    #[test]
    fn one_lost_sample_in_motion_keeps_the_estimate() {
        let af = Airframe::default();
        let (ts, tau, d3) = (0.01, af.tau(), 2.0);
        let w = 2.0 * core::f64::consts::PI / 3.0;
        let run = |skip: Option<usize>, timed: bool| {
            let mut ndo = Ndo::new(af, NdoParams::default()).unwrap();
            let decay = libm::exp(-ts / tau);
            let (mut delta, mut u_prev) = (0.0, 0.0);
            let mut errors = std::vec::Vec::new();
            let mut max_rate = 0.0_f64;
            for k in 0..700usize {
                let t = k as f64 * ts;
                if Some(k) != skip {
                    let x = Vector3::new(0.0, 0.0, delta);
                    let est = if timed { ndo.update_at(t, &x, &af.f(&x), u_prev) } else { ndo.update(&x, u_prev) };
                    u_prev = 10.0 * sin(w * t);
                    if k > 600 {
                        errors.push((k, est[2] - d3));
                    }
                }
                max_rate = max_rate.max(((u_prev - delta) / tau + d3).abs());
                delta = delta * decay + (u_prev + tau * d3) * (1.0 - decay);
            }
            (errors, max_rate)
        };
        extern crate std;
        let (clean, max_rate) = run(None, true);
        let worst_clean = clean.iter().map(|(_, e)| e.abs()).fold(0.0, f64::max);
        let (lost, _) = run(Some(620), true);
        let worst_lost = lost.iter().map(|(_, e)| e.abs()).fold(0.0, f64::max);
        let (old, _) = run(Some(620), false);
        let worst_old = old.iter().map(|(_, e)| e.abs()).fold(0.0, f64::max);
        // the trapezoid's O(dt^2) error: the two-period difference across the loss may be
        // up to four times the one-period error
        assert!(worst_clean < 2e-3 * max_rate, "{worst_clean} vs {max_rate}");
        assert!(worst_lost < 4.0 * worst_clean, "lost {worst_lost} vs clean {worst_clean}");
        assert!(worst_old > 0.1 * max_rate, "old {worst_old} vs max rate {max_rate}");
    }

    #[test]
    fn a_time_that_does_not_advance_is_counted() {
        let af = Airframe::default();
        let mut ndo = Ndo::new(af, NdoParams::default()).unwrap();
        let x = Vector3::new(1.0, 0.5, 0.2);
        ndo.update_at(0.0, &x, &af.f(&x), 0.0);
        let a = ndo.update_at(0.01, &x, &af.f(&x), 0.0);
        let y = Vector3::new(1.5, 0.5, 0.2);
        // same time again, and back in time: held, counted, new origin
        assert_eq!(ndo.update_at(0.01, &y, &af.f(&y), 0.0), a);
        assert_eq!(ndo.update_at(-5.0, &y, &af.f(&y), 0.0), a);
        assert_eq!(ndo.update_at(f64::NAN, &y, &af.f(&y), 0.0), a);
        assert_eq!(ndo.timing_faults(), 3);
        // the next difference starts at the new origin (y at -5 s): no jump from x to y
        let mut reference = Ndo::new(af, NdoParams::default()).unwrap();
        reference.import_state(&ndo.export_state().unwrap());
        assert_eq!(ndo.update_at(-4.99, &y, &af.f(&y), 0.0), reference.update(&y, 0.0));
        ndo.reset();
        assert_eq!(ndo.timing_faults(), 0);
    }

    #[test]
    fn non_finite_inputs_are_ignored() {
        let mut ndo = Ndo::new(Airframe::default(), NdoParams::default()).unwrap();
        ndo.update(&Vector3::new(1.0, 0.0, 0.0), 0.0);
        let before = ndo.update(&Vector3::new(1.0, 0.1, 0.0), 0.0);
        let after = ndo.update(&Vector3::new(f64::NAN, 0.0, 0.0), 0.0);
        assert_eq!(before, after);
        assert!(Ndo::new(Airframe::default(), NdoParams { gains: [0.0, 1.0, 1.0], ts: 0.01 }).is_err());
    }
}
