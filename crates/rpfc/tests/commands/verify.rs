//! `rpfc verify` on the real binary: cells checked against independent numbers (the
//! margins command's files, `rpfc run`'s metrics), exit codes, determinism, bad files.

use super::support::{json, rpfc, tree_of};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn temp_dir(name: &str) -> PathBuf {
    super::support::temp_dir("verify", name)
}

fn verify(dir: &Path, reqs: &str, extra: &[&str]) -> (Output, PathBuf) {
    let file = dir.join("reqs.toml");
    std::fs::write(&file, reqs).unwrap();
    let out = dir.join("ver");
    let o = rpfc()
        .arg("verify")
        .arg(&file)
        .args(["-s", "fig2", "-c", "pfc-ndo", "--force", "--out"])
        .arg(&out)
        .args(extra)
        .output()
        .unwrap();
    (o, out)
}

/// The matrix as (requirement, condition) -> (value, margin, pass).
fn matrix(out: &Path) -> Vec<Vec<String>> {
    let text = std::fs::read_to_string(out.join("matrix.csv")).unwrap();
    let mut lines = text.lines();
    assert_eq!(lines.next().unwrap(), "requirement,metric,bound,condition,value,margin_to_bound,pass");
    lines.map(|l| l.split(',').map(str::to_string).collect()).collect()
}

