//! Tests of scenario loading and validation.

use super::*;
use crate::text::escape_controls;

#[test]
fn presets_load() {
    for name in presets::names() {
        let s = Scenario::load(name).unwrap();
        assert_eq!(s.name, name);
        // the paper's 10 s runs; the climb takes 20 s
        assert_eq!(s.steps(), if name == "climb" { 2000 } else { 1000 });
        assert_eq!(s.substeps(), 10);
    }
    let fig4 = Scenario::load("fig4").unwrap();
    assert_eq!(fig4.noise.alpha, 0.1);
    assert_eq!(fig4.uncertainty.tau, 0.1);
    let fig7 = Scenario::load("fig7").unwrap();
    assert_eq!(fig7.disturbance.d2, -232.0);
    assert_eq!(fig7.recovery, Some(Recovery { from: 2.0, until: 3.9, band: 0.5 }));
}

#[test]
fn rejects_unknown_keys_and_bad_values() {
    let e = Scenario::from_toml("durations = 3", "t", "t").unwrap_err();
    assert!(e.to_string().contains("unknown field `durations`"), "{e}");
    let e = Scenario::from_toml("[noise]\nalpha = -1", "t", "t").unwrap_err();
    assert!(e.to_string().contains("noise.alpha = -1"), "{e}");
    let e = Scenario::from_toml("integration_step = 0.003", "t", "t").unwrap_err();
    assert!(e.to_string().contains("integration_step"), "{e}");
    let e = Scenario::from_toml("[reference]\nkind = \"sine\"\namplitude = 1\nfrequency = 1\nfoo = 2", "t", "t")
        .unwrap_err();
    assert!(e.to_string().contains("foo"), "{e}");
    assert!(matches!(Scenario::load("fig9"), Err(ScenarioError::Unknown { .. })));
}

#[test]
fn loop_table() {
    let s = Scenario::from_toml("[loop]\ninput_gain = 2.5\ninput_delay = 0.007", "t", "t").unwrap();
    assert_eq!((s.loop_settings.input_gain, s.loop_settings.delay_steps(s.integration_step)), (2.5, 7));
    assert!(s.to_toml().contains("[loop]"));
    assert!(!Scenario::load("fig2").unwrap().to_toml().contains("[loop]"), "absent: not written");
    let err = |t: &str| Scenario::from_toml(t, "t", "t").unwrap_err().to_string();
    // any delay: 1.5 integration steps is accepted (exact, split sub-steps)
    assert_eq!(
        Scenario::from_toml("[loop]\ninput_delay = 0.0015", "t", "t").unwrap().loop_settings.input_delay,
        0.0015
    );
    assert_eq!(err("[loop]\ninput_gain = 0"), "scenario t: loop.input_gain = 0: expected a number in (0, 100]");
    assert_eq!(err("[loop]\ninput_delay = 2"), "scenario t: loop.input_delay = 2: expected a number in [0, 1] s");
    assert!(err("[loop]\ngain = 2").contains("unknown field `gain`"));
}

