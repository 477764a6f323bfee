//! Small dense linear algebra on fixed-size nalgebra matrices, without heap and without
//! panics: a pivoted linear solve, the matrix exponential, and the zero-order-hold
//! discretization of eq (8) (corrected in PAPER-NOTES).
//!
//! # Matrix exponential
//! Scaling and squaring with a diagonal Padé approximant of degree 3, 5, 7, 9 or 13 chosen
//! from the 1-norm (Higham 2005, "The scaling and squaring method for the matrix
//! exponential revisited"), accurate to about unit roundoff in exact arithmetic.
//!
//! # Zero-order hold (eq 8, corrected)
//! For `x' = A x + B u + d` with `u`, `d` held over a period `Ts`:
//! `x(k+1) = G x(k) + H u(k) + N d(k)` with `G = e^{A Ts}`, `N = ∫_0^Ts e^{A t} dt` and
//! `H = N B`. Both come from one Van Loan block exponential:
//! `expm([[A, I], [0, 0]] Ts) = [[G, N], [0, I]]`, evaluated in block form by [`zoh`]
//! (3x3 Taylor series with scaling and squaring) and checked against the 6x6 Padé
//! evaluation [`zoh_van_loan`].
//!
//! # Riccati
//! [`solve_care`] solves the continuous algebraic Riccati equation (see [`care`]).

// Element access `m[(i, j)]` in this module only uses loop indices bounded by the
// const-generic dimensions (`i < R`, `j < C`), so it cannot go out of bounds.
#![allow(clippy::indexing_slicing)]

use nalgebra::SMatrix;

use crate::{Matrix3, Vector3};

pub mod care;
pub use care::{
    care_residual, is_hurwitz, lyapunov, lyapunov_direct, solve_care, solve_care_warm, CareError, MAX_CARE_STATES,
};

/// Largest number of squarings `expm` performs; a matrix whose norm would need more is
/// reported as `None` (its exponential overflows f64 anyway).
pub const MAX_SQUARINGS: u32 = 60;

/// The 1-norm (maximum absolute column sum).
pub fn norm1<const R: usize, const C: usize>(a: &SMatrix<f64, R, C>) -> f64 {
    let mut best = 0.0_f64;
    for j in 0..C {
        let mut s = 0.0;
        for i in 0..R {
            s += a[(i, j)].abs();
        }
        if s > best || s.is_nan() {
            best = s;
        }
    }
    best
}

/// `true` when every entry is finite.
pub fn all_finite<const R: usize, const C: usize>(a: &SMatrix<f64, R, C>) -> bool {
    a.iter().all(|v| v.is_finite())
}

/// Solve `A X = B` by Gaussian elimination with partial pivoting.
///
/// Returns `None` when `A` is singular to working precision (a pivot below
/// `1e-14 ||A||_1`) or when any input is not finite.
///
/// ```
/// use rpfc_core::nalgebra::{Matrix2, Vector2};
/// let x = rpfc_core::linalg::solve(&Matrix2::new(2.0, 1.0, 1.0, 3.0), &Vector2::new(3.0, 5.0)).unwrap();
/// assert!((x - Vector2::new(0.8, 1.4)).norm() < 1e-14);
/// ```
pub fn solve<const N: usize, const K: usize>(
    a: &SMatrix<f64, N, N>,
    b: &SMatrix<f64, N, K>,
) -> Option<SMatrix<f64, N, K>> {
    solve_with_det(a, b).map(|(x, _)| x)
}