#[test]
fn cells_match_the_margins_and_run_commands_and_fail_with_exit_1() {
    let dir = temp_dir("known");
    // independent numbers: `rpfc margins` at one point, `rpfc run` of the scenario
    let m = dir.join("m");
    let st = rpfc().args(["margins", "-s", "fig2", "-c", "pfc-ndo", "--alpha", "5", "--out"]).arg(&m).output().unwrap();
    assert!(st.status.success(), "{}", String::from_utf8_lossy(&st.stderr));
    let mj = json(&m.join("margins.json"));
    let pm = mj["phase_margin"]["deg"].as_f64().unwrap();
    let dm_ms = mj["delay_margin"]["s"].as_f64().unwrap() * 1e3;
    let r = dir.join("r");
    let st = rpfc().args(["run", "-s", "fig2", "-c", "pfc-ndo", "--out"]).arg(&r).output().unwrap();
    assert!(st.status.success());
    let iae = json(&r.join("metrics.json"))["iae"].as_f64().unwrap();

    let reqs = format!(
        r#"[conditions]
plants = ["scenario"]
alpha = [5.0]

[[requirement]]
name = "pm-pass"
metric = "pm"
bound = ">= {lo}"

[[requirement]]
name = "dm-fail"
metric = "dm"
bound = ">= {hi} ms"

[[requirement]]
name = "iae-fail"
metric = "iae"
bound = "<= {iae_lo} deg s"
conditions = {{ alpha = [] }}
"#,
        lo = pm - 1.0,
        hi = dm_ms + 0.5,
        iae_lo = iae * 0.9
    );
    // an empty alpha list is a bad file: exit 2, nothing written
    let (o, out) = verify(&dir, &reqs, &[]);
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("requirement[2].conditions.alpha = 0 values: expected 1 to 1000 values"), "{err}");
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(!out.exists());

    // the scenario's own reference for the run metric
    let reqs = reqs
        .replace("conditions = { alpha = [] }\n", "conditions = { plants = [\"scenario\"] }\n")
        .replace("[conditions]\nplants = [\"scenario\"]\nalpha = [5.0]\n", "[conditions]\nplants = [\"scenario\"]\n");
    let reqs = reqs
        .replace("metric = \"pm\"\n", "metric = \"pm\"\nconditions = { alpha = [5.0] }\n")
        .replace("metric = \"dm\"\n", "metric = \"dm\"\nconditions = { alpha = [5.0] }\n");
    let (o, out) = verify(&dir, &reqs, &[]);
    assert_eq!(o.status.code(), Some(1), "{}", String::from_utf8_lossy(&o.stderr));
    let rows = matrix(&out);
    assert_eq!(rows.len(), 3);
    let (pm_row, dm_row, iae_row) = (&rows[0], &rows[1], &rows[2]);
    assert_eq!(&pm_row[..4], ["pm-pass", "pm@plant-input", &format!(">= {} deg", pm - 1.0), "alpha=5 plant=scenario"]);
    assert!((pm_row[4].parse::<f64>().unwrap() - pm).abs() < 1e-6 * pm, "{pm_row:?} vs {pm}");
    assert!((pm_row[5].parse::<f64>().unwrap() - 1.0).abs() < 1e-6);
    assert_eq!(pm_row[6], "PASS");
    assert!((dm_row[4].parse::<f64>().unwrap() - dm_ms).abs() < 1e-6 * dm_ms, "{dm_row:?} vs {dm_ms}");
    assert!((dm_row[5].parse::<f64>().unwrap() + 0.5).abs() < 1e-6);
    assert_eq!(dm_row[6], "FAIL");
    assert_eq!(iae_row[3], "plant=scenario");
    assert!((iae_row[4].parse::<f64>().unwrap() - iae).abs() < 1e-6 * iae, "{iae_row:?} vs {iae}");
    assert_eq!(iae_row[6], "FAIL");

    // each failing cell's scenario file reproduces it
    let html = std::fs::read_to_string(out.join("index.html")).unwrap();
    let first_fail = html.find("FAIL</td>").unwrap();
    assert!(first_fail < html.find("PASS</td>").unwrap(), "failing cells first");
    let cases: Vec<PathBuf> = std::fs::read_dir(out.join("cases")).unwrap().map(|e| e.unwrap().path()).collect();
    assert_eq!(cases.len(), 2, "{cases:?}");
    for case in cases {
        let name = case.file_name().unwrap().to_string_lossy().to_string();
        assert!(html.contains(&format!("href=\"cases/{name}\"")), "{name}");
        let text = std::fs::read_to_string(&case).unwrap();
        if text.contains("alpha=5") {
            let mm = dir.join("mm");
            let st = rpfc()
                .args(["margins", "-c", "pfc-ndo", "--alpha", "5", "--force", "-s"])
                .arg(&case)
                .arg("--out")
                .arg(&mm)
                .output()
                .unwrap();
            assert!(st.status.success(), "{}", String::from_utf8_lossy(&st.stderr));
            assert_eq!(json(&mm.join("margins.json"))["delay_margin"], mj["delay_margin"]);
        } else {
            let rr = dir.join("rr");
            let st = rpfc()
                .args(["run", "-c", "pfc-ndo", "--force", "-s"])
                .arg(&case)
                .arg("--out")
                .arg(&rr)
                .output()
                .unwrap();
            assert!(st.status.success(), "{}", String::from_utf8_lossy(&st.stderr));
            assert_eq!(json(&rr.join("metrics.json"))["iae"].as_f64().unwrap(), iae);
        }
    }
    let rj = json(&out.join("requirements.json"));
    assert_eq!((rj["pass"].as_bool(), rj["failing"].as_u64(), rj["cells"].as_u64()), (Some(false), Some(2), Some(3)));
    assert_eq!(rj["requirements"][1]["metric_name"], "dm@plant-input");
    let digest = rj["digests"]["matrix.csv"].as_str().unwrap().to_string();
    assert_eq!(digest.len(), 64);

    // all passing: exit 0, no case files
    let passing =
        reqs.replace(&format!(">= {} ms", dm_ms + 0.5), ">= 1 ms").replace(&format!("<= {}", iae * 0.9), "<= 100");
    let (o, out) = verify(&dir, &passing, &[]);
    assert_eq!(o.status.code(), Some(0), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(matrix(&out).iter().all(|r| r[6] == "PASS"));
    assert!(!out.join("cases").exists());
}

#[test]
#[ignore = "slow tier: cargo test --workspace -- --include-ignored runs it (CI does)"]
fn corners_match_the_margins_sweep() {
    let dir = temp_dir("corners");
    let m = dir.join("m");
    let st = rpfc()
        .args(["margins", "-s", "fig2", "-c", "pfc-ndo", "--corners", "--alpha", "5", "--out"])
        .arg(&m)
        .output()
        .unwrap();
    assert!(st.status.success());
    let sweep = std::fs::read_to_string(m.join("margins.csv")).unwrap();
    let reqs = "[[requirement]]\nname = \"pm\"\nmetric = \"pm\"\nbound = \">= 30 deg\"\nconditions = { plants = [\"corners\"], alpha = [5.0] }\n";
    let (o, out) = verify(&dir, reqs, &[]);
    assert_eq!(o.status.code(), Some(0), "{}", String::from_utf8_lossy(&o.stderr));
    let rows = matrix(&out);
    assert_eq!(rows.len(), 257);
    for (line, row) in sweep.lines().skip(1).zip(&rows) {
        let f: Vec<&str> = line.split(',').collect();
        let signs = if f[2] == "centre" { "centre".to_string() } else { f[2].to_string() };
        assert_eq!(row[3], format!("alpha=5 plant={signs}"));
        let pm: f64 = f[7].parse().unwrap();
        assert!((row[4].parse::<f64>().unwrap() - pm).abs() < 1e-6 * pm, "{row:?} vs {line}");
    }
}

