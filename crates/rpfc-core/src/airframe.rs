//! The generic flight vehicle at Mach 3 / 6096 m (paper eqs 1-2, 4-6, 23; Table 1).
//!
//! State `x = [alpha (deg), q (deg/s), delta (deg)]`, command `u` (deg).
//! The aerodynamic polynomials take `alpha` in degrees; `cos(alpha)` takes it in radians.
//!
//! ```text
//! Q  = rho V^2 / 2
//! K1 = 180 Q S / (pi m V)          K2 = 180 Q S d / (pi Iyy)
//! f1(alpha) = K1 [a_n alpha^3 + b_n |alpha| alpha + c_n (2 - M/3) alpha] cos(alpha)
//! b1(alpha) = K1 d_n cos(alpha)
//! f2(alpha) = K2 [a_m alpha^3 + b_m |alpha| alpha + c_m (-7 + 8M/3) alpha]
//! b2        = K2 d_m
//! ```
//! Nominal model (eq 1 without uncertainty):
//! `alpha' = f1 + q + b1 delta`, `q' = f2 + b2 delta`, `delta' = (u - delta)/tau`.
//!
//! The state-dependent-coefficient (SDC) form (eq 5) uses `f1a = f1/alpha` and
//! `f2a = f2/alpha` (the bracketed polynomials divided by alpha, regular at 0):
//! `A(x) = [[f1a, 1, b1], [f2a, 0, b2], [0, 0, -1/tau]]`, `B = [0, 0, 1/tau]'`, `C = [1, 0, 0]`.
//! Since `A(x) x + B u` equals the nominal `f(x) + g u` exactly, the SDC form is a
//! factorization of the nonlinear model, not a linearization.

use crate::math::cos_deg;
use crate::{Matrix3, RowVector3, Vector3};

/// The physical parameters of the airframe. Defaults are Table 1 of the paper (Mach 3,
/// 6096 m). Construct an [`Airframe`] from them to get the derived coefficients.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize), serde(deny_unknown_fields, default))]
pub struct AirframeParams {
    /// Normal-force coefficient of alpha^3 (deg^-3). Table 1: 1.03e-4.
    pub a_n: f64,
    /// Normal-force coefficient of |alpha| alpha (deg^-2). Table 1: -9.45e-3.
    pub b_n: f64,
    /// Normal-force coefficient of alpha (deg^-1). Table 1: -1.7e-1.
    pub c_n: f64,
    /// Normal-force coefficient of delta (deg^-1). Table 1: -3.4e-2.
    pub d_n: f64,
    /// Pitch-moment coefficient of alpha^3 (deg^-3). Table 1: 2.15e-4.
    pub a_m: f64,
    /// Pitch-moment coefficient of |alpha| alpha (deg^-2). Table 1: -1.95e-2.
    pub b_m: f64,
    /// Pitch-moment coefficient of alpha (deg^-1). Table 1: 5.1e-2.
    pub c_m: f64,
    /// Pitch-moment coefficient of delta (deg^-1). Table 1: -2.06e-1.
    pub d_m: f64,
    /// Reference area S (m^2). Table 1: 4.087e-2.
    pub s: f64,
    /// Reference length d (m). Table 1: 0.229.
    pub d: f64,
    /// Mass m (kg). Table 1: 4410.
    pub mass: f64,
    /// Pitch moment of inertia Iyy (kg m^2). Table 1: 247.44.
    pub iyy: f64,
    /// Servo time constant tau (s). Table 1: 0.1.
    pub tau: f64,
    /// Flight speed V (m/s). Table 1: 947.6.
    pub v: f64,
    /// Air density rho (kg/m^3). Table 1: 0.654.
    pub rho: f64,
    /// Mach number M (-). The paper: 3.
    pub mach: f64,
    /// Gravity g (m/s^2). Table 1: 9.8 (listed by the paper, unused by eq 2).
    pub g: f64,
}

impl AirframeParams {
    /// Dynamic pressure Q = rho V^2 / 2 (Pa), the Q of K1 and K2 (eq 2).
    pub fn dynamic_pressure(&self) -> f64 {
        0.5 * self.rho * self.v * self.v
    }
}

