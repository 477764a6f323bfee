//! `rpfc envelope`: the files, their independence of threads and shards (a 3 x 3 grid
//! byte-identical on 1 and 2 threads and as 3 merged shards), the merge's refusals, and
//! bad input (exit 2, one line naming the option, nothing written).

use super::support::files_of;
use super::support::rpfc;
use std::path::Path;
use std::process::Output;

/// A 1 s scenario (a 5 deg step at 0.2 s) with fig2's uncertainty box.
const SHORT: &str = "name = \"short\"\nduration = 1.0\n[reference]\nkind = \"step\"\nfinal = 5.0\ntime = 0.2\n[uncertainty]\nf1 = 0.3\nb1 = 0.3\nf2 = 0.3\nb2 = 0.3\ntau = 0.1\n[disturbance]\nd1 = 0.0686\nd2 = 232.0\nd3 = 1.0\n";

fn base(scenario: &Path) -> Vec<String> {
    [
        "envelope",
        "--scenario",
        scenario.to_str().unwrap(),
        "--mach",
        "1.5:3.5:1",
        "--altitude",
        "0:20000:10000",
        "--samples",
        "3",
        "--controllers",
        "pfc,sdre",
        "--seed",
        "5",
    ]
    .map(String::from)
    .to_vec()
}

fn run(args: &[String], extra: &[&str]) -> Output {
    rpfc().args(args).args(extra).output().unwrap()
}

fn ok(o: &Output) {
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

/// Every file of a directory (marker aside), name and bytes, sorted.
#[test]
#[ignore = "slow tier: cargo test --workspace -- --include-ignored runs it (CI does)"]
fn three_by_three_is_identical_on_threads_and_merged_shards() {
    let tmp = tempfile::tempdir().unwrap();
    let sc = tmp.path().join("short.toml");
    std::fs::write(&sc, SHORT).unwrap();
    let args = base(&sc);
    let one = tmp.path().join("one");
    ok(&run(&args, &["--threads", "1", "--out", one.to_str().unwrap()]));
    let two = tmp.path().join("two");
    ok(&run(&args, &["--threads", "2", "--out", two.to_str().unwrap()]));
    let mut shards = Vec::new();
    for k in 0..3 {
        let d = tmp.path().join(format!("s{k}"));
        ok(&run(&args, &["--shard", &format!("{k}/3"), "--threads", "2", "--out", d.to_str().unwrap()]));
        shards.push(d);
    }
    let merged = tmp.path().join("merged");
    let o = rpfc().args(["envelope", "merge"]).args(&shards).arg("--out").arg(&merged).output().unwrap();
    ok(&o);
    let want = files_of(&one);
    let names: Vec<&str> = want.iter().map(|(n, _)| n.as_str()).collect();
    let mut expected: Vec<&str> = rpfc_sim::jobs::envelope::ENVELOPE_FILES.to_vec();
    expected.push("envelope.json");
    expected.sort_unstable();
    assert_eq!(names, expected);
    assert!(files_of(&two) == want, "2 threads differ from 1");
    assert!(files_of(&merged) == want, "3 merged shards differ from one machine");

    // envelope.csv: the header, 9 points x 2 controllers, in grid order
    let csv = String::from_utf8(want[names.iter().position(|n| *n == "envelope.csv").unwrap()].1.clone()).unwrap();
    let lines: Vec<&str> = csv.lines().collect();
    assert_eq!(lines[0], rpfc_sim::jobs::envelope::header(false));
    assert_eq!(lines.len(), 1 + 9 * 2);
    assert!(lines[1].starts_with("1.5,0,pfc,3,") && lines[18].starts_with("3.5,20000,sdre,3,"), "{csv}");
    let summary = std::fs::read_to_string(one.join("summary.md")).unwrap();
    assert!(summary.contains("| pfc |") && summary.contains("worst point"), "{summary}");

    // a shard changed after it was written is refused, naming it, and nothing is written
    std::fs::write(shards[1].join("summary.md"), "forged\n").unwrap();
    let bad = tmp.path().join("bad");
    let o = rpfc().args(["envelope", "merge"]).args(&shards).arg("--out").arg(&bad).output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("s1") && err.contains("summary.md") && err.contains("SHA-256"), "{err}");
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(!bad.exists());
    // a missing shard
    let o = rpfc().args(["envelope", "merge"]).args([&shards[2], &shards[0]]).arg("--out").arg(&bad).output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.code() == Some(2) && err.contains("points 3..6 are missing"), "{err}");
    assert!(!bad.exists());
}

