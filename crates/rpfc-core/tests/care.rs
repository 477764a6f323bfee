//! The Riccati solver against independent checks: nalgebra's eigen-decompositions (std),
//! the residual, symmetry and positive definiteness, on the paper's airframe and on
//! random stabilizable problems.

use nalgebra::{Matrix1, Matrix3, SMatrix, Vector3};
use proptest::prelude::*;
use rpfc_core::linalg::care::MAX_RELATIVE_RESIDUAL;
use rpfc_core::linalg::{care_residual, solve_care, solve_care_warm, CareError};
use rpfc_core::Airframe;

fn check<const M: usize>(
    a: &Matrix3<f64>,
    b: &SMatrix<f64, 3, M>,
    q: &Matrix3<f64>,
    r: &SMatrix<f64, M, M>,
    p: &Matrix3<f64>,
) {
    let res = care_residual(a, b, q, r, p);
    // 1e-10 on a well-conditioned Riccati equation; the solver's promise
    // (MAX_RELATIVE_RESIDUAL) where the closed loop's Lyapunov operator is nearly singular
    // relative to |Ac| (Newton's correction stalls at a floor that grows with it)
    let ac = a - b * r.try_inverse().unwrap() * b.transpose() * p;
    let kappa = ac.norm() / lyapunov_sigma_min(&ac);
    let tol = if kappa < 1e3 { 1e-10 } else { MAX_RELATIVE_RESIDUAL };
    assert!(res < tol, "relative residual {res} (conditioning |Ac| / sigma_min(L) = {kappa:.3e})");
    assert!((p - p.transpose()).norm() <= 1e-12 * p.norm(), "not symmetric");
    let eig = p.symmetric_eigen().eigenvalues;
    assert!(eig.iter().all(|&l| l > -1e-9 * p.norm()), "not PSD: {eig}");
    let k = r.try_inverse().unwrap() * b.transpose() * p;
    let ac = a - b * k;
    let poles = ac.complex_eigenvalues();
    assert!(poles.iter().all(|z| z.re < 0.0), "closed loop not Hurwitz: {poles}");
}

#[test]
fn paper_airframe_sdc_model() {
    let af = Airframe::default();
    let q = Matrix3::from_diagonal(&Vector3::new(100.0, 4.0, 1.0));
    let r = Matrix1::new(10.0);
    let b = af.sdc_b();
    let mut prev = None;
    for alpha in [0.0, 10.0, 20.0] {
        let a = af.sdc_a(alpha);
        let p = solve_care(&a, &b, &q, &r).unwrap();
        check(&a, &b, &q, &r, &p);
        let eig = p.symmetric_eigen().eigenvalues;
        assert!(eig.iter().all(|&l| l > 0.0), "P positive definite at alpha = {alpha}: {eig}");
        if let Some(p0) = prev {
            let w = solve_care_warm(&a, &b, &q, &r, &p0).unwrap();
            assert!((w - p).norm() < 1e-8 * p.norm(), "warm start agrees at alpha = {alpha}");
        }
        prev = Some(p);
    }
}

fn random_problem() -> impl Strategy<Value = (Matrix3<f64>, SMatrix<f64, 3, 2>, Matrix3<f64>, f64, bool)> {
    (
        proptest::array::uniform9(-5.0..5.0f64),
        proptest::array::uniform6(-3.0..3.0f64),
        proptest::array::uniform9(-2.0..2.0f64),
        0.05..20.0f64,
        proptest::bool::ANY,
    )
        .prop_map(|(a, b, l, r, two_inputs)| {
            let a = Matrix3::from_row_slice(&a);
            let mut b = SMatrix::<f64, 3, 2>::from_row_slice(&b);
            if !two_inputs {
                b.set_column(1, &Vector3::zeros());
            }
            let l = Matrix3::from_row_slice(&l);
            let q = l * l.transpose() + Matrix3::identity() * 1e-2;
            (a, b, q, r, two_inputs)
        })
}

