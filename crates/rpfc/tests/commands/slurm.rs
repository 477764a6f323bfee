//! `--slurm N` on a real Slurm cluster: a small campaign, a small envelope and a small
//! verification (with failing cells: `cases/`) are prepared with `--slurm 3`, submitted
//! with `bash DIR/slurm/submit.sh` (from another directory), and once the merge job is
//! done, DIR holds exactly the files that the same command writes on one machine, byte
//! for byte.
//!
//! Runs when `sbatch` reaches a cluster (`.ci/slurm-up.sh` starts a single-node one);
//! with `RPFC_REQUIRE_SLURM=1` (set by `.ci/run`) a missing or broken Slurm fails the
//! test; without it the test prints a `skipped: no Slurm controller ...` line (past the
//! harness's output capture) after at most half a second and passes.

use super::support::{rpfc, tree_of};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

/// The controller's address from the Slurm configuration (`$SLURM_CONF`, else
/// `/etc/slurm/slurm.conf` or `/etc/slurm-llnl/slurm.conf`): `SlurmctldHost=name(addr)`
/// (or the older `ControlMachine`) and `SlurmctldPort` (default 6817). `None` when no
/// configuration names one (a configless node: `sinfo` itself decides, within the
/// deadline).
fn controller_address() -> Option<(String, u16)> {
    let files = std::env::var("SLURM_CONF")
        .map(|f| vec![f])
        .unwrap_or_else(|_| vec!["/etc/slurm/slurm.conf".into(), "/etc/slurm-llnl/slurm.conf".into()]);
    let text = files.iter().find_map(|f| std::fs::read_to_string(f).ok())?;
    let mut host = None;
    let mut port = 6817u16;
    for line in text.lines().map(|l| l.split('#').next().unwrap_or("").trim()) {
        let Some((k, v)) = line.split_once('=') else { continue };
        let v = v.trim();
        match k.trim().to_ascii_lowercase().as_str() {
            // the first SlurmctldHost is the primary; `name(addr)` gives the address
            "slurmctldhost" | "controlmachine" if host.is_none() => {
                let addr = match v.split_once('(') {
                    Some((_, a)) => a.trim_end_matches(')').to_string(),
                    None => v.to_string(),
                };
                host = Some(addr);
            }
            // `6817` or a range `6817-6818`
            "slurmctldport" => port = v.split('-').next().and_then(|p| p.trim().parse().ok()).unwrap_or(port),
            _ => {}
        }
    }
    Some((host?, port))
}

