//! Tests of PFC and PFC + NDO (the prediction, the NDO, the latency-aware predictor).

use super::*;

/// Brute-force reference for the prediction: simulate the discrete model step by step.
#[test]
fn prediction_matches_explicit_simulation() {
    let af = Airframe::default();
    let params = PfcParams { coincidence: CoincidencePoints::new(&[3, 7, 8]).unwrap(), ..PfcParams::default() };
    let mut pfc = Pfc::new(af, params, None).unwrap();
    let x = Vector3::new(3.0, -2.0, 1.0);
    let d = Vector3::new(0.1, 20.0, 0.5);
    let reference = |_t: f64| 5.0;
    let u = pfc.optimal(0.0, &x, &af.sdc_a(x[0]), &d, reference(0.0), &reference).unwrap();
    // J(u) by explicit simulation; u must be its minimizer (dJ/du = 0)
    let z = zoh(&af.sdc_a(x[0]), 0.01).unwrap();
    let hv = z.h(&af.sdc_b());
    let beta = libm::exp(-0.01 / 0.2);
    let cost = |u: f64| {
        let mut xm = x;
        let mut j = 0.0;
        for i in 1..=8 {
            xm = z.g * xm + hv * u + z.n * d;
            if [3, 7, 8].contains(&i) {
                let yr = 5.0 - libm::pow(beta, i as f64) * (5.0 - x[0]);
                j += (xm[0] - yr) * (xm[0] - yr);
            }
        }
        j
    };
    let eps = 1e-4;
    let grad = (cost(u + eps) - cost(u - eps)) / (2.0 * eps);
    assert!(grad.abs() < 1e-6, "dJ/du = {grad} at u = {u}");
    assert!(cost(u) <= cost(u + 0.01) && cost(u) <= cost(u - 0.01));
}

/// With ramp and parabola bases, u equals μ_1 of the least-squares fit computed by
/// explicit simulation of each base function's response.
#[test]
fn multi_basis_matches_explicit_least_squares() {
    let af = Airframe::default();
    let pts = [3u16, 5, 7, 8];
    for bf in [BaseFunctions::Ramp, BaseFunctions::Parabola] {
        let params = PfcParams {
            coincidence: CoincidencePoints::new(&pts).unwrap(),
            base_functions: bf,
            ..PfcParams::default()
        };
        let mut pfc = Pfc::new(af, params, None).unwrap();
        let x = Vector3::new(2.0, 1.0, -0.5);
        let d = Vector3::new(0.05, 10.0, -0.3);
        let reference = |t: f64| 4.0 + 20.0 * t;
        let u = pfc.optimal(0.0, &x, &af.sdc_a(x[0]), &d, reference(0.0), &reference).unwrap();
        let z = zoh(&af.sdc_a(x[0]), 0.01).unwrap();
        let hv = z.h(&af.sdc_b());
        let beta = libm::exp(-0.01 / 0.2);
        let nb = bf.count();
        // response at each point to x, d and each base function
        let sim = |mu: [f64; 3], with_free: bool| -> std::vec::Vec<f64> {
            let mut xm = if with_free { x } else { Vector3::zeros() };
            let mut out = std::vec::Vec::new();
            for i in 0..8 {
                let fi = i as f64;
                let ui = mu[0] + mu[1] * fi + mu[2] * fi * fi;
                xm = z.g * xm + hv * ui + if with_free { z.n * d } else { Vector3::zeros() };
                if pts.contains(&((i + 1) as u16)) {
                    out.push(xm[0]);
                }
            }
            out
        };
        extern crate std;
        let free = sim([0.0; 3], true);
        let mut theta = [[0.0; 4]; 3];
        for l in 0..nb {
            let mut e = [0.0; 3];
            e[l] = 1.0;
            let r = sim(e, false);
            for (k, v) in r.iter().enumerate() {
                theta[l][k] = *v;
            }
        }
        let target: std::vec::Vec<f64> = pts
            .iter()
            .map(|&h| {
                let yc = reference(h as f64 * 0.01);
                yc - libm::pow(beta, h as f64) * (reference(0.0) - x[0])
            })
            .collect();
        let mut nm = nalgebra::Matrix3::<f64>::identity();
        let mut rhs = Vector3::zeros();
        for a in 0..nb {
            rhs[a] = (0..4).map(|k| theta[a][k] * (target[k] - free[k])).sum();
            for b in 0..nb {
                nm[(a, b)] = (0..4).map(|k| theta[a][k] * theta[b][k]).sum();
            }
        }
        let mu = nm.try_inverse().unwrap() * rhs;
        assert!((u - mu[0]).abs() < 1e-9 * (1.0 + mu[0].abs()), "{bf:?}: u {u} vs {}", mu[0]);
    }
}

