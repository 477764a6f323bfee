//! Any sensor `delay_time`, exact: the closed loop's measurement against an independent
//! integration of the truth plant to the delayed instant `t_k - D`, and whole periods in
//! seconds are `delay`, byte for byte.

use rpfc_sim::closed_loop::{simulate, Sample};
use rpfc_sim::controllers::ControllerKind;
use rpfc_sim::rpfc_core::Vector3;
use rpfc_sim::scenario::Scenario;
use rpfc_sim::sensor::NoiseStream;

fn with(extra: &str) -> Scenario {
    let base = rpfc_sim::scenario::presets::get("fig2").unwrap();
    Scenario::from_toml(&format!("{base}\n{extra}"), "d.toml", "d").unwrap()
}

fn fly(sc: &Scenario, kind: ControllerKind) -> Vec<Sample> {
    let mut c = kind.build(sc).unwrap();
    simulate(sc, &sc.plant(), &mut c, [0.0; 3], &mut NoiseStream::new(1, 0)).samples
}

/// The truth at `t_k - D` (`D = m Ts + f`, `0 < f < Ts`): the plant started at the run's
/// state at `t_{k-m-1}`, fed that period's command, integrated on the RK4 grid to `Ts - f`
/// (the grid step holding the instant split there).
fn truth_at(sc: &Scenario, run: &[Sample], k: usize, d: f64) -> Vector3 {
    let (ts, h) = (sc.control_period, sc.integration_step);
    let m = (d / ts).floor() as usize;
    let s = ts - (d - m as f64 * ts);
    let p = k - m - 1;
    let plant = sc.plant();
    let mut x = Vector3::from(run[p].x);
    let mut done = 0.0;
    while done + h <= s + 1e-15 {
        x = plant.rk4_step(&x, run[p].u, h);
        done += h;
    }
    if s - done > 1e-15 {
        x = plant.rk4_step(&x, run[p].u, s - done);
    }
    x
}

#[test]
fn the_measurement_is_the_truth_at_the_delayed_instant() {
    for (ch, d) in [(0usize, 0.0137), (1, 0.0043), (2, 0.0291), (1, 0.00005)] {
        let name = ["alpha", "q", "delta"][ch];
        let sc = with(&format!("[sensor.{name}]\ndelay_time = {d}\n"));
        let run = fly(&sc, ControllerKind::PfcNdo);
        let m = (d / sc.control_period).floor() as usize;
        let mut worst: f64 = 0.0;
        for k in (m + 1)..run.len() {
            let want = truth_at(&sc, &run, k, d)[ch];
            worst = worst.max((run[k].meas[ch] - want).abs());
        }
        println!("{name} delay_time {d} s: largest measurement difference {worst:e}");
        assert!(worst < 1e-10, "{name} {d}: {worst:e}");
        // the other channels are the truth at t_k
        assert!(run.iter().all(|s| (0..3).filter(|&i| i != ch).all(|i| s.meas[i] == s.x[i])));
    }
}

/// Whole periods in seconds fly as `delay`, byte for byte (with a filter, on every
/// controller); an existing scenario's run does not change (its tables have no
/// `delay_time`: the same code path, checked against the binary before the change in
/// the closing note).
#[test]
fn whole_periods_in_seconds_are_delay_byte_for_byte() {
    for kind in ControllerKind::ALL {
        let a = fly(&with("[sensor.q]\ndelay = 2\nfilter_time_constant = 0.003\n"), kind);
        let b = fly(&with("[sensor.q]\ndelay_time = 0.02\nfilter_time_constant = 0.003\n"), kind);
        assert!(a == b, "{kind}");
    }
}

/// `delay` and `delay_time` exclude each other; `delay_time` is in [0, 10] s.
#[test]
fn bad_delay_times_name_the_key() {
    let base = rpfc_sim::scenario::presets::get("fig2").unwrap();
    for (extra, fragment) in [
        (
            "[sensor.q]\ndelay = 1\ndelay_time = 0.005\n",
            "sensor.q.delay_time = 0.005: expected 0 with sensor.q.delay = 1",
        ),
        ("[sensor.alpha]\ndelay_time = -0.001\n", "sensor.alpha.delay_time = -0.001"),
        ("[sensor.delta]\ndelay_time = 11.0\n", "sensor.delta.delay_time = 11"),
    ] {
        let e = Scenario::from_toml(&format!("{base}\n{extra}"), "d.toml", "d").unwrap_err().to_string();
        assert!(e.contains(fragment), "{e}");
    }
}
