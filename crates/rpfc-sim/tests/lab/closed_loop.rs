//! Closed-loop checks against the paper's claims and the loop's invariants.

use proptest::prelude::*;
use rpfc_sim::closed_loop::{simulate, RunOutput};
use rpfc_sim::controllers::ControllerKind;
use rpfc_sim::metrics;
use rpfc_sim::output::trace::trace_csv;
use rpfc_sim::plant::{Disturbance, Uncertainty};
use rpfc_sim::scenario::Scenario;
use rpfc_sim::sensor::NoiseStream;

fn offsets(preset: &str, kind: ControllerKind) -> Vec<f64> {
    let sc = Scenario::load(preset).unwrap();
    let run = rpfc_sim::run::traced(&sc, kind, sc.seed).unwrap().0;
    let m = metrics::compute(&sc, kind.name(), sc.seed, &run);
    assert!(!m.diverged, "{preset} {kind} diverged");
    m.offsets.iter().map(|o| o.mean_error.unwrap()).collect()
}

/// The paper's claim 1 (Figs 2-3): under the fig2/fig3 uncertainties PFC + NDO holds each
/// constant command with no steady offset, plain PFC keeps one.
#[test]
fn claim1_pfc_ndo_removes_the_offset_pfc_keeps_it() {
    for preset in ["fig2", "fig3"] {
        for off in offsets(preset, ControllerKind::PfcNdo) {
            assert!(off.abs() < 0.05, "{preset} PFC + NDO offset {off} deg");
        }
        for off in offsets(preset, ControllerKind::Pfc) {
            assert!(off.abs() > 0.5, "{preset} PFC offset {off} deg (expected a clear offset)");
        }
    }
    // and on the nominal plant neither has an offset
    for kind in ControllerKind::ALL {
        for off in offsets("nominal", kind) {
            assert!(off.abs() < 0.05, "nominal {kind} offset {off}");
        }
    }
}

/// SDRE and IOL + ESO fly all six paper presets without divergence; the SDRE solver
/// never needed its fallback there, and SDRE keeps the offset the paper reports.
#[test]
fn baselines_fly_all_presets() {
    for preset in rpfc_sim::scenario::presets::PAPER_FIGURES {
        let sc = Scenario::load(preset).unwrap();
        for kind in [ControllerKind::Sdre, ControllerKind::IolEso] {
            let run = rpfc_sim::run::traced(&sc, kind, sc.seed).unwrap().0;
            let m = metrics::compute(&sc, kind.name(), sc.seed, &run);
            assert!(!m.diverged, "{preset} {kind} diverged at {:?}", m.diverged_at);
            assert_eq!(m.samples, 1000);
            assert_eq!(m.fallbacks, 0, "{preset} {kind} used fallbacks");
            if kind == ControllerKind::Sdre {
                assert!(m.max_abs_offset.unwrap() > 0.5, "{preset}: SDRE offset {:?}", m.max_abs_offset);
            }
        }
    }
    // claim 1 for IOL + ESO: no offset without noise
    for preset in ["fig2", "fig3"] {
        for off in offsets(preset, ControllerKind::IolEso) {
            assert!(off.abs() < 0.1, "{preset} IOL + ESO offset {off}");
        }
    }
}

/// The paper's noise exception: IOL + ESO gets 0.01 deg alpha noise in the noisy
/// presets, the others 0.1 deg; the draws are the same sequence.
#[test]
fn iol_eso_noise_exception() {
    let sc = Scenario::load("fig4").unwrap();
    assert_eq!(ControllerKind::IolEso.noise_std(&sc), [0.01, 1.0, 0.1]);
    assert_eq!(ControllerKind::PfcNdo.noise_std(&sc), [0.1, 1.0, 0.1]);
    let a = rpfc_sim::run::traced(&sc, ControllerKind::IolEso, 1).unwrap().0;
    let b = rpfc_sim::run::traced(&sc, ControllerKind::Pfc, 1).unwrap().0;
    let (na, nb) = (a.samples[0].meas[0] - a.samples[0].x[0], b.samples[0].meas[0] - b.samples[0].x[0]);
    assert!((na * 10.0 - nb).abs() < 1e-12, "same draw, a tenth of the size: {na} {nb}");
}

