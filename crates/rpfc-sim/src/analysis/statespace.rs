//! Discrete-time single-input single-output state-space systems and their exact
//! frequency response.
//!
//! `x(k+1) = A x(k) + B w(k)`, `y(k) = C x(k) + D w(k)`, sample time `dt` (s);
//! transfer function `L(z) = C (zI - A)^-1 B + D`, frequency response
//! `L(e^{j ω dt})` for `0 <= ω <= π / dt` (the Nyquist frequency).
//!
//! The response is evaluated exactly (no polynomial form: the coefficients of a
//! characteristic polynomial of degree 10+ lose most of their digits): `A` is reduced
//! once to upper Hessenberg form `H = Q' A Q` (orthogonal `Q`), and at each frequency
//! `(zI - H) y = Q' B` is solved by Gaussian elimination with partial pivoting, which on
//! a Hessenberg matrix costs `O(n^2)` instead of `O(n^3)`; then `L = C Q y + D`. A grid
//! of frequencies is solved four at a time, the same arithmetic per frequency
//! (`lanes.rs`).
//!
//! Poles are the eigenvalues of `A` (real Schur form, bounded iterations).

use nalgebra::{Complex, DMatrix, DVector, RowDVector};

use super::lanes::{lanes_of, solve_shifted_lanes, LaneWork, LANES};

/// A complex number.
pub type C64 = Complex<f64>;

/// A discrete SISO state-space system.
#[derive(Debug, Clone, PartialEq)]
pub struct StateSpace {
    /// State matrix (n x n).
    pub a: DMatrix<f64>,
    /// Input matrix (n x 1).
    pub b: DVector<f64>,
    /// Output matrix (1 x n).
    pub c: RowDVector<f64>,
    /// Feedthrough.
    pub d: f64,
    /// Sample time (s).
    pub dt: f64,
}

/// Eigenvalues of a square matrix (real Schur form), sorted by decreasing modulus, then
/// by decreasing imaginary part; `None` when the iteration does not converge.
pub fn eigenvalues(a: &DMatrix<f64>) -> Option<Vec<C64>> {
    if a.nrows() == 0 {
        return Some(Vec::new());
    }
    if !a.iter().all(|v| v.is_finite()) {
        return None;
    }
    let schur = nalgebra::linalg::Schur::try_new(a.clone(), 1e-15, 100_000)?;
    let mut ev: Vec<C64> = schur.complex_eigenvalues().iter().copied().collect();
    ev.sort_by(|x, y| y.norm().total_cmp(&x.norm()).then(y.im.total_cmp(&x.im)));
    Some(ev)
}

impl StateSpace {
    /// A system from its matrices, or `None` when the sizes do not match.
    pub fn new(a: DMatrix<f64>, b: DVector<f64>, c: RowDVector<f64>, d: f64, dt: f64) -> Option<Self> {
        let n = a.nrows();
        (a.ncols() == n && b.len() == n && c.len() == n).then_some(Self { a, b, c, d, dt })
    }

    /// The number of states.
    pub fn order(&self) -> usize {
        self.a.nrows()
    }

    /// The Nyquist frequency `π / dt` (rad/s).
    pub fn nyquist(&self) -> f64 {
        std::f64::consts::PI / self.dt
    }

    /// The poles (eigenvalues of `A`).
    pub fn poles(&self) -> Option<Vec<C64>> {
        eigenvalues(&self.a)
    }

    /// The state matrix of `feedback(L, 1)` (negative unit feedback): with `w = r - y`,
    /// `A - B C / (1 + D)`; `None` when `1 + D = 0` (an algebraic loop with no solution).
    pub fn closed_loop_a(&self) -> Option<DMatrix<f64>> {
        let den = 1.0 + self.d;
        if den.abs() < 1e-300 {
            return None;
        }
        Some(&self.a - (&self.b * &self.c) / den)
    }

    /// The poles of `feedback(L, 1)`.
    pub fn closed_loop_poles(&self) -> Option<Vec<C64>> {
        eigenvalues(&self.closed_loop_a()?)
    }

    /// The frequency-response evaluator.
    pub fn response(&self) -> Evaluator {
        Evaluator::new(self)
    }
}

