//! The frequency response's solve at several frequencies at once: `(z_l I - H) y_l = qb`
//! for the upper Hessenberg `H` of [`super::statespace`] at [`LANES`] points `z_l`, each
//! lane with exactly the arithmetic of the one-point solve there (Gaussian elimination
//! with partial pivoting, the operations of `num_complex` written out on real and
//! imaginary parts), the lanes side by side in arrays so that the compiler keeps them in
//! vector registers and the latency of one lane's chain of operations hides behind the
//! others'. Imports nothing of rpfc.

use nalgebra::Complex;

type C64 = Complex<f64>;

/// The points a batched solve ([`solve_shifted_lanes`]) takes at once.
pub(super) const LANES: usize = 4;

/// `chunk` (1 to [`LANES`] points) padded with its last point.
pub(super) fn lanes_of(chunk: &[C64]) -> [C64; LANES] {
    let last = chunk[chunk.len() - 1];
    std::array::from_fn(|l| chunk.get(l).copied().unwrap_or(last))
}

/// Scratch space of [`solve_shifted_lanes`]: the matrix and the solution, real and
/// imaginary parts apart, one value per lane.
#[derive(Debug, Default)]
pub(super) struct LaneWork {
    mre: Vec<[f64; LANES]>,
    mim: Vec<[f64; LANES]>,
    yre: Vec<[f64; LANES]>,
    yim: Vec<[f64; LANES]>,
}

impl LaneWork {
    /// `d + Σ c_i y_i` of lane `l`, in the order and arithmetic of `Evaluator::at_z`.
    pub(super) fn dot(&self, c: &[f64], d: f64, l: usize) -> C64 {
        let mut o = C64::new(d, 0.0);
        for (i, cv) in c.iter().enumerate() {
            o += C64::new(self.yre[i][l], self.yim[i][l]) * *cv;
        }
        o
    }
}

