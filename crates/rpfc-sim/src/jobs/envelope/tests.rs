use std::sync::atomic::AtomicUsize;

use super::*;
use crate::analysis::breaks::BreakPoint;
use crate::analysis::condition::flight_condition;
use crate::jobs::campaign::sampling::Distribution;
use crate::jobs::campaign::stats::summarize;

/// A 1 s variant of fig2 (a short constant command), for quick envelopes.
fn short(reference: &str) -> Scenario {
    let text = format!(
        "name = \"short\"\nduration = 1.0\n{reference}\n[uncertainty]\nf1 = 0.3\nb1 = 0.3\nf2 = 0.3\nb2 = 0.3\ntau = 0.1\n[disturbance]\nd1 = 0.0686\nd2 = 232.0\nd3 = 1.0\n"
    );
    Scenario::from_toml(&text, "test", "short").unwrap()
}

fn envelope(samples: usize) -> Envelope {
    Envelope {
        scenario: short("[reference]\nkind = \"constant\"\nvalue = 5.0"),
        seed: 7,
        mode: Mode::MonteCarlo { samples, distribution: Distribution::Uniform },
        controllers: vec![ControllerKind::Pfc, ControllerKind::IolEso],
        mach: vec![1.5, 3.0],
        altitude: vec![0.0, 15000.0],
        shard: None,
        equal_noise: false,
        margins: false,
        margins_loop: Default::default(),
    }
}

#[test]
fn axes_parse_like_the_alpha_ranges() {
    assert_eq!(parse_axis("mach", "1.5:3.5:0.25", 0.1, 20.0).unwrap().len(), 9);
    assert_eq!(parse_axis("altitude", "0:20000:2500", -2000.0, 32161.0).unwrap()[8], 20000.0);
    // 0.1 steps land on the decimal values, not on 0.30000000000000004
    assert_eq!(parse_axis("mach", "0.1:0.3:0.1", 0.1, 20.0).unwrap(), vec![0.1, 0.2, 0.3]);
    assert_eq!(parse_axis("mach", "2", 0.1, 20.0).unwrap(), vec![2.0]);
    for bad in ["", "x", "3:1:1", "1:3:0", "1:3:-1", "0:30:1", "1:2", "1:2:3:4", "nan", "inf", "1:1000:0.5"] {
        let e = parse_axis("mach", bad, 0.1, 20.0).unwrap_err().to_string();
        assert!(e.starts_with("mach = ") && e.contains("expected"), "{bad}: {e}");
    }
}

/// The airframe at a point is the standard atmosphere's (ICAO table: a(0) = 340.294 m/s,
/// rho(0) = 1.2250 kg/m³; a(11 km) = 295.07 m/s, rho(11 km) = 0.36392 kg/m³).
#[test]
fn scenario_at_uses_the_standard_atmosphere() {
    let base = short("[reference]\nkind = \"constant\"\nvalue = 5.0");
    let sc = scenario_at(&base, 2.0, 0.0).unwrap();
    assert!((sc.airframe.v - 2.0 * 340.294).abs() < 0.01, "{}", sc.airframe.v);
    assert!((sc.airframe.rho - 1.2250).abs() < 1e-4 && sc.airframe.mach == 2.0);
    // 11 km geometric is 10 981 m geopotential: T = 288.15 - 0.0065 H = 216.77 K,
    // a = sqrt(1.4 R T) = 295.15 m/s, rho = 0.3639 (tables)
    let sc = scenario_at(&base, 3.0, 11_000.0).unwrap();
    let h: f64 = 6_356_766.0 * 11_000.0 / (6_356_766.0 + 11_000.0);
    let a = (1.4 * 287.052_87 * (288.15 - 0.0065 * h)).sqrt();
    assert!((sc.airframe.v - 3.0 * a).abs() < 0.01 && (a - 295.15).abs() < 0.01, "{} {a}", sc.airframe.v);
    assert!((sc.airframe.rho - 0.3639).abs() < 2e-3, "{}", sc.airframe.rho);
    // everything else is the scenario's
    assert_eq!((sc.duration, sc.uncertainty, sc.name.as_str()), (base.duration, base.uncertainty, "short"));
    assert!(scenario_at(&base, 2.0, 40_000.0).unwrap_err().to_string().starts_with("altitude"));
    assert!(scenario_at(&base, 0.0, 0.0).unwrap_err().to_string().starts_with("mach"));
}

