//! Figures and the claims, rendered and checked.

use rpfc_sim::compare;
use rpfc_sim::controllers::ControllerKind;
use rpfc_sim::jobs::reproduce;
use rpfc_sim::jobs::reproduce::claims::{self, PresetRuns};
use rpfc_sim::plot::{self, PANEL_TITLES};
use rpfc_sim::scenario::Scenario;

fn png_size(bytes: &[u8]) -> (u32, u32) {
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "PNG signature");
    assert_eq!(&bytes[12..16], b"IHDR");
    let w = u32::from_be_bytes(bytes[16..20].try_into().unwrap());
    let h = u32::from_be_bytes(bytes[20..24].try_into().unwrap());
    (w, h)
}

#[test]
#[ignore = "slow tier: cargo test --workspace -- --include-ignored runs it (CI does)"]
fn figure_renders_as_png_and_svg() {
    let sc = Scenario::load("fig4").unwrap();
    let entries = compare::compare(&sc, &ControllerKind::ALL, sc.seed).unwrap();
    let input = reproduce::figure_input(&sc, &entries);
    let png = plot::figure_png(&input).unwrap();
    assert_eq!(png_size(&png), (plot::WIDTH, plot::HEIGHT));
    // decodes, and is not blank: many distinct colours were drawn
    let decoder = png::Decoder::new(std::io::Cursor::new(&png));
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).unwrap();
    assert_eq!((info.width, info.height), (plot::WIDTH, plot::HEIGHT));
    let red = plot::color(ControllerKind::PfcNdo);
    let reds = buf.chunks(3).filter(|p| p[0] == red.0 && p[1] == red.1 && p[2] == red.2).count();
    assert!(reds > 1000, "PFC + NDO curves drawn in their colour ({reds} px)");
    let svg = plot::figure_svg(&input).unwrap();
    assert!(svg.starts_with("<svg") || svg.contains("<svg"));
    for title in PANEL_TITLES {
        assert!(svg.contains(title), "panel title {title}");
    }
    for kind in ControllerKind::ALL {
        assert!(svg.contains(kind.label()), "legend {kind}");
    }
    assert!(svg.contains("command") && svg.contains("t (s)") && svg.contains("alpha (deg)"));
}

#[test]
fn simplify_keeps_corners_and_drops_collinear_points() {
    let line: Vec<(f64, f64)> = (0..=100).map(|i| (i as f64, 2.0 * i as f64)).collect();
    assert_eq!(plot::simplify(&line, 1.0, 1.0, 0.1), vec![(0.0, 0.0), (100.0, 200.0)]);
    let corner = vec![(0.0, 0.0), (1.0, 0.0), (2.0, 0.0), (2.0, 5.0), (3.0, 5.0)];
    assert_eq!(plot::simplify(&corner, 1.0, 1.0, 0.1), vec![(0.0, 0.0), (2.0, 0.0), (2.0, 5.0), (3.0, 5.0)]);
}

/// The four claims hold on the paper's presets, and a claim fails when its evidence is
/// missing (so the check can fail).
#[test]
fn claims_hold_and_can_fail() {
    let results = reproduce::run_paper(None).unwrap();
    let runs: Vec<PresetRuns> =
        results.iter().map(|r| PresetRuns { scenario: &r.scenario, entries: &r.entries }).collect();
    let verdicts = claims::evaluate(&runs);
    assert_eq!(verdicts.len(), 4);
    for c in &verdicts {
        assert!(c.pass(), "claim {} failed:\n{}", c.id, claims::claims_markdown(std::slice::from_ref(c)));
    }
    // without fig6/fig7 claim 4 must fail; the others are unaffected
    let partial: Vec<PresetRuns> = runs
        .into_iter()
        .filter(|r| !r.scenario.name.starts_with("fig6") && !r.scenario.name.starts_with("fig7"))
        .collect();
    let v = claims::evaluate(&partial);
    assert!(!v[3].pass() && v[0].pass());
    let md = claims::claims_markdown(&verdicts);
    assert!(md.contains("| 1. ") && md.contains("**PASS**") && !md.contains("**FAIL**"));
}

