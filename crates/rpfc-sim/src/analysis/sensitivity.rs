//! Sensitivity functions at the break point, on the `freq.csv` grid.
//!
//! * At a SISO break (the plant input or one measurement) with its loop `L`: the
//!   sensitivity `S = 1 / (1 + L)` and the complementary sensitivity `T = L / (1 + L)`.
//!   `Ms = max |S|` is the inverse of the smallest distance from `L` to -1 (`1 / Ms` is
//!   that distance), `Mt = max |T|`.
//! * At `sensors` (all measurements at once, `L_o = -P K`, 3 x 3): the largest singular
//!   values of `S_o = (I + L_o)^-1 = I + P K / (1 - K P)` and `T_o = I - S_o` (rank one:
//!   `σ(T_o) = |P| |K| / |1 - K P|`; `S_o` acts as the identity on one direction and its
//!   two other singular values have the product `|det S_o| = 1 / |1 - K P|` and the sum of
//!   squares `|S_o|_F² - 1`).
//! * `KS_j`, the closed loop's response of the command `u` to a noise on measurement `j`
//!   (the same at every break point): `K_j / (1 - K P)` (deg of command per unit of that
//!   measurement).
//!
//! Peaks are refined by golden-section search around the grid's maximum.

use super::breaks::{BreakPoint, FactorValue, Factors};
use super::statespace::{unit_point, Eval, Response, C64};

/// The curves at the break point.
#[derive(Debug, Clone, PartialEq)]
pub struct Sensitivity {
    /// Frequencies (rad/s): the `freq.csv` grid.
    pub omega: Vec<f64>,
    /// `|S|` (or `σ(S_o)`), absent at a pole.
    pub s: Vec<Option<f64>>,
    /// `|T|` (or `σ(T_o)`).
    pub t: Vec<Option<f64>>,
    /// `|KS_j|`, `j` = alpha, q, delta.
    pub ks: Vec<Option<[f64; 3]>>,
    /// The peaks.
    pub peaks: Peaks,
}

/// `{ms, ms_frequency_rad_s, mt, mt_frequency_rad_s}` (absolute values, and in dB in the
/// report).
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
pub struct Peaks {
    /// `Ms = max |S|` (-).
    pub ms: Option<f64>,
    /// `Ms` in dB.
    pub ms_db: Option<f64>,
    /// Its frequency (rad/s).
    pub ms_frequency_rad_s: Option<f64>,
    /// `Mt = max |T|` (-).
    pub mt: Option<f64>,
    /// `Mt` in dB.
    pub mt_db: Option<f64>,
    /// Its frequency (rad/s).
    pub mt_frequency_rad_s: Option<f64>,
}

impl Peaks {
    /// From `(frequency, value)` of each peak.
    pub fn of(ms: Option<(f64, f64)>, mt: Option<(f64, f64)>) -> Self {
        Self {
            ms: ms.map(|p| p.1),
            ms_db: ms.map(|p| db(p.1)),
            ms_frequency_rad_s: ms.map(|p| p.0),
            mt: mt.map(|p| p.1),
            mt_db: mt.map(|p| db(p.1)),
            mt_frequency_rad_s: mt.map(|p| p.0),
        }
    }
}

/// The largest of `vals` on `grid`, refined by golden section with `f`: `(frequency, value)`.
fn peak(grid: &[f64], vals: &[Option<f64>], mut f: impl FnMut(f64) -> Option<f64>) -> Option<(f64, f64)> {
    let (i, v) = vals
        .iter()
        .enumerate()
        .filter_map(|(i, v)| v.filter(|v| v.is_finite()).map(|v| (i, v)))
        .max_by(|a, b| a.1.total_cmp(&b.1))?;
    let (lo, hi) = (grid[i.saturating_sub(1)], grid[(i + 1).min(grid.len() - 1)]);
    let (mut w, mut best) = (grid[i], v);
    if hi > lo {
        let (wr, neg) = super::margins::golden_min(lo, hi, |x| f(x).map_or(f64::INFINITY, |v| -v));
        if -neg > best * (1.0 + 1e-12) {
            (w, best) = (wr, -neg);
        }
    }
    Some((w, best))
}

/// `Ms`, `Mt` of a SISO loop from its response on the search grid (refined with `eval`);
/// none for an unstable closed loop.
pub fn siso_peaks(eval: &impl Eval, resp: &Response, stable: bool) -> Peaks {
    if !stable {
        return Peaks::default();
    }
    let st: Vec<Option<(f64, f64)>> = resp.values.iter().map(|v| v.map(siso)).collect();
    let s: Vec<Option<f64>> = st.iter().map(|v| v.map(|v| v.0)).collect();
    let t: Vec<Option<f64>> = st.iter().map(|v| v.map(|v| v.1)).collect();
    let mut work = Vec::new();
    let ms = peak(&resp.omega, &s, |w| eval.at(w, &mut work).map(|l| siso(l).0));
    let mt = peak(&resp.omega, &t, |w| eval.at(w, &mut work).map(|l| siso(l).1));
    Peaks::of(ms, mt)
}

