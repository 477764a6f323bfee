//! Stability margins of a discrete loop `L(z)` with negative unit feedback (the closed
//! loop is `feedback(L, 1)`, its characteristic `1 + L(z)`), found on the exact
//! frequency response.
//!
//! * **Crossings** (as MATLAB's `allmargin` lists them): every gain crossing
//!   `|L(e^{jω dt})| = 1` and every phase crossing, where `L` crosses the negative real
//!   axis (phase -180 deg mod 360). They are bracketed on the search grid of
//!   [`Response`] (sign changes of `ln |L|` and of `Im L` with `Re L < 0`) and refined by
//!   the Illinois variant of regula falsi ([`super::roots`]) to a relative width of
//!   1e-13. `L` is real at `ω = 0` and at the Nyquist frequency `π / dt` (conjugate
//!   symmetry): a negative real value there is a phase crossing at that end point (an
//!   open-loop unstable airframe under proportional feedback has its lower gain margin
//!   at `ω = 0`).
//! * **Phase margin** at a gain crossing: `PM = 180 + arg L` (deg), wrapped into
//!   (-180, 180]; the reported phase margin is the one smallest in magnitude.
//! * **Gain margin** at a phase crossing: `GM = 1 / |L|`, in dB `-20 log10 |L|`. The
//!   reported lower and upper gain margins are the crossings nearest below and above 1
//!   (0 dB): the interval of loop gains around 1 over which the number of encirclements
//!   of -1 does not change.
//! * **Delay margin** at a gain crossing: the input delay that turns the phase margin
//!   into 0, `DM = PM' / ω` (s), with `PM'` in [0, 360) deg (a delay only lags); the
//!   reported delay margin is the smallest.
//! * **Disk margin** (balanced, skew 0; Seiler, Packard and Gahinet 2020): the largest
//!   `α` such that the loop stays stable for every multiplicative perturbation
//!   `f = (1 + α δ / 2) / (1 - α δ / 2)`, `|δ| <= 1`, at the plant input; with a stable
//!   closed loop `α = 1 / max_ω |S - 1/2| = min_ω 2 |1 + L| / |1 - L|`, `S = 1 / (1 + L)`
//!   (0 when the closed loop is unstable). The minimum is bracketed on the grid and
//!   refined by golden-section search (to 1e-9 of the frequency). Disk gain margin
//!   `[(2 - α) / (2 + α), (2 + α) / (2 - α)]` (dB; unbounded, `None`, for `α >= 2`),
//!   disk phase margin `2 atan(α / 2)`.

use serde::Serialize;

use super::statespace::{Eval, Response, C64};

/// A gain crossing `|L| = 1`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct GainCrossing {
    /// Frequency (rad/s).
    pub frequency_rad_s: f64,
    /// Phase margin there (deg), in (-180, 180].
    pub phase_margin_deg: f64,
}

/// A phase crossing (`L` real and negative).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PhaseCrossing {
    /// Frequency (rad/s).
    pub frequency_rad_s: f64,
    /// Gain margin there (dB): `-20 log10 |L|`.
    pub gain_margin_db: f64,
}

/// The balanced disk margin.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct DiskMargin {
    /// The disk size α (0 for an unstable closed loop).
    pub alpha: f64,
    /// The disk gain margin `[lower, upper]` (dB); `None` when unbounded.
    pub gain_db: [Option<f64>; 2],
    /// The disk phase margin (deg).
    pub phase_deg: f64,
    /// The frequency of the smallest disk (rad/s); `None` for an unstable closed loop.
    pub frequency_rad_s: Option<f64>,
}

impl DiskMargin {
    /// The disk margin of size `alpha` at `frequency`.
    pub fn from_alpha(alpha: f64, frequency: Option<f64>) -> Self {
        let lower = (2.0 - alpha) / (2.0 + alpha);
        let db = |f: f64| (f > 0.0 && f.is_finite()).then(|| 20.0 * f.log10());
        Self {
            alpha,
            gain_db: [db(lower), db(1.0 / lower)],
            phase_deg: (2.0 * (alpha / 2.0).atan()).to_degrees(),
            frequency_rad_s: frequency,
        }
    }
}