/// Evaluates `L(z)` in `O(n^2)` per point (see the module documentation).
#[derive(Debug, Clone)]
pub struct Evaluator {
    n: usize,
    /// `H` row-major.
    h: Vec<f64>,
    qb: Vec<f64>,
    cq: Vec<f64>,
    d: f64,
    dt: f64,
    /// The largest |entry| of `H`, the scale of the singularity test.
    h_norm: f64,
}

impl Evaluator {
    /// Reduce `ss` to Hessenberg form.
    pub fn new(ss: &StateSpace) -> Self {
        let n = ss.order();
        if n == 0 {
            return Self { n, h: vec![], qb: vec![], cq: vec![], d: ss.d, dt: ss.dt, h_norm: 0.0 };
        }
        let (q, h) = nalgebra::linalg::Hessenberg::new(ss.a.clone()).unpack();
        let qb = q.transpose() * &ss.b;
        let cq = &ss.c * &q;
        let mut hr = Vec::with_capacity(n * n);
        for i in 0..n {
            for j in 0..n {
                // exactly zero below the subdiagonal
                hr.push(if i > j + 1 { 0.0 } else { h[(i, j)] });
            }
        }
        let h_norm = hr.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
        Self {
            n,
            h: hr,
            qb: qb.iter().copied().collect(),
            cq: cq.iter().copied().collect(),
            d: ss.d,
            dt: ss.dt,
            h_norm,
        }
    }

    /// The sample time (s).
    pub fn dt(&self) -> f64 {
        self.dt
    }

    /// `L(z)`; `None` when `z` is a pole (to working precision) or the result is not finite.
    /// `work` is scratch space (any content; resized as needed).
    pub fn at_z(&self, z: C64, work: &mut Vec<C64>) -> Option<C64> {
        let n = self.n;
        if n == 0 {
            return Some(C64::new(self.d, 0.0));
        }
        let y = solve_shifted(n, &self.h, &self.qb, self.h_norm, z, work)?;
        let mut l = C64::new(self.d, 0.0);
        for (c, v) in self.cq.iter().zip(y.iter()) {
            l += v * *c;
        }
        (l.re.is_finite() && l.im.is_finite()).then_some(l)
    }

    /// `L(e^{j ω dt})` at `ω` (rad/s) ([`Eval::at`]).
    pub fn at(&self, omega: f64, work: &mut Vec<C64>) -> Option<C64> {
        Eval::at(self, omega, work)
    }

    /// `L(z)` at each of `zs`, four points per solve ([`Evaluator::at_z`] bit for bit).
    pub fn at_each_z(&self, zs: &[C64], out: &mut Vec<Option<C64>>) {
        out.clear();
        let n = self.n;
        if n == 0 {
            out.extend(zs.iter().map(|_| Some(C64::new(self.d, 0.0))));
            return;
        }
        let mut ws = LaneWork::default();
        for chunk in zs.chunks(LANES) {
            let ok = solve_shifted_lanes(n, &self.h, &self.qb, self.h_norm, lanes_of(chunk), &mut ws);
            for (l, _) in chunk.iter().enumerate() {
                out.push(ok[l].then(|| ws.dot(&self.cq, self.d, l)).filter(|v| v.re.is_finite() && v.im.is_finite()));
            }
        }
    }
}

