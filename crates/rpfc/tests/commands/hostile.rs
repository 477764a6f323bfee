//! A hostile user against the real binary: every case of the "Data safety" issue. Each
//! asserts the exit code, a fragment of the message, that the user's files are still
//! there, and that no temporary directory is left behind.

use super::support::rpfc;
use std::fs;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

/// A scratch area: `root/` holds `precious.txt`, and `root/work/` (the current directory
/// of the commands) holds `a.txt` and `b/c.txt`.
struct Scratch {
    _dir: tempfile::TempDir,
    root: PathBuf,
}

impl Scratch {
    fn new() -> Self {
        let dir = tempfile::Builder::new().prefix("rpfc-hostile-").tempdir().unwrap();
        let root = dir.path().to_path_buf();
        fs::write(root.join("precious.txt"), "user data").unwrap();
        fs::create_dir_all(root.join("work/b")).unwrap();
        fs::write(root.join("work/a.txt"), "user data").unwrap();
        fs::write(root.join("work/b/c.txt"), "user data").unwrap();
        Self { _dir: dir, root }
    }
    fn work(&self) -> PathBuf {
        self.root.join("work")
    }
    fn run(&self, args: &[&str]) -> Output {
        rpfc().args(args).current_dir(self.work()).output().unwrap()
    }
    /// The user's files are intact and no temporary is left anywhere in the scratch area.
    fn assert_intact(&self) {
        for f in ["precious.txt", "work/a.txt", "work/b/c.txt"] {
            assert_eq!(fs::read_to_string(self.root.join(f)).unwrap(), "user data", "{f}");
        }
        assert_no_temporaries(&self.root);
    }
    fn file(&self, name: &str, text: &str) -> String {
        let p = self.work().join(name);
        fs::write(&p, text).unwrap();
        p.to_string_lossy().into_owned()
    }
}

fn assert_no_temporaries(dir: &Path) {
    for e in fs::read_dir(dir).unwrap().flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        assert!(!name.starts_with(".rpfc-tmp"), "temporary left: {}", e.path().display());
        if e.file_type().unwrap().is_dir() {
            assert_no_temporaries(&e.path());
        }
    }
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn assert_refused(o: &Output, fragment: &str) {
    let err = stderr(o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains(fragment), "expected '{fragment}' in: {err}");
    assert_eq!(err.trim_end().lines().count(), 1, "one line: {err}");
}

// 1. Data loss

#[test]
fn dangerous_output_paths_are_refused_with_or_without_force() {
    let s = Scratch::new();
    for out in [".", "..", "sub/..", "b/..", "out/.", "./", "/", "../work", "../.."] {
        for force in [false, true] {
            let mut args = vec!["run", "-s", "fig2", "-c", "pfc", "--out", out];
            if force {
                args.push("--force");
            }
            let o = s.run(&args);
            assert_eq!(o.status.code(), Some(2), "--out {out}: {}", stderr(&o));
            assert!(stderr(&o).contains("refusing") || stderr(&o).contains("not an rpfc output"), "{}", stderr(&o));
            s.assert_intact();
        }
    }
    // the home directory
    let o = rpfc()
        .args(["run", "-s", "fig2", "-c", "pfc", "--force", "--out"])
        .arg(s.work())
        .env("HOME", s.work())
        .output()
        .unwrap();
    assert_refused(&o, "home directory");
    s.assert_intact();
    // a mount point
    if Path::new("/proc/self").exists() {
        let o = s.run(&["run", "-s", "fig2", "-c", "pfc", "--force", "--out", "/proc"]);
        assert_refused(&o, "mount point");
    }
    // a symbolic link (to a directory of the user's)
    std::os::unix::fs::symlink(s.work().join("b"), s.work().join("link")).unwrap();
    let o = s.run(&["run", "-s", "fig2", "-c", "pfc", "--force", "--out", "link"]);
    assert_refused(&o, "symbolic link");
    assert!(fs::symlink_metadata(s.work().join("link")).unwrap().file_type().is_symlink());
    s.assert_intact();
}

