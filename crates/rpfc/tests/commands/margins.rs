//! `rpfc margins` through the real binary, on temporary directories: the output contract,
//! sweeps and corners, `--verify`, requirements and bad input.

use super::support::json;
use std::path::Path;
use std::process::{Command, Output};

fn rpfc(args: &[&str], out: Option<&Path>) -> Output {
    let mut c = Command::new(env!("CARGO_BIN_EXE_rpfc"));
    c.arg("margins").args(args);
    if let Some(dir) = out {
        c.arg("--out").arg(dir);
    }
    c.output().unwrap()
}

fn text(o: &Output) -> (String, String) {
    (String::from_utf8_lossy(&o.stdout).into_owned(), String::from_utf8_lossy(&o.stderr).into_owned())
}

/// No file holds NaN or an infinity.
fn all_finite(dir: &Path) {
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if matches!(p.extension().and_then(|e| e.to_str()), Some("json" | "csv" | "md")) {
            let t = std::fs::read_to_string(&p).unwrap().to_lowercase();
            assert!(!t.contains("nan") && !t.contains("inf"), "{} holds NaN or inf", p.display());
        }
    }
}

#[test]
#[ignore = "slow tier: cargo test --workspace -- --include-ignored runs it (CI does)"]
fn single_point_writes_the_contract_and_shows_the_finding() {
    let tmp = tempfile::tempdir().unwrap();
    let mut dm = std::collections::BTreeMap::new();
    for kind in ["pfc", "pfc-ndo", "sdre"] {
        let dir = tmp.path().join(kind);
        let o = rpfc(&["--scenario", "fig2", "--controller", kind], Some(&dir));
        let (stdout, stderr) = text(&o);
        assert!(o.status.success(), "{stderr}");
        assert!(stdout.contains("phase margin") && stdout.contains("wrote"), "{stdout}");
        for f in [
            "margins.json",
            "loop.json",
            "freq.csv",
            "bode.svg",
            "bode.png",
            "nichols.svg",
            "nichols.png",
            "nyquist.svg",
            "nyquist.png",
            "sensitivity.csv",
            "sensitivity.svg",
            "sensitivity.png",
            "summary.md",
        ] {
            assert!(std::fs::metadata(dir.join(f)).unwrap().len() > 100, "{kind}: {f}");
        }
        let m = json(&dir.join("margins.json"));
        for key in [
            "scenario",
            "controller",
            "alpha",
            "loop",
            "dt",
            "trim_feasible",
            "stable",
            "closed_loop_poles",
            "open_loop_unstable_poles",
            "gain_margin",
            "phase_margin",
            "delay_margin",
            "disk_margin",
            "crossings",
        ] {
            assert!(m.get(key).is_some(), "{kind}: margins.json lacks {key}");
        }
        assert!(m.get("verification").is_none());
        assert_eq!(
            (m["loop"].as_str(), m["dt"].as_f64(), m["alpha"].as_f64()),
            (Some("plant-input"), Some(0.01), Some(0.0))
        );
        assert_eq!((m["trim_feasible"].as_bool(), m["stable"].as_bool()), (Some(true), Some(true)));
        for key in ["lower_db", "lower_frequency_rad_s", "upper_db", "upper_frequency_rad_s"] {
            assert!(m["gain_margin"].get(key).is_some(), "{key}");
        }
        assert_eq!(m["disk_margin"]["gain_db"].as_array().unwrap().len(), 2);
        assert!(m["disk_margin"]["phase_deg"].as_f64().unwrap() > 0.0);
        for c in m["crossings"]["gain"].as_array().unwrap() {
            assert!(c["frequency_rad_s"].is_f64() && c["phase_margin_deg"].is_f64());
        }
        assert!(!m["crossings"]["phase"].as_array().unwrap().is_empty());
        for p in m["closed_loop_poles"].as_array().unwrap() {
            let (re, im) = (p[0].as_f64().unwrap(), p[1].as_f64().unwrap());
            assert!(re.hypot(im) < 1.0);
        }
        // loop.json: a state-space of consistent sizes
        let l = json(&dir.join("loop.json"));
        let n = l["a"].as_array().unwrap().len();
        assert!(n >= 3 && l["a"].as_array().unwrap().iter().all(|r| r.as_array().unwrap().len() == n));
        assert_eq!(l["b"].as_array().unwrap().len(), n);
        assert!(l["b"].as_array().unwrap().iter().all(|r| r.as_array().unwrap().len() == 1));
        assert_eq!(l["c"].as_array().unwrap()[0].as_array().unwrap().len(), n);
        assert_eq!(l["d"], serde_json::json!([[0.0]]));
        assert_eq!(l["dt"], 0.01);
        assert_eq!(l["states"].as_array().unwrap().len(), n);
        // freq.csv: header, 2000 rows from 0.1 rad/s to Nyquist
        let f = std::fs::read_to_string(dir.join("freq.csv")).unwrap();
        let mut lines = f.lines();
        assert_eq!(lines.next(), Some("omega_rad_s,magnitude_db,phase_deg,real,imag"));
        let rows: Vec<Vec<f64>> = lines.map(|l| l.split(',').map(|v| v.parse().unwrap()).collect()).collect();
        assert_eq!(rows.len(), 2000);
        assert_eq!(rows[0][0], 0.1);
        assert!((rows[1999][0] - std::f64::consts::PI / 0.01).abs() < 1e-9);
        assert!(rows.windows(2).all(|w| w[1][0] > w[0][0]));
        for r in &rows {
            assert!((20.0 * r[3].hypot(r[4]).log10() - r[1]).abs() < 1e-9);
        }
        all_finite(&dir);
        dm.insert(kind, m["delay_margin"]["s"].as_f64().unwrap());
        if kind == "pfc-ndo" {
            let pm = m["phase_margin"]["deg"].as_f64().unwrap();
            assert!((pm - 35.0).abs() < 1.0, "PFC + NDO's phase margin on fig2: {pm}");
            assert_eq!(m["open_loop_unstable_poles"], 1);
        }
    }
    // the finding: PFC + NDO's delay margin is under one control period, PFC's and
    // SDRE's are about twice it
    assert!(dm["pfc-ndo"] < 0.010, "{dm:?}");
    assert!(dm["pfc"] > 0.015 && dm["sdre"] > 0.015, "{dm:?}");
}