/// Solve `(zI - H) y = qb` for the upper Hessenberg `H` (`n x n`, row-major, zero below
/// the subdiagonal) by Gaussian elimination with partial pivoting (`O(n^2)`); `None` when
/// `z` is an eigenvalue to working precision. `work` is scratch space; `y` lives in it.
fn solve_shifted<'w>(
    n: usize,
    h: &[f64],
    qb: &[f64],
    h_norm: f64,
    z: C64,
    work: &'w mut Vec<C64>,
) -> Option<&'w [C64]> {
    if work.len() < n * n + n {
        work.resize(n * n + n, C64::new(0.0, 0.0));
    }
    let (m, rest) = work.split_at_mut(n * n);
    let y = &mut rest[..n];
    // M = zI - H, upper Hessenberg: row i from column i - 1 on (the rest is never read)
    for i in 0..n {
        let lo = i.saturating_sub(1);
        let (row, hrow) = (&mut m[i * n..(i + 1) * n], &h[i * n..(i + 1) * n]);
        for (mv, hv) in row[lo..].iter_mut().zip(&hrow[lo..]) {
            *mv = C64::new(-hv, 0.0);
        }
        row[i] += z;
        y[i] = C64::new(qb[i], 0.0);
    }
    // |re| + |im|: a norm without a square root, for pivoting and singularity tests
    let l1 = |c: C64| c.re.abs() + c.im.abs();
    let tiny = 1e-300_f64.max(1e-18 * (h_norm + l1(z)));
    // elimination: only row k + 1 has an entry below the diagonal in column k
    for k in 0..n {
        if k + 1 < n && l1(m[(k + 1) * n + k]) > l1(m[k * n + k]) {
            for j in k..n {
                m.swap(k * n + j, (k + 1) * n + j);
            }
            y.swap(k, k + 1);
        }
        let p = m[k * n + k];
        if l1(p) <= tiny {
            return None;
        }
        if k + 1 < n {
            let below = m[(k + 1) * n + k];
            if l1(below) != 0.0 {
                let f = below / p;
                let (upper, lower) = m.split_at_mut((k + 1) * n);
                let (rk, rk1) = (&upper[k * n + k + 1..k * n + n], &mut lower[k + 1..n]);
                for (a, b) in rk1.iter_mut().zip(rk) {
                    *a -= f * b;
                }
                let yk = y[k];
                y[k + 1] -= f * yk;
            }
        }
    }
    for k in (0..n).rev() {
        let row = &m[k * n..(k + 1) * n];
        let mut s = y[k];
        for (a, b) in row[k + 1..].iter().zip(&y[k + 1..]) {
            s -= a * b;
        }
        y[k] = s / row[k];
    }
    Some(&rest[..n])
}

/// Evaluates three outputs of one single-input system, `o_j(z) = c_j' (zI - A)^-1 b + d_j`,
/// in `O(n^2)` per point (the Hessenberg form of [`Evaluator`]).
#[derive(Debug, Clone)]
pub struct Evaluator3 {
    n: usize,
    h: Vec<f64>,
    qb: Vec<f64>,
    cq: [Vec<f64>; 3],
    d: [f64; 3],
    h_norm: f64,
}

impl Evaluator3 {
    /// Reduce `a` to Hessenberg form; the outputs `c[j]' x + d[j]`.
    pub fn new(a: &DMatrix<f64>, b: &DVector<f64>, c: [DVector<f64>; 3], d: [f64; 3]) -> Self {
        let n = a.nrows();
        if n == 0 {
            return Self { n, h: vec![], qb: vec![], cq: [vec![], vec![], vec![]], d, h_norm: 0.0 };
        }
        let (q, h) = nalgebra::linalg::Hessenberg::new(a.clone()).unpack();
        let qb = q.transpose() * b;
        let cq = c.map(|c| (q.transpose() * c).iter().copied().collect::<Vec<f64>>());
        let mut hr = Vec::with_capacity(n * n);
        for i in 0..n {
            for j in 0..n {
                hr.push(if i > j + 1 { 0.0 } else { h[(i, j)] });
            }
        }
        let h_norm = hr.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
        Self { n, h: hr, qb: qb.iter().copied().collect(), cq, d, h_norm }
    }

    /// The three outputs at `z`; `None` at a pole.
    pub fn at_z(&self, z: C64, work: &mut Vec<C64>) -> Option<[C64; 3]> {
        if self.n == 0 {
            return Some(self.d.map(|d| C64::new(d, 0.0)));
        }
        let y = solve_shifted(self.n, &self.h, &self.qb, self.h_norm, z, work)?;
        let mut out = self.d.map(|d| C64::new(d, 0.0));
        for (o, c) in out.iter_mut().zip(&self.cq) {
            for (cv, v) in c.iter().zip(y.iter()) {
                *o += v * *cv;
            }
        }
        out.iter().all(|o| o.re.is_finite() && o.im.is_finite()).then_some(out)
    }