#[test]
fn pfc_model_delay() {
    let s = Scenario::from_toml("[pfc]\nmodel_delay = 0.015", "t", "t").unwrap();
    assert_eq!(s.pfc_params().model_delay, 0.015);
    assert!(s.to_toml().contains("model_delay = 0.015"));
    // the paper's 0 is not written back: a default scenario serializes as before
    let fig2 = Scenario::load("fig2").unwrap();
    assert!(!fig2.to_toml().contains("model_delay"));
    assert_eq!(fig2.pfc_params().model_delay, 0.0);
    // 8 control periods at most, whatever the period
    assert!(Scenario::from_toml("[pfc]\nmodel_delay = 0.08", "t", "t").is_ok());
    let err = |t: &str| Scenario::from_toml(t, "t", "t").unwrap_err().to_string();
    assert_eq!(
        err("[pfc]\nmodel_delay = 0.09"),
        "scenario t: pfc.model_delay = 0.09: expected a number in [0, 0.08] s (8 control periods)"
    );
    assert_eq!(
        err("control_period = 0.02\n[pfc]\nmodel_delay = -0.001"),
        "scenario t: pfc.model_delay = -0.001: expected a number in [0, 0.16] s (8 control periods)"
    );
    assert!(err("[pfc]\nmodel_delay = \"1\"").contains("model_delay"));
    // tunable like any key: the replace machinery of campaigns and the tuner
    let r = replace::replace(&fig2, &[("pfc.model_delay".into(), Some(0.01.into()))]).unwrap();
    assert_eq!(r.pfc_params().model_delay, 0.01);
    let e = replace::replace(&fig2, &[("pfc.model_delay".into(), Some(1.0.into()))]).unwrap_err();
    assert_eq!(
        e.to_string(),
        "scenario fig2: pfc.model_delay = 1: expected a number in [0, 0.08] s (8 control periods)"
    );
}

#[test]
fn default_offset_windows_fit_the_run() {
    let s = Scenario::from_toml("duration = 4.0", "t", "t").unwrap();
    assert_eq!(s.offset_windows, vec![[1.5, 1.9], [3.5, 3.9]]);
    let s = Scenario::from_toml("duration = 1.0", "t", "t").unwrap();
    assert!(s.offset_windows.is_empty());
    let s = Scenario::from_toml("[reference]\nkind = \"step\"\nfinal = 5.0\ntime = 1.0", "t", "t").unwrap();
    assert_eq!(s.offset_windows, vec![[0.5, 0.9], [9.5, 10.0]]);
}

#[test]
fn round_trip_toml() {
    let s = Scenario::load("fig6").unwrap();
    let again = Scenario::from_toml(&s.to_toml(), "rt", "fig6").unwrap();
    assert_eq!(again.file, s.file);
    // the default integration step is written out, so the file says what was flown
    let s = Scenario::from_toml("duration = 2.0", "rt", "rt").unwrap();
    assert_eq!(s.file.integration_step, Some(file::DEFAULT_INTEGRATION_STEP));
    assert!(s.to_toml().contains("integration_step = 0.001"), "{}", s.to_toml());
    let again = Scenario::from_toml(&s.to_toml(), "rt", "rt").unwrap();
    assert_eq!(again, s);
}