/// [`solve`], also returning `det(A)`.
pub fn solve_with_det<const N: usize, const K: usize>(
    a: &SMatrix<f64, N, N>,
    b: &SMatrix<f64, N, K>,
) -> Option<(SMatrix<f64, N, K>, f64)> {
    if !all_finite(a) || !all_finite(b) {
        return None;
    }
    let scale = norm1(a);
    if scale <= 0.0 {
        return None;
    }
    let tol = 1e-14 * scale;
    let mut m = *a;
    let mut x = *b;
    let mut det = 1.0;
    for col in 0..N {
        // pivot
        let mut piv = col;
        let mut best = m[(col, col)].abs();
        for r in (col + 1)..N {
            let v = m[(r, col)].abs();
            if v > best {
                best = v;
                piv = r;
            }
        }
        if best <= tol {
            return None;
        }
        if piv != col {
            m.swap_rows(piv, col);
            x.swap_rows(piv, col);
            det = -det;
        }
        let p = m[(col, col)];
        det *= p;
        for r in (col + 1)..N {
            let f = m[(r, col)] / p;
            if f != 0.0 {
                for c in col..N {
                    m[(r, c)] -= f * m[(col, c)];
                }
                for c in 0..K {
                    x[(r, c)] -= f * x[(col, c)];
                }
            }
        }
    }
    // back substitution
    for col in (0..N).rev() {
        let p = m[(col, col)];
        for c in 0..K {
            let mut s = x[(col, c)];
            for j in (col + 1)..N {
                s -= m[(col, j)] * x[(j, c)];
            }
            x[(col, c)] = s / p;
        }
    }
    if all_finite(&x) {
        Some((x, det))
    } else {
        None
    }
}

/// Inverse of `A`, or `None` when singular or not finite.
pub fn inverse<const N: usize>(a: &SMatrix<f64, N, N>) -> Option<SMatrix<f64, N, N>> {
    solve(a, &SMatrix::<f64, N, N>::identity())
}

const PADE3: [f64; 4] = [120.0, 60.0, 12.0, 1.0];
const PADE5: [f64; 6] = [30240.0, 15120.0, 3360.0, 420.0, 30.0, 1.0];
const PADE7: [f64; 8] = [17297280.0, 8648640.0, 1995840.0, 277200.0, 25200.0, 1512.0, 56.0, 1.0];
const PADE9: [f64; 10] =
    [17643225600.0, 8821612800.0, 2075673600.0, 302702400.0, 30270240.0, 2162160.0, 110880.0, 3960.0, 90.0, 1.0];
const PADE13: [f64; 14] = [
    64764752532480000.0,
    32382376266240000.0,
    7771770303897600.0,
    1187353796428800.0,
    129060195264000.0,
    10559470521600.0,
    670442572800.0,
    33522128640.0,
    1323241920.0,
    40840800.0,
    960960.0,
    16380.0,
    182.0,
    1.0,
];
const THETA3: f64 = 1.495585217958292e-2;
const THETA5: f64 = 0.253_939_833_006_323;
const THETA7: f64 = 9.504178996162932e-1;
const THETA9: f64 = 2.097847961257068;
const THETA13: f64 = 5.371920351148152;

/// Padé numerator/denominator parts `U` (odd) and `V` (even) for degree `m` in {3,5,7,9}.
fn pade_low<const N: usize>(a: &SMatrix<f64, N, N>, c: &[f64]) -> (SMatrix<f64, N, N>, SMatrix<f64, N, N>) {
    let id = SMatrix::<f64, N, N>::identity();
    let a2 = a * a;
    let mut pow = id; // A^(2j)
    let mut u = SMatrix::<f64, N, N>::zeros();
    let mut v = SMatrix::<f64, N, N>::zeros();
    let mut iter = c.chunks_exact(2);
    for pair in iter.by_ref() {
        if let [even, odd] = pair {
            v += pow * *even;
            u += pow * *odd;
        }
        pow *= a2;
    }
    (a * u, v)
}

