//! The multi-loop balanced disk margin at the measurements (Seiler, Packard and Gahinet
//! 2020, "An introduction to disk margins", section on multiloop margins, skew 0): every
//! measurement channel `j` perturbed at once by its own `f_j = (1 + δ_j / 2) / (1 - δ_j
//! / 2)`, `|δ_j| <= α` (complex: gain and phase together); the margin is the largest `α`
//! for which the loop stays stable, `α = 1 / max_ω μ_Δ(S_o - I/2)` over diagonal complex
//! `Δ`, `S_o = (I + L_o)^-1`, `L_o = -P K`.
//!
//! # Exact for this loop
//! With one command and three measurements the loop has rank one: the perturbed loop is
//! unstable at `ω` when `Σ_j K_j f_j P_j = 1`, that is `Σ_j u_j g_j = 1` with `u_j = K_j
//! P_j / (1 - K P)` and `g_j = f_j - 1 = δ_j / (1 - δ_j / 2)`. For `|δ| <= α < 2` the set of
//! `g` is a disk, center `c = 2α² / (4 - α²)`, radius `r = 4α / (4 - α²)`; the sum of
//! scaled disks is the disk of center `c U`, radius `r R` (`U = Σ u_j`, `R = Σ |u_j|`). The
//! smallest destabilizing `α` at `ω` is then the smallest root `s = α²` in `(0, 4)` of
//! `|4 - s V|² = 16 s R²`, `V = 1 + 2U`: `|V|² s² - (8 Re V + 16 R²) s + 16 = 0`. This is
//! `μ` exactly (no upper bound), and for one channel it is the SISO disk margin
//! `2 |1 + L| / |1 - L|`. Frequencies with no root below 4 contribute `α >= 2`; a margin of
//! 2 or more is reported as 2 (every channel's gain may then go to 0 or infinity: the
//! disk gain margin is unbounded).

use super::breaks::{FactorValue, Factors};
use super::statespace::{unit_point, Response, C64};

/// The size reported when no disk below 2 destabilizes the loop.
pub const UNBOUNDED: f64 = 2.0;

/// The smallest destabilizing disk size at one frequency from `P` and `K`.
pub fn disk_size(p: &[C64; 3], k: &[C64; 3]) -> f64 {
    let one = C64::new(1.0, 0.0);
    let kp: C64 = (0..3).map(|j| k[j] * p[j]).sum();
    let den = one - kp;
    if den.norm() == 0.0 {
        return 0.0;
    }
    let u: [C64; 3] = std::array::from_fn(|j| k[j] * p[j] / den);
    let big_u: C64 = u.iter().sum();
    let r: f64 = u.iter().map(|v| v.norm()).sum();
    let v = one + big_u * 2.0;
    let (a, b, c) = (v.norm_sqr(), -(8.0 * v.re + 16.0 * r * r), 16.0);
    if a == 0.0 {
        // linear: b s + 16 = 0
        return if b < 0.0 { (-c / b).sqrt().min(UNBOUNDED) } else { UNBOUNDED };
    }
    let disc = b * b - 4.0 * a * c;
    if disc < 0.0 {
        return UNBOUNDED;
    }
    let sq = disc.sqrt();
    // the smaller root, written to avoid cancellation: s1 s2 = c / a
    let q = -0.5 * (b + b.signum() * sq);
    let roots = [q / a, c / q];
    let s = roots.iter().copied().filter(|s| *s > 0.0 && s.is_finite()).fold(f64::INFINITY, f64::min);
    if s < 4.0 {
        s.sqrt()
    } else {
        UNBOUNDED
    }
}