/// Every crossing and the margins of a loop.
#[derive(Debug, Clone, PartialEq)]
pub struct LoopMargins {
    /// Gain crossings, by frequency.
    pub gain_crossings: Vec<GainCrossing>,
    /// Phase crossings, by frequency.
    pub phase_crossings: Vec<PhaseCrossing>,
    /// The phase crossing with the gain margin nearest below 0 dB.
    pub gain_lower: Option<PhaseCrossing>,
    /// The phase crossing with the gain margin nearest above 0 dB.
    pub gain_upper: Option<PhaseCrossing>,
    /// The gain crossing with the phase margin smallest in magnitude.
    pub phase: Option<GainCrossing>,
    /// The delay margin `(s, frequency rad/s)`.
    pub delay: Option<(f64, f64)>,
    /// The balanced disk margin (`None` when the response could not be evaluated).
    pub disk: Option<DiskMargin>,
}

/// `x` (deg) wrapped into (-180, 180].
pub fn wrap180(x: f64) -> f64 {
    let r = (x + 180.0).rem_euclid(360.0) - 180.0;
    if r <= -180.0 {
        r + 360.0
    } else {
        r
    }
}

/// The phase margin (deg) at a gain crossing where the loop is `l`.
fn phase_margin(l: C64) -> f64 {
    wrap180(l.arg().to_degrees() + 180.0)
}

/// A root of `f` in `[a, b]` where its values `fa`, `fb` have opposite signs, to a
/// relative width of 1e-13 ([`super::roots::illinois`]); `None` if `f` cannot be evaluated.
fn crossing(a: (f64, f64), b: (f64, f64), mut f: impl FnMut(f64) -> Option<f64>) -> Option<f64> {
    let r = super::roots::illinois(a, b, 1e-13, |w| f(w).map(|v| (v, ())))?;
    Some(if r.exact { r.b } else { 0.5 * (r.a + r.b) })
}

/// Golden-section search for the minimum of `f` on `[a, b]`, to a relative width of 1e-9:
/// near a smooth minimum `f` is flat to rounding within about `sqrt(ε) = 1.5e-8` of it, so
/// a narrower bracket moves the minimum's value by nothing and its place by noise.
pub(crate) fn golden_min(mut a: f64, mut b: f64, mut f: impl FnMut(f64) -> f64) -> (f64, f64) {
    let g = 0.5 * (5f64.sqrt() - 1.0);
    let mut c = b - g * (b - a);
    let mut d = a + g * (b - a);
    let (mut fc, mut fd) = (f(c), f(d));
    for _ in 0..200 {
        if b - a <= 1e-9 * b.abs().max(1e-300) {
            break;
        }
        if fc < fd {
            b = d;
            d = c;
            fd = fc;
            c = b - g * (b - a);
            fc = f(c);
        } else {
            a = c;
            c = d;
            fc = fd;
            d = a + g * (b - a);
            fd = f(d);
        }
    }
    if fc < fd {
        (c, fc)
    } else {
        (d, fd)
    }
}

/// `2 |1 + L| / |1 - L|`, the size of the smallest destabilizing disk at one frequency.
fn disk_size(l: C64) -> f64 {
    let one = C64::new(1.0, 0.0);
    let den = (one - l).norm_sqr();
    if den == 0.0 {
        f64::INFINITY
    } else {
        2.0 * ((one + l).norm_sqr() / den).sqrt()
    }
}

/// `ln |L|` (without `hypot`, which is slow; |L| stays far from overflow here).
fn ln_abs(l: C64) -> f64 {
    0.5 * l.norm_sqr().ln()
}