    /// The three outputs at each of `zs` ([`Evaluator3::at_z`] bit for bit, four points
    /// per solve).
    pub fn at_each_z(&self, zs: &[C64], out: &mut Vec<Option<[C64; 3]>>) {
        out.clear();
        if self.n == 0 {
            out.extend(zs.iter().map(|_| Some(self.d.map(|d| C64::new(d, 0.0)))));
            return;
        }
        let mut ws = LaneWork::default();
        for chunk in zs.chunks(LANES) {
            let ok = solve_shifted_lanes(self.n, &self.h, &self.qb, self.h_norm, lanes_of(chunk), &mut ws);
            for (l, _) in chunk.iter().enumerate() {
                let o: [C64; 3] = std::array::from_fn(|j| ws.dot(&self.cq[j], self.d[j], l));
                out.push((ok[l] && o.iter().all(|o| o.re.is_finite() && o.im.is_finite())).then_some(o));
            }
        }
    }
}

/// A frequency response `L(e^{j ω dt})`: the state-space [`Evaluator`], or a loop
/// assembled from its parts ([`super::breaks`]).
pub trait Eval {
    /// The sample time (s).
    fn dt(&self) -> f64;
    /// `L(z)`; `None` at a pole (or where it cannot be evaluated).
    fn at_z(&self, z: C64, work: &mut Vec<C64>) -> Option<C64>;
    /// `L(e^{j ω dt})` at `ω` (rad/s). At `ω = 0` and at the Nyquist frequency the result
    /// is real (conjugate symmetry); the imaginary part is set to exactly 0 there.
    fn at(&self, omega: f64, work: &mut Vec<C64>) -> Option<C64> {
        let z = unit_point(omega, self.dt());
        let mut l = self.at_z(z, work)?;
        if z.im == 0.0 {
            l.im = 0.0;
        }
        Some(l)
    }
    /// [`Eval::at`] at each of `omega`, into `out` (an evaluator may batch the points; the
    /// values are those of [`Eval::at`], bit for bit).
    fn at_each(&self, omega: &[f64], out: &mut Vec<Option<C64>>) {
        let mut work = Vec::new();
        out.clear();
        out.extend(omega.iter().map(|&w| self.at(w, &mut work)));
    }
}

/// [`unit_point`] of each of `omega`.
pub fn unit_points(omega: &[f64], dt: f64) -> Vec<C64> {
    omega.iter().map(|&w| unit_point(w, dt)).collect()
}

/// Where `z` is real (`ω = 0`, the Nyquist frequency) the response is real: its
/// imaginary part set to exactly 0, as [`Eval::at`] does.
pub fn real_at_ends(zs: &[C64], values: &mut [Option<C64>]) {
    for (z, v) in zs.iter().zip(values.iter_mut()) {
        if let Some(l) = v
            && z.im == 0.0
        {
            l.im = 0.0;
        }
    }
}

/// `e^{j ω dt}`, exactly `1` at `ω = 0` and `-1` at the Nyquist frequency.
pub fn unit_point(omega: f64, dt: f64) -> C64 {
    let wt = omega * dt;
    let nyquist = std::f64::consts::PI;
    if omega == 0.0 {
        C64::new(1.0, 0.0)
    } else if (wt - nyquist).abs() <= 1e-12 * nyquist {
        C64::new(-1.0, 0.0)
    } else {
        C64::new(wt.cos(), wt.sin())
    }
}

impl Eval for Evaluator {
    fn dt(&self) -> f64 {
        self.dt
    }
    fn at_z(&self, z: C64, work: &mut Vec<C64>) -> Option<C64> {
        Evaluator::at_z(self, z, work)
    }
    fn at_each(&self, omega: &[f64], out: &mut Vec<Option<C64>>) {
        let zs = unit_points(omega, self.dt);
        self.at_each_z(&zs, out);
        real_at_ends(&zs, out);
    }
}

/// The frequency response written to `freq.csv` and drawn: [`RESPONSE_POINTS`]
/// frequencies log-spaced from [`RESPONSE_MIN`] to the Nyquist frequency.
pub const RESPONSE_POINTS: usize = 2000;
/// Lowest frequency of `freq.csv` (rad/s).
pub const RESPONSE_MIN: f64 = 0.1;
/// Lowest frequency searched for crossings (rad/s), besides `ω = 0` itself.
pub const SEARCH_MIN: f64 = 1e-3;
/// Points of the search grid below [`RESPONSE_MIN`] (log-spaced from [`SEARCH_MIN`]).
pub const SEARCH_LOW_POINTS: usize = 200;
/// A pole closer than this to `z = 1` (`z = -1`) makes `ω = 0` (the Nyquist frequency)
/// a singular point of the response: an integrator, whose numerical image lies within
/// about 1e-9 of the unit circle.
pub const SINGULAR_DISTANCE: f64 = 1e-6;