#[test]
#[ignore = "slow tier: cargo test --workspace -- --include-ignored runs it (CI does)"]
fn sweeps_and_corners() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("sweep");
    let o = rpfc(
        &["--scenario", "nominal", "--controllers", "pfc,pfc-ndo,sdre,iol-eso", "--alpha", "-15:15:5"],
        Some(&dir),
    );
    let (stdout, stderr) = text(&o);
    assert!(o.status.success(), "{stderr}");
    assert!(stdout.contains("| pfc-ndo |"), "{stdout}");
    let csv = std::fs::read_to_string(dir.join("margins.csv")).unwrap();
    let mut lines = csv.lines();
    assert_eq!(
        lines.next(),
        Some("controller,alpha,signs,trim_feasible,stable,gm_lower_db,gm_upper_db,pm_deg,dm_s,disk_alpha,disk_gm_db,disk_pm_deg,crossover_rad_s,loop,pm_over_omega_s,ms_db,mt_db")
    );
    let rows: Vec<&str> = lines.collect();
    assert_eq!(rows.len(), 28);
    assert!(rows.iter().all(|r| r.split(',').count() == 17 && r.contains(",plant-input,")));
    assert!(rows[0].starts_with("pfc,-15,scenario,true,true,"), "{}", rows[0]);
    for f in ["margins.svg", "margins.png", "summary.md"] {
        assert!(dir.join(f).exists(), "{f}");
    }
    all_finite(&dir);
    // corners: 256 + centre, the same bytes on 1 and 2 threads
    let mut outputs = vec![];
    for threads in ["1", "2"] {
        let d = tmp.path().join(format!("box{threads}"));
        let o = rpfc(&["-s", "fig2", "-c", "pfc-ndo", "--alpha", "10", "--corners", "--threads", threads], Some(&d));
        assert!(o.status.success(), "{}", text(&o).1);
        outputs.push(std::fs::read_to_string(d.join("margins.csv")).unwrap());
    }
    assert_eq!(outputs[0], outputs[1]);
    let rows: Vec<&str> = outputs[0].lines().skip(1).collect();
    assert_eq!(rows.len(), 257);
    assert!(rows[0].starts_with("pfc-ndo,10,++++++++,"));
    assert!(rows[256].starts_with("pfc-ndo,10,centre,"));
    let signs: std::collections::BTreeSet<&str> = rows.iter().map(|r| r.split(',').nth(2).unwrap()).collect();
    assert_eq!(signs.len(), 257);
}

