//! The real binary on temporary directories.

use super::support::files_of;
use super::support::rpfc;
use std::path::PathBuf;

fn temp_dir(name: &str) -> PathBuf {
    super::support::temp_dir("cli", name)
}

#[test]
fn run_writes_the_output_contract() {
    let dir = temp_dir("run");
    let out = dir.join("fig2");
    let st = rpfc().args(["run", "--scenario", "fig2", "--controller", "pfc-ndo", "--out"]).arg(&out).output().unwrap();
    assert!(st.status.success(), "{}", String::from_utf8_lossy(&st.stderr));
    let stdout = String::from_utf8_lossy(&st.stdout);
    assert!(stdout.contains("IAE") && stdout.contains("diverged: no"), "{stdout}");
    let trace = std::fs::read_to_string(out.join("trace.csv")).unwrap();
    let mut lines = trace.lines();
    assert_eq!(
        lines.next().unwrap(),
        "t,alpha_ref,alpha,q,delta,u,alpha_meas,q_meas,delta_meas,d1,d2,d3,d1_hat,d2_hat,d3_hat"
    );
    assert_eq!(lines.clone().count(), 1000);
    assert!(lines.all(|l| l.split(',').count() == 15 && !l.ends_with(",,,")));
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("metrics.json")).unwrap()).unwrap();
    for key in [
        "scenario",
        "controller",
        "seed",
        "iae",
        "ise",
        "rms_error",
        "max_abs_error",
        "offsets",
        "max_abs_u",
        "u_total_variation",
        "u_at_limit_fraction",
        "recovery_time",
        "ndo_rms_error",
        "diverged",
        "diverged_at",
    ] {
        assert!(m.get(key).is_some(), "metrics.json lacks {key}");
    }
    assert_eq!(m["controller"], "pfc-ndo");
    assert_eq!(m["ndo_rms_error"].as_array().unwrap().len(), 3);
    assert!(m["offsets"][0].get("mean_error").is_some());

    // plain PFC: empty _hat columns, null ndo_rms_error
    let out2 = dir.join("pfc");
    let st = rpfc().args(["run", "-s", "fig2", "-c", "pfc", "-o"]).arg(&out2).output().unwrap();
    assert!(st.status.success());
    let trace = std::fs::read_to_string(out2.join("trace.csv")).unwrap();
    assert!(trace.lines().skip(1).all(|l| l.ends_with(",,,")));
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out2.join("metrics.json")).unwrap()).unwrap();
    assert!(m["ndo_rms_error"].is_null());

    // a non-empty directory is not overwritten without --force
    let st = rpfc().args(["run", "-s", "fig2", "-c", "pfc", "-o"]).arg(&out2).output().unwrap();
    assert_eq!(st.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&st.stderr).contains("--force"));
    let st = rpfc().args(["run", "-s", "fig2", "-c", "pfc", "--force", "-o"]).arg(&out2).output().unwrap();
    assert!(st.status.success());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn bad_input_exits_2_and_writes_nothing() {
    let dir = temp_dir("bad");
    let bad = dir.join("bad.toml");
    std::fs::write(&bad, "[noise]\nalpha = -0.1\n").unwrap();
    let out = dir.join("never");
    let st = rpfc().args(["run", "-c", "pfc", "-s"]).arg(&bad).arg("-o").arg(&out).output().unwrap();
    assert_eq!(st.status.code(), Some(2));
    let err = String::from_utf8_lossy(&st.stderr);
    assert!(err.contains("noise.alpha = -0.1") && err.contains("expected a number in [0, 10] deg"), "{err}");
    assert!(!out.exists());

    let st = rpfc().args(["run", "-s", "fig9", "-c", "pfc"]).output().unwrap();
    assert_eq!(st.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&st.stderr).contains("fig2"), "lists the presets");

    let st = rpfc().args(["run", "-s", "fig2", "-c", "lqr"]).output().unwrap();
    assert_eq!(st.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&st.stderr).contains("pfc-ndo"), "lists the controllers");
    // no temporary left behind
    assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 1);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn scenarios_list_and_show() {
    let st = rpfc().arg("scenarios").output().unwrap();
    assert!(st.status.success());
    let s = String::from_utf8_lossy(&st.stdout);
    for name in ["nominal", "fig2", "fig3", "fig4", "fig5", "fig6", "fig7", "climb"] {
        assert!(s.contains(name), "{s}");
    }
    let st = rpfc().args(["scenarios", "show", "fig4"]).output().unwrap();
    assert!(st.status.success());
    let text = String::from_utf8_lossy(&st.stdout).into_owned();
    // the preset's file, with its label commented out
    let file = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../../scenarios/fig4.toml")).unwrap();
    assert!(text.contains("# name = \"fig4\"") && text.contains("# description = \"Figure 4"), "{text}");
    let uncommented: String = text
        .lines()
        .skip(2)
        .map(|l| l.strip_prefix("# ").filter(|l| l.starts_with("name") || l.starts_with("description")).unwrap_or(l))
        .map(|l| format!("{l}\n"))
        .collect();
    assert_eq!(uncommented, file);
    let st = rpfc().args(["scenarios", "show", "nope"]).output().unwrap();
    assert_eq!(st.status.code(), Some(2));
}