/// `margins --require-gm/-pm/-dm` are shorthands of the requirement type: the same
/// thresholds written as a requirements file give the same verdict on the same cases
/// (exit code, and which cases fail).
#[test]
#[ignore = "slow tier: cargo test --workspace -- --include-ignored runs it (CI does)"]
fn margins_shorthands_and_the_equivalent_file_agree() {
    let dir = temp_dir("shorthand");
    let m = dir.join("m");
    let st = rpfc()
        .args(["margins", "-s", "fig2", "-c", "pfc-ndo", "--corners", "--alpha", "0:10:10"])
        .args(["--require-gm", "9.5", "--require-pm", "40", "--require-dm", "0.011", "--out"])
        .arg(&m)
        .output()
        .unwrap();
    assert_eq!(st.status.code(), Some(1), "{}", String::from_utf8_lossy(&st.stderr));
    let summary = std::fs::read_to_string(m.join("summary.md")).unwrap();
    let failing: usize = summary
        .lines()
        .find_map(|l| l.strip_prefix("| pfc-ndo | FAIL | "))
        .and_then(|l| l.split(' ').next())
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("{summary}"));
    // the thresholds split the 514 cases (else the comparison would prove little)
    assert!(failing > 10 && failing < 504, "{failing}");
    let reqs = "[conditions]\nplants = [\"corners\"]\nalpha = [0.0, 10.0]\n\n[[requirement]]\nname = \"gm-lower\"\nmetric = \"gm_lower\"\nbound = \">= 9.5 dB\"\n\n[[requirement]]\nname = \"gm-upper\"\nmetric = \"gm_upper\"\nbound = \">= 9.5 dB\"\n\n[[requirement]]\nname = \"pm\"\nmetric = \"pm\"\nbound = \">= 40 deg\"\n\n[[requirement]]\nname = \"dm\"\nmetric = \"dm\"\nbound = \">= 11 ms\"\n";
    let (o, out) = verify(&dir, reqs, &[]);
    assert_eq!(o.status.code(), Some(1), "{}", String::from_utf8_lossy(&o.stderr));
    let rows = matrix(&out);
    assert_eq!(rows.len(), 4 * 514);
    let mut failed: Vec<&str> = rows.iter().filter(|r| r[6] == "FAIL").map(|r| r[3].as_str()).collect();
    failed.sort_unstable();
    failed.dedup();
    assert_eq!(failed.len(), failing);
    // and case by case: each failing case of the sweep (margins.csv) is a failing condition
    let sweep = std::fs::read_to_string(m.join("margins.csv")).unwrap();
    let by_margins: Vec<String> = sweep
        .lines()
        .skip(1)
        .filter_map(|line| {
            let f: Vec<&str> = line.split(',').collect();
            let v = |k: usize| f[k].parse::<f64>().unwrap();
            let fails = -v(5) < 9.5 || v(6) < 9.5 || v(7) < 40.0 || v(8) < 0.011;
            fails.then(|| format!("alpha={} plant={}", f[1], f[2]))
        })
        .collect();
    let mut by_margins: Vec<&str> = by_margins.iter().map(String::as_str).collect();
    by_margins.sort_unstable();
    assert_eq!(failed, by_margins);
}