/// `max σ(S_o)`, `max σ(T_o)` at the measurements (all broken at once) on the grid of
/// `resp`, where the factors are `pk` ([`Factors::at_each_z`]); none for an unstable
/// closed loop.
pub fn sensors_peaks(f: &Factors, resp: &Response, pk: &[FactorValue], stable: bool) -> Peaks {
    if !stable {
        return Peaks::default();
    }
    let mut work = Vec::new();
    let dt = f.dt();
    let mut at = |w: f64| f.at_z(unit_point(w, dt), &mut work).map(|(p, k)| output_sensitivity(&p, &k));
    let st: Vec<Option<(f64, f64)>> = pk.iter().map(|v| v.map(|(p, k)| output_sensitivity(&p, &k))).collect();
    let s: Vec<Option<f64>> = st.iter().map(|v| v.map(|v| v.0)).collect();
    let t: Vec<Option<f64>> = st.iter().map(|v| v.map(|v| v.1)).collect();
    let ms = peak(&resp.omega, &s, |w| at(w).map(|v| v.0));
    let mt = peak(&resp.omega, &t, |w| at(w).map(|v| v.1));
    Peaks::of(ms, mt)
}

/// `(σ(S_o), σ(T_o))` of the loop broken at every measurement, from `P`, `K`.
pub fn output_sensitivity(p: &[C64; 3], k: &[C64; 3]) -> (f64, f64) {
    let one = C64::new(1.0, 0.0);
    let kp: C64 = (0..3).map(|j| k[j] * p[j]).sum();
    let den = one - kp;
    let x: [C64; 3] = p.map(|v| v / den);
    let nx: f64 = x.iter().map(|v| v.norm_sqr()).sum();
    let nk: f64 = k.iter().map(|v| v.norm_sqr()).sum();
    let ytx: C64 = (0..3).map(|j| k[j] * x[j]).sum();
    let f = 2.0 + 2.0 * ytx.re + nx * nk;
    let det2 = (one + ytx).norm_sqr();
    let big = 0.5 * (f + (f * f - 4.0 * det2).max(0.0).sqrt());
    (big.sqrt().max(1.0), (nx * nk).sqrt())
}

/// `(|S|, |T|)` of a SISO loop value `l`.
fn siso(l: C64) -> (f64, f64) {
    let d = (C64::new(1.0, 0.0) + l).norm();
    (1.0 / d, l.norm() / d)
}

fn db(v: f64) -> f64 {
    20.0 * v.log10()
}

/// The curves and peaks at `at`: `eval` the SISO loop there (unused for `sensors`),
/// `f` the factors, `resp` the loop's response (its `freq.csv` part is the grid), `stable`
/// the closed loop's stability (no peaks otherwise).
pub fn sensitivity(at: BreakPoint, eval: &impl Eval, f: &Factors, resp: &Response, stable: bool) -> Sensitivity {
    let mut work = Vec::new();
    let dt = f.dt();
    let (om, vals) = resp.output();
    let st_at = |w: f64, l: Option<C64>, work: &mut Vec<C64>| -> Option<(f64, f64)> {
        match at {
            BreakPoint::Sensors => f.at_z(unit_point(w, dt), work).map(|(p, k)| output_sensitivity(&p, &k)),
            _ => l.or_else(|| eval.at(w, work)).map(siso),
        }
    };
    let mut s = Vec::with_capacity(om.len());
    let mut t = Vec::with_capacity(om.len());
    let mut ks = Vec::with_capacity(om.len());
    for (&w, l) in om.iter().zip(vals) {
        let v = st_at(w, *l, &mut work).filter(|(a, b)| a.is_finite() && b.is_finite());
        s.push(v.map(|v| v.0));
        t.push(v.map(|v| v.1));
        let k = f.at_z(unit_point(w, dt), &mut work).and_then(|(p, k)| {
            let den = C64::new(1.0, 0.0) - (0..3).map(|j| k[j] * p[j]).sum::<C64>();
            let v = [0, 1, 2].map(|j| (k[j] / den).norm());
            v.iter().all(|x| x.is_finite()).then_some(v)
        });
        ks.push(k);
    }
    let peaks = if stable {
        let mut f = |w: f64, which: usize| st_at(w, None, &mut work).map(|v| if which == 0 { v.0 } else { v.1 });
        let ms = peak(om, &s, |w| f(w, 0));
        let mt = peak(om, &t, |w| f(w, 1));
        Peaks::of(ms, mt)
    } else {
        Peaks::default()
    };
    Sensitivity { omega: om.to_vec(), s, t, ks, peaks }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `σ(S_o)`, `σ(T_o)` of the rank-one form against a dense SVD.
    #[test]
    fn output_sensitivity_matches_the_svd() {
        let p = [C64::new(0.4, -0.9), C64::new(-1.1, 0.3), C64::new(0.2, 0.2)];
        let k = [C64::new(-0.7, 0.2), C64::new(0.3, 0.6), C64::new(-1.5, -0.4)];
        let kp: C64 = (0..3).map(|j| k[j] * p[j]).sum();
        let den = C64::new(1.0, 0.0) - kp;
        let s = nalgebra::Matrix3::<C64>::from_fn(|i, j| {
            (if i == j { C64::new(1.0, 0.0) } else { C64::new(0.0, 0.0) }) + p[i] * k[j] / den
        });
        let t = nalgebra::Matrix3::<C64>::identity() - s;
        let (ss, tt) = output_sensitivity(&p, &k);
        let sv = s.singular_values();
        let tv = t.singular_values();
        assert!((ss - sv.max()).abs() < 1e-12 * sv.max(), "{ss} vs {}", sv.max());
        assert!((tt - tv.max()).abs() < 1e-12 * tv.max(), "{tt} vs {}", tv.max());
    }
}