/// trim_feasible agrees with `rpfc flight-condition`'s trim (another computation: the
/// balance of eq (2) there) for a constant command, on both sides of the limit.
#[test]
fn trim_feasibility_matches_the_flight_condition() {
    let mut seen = [false; 2];
    for value in [2.0, 8.0, 14.0, 20.0] {
        let base = short(&format!("[reference]\nkind = \"constant\"\nvalue = {value}"));
        for (m, h) in [(1.5, 20_000.0), (2.0, 10_000.0), (3.0, 0.0)] {
            let sc = scenario_at(&base, m, h).unwrap();
            let fc = flight_condition(base.airframe, m, h, value, sc.servo.position_limit).unwrap();
            assert_eq!(trim_feasible(&sc), fc.trim_feasible, "{value} deg at M {m}, {h} m: {}", fc.trim_delta);
            seen[fc.trim_feasible as usize] = true;
        }
    }
    assert_eq!(seen, [true, true], "both feasible and infeasible conditions are covered");
    let eq27 = command_levels(&ReferenceSignal::Eq27, 10.0);
    let want = [15.0, -10.0, 0.0, 0.0, 10.0, -10.0];
    assert!(eq27.len() == 6 && eq27.iter().zip(want).all(|(a, b)| (a - b).abs() < 1e-12), "{eq27:?}");
    assert_eq!(command_levels(&ReferenceSignal::Eq28, 3.0), vec![25.0, -10.0]);
}

/// Each point's rows are the statistics of the campaign of the scenario at that
/// condition, run on its own.
#[test]
fn each_point_is_the_campaign_at_its_condition() {
    let e = envelope(3);
    let rows = e.run(&Exec::threads(Some(1)), &AtomicUsize::new(0)).unwrap();
    assert_eq!(rows.len(), 4 * 2);
    for g in 0..4 {
        let c = e.campaign_at(g).unwrap();
        let records = c.run(Some(1), &AtomicUsize::new(0)).unwrap();
        let s = summarize(&c.manifest(), &records);
        for (j, cs) in s.controllers.iter().enumerate() {
            let r = &rows[2 * g + j];
            assert_eq!((r.mach, r.altitude), e.condition(g));
            assert_eq!(r.controller.name(), cs.controller);
            assert_eq!((r.runs, r.diverged), (cs.runs, cs.diverged));
            assert_eq!((r.iae_p50, r.iae_max, r.max_abs_u_max), (cs.iae.p50, cs.iae.max, cs.max_abs_u.max));
            assert_eq!(r.max_abs_offset_max, cs.abs_offset.max);
        }
    }
    // the flight condition matters: the two Mach numbers give other numbers
    assert_ne!(rows[0].iae_max, rows[4].iae_max);
}

/// Threads, chunks and shards change nothing.
#[test]
fn independent_of_threads_chunks_and_shards() {
    let e = envelope(2);
    let one = e.run(&Exec { threads: Some(1), chunk: 4096 }, &AtomicUsize::new(0)).unwrap();
    let two = e.run(&Exec { threads: Some(2), chunk: 3 }, &AtomicUsize::new(0)).unwrap();
    assert_eq!(one, two);
    let mut shards = Vec::new();
    for k in 0..3 {
        let s = Envelope { shard: Some((k, 3)), ..e.clone() };
        shards.extend(s.run(&Exec { threads: Some(2), chunk: 1 }, &AtomicUsize::new(0)).unwrap());
    }
    assert_eq!(one, shards);
    let bad = Envelope { shard: Some((0, 5)), ..e.clone() };
    assert!(bad.validate().unwrap_err().to_string().contains("at most as many shards as grid points"));
}

