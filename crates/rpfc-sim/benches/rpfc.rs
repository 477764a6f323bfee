//! `cargo bench -p rpfc-sim`: control steps, observers, discretization, Riccati solves,
//! plant steps, whole closed loops, a campaign's thread scaling, and one operating point of
//! `rpfc margins`.
//!
//! Controller steps are measured on a realistic sequence: the measured states of a
//! `fig4` PFC + NDO run (noise included), replayed in order, one `update` per iteration.

use std::sync::atomic::AtomicUsize;
use std::sync::OnceLock;

use divan::{black_box, Bencher};
use nalgebra::Matrix1;
use rpfc_core::linalg::{solve_care, solve_care_warm, zoh, zoh_van_loan};
use rpfc_core::observer::Ndo;
use rpfc_core::{Controller, Matrix3, Measurement, Vector3};
use rpfc_sim::closed_loop::Sample;
use rpfc_sim::controllers::ControllerKind;
use rpfc_sim::jobs::campaign::sampling::{Distribution, Mode};
use rpfc_sim::jobs::campaign::Campaign;
use rpfc_sim::scenario::Scenario;

fn main() {
    divan::main();
}

fn fig4() -> &'static Scenario {
    static S: OnceLock<Scenario> = OnceLock::new();
    S.get_or_init(|| Scenario::load("fig4").unwrap())
}

/// The recorded fig4 run (PFC + NDO).
fn recorded() -> &'static Vec<Sample> {
    static R: OnceLock<Vec<Sample>> = OnceLock::new();
    R.get_or_init(|| rpfc_sim::run::traced(fig4(), ControllerKind::PfcNdo, 1).unwrap().0.samples)
}

fn step_bench(bencher: Bencher, kind: ControllerKind) {
    let sc = fig4();
    let samples = recorded();
    let mut c = kind.build(sc).unwrap();
    let mut k = 0usize;
    bencher.bench_local(|| {
        let s = &samples[k % samples.len()];
        if k.is_multiple_of(samples.len()) {
            c.reset();
        }
        k += 1;
        let m = Measurement { alpha: s.meas[0], q: s.meas[1], delta: s.meas[2] };
        black_box(c.update(black_box(s.t), &m, &sc.reference))
    });
}

/// One control step of each controller.
#[divan::bench(args = ["pfc", "pfc-ndo", "sdre", "iol-eso"])]
fn control_step(bencher: Bencher, name: &str) {
    step_bench(bencher, name.parse().unwrap());
}

/// One NDO update.
#[divan::bench]
fn ndo_update(bencher: Bencher) {
    let sc = fig4();
    let samples = recorded();
    let mut ndo = Ndo::new(sc.nominal_airframe(), sc.ndo_params()).unwrap();
    let mut k = 0usize;
    bencher.bench_local(|| {
        let s = &samples[k % samples.len()];
        k += 1;
        black_box(ndo.update(&Vector3::from(s.meas), s.u))
    });
}

fn sdc_matrices() -> Vec<Matrix3> {
    let af = fig4().nominal_airframe();
    recorded().iter().map(|s| af.sdc_a(s.meas[0])).collect()
}

/// Bench `f` on the SDC matrices `A(x)` of the recorded run, one per call, in turn.
fn over_sdc<R>(bencher: Bencher, f: impl Fn(&Matrix3) -> R) {
    let a = sdc_matrices();
    let mut k = 0usize;
    bencher.bench_local(|| {
        k += 1;
        black_box(f(&a[k % a.len()]))
    });
}

/// The SDRE weights of the fig4 preset and the input matrix `B`.
fn sdre_weights() -> (Vector3, Matrix3, Matrix1<f64>) {
    let b = fig4().nominal_airframe().sdc_b();
    (b, Matrix3::from_diagonal(&Vector3::new(100.0, 4.0, 1.0)), Matrix1::new(10.0))
}

/// Zero-order-hold discretization (block Taylor, the one the controllers use).
#[divan::bench]
fn zoh_block_taylor(bencher: Bencher) {
    over_sdc(bencher, |a| zoh(a, 0.01));
}

/// The reference discretization (6x6 Padé Van Loan).
#[divan::bench]
fn zoh_van_loan_pade(bencher: Bencher) {
    over_sdc(bencher, |a| zoh_van_loan(a, 0.01));
}

/// The Riccati equation of the SDRE, cold (sign iteration + Newton-Kleinman).
#[divan::bench]
fn riccati_cold(bencher: Bencher) {
    let (b, q, r) = sdre_weights();
    over_sdc(bencher, |a| solve_care(a, &b, &q, &r));
}