#[test]
fn output_is_byte_identical_whatever_the_threads() {
    let dir = temp_dir("determinism");
    let reqs = r#"[conditions]
plants = ["nominal", "monte-carlo"]
samples = 3
alpha = [2.0]
vary = ["loop.input_delay=0:0.004"]
envelope = { mach = [3.5], altitude = [5000.0] }

[[requirement]]
name = "dm"
metric = "dm"
at = "alpha-sensor"
bound = ">= 12 ms"

[[requirement]]
name = "offset-p95"
metric = "offset"
bound = "<= 0.05 deg"
over = "p95"
conditions = { noise_seeds = [1, 2] }

[[requirement]]
name = "overshoot"
metric = "overshoot"
bound = "<= 20 %"
"#;
    let (a, out_a) = verify(&dir, reqs, &["--threads", "1"]);
    assert!(matches!(a.status.code(), Some(0 | 1)), "{}", String::from_utf8_lossy(&a.stderr));
    let keep = dir.join("ver1");
    std::fs::rename(&out_a, &keep).unwrap();
    let (b, out_b) = verify(&dir, reqs, &["--threads", "2"]);
    assert_eq!(a.status.code(), b.status.code());
    let files = |d: &Path| {
        let mut v: Vec<(String, Vec<u8>)> = vec![];
        let mut stack = vec![d.to_path_buf()];
        while let Some(p) = stack.pop() {
            for e in std::fs::read_dir(&p).unwrap() {
                let e = e.unwrap().path();
                if e.is_dir() {
                    stack.push(e);
                } else if !e.file_name().unwrap().to_string_lossy().starts_with('.') {
                    v.push((e.strip_prefix(d).unwrap().to_string_lossy().to_string(), std::fs::read(&e).unwrap()));
                }
            }
        }
        v.sort();
        v
    };
    assert_eq!(files(&keep), files(&out_b));
    let rows = matrix(&out_b);
    // dm: (nominal + 3 draws) x 2 delays at the scenario's condition, and at the envelope point's nominal plant x 2
    assert_eq!(rows.iter().filter(|r| r[0] == "dm").count(), 10);
    assert!(rows.iter().any(|r| r[3] == "alpha=2 mach=3.5 altitude=5000 plant=nominal loop.input_delay=0.004"));
    assert!(rows.iter().any(|r| r[3] == "alpha=2 plant=mc2 loop.input_delay=0"));
    let p95: Vec<_> = rows.iter().filter(|r| r[0] == "offset-p95").collect();
    assert_eq!(p95.len(), 1);
    assert_eq!(p95[0][3], "p95 of 20 conditions");
    // overshoot at alpha = 2: a step from 0
    assert!(rows.iter().filter(|r| r[0] == "overshoot").all(|r| !r[4].is_empty()));
}