/// Whether Slurm is usable here, decided within `deadline`: the tools are on PATH, the
/// controller's port accepts a connection (a refused or unroutable controller is known at
/// once, instead of `sinfo`'s own retries of about 9 s), and `sinfo` answers in time with
/// a node that can run jobs.
fn slurm_usable(deadline: Duration) -> Result<(), String> {
    let start = Instant::now();
    for tool in ["sinfo", "sbatch", "scontrol"] {
        let found = std::env::var_os("PATH").is_some_and(|p| std::env::split_paths(&p).any(|d| d.join(tool).is_file()));
        if !found {
            return Err(format!("no Slurm controller: `{tool}` is not on PATH"));
        }
    }
    if let Some((host, port)) = controller_address() {
        use std::net::ToSocketAddrs;
        let addrs: Vec<_> = (host.as_str(), port).to_socket_addrs().map(|a| a.collect()).unwrap_or_default();
        let reached = addrs
            .iter()
            .any(|a| std::net::TcpStream::connect_timeout(a, deadline.min(Duration::from_millis(300))).is_ok());
        if !reached {
            return Err(format!("no Slurm controller: nothing listens at {host}:{port} (SlurmctldHost of slurm.conf)"));
        }
    }
    let mut child = Command::new("sinfo")
        .args(["-h", "-N", "-o", "%T"])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .map_err(|e| format!("sinfo cannot be run: {e}"))?;
    loop {
        if child.try_wait().map_err(|e| e.to_string())?.is_some() {
            break;
        }
        if start.elapsed() > deadline {
            let _ = child.kill();
            let _ = child.wait();
            return Err(format!("no Slurm controller: sinfo did not answer within {} ms", deadline.as_millis()));
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    let o = child.wait_with_output().map_err(|e| e.to_string())?;
    let states = String::from_utf8_lossy(&o.stdout).to_string();
    if !o.status.success() {
        return Err(format!("sinfo failed: {}", String::from_utf8_lossy(&o.stderr).trim()));
    }
    if !states.lines().any(|s| matches!(s.trim().trim_end_matches('*'), "idle" | "mixed" | "allocated" | "completing"))
    {
        return Err(format!("no node is up (sinfo: {:?})", states.trim()));
    }
    Ok(())
}

fn required() -> bool {
    std::env::var("RPFC_REQUIRE_SLURM").is_ok_and(|v| v == "1")
}

const SHORT: &str = "name = \"short\"\nduration = 0.5\n[reference]\nkind = \"step\"\nfinal = 5.0\ntime = 0.1\n[uncertainty]\nf1 = 0.3\nb1 = 0.3\nf2 = 0.3\nb2 = 0.3\ntau = 0.1\n";

/// The output's files outside `slurm/` (the merged ones), by relative path.
fn files(dir: &Path) -> Vec<(String, Vec<u8>)> {
    tree_of(dir, &["slurm"]).into_iter().collect()
}

/// The state and exit code of a job (`scontrol show job`), e.g. `COMPLETED`, `0:0`.
fn job_state(id: &str) -> (String, String) {
    let o = Command::new("scontrol").args(["show", "job", id]).output().unwrap();
    let text = String::from_utf8_lossy(&o.stdout).to_string();
    let field = |k: &str| text.split_whitespace().find_map(|w| w.strip_prefix(k)).map(String::from);
    (field("JobState=").unwrap_or_else(|| format!("unknown ({})", text.trim())), field("ExitCode=").unwrap_or_default())
}

/// Prepare `args --slurm 3 --out DIR`, submit from another directory, wait for the merge
/// job, which must end with the exit code `code` (that of the command on one machine:
/// `verify` exits 1 on a failing cell, and the job is then FAILED); returns DIR.
fn through_slurm(tmp: &Path, name: &str, args: &[String], code: i32) -> PathBuf {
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
    let done = if code == 0 { "COMPLETED" } else { "FAILED" };
    loop {
        let (state, exit) = job_state(ids[1]);
        if state == done {
            let log = std::fs::read_to_string(dir.join("slurm/merge.log")).unwrap_or_default();
            assert_eq!(exit, format!("{code}:0"), "merge job {}: {state}\n{log}", ids[1]);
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
#[ignore = "slow tier: cargo test --workspace -- --include-ignored runs it (CI does)"]
fn campaign_envelope_and_verify_through_slurm_equal_one_machine() {
    // CI (RPFC_REQUIRE_SLURM=1) gives a controller that has just started time to answer;
    // a local run without one knows within half a second
    let deadline = if required() { Duration::from_secs(60) } else { Duration::from_millis(500) };
    if let Err(why) = slurm_usable(deadline) {
        if required() {
            panic!("RPFC_REQUIRE_SLURM=1 but Slurm is not usable: {why}");
        }
        // written past the test harness's capture, so that the skip shows in a passing run
        use std::io::Write as _;
        let _ = writeln!(
            std::io::stderr(),
            "skipped: {why} (set RPFC_REQUIRE_SLURM=1 to require it; .ci/slurm-up.sh starts a single-node cluster)"
        );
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
    let reqs = tmp.path().join("reqs.toml");
    std::fs::write(&reqs, super::verify_slurm::REQS).unwrap();
    // (a preset: the command levels of the requirements need a run of at least 1 s)
    let verify = s(&["verify", reqs.to_str().unwrap(), "--scenario", "fig2", "--controller", "pfc-ndo"]);
    for (name, args, code) in [("campaign", &campaign, 0), ("envelope", &envelope, 0), ("verify", &verify, 1)] {
        let via = through_slurm(tmp.path(), &format!("{name}-slurm"), args, code);
        let local = tmp.path().join(format!("{name}-local"));
        let o = rpfc().args(args).arg("--out").arg(&local).output().unwrap();
        assert_eq!(o.status.code(), Some(code), "{}", String::from_utf8_lossy(&o.stderr));
        if name == "verify" {
            assert!(files(&local).iter().any(|f| f.0.starts_with("cases/")), "failing cells: cases/ files");
        }
        let (a, b) = (files(&local), files(&via));
        assert_eq!(
            a.iter().map(|f| &f.0).collect::<Vec<_>>(),
            b.iter().map(|f| &f.0).collect::<Vec<_>>(),
            "{name}: the merged files"
        );
        for ((n, x), (_, y)) in a.iter().zip(&b) {
            assert!(x == y, "{name}: {n} differs between Slurm and one machine");
        }
        // a new submission over it (--force) leaves none of the merged files or shards
        let o = rpfc().args(args).args(["--slurm", "3", "--force", "--out"]).arg(&via).output().unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        assert!(files(&via).is_empty() && !via.join("slurm/shard-0").exists(), "{name}: {:?}", files(&via));
        // the output stays an rpfc output: --force replaces it (scripts, shards, merged
        // files) and keeps only the job logs, which Slurm wrote, not rpfc: each one named
        let o = rpfc().args(args).arg("--out").arg(&via).arg("--force").output().unwrap();
        let said = String::from_utf8_lossy(&o.stderr).to_string();
        assert_eq!(o.status.code(), Some(code), "{said}");
        let mut left: Vec<String> = std::fs::read_dir(via.join("slurm"))
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        left.sort();
        assert_eq!(left, ["merge.log", "shard-0.log", "shard-1.log", "shard-2.log"], "{name}");
        for l in &left {
            assert!(said.contains(&format!("kept slurm/{l} in ")), "{name}: {said}");
        }
        let (a, b) = (files(&local), files(&via));
        assert!(a == b, "{name}: the replaced output equals the one-machine one");
        // nothing left beside the outputs (no kept or temporary directory)
        let beside: Vec<String> = std::fs::read_dir(tmp.path())
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .filter(|n| n.contains(".rpfc-"))
            .collect();
        assert!(beside.is_empty(), "{beside:?}");
    }
}