#[test]
fn a_directory_rpfc_did_not_write_is_never_replaced() {
    let s = Scratch::new();
    for force in [false, true] {
        let mut args = vec!["run", "-s", "fig2", "-c", "pfc", "--out", "b"];
        if force {
            args.push("--force");
        }
        assert_refused(&s.run(&args), "not an rpfc output directory");
    }
    // reproduce refuses it too (it replaces only its own report)
    assert_refused(&s.run(&["reproduce", "--out", "b"]), "not an rpfc output directory");
    s.assert_intact();
    // its own output is replaced with --force only; a user's file added to it stops that
    assert!(s.run(&["run", "-s", "fig2", "-c", "pfc", "--out", "o"]).status.success());
    assert_refused(&s.run(&["run", "-s", "fig2", "-c", "pfc", "--out", "o"]), "--force");
    assert!(s.run(&["run", "-s", "fig2", "-c", "pfc-ndo", "--out", "o", "--force"]).status.success());
    let m = fs::read_to_string(s.work().join("o/metrics.json")).unwrap();
    assert!(m.contains("pfc-ndo"));
    fs::write(s.work().join("o/my-notes.md"), "user data").unwrap();
    assert_refused(&s.run(&["run", "-s", "fig2", "-c", "pfc", "--out", "o", "--force"]), "my-notes.md");
    assert_eq!(fs::read_to_string(s.work().join("o/my-notes.md")).unwrap(), "user data");
    // an empty directory is used
    fs::create_dir(s.work().join("empty")).unwrap();
    assert!(s.run(&["run", "-s", "fig2", "-c", "pfc", "--out", "empty"]).status.success());
    assert!(s.work().join("empty/trace.csv").exists());
    s.assert_intact();
}

#[test]
#[ignore = "slow tier: cargo test --workspace -- --include-ignored runs it (CI does)"]
fn reproduce_is_re_runnable() {
    let s = Scratch::new();
    // a small requirements file (the shipped one takes ~100 CPU-s to verify)
    let reqs = s.file("r.toml", "[conditions]\nplants = [\"nominal\"]\nalpha = [0.0]\n[[requirement]]\nname = \"pm\"\nmetric = \"pm\"\nat = \"plant-input\"\nbound = \">= 45 deg\"\n");
    for _ in 0..2 {
        let o = s.run(&["reproduce", "--out", "report", "--requirements", &reqs]);
        assert!(o.status.success(), "{}", stderr(&o));
    }
    assert!(s.work().join("report/index.html").exists());
    assert!(s.work().join("report/.rpfc-output").exists());
    s.assert_intact();
}

// 2. Races

#[test]
#[ignore = "slow tier: cargo test --workspace -- --include-ignored runs it (CI does)"]
fn of_two_concurrent_writers_exactly_one_succeeds() {
    let s = Scratch::new();
    let sc = s.file("long.toml", "duration = 60\n[uncertainty]\nf1 = 0.2\n");
    let args = ["campaign", "-s", &sc, "--samples", "8", "--controllers", "pfc-ndo", "--threads", "1", "--out", "camp"];
    let a = rpfc().args(args).current_dir(s.work()).stdout(Stdio::null()).stderr(Stdio::piped()).spawn().unwrap();
    wait_for_temporary(&s.work());
    let b = rpfc().args(args).current_dir(s.work()).stdout(Stdio::null()).stderr(Stdio::piped()).spawn().unwrap();
    let (a, b) = (a.wait_with_output().unwrap(), b.wait_with_output().unwrap());
    let codes = [a.status.code(), b.status.code()];
    assert!(codes.contains(&Some(0)) && codes.contains(&Some(2)), "{codes:?} {} {}", stderr(&a), stderr(&b));
    let loser = if a.status.success() { &b } else { &a };
    assert!(
        stderr(loser).contains("another process") || stderr(loser).contains("earlier rpfc output"),
        "{}",
        stderr(loser)
    );
    assert!(s.work().join("camp/runs.csv").exists());
    s.assert_intact();
}

fn wait_for_temporary(dir: &Path) -> PathBuf {
    let start = Instant::now();
    loop {
        if let Some(e) = fs::read_dir(dir)
            .into_iter()
            .flatten()
            .flatten()
            .find(|e| e.file_name().to_string_lossy().starts_with(".rpfc-tmp"))
        {
            return e.path();
        }
        assert!(start.elapsed() < Duration::from_secs(60), "no temporary directory appeared");
        std::thread::sleep(Duration::from_millis(5));
    }
}

// 3. Leftovers

#[test]
fn signals_remove_the_temporary_directory_and_created_parents() {
    let s = Scratch::new();
    let sc = s.file("hour.toml", "duration = 3600\n");
    for signal in ["-INT", "-TERM"] {
        let child = rpfc()
            .args(["run", "-s", &sc, "-c", "pfc-ndo", "--out", "new1/new2/out"])
            .current_dir(s.work())
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        wait_for_temporary(&s.work().join("new1/new2"));
        std::thread::sleep(Duration::from_millis(50));
        let st = Command::new("kill").arg(signal).arg(child.id().to_string()).status().unwrap();
        assert!(st.success());
        let o = child.wait_with_output().unwrap();
        assert_eq!(o.status.code(), Some(130), "{signal}: {}", stderr(&o));
        assert!(stderr(&o).contains("interrupted"));
        assert!(!s.work().join("new1").exists(), "created parents are removed");
        s.assert_intact();
    }
}

