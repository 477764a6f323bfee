//! A tuning problem whose answer a grid gives, determinism, and the settings' checks.

use std::sync::atomic::AtomicBool;

use super::*;
use crate::analysis::breaks::BreakPoint;
use crate::jobs::case::value_at;
use crate::requirements::MarginMetric;
use crate::requirements::RunMetric;

/// A short step scenario (1.5 s) with fig2's box.
fn short() -> Scenario {
    let text = "name = \"short\"\nduration = 1.5\n[reference]\nkind = \"step\"\ninitial = 0.0\nfinal = 5.0\ntime = 0.5\n\
        [uncertainty]\nf1 = 0.3\nb1 = 0.3\nf2 = 0.3\nb2 = 0.3\ntau = 0.1\n[disturbance]\nd1 = 0.0686\nd2 = 232.0\nd3 = 1.0\n";
    Scenario::from_toml(text, "test", "short").unwrap()
}

fn requirements(iae: f64) -> Vec<Requirement> {
    crate::requirements::parse(&format!(
        "[conditions]\nplants = [\"nominal\"]\nalpha = [5.0]\n\
         [[requirement]]\nname = \"dm\"\nmetric = \"dm\"\nbound = \">= 5 ms\"\n\
         [[requirement]]\nname = \"tracking\"\nmetric = \"iae\"\nbound = \">= {iae} deg s\"\n"
    ))
    .unwrap()
}

fn problem(iae: f64, evaluations: usize) -> Tune {
    let sc = short();
    let params = params::params(&sc, &["pfc.rise_time".into()], &["pfc.rise_time=0.05:1".parse().unwrap()]).unwrap();
    Tune {
        requirements: requirements(iae),
        scenario: sc,
        controller: ControllerKind::PfcNdo,
        params,
        objective: Objective {
            metric: Metric::Run { metric: RunMetric::TvU },
            over: Over::Max,
            plants: vec![PlantSet::Scenario],
            samples: 100,
        },
        seed: 3,
        starts: 1,
        max_evaluations: evaluations,
        max_time: None,
        max_rounds: 2,
        add_per_round: 2,
    }
}

fn exec() -> Exec {
    Exec::threads(Some(2))
}

#[test]
fn a_binding_requirement_is_met_at_the_grid_s_best_or_better() {
    // on this scenario a slower reference trajectory (a longer T_r) adds to both the total
    // variation of u (the objective) and the IAE of the nominal step, each monotonically:
    // with the (artificial) requirement IAE >= its value at T_r = 0.3 s, the best design
    // is the fastest that meets it, which a grid of T_r brackets
    let t0 = problem(0.0, 1);
    let case = Case { alpha: Some(5.0), flight: None, plant: Plant::Nominal, variant: vec![], seed: None };
    let own = Case { alpha: None, flight: None, plant: Plant::Scenario, variant: vec![], seed: None };
    let iae = Metric::Run { metric: RunMetric::Iae };
    let tv = Metric::Run { metric: RunMetric::TvU };
    let at = |tr: f64| {
        let sc = t0.scenario_of(&[tr]).unwrap();
        let Value::Number(e) = value_at(&sc, t0.controller, &iae, &case) else { panic!("iae at {tr}") };
        let Value::Number(j) = value_at(&sc, t0.controller, &tv, &own) else { panic!("tv_u at {tr}") };
        (tr, e, j)
    };
    let grid: Vec<(f64, f64, f64)> = (0..16).map(|k| at(0.05 * 20f64.powf(k as f64 / 15.0))).collect();
    // the IAE at T_r = 0.3 s (between grid points): faster designs fail
    let bound = (at(0.3).1 * 1e6).round() / 1e6;
    let feasible: Vec<&(f64, f64, f64)> = grid.iter().filter(|g| g.1 >= bound).collect();
    let best_grid = feasible.iter().map(|g| g.2).fold(f64::INFINITY, f64::min);
    assert!(best_grid.is_finite() && feasible.len() < grid.len(), "{grid:?}");
    let t = problem(bound, 40);
    let r = tune(&t, &exec(), &Progress::default(), &AtomicBool::new(false)).unwrap();
    assert!(r.verification.pass(), "{grid:?} {:?}", r.history[r.best]);
    let Value::Number(j) = r.history[r.best].objective else { panic!() };
    // as good as the grid's best, within what 40 evaluations resolve (1e-4 of it)
    assert!(j <= best_grid * (1.0 + 1e-4), "tuned {j} vs the grid's {best_grid}: {grid:?}");
    let tr = r.history[r.best].values[0];
    assert!((0.3..0.31).contains(&tr), "{tr}: {grid:?}");
    assert_eq!(r.scenario.pfc.rise_time, crate::scenario::flight::Scheduled::Value(tr));
    // the first design is the scenario's own (T_r = 0.2 s)
    assert_eq!(r.history[0].values, vec![0.2]);
}

#[test]
fn same_seed_same_designs() {
    let t = problem(10.0, 12);
    let a = tune(&t, &exec(), &Progress::default(), &AtomicBool::new(false)).unwrap();
    let b = tune(&t, &Exec::threads(Some(1)), &Progress::default(), &AtomicBool::new(false)).unwrap();
    assert_eq!(files::history_csv(&a), files::history_csv(&b));
    assert!((2..=12).contains(&a.history.len()));
}

#[test]
fn a_stop_keeps_the_best_design_so_far() {
    let t = problem(10.0, 50);
    let r = tune(&t, &exec(), &Progress::default(), &AtomicBool::new(true)).unwrap();
    assert_eq!(r.ended, Ended::Stopped);
    // nothing searched: the scenario's own design, verified
    assert_eq!(r.history.len(), 1);
    assert_eq!(r.history[r.best].values, vec![0.2]);
    assert_eq!(r.verification.rows.len(), 2);
}

#[test]
fn bad_settings_name_the_field() {
    let e = |f: &dyn Fn(&mut Tune)| {
        let mut t = problem(10.0, 10);
        f(&mut t);
        t.validate().unwrap_err().to_string()
    };
    assert!(e(&|t| t.max_evaluations = 0).starts_with("max_evaluations = 0: expected 1 to 1000000"));
    assert!(e(&|t| t.max_time = Some(-1.0)).starts_with("max_time = -1"));
    assert!(e(&|t| t.objective.metric = Metric::Margin { metric: MarginMetric::Pm, at: BreakPoint::PlantInput })
        .starts_with("minimize = pm@plant-input: expected a run metric"));
    assert!(e(&|t| t.objective.over = Over::Min).starts_with("statistic = min"));
    assert!(e(&|t| t.max_rounds = 0).starts_with("rounds = 0"));
}

#[test]
fn the_front_keeps_only_undominated_designs() {
    let d = |dm: f64, j: f64| Design {
        round: 0,
        start: 0,
        values: vec![],
        cost: j,
        violation: 0.0,
        objective: Value::Number(j),
        worst: vec![],
        worst_dm: Some(dm),
        conditions: 1,
        invalid: None,
    };
    let h = vec![d(0.010, 1.0), d(0.012, 1.5), d(0.011, 2.0), d(0.015, 3.0), d(0.009, 0.8), d(0.015, 3.0)];
    assert_eq!(files::front(&h), vec![4, 0, 1, 3]);
}
