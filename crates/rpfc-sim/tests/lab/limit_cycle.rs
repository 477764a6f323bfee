//! Limit-cycle detection (`rpfc_sim::metrics::limit_cycle`) on the runs it must flag and
//! on those it must not: the pure second-order servo (15 times faster than the design
//! model's lag: linearly unstable, rate-limited limit cycles), SDRE in fig6, the paper's
//! PFC + NDO runs of fig2 to fig7, and the noise alone against the thresholds.

use rpfc_sim::closed_loop::{simulate, simulate_into, Sample};
use rpfc_sim::controllers::ControllerKind;
use rpfc_sim::metrics::limit_cycle::{self, Detector, LimitCycle, Signal, THRESHOLD_E, THRESHOLD_FIN};
use rpfc_sim::metrics::{self, Metrics, Online};
use rpfc_sim::scenario::Scenario;
use rpfc_sim::sensor::NoiseStream;

fn metrics_of(sc: &Scenario, kind: ControllerKind, seed: u64) -> Metrics {
    let mut c = kind.build(sc).unwrap();
    let mut online = Online::new(sc);
    let mut noise = NoiseStream::new(seed, sc.noise.stream);
    let end = simulate_into(sc, &sc.plant(), &mut c, kind.noise_std(sc), &mut noise, &mut online);
    online.finish(kind.name(), seed, &end)
}

fn servo_second_order() -> Scenario {
    let text = rpfc_sim::scenario::presets::get("fig2").unwrap().replace(
        "command_limit = 20.0",
        "command_limit = 20.0\nmodel = \"second-order\"\nnatural_frequency = 150.0\ndamping = 0.7",
    );
    Scenario::from_toml(&text, "servo.toml", "servo-2nd-order").unwrap()
}

fn show(label: &str, m: &Metrics) -> String {
    format!(
        "{label} {}: limit_cycle {} signal {:?} f {:?} Hz amplitude {:?} deg from {:?} to {:?} s",
        m.controller,
        m.limit_cycle,
        m.limit_cycle_signal,
        m.limit_cycle_frequency,
        m.limit_cycle_amplitude,
        m.limit_cycle_start,
        m.limit_cycle_end
    )
}

/// The pure second-order servo of 150 rad/s: every controller limit-cycles (the issue's
/// 28-33 Hz, rate-limited).
#[test]
fn second_order_servo_runs_are_flagged() {
    let sc = servo_second_order();
    for kind in ControllerKind::ALL {
        let m = metrics_of(&sc, kind, sc.seed);
        println!("{}", show("servo-2nd-order", &m));
        assert!(m.limit_cycle, "{}", show("servo-2nd-order", &m));
        let f = m.limit_cycle_frequency.unwrap();
        assert!((10.0..=40.0).contains(&f), "{}", show("servo-2nd-order", &m));
        assert!(2.0 * m.limit_cycle_amplitude.unwrap() >= THRESHOLD_FIN, "{}", show("servo-2nd-order", &m));
    }
}

/// SDRE in fig6 oscillates between about 0.5 and 2 s.
#[test]
fn sdre_in_fig6_is_flagged() {
    let sc = Scenario::load("fig6").unwrap();
    let m = metrics_of(&sc, ControllerKind::Sdre, sc.seed);
    println!("{}", show("fig6", &m));
    assert!(m.limit_cycle, "{}", show("fig6", &m));
    let (start, end) = (m.limit_cycle_start.unwrap(), m.limit_cycle_end.unwrap());
    assert!(start <= 1.0 && (1.5..=2.2).contains(&end), "{}", show("fig6", &m));
}

/// None of the paper's PFC + NDO runs (fig2 to fig7, the presets' seeds and 19 more)
/// limit-cycles.
#[test]
fn paper_pfc_ndo_runs_are_clean() {
    for preset in ["fig2", "fig3", "fig4", "fig5", "fig6", "fig7"] {
        let sc = Scenario::load(preset).unwrap();
        for seed in 1..=20 {
            let m = metrics_of(&sc, ControllerKind::PfcNdo, seed);
            assert!(!m.limit_cycle, "{}", show(preset, &m));
        }
    }
}

/// Whether the detector at hysteresis `h`, told the command steps `steps`, flags `values`.
fn flags(ts: f64, forced: &[f64], steps: &[f64], times: &[f64], values: &[f64], h: f64) -> bool {
    let mut d = Detector::new(Signal::Fin, h, ts, forced.to_vec()).with_steps(steps.to_vec());
    for (t, v) in times.iter().zip(values) {
        d.record(*t, *v);
    }
    d.finish().is_some()
}

