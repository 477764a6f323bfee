//! Tests of the nonlinear checks: the perturbations themselves, and the checks against
//! the linear margins at the plant input and at each measurement.

use super::super::statespace::Eval;
use super::super::trim::advance;
use super::*;
use crate::controllers::ControllerKind;
use rpfc_core::{Controller, Measurement};

/// The `[loop]` perturbation in the closed loop is `input_gain * u(t - input_delay)`:
/// the same as flying the plant by hand with the delayed, scaled commands.
#[test]
fn plant_input_gain_and_delay() {
    let sc0 = Scenario::load("fig2").unwrap();
    let plant = sc0.plant();
    let h = sc0.integration_step;
    for (gain, delay_steps) in [(1.7, 0usize), (1.0, 7), (0.6, 23)] {
        let mut sc = sc0.clone();
        sc.duration = 0.5;
        sc.loop_settings = LoopSettings { input_gain: gain, input_delay: delay_steps as f64 * h };
        let mut c = ControllerKind::PfcNdo.build(&sc).unwrap();
        let out = crate::closed_loop::simulate(&sc, &plant, &mut c, [0.0; 3], &mut NoiseStream::new(1, 0));
        // by hand
        let mut c = ControllerKind::PfcNdo.build(&sc).unwrap();
        let mut x = rpfc_core::Vector3::zeros();
        let mut commands: Vec<f64> = vec![];
        let sub = sc.substeps();
        for (k, s) in out.samples.iter().enumerate() {
            assert_eq!(s.x, [x[0], x[1], x[2]], "gain {gain} delay {delay_steps}: step {k}");
            let u = c.update(s.t, &Measurement::from_vector(&x), &sc.reference);
            commands.push(u);
            for j in 0..sub {
                let n = (k * sub + j) as i64 - delay_steps as i64;
                let w = if n < 0 { 0.0 } else { commands[n as usize / sub] };
                x = advance(&plant, &x, gain * w, 1, h);
            }
        }
    }
}

/// `--verify` agrees with the linear margins for all four controllers on fig2 at
/// alpha = 0: stable at 0.8x of each margin, unstable at 1.25x.
#[test]
fn nonlinear_loop_agrees_with_the_margins_on_fig2() {
    let sc = Scenario::load("fig2").unwrap();
    for kind in ControllerKind::ALL {
        let a = super::super::analyze(&sc, kind, 0.0).unwrap();
        let v = verify(&sc, &a).unwrap();
        let kinds: Vec<&str> = v.iter().map(|r| r.perturbation.as_str()).collect();
        assert!(kinds.contains(&"gain-upper") && kinds.contains(&"delay"), "{kind}: {kinds:?}");
        for r in &v {
            assert_eq!(r.stable, r.predicted_stable, "{kind}: {r:?}");
        }
    }
}

/// The analysis of `kind` on fig2 at `alpha` with the loop broken at `at`.
fn at_break(kind: ControllerKind, alpha: f64, at: BreakPoint) -> (Scenario, Analysis) {
    let sc = Scenario::load("fig2").unwrap();
    let a = super::super::analyze_loop(&sc, kind, alpha, &super::super::Options { at, extras: false }).unwrap();
    (sc, a)
}

/// Without a perturbation, the checks' run is the plain closed loop from the operating
/// point, sample for sample (nothing of the perturbation hook acts): at the plant input
/// and at every measurement.
#[test]
fn an_unperturbed_run_is_the_plain_closed_loop() {
    for at in [BreakPoint::PlantInput, BreakPoint::Sensor(0), BreakPoint::Sensor(1), BreakPoint::Sensor(2)] {
        let (sc, a) = at_break(ControllerKind::PfcNdo, 5.0, at);
        assert_eq!(perturbed_scenario(&sc, &Perturbation::none(at)), sc, "{at:?}");
        let mut got: Vec<Sample> = vec![];
        let end = run_perturbed(&sc, &sc.plant(), &a, &Perturbation::none(at), 3.0, &mut got);
        // by hand: the scenario with the pulse, the controller's snapshot, simulate_from
        let op = &a.operating_point;
        let mut plain = sc.clone();
        plain.duration = 3.0;
        plain.reference = ReferenceSignal::Table {
            points: vec![[0.0, op.alpha_c + 1.0], [1.0, op.alpha_c]],
            interpolation: Interpolation::Hold,
        };
        let mut c = op.controller.clone();
        let snapshot = c.export_state().unwrap();
        c.import_state(snapshot.as_slice()).unwrap();
        let mut want: Vec<Sample> = vec![];
        let start = Start { x: op.x, u_before: op.u };
        simulate_from(&plain, &sc.plant(), &mut c, &start, [0.0; 3], &mut NoiseStream::new(0, 0), &mut want);
        assert_eq!(end.termination, Termination::Completed);
        assert_eq!(got.len(), 300);
        assert_eq!(got, want, "{at:?}");
    }
}