/// `rpfc scenarios show fig4 > my.toml`, edit, run: the run is "my", not "fig4", and
/// flies exactly what fig4 flies.
#[test]
fn a_copied_preset_is_named_after_its_file() {
    let dir = temp_dir("copy");
    let st = rpfc().args(["scenarios", "show", "fig4"]).output().unwrap();
    let my = dir.join("my.toml");
    std::fs::write(&my, &st.stdout).unwrap();
    let st = rpfc().args(["run", "-c", "pfc-ndo", "-s"]).arg(&my).arg("-o").arg(dir.join("mine")).output().unwrap();
    assert!(st.status.success(), "{}", String::from_utf8_lossy(&st.stderr));
    let stdout = String::from_utf8_lossy(&st.stdout);
    assert!(stdout.starts_with("my / pfc-ndo") && !stdout.contains("fig4"), "{stdout}");
    let st = rpfc().args(["run", "-c", "pfc-ndo", "-s", "fig4", "-o"]).arg(dir.join("preset")).output().unwrap();
    assert!(st.status.success());
    assert_eq!(
        std::fs::read(dir.join("mine/trace.csv")).unwrap(),
        std::fs::read(dir.join("preset/trace.csv")).unwrap()
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn compare_writes_every_controller_and_the_summaries() {
    let dir = temp_dir("compare");
    let out = dir.join("cmp");
    let st = rpfc().args(["compare", "--scenario", "fig4", "--out"]).arg(&out).output().unwrap();
    assert!(st.status.success(), "{}", String::from_utf8_lossy(&st.stderr));
    let table = String::from_utf8_lossy(&st.stdout);
    for c in ["pfc", "pfc-ndo", "sdre", "iol-eso"] {
        assert!(out.join(c).join("trace.csv").is_file() && out.join(c).join("metrics.json").is_file(), "{c}");
        assert!(table.contains(&format!("| {c} |")), "{table}");
    }
    let csv = std::fs::read_to_string(out.join("summary.csv")).unwrap();
    assert_eq!(csv.lines().count(), 5);
    assert!(csv.starts_with("scenario,controller,seed,iae,"));
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(json.as_array().unwrap().len(), 4);
    assert_eq!(json[3]["controller"], "iol-eso");
    // the same noise draws: alpha noise of iol-eso is a tenth of pfc's (the paper's exception)
    let noise = |c: &str| -> f64 {
        let t = std::fs::read_to_string(out.join(c).join("trace.csv")).unwrap();
        let row: Vec<f64> = t.lines().nth(1).unwrap().split(',').take(9).map(|v| v.parse().unwrap()).collect();
        row[6] - row[2]
    };
    assert!((noise("pfc") - 10.0 * noise("iol-eso")).abs() < 1e-12);
    // --equal-noise switches the exception off; a subset of controllers
    let out2 = dir.join("cmp2");
    let st = rpfc()
        .args(["compare", "-s", "fig4", "--controllers", "sdre,iol-eso", "--equal-noise", "-o"])
        .arg(&out2)
        .output()
        .unwrap();
    assert!(st.status.success());
    assert!(!out2.join("pfc").exists());
    let t = std::fs::read_to_string(out2.join("iol-eso").join("trace.csv")).unwrap();
    let row: Vec<f64> = t.lines().nth(1).unwrap().split(',').take(9).map(|v| v.parse().unwrap()).collect();
    assert!((row[6] - row[2] - noise("pfc")).abs() < 1e-12);
    let _ = std::fs::remove_dir_all(&dir);
}

/// A requirements file for the reproduce tests: two margins of fig2's plant at alpha 0,
/// and the steady offset of its run at alpha 0 (fast: 4 controllers x 2 evaluations).
const SMALL_REQUIREMENTS: &str = "[conditions]\nplants = [\"scenario\"]\nalpha = [0.0]\n\n[[requirement]]\nname = \"dm-input\"\nmetric = \"dm\"\nat = \"plant-input\"\nbound = \">= 10 ms\"\n\n[[requirement]]\nname = \"pm\"\nmetric = \"pm\"\nat = \"plant-input\"\nbound = \">= 45 deg\"\n\n[[requirement]]\nname = \"offset\"\nmetric = \"offset\"\nbound = \"<= 0.1 deg\"\nconditions = { plants = [\"scenario\"] }\n";

#[test]
#[ignore = "slow tier: cargo test --workspace -- --include-ignored runs it (CI does)"]
fn reproduce_writes_the_report_and_passes_the_claims() {
    let dir = temp_dir("reproduce");
    let out = dir.join("report");
    // the verification section on a small requirements file (the shipped one, built in by
    // default, takes ~100 CPU-s: its plan is checked by the library's tests)
    let reqs = dir.join("small.toml");
    std::fs::write(&reqs, SMALL_REQUIREMENTS).unwrap();
    let st = rpfc().args(["reproduce", "--out"]).arg(&out).arg("--requirements").arg(&reqs).output().unwrap();
    let stdout = String::from_utf8_lossy(&st.stdout);
    assert_eq!(st.status.code(), Some(0), "{stdout}\n{}", String::from_utf8_lossy(&st.stderr));
    for preset in ["fig2", "fig3", "fig4", "fig5", "fig6", "fig7"] {
        for f in
            ["figure.svg", "figure.png", "summary.csv", "summary.json", "pfc-ndo/trace.csv", "iol-eso/metrics.json"]
        {
            assert!(out.join(preset).join(f).is_file(), "{preset}/{f}");
        }
    }
    for f in ["summary.md", "summary.csv", "claims.md", "index.html", "margins.csv", "provenance.json"] {
        assert!(out.join(f).is_file(), "{f}");
    }
    // the margins table (4 controllers x nominal / fig2 / fig3) and the delay finding
    let margins = std::fs::read_to_string(out.join("margins.csv")).unwrap();
    assert_eq!(margins.lines().count(), 1 + 3 * 4, "{margins}");
    let fig2_ndo = margins.lines().find(|l| l.starts_with("fig2,pfc-ndo,")).unwrap();
    let dm: f64 = fig2_ndo.split(',').nth(6).unwrap().parse().unwrap();
    assert!(dm > 0.005 && dm < 0.010, "PFC + NDO's delay margin on fig2 is under one control period: {dm}");
    let claims = std::fs::read_to_string(out.join("claims.md")).unwrap();
    assert!(claims.contains("less than one control period of delay margin"), "{claims}");
    let csv = std::fs::read_to_string(out.join("summary.csv")).unwrap();
    assert_eq!(csv.lines().count(), 1 + 6 * 4);
    let html = std::fs::read_to_string(out.join("index.html")).unwrap();
    assert_eq!(html.matches("<svg").count(), 7, "six inline figures and the tuned design's");
    let claims_html = &html[html.find("id=\"claims\"").unwrap()..html.find("id=\"findings\"").unwrap()];
    assert!(claims_html.contains("PASS") && !claims_html.contains(">FAIL<"));
    // the verification: the file as verified, rpfc verify's files per controller (the
    // matrix byte for byte `rpfc verify`'s), a section marking what fails, and a finding
    assert_eq!(std::fs::read_to_string(out.join("verification/requirements.toml")).unwrap(), SMALL_REQUIREMENTS);
    let ver = dir.join("ver");
    let st = rpfc().arg("verify").arg(&reqs).args(["-s", "fig2", "-c", "pfc-ndo", "--out"]).arg(&ver).output().unwrap();
    assert_eq!(st.status.code(), Some(1), "PFC + NDO fails its delay margin");
    for kind in ["pfc", "pfc-ndo", "sdre", "iol-eso"] {
        for f in ["matrix.csv", "summary.md", "index.html", "requirements.json"] {
            assert!(out.join("verification").join(kind).join(f).is_file(), "{kind}/{f}");
        }
    }
    let matrix = std::fs::read_to_string(out.join("verification/pfc-ndo/matrix.csv")).unwrap();
    assert_eq!(matrix, std::fs::read_to_string(ver.join("matrix.csv")).unwrap());
    let dm = matrix.lines().find(|l| l.starts_with("dm-input,")).unwrap();
    assert!(dm.ends_with(",FAIL"), "{dm}");
    let section = &html[html.find("<h2 id=\"verification\"").unwrap()..];
    assert!(section.contains("<td class=\"failcell\">&#x2717; "), "the failing cells marked");
    assert!(section.contains("verification/pfc-ndo/index.html"));
    assert!(!html.contains("cases/case"), "the case files are listed by each verification's page");
    assert!(
        claims.contains("Verified against written requirements")
            && claims.contains("PFC + NDO fails dm-input (>= 10 ms; 1 of 1 cells fail: worst "),
        "{claims}"
    );
    assert!(std::fs::read_to_string(out.join("summary.md"))
        .unwrap()
        .contains("## Verification against the requirements"));
    assert!(stdout.contains("PFC + NDO fails dm-input"), "{stdout}");
    // the margins table marks what fails 6 dB / 45 deg / one period (fig2 PFC + NDO: PM
    // 35.0 deg, delay margin 9.5 ms), every "TV u" is defined on the page, and the
    // robustness results are one table per metric
    assert!(html.contains("<td class=\"failcell\">&#x2717; 35.0</td>"), "PM 35.0 marked");
    assert!(html.contains("<td class=\"fail\">no: PM, delay margin</td>"));
    assert!(html.contains("<dt>TV u</dt>") && html.contains("<h3>TV u (deg)</h3>"));
    assert!(html.matches("<div class=\"fig\">").count() >= 7, "the figures never narrower than 930 px");
    assert!(!html.contains("src=\"http") && !html.contains("href=\"http"), "self-contained");
    assert_eq!(stdout.matches("| PASS |").count(), 4, "{stdout}");
    // the tuned design (always against the shipped headline file): the design and the
    // requirements as shipped, both designs verified, the section in summary.md, index.html
    // and the findings, and its numbers those of `rpfc run` on its scenario files
    let read = |p: &std::path::Path| std::fs::read_to_string(p).unwrap();
    let json = super::support::json;
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let shipped = |rel: &str| std::fs::read_to_string(root.join(rel)).unwrap();
    assert_eq!(read(&out.join("tuned/design.toml")), shipped("examples/scenarios/fig2-tuned.toml"));
    assert_eq!(read(&out.join("tuned/verification/requirements.toml")), shipped("examples/requirements/headline.toml"));
    for f in
        ["figure.svg", "figure.png", "summary.csv", "verification/tuned/index.html", "verification/paper/summary.md"]
    {
        assert!(out.join("tuned").join(f).is_file(), "tuned/{f}");
    }
    let paper = read(&out.join("tuned/verification/paper/matrix.csv"));
    assert!(paper.lines().any(|l| l.starts_with("delay-margin-input,") && l.ends_with(",FAIL")), "{paper}");
    assert!(read(&out.join("summary.md")).contains("\n## Tuned design\n"));
    let section = &html[html.find("<h2 id=\"tuned\">").unwrap()..html.find("<h2 id=\"metrics\">").unwrap()];
    assert!(
        section.contains("<td class=\"failcell\">&#x2717; ") && section.contains("tuned/verification/tuned/index.html")
    );
    assert!(claims.contains("What tuning bought") && claims.contains("What tuning cost"), "{claims}");
    let summary = read(&out.join("tuned/summary.csv"));
    for preset in ["fig2", "fig4", "fig7"] {
        let flown = dir.join(format!("tuned-{preset}"));
        let file = out.join(format!("tuned/{preset}.toml"));
        let st = rpfc().arg("run").arg("-s").arg(&file).args(["-c", "pfc-ndo", "--out"]).arg(&flown).output().unwrap();
        assert!(st.status.success(), "{}", String::from_utf8_lossy(&st.stderr));
        let iae = json(&flown.join("metrics.json"))["iae"].as_f64().unwrap();
        let row = summary.lines().find(|l| l.starts_with(&format!("{preset}-tuned,pfc-ndo,"))).unwrap();
        let cell: f64 = row.split(',').nth(3).unwrap().parse().unwrap();
        assert_eq!(cell.to_bits(), iae.to_bits(), "{preset}: {row}");
    }

    // run --plot and compare --plot write the figure of a single run / comparison
    let one = dir.join("one");
    let st = rpfc().args(["run", "-s", "fig6", "-c", "pfc-ndo", "--plot", "-o"]).arg(&one).output().unwrap();
    assert!(st.status.success());
    assert!(one.join("figure.png").is_file() && one.join("figure.svg").is_file());
    let cmp = dir.join("cmp");
    let st = rpfc().args(["compare", "-s", "fig6", "--plot", "-o"]).arg(&cmp).output().unwrap();
    assert!(st.status.success());
    assert!(cmp.join("figure.png").is_file());
    // --plot needs --out
    let st = rpfc().args(["compare", "-s", "fig6", "--plot"]).output().unwrap();
    assert_eq!(st.status.code(), Some(2));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
#[ignore = "slow tier: cargo test --workspace -- --include-ignored runs it (CI does)"]
fn campaign_threads_and_shards_give_identical_files() {
    let dir = temp_dir("campaign");
    let base = ["campaign", "-s", "fig4", "--samples", "12", "--controllers", "pfc-ndo,sdre", "--seed", "5"];
    let one = dir.join("t1");
    let st = rpfc().args(base).args(["--threads", "1", "-o"]).arg(&one).output().unwrap();
    assert!(st.status.success(), "{}", String::from_utf8_lossy(&st.stderr));
    let two = dir.join("t2");
    let st = rpfc().args(base).args(["--threads", "2", "-o"]).arg(&two).output().unwrap();
    assert!(st.status.success());
    assert_eq!(files_of(&one), files_of(&two), "1 thread vs 2 threads");
    let runs = std::fs::read_to_string(one.join("runs.csv")).unwrap();
    assert_eq!(runs.lines().count(), 1 + 12 * 2);
    assert!(runs.starts_with("run,signs,controller,f1,b1,f2,b2,tau,d1,d2,d3,iae,"));
    // three shards, merged, equal the single run byte for byte
    let mut shard_dirs = Vec::new();
    for k in 0..3 {
        let d = dir.join(format!("s{k}"));
        let st = rpfc().args(base).args(["--shard", &format!("{k}/3"), "-o"]).arg(&d).output().unwrap();
        assert!(st.status.success(), "{}", String::from_utf8_lossy(&st.stderr));
        shard_dirs.push(d);
    }
    let merged = dir.join("merged");
    // shards given in any order
    let st = rpfc()
        .args(["campaign", "merge"])
        .arg(&shard_dirs[2])
        .arg(&shard_dirs[0])
        .arg(&shard_dirs[1])
        .arg("-o")
        .arg(&merged)
        .output()
        .unwrap();
    assert!(st.status.success(), "{}", String::from_utf8_lossy(&st.stderr));
    assert_eq!(files_of(&one), files_of(&merged), "3 shards merged vs one run");
    // a missing shard is an error, and nothing is written
    let bad = dir.join("bad");
    let st = rpfc()
        .args(["campaign", "merge"])
        .arg(&shard_dirs[0])
        .arg(&shard_dirs[2])
        .arg("-o")
        .arg(&bad)
        .output()
        .unwrap();
    assert_eq!(st.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&st.stderr).contains("missing"));
    assert!(!bad.exists());
    // a merge into one of its own shards is refused, even with --force, and the shard stays
    let before = files_of(&shard_dirs[1]);
    let st = rpfc()
        .args(["campaign", "merge"])
        .args(&shard_dirs)
        .arg("-o")
        .arg(&shard_dirs[1])
        .arg("--force")
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&st.stderr);
    assert_eq!(st.status.code(), Some(2), "{err}");
    assert!(
        err.starts_with("error: --out = ") && err.contains("merge into a new directory") && err.lines().count() == 1,
        "{err}"
    );
    assert_eq!(files_of(&shard_dirs[1]), before);
    // a requirement on a controller the campaign does not run: refused before any run
    let st = rpfc()
        .args(base)
        .args(["--require", "pfc.abs_offset_max < 0.001", "-o"])
        .arg(dir.join("req"))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&st.stderr);
    assert_eq!(st.status.code(), Some(2), "{err}");
    assert!(err.starts_with("error: --require = 'pfc.abs_offset_max < 0.001': expected a requirement on a controller of this campaign (pfc-ndo, sdre; pfc is not run)"), "{err}");
    assert!(!dir.join("req").exists());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
#[ignore = "slow tier: cargo test --workspace -- --include-ignored runs it (CI does)"]
fn corner_campaign_and_requirements() {
    let dir = temp_dir("corners");
    let out = dir.join("corners");
    let st = rpfc()
        .args([
            "campaign",
            "-s",
            "fig2",
            "--corners",
            "--controllers",
            "iol-eso,pfc-ndo",
            "--require",
            "pfc-ndo.divergence_rate <= 0",
            "-o",
        ])
        .arg(&out)
        .output()
        .unwrap();
    assert_eq!(st.status.code(), Some(0), "{}", String::from_utf8_lossy(&st.stderr));
    assert!(String::from_utf8_lossy(&st.stdout).contains("PASS pfc-ndo.divergence_rate <= 0"));
    let runs = std::fs::read_to_string(out.join("runs.csv")).unwrap();
    let rows: Vec<Vec<&str>> = runs.lines().skip(1).map(|l| l.split(',').collect()).collect();
    assert_eq!(rows.len(), 257 * 2);
    for ctrl in ["iol-eso", "pfc-ndo"] {
        let mine: Vec<&Vec<&str>> = rows.iter().filter(|r| r[2] == ctrl).collect();
        assert_eq!(mine.len(), 257);
        let signs: std::collections::BTreeSet<&str> = mine.iter().map(|r| r[1]).collect();
        assert_eq!(signs.len(), 257, "every corner once, and the centre");
        assert!(signs.contains("centre") && signs.contains("++++++++") && signs.contains("--------"));
    }
    // the signs match the values: fig2 bounds are 0.3, 0.3, 0.3, 0.3, 0.1, 0.0686, 232, 1
    let bounds = [0.3, 0.3, 0.3, 0.3, 0.1, 0.0686, 232.0, 1.0];
    for r in &rows {
        for (j, b) in bounds.iter().enumerate() {
            let v: f64 = r[3 + j].parse().unwrap();
            let expected = match (r[1], r[1].as_bytes().get(j)) {
                ("centre", _) => 0.0,
                (_, Some(b'-')) => -b,
                _ => *b,
            };
            assert_eq!(v, expected, "row {r:?} param {j}");
        }
    }
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert!(summary["controllers"][0]["worst"]["signs"].as_str().unwrap().len() >= 6, "worst corner named");
    // a requirement that fails exits 1 (and still writes the files)
    let out2 = dir.join("req");
    let st = rpfc()
        .args([
            "campaign",
            "-s",
            "fig2",
            "--samples",
            "3",
            "--controllers",
            "pfc",
            "--require",
            "pfc.abs_offset_max < 0.001",
            "-o",
        ])
        .arg(&out2)
        .output()
        .unwrap();
    assert_eq!(st.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&st.stdout).contains("FAIL pfc.abs_offset_max < 0.001"));
    assert!(out2.join("summary.json").is_file());
    // a malformed requirement is a usage error (exit 2)
    let st = rpfc()
        .args(["campaign", "-s", "fig2", "--samples", "2", "--require", "pfc.bogus < 1", "-o"])
        .arg(dir.join("x"))
        .output()
        .unwrap();
    assert_eq!(st.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&st.stderr).contains("unknown statistic"));
    let _ = std::fs::remove_dir_all(&dir);
}

