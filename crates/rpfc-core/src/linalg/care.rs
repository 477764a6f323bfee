//! Continuous-time algebraic Riccati equation (CARE), without LAPACK and without heap:
//!
//! ```text
//! A' P + P A - P B R^-1 B' P + Q = 0,      K = R^-1 B' P,      A - B K Hurwitz
//! ```
//!
//! # Method
//! 1. **Matrix sign function of the Hamiltonian** `H = [[A, -G], [-Q, -A']]`,
//!    `G = B R^-1 B'`, by the Newton iteration `Z <- (c Z + (c Z)^-1) / 2` with
//!    determinant scaling `c = |det Z|^(-1/2N)` (Byers 1987). With `W = sign(H)`, the
//!    stabilizing solution solves the overdetermined system
//!    `[W12; W22 + I] P = -[W11 + I; W21]` (solved by normal equations).
//! 2. **Newton-Kleinman refinement**, in correction form: with `K = R^-1 B' P`, solve
//!    the Lyapunov equation `(A - B K)' D + D (A - B K) = -Res(P)`, `P <- P + D`, while
//!    the residual decreases. Each Lyapunov equation is solved directly for the
//!    `N (N + 1) / 2` unknowns of the symmetric correction ([`lyapunov_direct`]).
//! 3. **Checks** on the result: finite, symmetric, positive semi-definite (pivoted
//!    Cholesky with a relative tolerance), `A - B K` Hurwitz (Routh-Hurwitz test on its
//!    characteristic polynomial, [`is_hurwitz`]), relative residual below
//!    [`MAX_RELATIVE_RESIDUAL`]. A non-stabilizing root also has a tiny residual; it is
//!    rejected by the Hurwitz test.
//!
//! [`solve_care_warm`] starts Newton-Kleinman from a previous solution (the SDRE loop
//! changes `A` a little each period) and falls back to the cold solve when that start
//! is not stabilizing. ([`lyapunov`], the sign-iteration Lyapunov solver of Roberts
//! (1971), is kept as an independent check of [`lyapunov_direct`].)
//!
//! Every iteration count is bounded ([`MAX_SIGN_ITERATIONS`], [`MAX_NEWTON_ITERATIONS`]);
//! the state size is at most [`MAX_CARE_STATES`] (checked at compile time).

// Indexing in this module uses loop indices bounded by `n <= 2 * MAX_CARE_STATES`
// (the buffer size, checked at compile time) or by the const-generic dimensions.
#![allow(clippy::indexing_slicing, clippy::needless_range_loop)]

use core::fmt;

use nalgebra::SMatrix;

use super::{all_finite, norm1, solve, solve_with_det};

/// Largest state dimension `N` accepted by [`solve_care`].
pub const MAX_CARE_STATES: usize = 6;
const MAX_H: usize = 2 * MAX_CARE_STATES;
/// Bound on the sign-function iterations (Hamiltonian and Lyapunov).
pub const MAX_SIGN_ITERATIONS: u32 = 100;
/// Bound on the Newton-Kleinman iterations.
pub const MAX_NEWTON_ITERATIONS: u32 = 12;
/// Largest accepted relative residual
/// `|A'P + PA - PGP + Q|_1 / (|A'P|_1 + |PA|_1 + |PGP|_1 + |Q|_1)`.
pub const MAX_RELATIVE_RESIDUAL: f64 = 1e-9;

/// Why the Riccati equation has no (acceptable) solution.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum CareError {
    /// An input contains NaN or an infinity.
    NonFinite,
    /// `R` is not symmetric positive definite.
    RNotPositiveDefinite,
    /// `Q` is not symmetric positive semi-definite.
    QNotPositiveSemidefinite,
    /// `(A, B)` is not stabilizable (or the Hamiltonian has eigenvalues on the imaginary
    /// axis): no stabilizing solution exists.
    NotStabilizable,
    /// The bounded iterations did not reach the required accuracy.
    NoConvergence {
        /// Iterations performed.
        iterations: u32,
    },
}

impl fmt::Display for CareError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::NonFinite => f.write_str("Riccati input is not finite"),
            Self::RNotPositiveDefinite => f.write_str("R is not symmetric positive definite"),
            Self::QNotPositiveSemidefinite => f.write_str("Q is not symmetric positive semi-definite"),
            Self::NotStabilizable => f.write_str("(A, B) is not stabilizable: no stabilizing Riccati solution"),
            Self::NoConvergence { iterations } => {
                write!(f, "Riccati iteration did not converge in {iterations} iterations")
            }
        }
    }
}