#[test]
fn rows_round_trip_and_bad_rows_are_refused() {
    let rows = envelope(2).run(&Exec::threads(Some(2)), &AtomicUsize::new(0)).unwrap();
    for r in &rows {
        assert_eq!(&EnvelopeRow::parse(&r.line(), false).unwrap(), r);
    }
    let line = rows[0].line();
    for (bad, what) in [
        (line.replacen("1.5,", "1.50,", 1), "mach"),
        (format!("{line},1"), "12 fields"),
        (line.replace(",pfc,", ",lqr,"), "controller"),
        (line.replace(",false", ",no").replace(",true", ",no"), "trim_feasible"),
        (line.replacen(",2,", ",x,", 1), "runs"),
        (format!("{},3", &line[..line.rfind(',').unwrap()]), "limit_cycles = 3 > runs = 2"),
    ] {
        let e = EnvelopeRow::parse(&bad, false).unwrap_err();
        assert!(e.contains(what), "{bad}: {e}");
    }
    // a forged -0 maximum, and a median above its maximum
    let f: Vec<&str> = line.split(',').collect();
    let with = |j: usize, v: &str| {
        let mut g = f.clone();
        g[j] = v;
        g.join(",")
    };
    assert!(EnvelopeRow::parse(&with(6, "-0"), false).unwrap_err().contains("iae_max"));
    let p50: f64 = f[5].parse().unwrap();
    let lower = format!("{}", p50 / 2.0);
    assert!(EnvelopeRow::parse(&with(6, &lower), false).unwrap_err().contains("iae_p50"));
}

#[test]
fn manifest_check_refuses_edits() {
    let m = envelope(2).manifest();
    let digests = ENVELOPE_FILES.iter().map(|f| (f.to_string(), "0".repeat(64))).collect();
    let ok = EnvelopeManifest { digests, ..m.clone() };
    ok.check().unwrap();
    let text = ok.json();
    assert_eq!(EnvelopeManifest::from_json(&text).unwrap(), ok);
    assert!(EnvelopeManifest::from_json(&text.replacen("{", "{\"x\": 1,", 1)).is_err());
    let edited = EnvelopeManifest { bounds: [0.0; 8], ..ok.clone() };
    assert!(edited.check().unwrap_err().contains("bounds"));
    let edited = EnvelopeManifest { points: [0, 3], ..ok.clone() };
    assert!(edited.check().unwrap_err().contains("points"));
    let edited = EnvelopeManifest { mach: vec![3.0, 1.5], ..ok.clone() };
    assert!(edited.check().is_err());
    let edited = EnvelopeManifest { digests: Default::default(), ..ok };
    assert!(edited.check().unwrap_err().contains("digests"));
}

/// `--margins`: a point's margins are those of `rpfc margins` on the scenario at that
/// condition without its uncertainties (the nominal plant) at the one command level.
#[test]
fn margins_are_the_nominal_loops_at_the_command() {
    let e = Envelope { margins: true, mach: vec![2.0, 3.0], altitude: vec![6096.0], ..envelope(1) };
    let rows = e.run(&Exec::threads(Some(2)), &AtomicUsize::new(0)).unwrap();
    for (g, pair) in rows.chunks(2).enumerate() {
        let (mach, altitude) = e.condition(g);
        let mut file = scenario_at(&e.scenario, mach, altitude).unwrap().file;
        file.uncertainty = Default::default();
        file.disturbance = Default::default();
        let nominal = Scenario::validate(file, "test", "nominal").unwrap();
        for r in pair {
            let m = crate::analysis::margins_at(&nominal, r.controller, 5.0).unwrap();
            let want = [m.gain_margin.lower_db, m.gain_margin.upper_db, m.phase_margin.deg, m.delay_margin.s];
            assert_eq!(m.stable, Some(true), "{} at M {mach}", r.controller);
            assert_eq!(r.margins, Some(want), "{} at M {mach}", r.controller);
            assert!(want[1].is_some() && want[2].is_some() && want[3].is_some(), "{want:?}");
            assert_eq!(r.disk, Some((BreakPoint::PlantInput, m.disk_margin.alpha, Some("5:centre".into()))));
            assert_eq!(&EnvelopeRow::parse(&r.line(), true).unwrap(), r);
        }
    }
    // an envelope without --margins has none, and its header has no margin column
    assert!(envelope(1)
        .run(&Exec::threads(Some(1)), &AtomicUsize::new(0))
        .unwrap()
        .iter()
        .all(|r| r.margins.is_none()));
    assert!(
        header(true).ends_with(
            ",trim_feasible,gm_lower_db,gm_upper_db,pm_deg,dm_s,margins_failing,margins_failure,gm_lower_at,gm_upper_at,pm_at,dm_at,margins_loop,disk_alpha,disk_at,limit_cycles"
        )
            && header(false) == format!("{ENVELOPE_HEADER},limit_cycles")
    );
    assert_eq!(files_of(true).len(), ENVELOPE_FILES.len() + 10);
}

