//! Tests of the linear analysis: the linearization against the nonlinear loop and the
//! empirical frequency response, margins, break points, the hardware elements.

use super::*;

fn with(extra: &str) -> Scenario {
    scenario_with("fig2", extra)
}

/// Only what cannot be linearized is refused (a `[flight]` profile), and named; the
/// hardware goes into the model, the nonlinear rest is listed.
#[test]
fn only_what_cannot_be_linearized_is_refused() {
    let sc = with("[flight]\nprofile = [[0.0, 3.0, 6096.0], [5.0, 2.5, 8000.0]]\n");
    match margins_at(&sc, ControllerKind::PfcNdo, 0.0) {
        Err(AnalysisError::Unmodelled(what)) => assert!(what.contains("[flight] profile"), "{what}"),
        other => panic!("{other:?}"),
    }
    let sc = with(
        "[sensor.alpha]\nquantization = 0.01\ndelay = 1\n[gust]\nkind = \"dryden\"\nsigma = 3.0\nlength = 533.4\n",
    );
    let m = margins_at(&sc, ControllerKind::PfcNdo, 0.0).unwrap();
    assert!(m.linearized.iter().any(|s| s.contains("alpha sensor delay 10 ms")), "{:?}", m.linearized);
    let not = m.not_linearized.join("; ");
    assert!(not.contains("alpha quantization 0.01 deg") && not.contains("[gust]"), "{not}");
    // an ideal sensor table is the ideal loop
    let sc = with("[sensor.q]\nbias = 0.0\n");
    assert_eq!(
        margins_at(&sc, ControllerKind::Sdre, 2.0).unwrap().crossings,
        margins_at(&Scenario::load("fig2").unwrap(), ControllerKind::Sdre, 2.0).unwrap().crossings
    );
}

/// The sensor-latency finding: fig2 at alpha = 5 with one control period of delay on
/// one measurement, the exact input-delay margin (ms) of an independent review's
/// linear model: PFC + NDO 0.82 (delta) and 2.17 (q), PFC 9.1 / 12.4, SDRE 11.3 / 15.1.
#[test]
fn one_period_of_sensor_delay_reproduces_the_review() {
    let cases = [
        ("delta", ControllerKind::PfcNdo, 0.82),
        ("q", ControllerKind::PfcNdo, 2.17),
        ("delta", ControllerKind::Pfc, 9.13),
        ("q", ControllerKind::Pfc, 12.44),
        ("delta", ControllerKind::Sdre, 11.30),
        ("q", ControllerKind::Sdre, 15.11),
    ];
    for (ch, kind, want) in cases {
        let sc = with(&format!("[sensor.{ch}]\ndelay = 1\n"));
        let m = margins_at(&sc, kind, 5.0).unwrap();
        let dm = m.delay_margin.s.unwrap() * 1e3;
        assert!((dm - want).abs() < 0.01, "{ch} {kind}: {dm} ms vs {want}");
    }
}

/// A sensor `delay_time` in the linear model: its limits `f -> 0` and `f -> Ts` are the
/// whole-period models (margins within 1e-9), and the delay margin falls monotonically
/// from no delay through 5 ms to one period (10 ms) of q-sensor delay.
#[test]
fn fractional_sensor_delays_meet_the_whole_periods_and_fall_monotonically() {
    let margins = |extra: &str| margins_at(&with(extra), ControllerKind::PfcNdo, 5.0).unwrap();
    let key =
        |m: &Margins| [m.gain_margin.upper_db, m.phase_margin.deg, m.delay_margin.s].map(|v| v.unwrap_or(f64::NAN));
    let close = |a: [f64; 3], b: [f64; 3], what: &str| {
        for (x, y) in a.iter().zip(&b) {
            assert!((x - y).abs() <= 1e-9 * y.abs().max(1.0), "{what}: {a:?} vs {b:?}");
        }
    };
    let none = key(&margins(""));
    let one = key(&margins("[sensor.q]\ndelay = 1\n"));
    close(key(&margins("[sensor.q]\ndelay_time = 1e-13\n")), none, "f -> 0");
    close(key(&margins("[sensor.q]\ndelay_time = 0.0099999999999\n")), one, "f -> Ts");
    close(key(&margins("[sensor.q]\ndelay_time = 0.01\n")), one, "one period in seconds");
    let half = key(&margins("[sensor.q]\ndelay_time = 0.005\n"));
    assert!(none[2] > half[2] && half[2] > one[2], "delay margins {} > {} > {}", none[2], half[2], one[2]);
    let mut last = f64::INFINITY;
    for ms in [0.0, 1.0, 2.5, 4.0, 5.0, 6.5, 8.0, 10.0] {
        let dm = key(&margins(&format!("[sensor.q]\ndelay_time = {:?}\n", ms * 1e-3)))[2];
        assert!(dm < last, "{ms} ms: {dm} after {last}");
        last = dm;
    }
}

