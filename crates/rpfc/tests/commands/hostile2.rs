//! A hostile user against the real binary, second pass (issue 20): forged markers and
//! temporaries, kept directories, trailing slashes, FIFOs, killed writers inside an
//! output, a full stdout, `plot`, the Slurm merge, unbounded input in messages.

use super::support::rpfc;
use std::fs;
use std::os::unix::fs::{MetadataExt as _, PermissionsExt as _};
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

struct Scratch {
    _dir: tempfile::TempDir,
    work: PathBuf,
}

impl Scratch {
    fn new() -> Self {
        let dir = tempfile::Builder::new().prefix("rpfc-hostile2-").tempdir().unwrap();
        let work = dir.path().join("work");
        fs::create_dir(&work).unwrap();
        Self { _dir: dir, work }
    }
    fn run(&self, args: &[&str]) -> Output {
        run_within(rpfc().args(args).current_dir(&self.work), 120)
    }
    fn p(&self, rel: &str) -> PathBuf {
        self.work.join(rel)
    }
    fn write(&self, rel: &str, text: &str) -> String {
        let p = self.p(rel);
        fs::create_dir_all(p.parent().unwrap()).unwrap();
        fs::write(&p, text).unwrap();
        p.to_string_lossy().into_owned()
    }
}

/// Run, killing the process after `secs` (a hang is a failure, not a stuck test).
fn run_within(cmd: &mut Command, secs: u64) -> Output {
    let mut child = cmd.stdin(Stdio::null()).stdout(Stdio::piped()).stderr(Stdio::piped()).spawn().unwrap();
    let start = Instant::now();
    while child.try_wait().unwrap().is_none() {
        if start.elapsed() > Duration::from_secs(secs) {
            child.kill().unwrap();
            panic!("rpfc hung for {secs} s: {cmd:?}");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    child.wait_with_output().unwrap()
}

fn err(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn refused(o: &Output, fragment: &str) {
    let e = err(o);
    assert_eq!(o.status.code(), Some(2), "{e}");
    assert!(e.contains(fragment), "expected '{fragment}' in: {e}");
    assert_eq!(e.trim_end().lines().count(), 1, "one line: {e}");
}

fn ok(o: &Output) {
    assert!(o.status.success(), "{}", err(o));
}

fn temporaries(dir: &Path) -> Vec<PathBuf> {
    fs::read_dir(dir)
        .unwrap()
        .flatten()
        .filter(|e| e.file_name().to_string_lossy().starts_with(".rpfc-tmp"))
        .map(|e| e.path())
        .collect()
}

fn wait_for_temporary(dir: &Path) -> PathBuf {
    let start = Instant::now();
    loop {
        if let Some(t) = fs::read_dir(dir).ok().and_then(|_| temporaries(dir).into_iter().next()) {
            if t.join(".rpfc-output").exists() {
                return t;
            }
        }
        assert!(start.elapsed() < Duration::from_secs(60), "no temporary directory appeared");
        std::thread::sleep(Duration::from_millis(5));
    }
}

/// Item 3: a marker a user wrote (or copied) never makes rpfc delete the user's files.
#[test]
fn forged_markers_and_copied_temporaries_delete_nothing() {
    let s = Scratch::new();
    s.write("mine/thesis.tex", "user data");
    s.write("mine/data.csv", "user data");
    let forged = r#"{"rpfc":"0.1.0","command":"rpfc reproduce","kind":"reproduce","complete":true,"host":"h","boot_id":"b","pid":1,
        "files":[{"path":"thesis.tex","size":9,"sha256":"0000000000000000000000000000000000000000000000000000000000000000"},{"path":"data.csv"}]}"#;
    s.write("mine/.rpfc-output", forged);
    for args in [vec!["reproduce", "--out", "mine"], vec!["run", "-s", "fig2", "-c", "pfc", "--out", "mine", "--force"]]
    {
        refused(&s.run(&args), "changed since rpfc wrote it");
    }
    // the marker of an older rpfc (a list of names, no digests) proves nothing either
    s.write("mine/.rpfc-output", r#"{"rpfc":"0.1.0","command":"x","host":"h","pid":1,"boot_id":"b","complete":true,"files":["thesis.tex","data.csv"],"kind":"reproduce"}"#);
    refused(&s.run(&["reproduce", "--out", "mine"]), "damaged rpfc marker");
    assert_eq!(fs::read_to_string(s.p("mine/thesis.tex")).unwrap(), "user data");
    assert_eq!(fs::read_to_string(s.p("mine/data.csv")).unwrap(), "user data");

    // a temporary of a killed rpfc, and a copy of it with the user's file: only rpfc's own
    // files of the real one go
    let hour = s.write("hour.toml", "duration = 3600\n");
    let mut child = rpfc()
        .args(["run", "-s", &hour, "-c", "pfc", "--out", "killed"])
        .current_dir(&s.work)
        .stdout(Stdio::null())
        .spawn()
        .unwrap();
    let temp = wait_for_temporary(&s.work);
    std::thread::sleep(Duration::from_millis(200));
    child.kill().unwrap(); // SIGKILL: no handler runs
    child.wait().unwrap();
    let copy = s.p(".rpfc-tmp-1-copied");
    fs::create_dir(&copy).unwrap();
    for e in fs::read_dir(&temp).unwrap().flatten() {
        if e.file_type().unwrap().is_file() {
            fs::copy(e.path(), copy.join(e.file_name())).unwrap();
        }
    }
    fs::write(copy.join("notes.txt"), "user data").unwrap();
    fs::write(temp.join("notes.txt"), "user data").unwrap(); // a user's file inside the real one
    let o = s.run(&["run", "-s", "fig2", "-c", "pfc", "--out", "next"]);
    ok(&o);
    assert!(err(&o).contains("kept") && err(&o).contains("notes.txt"), "says what it kept: {}", err(&o));
    assert_eq!(fs::read_to_string(temp.join("notes.txt")).unwrap(), "user data");
    assert!(!temp.join("trace.csv").exists(), "rpfc's own partial file is removed");
    assert!(copy.join("trace.csv").exists() && copy.join("notes.txt").exists(), "a copy is not rpfc's");
}

/// A marker rpfc wrote, edited to list a user's file outside the output (`../notes.txt`,
/// with that file's true size and SHA-256, and a declared directory `..`): rpfc refuses it
/// as damaged, with or without `--force`, for every writer and the Slurm merge, and the
/// user's file stays. (Before session 10, `run --force` replaced the output and deleted
/// `../notes.txt` as "an old file of the output".)
#[test]
fn a_marker_naming_a_path_outside_its_directory_deletes_nothing() {
    let s = Scratch::new();
    ok(&s.run(&["run", "-s", "fig2", "-c", "pfc", "--out", "out"]));
    s.write("notes.txt", "user data");
    let sha = rpfc_sim::digest::sha256_hex(b"user data");
    let marker = fs::read_to_string(s.p("out/.rpfc-output")).unwrap();
    let m: serde_json::Value = serde_json::from_str(&marker).unwrap();
    for (path, dirs) in
        [("../notes.txt", None), ("x/../../notes.txt", None), ("/etc/hostname", None), ("metrics.json", Some(".."))]
    {
        let mut forged = m.clone();
        if path != "metrics.json" {
            forged["files"].as_array_mut().unwrap().push(serde_json::json!({"path": path, "size": 9, "sha256": sha}));
        }
        if let Some(d) = dirs {
            forged["declared_dirs"] = serde_json::json!([d]);
            forged["slurm"] = serde_json::json!("run");
        }
        fs::write(s.p("out/.rpfc-output"), serde_json::to_string(&forged).unwrap()).unwrap();
        for args in [
            vec!["run", "-s", "fig2", "-c", "pfc", "--out", "out", "--force"],
            vec!["compare", "-s", "fig2", "--out", "out", "--force"],
            vec!["plot", "out"],
        ] {
            refused(&s.run(&args), "damaged rpfc marker");
        }
        assert_eq!(fs::read_to_string(s.p("notes.txt")).unwrap(), "user data", "{path}");
    }
    // the marker as rpfc wrote it: replaced with --force as always
    fs::write(s.p("out/.rpfc-output"), marker).unwrap();
    ok(&s.run(&["run", "-s", "fig2", "-c", "pfc", "--out", "out", "--force"]));
    assert_eq!(fs::read_to_string(s.p("notes.txt")).unwrap(), "user data");
}

/// Item 4: an existing directory (empty, or an earlier output replaced with --force) is
/// kept: its inode and mode (setgid, private) stay.
#[test]
fn an_existing_directory_keeps_its_inode_and_mode() {
    let s = Scratch::new();
    let d = s.p("private");
    fs::create_dir(&d).unwrap();
    fs::set_permissions(&d, fs::Permissions::from_mode(0o2700)).unwrap();
    let before = fs::metadata(&d).unwrap();
    for extra in [None, Some("--force")] {
        let mut args = vec!["run", "-s", "fig2", "-c", "pfc", "--out", "private"];
        args.extend(extra);
        ok(&s.run(&args));
        let m = fs::metadata(&d).unwrap();
        assert_eq!((m.ino(), m.mode() & 0o7777, m.gid()), (before.ino(), 0o2700, before.gid()));
        assert!(d.join("trace.csv").exists() && d.join("metrics.json").exists());
        assert!(temporaries(&d).is_empty() && temporaries(&s.work).is_empty());
    }
    // compare into it (sub-directories), then a run again: the old files go, the directory stays
    ok(&s.run(&["compare", "-s", "fig2", "--out", "private", "--force"]));
    ok(&s.run(&["run", "-s", "fig2", "-c", "pfc", "--out", "private", "--force"]));
    assert!(!d.join("pfc").exists() && d.join("trace.csv").exists());
    assert_eq!(fs::metadata(&d).unwrap().ino(), before.ino());
}

/// Item 5: `--out link/` is the link, refused, not the directory it points to.
#[test]
fn a_trailing_slash_does_not_follow_a_link() {
    let s = Scratch::new();
    s.write("target/keep.txt", "user data");
    std::os::unix::fs::symlink(s.p("target"), s.p("link")).unwrap();
    for out in ["link/", "link//", "link"] {
        refused(&s.run(&["run", "-s", "fig2", "-c", "pfc", "--force", "--out", out]), "symbolic link");
    }
    assert_eq!(fs::read_dir(s.p("target")).unwrap().count(), 1);
}

fn mkfifo(p: &Path) {
    assert!(Command::new("mkfifo").arg(p).status().unwrap().success());
}

/// Item 8: a FIFO (or a directory) where rpfc reads a file is refused at once.
#[test]
fn fifos_never_hang() {
    let s = Scratch::new();
    ok(&s.run(&["campaign", "-s", "fig2", "--samples", "4", "--controllers", "pfc", "--shard", "0/2", "--out", "a"]));
    ok(&s.run(&["campaign", "-s", "fig2", "--samples", "4", "--controllers", "pfc", "--shard", "1/2", "--out", "b"]));
    for f in ["runs.csv", "campaign.json"] {
        let p = s.p(&format!("b/{f}"));
        let saved = fs::read(&p).unwrap();
        fs::remove_file(&p).unwrap();
        mkfifo(&p);
        let o = run_within(rpfc().args(["campaign", "merge", "a", "b", "--out", "m"]).current_dir(&s.work), 30);
        refused(&o, "FIFO");
        fs::remove_file(&p).unwrap();
        fs::write(&p, saved).unwrap();
    }
    ok(&s.run(&["campaign", "show-run", "a", "1"]));
    ok(&s.run(&["run", "-s", "fig2", "-c", "pfc", "--out", "r"]));
    fs::remove_file(s.p("r/metrics.json")).unwrap();
    mkfifo(&s.p("r/metrics.json"));
    let o = run_within(rpfc().args(["plot", "r"]).current_dir(&s.work), 30);
    assert_eq!(o.status.code(), Some(2), "{}", err(&o));
    assert!(err(&o).contains("FIFO"), "{}", err(&o));
    mkfifo(&s.p("sc.toml"));
    let o = run_within(rpfc().args(["run", "-s", "./sc.toml", "-c", "pfc"]).current_dir(&s.work), 30);
    assert_eq!(o.status.code(), Some(2), "{}", err(&o));
}

/// Item 9: a writer killed inside an rpfc output (replacing it, or drawing its figure)
/// leaves a temporary that the next `plot DIR` or `--force` recognises and removes.
#[test]
#[ignore = "slow tier: cargo test --workspace -- --include-ignored runs it (CI does)"]
fn a_writer_killed_inside_an_output_does_not_block_it() {
    let s = Scratch::new();
    ok(&s.run(&["run", "-s", "fig2", "-c", "pfc", "--out", "out"]));
    let hour = s.write("hour.toml", "duration = 3600\n");
    let mut child = rpfc()
        .args(["run", "-s", &hour, "-c", "pfc", "--out", "out", "--force"])
        .current_dir(&s.work)
        .stdout(Stdio::null())
        .spawn()
        .unwrap();
    let temp = wait_for_temporary(&s.p("out"));
    // while it lives, the output is busy
    refused(&s.run(&["plot", "out"]), "being written by another rpfc process");
    child.kill().unwrap();
    child.wait().unwrap();
    assert!(temp.exists());
    ok(&s.run(&["plot", "out"]));
    assert!(!temp.exists());
    ok(&s.run(&["run", "-s", "fig2", "-c", "pfc", "--out", "out", "--force"]));
}

/// Item 16: stdout full after the output is in place: exit 0 and a warning (exit 2
/// always means nothing was written); without --out, stdout is the product: exit 2.
#[test]
fn a_full_stdout_after_the_output_is_written() {
    let s = Scratch::new();
    let full = || fs::OpenOptions::new().write(true).open("/dev/full").unwrap();
    let o = rpfc()
        .args(["run", "-s", "fig2", "-c", "pfc", "--out", "d"])
        .current_dir(&s.work)
        .stdout(full())
        .stderr(Stdio::piped())
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(0), "{}", err(&o));
    assert!(err(&o).contains("warning: writing to standard output"), "{}", err(&o));
    assert!(s.p("d/trace.csv").exists());
    let o = rpfc()
        .args(["run", "-s", "fig2", "-c", "pfc"])
        .current_dir(&s.work)
        .stdout(full())
        .stderr(Stdio::piped())
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2), "{}", err(&o));
}