/// The smallest singular value of the Lyapunov operator X -> Ac' X + X Ac (9 x 9 on
/// column-major vec(X)).
fn lyapunov_sigma_min(ac: &Matrix3<f64>) -> f64 {
    let mut l = SMatrix::<f64, 9, 9>::zeros();
    for i in 0..3 {
        for j in 0..3 {
            for k in 0..3 {
                // (Ac' X)[i, j] = sum_k Ac[k, i] X[k, j]; (X Ac)[i, j] = sum_k X[i, k] Ac[k, j]
                l[(j * 3 + i, j * 3 + k)] += ac[(k, i)];
                l[(j * 3 + i, k * 3 + i)] += ac[(k, j)];
            }
        }
    }
    l.svd(false, false).singular_values.min()
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 400, .. ProptestConfig::default() })]
    #[test]
    fn random_stabilizable_problems((a, b, q, r, two) in random_problem()) {
        if two {
            let r2 = SMatrix::<f64, 2, 2>::new(r, 0.1 * r, 0.1 * r, 2.0 * r);
            let p = solve_care(&a, &b, &q, &r2).unwrap();
            check(&a, &b, &q, &r2, &p);
        } else {
            let b1 = b.fixed_columns::<1>(0).into_owned();
            let r1 = Matrix1::new(r);
            // A random (A, b) is controllable with probability one, but a mode can be barely
            // reachable. Whatever the conditioning, an answer must pass every check; on a
            // reasonably conditioned problem (controllability matrix's smallest singular
            // value above 1e-3 of its norm) an answer is required.
            let ctrb = Matrix3::from_columns(&[b1, a * b1, a * a * b1]);
            let well_conditioned = ctrb.svd(false, false).singular_values.min() > 1e-3 * ctrb.norm();
            let p = match solve_care(&a, &b1, &q, &r1) {
                Ok(p) => p,
                Err(e) => {
                    prop_assert!(!well_conditioned, "{e} on a well-conditioned problem");
                    return Ok(());
                }
            };
            check(&a, &b1, &q, &r1, &p);
            // warm start from a perturbed solution lands on the same root: stabilizing
            // too (the stabilizing solution is unique), and equal to within what the
            // residuals allow, ||dP|| <= ||R(P)|| / sigma_min(L), L the Frechet derivative
            // X -> Ac' X + X Ac of the Riccati map (a near-unreachable mode makes that
            // bound large: P of norm 1e6 with sigma_min 3e-6 occurs in this set)
            let w = solve_care_warm(&a, &b1, &q, &r1, &(p * 1.05)).unwrap();
            check(&a, &b1, &q, &r1, &w);
            let riccati = |x: &Matrix3<f64>| (a.transpose() * x + x * a - x * b1 * b1.transpose() * x / r + q).norm();
            let bound = 2.0 * (riccati(&p) + riccati(&w)) / lyapunov_sigma_min(&(a - b1 * b1.transpose() * p / r));
            prop_assert!((w - p).norm() <= bound + 1e-9 * p.norm(), "|w - p| = {} > {bound}", (w - p).norm());
        }
    }
}

#[test]
fn unstabilizable_and_non_finite_inputs() {
    // an unstable mode the input cannot reach
    let a = Matrix3::new(2.0, 0.0, 0.0, 0.0, -1.0, 1.0, 0.0, 0.0, -3.0);
    let b = Vector3::new(0.0, 1.0, 1.0);
    let q = Matrix3::identity();
    let r = Matrix1::new(1.0);
    assert_eq!(solve_care(&a, &b, &q, &r), Err(CareError::NotStabilizable));
    assert_eq!(solve_care_warm(&a, &b, &q, &r, &Matrix3::identity()), Err(CareError::NotStabilizable));
    let mut bad = a;
    bad[(1, 2)] = f64::NAN;
    assert_eq!(solve_care(&bad, &b, &q, &r), Err(CareError::NonFinite));
    bad[(1, 2)] = f64::INFINITY;
    assert_eq!(solve_care(&bad, &b, &q, &r), Err(CareError::NonFinite));
    assert_eq!(solve_care(&a, &b, &q, &Matrix1::new(0.0)), Err(CareError::RNotPositiveDefinite));
    // huge but finite entries: an error or a checked answer, never a panic
    let huge = a * 1e200;
    if let Ok(p) = solve_care(&huge, &b, &q, &r) {
        assert!(care_residual(&huge, &b, &q, &r, &p) < 1e-9);
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 2000, .. ProptestConfig::default() })]
    /// The Routh-Hurwitz test agrees with the eigenvalues (away from the imaginary axis).
    #[test]
    fn routh_hurwitz_agrees_with_eigenvalues(a in proptest::array::uniform9(-4.0..4.0f64)) {
        let a = Matrix3::from_row_slice(&a);
        let eig = a.complex_eigenvalues();
        let max_re = eig.iter().map(|z| z.re).fold(f64::NEG_INFINITY, f64::max);
        prop_assume!(max_re.abs() > 1e-6);
        prop_assert_eq!(rpfc_core::linalg::is_hurwitz(&a), max_re < 0.0, "eigenvalues {}", eig);
    }
}
