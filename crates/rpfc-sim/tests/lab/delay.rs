//! Any `[loop] input_delay`, exact: the closed loop against an independent integration of
//! the truth plant fed the shifted command, split at every instant the delayed command
//! changes (`t_k + input_delay`).

// the checks index several arrays by one sample / state index
#![allow(clippy::needless_range_loop)]

use rpfc_sim::closed_loop::{simulate, Sample};
use rpfc_sim::controllers::ControllerKind;
use rpfc_sim::rpfc_core::Vector3;
use rpfc_sim::scenario::Scenario;
use rpfc_sim::sensor::NoiseStream;

fn with_delay(preset: &str, delay: f64, gain: f64) -> Scenario {
    let base = rpfc_sim::scenario::presets::get(preset).unwrap();
    let text = format!("{base}\n[loop]\ninput_delay = {delay}\ninput_gain = {gain}\n");
    Scenario::from_toml(&text, "d.toml", "d").unwrap()
}

/// Per control period `k`, the state at `t_{k+1}` of the plant started at the run's
/// `x(t_k)` and fed `gain * u(j)` from `t_j + delay` on (the command before the run, 0,
/// until then), integrated on the RK4 grid of `h` with every grid step split at the switch
/// instants inside it. (Period by period: the open-loop airframe would amplify rounding
/// over a whole run.)
fn reference(sc: &Scenario, run: &[Sample], delay: f64, gain: f64) -> Vec<[f64; 3]> {
    let plant = sc.plant();
    let ts = sc.control_period;
    let h = sc.integration_step;
    let sub = (ts / h).round() as usize;
    let u: Vec<f64> = run.iter().map(|s| s.u).collect();
    let input = |t: f64| {
        // the latest j with j ts <= t - delay
        let s = t - delay;
        if s < -1e-12 {
            return 0.0;
        }
        let j = ((s + 1e-12) / ts).floor() as usize;
        gain * u[j.min(u.len() - 1)]
    };
    let mut out = Vec::new();
    for k in 0..run.len() - 1 {
        let mut x = Vector3::from(run[k].x);
        for i in 0..sub {
            let n = k * sub + i;
            let (a, b) = (n as f64 * h, (n + 1) as f64 * h);
            let mut cuts = vec![a];
            for j in k.saturating_sub(3)..=k + 1 {
                let c = j as f64 * ts + delay;
                if c > a + 1e-12 && c < b - 1e-12 {
                    cuts.push(c);
                }
            }
            cuts.push(b);
            for w in cuts.windows(2) {
                x = plant.rk4_step(&x, input(0.5 * (w[0] + w[1])), w[1] - w[0]);
            }
        }
        out.push([x[0], x[1], x[2]]);
    }
    out
}

#[test]
fn fractional_input_delay_is_exact() {
    for (delay, gain) in [(0.003, 1.0), (0.0037, 1.0), (0.0123, 1.0), (0.00049, 1.3), (0.0195, 0.8)] {
        let sc = with_delay("fig2", delay, gain);
        let kind = ControllerKind::PfcNdo;
        let mut c = kind.build(&sc).unwrap();
        let run: Vec<Sample> = simulate(&sc, &sc.plant(), &mut c, [0.0; 3], &mut NoiseStream::new(1, 0)).samples;
        let want = reference(&sc, &run, delay, gain);
        let mut worst: f64 = 0.0;
        for (k, s) in run.iter().enumerate().skip(1) {
            for i in 0..3 {
                worst = worst.max((s.x[i] - want[k - 1][i]).abs());
            }
        }
        println!("input_delay {delay} s, gain {gain}: largest state difference {worst:e}");
        assert!(worst < 1e-10, "delay {delay}: {worst:e}");
    }
}

/// A delay a hair off a whole number of steps flies within the integration error of the
/// whole one (continuity), and the whole one keeps its bytes (no split).
#[test]
fn delays_are_continuous() {
    let fly = |sc: &Scenario| {
        let mut c = ControllerKind::Pfc.build(sc).unwrap();
        simulate(sc, &sc.plant(), &mut c, [0.0; 3], &mut NoiseStream::new(1, 0)).samples
    };
    let whole = fly(&with_delay("fig2", 0.005, 1.0));
    let near = fly(&with_delay("fig2", 0.005 + 1e-7, 1.0));
    let worst = whole.iter().zip(&near).map(|(a, b)| (a.x[0] - b.x[0]).abs()).fold(0.0, f64::max);
    assert!(worst < 1e-3, "{worst}");
    assert!(worst > 0.0);
}
