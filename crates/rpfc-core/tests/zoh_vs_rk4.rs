//! The zero-order-hold model of eq (8) against a fine RK4 integration of the linear SDC
//! model `x' = A x + B u + d` over one control period.

use proptest::prelude::*;
use rpfc_core::linalg::zoh;
use rpfc_core::{Airframe, Matrix3, Vector3};

fn rk4_linear(a: &Matrix3, forcing: &Vector3, x0: &Vector3, t: f64, n: usize) -> Vector3 {
    let h = t / n as f64;
    let f = |x: &Vector3| a * x + forcing;
    let mut x = *x0;
    for _ in 0..n {
        let k1 = f(&x);
        let k2 = f(&(x + k1 * (h / 2.0)));
        let k3 = f(&(x + k2 * (h / 2.0)));
        let k4 = f(&(x + k3 * h));
        x += (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (h / 6.0);
    }
    x
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 200, .. ProptestConfig::default() })]
    #[test]
    fn zoh_matches_fine_rk4(
        alpha in -30.0..30.0f64,
        x0 in proptest::array::uniform3(-20.0..20.0f64),
        u in -20.0..20.0f64,
        d in proptest::array::uniform3(-300.0..300.0f64),
        ts in 0.001..0.05f64,
    ) {
        let af = Airframe::default();
        let a = af.sdc_a(alpha);
        let b = af.sdc_b();
        let z = zoh(&a, ts).unwrap();
        let x0 = Vector3::from(x0);
        let d = Vector3::from(d);
        let discrete = z.g * x0 + z.h(&b) * u + z.n * d;
        let fine = rk4_linear(&a, &(b * u + d), &x0, ts, 2000);
        let scale = 1.0 + fine.norm();
        prop_assert!((discrete - fine).norm() < 1e-11 * scale, "{} vs {}", discrete, fine);
    }
}