impl core::error::Error for CareError {}

fn symmetric_part<const N: usize>(m: &SMatrix<f64, N, N>) -> SMatrix<f64, N, N> {
    (m + m.transpose()) * 0.5
}

fn is_symmetric<const N: usize>(m: &SMatrix<f64, N, N>) -> bool {
    norm1(&(m - m.transpose())) <= 1e-12 * (1.0 + norm1(m))
}

/// Symmetric positive semi-definite test by pivoted Cholesky with relative tolerance
/// `tol * max diag`; `strict` asks for positive definite.
pub fn is_positive_semidefinite<const N: usize>(m: &SMatrix<f64, N, N>, tol: f64, strict: bool) -> bool {
    if !all_finite(m) || !is_symmetric(m) {
        return false;
    }
    let mut a = symmetric_part(m);
    let scale = (0..N).map(|i| a[(i, i)].abs()).fold(0.0_f64, f64::max);
    if scale == 0.0 {
        return !strict || N == 0;
    }
    let eps = tol * scale;
    let mut done = [false; MAX_H * 4];
    for _ in 0..N {
        // pivot: largest remaining diagonal
        let mut piv = usize::MAX;
        let mut best = f64::NEG_INFINITY;
        for i in 0..N {
            if !done.get(i).copied().unwrap_or(true) && a[(i, i)] > best {
                best = a[(i, i)];
                piv = i;
            }
        }
        if piv == usize::MAX {
            return false;
        }
        if best < -eps || (strict && best <= eps) {
            return false;
        }
        if let Some(d) = done.get_mut(piv) {
            *d = true;
        }
        if best <= eps {
            // numerically zero pivot: the rest of its row must be ~0 too
            for j in 0..N {
                if !done.get(j).copied().unwrap_or(true) && a[(piv, j)].abs() > libm::sqrt(eps * scale) * 10.0 {
                    return false;
                }
            }
            continue;
        }
        for i in 0..N {
            if done.get(i).copied().unwrap_or(true) {
                continue;
            }
            let f = a[(i, piv)] / best;
            for j in 0..N {
                if !done.get(j).copied().unwrap_or(true) {
                    a[(i, j)] -= f * a[(piv, j)];
                }
            }
        }
    }
    true
}

/// The relative residual of a candidate solution (see [`MAX_RELATIVE_RESIDUAL`]).
pub fn care_residual<const N: usize, const M: usize>(
    a: &SMatrix<f64, N, N>,
    b: &SMatrix<f64, N, M>,
    q: &SMatrix<f64, N, N>,
    r: &SMatrix<f64, M, M>,
    p: &SMatrix<f64, N, N>,
) -> f64 {
    let Some(rinv_bt) = solve(r, &b.transpose()) else {
        return f64::INFINITY;
    };
    let g = b * rinv_bt;
    residual_g(a, &g, q, p)
}

fn residual_g<const N: usize>(
    a: &SMatrix<f64, N, N>,
    g: &SMatrix<f64, N, N>,
    q: &SMatrix<f64, N, N>,
    p: &SMatrix<f64, N, N>,
) -> f64 {
    let atp = a.transpose() * p;
    let pa = p * a;
    let pgp = p * g * p;
    let res = atp + pa - pgp + q;
    let scale = norm1(&atp) + norm1(&pa) + norm1(&pgp) + norm1(q);
    if scale > 0.0 {
        norm1(&res) / scale
    } else {
        norm1(&res)
    }
}