/// A unique, empty temporary directory for one test.
fn temp_dir(test: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("rpfc-sim-{}-{test}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

#[test]
fn parse_errors_are_one_line_with_line_and_column() {
    let e = Scenario::from_toml("duration = 10.0\n\ncontrol_period = \n", "my.toml", "t").unwrap_err();
    assert_eq!(
        e.to_string(),
        "scenario my.toml: line 3, column 18: control_period: no value after `=` (expected a number, a string in quotes, true or false, or an array)"
    );
    // a malformed value says what was expected, naming the field
    for (text, said) in [
        ("[pfc]\nrise_time = 0.3.1", "line 2, column 16: pfc.rise_time: `0.3.1` is not a number (expected a number such as 0.3, 2, -1.5 or 1e-3)"),
        ("duration = 1e # s", "line 1, column 14: duration: `1e` is not a number (expected a number such as 0.3, 2, -1.5 or 1e-3)"),
        ("duration = .5", "line 1, column 12: duration: `.5` is not a number (expected a number such as 0.3, 2, -1.5 or 1e-3)"),
        ("duration = 00.5", "line 1, column 12: duration: `00.5` is not a number (expected a number such as 0.3, 2, -1.5 or 1e-3)"),
        ("duration = 4s", "line 1, column 12: duration: `4s` is not a number (expected a number such as 0.3, 2, -1.5 or 1e-3; units are not written, a string goes in quotes)"),
        ("name = fast", "line 1, column 8: name: `fast` is not a value (expected a number, true or false, or a string in quotes: \"fast\")"),
        ("name = Fig 9", "line 1, column 8: name: `Fig 9` is not a value (expected a number, true or false, or a string in quotes: \"Fig 9\")"),
    ] {
        let e = Scenario::from_toml(text, "my.toml", "t").unwrap_err().to_string();
        assert_eq!(e, format!("scenario my.toml: {said}"), "{text}");
    }
    // columns count characters, not bytes
    let e = Scenario::from_toml("description = \"é\" durée = 1", "my.toml", "t").unwrap_err();
    assert!(e.to_string().starts_with("scenario my.toml: line 1, column 19: "), "{e}");
    // a huge line is neither echoed nor repeated: the message stays short
    let long = "x".repeat(1 << 20);
    for text in [format!("duration = {long}"), format!("duration = \"{long}\""), format!("{long} = 1")] {
        let msg = Scenario::from_toml(&text, "my.toml", "t").unwrap_err().to_string();
        assert!(msg.len() < 1000 && !msg.contains('\n'), "{} chars: {}", msg.len(), &msg[..200.min(msg.len())]);
        assert!(msg.starts_with("scenario my.toml: line 1, column "), "{msg}");
    }
    // wrong types deep in a table
    let e = Scenario::from_toml("[servo]\nrate_limit = \"fast\"", "my.toml", "t").unwrap_err();
    assert_eq!(
        e.to_string(),
        "scenario my.toml: line 2, column 14: servo.rate_limit: invalid type: string \"fast\", expected a number"
    );
    // top-level keys and tables, and Rust's type names in words
    let e = Scenario::from_toml("duration = \"2\"", "my.toml", "t").unwrap_err();
    assert!(e.to_string().ends_with("duration: invalid type: string \"2\", expected a number"), "{e}");
    let e = Scenario::from_toml("noise = 3", "my.toml", "t").unwrap_err();
    assert!(e.to_string().ends_with("noise: invalid type: integer `3`, expected a table"), "{e}");
}

#[test]
fn fixed_size_arrays_need_exactly_their_length() {
    for (text, expect) in [
        ("[ndo]\ngains = [1, 2, 3, 4]", "line 2, column 9: ndo.gains: expected exactly 3 numbers"),
        ("[sdre]\nq = [1, 2, 3, \"four\"]", "sdre.q: expected exactly 3 numbers [q_alpha, q_q, q_delta], found 4"),
        ("[sdre]\nq = [1, 2]", "sdre.q: expected exactly 3 numbers [q_alpha, q_q, q_delta], found 2"),
        ("[ndo]\ngains = 5", "exactly 3 numbers"),
        (
            "[metrics]\noffset_windows = [[1, 2, 3]]",
            "metrics.offset_windows[0]: expected exactly 2 numbers [t0, t1], found 3",
        ),
        (
            "[metrics]\noffset_windows = [[1]]",
            "metrics.offset_windows[0]: expected exactly 2 numbers [t0, t1], found 1 element",
        ),
        ("[reference]\nkind = \"table\"\npoints = [[0, 1, 2]]", "reference.points[0]: expected exactly 2"),
    ] {
        let e = Scenario::from_toml(text, "t", "t").unwrap_err().to_string();
        assert!(e.contains(expect), "{text}: {e}");
    }
    let s = Scenario::from_toml("[ndo]\ngains = [1, 2, 3]\n[metrics]\noffset_windows = [[1, 2]]", "t", "t").unwrap();
    assert_eq!((s.ndo_params().gains, s.offset_windows), ([1.0, 2.0, 3.0], vec![[1.0, 2.0]]));
}

#[test]
fn paper_references_take_no_other_key() {
    for kind in ["eq27", "eq28"] {
        let e = Scenario::from_toml(&format!("[reference]\nkind = \"{kind}\"\nvalue = 3"), "t", "t").unwrap_err();
        assert!(e.to_string().contains("unknown field `value`"), "{e}");
        assert!(Scenario::from_toml(&format!("[reference]\nkind = \"{kind}\""), "t", "t").is_ok());
    }
}

#[test]
fn timing_is_checked_in_order_and_names_defaults() {
    let err = |text: &str| Scenario::from_toml(text, "t", "t").unwrap_err().to_string();
    assert_eq!(
        err("duration = 0.005"),
        "scenario t: duration = 0.005: expected a number in [control_period = 0.01, 3600] s"
    );
    assert_eq!(err("control_period = 1e-10"), "scenario t: control_period = 1e-10: expected a number in [0.0001, 1] s");
    // a huge period is reported as itself, not as a problem of the default step
    assert_eq!(err("control_period = 1e6"), "scenario t: control_period = 1e6: expected a number in [0.0001, 1] s");
    assert_eq!(
        err("control_period = 0.0005"),
        "scenario t: integration_step (default 0.001) = 0.001: expected at most control_period (0.0005 s)"
    );
    assert!(err("control_period = 0.0005\nintegration_step = 0.001").contains(": integration_step = 0.001: "));
    let s = Scenario::from_toml("duration = 0.01", "t", "t").unwrap();
    assert_eq!(s.steps(), 1);
}

#[test]
fn files_over_16_mib_are_refused_unread() {
    let dir = temp_dir("big");
    let path = dir.join("big.toml");
    let f = std::fs::File::create(&path).unwrap();
    f.set_len(4 << 30).unwrap(); // sparse: nothing is written
    drop(f);
    let spec = path.to_str().unwrap();
    let e = Scenario::load(spec).unwrap_err();
    assert_eq!(e, ScenarioError::TooLarge { origin: spec.to_string(), bytes: 4 << 30, at_least: false });
    assert_eq!(e.to_string(), format!("scenario {spec}: file is 4294967296 bytes: expected at most 16 MiB"));
    // just at the limit is read (and then rejected by the parser, being all zeros)
    std::fs::File::create(&path).unwrap().set_len(MAX_FILE_BYTES).unwrap();
    assert!(matches!(Scenario::load(spec), Err(ScenarioError::Parse { .. })));
    std::fs::File::create(&path).unwrap().set_len(MAX_FILE_BYTES + 1).unwrap();
    assert!(matches!(Scenario::load(spec), Err(ScenarioError::TooLarge { bytes, .. }) if bytes == MAX_FILE_BYTES + 1));
    // not UTF-8: where, without the bytes
    std::fs::write(&path, b"duration = 1.0\nname = \"\xff\"").unwrap();
    let e = Scenario::load(spec).unwrap_err().to_string();
    assert!(e.ends_with(": line 2, column 9: not UTF-8 text (invalid byte at offset 23)"), "{e}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_preset_name_that_is_also_a_file_is_refused() {
    let dir = temp_dir("shadow");
    let load = |spec: &str| Scenario::load_in(spec, Some(&dir));
    // no such file: the preset
    assert_eq!(load("fig4").unwrap(), Scenario::load("fig4").unwrap());
    std::fs::write(dir.join("fig4"), "duration = 2.0").unwrap();
    let e = load("fig4").unwrap_err();
    assert_eq!(e, ScenarioError::Ambiguous { name: "fig4".into() });
    assert_eq!(
        e.to_string(),
        "'fig4' is both a preset and a file in this directory: write ./fig4 for the file, or rename it"
    );
    let s = load("./fig4").unwrap();
    assert_eq!((s.name.as_str(), s.duration), ("fig4", 2.0));
    // a spec ending in .toml or with a separator is always a file
    assert!(matches!(load("fig4.toml"), Err(ScenarioError::Unknown { .. })));
    std::fs::write(dir.join("fig4.toml"), "duration = 3.0").unwrap();
    assert_eq!(load("fig4.toml").unwrap().duration, 3.0);
    // a directory of that name is not a file
    std::fs::create_dir(dir.join("fig2")).unwrap();
    assert_eq!(load("fig2").unwrap().name, "fig2");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn control_characters_never_reach_the_terminal() {
    let check = |e: ScenarioError, expect: &str| {
        let msg = e.to_string();
        assert!(!msg.chars().any(char::is_control), "{msg:?}");
        assert!(msg.contains(expect), "{msg}");
    };
    // in the origin, in a key, in a value
    check(Scenario::from_toml("durations = 1", "my\u{1b}[2J.toml", "t").unwrap_err(), "scenario my\\u{1b}[2J.toml: ");
    check(
        Scenario::from_toml("\"\\u001b]0;x\\u0007\" = 1", "t", "t").unwrap_err(),
        "unknown field `\\u{1b}]0;x\\u{7}`",
    );
    check(
        Scenario::from_toml("[reference]\nkind = \"sq\\nuare\"", "t", "t").unwrap_err(),
        "unknown variant `sq\\nuare`",
    );
    check(ScenarioError::Unknown { name: "a\rb".into(), available: String::new() }, "unknown scenario 'a\\rb'");
    assert_eq!(escape_controls("tab\there\u{7f}"), "tab\\there\\u{7f}");
    assert_eq!(escape_controls("plain ±90 °"), "plain ±90 °");
    // names and descriptions with control characters are refused, long names too
    check(
        Scenario::from_toml("name = \"a\\u001bb\"", "t", "t").unwrap_err(),
        "name = \"a\\u{1b}b\" (3 characters): expected a name without control",
    );
    check(Scenario::from_toml("description = \"a\\tb\"", "t", "t").unwrap_err(), "description = \"a\\tb\"");
    let long = format!("name = \"{}\"", "é".repeat(201));
    check(
        Scenario::from_toml(&long, "t", "t").unwrap_err(),
        "(201 characters): expected a name of 1 to 200 characters",
    );
    assert!(Scenario::from_toml(&format!("name = \"{}\"", "é".repeat(200)), "t", "t").is_ok());
    // the default name from a file stem is escaped
    let dir = temp_dir("ctl");
    let path = dir.join("odd\u{1b}name.toml");
    std::fs::write(&path, "duration = 1.0").unwrap();
    assert_eq!(Scenario::load(path.to_str().unwrap()).unwrap().name, "odd\\u{1b}name");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn every_input_is_bounded() {
    let err = |text: &str| Scenario::from_toml(text, "my.toml", "t").unwrap_err().to_string();
    assert_eq!(
        err("[disturbance]\nd2 = 1e308"),
        "scenario my.toml: disturbance.d2 = 1e308: expected a number within ±10000 deg/s²"
    );
    assert!(err("[reference]\nkind = \"sine\"\namplitude = 60\noffset = 40\nfrequency = 1")
        .contains("reference.amplitude = 60: expected |offset| + |amplitude| <= 90 deg (offset = 40)"));
    // the bounds themselves are accepted
    let edge = "duration = 1000.0\ncontrol_period = 1.0\nintegration_step = 0.0001\n\
        [reference]\nkind = \"sine\"\namplitude = 45\noffset = -45\nfrequency = 1000\nphase = -1e6\nstart = 1e6\n\
        [disturbance]\nd1 = 1000\nd2 = -10000\nd3 = -1000\n[uncertainty]\nf1 = 10\ntau = -0.999\n\
        [noise]\nalpha = 10\nq = 10\ndelta = 0\niol_eso_alpha = 10\n\
        [servo]\nposition_limit = 90\ncommand_limit = 90\nrate_limit = 1e5\n\
        [pfc]\nrise_time = 100\n[ndo]\ngains = [1e4, 1e4, 1e4]\n[sdre]\nq = [1e12, 1e12, 1e12]\nr = 1e12\n\
        [iol_eso]\ncontrol_bandwidth = 1e4\nobserver_bandwidth = 1e4\nprefilter_bandwidth = 1e4\n\
        [metrics]\nrecovery_from = 0\nrecovery_band = 180";
    let s = Scenario::from_toml(edge, "t", "t").unwrap();
    assert_eq!(s.substeps() * s.steps(), 10_000_000);
    assert_eq!(Scenario::from_toml("duration = 3600", "t", "t").unwrap().steps(), 360_000);
}

/// `[disturbance] scale = "dynamic-pressure"`: the constants are at Table 1's condition and
/// follow the dynamic pressure (d1 also the airspeed); at Table 1's condition they are the
/// values as written; with a profile or a signal the key is refused with its reason.
#[test]
fn disturbances_scaled_by_dynamic_pressure() {
    let base = "[disturbance]\nd1 = 0.0686\nd2 = 232.0\nd3 = 1.0\nscale = \"dynamic-pressure\"\n";
    let at_table1 = Scenario::from_toml(base, "t", "t").unwrap();
    assert_eq!(at_table1.disturbance, Scenario::load("fig2").unwrap().disturbance);
    // Mach 2 at 20 km: the ICAO standard atmosphere's rho = 0.088910 kg/m^3, a = 295.07 m/s
    // (independent values, to 5 digits): Q = 15 481 Pa, Table 1's Q0 = 293 634 Pa
    let s = Scenario::from_toml(&format!("{base}[flight]\nmach = 2.0\naltitude = 20000.0\n"), "t", "t").unwrap();
    let (rho, v): (f64, f64) = (0.088910, 2.0 * 295.07);
    let (rho0, v0): (f64, f64) = (0.654, 947.6);
    let q_ratio = rho * v * v / (rho0 * v0 * v0);
    assert!((q_ratio - 0.052724).abs() < 1e-5, "{q_ratio}");
    assert!((s.disturbance.d2 / 232.0 / q_ratio - 1.0).abs() < 1e-4, "{:?}", s.disturbance);
    assert!((s.disturbance.d1 / 0.0686 / (q_ratio * v0 / v) - 1.0).abs() < 1e-4, "{:?}", s.disturbance);
    assert_eq!(s.disturbance.d3, 1.0);
    // the file keeps the values as written: loading it again scales once, not twice
    let again = Scenario::from_toml(&s.to_toml(), "t", "t").unwrap();
    assert_eq!(again.disturbance, s.disturbance);
    // fixed (the default): the values as written at any condition
    let fixed = Scenario::from_toml(
        "[disturbance]\nd2 = 232.0\nscale = \"fixed\"\n[flight]\nmach = 2.0\naltitude = 20000.0\n",
        "t",
        "t",
    )
    .unwrap();
    assert_eq!(fixed.disturbance.d2, 232.0);
    assert!(!fixed.to_toml().contains("scale"), "the default is not written");
    let err = |text: &str| Scenario::from_toml(text, "my.toml", "t").unwrap_err().to_string();
    assert_eq!(
        err(&format!("{base}[flight]\nprofile = [[0.0, 3.0, 6000.0], [10.0, 2.0, 15000.0]]\n")),
        "scenario my.toml: disturbance.scale = \"dynamic-pressure\": expected \"fixed\" with a [flight] profile \
         (the scaling holds one flight condition: give [flight] mach and altitude)"
    );
    assert!(err("[disturbance]\nd2 = { kind = \"step\", value = 10.0 }\nscale = \"dynamic-pressure\"\n").contains(
        "disturbance.scale = \"dynamic-pressure\": expected \"fixed\" when a channel is a signal (disturbance.d2"
    ));
    assert!(
        err("[disturbance]\nscale = \"q\"\n").contains("unknown variant `q`, expected `fixed` or `dynamic-pressure`")
    );
    // scaled beyond the channel's bound: named
    assert!(err("[disturbance]\nd2 = 9000.0\nscale = \"dynamic-pressure\"\n[flight]\nmach = 4.0\naltitude = 0.0\n")
        .contains("disturbance.d2 scaled to the flight condition"));
}