/// The crossings and margins of the loop whose response is `resp` (evaluated by `eval`);
/// `stable`: the closed loop `feedback(L, 1)` is stable (decides the disk margin).
pub fn loop_margins(eval: &impl Eval, resp: &Response, stable: bool) -> LoopMargins {
    let mut work = Vec::new();
    let at = |w: f64, work: &mut Vec<C64>| eval.at(w, work);
    let (om, vals) = (&resp.omega, &resp.values);
    let n = om.len();
    let nyquist = std::f64::consts::PI / eval.dt();
    let is_end = |i: usize| om[i] == 0.0 || (om[i] - nyquist).abs() <= 1e-12 * nyquist;

    let mut gain_crossings = Vec::new();
    let mut phase_crossings = Vec::new();
    let mut phase_at = |w: f64, l: C64| {
        if l.norm() > 0.0 {
            phase_crossings.push(PhaseCrossing { frequency_rad_s: w, gain_margin_db: -20.0 * l.norm().log10() });
        }
    };
    for i in 0..n {
        let Some(li) = vals[i] else { continue };
        // end points: L real there
        if is_end(i) && li.re < 0.0 {
            phase_at(om[i], li);
        }
        if i + 1 >= n {
            break;
        }
        let Some(lj) = vals[i + 1] else { continue };
        let (a, b) = (om[i], om[i + 1]);
        // gain crossing: ln |L| changes sign
        let (gi, gj) = (ln_abs(li), ln_abs(lj));
        if gi.is_finite() && gj.is_finite() && (gi < 0.0) != (gj < 0.0) {
            let root = crossing((a, gi), (b, gj), |w| at(w, &mut work).map(ln_abs));
            if let Some(w) = root
                && let Some(l) = at(w, &mut work)
            {
                gain_crossings.push(GainCrossing { frequency_rad_s: w, phase_margin_deg: phase_margin(l) });
            }
        }
        // phase crossing inside the interval: Im L changes sign where Re L < 0 (an
        // interval that ends at a real end point has its crossing at the end point)
        if !is_end(i) && !is_end(i + 1) && (li.im < 0.0) != (lj.im < 0.0) && (li.re < 0.0 || lj.re < 0.0) {
            let root = crossing((a, li.im), (b, lj.im), |w| at(w, &mut work).map(|l| l.im));
            if let Some(w) = root
                && let Some(l) = at(w, &mut work)
                && l.re < 0.0
            {
                phase_at(w, l);
            }
        }
    }
    let gain_lower = phase_crossings
        .iter()
        .filter(|c| c.gain_margin_db < 0.0)
        .max_by(|x, y| x.gain_margin_db.total_cmp(&y.gain_margin_db))
        .copied();
    let gain_upper = phase_crossings
        .iter()
        .filter(|c| c.gain_margin_db > 0.0)
        .min_by(|x, y| x.gain_margin_db.total_cmp(&y.gain_margin_db))
        .copied();
    let phase =
        gain_crossings.iter().min_by(|x, y| x.phase_margin_deg.abs().total_cmp(&y.phase_margin_deg.abs())).copied();
    let delay = gain_crossings
        .iter()
        .filter(|c| c.frequency_rad_s > 0.0)
        .map(|c| {
            let pm = if c.phase_margin_deg < 0.0 { c.phase_margin_deg + 360.0 } else { c.phase_margin_deg };
            (pm.to_radians() / c.frequency_rad_s, c.frequency_rad_s)
        })
        .min_by(|x, y| x.0.total_cmp(&y.0));
    let disk = disk_margin(eval, resp, stable, &mut work);
    LoopMargins { gain_crossings, phase_crossings, gain_lower, gain_upper, phase, delay, disk }
}

fn disk_margin(eval: &impl Eval, resp: &Response, stable: bool, work: &mut Vec<C64>) -> Option<DiskMargin> {
    let sizes: Vec<Option<f64>> = resp.values.iter().map(|v| v.map(disk_size)).collect();
    let (best, size) =
        sizes.iter().enumerate().filter_map(|(i, s)| s.map(|s| (i, s))).min_by(|x, y| x.1.total_cmp(&y.1))?;
    if !stable {
        return Some(DiskMargin::from_alpha(0.0, None));
    }
    let om = &resp.omega;
    let lo = om[best.saturating_sub(1)];
    let hi = om[(best + 1).min(om.len() - 1)];
    let (mut w, mut alpha) = (om[best], size);
    if hi > lo {
        let (wr, ar) = golden_min(lo, hi, |x| eval.at(x, work).map_or(f64::INFINITY, disk_size));
        // keep the grid point unless the search improves on it beyond rounding
        if ar < alpha * (1.0 - 1e-12) {
            (w, alpha) = (wr, ar);
        }
    }
    alpha.is_finite().then(|| DiskMargin::from_alpha(alpha, Some(w)))
}

#[cfg(test)]
mod tests {
    use super::super::statespace::StateSpace;
    use super::*;
    use nalgebra::{DMatrix, DVector, RowDVector};

    const DT: f64 = 0.01;

    fn margins_of(ss: &StateSpace) -> LoopMargins {
        let poles = ss.poles().unwrap();
        let stable = ss.closed_loop_poles().unwrap().iter().all(|p| p.norm() < 1.0);
        let eval = ss.response();
        loop_margins(&eval, &Response::compute(&eval, &poles), stable)
    }

