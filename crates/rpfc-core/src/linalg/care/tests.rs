//! Tests of the CARE solver against closed forms and identities.

use super::*;
use nalgebra::{Matrix1, Matrix2, Matrix3, Vector2, Vector3};

#[test]
fn scalar_closed_form() {
    // 2 a p - p^2 b^2 / r + q = 0 -> p = r (a + sqrt(a^2 + b^2 q / r)) / b^2
    for &(a, b, q, r) in &[(1.0, 1.0, 1.0, 1.0), (-2.0, 0.5, 3.0, 0.1), (5.7, -131.0, 100.0, 10.0)] {
        let p = solve_care(&Matrix1::new(a), &Matrix1::new(b), &Matrix1::new(q), &Matrix1::new(r)).unwrap();
        let exact = r * (a + libm::sqrt(a * a + b * b * q / r)) / (b * b);
        assert!((p[(0, 0)] - exact).abs() < 1e-12 * exact.abs(), "{} vs {exact}", p[(0, 0)]);
    }
}

#[test]
fn double_integrator_closed_form() {
    // Q = diag(q1, q2), R = r: p12 = sqrt(q1 r), p22 = sqrt(r (q2 + 2 p12)), p11 = p12 p22 / r
    let (q1, q2, r) = (4.0, 2.0, 0.5);
    let a = Matrix2::new(0.0, 1.0, 0.0, 0.0);
    let b = Vector2::new(0.0, 1.0);
    let p = solve_care(&a, &b, &Matrix2::new(q1, 0.0, 0.0, q2), &Matrix1::new(r)).unwrap();
    let p12 = libm::sqrt(q1 * r);
    let p22 = libm::sqrt(r * (q2 + 2.0 * p12));
    let p11 = p12 * p22 / r;
    assert!((p - Matrix2::new(p11, p12, p12, p22)).norm() < 1e-12 * p11);
    let warm = solve_care_warm(&a, &b, &Matrix2::new(q1, 0.0, 0.0, q2), &Matrix1::new(r), &(p * 1.1)).unwrap();
    assert!((warm - p).norm() < 1e-11 * p11);
}

#[test]
fn errors() {
    let a = Matrix2::new(1.0, 0.0, 0.0, 2.0);
    // unstable mode 2 not reachable from the input
    let b = Vector2::new(1.0, 0.0);
    let q = Matrix2::identity();
    let r = Matrix1::new(1.0);
    assert_eq!(solve_care(&a, &b, &q, &r), Err(CareError::NotStabilizable));
    assert_eq!(solve_care(&a, &Vector2::new(f64::NAN, 1.0), &q, &r), Err(CareError::NonFinite));
    assert_eq!(solve_care(&a, &Vector2::new(1.0, 1.0), &q, &Matrix1::new(0.0)), Err(CareError::RNotPositiveDefinite));
    assert_eq!(solve_care(&a, &Vector2::new(1.0, 1.0), &q, &Matrix1::new(-1.0)), Err(CareError::RNotPositiveDefinite));
    assert_eq!(
        solve_care(&a, &Vector2::new(1.0, 1.0), &Matrix2::new(1.0, 0.0, 0.0, -1.0), &r),
        Err(CareError::QNotPositiveSemidefinite)
    );
    assert_eq!(solve_care(&a, &Vector2::new(1.0, 1.0), &q, &Matrix1::new(f64::INFINITY)), Err(CareError::NonFinite));
}

#[test]
fn characteristic_polynomial_of_a_companion_matrix() {
    // (s + 1)(s + 2)(s + 3) = s^3 + 6 s^2 + 11 s + 6
    let a = Matrix3::new(0.0, 1.0, 0.0, 0.0, 0.0, 1.0, -6.0, -11.0, -6.0);
    let p = characteristic_polynomial(&a);
    assert_eq!(&p[..4], &[1.0, 6.0, 11.0, 6.0]);
    assert!(is_hurwitz(&a));
    // s^3 + s^2 + s + 2 has roots in the right half plane (1*1 < 2)
    assert!(!is_hurwitz(&Matrix3::new(0.0, 1.0, 0.0, 0.0, 0.0, 1.0, -2.0, -1.0, -1.0)));
    // marginal: s^2 + 1 (rotation) is not Hurwitz
    assert!(!is_hurwitz(&Matrix2::new(0.0, 1.0, -1.0, 0.0)));
}

#[test]
fn lyapunov_and_hurwitz() {
    let a = Matrix3::new(-1.0, 2.0, 0.0, -3.0, -1.0, 1.0, 0.0, 0.0, -0.5);
    let c = Matrix3::new(2.0, 0.5, 0.0, 0.5, 1.0, -0.3, 0.0, -0.3, 4.0);
    let x = lyapunov(&a, &c).unwrap();
    assert!((a.transpose() * x + x * a + c).norm() < 1e-12);
    let xd = lyapunov_direct(&a, &c).unwrap();
    assert!((a.transpose() * xd + xd * a + c).norm() < 1e-13);
    assert!((x - xd).norm() < 1e-12);
    // direct also solves unstable (but regular) problems
    let u = Matrix2::new(1.0, 0.0, 0.0, 2.0);
    let xu = lyapunov_direct(&u, &Matrix2::identity()).unwrap();
    assert!((xu - Matrix2::new(-0.5, 0.0, 0.0, -0.25)).norm() < 1e-15);
    // and reports the singular case
    assert!(lyapunov_direct(&Matrix2::new(1.0, 0.0, 0.0, -1.0), &Matrix2::identity()).is_none());
    assert!(is_hurwitz(&a));
    assert!(!is_hurwitz(&Matrix3::from_diagonal(&Vector3::new(-1.0, 0.1, -2.0))));
}