#[test]
#[ignore = "slow tier: cargo test --workspace -- --include-ignored runs it (CI does)"]
fn verify_agrees_with_the_margins() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("m2");
    let o = rpfc(&["--scenario", "fig2", "--controller", "pfc-ndo", "--verify"], Some(&dir));
    let (stdout, stderr) = text(&o);
    assert!(o.status.success(), "{stdout}{stderr}");
    let m = json(&dir.join("margins.json"));
    let v = m["verification"].as_array().unwrap();
    assert_eq!(v.len(), 6, "{v:?}");
    for r in v {
        for key in ["perturbation", "factor", "value", "stable"] {
            assert!(r.get(key).is_some(), "{key}");
        }
        assert_eq!(r["stable"], r["predicted_stable"], "{r}");
        assert_eq!(r["stable"].as_bool(), Some(r["factor"].as_f64().unwrap() < 1.0));
    }
}

/// `--verify` at a measurement perturbs that measurement: `nonlinear_margins` names the
/// `[sensor.q]` delay and the gain about the operating point, each bisected beside its
/// linear margin, and the 0.8x / 1.25x runs agree with the linear prediction.
#[test]
fn verify_at_the_q_sensor_perturbs_the_measurement() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("q");
    let o = rpfc(&["-s", "fig2", "-c", "pfc-ndo", "--alpha", "5", "--loop", "q-sensor", "--verify"], Some(&dir));
    let (stdout, stderr) = text(&o);
    assert!(o.status.success(), "{stdout}{stderr}");
    let m = json(&dir.join("margins.json"));
    assert_eq!(m["loop"], "q-sensor");
    let n = &m["nonlinear_margins"];
    assert_eq!(n["perturbation"], "[sensor.q] delay_time + d, gain about the operating point");
    // the printed summary names it too
    assert!(stdout.contains("perturbed: [sensor.q] delay_time + d, gain about the operating point"), "{stdout}");
    for (key, margin) in [
        ("delay_s", &m["delay_margin"]["s"]),
        ("gain_upper_db", &m["gain_margin"]["upper_db"]),
        ("gain_lower_db", &m["gain_margin"]["lower_db"]),
    ] {
        let linear = margin.as_f64().unwrap_or_else(|| panic!("{key}: no linear margin in {m}"));
        assert_eq!(n[key]["linear"].as_f64(), Some(linear), "{key}");
        let nonlinear = n[key]["nonlinear"].as_f64().unwrap_or_else(|| panic!("{key}: {}", n[key]));
        // the bisection's resolution plus its bias (docs/margins.md): within 3 %
        assert!((nonlinear - linear).abs() <= 0.03 * linear.abs(), "{key}: {nonlinear} vs {linear}");
    }
    let v = m["verification"].as_array().unwrap();
    assert_eq!(v.len(), 6, "{v:?}");
    for r in v {
        assert_eq!(r["stable"], r["predicted_stable"], "{r}");
    }
    all_finite(&dir);
}