#[test]
fn non_finite_measurement_holds_last_command() {
    let mut pfc = Pfc::new(Airframe::default(), PfcParams::default(), Some(NdoParams::default())).unwrap();
    let r = |_t: f64| 10.0;
    let u0 = pfc.update(0.0, &Measurement::default(), &r);
    let u1 = pfc.update(0.01, &Measurement { alpha: f64::NAN, q: 0.0, delta: 0.0 }, &r);
    assert_eq!(u0.to_bits(), u1.to_bits());
    assert_eq!(pfc.telemetry().bad_measurements, 1);
    let u2 = pfc.update(0.02, &Measurement { alpha: 1e300, q: -1e300, delta: f64::INFINITY }, &r);
    assert!(u2.is_finite() && u2.abs() <= 20.0);
    assert_eq!(pfc.telemetry().timing_faults, 0);
}

/// A bad sample holds the command and the NDO spans the gap: at the next valid
/// sample the estimate is the hand formula over two periods,
/// `d_s = (x(4) - x(2)) / 2Ts - (f(x(2)) + f(x(4))) / 2 - g u(2)`,
/// `d_hat(4) = e^{-2 L Ts} d_hat(2) + (1 - e^{-2 L Ts}) d_s`.
#[test]
fn the_ndo_spans_a_dropped_sample() {
    let af = Airframe::default();
    let mut pfc = Pfc::new(af, PfcParams::default(), Some(NdoParams::default())).unwrap();
    let r = |_t: f64| 10.0;
    let x = |k: usize| Vector3::new(0.3 * k as f64, 1.0 - 0.1 * k as f64, 0.05 * (k * k) as f64);
    let mut us = [0.0_f64; 5];
    let mut d2 = Vector3::zeros();
    for k in 0..5usize {
        let t = k as f64 * 0.01;
        if k == 3 {
            let held = pfc.update(t, &Measurement { alpha: f64::NAN, ..Measurement::from_vector(&x(k)) }, &r);
            assert_eq!(held.to_bits(), us[2].to_bits());
            continue;
        }
        us[k] = pfc.update(t, &Measurement::from_vector(&x(k)), &r);
        if k == 2 {
            d2 = pfc.telemetry().d_hat.unwrap();
        }
    }
    let ds = (x(4) - x(2)) / 0.02 - (af.f(&x(2)) + af.f(&x(4))) * 0.5 - af.g() * us[2];
    let l = NdoParams::default().gains;
    let want = Vector3::from_fn(|i, _| {
        let a = libm::exp(-l[i] * 0.02);
        a * d2[i] + (1.0 - a) * ds[i]
    });
    let got = pfc.telemetry().d_hat.unwrap();
    assert!((got - want).norm() < 1e-9 * (1.0 + want.norm()), "{got} vs {want}");
    let tel = pfc.telemetry();
    assert_eq!((tel.bad_measurements, tel.timing_faults), (1, 0));
    // a late call (half a period off) is counted, the command still finite
    let u = pfc.update(0.055, &Measurement::from_vector(&x(5)), &r);
    assert!(u.is_finite());
    assert_eq!(pfc.telemetry().timing_faults, 1);
    // plain PFC keeps no time
    let mut plain = Pfc::new(af, PfcParams::default(), None).unwrap();
    plain.update(0.0, &Measurement::default(), &r);
    plain.update(0.0, &Measurement::default(), &r);
    assert_eq!(plain.telemetry().timing_faults, 0);
}

/// With `model_delay = 0` the controller is the paper's: its state layout, and every
/// command bit for bit the explicit formula (the NDO fed `u(k-1)`, the prediction from
/// the measured state at `t`), through a run.
#[test]
fn zero_delay_is_the_paper_controller() {
    let af = Airframe::default();
    let r = |t: f64| if t < 0.3 { 8.0 } else { -4.0 + 10.0 * t };
    for ndo in [None, Some(NdoParams::default())] {
        let params = PfcParams { model_delay: 0.0, ..PfcParams::default() };
        let mut c = Pfc::new(af, params, ndo).unwrap();
        let mut explicit = Pfc::new(af, PfcParams::default(), None).unwrap();
        let mut obs = ndo.map(|p| Ndo::new(af, p).unwrap());
        let expected = if ndo.is_some() { PFC_NDO_LAYOUT.len() } else { PFC_LAYOUT.len() };
        assert_eq!(c.state_layout().len(), expected);
        let mut u_prev = 0.0;
        for k in 0..60usize {
            let t = k as f64 * 0.01;
            let x = Vector3::new(0.2 * k as f64 - 0.01 * (k * k) as f64 / 8.0, 3.0 - 0.1 * k as f64, 0.05 * k as f64);
            let u = c.update(t, &Measurement::from_vector(&x), &r);
            let a = af.sdc_a(x.x);
            let d = obs.as_mut().map_or(Vector3::zeros(), |o| o.update_at(t, &x, &(a * x), u_prev));
            let want = crate::math::clip(explicit.optimal(t, &x, &a, &d, r(t), &r).unwrap(), 20.0);
            assert_eq!(u.to_bits(), want.to_bits(), "k {k}: {u} vs {want}");
            u_prev = u;
        }
    }
}