/// Every Markdown table of the report has the same number of cells in every row (a `|`
/// inside a cell is escaped), and every numeric label of every reproduced figure is short
/// (no floating-point noise such as `-0.0000000000000000555111512313`).
#[test]
fn report_tables_parse_and_tick_labels_are_short() {
    let results = reproduce::run_paper(None).unwrap();
    let runs: Vec<PresetRuns> =
        results.iter().map(|r| PresetRuns { scenario: &r.scenario, entries: &r.entries }).collect();
    let verdicts = claims::evaluate(&runs);
    for (name, md) in
        [("claims.md", claims::claims_markdown(&verdicts)), ("summary.md", reproduce::summary_markdown(&results))]
    {
        let mut width = None;
        let mut tables = 0;
        for line in md.lines() {
            if !line.starts_with('|') {
                width = None;
                continue;
            }
            let cells = rpfc_sim::text::md_row_cells(line).len();
            match width {
                None => {
                    width = Some(cells);
                    tables += 1;
                }
                Some(w) => assert_eq!(cells, w, "{name}: {line}"),
            }
        }
        assert!(tables >= 2, "{name}: {tables} tables");
    }
    assert!(claims::claims_markdown(&verdicts).contains("max \\|offset\\|"));
    for r in &results {
        let input = reproduce::figure_input(&r.scenario, &r.entries);
        let svg = plot::figure_svg(&input).unwrap();
        let mut labels = 0;
        for piece in svg.split("<text").skip(1) {
            let text = piece.split_once('>').map(|(_, t)| t).unwrap_or("").split("</text>").next().unwrap_or("").trim();
            let numeric = !text.is_empty() && text.chars().all(|c| c.is_ascii_digit() || "-.e+".contains(c));
            if numeric {
                labels += 1;
                assert!(text.len() <= 8, "{}: tick label '{text}'", r.scenario.name);
            }
        }
        assert!(labels > 50, "{}: {labels} numeric labels", r.scenario.name);
    }
}

/// The robustness section: PFC + NDO, on fig2, fails with less than one control period
/// (10 ms) of transport delay (the margins review's finding, seen in the nonlinear loop),
/// and hiding the preview costs it its lead over IOL + ESO (the 9.8 -> 24.7 deg s).
#[test]
#[ignore = "slow tier: cargo test --workspace -- --include-ignored runs it (CI does)"]
fn robustness_section_shows_the_latency_and_preview_weaknesses() {
    use rpfc_sim::controllers::ControllerKind;
    let r = rpfc_sim::jobs::reproduce::robustness::run().unwrap();
    let first = r.first_failures();
    let pfc_ndo = first.iter().find(|f| f.0 == ControllerKind::PfcNdo).unwrap().1.unwrap();
    assert!(pfc_ndo < 10, "PFC + NDO fails from {pfc_ndo} ms");
    let iae = |cond: &str, k: ControllerKind| {
        r.rows.iter().find(|row| row.condition == cond && row.kind == k).unwrap().metrics.iae
    };
    assert!((iae("paper", ControllerKind::PfcNdo) - 9.8).abs() < 0.1);
    assert!((iae("no-preview", ControllerKind::PfcNdo) - 24.7).abs() < 0.1);
    assert!(iae("no-preview", ControllerKind::PfcNdo) > iae("no-preview", ControllerKind::IolEso));
    // SDRE and IOL + ESO never read ahead: the preview flag does not change them
    for k in [ControllerKind::Sdre, ControllerKind::IolEso] {
        assert_eq!(iae("paper", k), iae("no-preview", k), "{k}");
    }
    let csv = r.csv();
    assert!(
        csv.starts_with("condition,controller,iae,max_abs_offset,u_total_variation,max_abs_u,diverged,diverged_at\n")
    );
    assert_eq!(csv.lines().count(), 1 + 4 * (8 + 31));
    // the servo conditions: the linear margins beside the nonlinear runs. The second-order
    // servo in place of the lag (15 times faster than the design model) is linearly
    // unstable with every controller and each run is a limit cycle; with the lag kept and
    // the 150 rad/s mode in series, a linearly stable loop flies without one
    let metrics = |cond: &str, k: ControllerKind| {
        &r.rows.iter().find(|row| row.condition == cond && row.kind == k).unwrap().metrics
    };
    assert_eq!(r.servo_margins.len(), 8);
    for row in &r.servo_margins {
        let m = metrics(row.plant, row.kind);
        let lc = m.limit_cycle_summary().map(|c| (c.frequency, c.amplitude));
        eprintln!(
            "{} {}: stable {:?}, PM {:?}, DM {:?}, limit cycle {lc:?}",
            row.plant, row.kind, row.margins.stable, row.margins.phase_margin.deg, row.margins.delay_margin.s
        );
        match row.plant {
            "servo-2nd-order" => {
                assert_eq!(row.margins.stable, Some(false), "{}", row.kind);
                assert!(m.limit_cycle, "{}: no limit cycle", row.kind);
            }
            // the linear verdict is the nonlinear one, both ways (PFC + NDO, 9.5 ms of delay
            // margin, loses its stability to the mode's ~9 ms of low-frequency lag)
            "servo-lag-mode" => {
                let stable = row.margins.stable == Some(true);
                assert_eq!(stable, !m.limit_cycle && !m.diverged, "{}: linear stable {stable}, run {lc:?}", row.kind);
            }
            other => panic!("{other}"),
        }
    }
    let text = r.findings().iter().map(|f| f.text.clone()).collect::<Vec<_>>().join("\n");
    assert!(text.contains("That was wrong") && text.contains("4 of the 4 loops are linearly unstable"), "{text}");
    let html = r.html();
    assert!(html.contains("&#x2717; UNSTABLE"));
    // a limit cycle is nobody's best: every run of the old servo condition limit-cycles,
    // so its row of each of the three tables shades no cell (PFC + NDO's small IAE there
    // was shaded before)
    let rows: Vec<&str> = html.lines().filter(|l| l.contains("(<code>servo-2nd-order</code>)")).collect();
    assert_eq!(rows.len(), 3, "{html}");
    for row in rows {
        assert!(!row.contains("class=\"best\""), "{row}");
    }
    let paper: Vec<&str> = html.lines().filter(|l| l.contains("(<code>paper</code>)")).collect();
    assert!(paper.iter().all(|row| row.contains("class=\"best\"")), "{paper:?}");
}