/// The Riccati equation, warm-started from the previous period's solution.
#[divan::bench]
fn riccati_warm(bencher: Bencher) {
    let a = sdc_matrices();
    let (b, q, r) = sdre_weights();
    let solutions: Vec<Matrix3> = a.iter().map(|a| solve_care(a, &b, &q, &r).unwrap()).collect();
    let mut k = 1usize;
    bencher.bench_local(|| {
        let i = k % a.len();
        let prev = solutions[(i + a.len() - 1) % a.len()];
        k += 1;
        black_box(solve_care_warm(&a[i], &b, &q, &r, &prev))
    });
}

/// One RK4 step of the truth plant (1 ms).
#[divan::bench]
fn plant_rk4_step(bencher: Bencher) {
    let plant = fig4().plant();
    let samples = recorded();
    let mut k = 0usize;
    bencher.bench_local(|| {
        let s = &samples[k % samples.len()];
        k += 1;
        black_box(plant.rk4_step(&Vector3::from(s.x), s.u, 0.001))
    });
}

/// One whole fig4 closed loop (10 s simulated, 1000 control steps, 10000 RK4 steps,
/// trace recorded).
#[divan::bench(args = ["pfc", "pfc-ndo", "sdre", "iol-eso"], sample_count = 30)]
fn fig4_closed_loop(name: &str) -> usize {
    let kind: ControllerKind = name.parse().unwrap();
    rpfc_sim::run::traced(fig4(), kind, 1).unwrap().0.samples.len()
}

/// One operating point of `rpfc margins` without the settling simulation: the
/// linearization (central differences of the plant's RK4 period and of the controller's
/// update), the 2,200-point frequency response (2,000 written to freq.csv), the poles,
/// every crossing and the margins; fig2 at alpha = 0.
#[divan::bench(args = ["pfc", "pfc-ndo", "sdre", "iol-eso"])]
fn margins_operating_point(bencher: Bencher, name: &str) {
    use rpfc_sim::analysis::{self, trim};
    let kind: ControllerKind = name.parse().unwrap();
    let sc = Scenario::load("fig2").unwrap();
    let plant = sc.plant();
    let op = trim::settle(&sc, &plant, kind, 0.0, &trim::TrimSettings::default()).unwrap();
    bencher.bench_local(|| {
        black_box(analysis::analyze_at(&sc, &plant, "scenario", kind, op.clone()).unwrap().margins.delay_margin)
    });
}

/// One operating point with the hardware a flight computer has and the `sensors` break
/// (the multi-loop disk margin with every measurement perturbed at once, plus each loop
/// at a time), without the settling simulation: fig2 with a first-order filter on each
/// sensor, an alpha bias, 2 ms of input delay and the lag + 300 rad/s, 0.7 mode servo
/// (every loop stable), alpha = 5.
#[divan::bench(args = ["pfc", "pfc-ndo", "sdre", "iol-eso"])]
fn margins_hardware_sensors(bencher: Bencher, name: &str) {
    use rpfc_sim::analysis::{self, breaks::BreakPoint, Options};
    let kind: ControllerKind = name.parse().unwrap();
    let mut text = rpfc_sim::scenario::presets::get("fig2").unwrap().to_string();
    text = text.replacen(
        "command_limit = 20.0",
        "command_limit = 20.0\nmodel = \"lag+second-order\"\nnatural_frequency = 300.0\ndamping = 0.7",
        1,
    );
    text.push_str(
        "\n[loop]\ninput_delay = 0.002\n[sensor.alpha]\nfilter_time_constant = 0.002\nbias = 0.1\n\
         [sensor.q]\nfilter_time_constant = 0.001\n[sensor.delta]\nfilter_time_constant = 0.001\n",
    );
    let sc = Scenario::from_toml(&text, "hardware.toml", "hardware").unwrap();
    let plant = sc.plant();
    let options = Options { at: BreakPoint::Sensors, extras: false };
    let op = analysis::analyze_with(&sc, &plant, "scenario", kind, 5.0, &options).unwrap().operating_point;
    bencher.bench_local(|| {
        black_box(
            analysis::analyze_at_with(&sc, &plant, "scenario", kind, op.clone(), &options).unwrap().margins.disk_margin,
        )
    });
}

/// A 1,000-run Monte Carlo campaign on fig4 (PFC + NDO), on 1 and 2 threads.
#[divan::bench(args = [1, 2], sample_count = 3, sample_size = 1)]
fn campaign_1000_runs(threads: usize) -> usize {
    let c = Campaign {
        scenario: fig4().clone(),
        seed: 1,
        mode: Mode::MonteCarlo { samples: 1000, distribution: Distribution::Uniform },
        controllers: vec![ControllerKind::PfcNdo],
        shard: None,
        equal_noise: false,
        vary: Vec::new(),
    };
    c.run(Some(threads), &AtomicUsize::new(0)).unwrap().len()
}