#[test]
fn bad_files_exit_2_with_one_line_naming_the_field() {
    let dir = temp_dir("bad");
    let good = "[[requirement]]\nname = \"pm\"\nmetric = \"pm\"\nbound = \">= 45 deg\"\n";
    for (text, expect) in [
        (good.replace("45 deg", "45 parsecs"), "requirement[0].bound = \">= 45 parsecs\": expected"),
        (good.replace("\"pm\"\nbound", "\"phase\"\nbound"), "requirement[0].metric = \"phase\": expected one of gm"),
        (format!("{good}speed = 3\n"), "line 5: unknown field `speed`"),
        (format!("{good}conditions = {{ vary = [\"loop.input_delay=0:-1\"] }}\n"), "requirement[0].conditions.vary[0]"),
        (format!("{good}conditions = {{ vary = [\"no.such_key=0:1\"] }}\n"), "requirement[0].conditions.vary"),
        (
            format!("{good}conditions = {{ plants = [\"corners\", \"corners\"] }}\n"),
            "conditions.plants[1] = \"corners\": expected each plant set once",
        ),
        ("not toml [".to_string(), "line 1"),
        (good.replace("name = \"pm\"", "name = \"-A1\""), "requirement[0].name = \"-A1\": expected 1 to 64 letters"),
    ] {
        let (o, out) = verify(&dir, &text, &[]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{text}: {err}");
        assert!(err.contains(expect), "{text}: {err}");
        assert_eq!(err.trim_end().lines().count(), 1, "{err}");
        assert!(!out.exists(), "{text}");
    }
    let o = rpfc()
        .args(["verify", "/no/such/file.toml", "-s", "fig2", "-c", "pfc", "--out"])
        .arg(dir.join("x"))
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(!dir.join("x").exists());
    // a FIFO or a directory as the requirements file: refused at once, never waited on
    let fifo = dir.join("fifo.toml");
    assert!(Command::new("mkfifo").arg(&fifo).status().unwrap().success());
    for input in [fifo.as_path(), dir.as_path()] {
        let mut child = rpfc()
            .arg("verify")
            .arg(input)
            .args(["-s", "fig2", "-c", "pfc", "--out"])
            .arg(dir.join("y"))
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap();
        let start = std::time::Instant::now();
        while child.try_wait().unwrap().is_none() {
            if start.elapsed() > std::time::Duration::from_secs(30) {
                child.kill().unwrap();
                panic!("verify waited on {}", input.display());
            }
            std::thread::sleep(std::time::Duration::from_millis(20));
        }
        let o = child.wait_with_output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{err}");
        assert!(err.contains("not a regular file"), "{err}");
        assert!(!dir.join("y").exists());
    }
}

#[test]
fn the_shipped_example_parses() {
    let text =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../../examples/requirements/classical.toml"))
            .unwrap();
    let reqs = rpfc_sim::requirements::file::parse(&text).unwrap();
    let names: Vec<String> = reqs.iter().map(|r| format!("{} {}", r.metric.name(), r.bound.text())).collect();
    assert_eq!(
        names,
        [
            "gm@plant-input >= 6 dB",
            "pm@plant-input >= 45 deg",
            "dm@plant-input >= 10 ms",
            "dm@alpha-sensor >= 10 ms",
            "dm@q-sensor >= 10 ms",
            "dm@delta-sensor >= 10 ms",
            "offset <= 0.1 deg",
            "limit_cycle <= 0"
        ]
    );
    let sc = rpfc_sim::scenario::Scenario::load("fig2").unwrap();
    // 257 corners x 3 levels + 9 envelope points x 3 levels
    assert_eq!(rpfc_sim::jobs::verify::cases_of(&sc, &reqs[0], "r").unwrap().len(), 798);
}

#[test]
#[ignore = "slow tier: cargo test --workspace -- --include-ignored runs it (CI does)"]
fn a_worst_case_condition_is_no_better_than_the_worst_corner() {
    let dir = temp_dir("worst");
    let reqs = r#"[conditions]
alpha = [0.0]

[[requirement]]
name = "dm-corners"
metric = "dm"
bound = ">= 8 ms"
over = "min"
conditions = { plants = ["corners"] }

[[requirement]]
name = "dm-worst"
metric = "dm"
bound = ">= 8 ms"
conditions = { plants = ["worst-case"], search_evaluations = 300 }
"#;
    let (o, out) = verify(&dir, reqs, &[]);
    assert_eq!(o.status.code(), Some(0), "{}", String::from_utf8_lossy(&o.stderr));
    let rows = matrix(&out);
    assert_eq!(rows.len(), 2);
    assert!(rows[1][3].starts_with("alpha=0 plant=worst-case["), "{:?}", rows[1]);
    let (corner, worst): (f64, f64) = (rows[0][4].parse().unwrap(), rows[1][4].parse().unwrap());
    assert!(worst <= corner, "{worst} vs {corner}");
    // a bad key: exit 2
    let (o, _) = verify(&dir, &reqs.replace("search_evaluations = 300", "search_evaluations = 0"), &[]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr)
        .contains("requirement[1].conditions.search_evaluations = 0: expected 1 to 100000"));
}