/// Solve `A' X + X A + C = 0` for Hurwitz `A` by the scaled sign iteration.
/// Returns `None` when `A` is not Hurwitz (the iteration does not converge to `-I`).
pub fn lyapunov<const N: usize>(a: &SMatrix<f64, N, N>, c: &SMatrix<f64, N, N>) -> Option<SMatrix<f64, N, N>> {
    let id = SMatrix::<f64, N, N>::identity();
    let mut ak = *a;
    let mut ck = *c;
    let mut scaling = true;
    let mut prev_change = f64::INFINITY;
    for it in 0..MAX_SIGN_ITERATIONS {
        let (ai, det) = solve_with_det(&ak, &id)?;
        let gamma = if scaling && N > 0 { libm::pow(det.abs(), -1.0 / N as f64) } else { 1.0 };
        if !gamma.is_finite() || gamma <= 0.0 {
            return None;
        }
        let next = (ak * gamma + ai * (1.0 / gamma)) * 0.5;
        ck = (ck * gamma + ai.transpose() * ck * ai * (1.0 / gamma)) * 0.5;
        let change = norm1(&(next - ak)) / norm1(&next).max(1e-300);
        ak = next;
        if change < 1e-2 {
            scaling = false;
        }
        if change <= 1e-13 || (it > 3 && change < 1e-8 && change >= prev_change) {
            break;
        }
        prev_change = change;
    }
    if norm1(&(ak + id)) > 1e-8 {
        return None; // converged to a sign other than -I: A is not Hurwitz
    }
    let x = symmetric_part(&ck) * 0.5;
    all_finite(&x).then_some(x)
}

const MAX_SYM: usize = MAX_CARE_STATES * (MAX_CARE_STATES + 1) / 2;

/// Solve `A' X + X A + C = 0` for symmetric `X` directly: the `N (N + 1) / 2` unknowns
/// of the upper triangle from the same number of equations, by Gaussian elimination with
/// partial pivoting on a fixed stack buffer. `C` is symmetrized first. Returns `None`
/// when the system is singular (some `λ_i + λ_j = 0`) or not finite. Unlike
/// [`lyapunov`] it does not need `A` Hurwitz (nor check it).
pub fn lyapunov_direct<const N: usize>(a: &SMatrix<f64, N, N>, c: &SMatrix<f64, N, N>) -> Option<SMatrix<f64, N, N>> {
    if N == 0 || N > MAX_CARE_STATES || !all_finite(a) || !all_finite(c) {
        return None;
    }
    let m = N * (N + 1) / 2;
    // index of X_{ij}, i <= j, row-major over the upper triangle
    let idx = |i: usize, j: usize| {
        let (i, j) = if i <= j { (i, j) } else { (j, i) };
        i * N - i * (i + 1) / 2 + j
    };
    let mut mat = [[0.0_f64; MAX_SYM]; MAX_SYM];
    let mut rhs = [0.0_f64; MAX_SYM];
    for i in 0..N {
        for j in i..N {
            let row = idx(i, j);
            rhs[row] = -0.5 * (c[(i, j)] + c[(j, i)]);
            for k in 0..N {
                mat[row][idx(k, j)] += a[(k, i)];
                mat[row][idx(i, k)] += a[(k, j)];
            }
        }
    }
    let scale = (0..m).map(|r| (0..m).map(|k| mat[r][k].abs()).sum::<f64>()).fold(0.0_f64, f64::max);
    if !(scale > 0.0) {
        return None;
    }
    for col in 0..m {
        let mut piv = col;
        for r in (col + 1)..m {
            if mat[r][col].abs() > mat[piv][col].abs() {
                piv = r;
            }
        }
        if mat[piv][col].abs() <= 1e-14 * scale {
            return None;
        }
        mat.swap(piv, col);
        rhs.swap(piv, col);
        let p = mat[col][col];
        for r in (col + 1)..m {
            let f = mat[r][col] / p;
            if f != 0.0 {
                for k in col..m {
                    mat[r][k] -= f * mat[col][k];
                }
                rhs[r] -= f * rhs[col];
            }
        }
    }
    let mut sol = [0.0_f64; MAX_SYM];
    for r in (0..m).rev() {
        let mut v = rhs[r];
        for k in (r + 1)..m {
            v -= mat[r][k] * sol[k];
        }
        sol[r] = v / mat[r][r];
    }
    let mut x = SMatrix::<f64, N, N>::zeros();
    for i in 0..N {
        for j in 0..N {
            x[(i, j)] = sol[idx(i, j)];
        }
    }
    all_finite(&x).then_some(x)
}