/// `--loop sensors --verify`: refused before any analysis, one line naming the break
/// points accepted, exit 2, nothing written.
#[test]
fn verify_at_all_sensors_at_once_is_refused() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("s");
    let o = rpfc(&["-s", "fig2", "-c", "pfc-ndo", "--loop", "sensors", "--verify"], Some(&dir));
    let (_, stderr) = text(&o);
    assert_eq!(o.status.code(), Some(2), "{stderr}");
    assert_eq!(stderr.trim_end().lines().count(), 1, "{stderr}");
    assert!(
        stderr.contains("--loop = sensors: --verify expected plant-input, alpha-sensor, q-sensor or delta-sensor")
            && stderr.contains("alpha-sensor|q-sensor|delta-sensor"),
        "{stderr}"
    );
    assert!(!dir.exists(), "{} was written", dir.display());
}

#[test]
#[ignore = "slow tier: cargo test --workspace -- --include-ignored runs it (CI does)"]
fn requirements_pass_and_fail() {
    let tmp = tempfile::tempdir().unwrap();
    let o = rpfc(&["-s", "fig2", "-c", "pfc-ndo", "--require-pm", "30", "--require-gm", "6"], None);
    assert_eq!(o.status.code(), Some(0), "{:?}", text(&o));
    assert!(text(&o).0.contains("PASS"));
    let dir = tmp.path().join("fail");
    let o = rpfc(&["-s", "fig2", "-c", "pfc-ndo", "--require-pm", "45", "--require-dm", "0.01"], Some(&dir));
    assert_eq!(o.status.code(), Some(1), "{:?}", text(&o));
    let summary = std::fs::read_to_string(dir.join("summary.md")).unwrap();
    assert!(
        summary.contains("| pfc-ndo | FAIL | 1 |") && summary.contains("phase margin 35.00 deg < 45 deg"),
        "{summary}"
    );
    // an earlier output is replaced only with --force
    let o = rpfc(&["-s", "fig2", "-c", "pfc"], Some(&dir));
    assert_eq!(o.status.code(), Some(2));
    let o = rpfc(&["-s", "fig2", "-c", "pfc", "--force"], Some(&dir));
    assert_eq!(o.status.code(), Some(0), "{:?}", text(&o));
}

#[test]
fn bad_input_is_one_line_naming_the_option() {
    for (args, expect) in [
        (vec!["-s", "fig2", "--alpha", "100"], "--alpha = 100: expected a number within ±90 deg"),
        (vec!["-s", "fig2", "--alpha", "5:1:1"], "--alpha = 5:1:1: expected"),
        (vec!["-s", "fig2", "--alpha", "abc"], "--alpha = abc: expected"),
        (vec!["-s", "fig2", "--require-gm", "-3"], "--require-gm = -3: expected a number in (0, 100] dB"),
        (vec!["-s", "fig2", "--require-pm", "200"], "--require-pm = 200: expected a number in (0, 180] deg"),
        (vec!["-s", "fig2", "--require-dm", "0"], "--require-dm = 0: expected a number in (0, 10] s"),
        (vec!["-s", "fig2", "--verify", "--alpha", "0:5:5", "-c", "pfc"], "--verify = true: expected one controller"),
        (vec!["-s", "fig2", "-c", "pid"], "invalid value 'pid'"),
        (vec!["-s", "fig9"], "unknown scenario 'fig9'"),
    ] {
        let o = rpfc(&args, None);
        let (_, stderr) = text(&o);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {stderr}");
        assert_eq!(stderr.trim_end().lines().count(), 1, "{args:?}: {stderr}");
        assert!(stderr.contains(expect), "{args:?}: {stderr}");
    }
}

