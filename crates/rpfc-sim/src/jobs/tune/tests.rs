//! A tuning problem whose answer a grid gives, determinism, and the settings' checks.

use std::sync::atomic::{AtomicBool, AtomicUsize};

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
    crate::requirements::file::parse(&format!(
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

// ---- schedules (`rpfc tune --envelope`) ----

use schedule::{
    snake, tune_schedule, verification_requirements, with_midpoints, ScheduleProgress, ScheduleTune, Scheduled,
};

/// A 2 x 2 schedule of `short()` with few evaluations per point.
fn schedule_problem(evaluations: usize) -> ScheduleTune {
    let sc = short();
    let params = params::params(&sc, &["pfc.rise_time".into(), "ndo.gains".into()], &[]).unwrap();
    let text = "[conditions]\nplants = [\"nominal\"]\nalpha = [5.0]\n\
         [[requirement]]\nname = \"dm\"\nmetric = \"dm\"\nbound = \">= 10 ms\"\n\
         [[requirement]]\nname = \"offset\"\nmetric = \"offset\"\nbound = \"<= 0.1 deg\"\n";
    let tune = Tune {
        requirements: crate::requirements::file::parse(text).unwrap(),
        params,
        objective: Objective { metric: Metric::Run { metric: RunMetric::Iae }, ..problem(0.0, 1).objective },
        max_evaluations: evaluations,
        max_rounds: 1,
        ..problem(0.0, 1)
    };
    ScheduleTune { tune, requirements_text: text.into(), mach: vec![2.0, 3.5], altitude: vec![0.0, 12_000.0] }
}

fn scheduled(s: &ScheduleTune, threads: usize, stop: bool) -> Scheduled {
    tune_schedule(s, &Exec::threads(Some(threads)), &ScheduleProgress::default(), &AtomicBool::new(stop), &|_, _| {})
        .unwrap()
}

fn run(s: &Scenario) -> Vec<crate::closed_loop::Sample> {
    let kind = ControllerKind::PfcNdo;
    let mut c = kind.build(s).unwrap();
    crate::closed_loop::simulate(
        s,
        &s.plant(),
        &mut c,
        kind.noise_std(s),
        &mut crate::sensor::NoiseStream::new(s.seed, 0),
    )
    .samples
}

#[test]
fn a_schedule_holds_each_point_s_design_and_flies_it_there() {
    let s = schedule_problem(6);
    let r = scheduled(&s, 2, false);
    assert_eq!(r.points.len(), 4);
    // the tuning order is the snake: (2, 0), (2, 12 km), (3.5, 12 km), (3.5, 0)
    let order: Vec<(usize, usize)> = r.points.iter().map(|p| (p.im, p.ia)).collect();
    assert_eq!(order, vec![(0, 0), (0, 1), (1, 1), (1, 0)]);
    // each point after the first starts from the one before's tuned design
    for w in r.points.windows(2) {
        assert_eq!(w[1].tuned.history[0].values.len(), 4);
        for (a, b) in w[1].tuned.history[0].values.iter().zip(w[0].values()) {
            assert!((a - b).abs() <= 1e-9 * b.abs(), "{:?} vs {:?}", w[1].tuned.history[0].values, w[0].values());
        }
    }
    let csv = schedule_files::schedule_csv(&r);
    let mut lines = csv.lines();
    assert_eq!(
        lines.next().unwrap(),
        format!("{SCHEDULE_HEADER},pfc.rise_time,ndo.gains[0],ndo.gains[1],ndo.gains[2]")
    );
    // the written file, read back: at every grid point its grids give schedule.csv's values,
    // and the schedule flown there is the fixed design's run with them, sample for sample
    let back = Scenario::from_toml(&r.scenario.to_toml(), "tuned.toml", "t").unwrap();
    for line in lines {
        let f: Vec<f64> = line.split(',').filter_map(|x| x.parse::<f64>().ok()).collect();
        let (m, h) = (f[0], f[1]);
        let values = &f[f.len() - 4..];
        let at = back.with_flight_condition(m, h).unwrap();
        assert_eq!(at.pfc_params().rise_time, values[0]);
        assert_eq!(at.ndo_params().gains.to_vec(), values[1..].to_vec());
        let p = r.points.iter().find(|p| p.mach == m && p.altitude == h).unwrap();
        assert_eq!(p.values(), values);
        let fixed = params::scenario_of(&short(), &s.tune.params, values, "fixed").unwrap();
        let fixed = fixed.with_flight_condition(m, h).unwrap();
        let (a, b) = (run(&at), run(&fixed));
        assert!(a.len() > 100 && a == b, "Mach {m}, {h} m");
    }
    // the schedule's verification at a grid point is the point's own verification
    let v = r.verification.as_ref().unwrap();
    assert_eq!(v.cases.len(), 1 + 9, "its own condition, the 3 x 3 grid with midpoints");
    for p in &r.points {
        for ri in 0..2 {
            let own: Vec<Option<f64>> =
                p.tuned.verification.rows.iter().filter(|x| x.requirement == ri).map(|x| x.cell.value).collect();
            let there: Vec<Option<f64>> = v
                .rows
                .iter()
                .filter(|x| x.requirement == ri && v.cases[x.case.unwrap()].flight == Some([p.mach, p.altitude]))
                .map(|x| x.cell.value)
                .collect();
            assert_eq!(own, there, "Mach {}, {} m", p.mach, p.altitude);
        }
    }
    assert_eq!(r.pass(), r.points.iter().all(|p| p.pass()) && v.pass());
}

#[test]
fn a_schedule_is_the_same_whatever_the_threads() {
    let s = schedule_problem(5);
    let (a, b) = (scheduled(&s, 1, false), scheduled(&s, 2, false));
    assert_eq!(a.scenario.to_toml(), b.scenario.to_toml());
    assert_eq!(schedule_files::schedule_csv(&a), schedule_files::schedule_csv(&b));
    assert_eq!(schedule_files::schedule_history_csv(&a), schedule_files::schedule_history_csv(&b));
    assert_eq!(schedule_files::schedule_summary_md(&a), schedule_files::schedule_summary_md(&b));
}

#[test]
fn a_stopped_schedule_keeps_the_first_point_and_fills_the_grid() {
    let s = schedule_problem(20);
    let r = tune_schedule(&s, &exec(), &ScheduleProgress::default(), &AtomicBool::new(true), &|_, _| {});
    // stopped before the first point: nothing tuned
    assert!(r.unwrap_err().to_string().starts_with("grid points = none tuned"));
    // a stop during the first point: its best design so far (here the scenario's own), the
    // grid filled with it, not verified
    let stop = AtomicBool::new(false);
    let progress = ScheduleProgress::default();
    let r = std::thread::scope(|sc| {
        sc.spawn(|| {
            while progress.tune.evaluations.load(Ordering::Relaxed) == 0 {
                std::thread::sleep(std::time::Duration::from_millis(1));
            }
            stop.store(true, Ordering::Relaxed);
        });
        tune_schedule(&s, &exec(), &progress, &stop, &|_, _| {}).unwrap()
    });
    assert_eq!((r.points.len(), r.ended), (1, Ended::Stopped));
    assert!(r.verification.is_none() && !r.pass());
    let best = r.points[0].values().to_vec();
    for (m, h) in [(2.0, 0.0), (3.5, 12_000.0)] {
        assert_eq!(r.scenario.with_flight_condition(m, h).unwrap().pfc_params().rise_time, best[0]);
    }
}

#[test]
fn schedules_refuse_what_cannot_be_a_grid() {
    let e = |f: &dyn Fn(&mut ScheduleTune)| {
        let mut s = schedule_problem(5);
        f(&mut s);
        s.validate().unwrap_err().to_string()
    };
    assert!(e(&|s| s.mach = (0..9).map(|i| 2.0 + 0.25 * i as f64).collect())
        .starts_with("mach = 9 values: expected 1 to 8 values"));
    assert!(e(&|s| s.altitude = vec![]).starts_with("altitude = 0 values"));
    assert!(e(&|s| {
        s.mach = (0..6).map(|i| 2.0 + 0.25 * i as f64).collect();
        s.altitude = (0..6).map(|i| 3000.0 * i as f64).collect();
    })
    .starts_with("grid points = 6 x 6 = 36: expected at most 32 points"));
    assert!(e(&|s| s.tune.params = params::params(&short(), &["pfc.coincidence".into()], &[]).unwrap())
        .starts_with("params = pfc.coincidence: expected a schedulable key with --envelope"));
    assert!(e(&|s| s.tune.requirements[1].conditions.envelope =
        Some(crate::requirements::Envelope { mach: vec![3.0], altitude: vec![0.0], plants: vec![PlantSet::Nominal] }))
    .starts_with("requirement[1].conditions.envelope = offset: expected no envelope conditions"));
    assert!(e(&|s| s.altitude = vec![0.0, 40_000.0]).starts_with("altitude = "));
}

#[test]
fn the_order_the_midpoints_and_the_verification_s_file() {
    assert_eq!(snake(3, 2), vec![(0, 0), (0, 1), (1, 1), (1, 0), (2, 0), (2, 1)]);
    // every step of the snake moves to a grid neighbour
    let o = snake(5, 5);
    assert!(o.windows(2).all(|w| w[0].0.abs_diff(w[1].0) + w[0].1.abs_diff(w[1].1) == 1));
    assert_eq!(with_midpoints(&[2.0, 3.0, 4.0]), vec![2.0, 2.5, 3.0, 3.5, 4.0]);
    assert_eq!(with_midpoints(&[0.0]), vec![0.0]);
    let s = schedule_problem(5);
    let (text, reqs) =
        verification_requirements(&s.requirements_text, &s.tune.requirements, &[2.0, 3.0], &[0.0]).unwrap();
    assert_eq!(crate::requirements::file::parse(&text).unwrap(), reqs);
    for (r, orig) in reqs.iter().zip(&s.tune.requirements) {
        let e = r.conditions.envelope.as_ref().unwrap();
        assert_eq!(
            (e.mach.clone(), e.altitude.clone(), e.plants.clone()),
            (vec![2.0, 2.5, 3.0], vec![0.0], vec![PlantSet::Nominal])
        );
        assert_eq!(
            Requirement { conditions: Conditions { envelope: None, ..r.conditions.clone() }, ..r.clone() },
            *orig
        );
    }
}

/// A search never returns a failing design when it started from a passing one: with one
/// round, the round's best design (tuned on the initially active first Monte Carlo plant,
/// the one with the most slack) fails another plant it never saw, and the scenario's own
/// design, which passes every plant (the bound is its worst value), is kept.
#[test]
fn a_failing_search_keeps_the_passing_start() {
    let reqs = |seed: u64, bound: f64| {
        crate::requirements::file::parse(&format!(
            "[conditions]\nplants = [\"monte-carlo\"]\nsamples = 4\nsample_seed = {seed}\nalpha = [5.0]\n\
             [[requirement]]\nname = \"tracking\"\nmetric = \"iae\"\nbound = \">= {bound} deg s\"\n"
        ))
        .unwrap()
    };
    let t0 = problem(0.0, 1);
    // a seed whose first plant (the initially active one) has the largest IAE by 10 %
    let (seed, bound) = (1..40u64)
        .find_map(|seed| {
            let own = verify(&reqs(seed, 0.0), &t0.scenario, t0.controller, &exec(), &AtomicUsize::new(0)).unwrap();
            let v: Vec<f64> = own.rows.iter().map(|r| r.cell.value.unwrap()).collect();
            let min = v.iter().copied().fold(f64::INFINITY, f64::min);
            (v[1..].iter().all(|x| *x < v[0]) && v[0] > 1.1 * min).then_some((seed, min))
        })
        .expect("a seed whose first plant has the most slack");
    let t = Tune { requirements: reqs(seed, bound), max_rounds: 1, ..problem(0.0, 30) };
    let r = tune(&t, &exec(), &Progress::default(), &AtomicBool::new(false)).unwrap();
    assert_eq!(r.rounds.len(), 1);
    let round = &r.rounds[0];
    let seen: Vec<(f64, f64)> = r.history.iter().map(|d| (d.values[0], d.violation)).collect();
    assert!(!round.verification.as_ref().unwrap().pass(), "the round's best passes, seed {seed}: {seen:?}");
    assert!(r.kept_start && r.paper.pass() && r.verification.pass(), "{:?}", r.history[r.best]);
    assert_eq!(r.history[r.best].values, vec![0.2]);
    assert!(files::summary_md(&r).contains("the scenario's own design does, and is kept"));
    // without a passing start nothing is kept: the same search with a bound the start fails
    let t = Tune { requirements: reqs(seed, bound * 1.5), max_rounds: 1, ..problem(0.0, 30) };
    let r = tune(&t, &exec(), &Progress::default(), &AtomicBool::new(false)).unwrap();
    assert!(!r.kept_start && !r.paper.pass());
}