/// A controller that remembers what it received.
#[derive(Default)]
struct Seen(Vec<Measurement>);

impl Controller for Seen {
    fn update(&mut self, _: f64, meas: &Measurement, _: &dyn Reference) -> f64 {
        self.0.push(*meas);
        0.0
    }
    fn reset(&mut self) {}
    fn telemetry(&self) -> Telemetry {
        Telemetry::default()
    }
}

/// The gain acts on one channel's deviation from the operating point, `y_op + k (y -
/// y_op)`, the other channels untouched, a lost sample (NaN) still lost.
#[test]
fn the_measurement_gain_acts_on_the_deviation() {
    let reference = |_: f64| 0.0;
    let mut seen = Seen::default();
    for (channel, meas, want) in [
        (1, [1.0, 5.0, -2.0], [1.0, 3.0 + 2.5 * 2.0, -2.0]),
        (0, [1.0, 5.0, -2.0], [3.0 + 2.5 * -2.0, 5.0, -2.0]),
        (2, [1.0, 5.0, -2.0], [1.0, 5.0, 3.0 + 2.5 * -5.0]),
    ] {
        let mut g = MeasurementGain { controller: &mut seen, channel, gain: 2.5, about: 3.0 };
        g.update(0.0, &Measurement { alpha: meas[0], q: meas[1], delta: meas[2] }, &reference);
        let m = *seen.0.last().unwrap();
        assert_eq!([m.alpha, m.q, m.delta], want, "channel {channel}");
    }
    let mut g = MeasurementGain { controller: &mut seen, channel: 1, gain: 0.5, about: 3.0 };
    g.update(0.0, &Measurement { alpha: 1.0, q: f64::NAN, delta: 2.0 }, &reference);
    assert!(seen.0.last().unwrap().q.is_nan());
}

/// A gain on the alpha measurement about the operating point keeps the trim: the loop
/// holding alpha = 5 deg with twice the deviation measured returns to 5 deg after the
/// pulse (a gain of 2 on the whole measurement would settle it at 2.5 deg).
#[test]
fn a_measurement_gain_keeps_the_operating_point() {
    let at = BreakPoint::Sensor(0);
    let (sc, a) = at_break(ControllerKind::PfcNdo, 5.0, at);
    let mut got: Vec<Sample> = vec![];
    run_perturbed(&sc, &sc.plant(), &a, &Perturbation { gain: 2.0, ..Perturbation::none(at) }, RUN_TIME, &mut got);
    let last = got.last().unwrap();
    assert_eq!(got.len(), 1000);
    assert!((last.x[0] - 5.0).abs() < 1e-3, "alpha at the end {}", last.x[0]);
    // the same gain on the whole measurement: another operating point, alpha = 2.5 deg
    let op = &a.operating_point;
    let mut whole = sc.clone();
    whole.duration = RUN_TIME;
    whole.reference = ReferenceSignal::Table { points: vec![[0.0, op.alpha_c]], interpolation: Interpolation::Hold };
    let mut c = op.controller.clone();
    let mut g = MeasurementGain { controller: &mut c, channel: 0, gain: 2.0, about: 0.0 };
    let mut s: Vec<Sample> = vec![];
    let start = Start { x: op.x, u_before: op.u };
    simulate_from(&whole, &sc.plant(), &mut g, &start, [0.0; 3], &mut NoiseStream::new(0, 0), &mut s);
    let last = s.last().unwrap();
    assert!((last.x[0] - 2.5).abs() < 1e-2, "alpha at the end {}", last.x[0]);
}