/// Item 17: `plot --out` inside an output is recorded in its marker; a figure rpfc wrote
/// is replaced by the next `plot --out --force` (refused without it), an edited one
/// never; a missing metrics.json is named.
#[test]
#[ignore = "slow tier: cargo test --workspace -- --include-ignored runs it (CI does)"]
fn plot_records_and_recognises_its_figures() {
    let s = Scratch::new();
    ok(&s.run(&["run", "-s", "fig2", "-c", "pfc", "--out", "d"]));
    ok(&s.run(&["plot", "d", "--out", "d/new.svg"]));
    ok(&s.run(&["run", "-s", "fig2", "-c", "pfc", "--out", "d", "--force"]));
    assert!(!s.p("d/new.svg").exists());
    ok(&s.run(&["plot", "d", "--out", "d/new.svg"]));
    refused(&s.run(&["plot", "d", "--out", "d/new.svg"]), "use --force to replace it");
    ok(&s.run(&["plot", "d", "--out", "d/new.svg", "--force"]));
    ok(&s.run(&["plot", "d", "--out", "fig.svg"]));
    ok(&s.run(&["plot", "d", "--out", "fig.png"]));
    for f in ["fig.svg", "fig.png"] {
        refused(&s.run(&["plot", "d", "--out", f]), "is a figure rpfc wrote earlier: use --force to replace it");
        ok(&s.run(&["plot", "d", "--out", f, "--force"]));
    }
    fs::write(s.p("fig.svg"), "<svg>edited</svg>").unwrap();
    refused(&s.run(&["plot", "d", "--out", "fig.svg"]), "not a figure rpfc wrote");
    refused(&s.run(&["plot", "d", "--out", "fig.svg", "--force"]), "not a figure rpfc wrote");
    assert_eq!(fs::read_to_string(s.p("fig.svg")).unwrap(), "<svg>edited</svg>");
    ok(&s.run(&["run", "-s", "fig2", "-c", "pfc", "--out", "e"]));
    fs::remove_file(s.p("e/metrics.json")).unwrap();
    let o = s.run(&["plot", "e"]);
    refused(&o, "metrics.json: missing");
    assert!(!err(&o).contains("line 0"), "{}", err(&o));
}