#[test]
fn stale_temporaries_of_killed_runs_are_removed_by_the_next_run() {
    let s = Scratch::new();
    let sc = s.file("hour.toml", "duration = 3600\n");
    let mut child = rpfc()
        .args(["run", "-s", &sc, "-c", "pfc", "--out", "killed"])
        .current_dir(s.work())
        .stdout(Stdio::null())
        .spawn()
        .unwrap();
    let temp = wait_for_temporary(&s.work());
    // killed only once its marker records the trace being written: a temporary killed
    // before (a directory still without its lock and marker, or a trace.csv created but
    // not yet recorded in the marker) proves nothing and is rightly kept
    let start = Instant::now();
    while !std::fs::read_to_string(temp.join(".rpfc-output")).is_ok_and(|m| m.contains("\"trace.csv\"")) {
        assert!(start.elapsed() < Duration::from_secs(60), "the temporary's marker never recorded trace.csv");
        std::thread::sleep(Duration::from_millis(5));
    }
    child.kill().unwrap(); // SIGKILL: no handler runs
    child.wait().unwrap();
    assert!(temp.exists());
    assert!(s.run(&["run", "-s", "fig2", "-c", "pfc", "--out", "next"]).status.success());
    assert!(!temp.exists(), "the stale temporary of the killed run is removed");
    assert!(!s.work().join("killed").exists());
    s.assert_intact();
}

// 4 and 5. Huge values: rejected with a one-line error, never inf in a file, never a hang

#[test]
fn huge_values_are_rejected_before_anything_runs() {
    let s = Scratch::new();
    let cases = [
        ("table.toml", "[reference]\nkind = \"table\"\npoints = [[0, 1e308], [5, -1e308]]\n", "reference.points"),
        ("constant.toml", "[reference]\nkind = \"constant\"\nvalue = 1e308\n", "reference.value"),
        ("d2.toml", "[disturbance]\nd2 = 1e308\n", "disturbance.d2"),
        ("long.toml", "duration = 3e299\ncontrol_period = 1e299\n", "control_period"),
    ];
    for (name, text, field) in cases {
        let sc = s.file(name, text);
        let start = Instant::now();
        let o = s.run(&["run", "-s", &sc, "-c", "pfc-ndo", "--out", "o", "--plot"]);
        assert_refused(&o, field);
        assert!(start.elapsed() < Duration::from_secs(20), "{name}: took {:?}", start.elapsed());
        assert!(!s.work().join("o").exists());
    }
    s.assert_intact();
}

