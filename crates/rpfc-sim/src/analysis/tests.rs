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