/// The sensor-latency section: one period of delay on one measurement, fig2 at alpha =
/// 5, the linear delay margin at the plant input (as docs/margins.md's table, which
/// tests/docs.rs checks against `rpfc margins`) and the nonlinear bisection beside it.
#[test]
#[ignore = "slow tier: cargo test --workspace -- --include-ignored runs it (CI does)"]
fn latency_section_has_the_linear_and_the_nonlinear_margins() {
    use rpfc_sim::controllers::ControllerKind;
    let cells = reproduce::latency::run().unwrap();
    assert_eq!(cells.len(), 16);
    for c in &cells {
        let nl = c.nonlinear.as_ref().and_then(|b| b.nonlinear);
        eprintln!("{:?} {}: {} (bracket {:?})", c.delayed, c.kind, c.text(), c.nonlinear.as_ref().map(|b| b.bracket));
        // the nonlinear loop confirms the linear margin: the exact linear value lies in
        // the bisection's 0.1 ms bracket [last stable, first unstable], give or take
        // one resolution (the stability test errs low near the margin, verify.rs)
        let b = c.nonlinear.as_ref().unwrap();
        assert!(nl.is_some(), "{:?} {}: no nonlinear margin: {:?}", c.delayed, c.kind, b.note);
        let (l, [lo, hi]) = (c.linear_s.unwrap(), b.bracket.map(Option::unwrap));
        assert!(lo - 1e-4 <= l && l <= hi + 1e-4, "{:?} {}: linear {l}, bracket [{lo}, {hi}]", c.delayed, c.kind);
    }
    let ndo = |d: &str| cells.iter().find(|c| c.delayed == Some(d) && c.kind == ControllerKind::PfcNdo).unwrap();
    assert!((ndo("delta").linear_s.unwrap() - 0.82e-3).abs() < 1e-5);
    assert!((ndo("q").linear_s.unwrap() - 2.17e-3).abs() < 1e-5);
    assert!(ndo("delta").fails() && ndo("q").fails());
    let md = reproduce::latency::markdown(&cells);
    assert!(md.contains("| delta, one period | ") && md.contains("✗ 0.82 / "), "{md}");
    assert!(reproduce::latency::html(&cells).contains("class=\"failcell\""));
}