    fn close(a: f64, b: f64, tol: f64) -> bool {
        (a - b).abs() <= tol * (1.0 + b.abs())
    }

    /// `K Ts / (z - 1)` followed by `m` samples of delay at its input.
    fn integrator(kts: f64, delays: usize) -> StateSpace {
        let n = 1 + delays;
        // state [x, d_1 .. d_m]: d_m <- w, d_{i} <- d_{i+1}, x <- x + d_1 (or w)
        let mut a = DMatrix::zeros(n, n);
        let mut b = DVector::zeros(n);
        a[(0, 0)] = 1.0;
        if delays == 0 {
            b[0] = 1.0;
        } else {
            a[(0, 1)] = 1.0;
            for i in 1..delays {
                a[(i, i + 1)] = 1.0;
            }
            b[delays] = 1.0;
        }
        let mut c = RowDVector::zeros(n);
        c[0] = kts;
        StateSpace::new(a, b, c, 0.0, DT).unwrap()
    }

    /// The discrete integrator `K Ts / (z - 1)`: gain crossing at
    /// `ω_c = (2 / Ts) asin(K Ts / 2)`, `PM = 90 - ω_c Ts / 2` (deg), the phase crossing at
    /// Nyquist with `GM = 2 / (K Ts)`, no lower gain margin, disk `α = 2 (2 - KTs) / (2 + KTs)`.
    #[test]
    fn discrete_integrator() {
        for kts in [0.1, 0.5, 1.2] {
            let m = margins_of(&integrator(kts, 0));
            let wc = 2.0 / DT * (kts / 2.0_f64).asin();
            let pm = 90.0 - (wc * DT / 2.0).to_degrees();
            assert_eq!(m.gain_crossings.len(), 1, "{kts}: {:?}", m.gain_crossings);
            let p = m.phase.unwrap();
            assert!(close(p.frequency_rad_s, wc, 1e-10) && close(p.phase_margin_deg, pm, 1e-10), "{kts}: {p:?}");
            let (dm, wd) = m.delay.unwrap();
            assert!(close(dm, pm.to_radians() / wc, 1e-10) && close(wd, wc, 1e-10));
            assert!(m.gain_lower.is_none());
            let up = m.gain_upper.unwrap();
            assert!(close(up.gain_margin_db, 20.0 * (2.0 / kts).log10(), 1e-10), "{up:?}");
            assert!(close(up.frequency_rad_s, std::f64::consts::PI / DT, 1e-12));
            let disk = m.disk.unwrap();
            let alpha = 2.0 * (2.0 - kts) / (2.0 + kts);
            assert!(close(disk.alpha, alpha, 1e-9), "{kts}: {} vs {alpha}", disk.alpha);
        }
    }

    /// One sample of delay: `K Ts / (z (z - 1))`, phase crossing where `3 ω Ts / 2 = π / 2`
    /// with `GM = 1 / (K Ts)`; two samples: crossings at `ω Ts = π / 5` (`GM = 2 sin(π/10) /
    /// (K Ts)`) and at Nyquist (`GM = 2 / (K Ts)`); the gain crossing is the integrator's,
    /// each sample of delay lowering the phase margin by `ω_c Ts`.
    #[test]
    fn integrator_with_delay() {
        let kts: f64 = 0.3;
        let wc = 2.0 / DT * (kts / 2.0).asin();
        for delays in [1usize, 2] {
            let m = margins_of(&integrator(kts, delays));
            let pm = 90.0 - (wc * DT / 2.0).to_degrees() - (delays as f64 * wc * DT).to_degrees();
            let p = m.phase.unwrap();
            assert!(close(p.frequency_rad_s, wc, 1e-10) && close(p.phase_margin_deg, pm, 1e-10), "{delays}: {p:?}");
            assert!(close(m.delay.unwrap().0, pm.to_radians() / wc, 1e-10));
            let (w180, gm) = if delays == 1 {
                (std::f64::consts::PI / (3.0 * DT), 1.0 / kts)
            } else {
                (std::f64::consts::PI / (5.0 * DT), 2.0 * (std::f64::consts::PI / 10.0).sin() / kts)
            };
            let up = m.gain_upper.unwrap();
            assert!(close(up.frequency_rad_s, w180, 1e-10), "{delays}: {up:?}");
            assert!(close(up.gain_margin_db, 20.0 * gm.log10(), 1e-10), "{delays}: {up:?}");
            let expect = if delays == 1 { 1 } else { 2 };
            assert_eq!(m.phase_crossings.len(), expect, "{delays}: {:?}", m.phase_crossings);
            if delays == 2 {
                let last = m.phase_crossings[1];
                assert!(close(last.frequency_rad_s, std::f64::consts::PI / DT, 1e-12));
                assert!(close(last.gain_margin_db, 20.0 * (2.0 / kts).log10(), 1e-10));
            }
            assert!(m.gain_lower.is_none());
        }
    }