/// Every malformed scenario through the real binary: exit 2, the expected message on
/// stderr, and no output directory (nor a temporary one) left behind.
#[test]
#[ignore = "slow tier: cargo test --workspace -- --include-ignored runs it (CI does)"]
fn malformed_scenarios_through_the_binary_leave_nothing() {
    let dir = temp_dir("malformed");
    let src = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../rpfc-sim/tests/malformed");
    let mut n = 0;
    for entry in std::fs::read_dir(&src).unwrap() {
        let path = entry.unwrap().path();
        let text = std::fs::read_to_string(&path).unwrap();
        let expect = text.lines().next().unwrap().strip_prefix("# expect: ").unwrap().to_string();
        let out = dir.join("out");
        for cmd in [vec!["run", "-c", "pfc-ndo"], vec!["compare"], vec!["campaign", "--samples", "2"]] {
            let st = rpfc().args(&cmd).arg("-s").arg(&path).arg("-o").arg(&out).output().unwrap();
            assert_eq!(st.status.code(), Some(2), "{} with {cmd:?}", path.display());
            let err = String::from_utf8_lossy(&st.stderr);
            assert!(err.starts_with("error: ") && err.contains(&expect), "{}: {err}", path.display());
            assert!(!out.exists(), "{}: output left behind", path.display());
        }
        n += 1;
    }
    assert!(n >= 30);
    assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 0, "no temporary directory left");
    // an output path under a regular file fails cleanly too
    let file = dir.join("plain-file");
    std::fs::write(&file, "x").unwrap();
    let st = rpfc().args(["run", "-s", "fig2", "-c", "pfc", "-o"]).arg(file.join("sub")).output().unwrap();
    assert_eq!(st.status.code(), Some(2));
    assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 1, "only the plain file");
    // bad arguments: exit 2 with the reason
    for args in [vec!["run", "-s", "fig2"], vec!["campaign", "-s", "fig2", "--shard", "3/2", "-o", "x"], vec!["bogus"]]
    {
        let st = rpfc().args(&args).output().unwrap();
        assert_eq!(st.status.code(), Some(2), "{args:?}");
        assert!(String::from_utf8_lossy(&st.stderr).starts_with("error:"), "{args:?}");
    }
    // a campaign names its runs: --samples N or --corners, exactly one (as Python's)
    let st = rpfc().args(["campaign", "-s", "fig2", "-o"]).arg(dir.join("y")).output().unwrap();
    assert_eq!(st.status.code(), Some(2));
    let msg = String::from_utf8_lossy(&st.stderr);
    assert!(msg.contains("--samples N or --corners is required") && msg.lines().count() == 1, "{msg}");
    let st = rpfc()
        .args(["campaign", "-s", "fig2", "--samples", "3", "--corners", "-o"])
        .arg(dir.join("y"))
        .output()
        .unwrap();
    assert_eq!(st.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&st.stderr).contains("not with --corners"));
    assert!(!dir.join("y").exists());
    let _ = std::fs::remove_dir_all(&dir);
}