/// The characteristic polynomial `det(sI - A) = s^N + c[N-1] s^(N-1) + ... + c[0]`
/// (Faddeev-LeVerrier), returned as `[1, c[N-1], ..., c[0]]` in the first `N + 1` slots.
pub fn characteristic_polynomial<const N: usize>(a: &SMatrix<f64, N, N>) -> [f64; MAX_H + 1] {
    let mut coef = [0.0; MAX_H + 1];
    coef[0] = 1.0;
    let id = SMatrix::<f64, N, N>::identity();
    let mut m = SMatrix::<f64, N, N>::zeros();
    let mut c_prev = 1.0;
    for k in 1..=N.min(MAX_H) {
        m = a * m + id * c_prev;
        let c = -(a * m).trace() / k as f64;
        coef[k] = c;
        c_prev = c;
    }
    coef
}

/// `true` when every eigenvalue of `A` has a negative real part: the Routh-Hurwitz test
/// on the characteristic polynomial (every entry of the Routh array's first column
/// strictly positive). Exact in exact arithmetic; `false` for non-finite input.
pub fn is_hurwitz<const N: usize>(a: &SMatrix<f64, N, N>) -> bool {
    if !all_finite(a) || N == 0 || N > MAX_H {
        return N == 0;
    }
    let p = characteristic_polynomial(a);
    // Routh array: rows of length ceil((N+1)/2)
    const W: usize = MAX_H / 2 + 1;
    let mut prev2 = [0.0; W];
    let mut prev1 = [0.0; W];
    for j in 0..W {
        if 2 * j <= N {
            prev2[j] = p[2 * j];
        }
        if 2 * j < N {
            prev1[j] = p[2 * j + 1];
        }
    }
    if !(prev2[0] > 0.0) {
        return false;
    }
    for _row in 1..=N {
        let pivot = prev1[0];
        if !(pivot > 0.0) || !pivot.is_finite() {
            return false;
        }
        let mut next = [0.0; W];
        for j in 0..W - 1 {
            next[j] = (pivot * prev2[j + 1] - prev2[0] * prev1[j + 1]) / pivot;
        }
        prev2 = prev1;
        prev1 = next;
    }
    true
}

/// Inverse of the leading `n x n` block of `m` in place (Gauss-Jordan, partial pivoting).
/// Returns `|det|`, or `None` when singular.
fn invert_block(m: &mut [[f64; MAX_H]; MAX_H], n: usize) -> Option<f64> {
    let mut scale = 0.0_f64;
    for j in 0..n {
        let s: f64 = (0..n).map(|i| m[i][j].abs()).sum();
        scale = scale.max(s);
    }
    if !(scale > 0.0) || !scale.is_finite() {
        return None;
    }
    let mut inv = [[0.0; MAX_H]; MAX_H];
    for (i, row) in inv.iter_mut().enumerate().take(n) {
        row[i] = 1.0;
    }
    let mut det = 1.0_f64;
    for col in 0..n {
        let mut piv = col;
        for r in (col + 1)..n {
            if m[r][col].abs() > m[piv][col].abs() {
                piv = r;
            }
        }
        let p = m[piv][col];
        if p.abs() <= 1e-14 * scale {
            return None;
        }
        m.swap(piv, col);
        inv.swap(piv, col);
        det *= p.abs();
        let pinv = 1.0 / p;
        for j in 0..n {
            m[col][j] *= pinv;
            inv[col][j] *= pinv;
        }
        for r in 0..n {
            if r != col {
                let f = m[r][col];
                if f != 0.0 {
                    for j in 0..n {
                        m[r][j] -= f * m[col][j];
                        inv[r][j] -= f * inv[col][j];
                    }
                }
            }
        }
    }
    *m = inv;
    det.is_finite().then_some(det)
}

fn check_inputs<const N: usize, const M: usize>(
    a: &SMatrix<f64, N, N>,
    b: &SMatrix<f64, N, M>,
    q: &SMatrix<f64, N, N>,
    r: &SMatrix<f64, M, M>,
) -> Result<SMatrix<f64, N, N>, CareError> {
    const { assert!(N >= 1 && N <= MAX_CARE_STATES, "solve_care: N must be in 1..=MAX_CARE_STATES") };
    if !all_finite(a) || !all_finite(b) || !all_finite(q) || !all_finite(r) {
        return Err(CareError::NonFinite);
    }
    if !is_positive_semidefinite(r, 1e-13, true) {
        return Err(CareError::RNotPositiveDefinite);
    }
    if !is_positive_semidefinite(q, 1e-13, false) {
        return Err(CareError::QNotPositiveSemidefinite);
    }
    let rinv_bt = solve(r, &b.transpose()).ok_or(CareError::RNotPositiveDefinite)?;
    Ok(b * rinv_bt)
}

