//! Flight condition and gain scheduling: `[flight]` against Table 1 and the standard
//! atmosphere, scheduled controllers against unscheduled ones, a profile's truth plant
//! against the atmosphere, the climb preset.

use rpfc_sim::closed_loop::{self, simulate, simulate_from, Sample, Start};
use rpfc_sim::controllers::ControllerKind;
use rpfc_sim::metrics;
use rpfc_sim::rpfc_core::atmosphere::standard;
use rpfc_sim::rpfc_core::schedule::AirData;
use rpfc_sim::rpfc_core::{Airframe, AirframeParams, Controller, Measurement, Reference, Telemetry, Vector3};
use rpfc_sim::scenario::Scenario;
use rpfc_sim::sensor::NoiseStream;

fn load(text: &str) -> Scenario {
    Scenario::from_toml(text, "test.toml", "test").unwrap()
}

/// Table 1's rho (0.654 kg/m^3) minus the standard atmosphere's at 6096 m (0.6531): the
/// tolerance of every comparison with Table 1, relative.
const TABLE1_REL: f64 = (0.654 - 0.6531) / 0.654;

#[test]
fn mach3_at_6096m_matches_table1_within_its_rounding_of_rho() {
    let sc = load("[flight]\nmach = 3.0\naltitude = 6096.0");
    let (t1, p) = (AirframeParams::default(), sc.airframe);
    assert_eq!(p.mach, 3.0);
    assert!((p.v / t1.v - 1.0).abs() <= TABLE1_REL, "V = {} vs Table 1 {}", p.v, t1.v);
    assert!((p.rho / t1.rho - 1.0).abs() <= TABLE1_REL * 1.001, "rho = {} vs {}", p.rho, t1.rho);
    // and the derived coefficients of eq (2) (PAPER-NOTES: K1 0.16454, K2 636.34, b2 -131.09)
    let (af, paper) = (Airframe::new(p), Airframe::default());
    for (what, a, b) in [("K1", af.k1(), paper.k1()), ("K2", af.k2(), paper.k2()), ("b2", af.b2(), paper.b2())] {
        assert!((a / b - 1.0).abs() <= TABLE1_REL, "{what}: {a} vs Table 1's {b}");
    }
    // the values themselves: the 1976 standard at 6096 m
    let air = standard(6096.0).unwrap();
    assert_eq!((p.v, p.rho), (3.0 * air.speed_of_sound, air.density));
    assert!((p.rho - 0.65312).abs() < 1e-5 && (p.v - 948.17).abs() < 0.01, "{} {}", p.rho, p.v);
}

/// A controller whose `schedule` is ignored: the unscheduled reference.
struct Unscheduled<C>(C);

impl<C: Controller> Controller for Unscheduled<C> {
    fn update(&mut self, t: f64, meas: &Measurement, reference: &dyn Reference) -> f64 {
        self.0.update(t, meas, reference)
    }
    fn reset(&mut self) {
        self.0.reset()
    }
    fn telemetry(&self) -> Telemetry {
        self.0.telemetry()
    }
}

fn same_bits(a: &[Sample], b: &[Sample]) -> bool {
    let bits = |s: &Sample| {
        let mut v = vec![s.t, s.alpha_ref, s.u];
        v.extend(s.x.iter().chain(&s.meas).chain(&s.d).chain(s.d_hat.iter().flatten()));
        v.into_iter().map(f64::to_bits).collect::<Vec<_>>()
    };
    a.len() == b.len() && a.iter().zip(b).all(|(x, y)| bits(x) == bits(y))
}

/// At the condition they were designed for (exact air data, a constant condition, a
/// rise-time table), the scheduled controllers fly bit for bit as the unscheduled ones.
#[test]
fn scheduled_controllers_equal_unscheduled_ones_at_the_design_condition() {
    let sc = load(
        "duration = 4.0\n[noise]\nalpha = 0.1\nq = 1.0\ndelta = 0.1\n[uncertainty]\nf2 = 0.3\nb2 = -0.2\n\
         [pfc]\nrise_time = [[2.0, 0.25], [3.0, 0.2], [3.5, 0.1]]\n[flight]\nmach = 2.5\naltitude = 9000.0",
    );
    assert!((sc.pfc_params().rise_time - 0.225).abs() < 1e-15);
    for kind in ControllerKind::ALL {
        let scheduled = rpfc_sim::run::traced(&sc, kind, 3).unwrap().0;
        let mut plain = Unscheduled(kind.build(&sc).unwrap());
        let mut noise = NoiseStream::new(3, 0);
        let unscheduled = simulate(&sc, &sc.plant(), &mut plain, kind.noise_std(&sc), &mut noise);
        assert_eq!(scheduled.samples.len(), sc.steps());
        assert!(same_bits(&scheduled.samples, &unscheduled.samples), "{kind}");
    }
}