impl Default for AirframeParams {
    fn default() -> Self {
        Self {
            a_n: 1.03e-4,
            b_n: -9.45e-3,
            c_n: -1.7e-1,
            d_n: -3.4e-2,
            a_m: 2.15e-4,
            b_m: -1.95e-2,
            c_m: 5.1e-2,
            d_m: -2.06e-1,
            s: 4.087e-2,
            d: 0.229,
            mass: 4410.0,
            iyy: 247.44,
            tau: 0.1,
            v: 947.6,
            rho: 0.654,
            mach: 3.0,
            g: 9.8,
        }
    }
}

/// The nominal airframe with its derived coefficients precomputed. `Copy`, 150 bytes.
///
/// ```
/// use rpfc_core::Airframe;
/// let af = Airframe::default();
/// assert!((af.k1() - 0.16454).abs() < 1e-4);
/// assert!((af.b2() + 131.09).abs() < 1e-2);
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Airframe {
    params: AirframeParams,
    k1: f64,
    k2: f64,
    /// `c_n (2 - M/3)`
    cn_eff: f64,
    /// `c_m (-7 + 8M/3)`
    cm_eff: f64,
}

impl Default for Airframe {
    fn default() -> Self {
        Self::new(AirframeParams::default())
    }
}

impl Airframe {
    /// Derive the coefficients of eq (2) from the parameters.
    pub fn new(params: AirframeParams) -> Self {
        let p = &params;
        let q_dyn = p.dynamic_pressure();
        let pi = core::f64::consts::PI;
        let k1 = 180.0 * q_dyn * p.s / (pi * p.mass * p.v);
        let k2 = 180.0 * q_dyn * p.s * p.d / (pi * p.iyy);
        Self { params, k1, k2, cn_eff: p.c_n * (2.0 - p.mach / 3.0), cm_eff: p.c_m * (-7.0 + 8.0 * p.mach / 3.0) }
    }

    /// The parameters this airframe was built from.
    pub fn params(&self) -> &AirframeParams {
        &self.params
    }

    /// Servo time constant tau (s).
    pub fn tau(&self) -> f64 {
        self.params.tau
    }

    /// Dynamic pressure Q = rho V^2 / 2 (Pa).
    pub fn dynamic_pressure(&self) -> f64 {
        self.params.dynamic_pressure()
    }

    /// K1 = 180 Q S / (pi m V) (1/s per unit of the bracket).
    pub fn k1(&self) -> f64 {
        self.k1
    }

    /// K2 = 180 Q S d / (pi Iyy) (1/s^2 per unit of the bracket).
    pub fn k2(&self) -> f64 {
        self.k2
    }

    /// `f1(alpha) / alpha` (1/s), regular at 0. alpha in deg.
    pub fn f1a(&self, alpha: f64) -> f64 {
        let p = &self.params;
        self.k1 * (p.a_n * alpha * alpha + p.b_n * alpha.abs() + self.cn_eff) * cos_deg(alpha)
    }

    /// `f1(alpha)` (deg/s). alpha in deg.
    pub fn f1(&self, alpha: f64) -> f64 {
        self.f1a(alpha) * alpha
    }

    /// `b1(alpha)` (1/s). alpha in deg.
    pub fn b1(&self, alpha: f64) -> f64 {
        self.k1 * self.params.d_n * cos_deg(alpha)
    }

    /// `f2(alpha) / alpha` (1/s^2), regular at 0. alpha in deg.
    pub fn f2a(&self, alpha: f64) -> f64 {
        let p = &self.params;
        self.k2 * (p.a_m * alpha * alpha + p.b_m * alpha.abs() + self.cm_eff)
    }

    /// `f2(alpha)` (deg/s^2). alpha in deg.
    pub fn f2(&self, alpha: f64) -> f64 {
        self.f2a(alpha) * alpha
    }

    /// `b2 = K2 d_m` (1/s^2).
    pub fn b2(&self) -> f64 {
        self.k2 * self.params.d_m
    }

