//! Tests of the run metrics (the online recorder against the recorded-run formulas, steps, offsets).

use super::*;
use crate::closed_loop::Termination;

fn synthetic(errors: &[f64], us: &[f64]) -> RunOutput {
    let samples = errors
        .iter()
        .zip(us)
        .enumerate()
        .map(|(k, (&e, &u))| Sample {
            t: k as f64 * 0.01,
            alpha_ref: 1.0,
            x: [1.0 + e, 0.0, 0.0],
            u,
            meas: [0.0; 3],
            d: [0.0; 3],
            d_end: [0.0; 3],
            d_hat: None,
        })
        .collect();
    RunOutput { samples, termination: Termination::Completed, telemetry: Default::default() }
}

#[test]
fn known_values() {
    let sc = Scenario::load("nominal").unwrap();
    let run = synthetic(&[1.0, -1.0, 2.0, 0.0], &[0.0, 20.0, -20.0, 5.0]);
    let m = compute(&sc, "x", 1, &run);
    assert!((m.iae - 0.04).abs() < 1e-15);
    assert!((m.ise - 0.06).abs() < 1e-15);
    assert!((m.rms_error - 1.5_f64.sqrt()).abs() < 1e-15);
    assert_eq!(m.max_abs_error, 2.0);
    assert_eq!(m.max_abs_u, 20.0);
    assert_eq!(m.u_total_variation, 20.0 + 40.0 + 25.0);
    assert_eq!(m.u_at_limit_fraction, 0.5);
    assert!(m.ndo_rms_error.is_none());
    assert!(m.recovery_time.is_none());
}

/// The definitions written out naively (O(windows x samples)), as a reference.
/// `kind` flown on `sc` as `rpfc run` does, every sample kept (the one run assembly,
/// `crate::run`, is a layer above the metrics).
fn flown(sc: &Scenario, kind: crate::controllers::ControllerKind, seed: u64) -> RunOutput {
    let mut c = kind.build(sc).unwrap();
    let mut noise = crate::sensor::NoiseStream::new(seed, sc.noise.stream);
    crate::closed_loop::simulate(sc, &sc.plant(), &mut c, kind.noise_std(sc), &mut noise)
}