/// The matrix exponential `e^A`.
///
/// Returns `None` when `A` is not finite or its norm is so large that the result would
/// overflow (more than [`MAX_SQUARINGS`] squarings).
///
/// ```
/// use rpfc_core::nalgebra::Matrix2;
/// // rotation generator: expm([[0, -w], [w, 0]]) is the rotation by w
/// let w = 0.7_f64;
/// let e = rpfc_core::linalg::expm(&Matrix2::new(0.0, -w, w, 0.0)).unwrap();
/// assert!((e - Matrix2::new(w.cos(), -w.sin(), w.sin(), w.cos())).norm() < 1e-15);
/// ```
pub fn expm<const N: usize>(a: &SMatrix<f64, N, N>) -> Option<SMatrix<f64, N, N>> {
    if !all_finite(a) {
        return None;
    }
    let nrm = norm1(a);
    let (u, v, squarings) = if nrm <= THETA3 {
        let (u, v) = pade_low(a, &PADE3);
        (u, v, 0)
    } else if nrm <= THETA5 {
        let (u, v) = pade_low(a, &PADE5);
        (u, v, 0)
    } else if nrm <= THETA7 {
        let (u, v) = pade_low(a, &PADE7);
        (u, v, 0)
    } else if nrm <= THETA9 {
        let (u, v) = pade_low(a, &PADE9);
        (u, v, 0)
    } else {
        let ratio = nrm / THETA13;
        let s = if ratio <= 1.0 { 0.0 } else { libm::ceil(crate::math::log2(ratio)) };
        if !(s <= MAX_SQUARINGS as f64) {
            return None;
        }
        let s = s as u32;
        let scaled = a * crate::math::pow(2.0, -(s as f64));
        let b = &PADE13;
        let id = SMatrix::<f64, N, N>::identity();
        let a2 = scaled * scaled;
        let a4 = a2 * a2;
        let a6 = a4 * a2;
        let u_in = a6 * (a6 * b[13] + a4 * b[11] + a2 * b[9]) + a6 * b[7] + a4 * b[5] + a2 * b[3] + id * b[1];
        let u = scaled * u_in;
        let v = a6 * (a6 * b[12] + a4 * b[10] + a2 * b[8]) + a6 * b[6] + a4 * b[4] + a2 * b[2] + id * b[0];
        (u, v, s)
    };
    let mut r = solve(&(v - u), &(v + u))?;
    for _ in 0..squarings {
        r = r * r;
    }
    if all_finite(&r) {
        Some(r)
    } else {
        None
    }
}

/// Zero-order-hold discretization of `x' = A x + B u + d` over one period (eq 8).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Zoh {
    /// `G = e^{A Ts}`.
    pub g: Matrix3,
    /// `N = ∫_0^Ts e^{A t} dt` (the disturbance input matrix; `H = N B`).
    pub n: Matrix3,
}

impl Zoh {
    /// `H = N B`, the input matrix for the held command.
    pub fn h(&self, b: &Vector3) -> Vector3 {
        self.n * b
    }
}

/// Terms of the Taylor series in [`zoh`] (after scaling `||A h||_1 <= 0.5`, the
/// truncation error is below `0.5^15 / 16! ~ 1.5e-18`).
const ZOH_TAYLOR_TERMS: u32 = 15;
/// Largest number of halvings in [`zoh`].
const ZOH_MAX_SQUARINGS: u32 = 40;

/// Discretize `A` over `ts`: the Van Loan block exponential
/// `expm([[A, I], [0, 0]] ts) = [[G, N], [0, I]]`, evaluated in block form.
///
/// The series of the block exponential is `N(h) = Σ_k A^k h^(k+1) / (k+1)!` and
/// `G(h) = I + A N(h)`: with `h = ts / 2^s` chosen so that `||A h||_1 <= 0.5`, `N(h)` is
/// summed by Horner's rule (15 terms) and the step is doubled `s` times
/// with `N(2h) = N(h) + G(h) N(h)`, `G(2h) = G(h)^2`. This needs only 3x3 products (about
/// five times fewer operations than the 6x6 Padé exponential, [`zoh_van_loan`], against
/// which it is tested).
///
/// Returns `None` for non-finite input or a non-positive `ts`.
pub fn zoh(a: &Matrix3, ts: f64) -> Option<Zoh> {
    if !(ts > 0.0) || !ts.is_finite() || !all_finite(a) {
        return None;
    }
    let nrm = norm1(a) * ts;
    let mut s = 0u32;
    let mut h = ts;
    let mut scaled = nrm;
    while scaled > 0.5 {
        if s >= ZOH_MAX_SQUARINGS {
            return None;
        }
        s += 1;
        h *= 0.5;
        scaled *= 0.5;
    }
    let (g, n) = if a.m31 == 0.0 && a.m32 == 0.0 {
        // the SDC structure (servo row [0, 0, -1/tau]): the same series on
        // block-triangular matrices, about half the products
        let (g, n) =
            zoh_series(&Tri::from(a), h, s, Tri::identity(), |x, y| x.mul(y), |x, f| x.scale(f), |x, y| x.add(y));
        (g.to_matrix(), n.to_matrix())
    } else {
        zoh_series(a, h, s, Matrix3::identity(), |x, y| x * y, |x, f| x * f, |x, y| x + y)
    };
    if all_finite(&g) && all_finite(&n) {
        Some(Zoh { g, n })
    } else {
        None
    }
}