/// What the sensor noise alone reaches: on the noisy paper runs (fig4 to fig7, seeds 1 to
/// 20) of every controller, the detector at 0.75 times its thresholds flags neither the
/// fin nor the tracking error (except the real 3.2 Hz oscillations of alpha in fig6's
/// saturation: SDRE's, and IOL + ESO's at 2.1 deg).
#[test]
#[ignore = "slow tier: cargo test --workspace -- --include-ignored runs it (CI does)"]
fn noise_alone_never_reaches_the_thresholds() {
    for kind in ControllerKind::ALL {
        for preset in ["fig4", "fig5", "fig6", "fig7"] {
            let sc = Scenario::load(preset).unwrap();
            let forced = limit_cycle::forced_frequencies(&sc);
            let steps = sc.reference.step_times();
            for seed in 1..=20 {
                let mut c = kind.build(&sc).unwrap();
                let run: Vec<Sample> =
                    simulate(&sc, &sc.plant(), &mut c, kind.noise_std(&sc), &mut NoiseStream::new(seed, 0)).samples;
                let t: Vec<f64> = run.iter().map(|s| s.t).collect();
                let fin: Vec<f64> = run.iter().map(|s| s.x[2]).collect();
                let e: Vec<f64> = run.iter().map(|s| s.x[0] - s.alpha_ref).collect();
                let ts = sc.control_period;
                assert!(
                    !flags(ts, &forced, &steps, &t, &fin, 0.75 * THRESHOLD_FIN),
                    "{preset} {kind} seed {seed}: fin"
                );
                if preset != "fig6" || kind == ControllerKind::PfcNdo || kind == ControllerKind::Pfc {
                    assert!(!flags(ts, &forced, &[], &t, &e, 0.75 * THRESHOLD_E), "{preset} {kind} seed {seed}: e");
                }
            }
        }
    }
}

/// A synthetic signal: a sine of 7 Hz with noise flagged with its frequency, amplitude
/// and start; a ring-down, a forced sine and a short burst not.
#[test]
fn synthetic_cases() {
    let ts = 0.01;
    let run = |f: &dyn Fn(f64) -> f64, forced: Vec<f64>| -> Option<LimitCycle> {
        let mut d = Detector::new(Signal::Fin, 1.0, ts, forced);
        for k in 0..1000 {
            let t = k as f64 * ts;
            d.record(t, f(t));
        }
        d.finish()
    };
    let sine = |t: f64| if t >= 2.0 { 3.0 * (2.0 * std::f64::consts::PI * 7.0 * t).sin() } else { 0.0 };
    let lc = run(&sine, vec![]).unwrap();
    assert!((lc.frequency - 7.0).abs() < 0.05, "{lc:?}");
    assert!((lc.amplitude - 3.0).abs() < 0.1, "{lc:?}");
    assert!((lc.start - 2.0).abs() < 0.1 && lc.end > 9.8, "{lc:?}");
    // the same sine forced at 7 Hz (or at 3.5 Hz, its 2nd harmonic) is no limit cycle
    assert!(run(&sine, vec![7.0]).is_none());
    assert!(run(&sine, vec![3.5]).is_none());
    // a ring-down (damping 0.05 at 5 Hz) and four periods only
    let ring = |t: f64| {
        5.0 * (-0.05 * 2.0 * std::f64::consts::PI * 5.0 * t).exp() * (2.0 * std::f64::consts::PI * 5.0 * t).cos()
    };
    assert!(run(&ring, vec![]).is_none());
    let burst = |t: f64| if t < 0.8 { 3.0 * (2.0 * std::f64::consts::PI * 5.0 * t).sin() } else { 0.0 };
    assert!(run(&burst, vec![]).is_none());
    // the same four periods cut short by a command step at 0.8 s are flagged (two undamped
    // periods up to the step); a step 0.5 s after the burst ended is not
    let cut = |steps: Vec<f64>| -> Option<LimitCycle> {
        let mut d = Detector::new(Signal::Fin, 1.0, ts, vec![]).with_steps(steps);
        for k in 0..1000 {
            let t = k as f64 * ts;
            d.record(t, burst(t));
        }
        d.finish()
    };
    let lc = cut(vec![0.8]).unwrap();
    assert!((lc.frequency - 5.0).abs() < 0.3 && (lc.amplitude - 3.0).abs() < 0.2 && lc.end < 0.8, "{lc:?}");
    assert!(cut(vec![1.3]).is_none());
    // a ring-down cut by a step is not (damping 0.05: its swings decay below 0.8 in two periods)
    let mut d = Detector::new(Signal::Fin, 1.0, ts, vec![]).with_steps(vec![0.7]);
    for k in 0..1000 {
        let t = k as f64 * ts;
        d.record(t, if t < 0.7 { ring(t) } else { 0.0 });
    }
    assert!(d.finish().is_none());
    // a Nyquist chatter (+-1 deg every other sample) and a 0.4 Hz oscillation
    let chatter = |t: f64| if ((t / ts).round() as i64) % 2 == 0 { 1.0 } else { -1.0 };
    let lc = run(&chatter, vec![]).unwrap();
    assert!((lc.frequency - 50.0).abs() < 1e-6, "{lc:?}");
    let slow = |t: f64| 3.0 * (2.0 * std::f64::consts::PI * 0.4 * t).sin();
    assert!(run(&slow, vec![]).is_none());
}