    /// The open-loop unstable plant `x+ = p x + b u` with `u = -K x`: `L = K b / (z - p)`.
    /// Stable for `p - 1 < K b < p + 1`; lower gain margin `(p - 1) / (K b)` at `ω = 0`,
    /// upper `(p + 1) / (K b)` at Nyquist; disk `α = 2 min(|1 - a| / |1 - c|, |1 + a| /
    /// |1 + c|)` with `a = p - K b`, `c = p + K b` (the ratio `|z - a| / |z - c|` is
    /// extreme at `z = ±1` on the unit circle).
    #[test]
    fn unstable_first_order_with_proportional_feedback() {
        let (p, b, k): (f64, f64, f64) = (1.2, 1.0, 0.5);
        let ss = StateSpace::new(
            DMatrix::from_element(1, 1, p),
            DVector::from_element(1, b),
            RowDVector::from_element(1, k),
            0.0,
            DT,
        )
        .unwrap();
        assert_eq!(ss.poles().unwrap().iter().filter(|z| z.norm() > 1.0).count(), 1);
        let m = margins_of(&ss);
        let lo = m.gain_lower.unwrap();
        assert_eq!(lo.frequency_rad_s, 0.0);
        assert!(close(lo.gain_margin_db, 20.0 * ((p - 1.0) / (k * b)).log10(), 1e-12), "{lo:?}");
        let up = m.gain_upper.unwrap();
        assert!(close(up.frequency_rad_s, std::f64::consts::PI / DT, 1e-12));
        assert!(close(up.gain_margin_db, 20.0 * ((p + 1.0) / (k * b)).log10(), 1e-12), "{up:?}");
        // gain crossing: |e^{jθ} - p| = K b, cos θ = (1 + p² - K² b²) / (2 p)
        let theta = ((1.0 + p * p - k * k * b * b) / (2.0 * p)).acos();
        let z = C64::new(theta.cos(), theta.sin());
        let l = C64::new(k * b, 0.0) / (z - C64::new(p, 0.0));
        let pc = m.phase.unwrap();
        assert!(close(pc.frequency_rad_s, theta / DT, 1e-10), "{pc:?}");
        assert!(close(pc.phase_margin_deg, wrap180(l.arg().to_degrees() + 180.0), 1e-10));
        let (a, c) = (p - k * b, p + k * b);
        let alpha = 2.0 * ((1.0 - a).abs() / (1.0 - c).abs()).min((1.0 + a).abs() / (1.0 + c).abs());
        let disk = m.disk.unwrap();
        assert!(close(disk.alpha, alpha, 1e-9), "{} vs {alpha}", disk.alpha);
        assert_eq!(disk.frequency_rad_s, Some(0.0));
        // SPG 2020 for skew 0: DGM = (2 + α) / (2 - α), DPM = 2 atan(α / 2)
        assert!(close(disk.gain_db[1].unwrap(), 20.0 * ((2.0 + alpha) / (2.0 - alpha)).log10(), 1e-9));
        assert!(close(disk.gain_db[0].unwrap(), -disk.gain_db[1].unwrap(), 1e-12));
        assert!(close(disk.phase_deg, (2.0 * (alpha / 2.0).atan()).to_degrees(), 1e-9));
        // beyond the lower gain margin the closed loop is unstable: disk margin 0
        let weak = StateSpace { c: RowDVector::from_element(1, 0.1), ..ss };
        let m = margins_of(&weak);
        assert_eq!(m.disk.unwrap().alpha, 0.0);
        assert!(m.gain_lower.is_none() && m.gain_upper.is_some());
    }

    #[test]
    fn wrapping() {
        assert_eq!(wrap180(180.0), 180.0);
        assert_eq!(wrap180(-180.0), 180.0);
        assert_eq!(wrap180(190.0), -170.0);
        assert_eq!(wrap180(-530.0), -170.0);
        assert!((wrap180(45.0) - 45.0).abs() < 1e-15);
    }
}