fn naive_offsets(sc: &Scenario, run: &RunOutput) -> Vec<Option<f64>> {
    sc.offset_windows
        .iter()
        .map(|w| {
            let v: Vec<f64> =
                run.samples.iter().filter(|p| p.t >= w[0] - TOL && p.t <= w[1] + TOL).map(error).collect();
            (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
        })
        .collect()
}

#[test]
fn online_offsets_match_the_definition() {
    // overlapping, unsorted, empty and partially covered windows
    let mut sc = Scenario::load("fig6").unwrap();
    sc.offset_windows =
        vec![[1.5, 1.9], [0.0, 10.0], [0.333, 0.334], [3.5, 3.9], [0.2, 0.25], [9.995, 10.0], [1.0, 6.0]];
    let run = flown(&sc, crate::controllers::ControllerKind::PfcNdo, 1);
    let m = compute(&sc, "x", 1, &run);
    for (o, want) in m.offsets.iter().zip(naive_offsets(&sc, &run)) {
        match (o.mean_error, want) {
            (Some(a), Some(b)) => assert!((a - b).abs() < 1e-12 * (1.0 + b.abs()), "{o:?} vs {b}"),
            (a, b) => assert_eq!(a, b, "{o:?}"),
        }
    }
    // and a truncated (diverged-like) run: windows after the end have no sample
    let mut short = run.clone();
    short.samples.truncate(170);
    let m = compute(&sc, "x", 1, &short);
    let want = naive_offsets(&sc, &short);
    assert_eq!(
        m.offsets.iter().map(|o| o.mean_error.is_some()).collect::<Vec<_>>(),
        want.iter().map(Option::is_some).collect::<Vec<_>>()
    );
    assert!(m.is_finite());
}

#[test]
fn recovery_time_matches_the_definition() {
    let sc = Scenario::load("fig7").unwrap();
    let r = sc.recovery.unwrap();
    for kind in crate::controllers::ControllerKind::ALL {
        let run = flown(&sc, kind, 1);
        let seg: Vec<&Sample> = run.samples.iter().filter(|p| p.t >= r.from - TOL && p.t < r.until - TOL).collect();
        let want = if error(seg.last().unwrap()).abs() > r.band {
            None
        } else {
            match seg.iter().rposition(|p| error(p).abs() > r.band) {
                None => Some(0.0),
                Some(i) => seg.get(i + 1).map(|p| p.t - r.from),
            }
        };
        assert_eq!(compute(&sc, "x", 1, &run).recovery_time, want, "{kind:?}");
    }
}

/// A step scheduled at t = 0 is the run's first command: one step, followed for the
/// whole run (it used to end after one sample, every spec empty).
#[test]
fn a_step_at_time_zero_is_the_first_command() {
    let sc =
        Scenario::from_toml("duration = 2.0\n[reference]\nkind = \"step\"\nfinal = 5.0\ntime = 0.0\n", "t0.toml", "t0")
            .unwrap();
    let run = flown(&sc, crate::controllers::ControllerKind::PfcNdo, 1);
    let m = compute(&sc, "x", 1, &run);
    assert_eq!(m.steps.len(), 1, "{:?}", m.steps);
    let s = &m.steps[0];
    assert_eq!((s.t, s.from, s.to), (0.0, 0.0, 5.0));
    assert!(s.rise_time.is_some() && s.overshoot_percent.is_some() && s.settling_time.is_some(), "{s:?}");
}

/// The step specs, checked against the definitions on recorded runs: eq 27's steps
/// (15 deg from rest, to -10, to 0; the step to the sine at 6 s is zero).
#[test]
fn step_specs_match_the_definition() {
    let sc = Scenario::load("fig2").unwrap();
    for kind in crate::controllers::ControllerKind::ALL {
        let run = flown(&sc, kind, 1);
        let m = compute(&sc, "x", 1, &run);
        let got: Vec<(f64, f64, f64)> = m.steps.iter().map(|s| (s.t, s.from, s.to)).collect();
        assert_eq!(got, vec![(0.0, 0.0, 15.0), (2.0, 15.0, -10.0), (4.0, -10.0, 0.0)], "{kind:?}");
        for (s, end) in m.steps.iter().zip([2.0, 4.0, 6.0]) {
            let until = end - crate::scenario::RECOVERY_LOOKAHEAD;
            let seg: Vec<&Sample> = run.samples.iter().filter(|p| p.t >= s.t - TOL && p.t < until - TOL).collect();
            let y = |p: &Sample| (p.x[0] - s.from) / (s.to - s.from);
            let first = |lvl: f64| seg.iter().find(|p| y(p) >= lvl).map(|p| p.t);
            let rise = first(0.1).zip(first(0.9)).map(|(a, b)| b - a);
            assert!(s.rise_time.zip(rise).is_none_or(|(a, b)| (a - b).abs() < 1e-9), "{kind:?} {s:?}");
            assert_eq!(s.rise_time.is_some(), rise.is_some());
            let peak = seg.iter().map(|p| y(p)).fold(f64::NEG_INFINITY, f64::max);
            assert!((s.overshoot_percent.unwrap() - 100.0 * (peak - 1.0).max(0.0)).abs() < 1e-9);
            let settle = match seg.iter().rposition(|p| (y(p) - 1.0).abs() > 0.05) {
                None => Some(0.0),
                Some(i) => seg.get(i + 1).map(|p| p.t - s.t),
            };
            match (s.settling_time, settle) {
                (Some(a), Some(b)) => assert!((a - b).abs() < 1e-9, "{kind:?} {s:?} {b}"),
                (a, b) => assert_eq!(a, b, "{kind:?} {s:?}"),
            }
        }
        assert!(m.is_finite());
    }
}

#[test]
fn shift_invariance_of_error_metrics() {
    // shifting reference and alpha together leaves every error metric unchanged
    let sc = Scenario::load("fig2").unwrap();
    let mut run = synthetic(&[0.3; 300], &[1.0; 300]);
    let a = compute(&sc, "x", 1, &run);
    for s in &mut run.samples {
        s.alpha_ref += 7.5;
        s.x[0] += 7.5;
    }
    let b = compute(&sc, "x", 1, &run);
    assert!((a.iae - b.iae).abs() < 1e-12 && (a.rms_error - b.rms_error).abs() < 1e-12);
    assert_eq!(a.offsets.len(), b.offsets.len());
}