/// `--loop sensors`: the multi-loop disk margin is at most each loop-at-a-time one
/// (perturbing every channel includes perturbing one), and the top-level margins are
/// the worst loop at a time.
#[test]
fn multiloop_is_at_most_each_loop_at_a_time() {
    let sc = Scenario::load("fig2").unwrap();
    for kind in ControllerKind::ALL {
        let a = analyze_loop(&sc, kind, 5.0, &Options { at: BreakPoint::Sensors, extras: false }).unwrap();
        let m = &a.margins;
        let mm = m.disk_margin.alpha.unwrap();
        assert_eq!(m.loop_at_a_time.len(), 3);
        for r in &m.loop_at_a_time {
            if let Some(alpha) = r.disk_margin.alpha {
                assert!(mm <= alpha * (1.0 + 1e-9), "{kind}: multi-loop {mm} > {} alone {alpha}", r.loop_at);
            }
            if let (Some(d), Some(w)) = (r.delay_margin.s, m.delay_margin.s) {
                assert!(w <= d);
            }
        }
    }
}

/// Every linear element of the hardware against the nonlinear loop: the loop's
/// frequency response measured with a small sine injected at the plant input and at
/// each measurement on the scenario's own closed loop (its hardware flown by
/// `closed_loop`) equals the linear model's within 2 % in magnitude and 2 deg in
/// phase, fig2 at alpha = 5, every controller.
#[test]
#[ignore = "slow tier: cargo test --workspace -- --include-ignored runs it (CI does)"]
fn hardware_linearization_matches_the_nonlinear_loop() {
    let inj = empirical::Injection::default();
    let cases = [
        ("[sensor.alpha]\nfilter_time_constant = 0.004\n[sensor.q]\nfilter_time_constant = 0.002\n[sensor.delta]\nfilter_time_constant = 0.006\n", "filters"),
        ("[sensor.delta]\ndelay = 1\n[sensor.alpha]\ndelay = 2\n", "sensor delays"),
        ("[sensor.q]\ndelay_time = 0.0047\n[sensor.alpha]\ndelay_time = 0.0132\nfilter_time_constant = 0.003\n", "fractional sensor delays"),
        ("[loop]\ninput_delay = 0.003\ninput_gain = 0.8\n", "input delay and gain"),
        ("[sensor.alpha]\nbias = 0.5\n[sensor.q]\nbias = 0.4\n[sensor.delta]\nbias = -0.3\n", "biases"),
        ("[servo]\nmodel = \"second-order\"\nnatural_frequency = 40.0\ndamping = 2.5\n", "second-order servo (poles -8.4, -192 rad/s)"),
        ("[servo]\nmodel = \"lag+second-order\"\nnatural_frequency = 150.0\ndamping = 0.7\n", "lag + second-order mode 150 rad/s, 0.7"),
    ];
    let mut worst: (f64, f64) = (0.0, 0.0);
    let (mut checked, mut unstable) = (0, 0);
    for (extra, what) in cases {
        let sc = with(extra);
        let plant = sc.plant();
        for kind in ControllerKind::ALL {
            for at in [BreakPoint::PlantInput, BreakPoint::Sensor(0), BreakPoint::Sensor(1), BreakPoint::Sensor(2)] {
                let a = analyze_with(&sc, &plant, "scenario", kind, 5.0, &Options { at, extras: false }).unwrap();
                if a.margins.stable != Some(true) {
                    // no steady state to measure about (a delayed ESO, say)
                    eprintln!("{what} {kind}: linearly unstable, not measured");
                    unstable += 1;
                    continue;
                }
                checked += 1;
                let lin = a.linear.as_ref().unwrap();
                let eval: Box<dyn Fn(f64) -> C64> = match at {
                    BreakPoint::Sensor(c) => {
                        let e = BreakEval::new(a.model.as_ref().unwrap().asm.factors(), c, &lin.ss);
                        Box::new(move |w| e.at(w, &mut Vec::new()).unwrap())
                    }
                    _ => {
                        let e = lin.ss.response();
                        Box::new(move |w| Eval::at(&e, w, &mut Vec::new()).unwrap())
                    }
                };
                for cycles in [4usize, 32, 200] {
                    let w = inj.frequency(cycles, sc.control_period);
                    let l = eval(w);
                    if l.norm() < 1e-6 {
                        continue; // a channel this controller does not read
                    }
                    let emp = empirical::measure_at(&sc, &plant, &a.operating_point, at, cycles, &inj);
                    let ratio = emp / l;
                    let (mag, ph) = (ratio.norm() - 1.0, ratio.arg().to_degrees());
                    worst = (worst.0.max(mag.abs()), worst.1.max(ph.abs()));
                    assert!(
                        mag.abs() < 0.02 && ph.abs() < 2.0,
                        "{what} {kind} {at} at {w:.2} rad/s: |L| {:.5} measured {:.5}, phase error {ph:.3} deg",
                        l.norm(),
                        emp.norm()
                    );
                }
            }
        }
    }
    eprintln!(
        "worst: magnitude {:.2e}, phase {:.2e} deg; {checked} loops checked, {unstable} unstable",
        worst.0, worst.1
    );
    assert!(checked >= 70, "{checked} checked");
}