/// Ctrl-C (SIGINT) during a verification: exit 130, nothing half-written: an earlier
/// output that `--force` was replacing is left as it was, and no temporary is left.
#[test]
fn sigint_leaves_the_earlier_output_whole() {
    let dir = temp_dir("sigint");
    let small = dir.join("small.toml");
    std::fs::write(
        &small,
        "[conditions]\nplants = [\"scenario\"]\nalpha = [0.0]\n[[requirement]]\nname = \"pm\"\nmetric = \"pm\"\nbound = \">= 45 deg\"\n",
    )
    .unwrap();
    let o = rpfc()
        .arg("verify")
        .arg(&small)
        .args(["-s", "fig2", "-c", "pfc-ndo", "--out"])
        .arg(dir.join("ver"))
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1), "{}", String::from_utf8_lossy(&o.stderr));
    let before = std::fs::read(dir.join("ver/matrix.csv")).unwrap();
    let classical = concat!(env!("CARGO_MANIFEST_DIR"), "/../../examples/requirements/classical.toml");
    let child = rpfc()
        .args(["verify", classical, "-s", "fig2", "-c", "pfc-ndo", "--force", "--out"])
        .arg(dir.join("ver"))
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    // the temporary of a --force replacement is made inside the earlier output
    let temporaries = |d: &Path| -> Vec<std::ffi::OsString> {
        std::fs::read_dir(d)
            .unwrap()
            .flatten()
            .map(|e| e.file_name())
            .filter(|n| n.to_string_lossy().starts_with(".rpfc-tmp"))
            .collect()
    };
    let start = std::time::Instant::now();
    while temporaries(&dir.join("ver")).is_empty() {
        assert!(start.elapsed() < std::time::Duration::from_secs(60), "no temporary directory appeared");
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    std::thread::sleep(std::time::Duration::from_millis(300));
    assert!(Command::new("kill").arg("-INT").arg(child.id().to_string()).status().unwrap().success());
    let o = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(130), "{err}");
    assert!(err.contains("interrupted: temporary output removed, nothing written"), "{err}");
    assert_eq!(std::fs::read(dir.join("ver/matrix.csv")).unwrap(), before, "the earlier output is whole");
    assert!(temporaries(&dir).is_empty() && temporaries(&dir.join("ver")).is_empty(), "no temporary left");
    let _ = std::fs::remove_dir_all(&dir);
}

/// `--shard K/N` + `rpfc verify merge` == one machine, byte for byte, whatever the split
/// (margins over corners, a statistic, a run metric over a worst-case condition, whose
/// searched points the shards record); shards that do not tile are refused, exit 2,
/// nothing written.
#[test]
#[ignore = "slow tier: cargo test --workspace -- --include-ignored runs it (CI does)"]
fn shards_merge_into_the_one_machine_files() {
    let dir = temp_dir("shards");
    let reqs = "[conditions]\nplants = [\"nominal\", \"corners\"]\nalpha = [0.0, 5.0]\n\n[[requirement]]\nname = \"pm\"\nmetric = \"pm\"\nbound = \">= 40 deg\"\n\n[[requirement]]\nname = \"dm-q\"\nmetric = \"dm\"\nat = \"q-sensor\"\nbound = \">= 10 ms\"\nover = \"min\"\n\n[[requirement]]\nname = \"offset\"\nmetric = \"offset\"\nbound = \"< 0.1 deg\"\nconditions = { plants = [\"nominal\", \"worst-case\"], alpha = [5.0], search_evaluations = 12 }\n";
    let (o, one) = verify(&dir, reqs, &[]);
    assert_eq!(o.status.code(), Some(1), "{}", String::from_utf8_lossy(&o.stderr));
    let file = dir.join("reqs.toml");
    let expected = tree_of(&one, &[]);
    assert!(expected.keys().any(|k| k.starts_with("cases/")) && expected.contains_key("requirements.json"));
    for n in [2usize, 3] {
        let mut shards = vec![];
        for k in 0..n {
            let s = dir.join(format!("s{n}-{k}"));
            let st = rpfc()
                .arg("verify")
                .arg(&file)
                .args(["-s", "fig2", "-c", "pfc-ndo", "--threads", if k == 0 { "1" } else { "2" }])
                .args(["--shard", &format!("{k}/{n}"), "--out"])
                .arg(&s)
                .output()
                .unwrap();
            assert_eq!(st.status.code(), Some(0), "{}", String::from_utf8_lossy(&st.stderr));
            shards.push(s);
        }
        let merged = dir.join(format!("merged{n}"));
        // in any order
        shards.reverse();
        let st = rpfc().args(["verify", "merge"]).args(&shards).arg("--out").arg(&merged).output().unwrap();
        assert_eq!(st.status.code(), Some(1), "{}", String::from_utf8_lossy(&st.stderr));
        assert!(tree_of(&merged, &[]) == expected, "split {n}: the merged files differ from one machine's");
        if n == 3 {
            let bad = dir.join("bad");
            let st = rpfc().args(["verify", "merge"]).args(&shards[..2]).arg("--out").arg(&bad).output().unwrap();
            let err = String::from_utf8_lossy(&st.stderr);
            assert_eq!(st.status.code(), Some(2), "{err}");
            assert!(err.contains("expected each of the 3 shards 0..2 once") && err.lines().count() == 1, "{err}");
            assert!(!bad.exists());
        }
    }
}