/// One Newton step from `p` in correction form: solve
/// `(A - G P)' D + D (A - G P) = -Res(P)` and return `P + D`, or `None` if `A - G P` is
/// not Hurwitz. (Equal to the Kleinman step in exact arithmetic; solving for the small
/// correction instead of the whole `P` keeps the Lyapunov solver's relative error on the
/// correction only.)
fn kleinman_step<const N: usize>(
    a: &SMatrix<f64, N, N>,
    g: &SMatrix<f64, N, N>,
    q: &SMatrix<f64, N, N>,
    p: &SMatrix<f64, N, N>,
) -> Option<SMatrix<f64, N, N>> {
    let ac = a - g * p;
    let res = a.transpose() * p + p * a - p * g * p + q;
    let d = lyapunov_direct(&ac, &res)?;
    Some(p + d)
}

/// Final acceptance checks; returns the symmetrized solution.
fn accept<const N: usize>(
    a: &SMatrix<f64, N, N>,
    g: &SMatrix<f64, N, N>,
    q: &SMatrix<f64, N, N>,
    p: &SMatrix<f64, N, N>,
    iterations: u32,
) -> Result<SMatrix<f64, N, N>, CareError> {
    let p = symmetric_part(p);
    if !all_finite(&p) {
        return Err(CareError::NoConvergence { iterations });
    }
    if !is_hurwitz(&(a - g * p)) || !is_positive_semidefinite(&p, 1e-10, false) {
        return Err(CareError::NotStabilizable);
    }
    if residual_g(a, g, q, &p) > MAX_RELATIVE_RESIDUAL {
        return Err(CareError::NoConvergence { iterations });
    }
    Ok(p)
}

/// Refine by Newton-Kleinman until the residual stops improving; returns (P, iterations).
fn refine<const N: usize>(
    a: &SMatrix<f64, N, N>,
    g: &SMatrix<f64, N, N>,
    q: &SMatrix<f64, N, N>,
    p0: &SMatrix<f64, N, N>,
    max_iter: u32,
) -> Option<(SMatrix<f64, N, N>, u32)> {
    let mut p = *p0;
    let mut res = residual_g(a, g, q, &p);
    let mut used = 0;
    for it in 0..max_iter {
        let next = kleinman_step(a, g, q, &p)?;
        let next_res = residual_g(a, g, q, &next);
        let change = norm1(&(next - p)) / norm1(&next).max(1e-300);
        used = it + 1;
        if next_res < res || !res.is_finite() {
            p = next;
            res = next_res;
        } else {
            break;
        }
        if change < 1e-14 || res < 1e-15 {
            break;
        }
    }
    Some((p, used))
}

