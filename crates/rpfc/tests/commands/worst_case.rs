//! `rpfc worst-case` on the real binary: an interior worst case that the corners miss
//! (checked by a dense grid), the worst point re-flown and re-analysed from worst.toml,
//! determinism, bad input.

use super::support::{json, rpfc};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn temp_dir(name: &str) -> PathBuf {
    super::support::temp_dir("wc", name)
}

fn run(args: &[&str], out: &Path) -> Output {
    rpfc().args(args).arg("--out").arg(out).arg("--force").output().unwrap()
}

/// `(phase, value)` of every evaluation with a value.
fn history(out: &Path) -> Vec<(String, f64, Vec<f64>)> {
    let text = std::fs::read_to_string(out.join("history.csv")).unwrap();
    let mut lines = text.lines();
    assert!(lines.next().unwrap().starts_with("evaluation,phase,value,status,uncertainty.f1,"));
    lines
        .filter_map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            let x = f[4..].iter().map(|v| v.parse().unwrap()).collect();
            f[2].parse().ok().map(|v| (f[1].to_string(), v, x))
        })
        .collect()
}

/// A sine moment disturbance on the nominal plant, no other uncertainty: the IAE of
/// PFC + NDO holding alpha = 0 against its frequency rises from the NDO's rejection at low
/// frequency to a peak and falls where the airframe filters it out. The box is that one
/// frequency.
const RESONANCE: &str = r#"name = "resonance"
description = "a sine moment disturbance on the nominal plant"
duration = 4.0
[reference]
kind = "constant"
value = 0.0
[uncertainty]
f1 = 0.0
b1 = 0.0
f2 = 0.0
b2 = 0.0
tau = 0.0
[disturbance]
d1 = 0.0
d2 = { kind = "sine", amplitude = 150.0, frequency = 1.0 }
d3 = 0.0
[noise]
alpha = 0.0
q = 0.0
delta = 0.0
"#;

const LO: f64 = 0.2;
const HI: f64 = 12.0;

#[test]
fn finds_an_interior_worst_case_that_the_corners_miss() {
    let dir = temp_dir("interior");
    let sc = dir.join("resonance.toml");
    std::fs::write(&sc, RESONANCE).unwrap();
    let sc = sc.to_str().unwrap();

    // the dense grid: rpfc verify over every 0.05 Hz of the range
    let reqs = dir.join("grid.toml");
    std::fs::write(
        &reqs,
        format!("[[requirement]]\nname = \"iae\"\nmetric = \"iae\"\nbound = \"<= 1000 deg s\"\nconditions = {{ vary = [\"disturbance.d2.frequency={LO}:{HI}:0.05\"] }}\n"),
    )
    .unwrap();
    let grid_dir = dir.join("grid");
    let o = rpfc().arg("verify").arg(&reqs).args(["-s", sc, "-c", "pfc-ndo", "--out"]).arg(&grid_dir).output().unwrap();
    assert_eq!(o.status.code(), Some(0), "{}", String::from_utf8_lossy(&o.stderr));
    let grid: Vec<(f64, f64)> = std::fs::read_to_string(grid_dir.join("matrix.csv"))
        .unwrap()
        .lines()
        .skip(1)
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            let freq = f[3].trim_start_matches("plant=scenario disturbance.d2.frequency=").parse().unwrap();
            (freq, f[4].parse().unwrap())
        })
        .collect();
    assert_eq!(grid.len(), 237);
    let (f_star, g_max) = grid.iter().copied().fold((0.0, f64::NEG_INFINITY), |a, b| if b.1 > a.1 { b } else { a });
    let ends = grid[0].1.max(grid[grid.len() - 1].1);
    assert!(f_star > LO + 0.5 && f_star < HI - 0.5, "the grid's maximum is interior: {f_star} Hz");
    assert!(ends < 0.9 * g_max, "the ends ({ends}) are well below the interior peak ({g_max} at {f_star} Hz)");

    // the search
    let wc = dir.join("wc");
    let vary = format!("disturbance.d2.frequency={LO}:{HI}");
    let args = ["worst-case", "-s", sc, "-c", "pfc-ndo", "--metric", "iae", "--vary", &vary, "--evaluations", "80"];
    let o = run(&args, &wc);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let h = history(&wc);
    let worst = h.iter().map(|p| p.1).fold(f64::NEG_INFINITY, f64::max);
    let corners = h.iter().filter(|p| p.0 == "corner").map(|p| p.1).fold(f64::NEG_INFINITY, f64::max);
    assert_eq!(h.iter().filter(|p| p.0 == "corner").count(), 2);
    assert!(worst >= 0.99 * g_max, "found {worst}, the grid's maximum {g_max} at {f_star} Hz");
    assert!(corners < 0.99 * g_max, "the corners ({corners}) miss it");
    assert!(h.len() <= 80);

    // worst.toml flies the worst point
    let r = dir.join("r");
    let o =
        rpfc().args(["run", "-c", "pfc-ndo", "-s"]).arg(wc.join("worst.toml")).arg("--out").arg(&r).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(json(&r.join("metrics.json"))["iae"].as_f64().unwrap(), worst);
    let summary = std::fs::read_to_string(wc.join("summary.md")).unwrap();
    assert!(summary.contains("| worst found |") && summary.contains("| worst corner |"), "{summary}");
    for f in ["line.svg", "line.png"] {
        assert!(std::fs::metadata(wc.join(f)).unwrap().len() > 1000, "{f}");
    }

    // deterministic whatever the threads
    let wc2 = dir.join("wc2");
    let mut args2 = args.to_vec();
    args2.extend(["--threads", "1"]);
    let o = run(&args2, &wc2);
    assert!(o.status.success());
    for f in ["history.csv", "worst.toml", "summary.md", "line.svg"] {
        assert_eq!(std::fs::read(wc.join(f)).unwrap(), std::fs::read(wc2.join(f)).unwrap(), "{f}");
    }
}