/// The linearization of each controller equals the nonlinear loop's frequency
/// response measured with a small sine at the plant input: magnitude within 2 %,
/// phase within 2 deg at 5 frequencies from 1 to 100 rad/s (fig2 at alpha = 0, and
/// nominal at alpha = 8).
#[test]
fn linearization_matches_the_empirical_frequency_response() {
    let inj = empirical::Injection::default();
    for (name, alpha) in [("fig2", 0.0), ("nominal", 8.0)] {
        let sc = Scenario::load(name).unwrap();
        let plant = sc.plant();
        for kind in ControllerKind::ALL {
            let a = analyze(&sc, kind, alpha).unwrap();
            let lin = a.linear.as_ref().unwrap();
            let eval = lin.ss.response();
            let mut work = Vec::new();
            for cycles in [4usize, 10, 32, 100, 318] {
                let w = inj.frequency(cycles, sc.control_period);
                let emp = empirical::measure(&sc, &plant, &a.operating_point, cycles, &inj);
                let l = eval.at(w, &mut work).unwrap();
                let ratio = emp / l;
                let (mag, ph) = (ratio.norm() - 1.0, ratio.arg().to_degrees());
                eprintln!(
                    "{name} {kind} w {w:.3}: |L| {:.5} emp {:.5} mag err {mag:+.2e} phase err {ph:+.2e} deg",
                    l.norm(),
                    emp.norm()
                );
                assert!(mag.abs() < 0.02 && ph.abs() < 2.0, "{name} {kind} at {w} rad/s: {emp} vs {l}");
            }
        }
    }
}