/// Solve the CARE `A' P + P A - P B R^-1 B' P + Q = 0` for the stabilizing solution.
///
/// ```
/// use rpfc_core::nalgebra::{Matrix1, Matrix2, Vector2};
/// use rpfc_core::linalg::solve_care;
/// // double integrator, Q = I, R = 1: P = [[sqrt 3, 1], [1, sqrt 3]]
/// let a = Matrix2::new(0.0, 1.0, 0.0, 0.0);
/// let b = Vector2::new(0.0, 1.0);
/// let p = solve_care(&a, &b, &Matrix2::identity(), &Matrix1::new(1.0)).unwrap();
/// let s3 = 3f64.sqrt();
/// assert!((p - Matrix2::new(s3, 1.0, 1.0, s3)).norm() < 1e-12);
/// ```
pub fn solve_care<const N: usize, const M: usize>(
    a: &SMatrix<f64, N, N>,
    b: &SMatrix<f64, N, M>,
    q: &SMatrix<f64, N, N>,
    r: &SMatrix<f64, M, M>,
) -> Result<SMatrix<f64, N, N>, CareError> {
    let g = check_inputs(a, b, q, r)?;
    let q = symmetric_part(q);
    let n2 = 2 * N;
    // Hamiltonian
    let mut z = [[0.0_f64; MAX_H]; MAX_H];
    for i in 0..N {
        for j in 0..N {
            z[i][j] = a[(i, j)];
            z[i][j + N] = -g[(i, j)];
            z[i + N][j] = -q[(i, j)];
            z[i + N][j + N] = -a[(j, i)];
        }
    }
    let mut scaling = true;
    let mut prev_change = f64::INFINITY;
    let mut iterations = 0;
    let mut converged = false;
    for it in 0..MAX_SIGN_ITERATIONS {
        iterations = it + 1;
        let mut zi = z;
        let det = invert_block(&mut zi, n2).ok_or(CareError::NotStabilizable)?;
        let c = if scaling { libm::pow(det, -1.0 / n2 as f64) } else { 1.0 };
        if !c.is_finite() || c <= 0.0 {
            return Err(CareError::NoConvergence { iterations });
        }
        let (mut diff, mut size) = (0.0_f64, 0.0_f64);
        let mut next = [[0.0_f64; MAX_H]; MAX_H];
        for i in 0..n2 {
            for j in 0..n2 {
                next[i][j] = 0.5 * (c * z[i][j] + zi[i][j] / c);
            }
        }
        for j in 0..n2 {
            let (mut dcol, mut scol) = (0.0, 0.0);
            for i in 0..n2 {
                dcol += (next[i][j] - z[i][j]).abs();
                scol += next[i][j].abs();
            }
            diff = diff.max(dcol);
            size = size.max(scol);
        }
        z = next;
        let change = diff / size.max(1e-300);
        if !change.is_finite() {
            return Err(CareError::NoConvergence { iterations });
        }
        if change < 1e-2 {
            scaling = false;
        }
        if change <= 1e-13 || (it > 3 && change < 1e-8 && change >= prev_change) {
            converged = true;
            break;
        }
        prev_change = change;
    }
    if !converged {
        return Err(CareError::NoConvergence { iterations });
    }
    let id = SMatrix::<f64, N, N>::identity();
    let mut w11 = SMatrix::<f64, N, N>::zeros();
    let mut w12 = w11;
    let mut w21 = w11;
    let mut w22 = w11;
    for i in 0..N {
        for j in 0..N {
            w11[(i, j)] = z[i][j];
            w12[(i, j)] = z[i][j + N];
            w21[(i, j)] = z[i + N][j];
            w22[(i, j)] = z[i + N][j + N];
        }
    }
    let w22i = w22 + id;
    let normal = w12.transpose() * w12 + w22i.transpose() * w22i;
    let rhs = -(w12.transpose() * (w11 + id) + w22i.transpose() * w21);
    // the normal equations square the stacked system's condition number: when a barely
    // reachable fast mode makes P large (|P| ~ 1e6), they are singular to working
    // precision although each block equation alone is not; then solve one block
    // equation, W12 P = -(W11 + I) or (W22 + I) P = -W21 (Newton refines either)
    let p = solve(&normal, &rhs)
        .or_else(|| solve(&w12, &(-(w11 + id))))
        .or_else(|| solve(&w22i, &(-w21)))
        .ok_or(CareError::NotStabilizable)?;
    let p = symmetric_part(&p);
    let (p, nk) = refine(a, &g, &q, &p, 4).ok_or(CareError::NotStabilizable)?;
    accept(a, &g, &q, &p, iterations + nk)
}

/// [`solve_care`] warm-started from `p0` (a solution for a nearby `A`): Newton-Kleinman
/// from `K = R^-1 B' p0` when that gain stabilizes `A`, the cold solve otherwise.
pub fn solve_care_warm<const N: usize, const M: usize>(
    a: &SMatrix<f64, N, N>,
    b: &SMatrix<f64, N, M>,
    q: &SMatrix<f64, N, N>,
    r: &SMatrix<f64, M, M>,
    p0: &SMatrix<f64, N, N>,
) -> Result<SMatrix<f64, N, N>, CareError> {
    let g = check_inputs(a, b, q, r)?;
    let qs = symmetric_part(q);
    if all_finite(p0)
        && is_hurwitz(&(a - g * p0))
        && let Some((p, nk)) = refine(a, &g, &qs, &symmetric_part(p0), MAX_NEWTON_ITERATIONS)
        && let Ok(p) = accept(a, &g, &qs, &p, nk)
    {
        return Ok(p);
    }
    solve_care(a, b, q, r)
}

#[cfg(test)]
mod tests;