/// The delay at a measurement adds to the channel's own (`delay` whole periods and
/// `delay_time`), as `delay_time` with `delay = 0`, at the scenario's own integration
/// step; flown, the controller's sample at `t_k` is the truth at `t_k - total`.
#[test]
fn a_sensor_delay_adds_to_the_channels_own() {
    let mut sc = Scenario::load("fig2").unwrap();
    sc.sensor.q = Some(crate::hardware::settings::SensorChannel { delay: 1, ..Default::default() });
    let p = Perturbation { delay: 0.0023, ..Perturbation::none(BreakPoint::Sensor(1)) };
    let got = perturbed_scenario(&sc, &p);
    let q = got.sensor.q.as_ref().unwrap();
    assert_eq!(q.delay, 0);
    assert!((q.delay_time - 0.0123).abs() < 1e-15, "{}", q.delay_time);
    assert_eq!(got.integration_step, sc.integration_step);
    assert_eq!(got.loop_settings, sc.loop_settings);
    assert_eq!((got.sensor.alpha.clone(), got.sensor.delta.clone()), (None, None));
    // flown: two whole periods on delta, the sample k is the truth of k - 2
    let (sc, a) = at_break(ControllerKind::Sdre, 5.0, BreakPoint::Sensor(2));
    let mut s: Vec<Sample> = vec![];
    let p = Perturbation { delay: 0.02, ..Perturbation::none(BreakPoint::Sensor(2)) };
    run_perturbed(&sc, &sc.plant(), &a, &p, 2.0, &mut s);
    for k in 2..s.len() {
        assert_eq!(s[k].meas[2], s[k - 2].x[2], "k = {k}");
        assert_eq!(s[k].meas[..2], s[k].x[..2], "k = {k}");
    }
}

/// `sensors` (every measurement at once) is refused, naming the break points accepted.
#[test]
fn the_multi_loop_break_is_refused() {
    let err = check_break(BreakPoint::Sensors).unwrap_err().to_string();
    assert!(err.contains("--loop = sensors") && err.contains("alpha-sensor|q-sensor|delta-sensor"), "{err}");
    for at in [BreakPoint::PlantInput, BreakPoint::Sensor(0), BreakPoint::Sensor(1), BreakPoint::Sensor(2)] {
        check_break(at).unwrap();
    }
    assert_eq!(perturbed_keys(BreakPoint::PlantInput), "[loop] input_delay, input_gain");
    assert_eq!(perturbed_keys(BreakPoint::Sensor(1)), "[sensor.q] delay_time + d, gain about the operating point");
}

/// At the q and delta measurements of fig2 at alpha = 5, for PFC, PFC + NDO and SDRE:
/// the nonlinear loop stable at 0.8x of every linear margin and unstable at 1.25x, and
/// its bisected margins beside the linear ones. Tolerances: the bisection's resolution
/// (0.1 ms, 0.1 dB) plus its documented bias (a loop that does not halve its oscillation
/// between `[1, 3)` s and `[15, 20)` s of the 20 s run counts as unstable, so near the
/// margin the nonlinear value errs small): 1 % of a delay margin, 3 % of a gain margin in
/// dB (SDRE's lower margin at q, -27.1 dB, a gain of 0.044 with a slowly decaying mode,
/// is the largest gap measured, 0.66 dB).
#[test]
fn nonlinear_loop_agrees_with_the_margins_at_the_sensors() {
    for kind in [ControllerKind::PfcNdo, ControllerKind::Pfc, ControllerKind::Sdre] {
        for at in [BreakPoint::Sensor(1), BreakPoint::Sensor(2)] {
            let (sc, a) = at_break(kind, 5.0, at);
            let v = verify(&sc, &a).unwrap();
            let kinds: Vec<&str> = v.iter().map(|r| r.perturbation.as_str()).collect();
            assert!(kinds.contains(&"gain-upper") && kinds.contains(&"delay"), "{kind} {at:?}: {kinds:?}");
            for r in &v {
                assert_eq!(r.stable, r.predicted_stable, "{kind} {at:?}: {r:?}");
            }
            let n = bisect(&sc, &sc.plant(), &a).unwrap().unwrap();
            assert_eq!(n.perturbation, perturbed_keys(at));
            let m = &a.margins;
            for (what, b, linear, tol) in [
                ("delay", n.delay_s, m.delay_margin.s, (RESOLUTION.0, 0.01)),
                ("upper gain", n.gain_upper_db, m.gain_margin.upper_db, (RESOLUTION.1, 0.03)),
                ("lower gain", n.gain_lower_db, m.gain_margin.lower_db, (RESOLUTION.1, 0.03)),
            ] {
                let tol = |l: f64| tol.0 + tol.1 * l.abs();
                assert_eq!(b.linear, linear);
                let Some(lin) = linear else { continue };
                let nl = b.nonlinear.unwrap_or_else(|| panic!("{kind} {at:?} {what}: {b:?}"));
                assert!((nl - lin).abs() <= tol(lin), "{kind} {at:?} {what}: nonlinear {nl} vs linear {lin}");
                assert!(b.resolution <= if what == "delay" { RESOLUTION.0 } else { RESOLUTION.1 } * (1.0 + 1e-9));
            }
        }
    }
}