#[test]
#[ignore = "slow tier: cargo test --workspace -- --include-ignored runs it (CI does)"]
fn the_worst_delay_margin_is_reanalysed_from_worst_toml() {
    let dir = temp_dir("dm");
    let wc = dir.join("wc");
    let o = run(
        &[
            "worst-case",
            "-s",
            "fig2",
            "-c",
            "pfc-ndo",
            "--metric",
            "dm",
            "--evaluations",
            "330",
            "--starts",
            "1",
            "--line-points",
            "5",
        ],
        &wc,
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let h = history(&wc);
    let worst = h.iter().map(|p| p.1).fold(f64::INFINITY, f64::min);
    let corner = h.iter().filter(|p| p.0 == "corner").map(|p| p.1).fold(f64::INFINITY, f64::min);
    assert!(worst <= corner);
    // every point inside the box
    let b = [0.3, 0.3, 0.3, 0.3, 0.1, 0.0686, 232.0, 1.0];
    assert!(h.iter().all(|p| p.2.iter().zip(b).all(|(x, b)| x.abs() <= b * (1.0 + 1e-12))));
    let m = dir.join("m");
    let o = rpfc()
        .args(["margins", "-c", "pfc-ndo", "--alpha", "0", "-s"])
        .arg(wc.join("worst.toml"))
        .arg("--out")
        .arg(&m)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(json(&m.join("margins.json"))["delay_margin"]["s"].as_f64().unwrap(), worst);
}

/// `--alpha LO:HI`: the command level is a dimension of the box (the last column of
/// history.csv, key `alpha`); the worst point's level and plant re-analysed from
/// worst.toml give its value, and it is no better than the worst corner (whose corners
/// include both ends of the level's range).
#[test]
#[ignore = "slow tier: cargo test --workspace -- --include-ignored runs it (CI does)"]
fn the_command_level_is_a_dimension_of_the_search() {
    let dir = temp_dir("alpha");
    let wc = dir.join("wc");
    let args = ["worst-case", "-s", "fig2", "-c", "pfc-ndo", "--metric", "pm", "--alpha", "0:10"];
    let o = run(&[&args[..], &["--evaluations", "640", "--starts", "1", "--line-points", "3"]].concat(), &wc);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = std::fs::read_to_string(wc.join("history.csv")).unwrap();
    assert!(text.lines().next().unwrap().ends_with(",disturbance.d3,alpha"), "{}", text.lines().next().unwrap());
    let h = history(&wc);
    assert!(h.iter().all(|p| p.2.len() == 9 && (0.0..=10.0).contains(&p.2[8])));
    let corners: Vec<&(String, f64, Vec<f64>)> = h.iter().filter(|p| p.0 == "corner").collect();
    assert_eq!(corners.len(), 512);
    assert!(corners.iter().any(|p| p.2[8] == 0.0) && corners.iter().any(|p| p.2[8] == 10.0));
    let worst = h.iter().min_by(|a, b| a.1.total_cmp(&b.1)).unwrap();
    let corner = corners.iter().map(|p| p.1).fold(f64::INFINITY, f64::min);
    assert!(worst.1 <= corner);
    // the level re-analysed is the command worst.toml names: the worst's, to 1e-9 deg
    let toml = std::fs::read_to_string(wc.join("worst.toml")).unwrap();
    let line = toml.lines().nth(1).unwrap();
    let level = line.split("--alpha ").nth(1).and_then(|r| r.split(' ').next()).unwrap().to_string();
    assert!((level.parse::<f64>().unwrap() - worst.2[8]).abs() <= 1e-9, "{line} vs {}", worst.2[8]);
    let m = dir.join("m");
    let o = rpfc()
        .args(["margins", "-c", "pfc-ndo", "--alpha", &level, "-s"])
        .arg(wc.join("worst.toml"))
        .arg("--out")
        .arg(&m)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(json(&m.join("margins.json"))["phase_margin"]["deg"].as_f64().unwrap(), worst.1);
}

#[test]
fn bad_input_exits_2_and_writes_nothing() {
    let dir = temp_dir("bad");
    for (args, expect) in [
        (vec!["--metric", "dmm"], "--metric = \"dmm\": expected one of gm,"),
        (vec!["--metric", "iae", "--at", "q-sensor"], "--at = \"q-sensor\": expected no break point"),
        (vec!["--metric", "dm", "--vary", "no.such=0:1"], "--vary"),
        (vec!["--metric", "dm", "--evaluations", "0"], "--evaluations = 0: expected 1 to 1000000"),
        (vec!["--metric", "dm", "--time", "-1"], "--time = -1: expected"),
        (vec!["--metric", "dm", "--alpha", "10:2"], "--alpha = 10:2: expected a number A or a range LO:HI (deg)"),
        (vec!["--metric", "dm", "--alpha", "0:95"], "--alpha = 0:95: expected"),
    ] {
        let out = dir.join("x");
        let mut all = vec!["worst-case", "-s", "fig2", "-c", "pfc-ndo"];
        all.extend(args.iter());
        let o = rpfc().args(&all).arg("--out").arg(&out).output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(expect), "{args:?}: {err}");
        assert_eq!(err.trim_end().lines().count(), 1, "{err}");
        assert!(!out.exists());
    }
}