/// The Taylor series of the Van Loan block (Horner), then `s` doublings.
fn zoh_series<M: Copy>(
    a: &M,
    h: f64,
    s: u32,
    id: M,
    mul: impl Fn(&M, &M) -> M,
    scale: impl Fn(&M, f64) -> M,
    add: impl Fn(&M, &M) -> M,
) -> (M, M) {
    let ah = scale(a, h);
    // N/h = I + Ah/2 (I + Ah/3 (I + ... (I + Ah/(K+1))))
    let mut acc = id;
    for k in (1..ZOH_TAYLOR_TERMS).rev() {
        acc = add(&id, &scale(&mul(&ah, &acc), 1.0 / (k as f64 + 1.0)));
    }
    let mut n = scale(&acc, h);
    let mut g = add(&id, &mul(a, &n));
    for _ in 0..s {
        n = add(&n, &mul(&g, &n));
        g = mul(&g, &g);
    }
    (g, n)
}

/// A 3x3 matrix `[[m, c], [0, s]]` with a 2x2 block `m`, a column `c` and a scalar `s`:
/// the shape of the SDC matrix and of its exponential.
#[derive(Debug, Clone, Copy)]
struct Tri {
    m: nalgebra::Matrix2<f64>,
    c: nalgebra::Vector2<f64>,
    s: f64,
}

impl Tri {
    fn from(a: &Matrix3) -> Self {
        Self {
            m: nalgebra::Matrix2::new(a.m11, a.m12, a.m21, a.m22),
            c: nalgebra::Vector2::new(a.m13, a.m23),
            s: a.m33,
        }
    }
    fn identity() -> Self {
        Self { m: nalgebra::Matrix2::identity(), c: nalgebra::Vector2::zeros(), s: 1.0 }
    }
    fn mul(&self, o: &Self) -> Self {
        Self { m: self.m * o.m, c: self.m * o.c + self.c * o.s, s: self.s * o.s }
    }
    fn scale(&self, f: f64) -> Self {
        Self { m: self.m * f, c: self.c * f, s: self.s * f }
    }
    fn add(&self, o: &Self) -> Self {
        Self { m: self.m + o.m, c: self.c + o.c, s: self.s + o.s }
    }
    fn to_matrix(self) -> Matrix3 {
        Matrix3::new(self.m.m11, self.m.m12, self.c.x, self.m.m21, self.m.m22, self.c.y, 0.0, 0.0, self.s)
    }
}

