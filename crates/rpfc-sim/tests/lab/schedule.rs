//! Gain scheduling flown: a scheduled run at a grid point is the fixed design's run
//! with that point's values, byte for byte, for every controller; a constant grid over a
//! changing profile is the fixed design's run; a grid that varies is not
//! (`rpfc_sim::scenario::grid`, `rpfc_core::schedule`); the design condition reads the grid
//! bilinearly (against a hand-computed value); grids survive the file.

use rpfc_sim::closed_loop::{simulate, Sample};
use rpfc_sim::controllers::ControllerKind;
use rpfc_sim::scenario::Scenario;
use rpfc_sim::sensor::NoiseStream;

fn sc(body: &str) -> Scenario {
    Scenario::from_toml(&format!("duration = 3.0\n{body}"), "t.toml", "t").unwrap()
}

fn run(s: &Scenario, kind: ControllerKind) -> Vec<Sample> {
    let mut c = kind.build(s).unwrap();
    simulate(s, &s.plant(), &mut c, kind.noise_std(s), &mut NoiseStream::new(s.seed, 0)).samples
}

/// Every schedulable key as a grid over Mach {2, 3, 4} x altitude {0, 1e4, 2e4}:
/// `value(base, i_alt, i_mach)` at each node.
fn grids(node: impl Fn(usize, usize) -> f64) -> String {
    let axes = "mach = [2.0, 3.0, 4.0], altitude = [0.0, 10000.0, 20000.0]";
    let rows = |scale: f64, width: usize| {
        let rows: Vec<String> = (0..3)
            .map(|h| {
                let cells: Vec<String> = (0..3)
                    .map(|m| {
                        let v = scale * node(h, m);
                        if width == 1 {
                            format!("{v:?}")
                        } else {
                            format!("[{:?}, {:?}, {:?}]", v, 1.5 * v, 2.0 * v)
                        }
                    })
                    .collect();
                format!("[{}]", cells.join(", "))
            })
            .collect();
        format!("{{ {axes}, values = [{}] }}", rows.join(", "))
    };
    format!(
        "[pfc]\nrise_time = {}\n[ndo]\ngains = {}\n[sdre]\nq = {}\nr = {}\n[iol_eso]\ncontrol_bandwidth = {}\nobserver_bandwidth = {}\nprefilter_bandwidth = {}\n",
        rows(0.2, 1),
        rows(20.0, 3),
        rows(100.0, 3),
        rows(10.0, 1),
        rows(10.0, 1),
        rows(100.0, 1),
        rows(20.0, 1),
    )
}

fn fixed(v: f64) -> String {
    let t = |s: f64| {
        let b = s * v;
        format!("[{:?}, {:?}, {:?}]", b, 1.5 * b, 2.0 * b)
    };
    format!(
        "[pfc]\nrise_time = {:?}\n[ndo]\ngains = {}\n[sdre]\nq = {}\nr = {:?}\n[iol_eso]\ncontrol_bandwidth = {:?}\nobserver_bandwidth = {:?}\nprefilter_bandwidth = {:?}\n",
        0.2 * v,
        t(20.0),
        t(100.0),
        10.0 * v,
        10.0 * v,
        100.0 * v,
        20.0 * v,
    )
}

/// node (h, m) -> 1 + 0.1 m + 0.05 h (+ 0.01 m h: not bilinear-separable)
fn node(h: usize, m: usize) -> f64 {
    1.0 + 0.1 * m as f64 + 0.05 * h as f64 + 0.01 * (m * h) as f64
}

#[test]
fn a_scheduled_run_at_a_grid_point_is_the_fixed_design_there() {
    for (h, m) in [(0, 0), (1, 1), (2, 1), (1, 2)] {
        let flight = format!("[flight]\nmach = {:?}\naltitude = {:?}\n", 2.0 + m as f64, 1e4 * h as f64);
        let scheduled = sc(&format!("{flight}{}", grids(node)));
        let fixed = sc(&format!("{flight}{}", fixed(node(h, m))));
        assert!(scheduled.is_scheduled() && !fixed.is_scheduled());
        for kind in ControllerKind::ALL {
            let (a, b) = (run(&scheduled, kind), run(&fixed, kind));
            assert_eq!(a, b, "{kind} at node ({h}, {m})");
        }
    }
}

#[test]
fn a_constant_grid_flown_over_a_profile_is_the_fixed_design_and_a_varying_one_is_not() {
    let flight = "[flight]\nprofile = [[0.0, 2.2, 1000.0], [3.0, 3.8, 17000.0]]\n";
    let constant = sc(&format!("{flight}{}", grids(|_, _| 1.0)));
    let fixed = sc(&format!("{flight}{}", fixed(1.0)));
    let varying = sc(&format!("{flight}{}", grids(node)));
    for kind in ControllerKind::ALL {
        let f = run(&fixed, kind);
        assert_eq!(run(&constant, kind), f, "{kind}");
        assert_ne!(run(&varying, kind), f, "{kind}: the schedule must act in flight");
    }
}

#[test]
fn the_design_condition_reads_the_grid_bilinearly() {
    // (2.5, 2500 m): s = 0.5 in [2, 3], t = 0.25 in [0, 1e4]; node(0, 0) = 1,
    // node(0, 1) = 1.1, node(1, 0) = 1.05, node(1, 1) = 1.16
    // low = 1.05, high = 1.105, value = 1.05 + 0.25 * 0.055 = 1.06375
    let s = sc(&format!("[flight]\nmach = 2.5\naltitude = 2500.0\n{}", grids(node)));
    let want = 1.06375;
    assert!((s.pfc_params().rise_time - 0.2 * want).abs() < 1e-12);
    let g = s.ndo_params().gains;
    assert!((g[0] - 20.0 * want).abs() < 1e-12 && (g[2] - 40.0 * want).abs() < 1e-12);
    assert!((s.sdre_params().r - 10.0 * want).abs() < 1e-12);
    assert!((s.iol_eso_params().observer_bandwidth - 100.0 * want).abs() < 1e-12);
    // clamped beyond the grid
    let far = sc(&format!("[flight]\nmach = 6.0\naltitude = 30000.0\n{}", grids(node)));
    assert!((far.pfc_params().rise_time - 0.2 * node(2, 2)).abs() < 1e-15);
}

#[test]
fn grids_round_trip_through_the_file() {
    let s = sc(&format!("[flight]\nmach = 3.0\naltitude = 5000.0\n{}", grids(node)));
    let again = Scenario::from_toml(&s.to_toml(), "again.toml", "t").unwrap();
    assert_eq!(again.file, s.file);
    // a table over Mach: no altitude, one row
    let t = sc("[ndo]\ngains = { mach = [2.0, 4.0], values = [[[10, 20, 30], [20, 30, 40]]] }");
    assert_eq!(t.ndo_params().gains, [15.0, 25.0, 35.0]); // airframe Mach 3, halfway
}