/// The multi-loop disk margin `(α, frequency rad/s)` of a stable closed loop, on the
/// grid of `resp` (where the factors are `pk`, [`Factors::at_each_z`]) refined by golden
/// section; `(0, None)` when the closed loop is unstable.
pub fn multiloop_disk_margin(f: &Factors, resp: &Response, pk: &[FactorValue], stable: bool) -> (f64, Option<f64>) {
    if !stable {
        return (0.0, None);
    }
    let mut work = Vec::new();
    let dt = f.dt();
    let mut at = |w: f64| f.at_z(unit_point(w, dt), &mut work).map_or(f64::INFINITY, |(p, k)| disk_size(&p, &k));
    let om = &resp.omega;
    let sizes: Vec<f64> = pk.iter().map(|v| v.map_or(f64::INFINITY, |(p, k)| disk_size(&p, &k))).collect();
    let Some((best, &size)) = sizes.iter().enumerate().min_by(|x, y| x.1.total_cmp(y.1)) else {
        return (UNBOUNDED, None);
    };
    if size >= UNBOUNDED {
        return (UNBOUNDED, None);
    }
    let lo = om[best.saturating_sub(1)];
    let hi = om[(best + 1).min(om.len() - 1)];
    let (mut w, mut alpha) = (om[best], size);
    if hi > lo {
        let (wr, ar) = super::margins::golden_min(lo, hi, &mut at);
        if ar < alpha * (1.0 - 1e-12) {
            (w, alpha) = (wr, ar);
        }
    }
    (alpha, Some(w))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// One channel: the SISO disk margin `2 |1 + L| / |1 - L|`, `L = -K P`.
    #[test]
    fn one_channel_is_the_siso_disk_margin() {
        for (p, k) in [(C64::new(0.3, -1.2), C64::new(-0.8, 0.1)), (C64::new(2.0, 0.5), C64::new(-0.2, -0.4))] {
            let l = -(k * p);
            let want = 2.0 * (C64::new(1.0, 0.0) + l).norm() / (C64::new(1.0, 0.0) - l).norm();
            let zero = C64::new(0.0, 0.0);
            let got = disk_size(&[p, zero, zero], &[k, zero, zero]);
            if want < UNBOUNDED {
                assert!((got - want).abs() < 1e-12, "{got} vs {want}");
            } else {
                assert_eq!(got, UNBOUNDED);
            }
        }
    }

    /// At the computed size, perturbations `δ_j` on the boundary make the loop singular:
    /// `1 - Σ K_j f_j P_j = 0` for `f_j = (1 + δ_j/2) / (1 - δ_j/2)`, with every `|δ_j| = α`
    /// (the point of the disk sum that reaches 1 is the sum of the points of each disk in
    /// the direction of `u_j`), and no smaller disk reaches.
    #[test]
    fn the_destabilizing_perturbation_exists() {
        let p = [C64::new(0.4, -0.9), C64::new(-1.1, 0.3), C64::new(0.2, 0.2)];
        let k = [C64::new(-0.7, 0.2), C64::new(0.3, 0.6), C64::new(-1.5, -0.4)];
        let alpha = disk_size(&p, &k);
        assert!(alpha > 0.0 && alpha < UNBOUNDED, "{alpha}");
        let one = C64::new(1.0, 0.0);
        let kp: C64 = (0..3).map(|j| k[j] * p[j]).sum();
        let u: Vec<C64> = (0..3).map(|j| k[j] * p[j] / (one - kp)).collect();
        let s = alpha * alpha;
        let (c, r) = (2.0 * s / (4.0 - s), 4.0 * alpha / (4.0 - s));
        // the centre of the sum, and the direction from it to 1
        let centre: C64 = u.iter().map(|v| v * c).sum();
        let dir = (one - centre) / (one - centre).norm();
        let mut total = C64::new(0.0, 0.0);
        let mut f = [one; 3];
        for j in 0..3 {
            // the point g_j of disk j with u_j g_j = u_j c + r |u_j| dir
            let g = c + dir * r * u[j].norm() / u[j];
            total += u[j] * g;
            let delta = g / (one + g / 2.0);
            assert!((delta.norm() - alpha).abs() < 1e-9, "|δ| {} vs {alpha}", delta.norm());
            f[j] = (one + delta / 2.0) / (one - delta / 2.0);
        }
        assert!((total - one).norm() < 1e-9, "{total}");
        let char: C64 = one - (0..3).map(|j| k[j] * f[j] * p[j]).sum::<C64>();
        assert!(char.norm() < 1e-9, "{char}");
    }
}