/// `solve_shifted` at [`LANES`] points at once, each lane with exactly the arithmetic of
/// the one-point solve (the same operations in the same order: the same bits), the lanes
/// side by side so that the compiler can keep them in vector registers; a lane's pivoting
/// is a per-lane select. The solutions are left in `ws.yre`, `ws.yim`; lane `l` is valid
/// where the result's entry `l` is `true` (else `z_l` is an eigenvalue to working
/// precision, where `solve_shifted` returns `None`).
pub(super) fn solve_shifted_lanes(
    n: usize,
    h: &[f64],
    qb: &[f64],
    h_norm: f64,
    z: [C64; LANES],
    ws: &mut LaneWork,
) -> [bool; LANES] {
    const L: usize = LANES;
    type Lane = [f64; L];
    let zero: Lane = [0.0; L];
    // no clearing between solves: only the Hessenberg band (row `i` from column `i - 1`
    // on) is ever read, and every entry of it is written below
    for v in [&mut ws.mre, &mut ws.mim] {
        v.resize(n * n, zero);
    }
    for v in [&mut ws.yre, &mut ws.yim] {
        v.resize(n, zero);
    }
    // slices, not the vectors: their pointers stay in registers
    let (mre, mim, yre, yim) = (&mut ws.mre[..n * n], &mut ws.mim[..n * n], &mut ws.yre[..n], &mut ws.yim[..n]);
    let (zr, zi) = (z.map(|c| c.re), z.map(|c| c.im));
    for i in 0..n {
        for j in i.saturating_sub(1)..n {
            mre[i * n + j] = [-h[i * n + j]; L];
            mim[i * n + j] = zero;
        }
        for l in 0..L {
            mre[i * n + i][l] += zr[l];
            mim[i * n + i][l] += zi[l];
        }
        yre[i] = [qb[i]; L];
        yim[i] = zero;
    }
    let l1 = |re: f64, im: f64| re.abs() + im.abs();
    let select =
        |s: &[bool; L], yes: Lane, no: Lane| -> Lane { std::array::from_fn(|l| if s[l] { yes[l] } else { no[l] }) };
    let tiny: Lane = std::array::from_fn(|l| 1e-300_f64.max(1e-18 * (h_norm + l1(zr[l], zi[l]))));
    let mut ok = [true; L];
    for k in 0..n {
        let (kk, bk) = (k * n + k, (k + 1) * n + k);
        if k + 1 < n {
            let swap: [bool; L] = std::array::from_fn(|l| l1(mre[bk][l], mim[bk][l]) > l1(mre[kk][l], mim[kk][l]));
            if swap.iter().any(|s| *s) {
                for j in k..n {
                    let (a, b) = (k * n + j, (k + 1) * n + j);
                    let (xr, yr, xi, yi) = (mre[a], mre[b], mim[a], mim[b]);
                    (mre[a], mre[b]) = (select(&swap, yr, xr), select(&swap, xr, yr));
                    (mim[a], mim[b]) = (select(&swap, yi, xi), select(&swap, xi, yi));
                }
                let (xr, yr, xi, yi) = (yre[k], yre[k + 1], yim[k], yim[k + 1]);
                (yre[k], yre[k + 1]) = (select(&swap, yr, xr), select(&swap, xr, yr));
                (yim[k], yim[k + 1]) = (select(&swap, yi, xi), select(&swap, xi, yi));
            }
        }
        let (pr, pi) = (mre[kk], mim[kk]);
        for l in 0..L {
            if l1(pr[l], pi[l]) <= tiny[l] {
                ok[l] = false;
            }
        }
        if !ok.iter().any(|o| *o) {
            return ok;
        }
        if k + 1 < n {
            let (br, bi) = (mre[bk], mim[bk]);
            let apply: [bool; L] = std::array::from_fn(|l| l1(br[l], bi[l]) != 0.0);
            if apply.iter().any(|a| *a) {
                // f = below / p, the arithmetic of `Complex::div`
                let mut fr = zero;
                let mut fi = zero;
                for l in 0..L {
                    let ns = pr[l] * pr[l] + pi[l] * pi[l];
                    fr[l] = (br[l] * pr[l] + bi[l] * pi[l]) / ns;
                    fi[l] = (bi[l] * pr[l] - br[l] * pi[l]) / ns;
                }
                let all = apply.iter().all(|a| *a);
                // row k + 1 -= f row k (and the same on y), per lane where `apply`
                let update = |ar: &mut Lane, ai: &mut Lane, xr: Lane, xi: Lane| {
                    let mut nr = zero;
                    let mut ni = zero;
                    for l in 0..L {
                        nr[l] = ar[l] - (fr[l] * xr[l] - fi[l] * xi[l]);
                        ni[l] = ai[l] - (fr[l] * xi[l] + fi[l] * xr[l]);
                    }
                    if all {
                        (*ar, *ai) = (nr, ni);
                    } else {
                        (*ar, *ai) = (select(&apply, nr, *ar), select(&apply, ni, *ai));
                    }
                };
                let (top_re, low_re) = mre.split_at_mut((k + 1) * n);
                let (top_im, low_im) = mim.split_at_mut((k + 1) * n);
                let rows = top_re[k * n + k + 1..k * n + n].iter().zip(&top_im[k * n + k + 1..k * n + n]);
                for ((ar, ai), (xr, xi)) in low_re[k + 1..n].iter_mut().zip(low_im[k + 1..n].iter_mut()).zip(rows) {
                    update(ar, ai, *xr, *xi);
                }
                let (xr, xi) = (yre[k], yim[k]);
                update(&mut yre[k + 1], &mut yim[k + 1], xr, xi);
            }
        }
    }
    for k in (0..n).rev() {
        let (mut sr, mut si) = (yre[k], yim[k]);
        let row = mre[k * n + k + 1..k * n + n].iter().zip(&mim[k * n + k + 1..k * n + n]);
        for ((ar, ai), (vr, vi)) in row.zip(yre[k + 1..n].iter().zip(&yim[k + 1..n])) {
            for l in 0..L {
                // s -= a * y_j
                sr[l] -= ar[l] * vr[l] - ai[l] * vi[l];
                si[l] -= ar[l] * vi[l] + ai[l] * vr[l];
            }
        }
        let (dr, di) = (mre[k * n + k], mim[k * n + k]);
        for l in 0..L {
            // y_k = s / m_kk, the arithmetic of `Complex::div`
            let ns = dr[l] * dr[l] + di[l] * di[l];
            yre[k][l] = (sr[l] * dr[l] + si[l] * di[l]) / ns;
            yim[k][l] = (si[l] * dr[l] - sr[l] * di[l]) / ns;
        }
    }
    ok
}