    /// `(f1a, b1, f2a)` at `alpha` (deg) with one cosine evaluation: the coefficients of
    /// the SDC matrix. `f1 = f1a alpha`, `f2 = f2a alpha`.
    pub fn coefficients(&self, alpha: f64) -> (f64, f64, f64) {
        self.coefficients_with_cos(alpha, cos_deg(alpha))
    }

    /// [`coefficients`](Self::coefficients) given `c = cos(alpha)` (alpha converted to
    /// radians), for callers with a faster cosine (the std library's, in simulation).
    pub fn coefficients_with_cos(&self, alpha: f64, c: f64) -> (f64, f64, f64) {
        let p = &self.params;
        let f1a = self.k1 * (p.a_n * alpha * alpha + p.b_n * alpha.abs() + self.cn_eff) * c;
        let b1 = self.k1 * p.d_n * c;
        (f1a, b1, self.f2a(alpha))
    }

    /// SDC matrix `A(x)` of eq (5), evaluated at `alpha` (deg).
    pub fn sdc_a(&self, alpha: f64) -> Matrix3 {
        let (f1a, b1, f2a) = self.coefficients(alpha);
        Matrix3::new(f1a, 1.0, b1, f2a, 0.0, self.b2(), 0.0, 0.0, -1.0 / self.params.tau)
    }

    /// Input matrix `B = [0, 0, 1/tau]'` (eq 5); equal to `g(x)` of eq (23).
    pub fn sdc_b(&self) -> Vector3 {
        Vector3::new(0.0, 0.0, 1.0 / self.params.tau)
    }

    /// Output matrix `C = [1, 0, 0]` (PAPER-NOTES correction 2).
    pub fn sdc_c(&self) -> RowVector3 {
        RowVector3::new(1.0, 0.0, 0.0)
    }

    /// Nominal drift `f(x)` of eq (23): `[f1 + q + b1 delta, f2 + b2 delta, -delta/tau]`.
    pub fn f(&self, x: &Vector3) -> Vector3 {
        let (alpha, q, delta) = (x.x, x.y, x.z);
        let (f1a, b1, f2a) = self.coefficients(alpha);
        Vector3::new(f1a * alpha + q + b1 * delta, f2a * alpha + self.b2() * delta, -delta / self.params.tau)
    }

    /// Nominal input vector `g(x) = [0, 0, 1/tau]'` of eq (23).
    pub fn g(&self) -> Vector3 {
        self.sdc_b()
    }

    /// Nominal dynamics `x' = f(x) + g u`.
    pub fn derivative(&self, x: &Vector3, u: f64) -> Vector3 {
        self.f(x) + self.g() * u
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_notes_values() {
        let af = Airframe::default();
        assert!((af.k1() - 0.16454).abs() < 5e-5, "K1 = {}", af.k1());
        assert!((af.k2() - 636.34).abs() < 5e-2, "K2 = {}", af.k2());
        assert!((af.b2() - (-131.09)).abs() < 1e-2, "b2 = {}", af.b2());
        assert!((af.f2a(0.0) - 32.45).abs() < 1e-2, "f2a(0) = {}", af.f2a(0.0));
    }

    #[test]
    fn sdc_factorization_is_exact() {
        let af = Airframe::default();
        for &(a, q, d, u) in &[(0.0, 0.0, 0.0, 1.0), (12.0, -3.0, 4.0, -2.0), (-25.0, 40.0, -19.0, 20.0)] {
            let x = Vector3::new(a, q, d);
            let lhs = af.sdc_a(a) * x + af.sdc_b() * u;
            let rhs = af.derivative(&x, u);
            assert!((lhs - rhs).norm() < 1e-12 * (1.0 + rhs.norm()));
        }
    }

    #[test]
    fn open_loop_poles_at_zero() {
        extern crate std;
        let af = Airframe::default();
        let a = af.sdc_a(0.0);
        let eig = a.complex_eigenvalues();
        let mut re: std::vec::Vec<f64> = eig.iter().map(|c| c.re).collect();
        re.sort_by(|x, y| x.total_cmp(y));
        assert!((re[0] + 10.0).abs() < 1e-9);
        assert!((re[1] + 5.71).abs() < 1e-2, "{re:?}");
        assert!((re[2] - 5.69).abs() < 1e-2, "{re:?}");
    }
}