/// Told another condition, each controller's model follows: it equals a controller built
/// for that condition (the next commands bit for bit, for the observers' memory-free
/// controllers, and the models themselves for all).
#[test]
fn a_scheduled_controller_is_the_controller_built_for_the_told_condition() {
    let base = load("[flight]\nmach = 3.0\naltitude = 6096.0");
    let there = base.with_flight_condition(2.0, 14_000.0).unwrap();
    let air = AirData { mach: 2.0, altitude: 14_000.0 };
    let r = |_t: f64| 5.0;
    let x = Measurement { alpha: 2.0, q: -1.0, delta: 0.5 };
    for kind in [ControllerKind::Pfc, ControllerKind::Sdre] {
        let mut moved = kind.build(&base).unwrap();
        moved.schedule(&air);
        let mut built = kind.build(&there).unwrap();
        assert_eq!(moved.update(0.0, &x, &r).to_bits(), built.update(0.0, &x, &r).to_bits(), "{kind}");
    }
    let mut moved = ControllerKind::IolEso.build(&base).unwrap();
    moved.schedule(&air);
    let rpfc_sim::controllers::AnyController::IolEso(c) = moved else { unreachable!() };
    let af = Airframe::new(there.airframe);
    assert_eq!(c.b0().to_bits(), (af.b2() / af.tau()).to_bits());
    assert_eq!(c.airframe(), &af);
}

/// A profile moves the truth plant: one control period of the run equals one period of
/// RK4 on a plant built independently at the atmosphere's V and rho of that instant.
#[test]
fn a_profile_runs_the_truth_plant_at_the_profiles_condition() {
    let sc = load(
        "duration = 10.0\n[reference]\nkind = \"constant\"\nvalue = 0.0\n\
         [flight]\nprofile = [[0.0, 3.0, 6000.0], [4.0, 2.5, 10000.0], [10.0, 2.0, 15000.0]]",
    );
    struct Zero;
    impl Controller for Zero {
        fn update(&mut self, _: f64, _: &Measurement, _: &dyn Reference) -> f64 {
            0.0
        }
        fn reset(&mut self) {}
        fn telemetry(&self) -> Telemetry {
            Telemetry::default()
        }
    }
    let start = Start { x: Vector3::new(0.5, 0.0, 0.0), u_before: 0.0 };
    let mut samples: Vec<Sample> = Vec::new();
    simulate_from(&sc, &sc.plant(), &mut Zero, &start, [0.0; 3], &mut NoiseStream::new(1, 0), &mut samples);
    for (t, mach, alt) in [(0.0, 3.0, 6000.0), (2.0, 2.75, 8000.0), (4.0, 2.5, 10_000.0), (7.0, 2.25, 12_500.0)] {
        let k = (t / sc.control_period).round() as usize;
        let (s, next) = (&samples[k], &samples[k + 1]);
        let air = standard(alt).unwrap();
        let (v, rho) = (mach * air.speed_of_sound, air.density);
        let params = AirframeParams { mach, v, rho, ..AirframeParams::default() };
        let q_dyn = 0.5 * rho * v * v;
        assert!((params.dynamic_pressure() / q_dyn - 1.0).abs() < 1e-12);
        let plant = rpfc_sim::plant::Plant::new(
            Airframe::new(params),
            Default::default(),
            Default::default(),
            Default::default(),
        );
        let mut x = Vector3::new(s.x[0], s.x[1], s.x[2]);
        for _ in 0..sc.substeps() {
            x = plant.rk4_step(&x, 0.0, sc.integration_step);
        }
        let want = [x[0], x[1], x[2]];
        for i in 0..3 {
            assert!((next.x[i] - want[i]).abs() <= 1e-9 * (1.0 + want[i].abs()), "t = {t}: {:?} vs {want:?}", next.x);
        }
    }
    // and the profile really changes the airframe: the open-loop motion differs from the
    // same run at the fixed initial condition
    let fixed =
        load("duration = 10.0\n[reference]\nkind = \"constant\"\nvalue = 0.0\n[flight]\nmach = 3.0\naltitude = 6000.0");
    let mut other: Vec<Sample> = Vec::new();
    simulate_from(&fixed, &fixed.plant(), &mut Zero, &start, [0.0; 3], &mut NoiseStream::new(1, 0), &mut other);
    assert_eq!(samples[1].x, other[1].x);
    let k = 300;
    assert!((samples[k].x[0] - other[k].x[0]).abs() > 1e-6 * (1.0 + other[k].x[0].abs()));
}