/// The temporary directory of a staged output under `dir`, once it appears.
fn wait_for_temporary(dir: &Path) {
    let start = std::time::Instant::now();
    while !std::fs::read_dir(dir).unwrap().flatten().any(|e| e.file_name().to_string_lossy().starts_with(".rpfc-tmp")) {
        assert!(start.elapsed() < std::time::Duration::from_secs(60), "no temporary directory appeared");
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
}

/// Ctrl-C (SIGINT) stops a search that would run for hours: exit 130, the best point so
/// far written whole (the corners are always evaluated before a stop is heard), nothing
/// temporary left behind.
#[test]
#[ignore = "slow tier: cargo test --workspace -- --include-ignored runs it (CI does)"]
fn sigint_keeps_the_best_point_so_far() {
    let dir = temp_dir("sigint");
    let child = rpfc()
        .args(["worst-case", "-s", "fig2", "-c", "pfc-ndo", "--metric", "dm", "--evaluations", "100000", "--out"])
        .arg(dir.join("wc"))
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    wait_for_temporary(&dir);
    std::thread::sleep(std::time::Duration::from_millis(300));
    assert!(Command::new("kill").arg("-INT").arg(child.id().to_string()).status().unwrap().success());
    let o = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(130), "{err}");
    assert!(err.contains("stopped: the best point so far was written"), "{err}");
    let h = history(&dir.join("wc"));
    assert!(h.len() >= 257 && h.len() < 100000, "{} evaluations", h.len());
    let worst = h.iter().map(|p| p.1).fold(f64::INFINITY, f64::min);
    let summary = std::fs::read_to_string(dir.join("wc/summary.md")).unwrap();
    assert!(summary.contains("ended by a stop request (the best point so far)"), "{summary}");
    assert!(dir.join("wc/worst.toml").is_file());
    // worst.toml flies the worst point of history.csv
    let m = rpfc()
        .args(["margins", "-s"])
        .arg(dir.join("wc/worst.toml"))
        .args(["-c", "pfc-ndo", "--alpha", "0", "--out"])
        .arg(dir.join("m"))
        .output()
        .unwrap();
    assert!(m.status.success(), "{}", String::from_utf8_lossy(&m.stderr));
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("m/margins.json")).unwrap()).unwrap();
    let dm = json["delay_margin"]["s"].as_f64().unwrap();
    assert!((dm - worst).abs() <= 1e-9 * worst.abs().max(1e-12), "{dm} vs {worst}");
    let left: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .flatten()
        .filter(|e| e.file_name().to_string_lossy().starts_with(".rpfc"))
        .collect();
    assert!(left.is_empty(), "{left:?}");
    let _ = std::fs::remove_dir_all(&dir);
}