/// The reference discretization: the 6x6 Van Loan block exponential
/// `expm([[A, I], [0, 0]] ts)` by [`expm`] (Padé). Slower than [`zoh`]; kept as its
/// independent check.
pub fn zoh_van_loan(a: &Matrix3, ts: f64) -> Option<Zoh> {
    if !(ts > 0.0) || !ts.is_finite() {
        return None;
    }
    let mut m = SMatrix::<f64, 6, 6>::zeros();
    for i in 0..3 {
        for j in 0..3 {
            m[(i, j)] = a[(i, j)] * ts;
        }
        m[(i, i + 3)] = ts;
    }
    let e = expm(&m)?;
    let g: Matrix3 = e.fixed_view::<3, 3>(0, 0).into_owned();
    let n: Matrix3 = e.fixed_view::<3, 3>(0, 3).into_owned();
    Some(Zoh { g, n })
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Matrix2, Matrix4};

    #[test]
    fn expm_rotation_generator() {
        for &w in &[1e-4, 0.3, 1.0, 2.5, 7.0, 40.0] {
            let e = expm(&Matrix2::new(0.0, -w, w, 0.0)).unwrap();
            let exact = Matrix2::new(libm::cos(w), -libm::sin(w), libm::sin(w), libm::cos(w));
            assert!((e - exact).norm() < 1e-13 * (1.0 + w), "w={w}: {}", (e - exact).norm());
        }
    }

    #[test]
    fn expm_diagonal_and_nilpotent() {
        let d = Matrix4::from_diagonal(&nalgebra::Vector4::new(-3.0, 0.5, 2.0, -20.0));
        let e = expm(&d).unwrap();
        for i in 0..4 {
            let ex = libm::exp(d[(i, i)]);
            assert!((e[(i, i)] - ex).abs() < 1e-14 * ex.max(1.0) * 10.0);
        }
        // Jordan block: expm([[l, 1], [0, l]]) = e^l [[1, 1], [0, 1]]
        let l = -1.3;
        let e = expm(&Matrix2::new(l, 1.0, 0.0, l)).unwrap();
        let el = libm::exp(l);
        assert!((e - Matrix2::new(el, el, 0.0, el)).norm() < 1e-15);
    }

    #[test]
    fn expm_rejects_non_finite() {
        assert!(expm(&Matrix2::new(f64::NAN, 0.0, 0.0, 0.0)).is_none());
        assert!(expm(&Matrix2::new(1e300, 0.0, 0.0, 1e300)).is_none());
    }

    #[test]
    fn zoh_first_order_lag() {
        // x' = -x/tau + u/tau  ->  G = e^{-Ts/tau}, N = tau (1 - e^{-Ts/tau})
        let tau = 0.1;
        let ts = 0.01;
        let mut a = Matrix3::zeros();
        a[(0, 0)] = -1.0 / tau;
        a[(1, 1)] = -2.0;
        a[(2, 2)] = 0.0; // pure integrator: N = Ts
        let z = zoh(&a, ts).unwrap();
        // the general (non block-triangular) path gives the same
        let mut full = a;
        full[(2, 0)] = 1e-300;
        let zf = zoh(&full, ts).unwrap();
        assert!((zf.g - z.g).norm() < 1e-15 && (zf.n - z.n).norm() < 1e-16);
        let g0 = libm::exp(-ts / tau);
        assert!((z.g[(0, 0)] - g0).abs() < 1e-15);
        assert!((z.n[(0, 0)] - tau * (1.0 - g0)).abs() < 1e-16);
        assert!((z.n[(1, 1)] - (1.0 - libm::exp(-2.0 * ts)) / 2.0).abs() < 1e-16);
        assert!((z.n[(2, 2)] - ts).abs() < 1e-17);
        let b = Vector3::new(1.0 / tau, 0.0, 0.0);
        assert!((z.h(&b)[0] - (1.0 - g0)).abs() < 1e-15);
    }

    #[test]
    fn zoh_agrees_with_van_loan_pade() {
        let af = crate::Airframe::default();
        for alpha in [-40.0, -10.0, 0.0, 3.0, 15.0, 25.0, 60.0] {
            for ts in [1e-4, 0.01, 0.05, 0.3] {
                let a = af.sdc_a(alpha);
                let fast = zoh(&a, ts).unwrap();
                let reference = zoh_van_loan(&a, ts).unwrap();
                let eg = (fast.g - reference.g).norm() / reference.g.norm();
                let en = (fast.n - reference.n).norm() / reference.n.norm();
                assert!(eg < 1e-13 && en < 1e-13, "alpha {alpha} ts {ts}: {eg:e} {en:e}");
            }
        }
        // a general matrix (last row not [0, 0, x]) through the general path
        let g = Matrix3::new(-1.0, 2.0, 0.5, -3.0, -1.0, 1.0, 0.7, -0.2, -0.5);
        let (fast, reference) = (zoh(&g, 0.05).unwrap(), zoh_van_loan(&g, 0.05).unwrap());
        assert!((fast.g - reference.g).norm() < 1e-14 && (fast.n - reference.n).norm() < 1e-15);
        assert!(zoh(&Matrix3::from_element(f64::NAN), 0.01).is_none());
        assert!(zoh(&Matrix3::identity(), -1.0).is_none());
        assert!(zoh(&(Matrix3::identity() * 1e300), 1.0).is_none());
    }

    #[test]
    fn solve_singular_is_none() {
        assert!(solve(&Matrix2::new(1.0, 2.0, 2.0, 4.0), &nalgebra::Vector2::new(1.0, 1.0)).is_none());
        assert!(inverse(&Matrix2::<f64>::zeros()).is_none());
    }
}
