//! `--slurm N` on a real Slurm cluster: a small campaign and a small envelope are
//! prepared with `--slurm 3`, submitted with `bash DIR/slurm/submit.sh` (from another
//! directory), and once the merge job is done, DIR holds exactly the files that the same
//! command writes on one machine, byte for byte.
//!
//! Runs when `sbatch` reaches a cluster (`.ci/slurm-up.sh` starts a single-node one);
//! with `RPFC_REQUIRE_SLURM=1` (set by `.ci/run`) a missing or broken Slurm fails the
//! test; without it the test says that it skipped.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

fn rpfc() -> Command {
    Command::new(env!("CARGO_BIN_EXE_rpfc"))
}

/// Whether Slurm is usable here: `sinfo` answers and shows a node that can run jobs.
fn slurm_usable() -> Result<(), String> {
    let o = Command::new("sinfo")
        .args(["-h", "-N", "-o", "%T"])
        .output()
        .map_err(|e| format!("sinfo cannot be run: {e}"))?;
    let states = String::from_utf8_lossy(&o.stdout).to_string();
    if !o.status.success() {
        return Err(format!("sinfo failed: {}", String::from_utf8_lossy(&o.stderr).trim()));
    }
    if !states.lines().any(|s| matches!(s.trim().trim_end_matches('*'), "idle" | "mixed" | "allocated" | "completing"))
    {
        return Err(format!("no node is up (sinfo: {:?})", states.trim()));
    }
    Command::new("sbatch").arg("--version").output().map_err(|e| format!("sbatch cannot be run: {e}"))?;
    Ok(())
}

fn required() -> bool {
    std::env::var("RPFC_REQUIRE_SLURM").is_ok_and(|v| v == "1")
}

const SHORT: &str = "name = \"short\"\nduration = 0.5\n[reference]\nkind = \"step\"\nfinal = 5.0\ntime = 0.1\n[uncertainty]\nf1 = 0.3\nb1 = 0.3\nf2 = 0.3\nb2 = 0.3\ntau = 0.1\n";

fn files(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut v: Vec<(String, Vec<u8>)> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap())
        .filter(|e| e.file_type().unwrap().is_file() && e.file_name() != ".rpfc-output")
        .map(|e| (e.file_name().to_string_lossy().into_owned(), std::fs::read(e.path()).unwrap()))
        .collect();
    v.sort();
    v
}

/// The state of a job (`scontrol show job`), e.g. `COMPLETED`.
fn job_state(id: &str) -> String {
    let o = Command::new("scontrol").args(["show", "job", id]).output().unwrap();
    let text = String::from_utf8_lossy(&o.stdout).to_string();
    text.split_whitespace()
        .find_map(|w| w.strip_prefix("JobState="))
        .map(String::from)
        .unwrap_or_else(|| format!("unknown ({})", text.trim()))
}

/// Prepare `args --slurm 3 --out DIR`, submit from another directory, wait for the merge
/// job; returns DIR.
fn through_slurm(tmp: &Path, name: &str, args: &[String]) -> PathBuf {
    let dir = tmp.join(name);
    let o = rpfc().args(args).args(["--slurm", "3", "--out"]).arg(&dir).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    // only the scripts (and the scenario's copy) are written: nothing is run
    assert!(dir.join("slurm/submit.sh").is_file() && !dir.join("slurm/shard-0").exists());
    assert!(files(&dir).is_empty(), "{:?}", files(&dir).iter().map(|f| &f.0).collect::<Vec<_>>());
    let elsewhere = tempfile::tempdir().unwrap();
    let o = Command::new("bash").arg(dir.join("slurm/submit.sh")).current_dir(elsewhere.path()).output().unwrap();
    let said = String::from_utf8_lossy(&o.stdout).to_string();
    assert!(o.status.success(), "submit.sh: {said} {}", String::from_utf8_lossy(&o.stderr));
    // "shards: job 12 (array 0-2); merge: job 13 (...)"
    let ids: Vec<&str> =
        said.split("job ").skip(1).map(|s| s.split(|c: char| !c.is_ascii_digit()).next().unwrap_or("")).collect();
    assert!(ids.len() == 2 && ids.iter().all(|i| !i.is_empty()), "{said}");
    let start = Instant::now();
    loop {
        let state = job_state(ids[1]);
        if state == "COMPLETED" {
            break;
        }
        let log = std::fs::read_to_string(dir.join("slurm/merge.log")).unwrap_or_default();
        assert!(
            ["PENDING", "RUNNING", "CONFIGURING", "COMPLETING"].contains(&state.as_str()),
            "merge job {}: {state}\n{log}",
            ids[1]
        );
        assert!(start.elapsed() < Duration::from_secs(240), "merge job {} still {state} after 240 s", ids[1]);
        std::thread::sleep(Duration::from_millis(500));
    }
    dir
}

#[test]
fn campaign_and_envelope_through_slurm_equal_one_machine() {
    if let Err(why) = slurm_usable() {
        if required() {
            panic!("RPFC_REQUIRE_SLURM=1 but Slurm is not usable: {why}");
        }
        eprintln!("skipped: Slurm is not usable here ({why}); .ci/slurm-up.sh starts a single-node cluster");
        return;
    }
    let tmp = tempfile::tempdir().unwrap();
    let sc = tmp.path().join("short.toml");
    std::fs::write(&sc, SHORT).unwrap();
    let sc = sc.to_str().unwrap().to_string();
    let s = |v: &[&str]| v.iter().map(|a| a.to_string()).collect::<Vec<String>>();

    let campaign = s(&["campaign", "--scenario", &sc, "--samples", "7", "--controllers", "pfc,pfc-ndo", "--seed", "3"]);
    let envelope = s(&[
        "envelope",
        "--scenario",
        &sc,
        "--mach",
        "2:3:1",
        "--altitude",
        "0:10000:5000",
        "--samples",
        "2",
        "--controllers",
        "pfc-ndo",
        "--seed",
        "3",
    ]);
    for (name, args) in [("campaign", &campaign), ("envelope", &envelope)] {
        let via = through_slurm(tmp.path(), &format!("{name}-slurm"), args);
        let local = tmp.path().join(format!("{name}-local"));
        let o = rpfc().args(args).arg("--out").arg(&local).output().unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let (a, b) = (files(&local), files(&via));
        assert_eq!(
            a.iter().map(|f| &f.0).collect::<Vec<_>>(),
            b.iter().map(|f| &f.0).collect::<Vec<_>>(),
            "{name}: the merged files"
        );
        for ((n, x), (_, y)) in a.iter().zip(&b) {
            assert!(x == y, "{name}: {n} differs between Slurm and one machine");
        }
        // the output stays an rpfc output: --force replaces it whole (shards and logs too)
        let o = rpfc().args(args).arg("--out").arg(&via).arg("--force").output().unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        assert!(!via.join("slurm").exists());
    }
}