#[test]
#[ignore = "slow tier: cargo test --workspace -- --include-ignored runs it (CI does)"]
fn no_file_ever_holds_a_non_finite_number() {
    let s = Scratch::new();
    // the largest values the bounds allow, on every controller
    let sc = s.file(
        "extreme.toml",
        "[reference]\nkind = \"table\"\npoints = [[0, 90], [1, -90]]\n[disturbance]\nd1 = 1000\nd2 = -10000\nd3 = 1000\n[uncertainty]\nf1 = 10\nb2 = 10\n",
    );
    let o = s.run(&["compare", "-s", &sc, "--out", "x", "--plot"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let o = s.run(&["campaign", "-s", &sc, "--samples", "3", "--out", "c"]);
    assert_eq!(o.status.code(), Some(2), "a campaign needs bounds below 1: {}", stderr(&o));
    let sc2 = s.file(
        "extreme2.toml",
        "[reference]\nkind = \"constant\"\nvalue = 90\n[disturbance]\nd2 = 10000\n[uncertainty]\nf1 = 0.9\n",
    );
    let o = s.run(&["campaign", "-s", &sc2, "--samples", "3", "--out", "c"]);
    assert!(o.status.success(), "{}", stderr(&o));
    for dir in ["x", "c"] {
        scan_for_non_finite(&s.work().join(dir));
    }
    s.assert_intact();
}

fn scan_for_non_finite(dir: &Path) {
    for e in fs::read_dir(dir).unwrap().flatten() {
        let p = e.path();
        if p.is_dir() {
            scan_for_non_finite(&p);
            continue;
        }
        let ext = p.extension().and_then(|x| x.to_str()).unwrap_or("");
        if !["csv", "json", "md"].contains(&ext) {
            continue;
        }
        let text = fs::read_to_string(&p).unwrap();
        for token in text.split(|c: char| c == ',' || c == '|' || c.is_whitespace() || c == ':' || c == '[' || c == ']')
        {
            let t = token.trim_matches(|c| c == '"' || c == '(' || c == ')');
            let lower = t.to_ascii_lowercase();
            assert!(
                !["inf", "-inf", "+inf", "nan", "infinity", "-infinity"].contains(&lower.as_str()),
                "{}: {t}",
                p.display()
            );
        }
    }
}

// 7. Aborts instead of exit 2

#[test]
#[ignore = "slow tier: cargo test --workspace -- --include-ignored runs it (CI does)"]
fn a_closed_stdout_keeps_the_exit_code() {
    let s = Scratch::new();
    for (args, code) in [
        (
            vec![
                "campaign",
                "-s",
                "fig2",
                "--samples",
                "4",
                "--out",
                "c1",
                "--require",
                "pfc-ndo.divergence_rate <= 0",
            ],
            0,
        ),
        (vec!["campaign", "-s", "fig2", "--samples", "4", "--out", "c2", "--require", "pfc-ndo.iae_max < 0"], 1),
        (vec!["scenarios", "show", "fig4"], 0),
        (vec!["compare", "-s", "fig2"], 0),
    ] {
        let mut child =
            rpfc().args(&args).current_dir(s.work()).stdout(Stdio::piped()).stderr(Stdio::piped()).spawn().unwrap();
        drop(child.stdout.take()); // the reader goes away at once
        let o = child.wait_with_output().unwrap();
        assert_eq!(o.status.code(), Some(code), "{args:?}: {}", stderr(&o));
        assert!(!stderr(&o).contains("panicked"), "{}", stderr(&o));
    }
    s.assert_intact();
}

#[test]
fn oversized_inputs_are_refused_before_reading() {
    let s = Scratch::new();
    let big = s.work().join("big.toml");
    let f = fs::File::create(&big).unwrap();
    f.set_len(4 << 30).unwrap(); // a sparse 4 GiB file
    let o = s.run(&["run", "-s", "big.toml", "-c", "pfc"]);
    assert_refused(&o, "16 MiB");
    fs::remove_file(&big).unwrap();
    // timing whose sample buffer would not fit: an error, not an abort
    let sc = s.file("hour.toml", "duration = 3600\n");
    let o = s.run(&["timing", "-s", &sc, "--repeats", "100000", "--controllers", "pfc"]);
    assert_refused(&o, "--repeats");
    s.assert_intact();
}

// 9. Validation gaps (the scenario cases are in rpfc-sim's tests/malformed/)

#[test]
fn corners_with_a_distribution_is_an_error() {
    let s = Scratch::new();
    let o = s.run(&["campaign", "-s", "fig2", "--corners", "--distribution", "normal", "--out", "c"]);
    assert_refused(&o, "--distribution");
    assert!(!s.work().join("c").exists());
    s.assert_intact();
}

#[test]
fn too_short_and_too_fine_runs_are_errors() {
    let s = Scratch::new();
    for (text, field) in
        [("duration = 0.005\n", "duration"), ("control_period = 1e-10\nintegration_step = 1e-10\n", "control_period")]
    {
        let sc = s.file("t.toml", text);
        assert_refused(&s.run(&["run", "-s", &sc, "-c", "pfc", "--out", "o"]), field);
    }
    s.assert_intact();
}

// 10. Output formats

#[test]
fn errors_are_one_line_and_escape_control_characters() {
    let s = Scratch::new();
    let long_line = format!("duration = 10\nx = \"{}\"\n", "y".repeat(1 << 20));
    let sc = s.file("long_line.toml", &long_line);
    let o = s.run(&["run", "-s", &sc, "-c", "pfc"]);
    assert_refused(&o, "line 2");
    assert!(o.stderr.len() < 1000, "{} bytes of stderr", o.stderr.len());
    let sc = s.file("ctrl.toml", "name = \"evil\\u001b[2J\"\n");
    let o = s.run(&["run", "-s", &sc, "-c", "pfc"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(!o.stderr.contains(&0x1b) && !o.stdout.contains(&0x1b), "no raw escape reaches the terminal");
    let o = rpfc()
        .args(["run", "-s", "fig2", "-c", "pfc", "--out", "bad\u{1b}[2Jname/.."])
        .current_dir(s.work())
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(!o.stderr.contains(&0x1b), "{}", stderr(&o));
    s.assert_intact();
}

#[test]
fn csv_fields_are_quoted() {
    let s = Scratch::new();
    let sc = s.file("q.toml", "name = 'a, \"quoted\" name'\nduration = 2\n");
    let o = s.run(&["compare", "-s", &sc, "--out", "q"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let mut r = csv::Reader::from_path(s.work().join("q/summary.csv")).unwrap();
    let width = r.headers().unwrap().len();
    for rec in r.records() {
        let rec = rec.unwrap();
        assert_eq!(rec.len(), width);
        assert_eq!(&rec[0], "a, \"quoted\" name");
    }
    s.assert_intact();
}

#[test]
fn long_directory_names_and_new_parents_work() {
    let s = Scratch::new();
    let name = "d".repeat(250);
    let out = format!("p1/p2/{name}");
    let o = s.run(&["run", "-s", "fig2", "-c", "pfc", "--out", &out]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(s.work().join(&out).join("trace.csv").exists());
    s.assert_intact();
}

// 8. Unbounded memory

/// The child's peak resident set so far (`VmHWM` of /proc/<pid>/status, kB), if readable.
fn peak_rss_kb(pid: u32) -> Option<u64> {
    let status = fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    status
        .lines()
        .find_map(|l| l.strip_prefix("VmHWM:"))
        .and_then(|v| v.trim().trim_end_matches("kB").trim().parse().ok())
}

/// Follow a child's peak RSS (VmHWM only grows) until it exits; the last reading before
/// the exit (polled every 5 ms).
fn run_and_measure(s: &Scratch, args: &[&str]) -> (Output, u64) {
    let mut child =
        rpfc().args(args).current_dir(s.work()).stdout(Stdio::null()).stderr(Stdio::piped()).spawn().unwrap();
    let mut peak = 0;
    while child.try_wait().unwrap().is_none() {
        if let Some(kb) = peak_rss_kb(child.id()) {
            peak = peak.max(kb);
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    (child.wait_with_output().unwrap(), peak)
}

/// Memory does not follow the run's length: ten times longer a flight (6 000 against
/// 60 000 samples; a trace held in memory would add about 14 MB) peaks within 4 MB of the
/// short one, in `run --out` (the trace is streamed, the metrics are online) and in a
/// campaign (no trace is kept). A 15-byte scenario once held 1.25 GB in `run` and 10 GB in
/// a campaign; the peak also stays under 64 MB.
#[test]
#[ignore = "slow tier: cargo test --workspace -- --include-ignored runs it (CI does)"]
fn memory_does_not_grow_with_the_runs_length() {
    if !Path::new("/proc/self/status").exists() {
        return; // no way to read a child's peak RSS here
    }
    let s = Scratch::new();
    let mut peaks = Vec::new();
    for (name, duration) in [("short", 60), ("long", 600)] {
        let sc = s.file(&format!("{name}.toml"), &format!("duration = {duration}\n"));
        let out = format!("r-{name}");
        let (o, run_kb) = run_and_measure(&s, &["run", "-s", &sc, "-c", "pfc-ndo", "--out", &out]);
        assert!(o.status.success(), "{}", stderr(&o));
        let trace = fs::metadata(s.work().join(&out).join("trace.csv")).unwrap().len();
        let out = format!("c-{name}");
        let (o, camp_kb) =
            run_and_measure(&s, &["campaign", "-s", &sc, "--samples", "2", "--controllers", "pfc-ndo", "--out", &out]);
        assert!(o.status.success(), "{}", stderr(&o));
        assert!(run_kb > 0 && camp_kb > 0);
        assert!(run_kb < 64 * 1024, "run --out peaked at {run_kb} kB");
        assert!(camp_kb < 64 * 1024, "campaign peaked at {camp_kb} kB");
        peaks.push((trace, run_kb, camp_kb));
    }
    let ((short_trace, short_run, short_camp), (long_trace, long_run, long_camp)) = (peaks[0], peaks[1]);
    assert!(long_trace > 9 * short_trace && long_trace > 12_000_000, "traces {short_trace} and {long_trace} B");
    assert!(long_run < short_run + 4 * 1024, "run --out peaked at {short_run} kB for 60 s, {long_run} kB for 600 s");
    assert!(long_camp < short_camp + 4 * 1024, "campaign peaked at {short_camp} kB for 60 s, {long_camp} kB for 600 s");
    s.assert_intact();
}