/// The controllers are told the measured condition: truth + bias + noise from the
/// air-data stream, which never moves the state-noise stream.
#[test]
fn air_data_are_the_truth_plus_bias_and_own_noise() {
    struct Told(Vec<AirData>);
    impl Controller for Told {
        fn update(&mut self, _: f64, _: &Measurement, _: &dyn Reference) -> f64 {
            0.0
        }
        fn reset(&mut self) {}
        fn telemetry(&self) -> Telemetry {
            Telemetry::default()
        }
        fn schedule(&mut self, air: &AirData) {
            self.0.push(*air);
        }
    }
    let text = "duration = 2.0\n[noise]\nalpha = 0.1\n[flight]\nprofile = [[0.0, 3.0, 6000.0], [2.0, 2.0, 8000.0]]";
    let exact = load(text);
    let noisy = load(&format!(
        "{text}\n[sensor.mach]\nbias = 0.05\nnoise = 0.01\n[sensor.altitude]\nbias = -30.0\nnoise = 10.0"
    ));
    let fly = |sc: &Scenario| {
        let mut c = Told(Vec::new());
        let out = simulate(sc, &sc.plant(), &mut c, [0.1, 0.0, 0.0], &mut NoiseStream::new(4, 2));
        (c.0, out.samples)
    };
    let ((told, s1), (told_noisy, s2)) = (fly(&exact), fly(&noisy));
    assert_eq!(told.len(), exact.steps());
    for (k, a) in told.iter().enumerate() {
        let t = k as f64 * 0.01;
        let (m, h) = (3.0 - 0.5 * t, 6000.0 + 1000.0 * t);
        assert!((a.mach - m).abs() < 1e-12 && (a.altitude - h).abs() < 1e-9, "{k}: {a:?}");
    }
    // the state measurements are the same draws with or without air-data noise
    assert!(s1.iter().zip(&s2).all(|(a, b)| a.meas[0].to_bits() == b.meas[0].to_bits()));
    let dm: Vec<f64> = told_noisy.iter().zip(&told).map(|(n, e)| n.mach - e.mach - 0.05).collect();
    let dh: Vec<f64> = told_noisy.iter().zip(&told).map(|(n, e)| n.altitude - e.altitude + 30.0).collect();
    let stats = |v: &[f64]| {
        let mean = v.iter().sum::<f64>() / v.len() as f64;
        (mean, (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / v.len() as f64).sqrt())
    };
    let ((mm, sm), (mh, sh)) = (stats(&dm), stats(&dh));
    // 200 samples: the mean within 4 standard errors, the std within 25 %
    assert!(mm.abs() < 4.0 * 0.01 / 200f64.sqrt() && (sm / 0.01 - 1.0).abs() < 0.25, "Mach noise {mm} {sm}");
    assert!(mh.abs() < 4.0 * 10.0 / 200f64.sqrt() && (sh / 10.0 - 1.0).abs() < 0.25, "altitude noise {mh} {sh}");
}

/// The climb preset flies with all four controllers: no divergence, the steps tracked.
#[test]
fn the_climb_preset_flies_with_every_controller() {
    let sc = Scenario::load("climb").unwrap();
    assert!(sc.flight.as_ref().is_some_and(|f| f.is_profile()));
    for kind in ControllerKind::ALL {
        let run = rpfc_sim::run::traced(&sc, kind, sc.seed).unwrap().0;
        let m = metrics::compute(&sc, kind.name(), sc.seed, &run);
        assert!(!m.diverged, "{kind} diverged");
        assert!(m.max_abs_offset.is_some_and(|o| o < 1.0), "{kind}: max offset {:?}", m.max_abs_offset);
    }
}