/// The python-control cross-check (`scripts/check_margins.py`), when python3 with
/// python-control is installed; skipped (passes) otherwise: `cargo test` never needs Python.
#[test]
#[ignore = "slow tier: cargo test --workspace -- --include-ignored runs it (CI does)"]
fn python_control_cross_check_when_available() {
    let has = Command::new("python3").args(["-c", "import control, numpy"]).output().is_ok_and(|o| o.status.success());
    if !has {
        eprintln!("skipped: python3 with python-control is not installed");
        return;
    }
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scripts/check_margins.py");
    let tmp = tempfile::tempdir().unwrap();
    for kind in ["pfc", "pfc-ndo", "sdre", "iol-eso"] {
        let dir = tmp.path().join(kind);
        assert!(rpfc(&["-s", "fig2", "-c", kind], Some(&dir)).status.success());
        let o = Command::new("python3").arg(&script).arg(&dir).output().unwrap();
        let (stdout, stderr) = text(&o);
        assert!(o.status.success() && stdout.contains("python-control agrees"), "{kind}: {stdout}{stderr}");
    }
}

/// `[pfc] model_delay` (docs/latency.md): fig2 with 10 ms of plant-input delay is
/// unstable for the paper's PFC + NDO; designed for the delay, the loop is stable with
/// phase and delay margin, and the scenario flies (`rpfc run`) without a limit cycle.
#[test]
#[ignore = "slow tier: cargo test --workspace -- --include-ignored runs it (CI does)"]
fn a_known_delay_restores_the_margins() {
    let tmp = tempfile::tempdir().unwrap();
    let fig2 =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/fig2.toml")).unwrap();
    let write = |name: &str, model_delay: f64| {
        let text = fig2.replacen("[pfc]\n", &format!("[pfc]\nmodel_delay = {model_delay}\n"), 1)
            + "\n[loop]\ninput_delay = 0.01\n";
        let path = tmp.path().join(format!("{name}.toml"));
        std::fs::write(&path, text).unwrap();
        path.to_str().unwrap().to_string()
    };
    let margins = |file: &str, name: &str| {
        let dir = tmp.path().join(name);
        let o = rpfc(&["-s", file, "-c", "pfc-ndo"], Some(&dir));
        assert!(o.status.success(), "{}", text(&o).1);
        json(&dir.join("margins.json"))
    };
    let paper = margins(&write("paper", 0.0), "m-paper");
    let aware = margins(&write("aware", 0.01), "m-aware");
    assert_eq!(paper["stable"].as_bool(), Some(false), "{paper}");
    assert_eq!(aware["stable"].as_bool(), Some(true), "{aware}");
    let pm = aware["phase_margin"]["deg"].as_f64().unwrap();
    let dm = aware["delay_margin"]["s"].as_f64().unwrap();
    assert!(pm > 15.0 && pm > paper["phase_margin"]["deg"].as_f64().unwrap_or(f64::NEG_INFINITY) + 15.0, "PM {pm}");
    assert!(dm > 0.004, "DM {dm}");
    // the scenario flies: no limit cycle, no divergence
    let out = tmp.path().join("run");
    let o = Command::new(env!("CARGO_BIN_EXE_rpfc"))
        .args(["run", "-s", &write("aware", 0.01), "-c", "pfc-ndo", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o).1);
    let m = json(&out.join("metrics.json"));
    assert_eq!(m["diverged"].as_bool(), Some(false));
    assert_eq!(m["limit_cycle"].as_bool(), Some(false), "{m}");
    // a model delay beyond 8 control periods: one line naming the key, exit 2
    let bad = tmp.path().join("bad.toml");
    std::fs::write(&bad, fig2.replacen("[pfc]\n", "[pfc]\nmodel_delay = 0.2\n", 1)).unwrap();
    let o = rpfc(&["-s", bad.to_str().unwrap(), "-c", "pfc-ndo"], None);
    let (_, err) = text(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("pfc.model_delay = 0.2: expected a number in [0, 0.08] s"), "{err}");
}