/// `--margins --loop X`: a point's margins are those of `rpfc margins --loop X` on the
/// nominal plant at that condition (at `sensors`, the worst loop-at-a-time gain, phase
/// and delay margins and the multi-loop disk margin), the manifest and every row name
/// the break point, and the rows read back.
#[test]
fn margins_follow_the_break_point() {
    use crate::jobs::margins::{point, PointOptions};
    for at in [BreakPoint::Sensors, BreakPoint::Sensor(1)] {
        let e = Envelope { margins: true, margins_loop: at, mach: vec![3.0], altitude: vec![6096.0], ..envelope(1) };
        assert_eq!(e.manifest().margins_loop, at.name());
        let rows = e.run(&Exec::threads(Some(2)), &AtomicUsize::new(0)).unwrap();
        let mut file = scenario_at(&e.scenario, 3.0, 6096.0).unwrap().file;
        file.uncertainty = Default::default();
        file.disturbance = Default::default();
        let nominal = Scenario::validate(file, "test", "nominal").unwrap();
        for r in &rows {
            let (_, m) = point(&nominal, r.controller, 5.0, PointOptions { at, verify: false }).unwrap();
            assert_eq!(m.loop_at, at.name());
            let want = [m.gain_margin.lower_db, m.gain_margin.upper_db, m.phase_margin.deg, m.delay_margin.s];
            assert_eq!(r.margins, Some(want), "{} at {at}", r.controller);
            let disk = m.disk_margin.alpha.map(|_| "5:centre".to_string());
            assert_eq!(r.disk, Some((at, m.disk_margin.alpha, disk)), "{} at {at}", r.controller);
            assert_eq!(&EnvelopeRow::parse(&r.line(), true).unwrap(), r);
            assert!(r.line().contains(&format!(",{},", at.name())), "{}", r.line());
        }
        let pfc = &rows[0];
        if at == BreakPoint::Sensors {
            // the multi-loop disk margin is there for both
            assert!(rows.iter().all(|r| r.disk.as_ref().and_then(|d| d.1).is_some_and(|a| a > 0.0)));
        } else {
            // IOL + ESO does not read q: no crossings, no margins at the q sensor
            assert!(pfc.margins.unwrap()[2].is_some());
            assert_eq!(rows[1].margins, Some([None; 4]));
        }
    }
}