/// Why the alpha measurement of PFC (and SDRE) fails the nonlinear check inside its
/// linear gain margin: not the linearization. (1) The loop broken at the alpha
/// measurement equals the nonlinear loop's response to a 1e-4 deg sine injected there,
/// within 0.1 % and 0.1 deg, up to 0.999 x the Nyquist frequency (the hardware test
/// checks 1.3-63 rad/s; PFC's upper margin is at 0 rad/s, SDRE's at 36 rad/s). (2) The
/// nonlinear loop's failure depends on the signal's size, as a linearization error
/// would not: PFC with a 30 dB gain on alpha's deviation (a DC loop gain of 0.46, the
/// linear margin is 36.86 dB) recovers from a 0.001 deg pulse and diverges after a
/// 0.01 deg one. The gain amplifies the deviation the controller's nonlinear model is
/// evaluated at, so its curvature acts k^2 times stronger and the operating point's
/// basin shrinks as the gain grows.
#[test]
fn the_alpha_measurement_linearization_holds_and_its_failure_is_nonlinear() {
    let inj = super::super::empirical::Injection { amplitude: 1e-4, warmup: 1500, window: 2000 };
    for kind in [ControllerKind::Pfc, ControllerKind::Sdre] {
        let (sc, a) = at_break(kind, 5.0, BreakPoint::Sensor(0));
        let lin = a.linear.as_ref().unwrap();
        let e = super::super::BreakEval::new(a.model.as_ref().unwrap().asm.factors(), 0, &lin.ss);
        for cycles in [200usize, 600, 900, 999] {
            let w = inj.frequency(cycles, sc.control_period);
            let l = e.at(w, &mut Vec::new()).unwrap();
            let emp = super::super::empirical::measure_at(
                &sc,
                &sc.plant(),
                &a.operating_point,
                BreakPoint::Sensor(0),
                cycles,
                &inj,
            );
            let r = emp / l;
            assert!(
                (r.norm() - 1.0).abs() < 1e-3 && r.arg().to_degrees().abs() < 0.1,
                "{kind} at {w:.1} rad/s: linear {l}, nonlinear {emp}"
            );
        }
    }
    let (sc, a) = at_break(ControllerKind::Pfc, 5.0, BreakPoint::Sensor(0));
    let op = &a.operating_point;
    let deviation_after = |pulse: f64| {
        let mut s = sc.clone();
        s.duration = 20.0;
        s.reference = ReferenceSignal::Table {
            points: vec![[0.0, op.alpha_c + pulse], [1.0, op.alpha_c]],
            interpolation: Interpolation::Hold,
        };
        let mut c = op.controller.clone();
        if let Some(st) = c.export_state() {
            c.import_state(st.as_slice()).unwrap();
        }
        let mut g = MeasurementGain { controller: &mut c, channel: 0, gain: 10f64.powf(1.5), about: op.meas[0] };
        let mut rec: Vec<Sample> = vec![];
        let start = Start { x: op.x, u_before: op.u };
        let end = simulate_from(&s, &sc.plant(), &mut g, &start, [0.0; 3], &mut NoiseStream::new(0, 0), &mut rec);
        let late = rec.iter().filter(|r| r.t >= 15.0).map(|r| (r.x[0] - op.x[0]).abs()).fold(0.0, f64::max);
        (matches!(end.termination, Termination::Completed), late)
    };
    let (small_done, small_late) = deviation_after(0.001);
    assert!(small_done && small_late < 1e-6, "0.001 deg: {small_done} {small_late}");
    let (large_done, _) = deviation_after(0.01);
    assert!(!large_done, "0.01 deg at 30 dB diverges");
}