/// With `[flight]`, the stored file does not write the derived `v`, `rho`, `mach` and
/// reads back to the same scenario; without it, `[airframe]` is written in full.
#[test]
fn flight_scenarios_round_trip() {
    let sc = Scenario::load("climb").unwrap();
    let text = sc.to_toml();
    assert!(text.contains("[flight]") && !text.contains("\nv = ") && !text.contains("\nrho = "), "{text}");
    let back = Scenario::from_toml(&text, "back.toml", "climb").unwrap();
    assert_eq!(back.file, sc.file);
    assert_eq!(back.airframe, sc.airframe);
    let plain = Scenario::load("fig4").unwrap().to_toml();
    assert!(plain.contains("\nv = 947.6") && plain.contains("\nrho = 0.654") && !plain.contains("[flight]"));
    // a rise-time table is written as a table and read back
    let tab = load("[pfc]\nrise_time = [[2.0, 0.25], [3.0, 0.2]]\n[flight]\nmach = 2.4\naltitude = 9000.0");
    let text = tab.to_toml();
    assert!(text.contains("rise_time = [[2.0, 0.25], [3.0, 0.2]]"), "{text}");
    assert_eq!(Scenario::from_toml(&text, "back.toml", "t").unwrap().file, tab.file);
    assert!((tab.pfc_params().rise_time - 0.23).abs() < 1e-15);
    // with_flight_condition replaces the profile by the constant condition
    let at = sc.with_flight_condition(2.5, 9000.0).unwrap();
    assert!(at.flight.as_ref().is_some_and(|f| !f.is_profile()));
    assert_eq!(at.airframe, AirframeParams::default().at_condition(2.5, 9000.0).unwrap());
    let e = Scenario::load("fig4").unwrap().with_flight_condition(0.0, 9000.0).unwrap_err().to_string();
    assert!(e.contains("flight.mach = 0"), "{e}");
}

/// Scheduling matters on the climb: without noise, the controllers told the condition
/// hold every step of the climb with a small offset; frozen at the design condition
/// (Mach 3 / 6 km) PFC and SDRE, which have no integral action, drift by degrees as the
/// dynamic pressure falls ninefold; PFC + NDO absorbs the model error into its
/// disturbance estimate either way (the paper's robustness claim).
#[test]
fn scheduling_removes_the_offset_an_unscheduled_controller_builds_up_on_the_climb() {
    let text = presets_climb_without_noise();
    let sc = load(&text);
    for kind in ControllerKind::ALL {
        let scheduled = rpfc_sim::run::traced(&sc, kind, 1).unwrap().0;
        let mut c = Unscheduled(kind.build(&sc).unwrap());
        let frozen = simulate(&sc, &sc.plant(), &mut c, [0.0; 3], &mut NoiseStream::new(1, 0));
        let off = |run: &closed_loop::RunOutput| {
            let m = metrics::compute(&sc, kind.name(), 1, run);
            assert!(!m.diverged, "{kind}");
            m.max_abs_offset.unwrap()
        };
        let (on, off_) = (off(&scheduled), off(&frozen));
        assert!(on < 0.15, "{kind} scheduled: offset {on}");
        match kind {
            ControllerKind::PfcNdo => assert!(off_ < 0.15, "{kind} unscheduled: offset {off_}"),
            _ => assert!(off_ > 0.25 && off_ > 2.0 * on, "{kind} unscheduled: offset {off_} vs {on}"),
        }
    }
}

/// The climb preset without any noise (state or air data).
fn presets_climb_without_noise() -> String {
    let text = rpfc_sim::scenario::presets::get("climb").unwrap();
    let mut out = String::new();
    let mut table = "";
    for line in text.lines() {
        let t = line.trim();
        if t.starts_with('[') {
            table = if t.starts_with("[noise]") || t.starts_with("[sensor") { "skip" } else { "" };
        }
        if table != "skip" {
            out.push_str(line);
            out.push('\n');
        }
    }
    out
}
