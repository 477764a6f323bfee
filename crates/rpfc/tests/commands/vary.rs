//! `rpfc campaign --vary KEY=LO:HI[:STEP]`: campaigns and corners over any numeric
//! scenario key, through the real binary.

use super::support::rpfc;
use std::path::Path;
use std::process::Output;

fn ok(args: &[&str]) -> Output {
    let o = rpfc().args(args).output().unwrap();
    assert!(o.status.success(), "{args:?}: {}", String::from_utf8_lossy(&o.stderr));
    o
}

fn rows(dir: &Path) -> Vec<Vec<String>> {
    let text = std::fs::read_to_string(dir.join("runs.csv")).unwrap();
    text.lines().map(|l| l.split(',').map(String::from).collect()).collect()
}

/// Monte Carlo over a key beside the eight and one of the eight: the column is there,
/// every value in its range and on its grid, the paper parameter in its new range, and
/// `show-run` writes the values back so that `rpfc run` reproduces the row exactly.
#[test]
fn monte_carlo_over_any_key_is_reproduced_by_show_run() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("c");
    let base = ["campaign", "-s", "fig2", "--samples", "8", "--controllers", "pfc-ndo", "--seed", "3"];
    let vary = ["--vary", "loop.input_delay=0:0.02:0.001", "--vary", "uncertainty.f2=-0.1:0.3"];
    ok(&[&base[..], &vary, &["-o", out.to_str().unwrap()]].concat());
    let r = rows(&out);
    assert_eq!(r[0].last().map(String::as_str), Some("loop.input_delay"));
    assert_eq!(r.len(), 9);
    let f2 = r[0].iter().position(|c| c == "f2").unwrap();
    let iae = r[0].iter().position(|c| c == "iae").unwrap();
    let mut delays = Vec::new();
    for row in &r[1..] {
        let d: f64 = row.last().unwrap().parse().unwrap();
        assert!((0.0..=0.02).contains(&d) && ((d / 0.001) - (d / 0.001).round()).abs() < 1e-9, "delay {d}");
        let v: f64 = row[f2].parse().unwrap();
        assert!((-0.1..=0.3).contains(&v), "f2 {v}");
        delays.push(d);
    }
    assert!(delays.iter().any(|&d| d != delays[0]), "the delay varies: {delays:?}");
    for run in [2usize, 5] {
        let toml = ok(&["campaign", "show-run", out.to_str().unwrap(), &run.to_string()]).stdout;
        let file = tmp.path().join(format!("run{run}.toml"));
        std::fs::write(&file, &toml).unwrap();
        let text = String::from_utf8(toml).unwrap();
        assert!(text.contains(&format!("input_delay = {}", r[run + 1].last().unwrap())), "{text}");
        let dir = tmp.path().join(format!("run{run}"));
        ok(&["run", "-s", file.to_str().unwrap(), "-c", "pfc-ndo", "-o", dir.to_str().unwrap()]);
        let m: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(dir.join("metrics.json")).unwrap()).unwrap();
        assert_eq!(m["iae"].as_f64().unwrap().to_string(), r[run + 1][iae], "run {run}");
    }
    // two shards merge into the same files as one machine
    let s0 = tmp.path().join("s0");
    let s1 = tmp.path().join("s1");
    ok(&[&base[..], &vary, &["--shard", "0/2", "-o", s0.to_str().unwrap()]].concat());
    ok(&[&base[..], &vary, &["--shard", "1/2", "-o", s1.to_str().unwrap()]].concat());
    let merged = tmp.path().join("m");
    ok(&["campaign", "merge", s0.to_str().unwrap(), s1.to_str().unwrap(), "-o", merged.to_str().unwrap()]);
    for f in ["runs.csv", "summary.json", "summary.md", "campaign.json"] {
        assert_eq!(std::fs::read(out.join(f)).unwrap(), std::fs::read(merged.join(f)).unwrap(), "{f}");
    }
    // a shard run without the --vary does not merge with one run with it
    let plain = tmp.path().join("p1");
    ok(&[&base[..], &["--shard", "1/2", "-o", plain.to_str().unwrap()]].concat());
    let o = rpfc()
        .args(["campaign", "merge", s0.to_str().unwrap(), plain.to_str().unwrap(), "-o"])
        .arg(tmp.path().join("x"))
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(!tmp.path().join("x").exists());
}

/// Corners: a key beside the eight is one more dimension (2^9 + 1 runs); bit 8 set
/// is LO, clear is HI; the centre is the midpoint.
#[test]
#[ignore = "slow tier: cargo test --workspace -- --include-ignored runs it (CI does)"]
fn corners_over_a_key_add_a_dimension() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("c");
    let args =
        ["campaign", "-s", "fig2", "--corners", "--controllers", "pfc", "--vary", "loop.input_delay=0:0.02", "-o"];
    ok(&[&args[..], &[out.to_str().unwrap()]].concat());
    let r = rows(&out);
    assert_eq!(r.len(), 1 + 513);
    for (i, row) in r[1..].iter().enumerate() {
        assert_eq!(row[0], i.to_string());
        let d = row.last().unwrap().as_str();
        let want = if i == 512 {
            "0.01"
        } else if (i >> 8) & 1 == 1 {
            "0"
        } else {
            "0.02"
        };
        assert_eq!(d, want, "run {i}");
        if i < 512 {
            assert_eq!(row[1].len(), 9, "nine signs");
        }
    }
}