/// The frequency response on the search grid: `ω = 0`, [`SEARCH_LOW_POINTS`] points
/// from [`SEARCH_MIN`] to [`RESPONSE_MIN`] (excluded), then the [`RESPONSE_POINTS`]
/// points of `freq.csv`, the last at the Nyquist frequency. `None` at a pole.
#[derive(Debug, Clone, PartialEq)]
pub struct Response {
    /// Frequencies (rad/s), increasing.
    pub omega: Vec<f64>,
    /// `L(e^{j ω dt})`.
    pub values: Vec<Option<C64>>,
}

impl Response {
    /// Evaluate `eval` on the search grid; `poles` (the poles of `L`) tell where the
    /// response is singular.
    pub fn compute(eval: &impl Eval, poles: &[C64]) -> Self {
        let omega = Self::grid(eval.dt());
        let mut values = Vec::with_capacity(omega.len());
        eval.at_each(&omega, &mut values);
        Self::from_values(omega, values, poles)
    }

    /// The search grid of a loop sampled at `dt` (s).
    pub fn grid(dt: f64) -> Vec<f64> {
        let nyquist = std::f64::consts::PI / dt;
        let mut omega = vec![0.0];
        let low = log_grid(SEARCH_MIN, RESPONSE_MIN, SEARCH_LOW_POINTS + 1);
        omega.extend_from_slice(&low[..SEARCH_LOW_POINTS]);
        omega.extend(log_grid(RESPONSE_MIN, nyquist, RESPONSE_POINTS));
        omega
    }

    /// The response of the values `values` ([`Eval::at`]) on the grid `omega`
    /// ([`Response::grid`]), absent at `ω = 0` (the Nyquist frequency) when a pole of
    /// `poles` is singular there.
    pub fn from_values(omega: Vec<f64>, mut values: Vec<Option<C64>>, poles: &[C64]) -> Self {
        let near = |z: f64| poles.iter().any(|p| (p - C64::new(z, 0.0)).norm() < SINGULAR_DISTANCE);
        let (dc, ny) = (near(1.0), near(-1.0));
        if let (true, Some(v)) = (dc, values.first_mut()) {
            *v = None;
        }
        if let (true, Some(v)) = (ny, values.last_mut()) {
            *v = None;
        }
        Self { omega, values }
    }

    /// The [`RESPONSE_POINTS`] points of `freq.csv`.
    pub fn output(&self) -> (&[f64], &[Option<C64>]) {
        let start = self.omega.len().saturating_sub(RESPONSE_POINTS);
        (&self.omega[start..], &self.values[start..])
    }
}