/// `rpfc plot DIR` redraws a run or compare output from its CSV files: into DIR (the
/// files join its list, so `--force` still replaces the whole output), or into one new
/// file; a figure rpfc wrote there is replaced only with `--force`, another file never.
#[test]
#[ignore = "slow tier: cargo test --workspace -- --include-ignored runs it (CI does)"]
fn plot_redraws_from_the_csv_files() {
    let dir = temp_dir("plot");
    let c = dir.join("c");
    assert!(rpfc()
        .args(["compare", "-s", "fig2", "--controllers", "pfc,pfc-ndo", "-o"])
        .arg(&c)
        .status()
        .unwrap()
        .success());
    let st = rpfc().arg("plot").arg(&c).output().unwrap();
    assert!(st.status.success(), "{}", String::from_utf8_lossy(&st.stderr));
    let svg = std::fs::read_to_string(c.join("figure.svg")).unwrap();
    assert!(svg.contains("PFC + NDO") && svg.contains("(j) Control command"));
    let marker = std::fs::read_to_string(c.join(".rpfc-output")).unwrap();
    assert!(marker.contains("figure.svg") && marker.contains("figure.png"));
    let zoom = dir.join("zoom.png");
    let st = rpfc().arg("plot").arg(&c).args(["--window", "1.5:4", "--out"]).arg(&zoom).output().unwrap();
    assert!(st.status.success(), "{}", String::from_utf8_lossy(&st.stderr));
    assert_eq!(&std::fs::read(&zoom).unwrap()[..4], b"\x89PNG");
    // plot recognises its own (sealed) figure: refused without --force (the message says
    // so), replaced with it
    let before = std::fs::read(&zoom).unwrap();
    let st = rpfc().arg("plot").arg(&c).arg("--out").arg(&zoom).output().unwrap();
    assert_eq!(st.status.code(), Some(2));
    let msg = String::from_utf8_lossy(&st.stderr);
    assert!(msg.contains("is a figure rpfc wrote earlier: use --force to replace it"), "{msg}");
    assert_eq!(std::fs::read(&zoom).unwrap(), before);
    let st = rpfc().arg("plot").arg(&c).arg("--out").arg(&zoom).arg("--force").output().unwrap();
    assert!(st.status.success(), "{}", String::from_utf8_lossy(&st.stderr));
    assert_ne!(std::fs::read(&zoom).unwrap(), before, "the whole trace, not the window: a new figure");
    // a run output too; a damaged trace names its file and line
    let r = dir.join("r");
    assert!(rpfc().args(["run", "-s", "fig2", "-c", "sdre", "-o"]).arg(&r).status().unwrap().success());
    assert!(rpfc().arg("plot").arg(&r).arg("--out").arg(dir.join("r.svg")).status().unwrap().success());
    let trace = std::fs::read_to_string(r.join("trace.csv")).unwrap().replacen("0.01,", "0.01,NaN,", 1);
    std::fs::write(r.join("trace.csv"), trace).unwrap();
    let st = rpfc().arg("plot").arg(&r).arg("--out").arg(dir.join("r2.svg")).output().unwrap();
    assert_eq!(st.status.code(), Some(2));
    assert!(
        String::from_utf8_lossy(&st.stderr).contains("trace.csv: line 3"),
        "{}",
        String::from_utf8_lossy(&st.stderr)
    );
    for bad in ["4:1", "x:2", "20:30"] {
        let st = rpfc().arg("plot").arg(&c).args(["--window", bad, "--out"]).arg(dir.join("w.svg")).output().unwrap();
        assert_eq!(st.status.code(), Some(2), "{bad}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// `rpfc campaign show-run DIR N > worst.toml && rpfc run --scenario worst.toml` reproduces
/// run N's row of runs.csv exactly, for a Monte Carlo run and a corner (and with
/// `--equal-noise`).
#[test]
#[ignore = "slow tier: cargo test --workspace -- --include-ignored runs it (CI does)"]
fn show_run_reproduces_a_campaign_row() {
    let dir = temp_dir("showrun");
    let cases: [(&[&str], usize); 3] =
        [(&["--samples", "5", "--seed", "9"], 3), (&["--corners"], 106), (&["--samples", "3", "--equal-noise"], 2)];
    for (k, (extra, run)) in cases.iter().enumerate() {
        let camp = dir.join(format!("camp{k}"));
        let st = rpfc()
            .args(["campaign", "-s", "fig5", "--controllers", "pfc-ndo,iol-eso"])
            .args(*extra)
            .arg("-o")
            .arg(&camp)
            .output()
            .unwrap();
        assert!(st.status.success(), "{}", String::from_utf8_lossy(&st.stderr));
        let st = rpfc().args(["campaign", "show-run"]).arg(&camp).arg(run.to_string()).output().unwrap();
        assert!(st.status.success(), "{}", String::from_utf8_lossy(&st.stderr));
        let toml = dir.join(format!("run{k}.toml"));
        std::fs::write(&toml, &st.stdout).unwrap();
        let runs = std::fs::read_to_string(camp.join("runs.csv")).unwrap();
        let mut reader = csv::Reader::from_reader(runs.as_bytes());
        let header = reader.headers().unwrap().clone();
        for rec in reader.records() {
            let rec = rec.unwrap();
            if rec[0] != *run.to_string() {
                continue;
            }
            let ctrl = rec[2].to_string();
            let out = dir.join(format!("r{k}-{ctrl}"));
            let st = rpfc().args(["run", "-c", &ctrl, "-s"]).arg(&toml).arg("-o").arg(&out).output().unwrap();
            assert!(st.status.success(), "{}", String::from_utf8_lossy(&st.stderr));
            let m: serde_json::Value =
                serde_json::from_str(&std::fs::read_to_string(out.join("metrics.json")).unwrap()).unwrap();
            for col in ["iae", "ise", "rms_error", "max_abs_error", "max_abs_offset", "max_abs_u", "u_total_variation"]
            {
                let i = header.iter().position(|h| h == col).unwrap();
                let want: f64 = rec[i].parse().unwrap();
                let got = m[col].as_f64().unwrap();
                assert_eq!(got.to_bits(), want.to_bits(), "case {k} run {run} {ctrl} {col}: {got} vs {want}");
            }
        }
    }
    let st = rpfc().args(["campaign", "show-run"]).arg(dir.join("camp0")).arg("5").output().unwrap();
    assert_eq!(st.status.code(), Some(2), "run 5 of a 5-run campaign");
    let _ = std::fs::remove_dir_all(&dir);
}

/// `rpfc run --help` lists every controller and preset with a line on each, and a bad
/// argument points to the subcommand's own help.
#[test]
fn help_lists_controllers_and_presets() {
    let st = rpfc().args(["run", "--help"]).output().unwrap();
    assert!(st.status.success());
    let help = String::from_utf8_lossy(&st.stdout);
    for (name, words) in [
        ("pfc:", "predictive functional control"),
        ("pfc-ndo:", "disturbance observer"),
        ("sdre:", "Riccati"),
        ("iol-eso:", "extended state observer"),
        ("fig4:", "Figure 4"),
        ("nominal:", "nominal airframe"),
    ] {
        assert!(help.contains(name) && help.contains(words), "{name} {words}:\n{help}");
    }
    let st = rpfc().args(["run", "-s", "fig2", "-c", "lqr"]).output().unwrap();
    assert_eq!(st.status.code(), Some(2));
    let err = String::from_utf8_lossy(&st.stderr);
    assert!(err.contains("rpfc run --help") && err.contains("pfc-ndo") && err.lines().count() == 1, "{err}");
    let st = rpfc().args(["campaign", "merge"]).output().unwrap();
    assert!(String::from_utf8_lossy(&st.stderr).contains("rpfc campaign merge --help"));
}

/// `rpfc flight-condition`: the standard atmosphere and the airframe at a Mach number and
/// altitude, as a table or JSON with the issue's keys; out of range: exit 2.
#[test]
fn flight_condition_reports_the_air_and_the_airframe() {
    let st = rpfc()
        .args(["flight-condition", "--mach", "3", "--altitude", "6096", "--alpha", "10", "--json"])
        .output()
        .unwrap();
    assert!(st.status.success(), "{}", String::from_utf8_lossy(&st.stderr));
    let v: serde_json::Value = serde_json::from_slice(&st.stdout).unwrap();
    for key in [
        "mach",
        "altitude",
        "temperature",
        "pressure",
        "density",
        "speed_of_sound",
        "speed",
        "dynamic_pressure",
        "alpha",
        "f1_over_alpha",
        "b1",
        "f2_over_alpha",
        "b2",
        "open_loop_poles",
        "trim_delta",
        "in_validity_range",
    ] {
        assert!(v.get(key).is_some(), "{key}");
    }
    assert!((v["density"].as_f64().unwrap() - 0.6531).abs() < 1e-4);
    assert_eq!(v["open_loop_poles"].as_array().unwrap().len(), 3);
    assert_eq!(v["in_validity_range"], true);
    let st = rpfc().args(["flight-condition", "--mach", "4", "--altitude", "6096"]).output().unwrap();
    assert!(st.status.success());
    assert!(String::from_utf8_lossy(&st.stderr).contains("outside the model's validity"));
    for (mach, altitude, field) in [("0", "1000", "mach = 0"), ("3", "99999", "altitude = 99999")] {
        let st = rpfc().args(["flight-condition", "--mach", mach, "--altitude", altitude]).output().unwrap();
        let err = String::from_utf8_lossy(&st.stderr);
        assert_eq!(st.status.code(), Some(2), "{err}");
        assert!(err.contains(field) && err.lines().count() == 1, "{err}");
    }
}
