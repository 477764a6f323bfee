//! `rpfc tune` on the real binary: a short scenario, few evaluations; the files, the tuned
//! scenario flown by `rpfc run` and re-verified by `rpfc verify` (the same matrix), the
//! same seed twice (byte-identical history), bad input (exit 2, nothing written).

use super::support::rpfc;
use std::path::{Path, PathBuf};
use std::process::Output;

fn temp_dir(name: &str) -> PathBuf {
    super::support::temp_dir("tune", name)
}

const SCENARIO: &str =
    "name = \"short\"\nduration = 1.5\n[reference]\nkind = \"step\"\ninitial = 0.0\nfinal = 5.0\ntime = 0.5\n\
[uncertainty]\nf1 = 0.3\nb1 = 0.3\nf2 = 0.3\nb2 = 0.3\ntau = 0.1\n[disturbance]\nd1 = 0.0686\nd2 = 232.0\nd3 = 1.0\n";

const REQUIREMENTS: &str = "[conditions]\nplants = [\"nominal\"]\nalpha = [5.0]\n\
[[requirement]]\nname = \"dm\"\nmetric = \"dm\"\nbound = \">= 10 ms\"\n\
[[requirement]]\nname = \"offset\"\nmetric = \"offset\"\nbound = \"<= 0.1 deg\"\n";

fn setup(dir: &Path) -> (String, String) {
    let sc = dir.join("short.toml");
    std::fs::write(&sc, SCENARIO).unwrap();
    let req = dir.join("req.toml");
    std::fs::write(&req, REQUIREMENTS).unwrap();
    (sc.to_string_lossy().into_owned(), req.to_string_lossy().into_owned())
}

fn tune(req: &str, sc: &str, out: &Path, extra: &[&str]) -> Output {
    rpfc()
        .args(["tune", req, "-s", sc, "-c", "pfc-ndo", "--params", "pfc.rise_time,ndo.gains", "--minimize", "iae"])
        .args(["--max-evaluations", "16", "--seed", "5"])
        .args(if extra.contains(&"--threads") { &[][..] } else { &["--threads", "2"][..] })
        .args(extra)
        .arg("--out")
        .arg(out)
        .arg("--force")
        .output()
        .unwrap()
}

#[test]
fn files_flight_reverification_and_determinism() {
    let dir = temp_dir("files");
    let (sc, req) = setup(&dir);
    let a = dir.join("a");
    let o = tune(&req, &sc, &a, &[]);
    let code = o.status.code().unwrap();
    assert!(code == 0 || code == 1, "{}", String::from_utf8_lossy(&o.stderr));
    for f in
        ["tuned.toml", "history.csv", "pareto.csv", "pareto.svg", "pareto.png", "summary.md", "verification/matrix.csv"]
    {
        assert!(a.join(f).is_file(), "{f}");
    }
    let history = std::fs::read_to_string(a.join("history.csv")).unwrap();
    let header = history.lines().next().unwrap();
    assert_eq!(
        header,
        "evaluation,round,start,conditions,cost,violation,feasible,objective,worst_dm_ms,pfc.rise_time,ndo.gains[0],ndo.gains[1],ndo.gains[2],dm,offset"
    );
    // the first design is the scenario's own: T_r 0.2, gains 20 30 40
    let first: Vec<&str> = history.lines().nth(1).unwrap().split(',').collect();
    assert_eq!(&first[9..13], &["0.2", "20", "30", "40"]);
    assert!(history.lines().count() >= 3 && history.lines().count() <= 17);
    assert!(!history.contains("NaN") && !history.contains("inf"));
    assert!(std::fs::read_to_string(a.join("pareto.csv"))
        .unwrap()
        .starts_with("evaluation,worst_dm_ms,objective,feasible,"));
    let summary = std::fs::read_to_string(a.join("summary.md")).unwrap();
    assert!(summary.contains("| IAE |") && summary.contains("| `ndo.gains[2]` |"), "{summary}");
    // the tuned scenario flies, and re-verifies to the same matrix
    let tuned = a.join("tuned.toml");
    let run = rpfc().args(["run", "-s"]).arg(&tuned).args(["-c", "pfc-ndo"]).output().unwrap();
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    let v = dir.join("v");
    let ver =
        rpfc().args(["verify", &req, "-s"]).arg(&tuned).args(["-c", "pfc-ndo", "--out"]).arg(&v).output().unwrap();
    assert_eq!(ver.status.code(), Some(code), "{}", String::from_utf8_lossy(&ver.stderr));
    assert_eq!(
        std::fs::read_to_string(v.join("matrix.csv")).unwrap(),
        std::fs::read_to_string(a.join("verification/matrix.csv")).unwrap()
    );
    // the same seed: the same bytes
    let b = dir.join("b");
    let o = tune(&req, &sc, &b, &["--threads", "1"]);
    assert_eq!(o.status.code(), Some(code));
    for f in ["history.csv", "pareto.csv", "tuned.toml", "summary.md"] {
        assert_eq!(std::fs::read(a.join(f)).unwrap(), std::fs::read(b.join(f)).unwrap(), "{f}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn bad_input_exits_2_and_writes_nothing() {
    let dir = temp_dir("bad");
    let (sc, req) = setup(&dir);
    let cases: [(&[&str], &str); 5] = [
        (&["--range", "ndo.gains=-1:5"], "LO > 0"),
        (&["--range", "pfc.rise_time=0.1:1e9"], "a range the scenario accepts"),
        (&["--max-evaluations", "0"], "error: --max-evaluations = 0"),
        (&["--statistic", "p0"], "--statistic"),
        (&["--max-time", "-3"], "--max-time = -3"),
    ];
    for (k, (extra, msg)) in cases.iter().enumerate() {
        let out = dir.join(format!("out{k}"));
        let o = rpfc()
            .args([
                "tune",
                &req,
                "-s",
                &sc,
                "-c",
                "pfc-ndo",
                "--params",
                "pfc.rise_time,ndo.gains",
                "--minimize",
                "iae",
            ])
            .args(*extra)
            .arg("--out")
            .arg(&out)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{extra:?}: {err}");
        assert!(err.contains(msg), "{extra:?}: {err}");
        assert!(!out.exists(), "{extra:?} left {out:?}");
    }
    // a parameter that is not a controller key, and a margin as the objective
    let o = rpfc()
        .args(["tune", &req, "-s", &sc, "-c", "pfc-ndo", "--params", "servo.rate_limit", "--minimize", "iae", "--out"])
        .arg(dir.join("x"))
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--params = servo.rate_limit: expected a controller key"));
    let o = rpfc()
        .args(["tune", &req, "-s", &sc, "-c", "pfc-ndo", "--params", "ndo.gains", "--minimize", "dm", "--out"])
        .arg(dir.join("y"))
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("expected a run metric"));
    assert!(!dir.join("x").exists() && !dir.join("y").exists());
    let _ = std::fs::remove_dir_all(&dir);
}