/// The noise prediction of `margins.json` against the nonlinear fig4 runs: on each
/// constant segment of eq 27 (15, -10 and 0 deg; windows from 0.5 s after each step to
/// 0.1 s before the next), the RMS of the noise-driven part of the command, `u` of the
/// run with fig4's `[noise]` minus `u` of the same run without, and of the fin rate over
/// continuous time (each period's sub-steps re-integrated from the recorded state and
/// command, the rate at every sub-step, trapezoid), pooled over 16 noise streams,
/// within 10 % of the linear prediction at that command level on fig4's plant, for every
/// controller and level where the command stays off its limit (at most 5 % of the
/// periods at the 20 deg command limit; the servo rate limit is never reached). The one
/// exception is named: IOL + ESO at 15 deg, whose trim command (-12.8 deg) is 1.2 of its
/// noise RMS (6.3 deg) from the limit, spends 21 % of the periods clipped, and the clip
/// removes variance: measured 16 % (command) and 20 % (fin rate) below the prediction.
#[test]
fn noise_prediction_matches_the_nonlinear_fig4_runs() {
    use crate::closed_loop::simulate;
    use crate::sensor::NoiseStream;
    let sc = Scenario::load("fig4").unwrap();
    let plant = sc.plant();
    let (ts, sub) = (sc.control_period, sc.substeps());
    let h = ts / sub as f64;
    let segments = [(15.0, [0.5, 1.9]), (-10.0, [2.5, 3.9]), (0.0, [4.5, 5.9])];
    let streams = 16u64;
    let (limit, rate) = (sc.servo.command_limit, sc.servo.rate_limit);
    let mut worst: f64 = 0.0;
    let mut saturated: Vec<String> = Vec::new();
    for kind in ControllerKind::ALL {
        let std = kind.noise_std(&sc);
        // the fin rate over each period, at its sub-steps (sub + 1 points)
        let rates = |s: &crate::closed_loop::Sample| -> Vec<f64> {
            let held = plant.with_command(s.u);
            let mut x = nalgebra::Vector3::new(s.x[0], s.x[1], s.x[2]);
            let mut v = vec![held.derivative(&x)[2]];
            for _ in 0..sub {
                x = held.rk4_step(&x, h);
                v.push(held.derivative(&x)[2]);
            }
            v
        };
        let clean = simulate(&sc, &plant, &mut kind.build(&sc).unwrap(), [0.0; 3], &mut NoiseStream::new(1, 0));
        // per segment: sum du², sum of the period's mean dδ'², n, periods at the command limit,
        // sub-steps at the rate limit
        let mut acc = [[0.0_f64; 5]; 3];
        for run in 0..streams {
            let noisy = simulate(&sc, &plant, &mut kind.build(&sc).unwrap(), std, &mut NoiseStream::new(7, run));
            assert_eq!(noisy.samples.len(), clean.samples.len(), "{kind}: the noisy run diverged");
            for (a, b) in noisy.samples.iter().zip(&clean.samples) {
                for (i, (_, [t0, t1])) in segments.iter().enumerate() {
                    if a.t >= *t0 && a.t < *t1 {
                        acc[i][0] += (a.u - b.u).powi(2);
                        let (ra, rb) = (rates(a), rates(b));
                        let d: Vec<f64> = ra.iter().zip(&rb).map(|(x, y)| (x - y).powi(2)).collect();
                        acc[i][1] += (0.5 * (d[0] + d[sub]) + d[1..sub].iter().sum::<f64>()) / sub as f64;
                        acc[i][2] += 1.0;
                        acc[i][3] += f64::from(a.u.abs() >= limit - 1e-9);
                        acc[i][4] += ra.iter().filter(|r| r.abs() >= rate - 1e-6).count() as f64 / (sub + 1) as f64;
                    }
                }
            }
        }
        for (i, (alpha, _)) in segments.iter().enumerate() {
            let a = analyze_loop(&sc, kind, *alpha, &Options { at: BreakPoint::PlantInput, extras: true }).unwrap();
            let p = a.margins.noise.flatten().unwrap();
            let (u, r) = ((acc[i][0] / acc[i][2]).sqrt(), (acc[i][1] / acc[i][2]).sqrt());
            let (eu, er) = (u / p.u_rms_deg - 1.0, r / p.fin_rate_rms_deg_s - 1.0);
            let (clipped, rated) = (acc[i][3] / acc[i][2], acc[i][4] / acc[i][2]);
            eprintln!(
                "{kind} alpha {alpha}: u {u0:.2} deg at the operating point, {:.2} % of periods at the command limit, {:.3} % of sub-steps at the rate limit",
                100.0 * clipped,
                100.0 * rated,
                u0 = a.operating_point.u
            );
            eprintln!(
                "{kind} alpha {alpha}: u RMS {u:.4} / predicted {:.4} ({:+.1} %), fin rate RMS {r:.3} / {:.3} deg/s ({:+.1} %)",
                p.u_rms_deg,
                100.0 * eu,
                p.fin_rate_rms_deg_s,
                100.0 * er
            );
            if clipped > 0.05 {
                // the clip only removes variance
                assert!(eu < 0.0 && er < 0.0, "{kind} alpha {alpha}: {eu} {er}");
                saturated.push(format!("{kind} {alpha}"));
            } else {
                worst = worst.max(eu.abs()).max(er.abs());
            }
            assert!(rated < 1e-3, "{kind} alpha {alpha}: {rated}");
        }
    }
    eprintln!("worst relative difference off the limit {:.1} %", 100.0 * worst);
    assert!(worst < 0.10, "{worst}");
    assert_eq!(saturated, ["iol-eso 15"]);
}