/// A point whose runs limit-cycle fails, with the reason, counted in summary.md and
/// marked on the heatmaps: the second-order servo in place of the lag (15 times faster
/// than the design model, linearly unstable) at Mach 3 / 0 m; with the lag kept and the
/// mode in series, PFC and IOL + ESO do not limit-cycle there.
#[test]
fn limit_cycling_points_fail() {
    let text = "name = \"fast-servo\"\nduration = 3.0\n[reference]\nkind = \"constant\"\nvalue = 5.0\n\
                [uncertainty]\nf1 = 0.3\nb1 = 0.3\nf2 = 0.3\nb2 = 0.3\ntau = 0.1\n[disturbance]\nd1 = 0.0686\nd2 = 232.0\nd3 = 1.0\n\
                [servo]\nmodel = \"second-order\"\nnatural_frequency = 150.0\ndamping = 0.7\n";
    let fast = Scenario::from_toml(text, "test", "fast-servo").unwrap();
    let run = |scenario: Scenario| {
        let e = Envelope { scenario, mach: vec![3.0], altitude: vec![0.0], ..envelope(2) };
        let rows = e.run(&Exec::threads(Some(2)), &AtomicUsize::new(0)).unwrap();
        (e, rows)
    };
    let (e, rows) = run(fast);
    for r in &rows {
        assert_eq!(r.limit_cycles, r.runs, "{}: {r:?}", r.controller);
        assert!(r.failing() && !r.failing_linear(), "{r:?}");
        assert_eq!(r.failure_reasons(), vec![format!("{} of {} runs limit-cycle", r.runs, r.runs)]);
        assert_eq!(&EnvelopeRow::parse(&r.line(), false).unwrap(), r);
    }
    let md = summary_markdown(&e.manifest(), &e.controllers, &rows);
    assert!(
        md.contains("2 point-controller pairs FAIL because runs limit-cycle")
            && md.contains("M 3, 0 m, pfc: 2 of 2 runs limit-cycle"),
        "{md}"
    );
    let (e, rows) = run(Scenario::from_toml(
        &text.replacen("model = \"second-order\"", "model = \"lag+second-order\"", 1),
        "test",
        "lag",
    )
    .unwrap());
    assert!(rows.iter().all(|r| r.limit_cycles == 0 && !r.failing()), "{rows:?}");
    assert!(summary_markdown(&e.manifest(), &e.controllers, &rows).contains("No run limit-cycles at any point."));
}

/// The point the review found hidden: IOL + ESO at Mach 4 / 0 m on fig2's plant, whose
/// linearized loop at the 0 deg command level is unstable (spectral radius 1.02), fails
/// the envelope's linear check with that reason, in `envelope.csv` and in summary.md,
/// although its other command levels have margins; at Mach 3 / 0 m it passes.
#[test]
fn mach4_sea_level_iol_eso_fails_with_its_reason() {
    let e = Envelope {
        scenario: Scenario::load("fig2").unwrap(),
        controllers: vec![ControllerKind::IolEso],
        mach: vec![3.0, 4.0],
        altitude: vec![0.0],
        margins: true,
        ..envelope(1)
    };
    let rows = e.run(&Exec::threads(Some(2)), &AtomicUsize::new(0)).unwrap();
    let (m3, m4) = (&rows[0], &rows[1]);
    assert_eq!((m3.mach, m4.mach), (3.0, 4.0));
    assert!(!m3.failing_linear(), "{m3:?}");
    assert!(m4.failing_linear() && m4.failing(), "{m4:?}");
    let why = m4.failure_reasons().remove(0);
    let radius: f64 = why
        .strip_prefix("alpha 0: linearly unstable (spectral radius ")
        .and_then(|r| r.strip_suffix(')'))
        .unwrap_or_else(|| panic!("{why}"))
        .parse()
        .unwrap();
    assert!((1.01..1.04).contains(&radius), "{why}");
    // the levels that are stable still have margins: the failure is not hidden by them
    assert!(m4.margins.unwrap().iter().any(|m| m.is_some()), "{m4:?}");
    let line = m4.line();
    assert!(line.contains(",true,alpha 0: linearly unstable (spectral radius "), "{line}");
    assert_eq!(&EnvelopeRow::parse(&line, true).unwrap(), m4);
    let md = summary_markdown(&e.manifest(), &e.controllers, &rows);
    assert!(
        md.contains("1 point-controller pairs FAIL the linear check")
            && md.contains(&format!("- M 4, 0 m, iol-eso: {why}")),
        "{md}"
    );
}