/// `n` frequencies log-spaced from `lo` to `hi` inclusive (rad/s).
pub fn log_grid(lo: f64, hi: f64, n: usize) -> Vec<f64> {
    match n {
        0 => vec![],
        1 => vec![lo],
        _ => {
            let (a, b) = (lo.ln(), hi.ln());
            let mut g: Vec<f64> = (0..n).map(|i| (a + (b - a) * i as f64 / (n - 1) as f64).exp()).collect();
            g[0] = lo;
            g[n - 1] = hi;
            g
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A random-ish 6th-order system: the Hessenberg evaluation equals a dense complex
    /// solve.
    #[test]
    fn hessenberg_response_equals_dense_solve() {
        let n = 6;
        let a =
            DMatrix::from_fn(n, n, |i, j| ((i * 7 + j * 3) % 11) as f64 / 11.0 - 0.45 + if i == j { 0.2 } else { 0.0 });
        let b = DVector::from_fn(n, |i, _| (i as f64 - 2.5) / 3.0);
        let c = RowDVector::from_fn(n, |_, j| 1.0 / (1.0 + j as f64));
        let ss = StateSpace::new(a.clone(), b.clone(), c.clone(), 0.3, 0.01).unwrap();
        let ev = ss.response();
        let mut work = Vec::new();
        for omega in [0.0, 0.5, 10.0, 150.0, 314.159] {
            let z = C64::new((omega * 0.01_f64).cos(), (omega * 0.01_f64).sin());
            let m = DMatrix::<C64>::from_fn(n, n, |i, j| {
                (if i == j { z } else { C64::new(0.0, 0.0) }) - C64::new(a[(i, j)], 0.0)
            });
            let bc = DVector::<C64>::from_fn(n, |i, _| C64::new(b[i], 0.0));
            let x = m.lu().solve(&bc).unwrap();
            let want: C64 = (0..n).map(|i| x[i] * c[i]).sum::<C64>() + C64::new(0.3, 0.0);
            let got = ev.at_z(z, &mut work).unwrap();
            assert!((got - want).norm() < 1e-12 * (1.0 + want.norm()), "{omega}: {got} vs {want}");
        }
        // at a pole: None
        let one = StateSpace::new(
            DMatrix::from_element(1, 1, 0.5),
            DVector::from_element(1, 1.0),
            RowDVector::from_element(1, 1.0),
            0.0,
            1.0,
        )
        .unwrap();
        assert!(one.response().at_z(C64::new(0.5, 0.0), &mut work).is_none());
    }

    /// The batched solve gives the one-point solve's values bit for bit (pivoting in some
    /// lanes and not in others, a chunk shorter than the lanes, a point at a pole, the
    /// real end points), for one output and for three.
    #[test]
    fn batched_response_is_the_one_point_response_bit_for_bit() {
        let bits = |v: Option<C64>| v.map(|c| (c.re.to_bits(), c.im.to_bits()));
        for (n, seed) in [(1usize, 3u64), (3, 5), (7, 11), (13, 17)] {
            let mut x = seed;
            let mut rnd = move || {
                x = x.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                (x >> 11) as f64 / (1u64 << 53) as f64 - 0.5
            };
            let a = DMatrix::from_fn(n, n, |_, _| 1.6 * rnd());
            let b = DVector::from_fn(n, |_, _| rnd());
            let c = RowDVector::from_fn(n, |_, _| rnd());
            let ss = StateSpace::new(a.clone(), b.clone(), c.clone(), 0.25, 0.01).unwrap();
            let ev = ss.response();
            let mut omega = log_grid(0.01, 314.159_265_358_979_3, 37);
            omega.insert(0, 0.0);
            omega.push(std::f64::consts::PI / 0.01);
            let mut zs = unit_points(&omega, 0.01);
            // an eigenvalue of the Hessenberg form itself: singular to working precision
            let pole = ss.poles().unwrap()[0];
            zs.insert(5, pole);
            let mut work = Vec::new();
            let mut got = Vec::new();
            ev.at_each_z(&zs, &mut got);
            assert_eq!(got.len(), zs.len());
            for (z, g) in zs.iter().zip(&got) {
                assert_eq!(bits(*g), bits(ev.at_z(*z, &mut work)), "n = {n}, z = {z}");
            }
            let mut at = Vec::new();
            Eval::at_each(&ev, &omega, &mut at);
            for (w, g) in omega.iter().zip(&at) {
                assert_eq!(bits(*g), bits(ev.at(*w, &mut work)), "n = {n}, omega = {w}");
            }
            let e3 = Evaluator3::new(&a, &b, [c.transpose(), b.clone(), c.transpose() * 2.0], [0.1, 0.0, -0.3]);
            let mut got3 = Vec::new();
            e3.at_each_z(&zs, &mut got3);
            for (z, g) in zs.iter().zip(&got3) {
                let want = e3.at_z(*z, &mut work);
                assert_eq!(g.map(|o| o.map(|v| bits(Some(v)))), want.map(|o| o.map(|v| bits(Some(v)))), "n = {n}");
            }
        }
    }

    #[test]
    fn grid_ends_exactly() {
        let g = log_grid(0.1, 314.159, 2000);
        assert_eq!((g[0], g[1999], g.len()), (0.1, 314.159, 2000));
        assert!(g.windows(2).all(|w| w[1] > w[0]));
    }
}