#[test]
fn same_scenario_and_seed_give_identical_trace() {
    let sc = Scenario::load("fig4").unwrap();
    let a = trace_csv(&rpfc_sim::run::traced(&sc, ControllerKind::PfcNdo, 7).unwrap().0);
    let b = trace_csv(&rpfc_sim::run::traced(&sc, ControllerKind::PfcNdo, 7).unwrap().0);
    assert_eq!(a.as_bytes(), b.as_bytes());
    let c = trace_csv(&rpfc_sim::run::traced(&sc, ControllerKind::PfcNdo, 8).unwrap().0);
    assert_ne!(a, c, "a different seed must change the noise");
    assert!(a.lines().all(|l| !l.contains("NaN") && !l.contains("inf")));
}

/// The NDO in the closed loop, all three channels: nominal plant, constant external
/// disturbance, the paper's 1/3 Hz sine command (steady sinusoidal motion, no servo limit
/// active). The estimate is unbiased and its error is a small fraction of the motion.
#[test]
fn ndo_unbiased_in_closed_loop_sinusoidal_motion() {
    let toml = r#"
        duration = 12.0
        [reference]
        kind = "sine"
        amplitude = 5.0
        frequency = 0.3333333333333333
        [disturbance]
        d1 = 0.5
        d2 = 50.0
        d3 = 1.0
    "#;
    let sc = Scenario::from_toml(toml, "test", "sine").unwrap();
    let run = rpfc_sim::run::traced(&sc, ControllerKind::PfcNdo, 1).unwrap().0;
    let d = [0.5, 50.0, 1.0];
    let tail: Vec<_> = run.samples.iter().filter(|s| s.t >= 6.0).collect(); // two whole periods
    for (ch, &dc) in d.iter().enumerate() {
        let mean: f64 = tail.iter().map(|s| s.d_hat.unwrap()[ch] - dc).sum::<f64>() / tail.len() as f64;
        let worst = tail.iter().map(|s| (s.d_hat.unwrap()[ch] - dc).abs()).fold(0.0, f64::max);
        // scale of the motion in this channel: max |x'| estimated from the trace
        let xdot = tail.windows(2).map(|w| ((w[1].x[ch] - w[0].x[ch]) / sc.control_period).abs()).fold(0.0, f64::max);
        // the true lumped disturbance is exactly d while no servo limit is active
        assert!(tail.iter().all(|s| (s.d[ch] - dc).abs() < 1e-9));
        assert!(mean.abs() < 1e-3 * xdot, "channel {ch}: bias {mean} vs max |x'| {xdot}");
        assert!(worst < 0.01 * xdot, "channel {ch}: worst error {worst} vs max |x'| {xdot}");
    }
}

fn run_with(sc: &Scenario, unc: Uncertainty, dist: Disturbance, kind: ControllerKind) -> RunOutput {
    let plant = rpfc_sim::plant::Plant::new(sc.nominal_airframe(), unc, dist, sc.servo);
    let mut c = kind.build(sc).unwrap();
    simulate(sc, &plant, &mut c, sc.noise.std(), &mut NoiseStream::new(3, 0))
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 24, .. ProptestConfig::default() })]

    /// The servo never leaves its position and rate limits, whatever the plant and command.
    #[test]
    fn servo_never_exceeds_limits(
        f1 in -0.5..0.5f64, b1 in -0.5..0.5f64, f2 in -0.5..0.5f64, b2 in -0.5..0.5f64, tau in -0.5..0.5f64,
        d1 in -1.0..1.0f64, d2 in -400.0..400.0f64, d3 in -50.0..50.0f64,
        amp in 0.0..40.0f64, ndo in proptest::bool::ANY,
    ) {
        let toml = format!("duration = 2.0\n[reference]\nkind = \"step\"\nfinal = {amp}\ntime = 0.2\n[noise]\nalpha = 0.1\nq = 1.0\ndelta = 0.1\n");
        let sc = Scenario::from_toml(&toml, "prop", "prop").unwrap();
        let kind = if ndo { ControllerKind::PfcNdo } else { ControllerKind::Pfc };
        let run = run_with(&sc, Uncertainty { f1, b1, f2, b2, tau }, Disturbance { d1, d2, d3 }, kind);
        for w in run.samples.windows(2) {
            prop_assert!(w[1].x[2].abs() <= 20.0);
            prop_assert!((w[1].x[2] - w[0].x[2]).abs() <= 250.0 * sc.control_period * (1.0 + 1e-12));
            prop_assert!(w[1].u.abs() <= 20.0);
        }
    }
}