#[test]
fn bad_input_is_one_line_and_exit_2() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("o");
    for (args, fragment) in [
        (vec!["--mach", "3:1:0.5", "--altitude", "0"], "--mach = 3:1:0.5: expected"),
        (vec!["--mach", "2", "--altitude", "0:50000:1000"], "--altitude = 0:50000:1000: expected"),
        (vec!["--mach", "nan", "--altitude", "0"], "--mach = nan"),
        (vec!["--mach", "2", "--altitude", "0", "--shard", "1/2"], "--shard = 1/2"),
        (vec!["--mach", "2", "--altitude", "0", "--slurm", "2"], "--slurm = 2"),
        (vec!["--mach", "2", "--altitude", "0", "--samples", "0"], "--samples = 0"),
    ] {
        let o = rpfc().args(["envelope", "-s", "fig2"]).args(&args).arg("--out").arg(&out).output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(fragment) && err.lines().count() == 1, "{args:?}: {err}");
        assert!(!out.exists(), "{args:?}");
    }
}

#[test]
#[ignore = "slow tier: cargo test --workspace -- --include-ignored runs it (CI does)"]
fn margins_columns_and_heatmaps_merge_identically() {
    let tmp = tempfile::tempdir().unwrap();
    let sc = tmp.path().join("short.toml");
    std::fs::write(&sc, SHORT).unwrap();
    let mut args = base(&sc);
    args.extend(["--margins".to_string()]);
    let one = tmp.path().join("one");
    ok(&run(&args, &["--out", one.to_str().unwrap()]));
    let shards: Vec<_> = (0..2).map(|k| tmp.path().join(format!("m{k}"))).collect();
    for (k, d) in shards.iter().enumerate() {
        ok(&run(&args, &["--shard", &format!("{k}/2"), "--out", d.to_str().unwrap()]));
    }
    let merged = tmp.path().join("merged");
    ok(&rpfc().args(["envelope", "merge"]).args(&shards).arg("--out").arg(&merged).output().unwrap());
    let want = files_of(&one);
    assert!(files_of(&merged) == want);
    let names: Vec<&str> = want.iter().map(|(n, _)| n.as_str()).collect();
    for f in ["gm_lower_db.svg", "gm_upper_db.png", "pm_deg.svg", "dm_s.png"] {
        assert!(names.contains(&f), "{names:?}");
    }
    let csv = std::fs::read_to_string(one.join("envelope.csv")).unwrap();
    let header = rpfc_sim::jobs::envelope::header(true);
    assert!(csv.starts_with(&header));
    let columns = header.split(',').count();
    assert!(columns > 14, "{header}");
    assert!(csv.lines().skip(1).all(|l| l.split(',').count() == columns), "{csv}");
    // a shard with margins does not merge with one without
    let plain = tmp.path().join("plain1");
    ok(&run(&base(&sc), &["--shard", "1/2", "--out", plain.to_str().unwrap()]));
    let o = rpfc()
        .args(["envelope", "merge"])
        .arg(&shards[0])
        .arg(&plain)
        .arg("--out")
        .arg(tmp.path().join("x"))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.code() == Some(2) && err.contains("other settings"), "{err}");
}

/// `--margins --loop sensors`: every row names its break point and carries the
/// multi-loop disk margin, the manifest and summary.md say where the loop is broken, the
/// disk heatmap is drawn; `--loop` without `--margins` and a bad break point are refused.
#[test]
fn margins_take_the_break_point() {
    let tmp = tempfile::tempdir().unwrap();
    let sc = tmp.path().join("short.toml");
    std::fs::write(&sc, SHORT).unwrap();
    let out = tmp.path().join("s");
    let args = ["envelope", "-s", sc.to_str().unwrap(), "--mach", "3", "--altitude", "6096", "--samples", "1"];
    ok(&rpfc()
        .args(args)
        .args(["--controllers", "pfc-ndo", "--margins", "--loop", "sensors", "--out"])
        .arg(&out)
        .output()
        .unwrap());
    let csv = std::fs::read_to_string(out.join("envelope.csv")).unwrap();
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let row: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |name: &str| row[header.iter().position(|h| *h == name).unwrap()];
    assert_eq!(col("margins_loop"), "sensors");
    let alpha: f64 = col("disk_alpha").parse().unwrap();
    assert!(alpha > 0.0 && alpha < 2.0 && col("disk_at").ends_with(":centre"), "{row:?}");
    let json = std::fs::read_to_string(out.join("envelope.json")).unwrap();
    assert!(json.contains("\"margins_loop\": \"sensors\""), "{json}");
    let md = std::fs::read_to_string(out.join("summary.md")).unwrap();
    assert!(md.contains("loop broken at every measurement") || md.contains("`--loop sensors`"), "{md}");
    assert!(out.join("disk_alpha.png").exists());
    for (extra, fragment) in [(vec!["--loop", "sensors"], "--margins"), (vec!["--margins", "--loop", "fin"], "--loop")]
    {
        let bad = tmp.path().join("bad");
        let o = rpfc().args(args).args(&extra).arg("--out").arg(&bad).output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{extra:?}: {err}");
        assert!(err.contains(fragment), "{extra:?}: {err}");
        assert!(!bad.exists());
    }
}