/// The Smith-predictor identity. The plant is the controller's own discrete model
/// (`x(k+1) = G(x(k)) x(k) + N(x(k)) B w(k)`, the SDC model at the current state,
/// zero-order hold) with its input delayed by `m` periods, `w(k) = u(k-m)` (0 before).
/// With `model_delay = m Ts`, the delayed loop's state is the undelayed loop's
/// shifted by `m` periods, `x(k+m) = x_0(k)` and `u(k) = u_0(k)`, the undelayed loop
/// tracking the reference advanced by `m Ts` (the compensated PFC reads the reference
/// at the instants its command acts). Plain PFC: within 1e-9 deg (the same
/// arithmetic; rounding only). Uncompensated (`model_delay = 0`), the same delayed
/// loop departs by degrees, so the test can fail.
#[test]
fn smith_identity_on_a_plant_equal_to_the_model() {
    let af = Airframe::default();
    let ts = 0.01;
    let r = |t: f64| {
        if t < 0.405 {
            10.0
        } else if t < 0.905 {
            -5.0
        } else {
            5.0 * libm::sin(6.0 * t)
        }
    };
    let step = |x: &Vector3, w: f64| {
        let z = zoh(&af.sdc_a(x.x), ts).unwrap();
        z.g * x + z.n * (af.sdc_b() * w)
    };
    let fly = |m: usize, model_delay: f64, advance: f64, n: usize| {
        let mut c = Pfc::new(af, PfcParams { model_delay, ..PfcParams::default() }, None).unwrap();
        let reference = |t: f64| r(t + advance);
        let (mut x, mut xs, mut us) = (Vector3::zeros(), std::vec::Vec::new(), std::vec::Vec::new());
        for k in 0..n {
            xs.push(x);
            let u = c.update(k as f64 * ts, &Measurement::from_vector(&x), &reference);
            us.push(u);
            let w = if k >= m { us[k - m] } else { 0.0 };
            x = step(&x, w);
        }
        (xs, us)
    };
    extern crate std;
    for m in [1usize, 3] {
        let d = m as f64 * ts;
        let (x0, u0) = fly(0, 0.0, d, 150);
        let (x, u) = fly(m, d, 0.0, 150 + m);
        let mut worst = 0.0_f64;
        for k in 0..150 {
            worst = worst.max((x[k + m] - x0[k]).amax()).max((u[k] - u0[k]).abs());
        }
        assert!(worst < 1e-9, "m = {m}: worst {worst}");
        // the delayed loop without the compensation is another loop
        let (xu, _) = fly(m, 0.0, 0.0, 150 + m);
        let off = (0..150).map(|k| (xu[k + m] - x0[k]).amax()).fold(0.0, f64::max);
        assert!(off > 0.5, "m = {m}: uncompensated only {off} off");
    }
}

