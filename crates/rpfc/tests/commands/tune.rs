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

fn schedule(req: &str, sc: &str, out: &Path, extra: &[&str]) -> Output {
    tune(req, sc, out, &[&["--envelope", "--mach", "2:3.5:1.5", "--altitude", "0:12000:12000"][..], extra].concat())
}

#[test]
fn a_schedule_files_its_grids_flies_and_reverifies() {
    let dir = temp_dir("schedule");
    let (sc, req) = setup(&dir);
    let a = dir.join("a");
    let o = schedule(&req, &sc, &a, &[]);
    let code = o.status.code().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(code == 0 || code == 1, "{err}");
    assert!(err.contains("tune: point 4/4 (Mach 3.5, 0 m): "), "{err}");
    for f in [
        "tuned.toml",
        "schedule.csv",
        "history.csv",
        "requirements.toml",
        "summary.md",
        "verification/matrix.csv",
        "points/m2-a12000/summary.md",
    ] {
        assert!(a.join(f).is_file(), "{f}");
    }
    // schedule.csv's values are the grids of tuned.toml, node for node
    let csv = std::fs::read_to_string(a.join("schedule.csv")).unwrap();
    assert!(csv.starts_with("mach,altitude,order,pass,objective,violation,evaluations,rounds,paper_pass,paper_violation,pfc.rise_time,ndo.gains[0],ndo.gains[1],ndo.gains[2]\n"), "{csv}");
    let tuned = std::fs::read_to_string(a.join("tuned.toml")).unwrap();
    let grid = |key: &str| -> Vec<String> {
        let at = tuned.find(&format!("[{key}]")).unwrap_or_else(|| panic!("{key} in {tuned}"));
        let values = &tuned[at..];
        let values = &values[values.find("values = ").unwrap() + 9..];
        let values = &values[..values.find('\n').unwrap()];
        values.replace(['[', ']', ' '], "").split(',').map(String::from).collect()
    };
    let (rise, gains) = (grid("pfc.rise_time"), grid("ndo.gains"));
    assert_eq!((rise.len(), gains.len()), (4, 12), "{tuned}");
    for row in csv.lines().skip(1) {
        let f: Vec<&str> = row.split(',').collect();
        // values[i_alt][i_mach]
        let (im, ia) = (usize::from(f[0] == "3.5"), usize::from(f[1] == "12000"));
        let node = ia * 2 + im;
        let same = |a: &str, b: &str| a.parse::<f64>().unwrap() == b.parse::<f64>().unwrap();
        assert!(same(f[10], &rise[node]), "{row} vs {rise:?}");
        for k in 0..3 {
            assert!(same(f[11 + k], &gains[3 * node + k]), "{row} vs {gains:?}");
        }
    }
    let history = std::fs::read_to_string(a.join("history.csv")).unwrap();
    assert!(history.starts_with("mach,altitude,evaluation,round,start,"));
    assert!(!history.contains("NaN") && !history.contains("inf") && !csv.contains("NaN"));
    // the schedule flies, and its requirements file reproduces its verification
    let run = rpfc().args(["run", "-s"]).arg(a.join("tuned.toml")).args(["-c", "pfc-ndo"]).output().unwrap();
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    let v = dir.join("v");
    let ver = rpfc()
        .arg("verify")
        .arg(a.join("requirements.toml"))
        .arg("-s")
        .arg(a.join("tuned.toml"))
        .args(["-c", "pfc-ndo", "--out"])
        .arg(&v)
        .output()
        .unwrap();
    assert!(ver.status.code().is_some_and(|c| c < 2), "{}", String::from_utf8_lossy(&ver.stderr));
    assert_eq!(
        std::fs::read_to_string(v.join("matrix.csv")).unwrap(),
        std::fs::read_to_string(a.join("verification/matrix.csv")).unwrap()
    );
    // another thread count: the same bytes
    let b = dir.join("b");
    assert_eq!(schedule(&req, &sc, &b, &["--threads", "1"]).status.code(), Some(code));
    for f in ["tuned.toml", "schedule.csv", "history.csv", "summary.md", "verification/matrix.csv"] {
        assert_eq!(std::fs::read(a.join(f)).unwrap(), std::fs::read(b.join(f)).unwrap(), "{f}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_schedule_s_bad_input_exits_2_and_writes_nothing() {
    let dir = temp_dir("schedule-bad");
    let (sc, req) = setup(&dir);
    let cases: [(&[&str], &str); 6] = [
        (&["--mach", "2:4:1"], "--mach = 2:4:1: expected it only with --envelope"),
        (&["--envelope", "--mach", "2:4:1"], "--envelope: expected --mach and --altitude"),
        (&["--envelope", "--mach", "1:5:0.5", "--altitude", "0"], "--mach = 9 values: expected 1 to 8 values"),
        (
            &["--envelope", "--mach", "2:4.5:0.5", "--altitude", "0:15000:3000"],
            "grid points = 6 x 6 = 36: expected at most 32",
        ),
        (&["--envelope", "--mach", "2:4:1", "--altitude", "0:50000:10000"], "--altitude = 0:50000:10000: expected"),
        (
            &["--envelope", "--mach", "2:4:1", "--altitude", "0", "--params", "pfc.coincidence"],
            "--params = pfc.coincidence: expected a schedulable key",
        ),
    ];
    for (k, (extra, msg)) in cases.iter().enumerate() {
        let out = dir.join(format!("out{k}"));
        let o = rpfc()
            .args(["tune", &req, "-s", &sc, "-c", "pfc-ndo", "--minimize", "iae"])
            .args(if extra.contains(&"--params") { &[][..] } else { &["--params", "pfc.rise_time"][..] })
            .args(*extra)
            .arg("--out")
            .arg(&out)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{extra:?}: {err}");
        assert!(err.contains(msg), "{extra:?}: {err}");
        assert_eq!(err.trim().lines().count(), 1, "{err}");
        assert!(!out.exists(), "{extra:?} left {out:?}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}