/// Item 2: the Slurm merge job adds only to the directory its own submission prepared.
#[test]
#[ignore = "slow tier: cargo test --workspace -- --include-ignored runs it (CI does)"]
fn the_slurm_merge_adds_only_to_its_own_submission() {
    let s = Scratch::new();
    ok(&s.run(&["campaign", "-s", "fig2", "--samples", "4", "--controllers", "pfc", "--out", "plain"]));
    let before = fs::read(s.p("plain/runs.csv")).unwrap();
    ok(&s.run(&["campaign", "-s", "fig2", "--samples", "4", "--controllers", "pfc", "--slurm", "2", "--out", "sub"]));
    for k in 0..2 {
        let shard = format!("{k}/2");
        let out = format!("sub/slurm/shard-{k}");
        ok(&s.run(&[
            "campaign",
            "-s",
            "fig2",
            "--samples",
            "4",
            "--controllers",
            "pfc",
            "--shard",
            &shard,
            "--out",
            &out,
            "--force",
        ]));
    }
    let merge = |out: &str| {
        s.run(&["campaign", "merge", "--slurm-merge", "sub/slurm/shard-0", "sub/slurm/shard-1", "--out", out])
    };
    refused(&merge("plain"), "was not prepared by `rpfc campaign --slurm`");
    assert_eq!(fs::read(s.p("plain/runs.csv")).unwrap(), before);
    ok(&merge("sub"));
    assert_eq!(fs::read(s.p("sub/runs.csv")).unwrap(), before, "the merge is the one-machine campaign");
    // the whole submission, merged, is replaceable with --force (shards, scripts, files)
    ok(&s.run(&["run", "-s", "fig2", "-c", "pfc", "--out", "sub", "--force"]));
    assert!(!s.p("sub/slurm").exists(), "{:?}", fs::read_dir(s.p("sub")).unwrap().collect::<Vec<_>>());
}