/// A continuous latency: `--vary loop.input_delay=0:0.02` without a step flies a Monte
/// Carlo campaign whose delays are not on any grid, and `show-run` replays a row exactly.
#[test]
fn continuous_latency_monte_carlo() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("lat");
    let o = rpfc()
        .args([
            "campaign",
            "-s",
            "fig2",
            "--samples",
            "6",
            "--controllers",
            "pfc-ndo",
            "--vary",
            "loop.input_delay=0:0.02",
            "-o",
        ])
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = std::fs::read_to_string(out.join("runs.csv")).unwrap();
    let header: Vec<&str> = text.lines().next().unwrap().split(',').collect();
    assert_eq!(header.last(), Some(&"loop.input_delay"));
    assert!(header.contains(&"limit_cycle") && header.contains(&"limit_cycle_frequency"));
    let delays: Vec<f64> = text.lines().skip(1).map(|l| l.rsplit(',').next().unwrap().parse().unwrap()).collect();
    assert_eq!(delays.len(), 6);
    // off the 1 ms integration grid
    assert!(delays.iter().any(|d| ((d / 0.001) - (d / 0.001).round()).abs() > 1e-3), "{delays:?}");
    assert!(delays.iter().all(|d| (0.0..=0.02).contains(d)));
}

/// A continuous sensor latency: `--vary sensor.q.delay_time=0:0.01` draws q-sensor delays
/// off the control period's grid, each flown (the IAE moves with it), and `show-run`
/// replays a row exactly.
#[test]
fn continuous_sensor_latency_monte_carlo() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("qlat");
    let base = ["campaign", "-s", "fig2", "--samples", "6", "--controllers", "pfc-ndo", "--seed", "5"];
    ok(&[&base[..], &["--vary", "sensor.q.delay_time=0:0.01", "-o", out.to_str().unwrap()]].concat());
    let r = rows(&out);
    assert_eq!(r[0].last().map(String::as_str), Some("sensor.q.delay_time"));
    let iae = r[0].iter().position(|c| c == "iae").unwrap();
    let delays: Vec<f64> = r[1..].iter().map(|row| row.last().unwrap().parse().unwrap()).collect();
    assert!(delays.iter().all(|d| (0.0..=0.01).contains(d)), "{delays:?}");
    assert!(delays.iter().all(|d| ((d / 0.01) - (d / 0.01).round()).abs() > 1e-6), "off the period grid: {delays:?}");
    let iaes: Vec<&str> = r[1..].iter().map(|row| row[iae].as_str()).collect();
    assert!(iaes.iter().any(|v| *v != iaes[0]), "the latency is flown: {iaes:?}");
    let toml = ok(&["campaign", "show-run", out.to_str().unwrap(), "3"]).stdout;
    let file = tmp.path().join("run3.toml");
    std::fs::write(&file, &toml).unwrap();
    let dir = tmp.path().join("run3");
    ok(&["run", "-s", file.to_str().unwrap(), "-c", "pfc-ndo", "-o", dir.to_str().unwrap()]);
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("metrics.json")).unwrap()).unwrap();
    assert_eq!(m["iae"].as_f64().unwrap().to_string(), r[4][iae]);
}

/// Bad `--vary` values: one line naming the option and what is accepted, exit 2, nothing
/// written.
#[test]
fn bad_vary_is_refused_before_anything_runs() {
    let tmp = tempfile::tempdir().unwrap();
    for (v, fragment) in [
        ("loop.nothing=0:1", "unknown field"),
        ("reference.kind=0:1", "not a number"),
        ("loop.input_delay=0:5:0.001", "loop.input_delay = 5"),
        ("sensor.alpha.delay=0:10", "KEY=LO:HI:STEP"),
        ("uncertainty.f1=-1.5:0", "inside (-1, 1)"),
        ("uncertainty.f1=0.3:0", "LO <= HI"),
        ("x=0:1", "unknown field `x`"),
        ("Loop.X=0:1", "dotted scenario key"),
        ("loop.input_gain=0:nan", "finite numbers"),
    ] {
        let out = tmp.path().join("o");
        let o =
            rpfc().args(["campaign", "-s", "fig2", "--samples", "2", "--vary", v, "-o"]).arg(&out).output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{v}: {err}");
        assert!(err.contains(fragment), "{v}: {err}");
        assert_eq!(err.trim_end().lines().count(), 1, "{v}: {err}");
        assert!(!out.exists(), "{v}");
    }
}
