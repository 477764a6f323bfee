//! The real binary on temporary directories.

use std::path::PathBuf;
use std::process::Command;

fn rpfc() -> Command {
    Command::new(env!("CARGO_BIN_EXE_rpfc"))
}

fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("rpfc-cli-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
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
    assert!(err.contains("noise.alpha = -0.1") && err.contains(">= 0"), "{err}");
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
    for name in ["nominal", "fig2", "fig3", "fig4", "fig5", "fig6", "fig7"] {
        assert!(s.contains(name), "{s}");
    }
    let st = rpfc().args(["scenarios", "show", "fig4"]).output().unwrap();
    assert!(st.status.success());
    let text = String::from_utf8_lossy(&st.stdout);
    assert_eq!(
        text,
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../../scenarios/fig4.toml")).unwrap()
    );
    let st = rpfc().args(["scenarios", "show", "nope"]).output().unwrap();
    assert_eq!(st.status.code(), Some(2));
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

#[test]
fn reproduce_writes_the_report_and_passes_the_claims() {
    let dir = temp_dir("reproduce");
    let out = dir.join("report");
    let st = rpfc().args(["reproduce", "--out"]).arg(&out).output().unwrap();
    let stdout = String::from_utf8_lossy(&st.stdout);
    assert_eq!(st.status.code(), Some(0), "{stdout}\n{}", String::from_utf8_lossy(&st.stderr));
    for preset in ["fig2", "fig3", "fig4", "fig5", "fig6", "fig7"] {
        for f in
            ["figure.svg", "figure.png", "summary.csv", "summary.json", "pfc-ndo/trace.csv", "iol-eso/metrics.json"]
        {
            assert!(out.join(preset).join(f).is_file(), "{preset}/{f}");
        }
    }
    for f in ["summary.md", "summary.csv", "claims.md", "index.html"] {
        assert!(out.join(f).is_file(), "{f}");
    }
    let csv = std::fs::read_to_string(out.join("summary.csv")).unwrap();
    assert_eq!(csv.lines().count(), 1 + 6 * 4);
    let html = std::fs::read_to_string(out.join("index.html")).unwrap();
    assert_eq!(html.matches("<svg").count(), 6, "six inline figures");
    assert!(html.contains("PASS") && !html.contains(">FAIL<"));
    assert!(!html.contains("src=\"http") && !html.contains("href=\"http"), "self-contained");
    assert_eq!(stdout.matches("| PASS |").count(), 4, "{stdout}");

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