/// Item 1 (CLI side): reproduce replaces its own report, nothing else without --force.
#[test]
fn reproduce_replaces_only_its_own_report_without_force() {
    let s = Scratch::new();
    ok(&s.run(&["run", "-s", "fig2", "-c", "pfc", "--out", "r"]));
    refused(&s.run(&["reproduce", "--out", "r"]), "holds an earlier rpfc output");
}

/// Item 11: a huge field in a file is quoted clipped, on one line.
#[test]
fn messages_quote_at_most_200_characters_of_input() {
    let s = Scratch::new();
    ok(&s.run(&["run", "-s", "fig2", "-c", "pfc", "--out", "d"]));
    let trace = fs::read_to_string(s.p("d/trace.csv")).unwrap();
    let mut lines: Vec<String> = trace.lines().map(String::from).collect();
    lines[2] = format!("{},{}", "9".repeat(2_000_000), lines[2].split_once(',').unwrap().1);
    fs::write(s.p("d/trace.csv"), lines.join("\n")).unwrap();
    let o = s.run(&["plot", "d"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(err(&o).len() < 2000, "{} bytes", err(&o).len());
    let long = "x".repeat(100_000);
    let o = s.run(&["campaign", "-s", "fig2", "--samples", "2", "--vary", &format!("{long}=0:1"), "--out", "v"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(err(&o).len() < 2000, "{} bytes", err(&o).len());
}

/// Items 6 and 14: one name rule for every way a name comes in (the `name` key, a file's
/// stem): no control or bidirectional characters, and no first character a spreadsheet
/// runs as a formula; and no text cell of any CSV rpfc writes starts one.
#[test]
#[ignore = "slow tier: cargo test --workspace -- --include-ignored runs it (CI does)"]
fn names_and_csv_cells_cannot_carry_formulas_or_reverse_text() {
    let s = Scratch::new();
    for name in ["=HYPERLINK(\"http://x\")", "+1", "-2", "@SUM(A1)", "a\u{202e}txt", "\tx", "\rx", ""] {
        let toml = format!("name = {}\nduration = 1.0\n", toml_string(name));
        let f = s.write("n.toml", &toml);
        refused(&s.run(&["run", "-s", &f, "-c", "pfc"]), "name = ");
    }
    let f = s.write("=evil.toml", "duration = 1.0\n");
    refused(&s.run(&["run", "-s", &f, "-c", "pfc"]), "set a `name` key");
    // the most hostile name accepted, through every CSV writer
    let f =
        s.write("ok.toml", &format!("name = {}\nduration = 1.0\n[uncertainty]\nf1 = 0.2\n", toml_string("a,\"=b\" c")));
    ok(&s.run(&["compare", "-s", &f, "--out", "c"]));
    ok(&s.run(&["campaign", "-s", &f, "--corners", "--controllers", "pfc", "--out", "k"]));
    ok(&s.run(&[
        "envelope",
        "-s",
        &f,
        "--mach",
        "2:3:1",
        "--altitude",
        "10000",
        "--samples",
        "2",
        "--controllers",
        "pfc",
        "--out",
        "e",
    ]));
    ok(&s.run(&["margins", "-s", &f, "--controllers", "pfc", "--alpha", "0:5:5", "--out", "m"]));
    let mut checked = 0;
    for dir in ["c", "k", "e", "m"] {
        for file in csv_files(&s.p(dir)) {
            let mut r = csv::ReaderBuilder::new().has_headers(false).from_path(&file).unwrap();
            let mut header: Vec<String> = Vec::new();
            for (i, rec) in r.records().enumerate() {
                let rec = rec.unwrap();
                if i == 0 {
                    header = rec.iter().map(String::from).collect();
                }
                for (j, cell) in rec.iter().enumerate() {
                    let formula = cell.starts_with(['=', '+', '-', '@', '\t', '\r']);
                    // numbers (-0.5) and rpfc's own corner signs (`+-+-...`) are not formulas
                    let own = cell.parse::<f64>().is_ok() || header.get(j).is_some_and(|h| h == "signs");
                    assert!(!formula || own, "{}: cell '{cell}'", file.display());
                }
            }
            checked += 1;
        }
    }
    assert!(checked >= 4, "{checked} CSV files");
}

fn toml_string(s: &str) -> String {
    let mut out = String::from("\"");
    for c in s.chars() {
        match c {
            '"' => out.push_str("\\\""),
            '\\' => out.push_str("\\\\"),
            c if c.is_control() || !c.is_ascii() => out.push_str(&format!("\\u{:04X}", c as u32)),
            c => out.push(c),
        }
    }
    out.push('"');
    out
}

fn csv_files(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    for e in fs::read_dir(dir).unwrap().flatten() {
        if e.file_type().unwrap().is_dir() {
            out.extend(csv_files(&e.path()));
        } else if e.path().extension().is_some_and(|x| x == "csv") {
            out.push(e.path());
        }
    }
    out
}

/// Item 18: a `--out` with `%` (sbatch's filename patterns) is refused for `--slurm`.
#[test]
fn slurm_refuses_percent_in_paths() {
    let s = Scratch::new();
    refused(&s.run(&["campaign", "-s", "fig2", "--samples", "4", "--slurm", "2", "--out", "a%jb"]), "'%'");
    assert!(!s.p("a%jb").exists());
}

/// Item 12: `--vary` refuses keys that cannot be varied and values not of the key's type,
/// and checks every grid value before the first run.
#[test]
fn vary_refuses_keys_that_do_nothing() {
    let s = Scratch::new();
    let c = |v: &str| s.run(&["campaign", "-s", "fig2", "--samples", "2", "--vary", v, "--out", "v"]);
    refused(&c("seed=0:100"), "seed");
    refused(&c("noise.stream=0:100:1"), "noise.stream");
    assert!(!s.p("v").exists());
}

/// Item 13: show-run refuses an edited campaign.json; a campaign seed a scenario file
/// cannot hold is refused before the campaign (not blamed on `run` afterwards).
#[test]
fn show_run_checks_its_campaign_and_seeds_fit_a_scenario() {
    let s = Scratch::new();
    ok(&s.run(&["campaign", "-s", "fig2", "--samples", "3", "--controllers", "pfc", "--out", "k"]));
    ok(&s.run(&["campaign", "show-run", "k", "2"]));
    let p = s.p("k/campaign.json");
    let text = fs::read_to_string(&p).unwrap();
    fs::write(&p, text.replacen("{", "{ ", 1)).unwrap();
    refused(&s.run(&["campaign", "show-run", "k", "2"]), "changed since rpfc wrote it");
    refused(
        &s.run(&["campaign", "-s", "fig2", "--samples", "3", "--seed", "9223372036854775808", "--out", "b"]),
        "--seed",
    );
}

/// Item 15: odd inputs of `margins` say what they are: an overflowing requirement names
/// itself without printing `inf`; an alpha outside the model's range warns (and still runs).
#[test]
fn margins_says_what_odd_inputs_are() {
    let s = Scratch::new();
    let o = s.run(&["margins", "-s", "fig2", "-c", "pfc", "--require-gm", "1e400"]);
    refused(&o, "--require-gm = a number beyond the range of a double (it reads as infinity)");
    assert!(!err(&o).contains("= inf"), "{}", err(&o));
    let o = s.run(&["margins", "-s", "fig2", "-c", "pfc", "--alpha", "25"]);
    let e = err(&o);
    assert!(e.contains("warning: alpha = 25 deg is outside the model's validity (|alpha| <= 20 deg)"), "{e}");
    let o = s.run(&["margins", "-s", "fig2", "-c", "pfc", "--alpha", "10"]);
    assert!(o.status.success() && !err(&o).contains("warning"), "{}", err(&o));
}