/// `compute` on a recorded run gives the online detector's numbers.
#[test]
fn recorded_and_online_agree() {
    let sc = servo_second_order();
    let (run, _) = rpfc_sim::run::traced(&sc, ControllerKind::PfcNdo, sc.seed).unwrap();
    let m = metrics::compute(&sc, "pfc-ndo", sc.seed, &run);
    assert_eq!(m, metrics_of(&sc, ControllerKind::PfcNdo, sc.seed));
}

/// IOL + ESO at Mach 4 / 0 m (fig2's plant there; its linearized loop at alpha = 0 is
/// unstable, and the trim never settles): held at a constant 0 deg command, the fin
/// limit-cycles at about 1.26 Hz, about 2.5 deg, and the detector flags it on five
/// periods. (Under fig2's own eq 27 command: the next test.)
#[test]
fn mach4_sea_level_iol_eso_limit_cycles_at_a_constant_command() {
    let text = rpfc_sim::scenario::presets::get("fig2")
        .unwrap()
        .replace("kind = \"eq27\"", "kind = \"constant\"\nvalue = 0.0");
    let sc = Scenario::from_toml(&text, "m4.toml", "m4").unwrap().with_flight_condition(4.0, 0.0).unwrap();
    let m = metrics_of(&sc, ControllerKind::IolEso, 1);
    assert!(m.limit_cycle && m.limit_cycle_signal == Some(Signal::Fin), "{}", show("Mach 4 / 0 m", &m));
    let f = m.limit_cycle_frequency.unwrap();
    let a = m.limit_cycle_amplitude.unwrap();
    assert!((1.1..1.4).contains(&f) && (2.0..3.0).contains(&a), "{}", show("Mach 4 / 0 m", &m));
}

/// The same point under fig2's own eq 27 command: the fin oscillates at about 1.26 Hz only
/// while alpha is near 0 (the 4-6 s segment at 0 deg; at 15 and -10 deg the loop is
/// stable), two and a half periods before the 6 s step cuts it short, and the 6-10 s sine
/// forces it irregularly. Five periods never fit; the window cut by the step does.
#[test]
fn mach4_sea_level_iol_eso_limit_cycles_under_eq27() {
    let sc = Scenario::load("fig2").unwrap().with_flight_condition(4.0, 0.0).unwrap();
    let m = metrics_of(&sc, ControllerKind::IolEso, 1);
    println!("{}", show("Mach 4 / 0 m eq 27", &m));
    assert!(m.limit_cycle && m.limit_cycle_signal == Some(Signal::Fin), "{}", show("Mach 4 / 0 m eq 27", &m));
    let (f, a) = (m.limit_cycle_frequency.unwrap(), m.limit_cycle_amplitude.unwrap());
    let (start, end) = (m.limit_cycle_start.unwrap(), m.limit_cycle_end.unwrap());
    assert!((1.1..1.4).contains(&f) && (2.0..3.0).contains(&a), "{}", show("Mach 4 / 0 m eq 27", &m));
    assert!((4.0..4.5).contains(&start) && (5.5..6.5).contains(&end), "{}", show("Mach 4 / 0 m eq 27", &m));
    // the three others at the same point
    for kind in [ControllerKind::Pfc, ControllerKind::PfcNdo, ControllerKind::Sdre] {
        println!("{}", show("Mach 4 / 0 m eq 27", &metrics_of(&sc, kind, 1)));
    }
}