/// PFC + NDO on the same delayed model plant: the NDO, fed the command the plant
/// received, sees only the small mismatch between its continuous model and the
/// discrete plant (a disturbance estimate the prediction then carries over the
/// delay), so the identity holds closely, not to rounding: within 0.05 deg on the
/// 10 deg step (measured 0.023 deg), against degrees uncompensated.
#[test]
fn smith_identity_with_the_ndo_holds_closely() {
    let af = Airframe::default();
    let ts = 0.01;
    let r = |t: f64| if t < 0.505 { 6.0 } else { -4.0 };
    let step = |x: &Vector3, w: f64| {
        let z = zoh(&af.sdc_a(x.x), ts).unwrap();
        z.g * x + z.n * (af.sdc_b() * w)
    };
    let m = 2usize;
    let d = m as f64 * ts;
    let fly = |m: usize, model_delay: f64, advance: f64, n: usize| {
        let mut c =
            Pfc::new(af, PfcParams { model_delay, ..PfcParams::default() }, Some(NdoParams::default())).unwrap();
        let reference = |t: f64| r(t + advance);
        let (mut x, mut xs, mut us) = (Vector3::zeros(), std::vec::Vec::new(), std::vec::Vec::new());
        for k in 0..n {
            xs.push(x);
            let u = c.update(k as f64 * ts, &Measurement::from_vector(&x), &reference);
            us.push(u);
            let w = if k >= m { us[k - m] } else { 0.0 };
            x = step(&x, w);
        }
        xs
    };
    extern crate std;
    let x0 = fly(0, 0.0, d, 120);
    let x = fly(m, d, 0.0, 120 + m);
    let worst = (0..120).map(|k| (x[k + m].x - x0[k].x).abs()).fold(0.0, f64::max);
    assert!(worst < 0.05, "worst alpha difference {worst} deg");
    let xu = fly(m, 0.0, 0.0, 120 + m);
    let off = (0..120).map(|k| (xu[k + m].x - x0[k].x).abs()).fold(0.0, f64::max);
    assert!(off > 20.0 * worst, "uncompensated {off} deg vs compensated {worst} deg");
}

/// The delay is validated, split into periods and a fraction, and exported as state
/// entries (`import(export(c))` continues bit for bit).
#[test]
fn model_delay_validation_and_state() {
    let af = Airframe::default();
    for bad in [-0.001, f64::NAN, f64::INFINITY, 0.0801] {
        let e = Pfc::new(af, PfcParams { model_delay: bad, ..PfcParams::default() }, None).unwrap_err();
        assert_eq!(e.field, "pfc.model_delay");
    }
    assert!(Pfc::new(af, PfcParams { model_delay: 0.08, ..PfcParams::default() }, None).is_ok());
    let d = Delay::new(0.025, 0.01).unwrap();
    assert_eq!((d.whole, d.extra()), (2, 3));
    assert!((d.frac - 0.005).abs() < 1e-15);
    assert_eq!(Delay::new(0.03, 0.01).unwrap().extra(), 3);
    // the delayed layouts extend the paper's
    assert_eq!(PFC_NDO_DELAYED_LAYOUT.get(..10), Some(&PFC_NDO_LAYOUT[..]));
    assert_eq!(PFC_DELAYED_LAYOUT.get(1..), PFC_NDO_DELAYED_LAYOUT.get(10..));
    let r = |t: f64| 5.0 + t;
    for ndo in [None, Some(NdoParams::default())] {
        let p = PfcParams { model_delay: 0.025, ..PfcParams::default() };
        let mut a = Pfc::new(af, p, ndo).unwrap();
        let base = if ndo.is_some() { 10 } else { 1 };
        assert_eq!(a.state_layout().len(), base + 3);
        assert!(a.state_layout().iter().all(|e| e.role == crate::control::StateRole::Dynamic));
        for k in 0..5 {
            a.update(k as f64 * 0.01, &Measurement { alpha: 0.3 * k as f64, q: 1.0, delta: -0.2 }, &r);
        }
        let snap = a.export_state().unwrap();
        assert_eq!(snap.len(), base + 3);
        let mut b = Pfc::new(af, p, ndo).unwrap();
        b.import_state(snap.as_slice()).unwrap();
        for k in 5..9 {
            let m = Measurement { alpha: 0.2 * k as f64, q: -1.0, delta: 0.1 };
            let t = k as f64 * 0.01;
            assert_eq!(a.update(t, &m, &r).to_bits(), b.update(t, &m, &r).to_bits());
        }
        assert!(b.import_state(&snap.as_slice()[..base]).is_err());
    }
}

#[test]
fn more_base_functions_than_points_rejected() {
    let params = PfcParams {
        coincidence: CoincidencePoints::new(&[8]).unwrap(),
        base_functions: BaseFunctions::Ramp,
        ..PfcParams::default()
    };
    assert!(Pfc::new(Airframe::default(), params, None).is_err());
}

#[test]
fn ramp_and_parabola_run() {
    for bf in [BaseFunctions::Ramp, BaseFunctions::Parabola] {
        let params = PfcParams {
            coincidence: CoincidencePoints::new(&[4, 7, 8]).unwrap(),
            base_functions: bf,
            ..PfcParams::default()
        };
        let mut pfc = Pfc::new(Airframe::default(), params, None).unwrap();
        let u = pfc.update(0.0, &Measurement::default(), &|_t: f64| 5.0);
        assert!(u.is_finite() && u.abs() <= 20.0);
    }
}
