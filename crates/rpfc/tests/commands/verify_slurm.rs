//! `rpfc verify --slurm N` without a cluster: the generated `slurm/shard.sh` run by hand
//! once per array task (`SLURM_ARRAY_TASK_ID=K`), then `slurm/merge.sh`; the output then
//! holds exactly the files of a one-machine `rpfc verify`, `cases/` included, byte for
//! byte. The merge is re-runnable, adds nothing it did not write, and refuses a file it
//! did not write in `cases/`. (On a real cluster: `slurm.rs`.)

use super::support::{rpfc, temp_dir, tree_of};
use std::path::Path;
use std::process::{Command, Output};

/// Margins at two command levels (one requirement fails at both: `cases/` gets files)
/// and a run metric.
pub(super) const REQS: &str = "[conditions]\nplants = [\"nominal\"]\nalpha = [0.0, 5.0]\n\n[[requirement]]\nname = \"pm\"\nmetric = \"pm\"\nbound = \">= 30 deg\"\n\n[[requirement]]\nname = \"pm-impossible\"\nmetric = \"pm\"\nbound = \">= 179 deg\"\n\n[[requirement]]\nname = \"offset\"\nmetric = \"offset\"\nbound = \"< 0.1 deg\"\n";

fn err(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn script(dir: &Path, name: &str, task: Option<usize>) -> Output {
    let mut c = Command::new("bash");
    c.arg(dir.join("slurm").join(name)).current_dir("/");
    match task {
        Some(k) => c.env("SLURM_ARRAY_TASK_ID", k.to_string()),
        None => c.env_remove("SLURM_ARRAY_TASK_ID"),
    };
    c.output().unwrap()
}

#[test]
fn shard_and_merge_scripts_by_hand_equal_one_machine() {
    let dir = temp_dir("verify-slurm", "by-hand");
    let reqs = dir.join("reqs.toml");
    std::fs::write(&reqs, REQS).unwrap();
    let verify = |extra: &[&str], out: &str| {
        rpfc()
            .arg("verify")
            .arg(&reqs)
            .args(["-s", "fig2", "-c", "pfc-ndo"])
            .args(extra)
            .arg("--out")
            .arg(dir.join(out))
            .output()
            .unwrap()
    };
    let o = verify(&[], "one");
    assert_eq!(o.status.code(), Some(1), "{}", err(&o));
    let one = tree_of(&dir.join("one"), &[]);
    assert!(one.keys().any(|k| k.starts_with("cases/")) && one.contains_key("requirements.json"), "{one:?}");

    let o = verify(&["--slurm", "3", "--threads", "1"], "sub");
    assert_eq!(o.status.code(), Some(0), "{}", err(&o));
    let sub = dir.join("sub");
    assert!(tree_of(&sub, &["slurm"]).is_empty(), "only the scripts and the inputs' copies are written");
    assert!(sub.join("slurm/requirements/reqs.toml").is_file() && !sub.join("slurm/shard-0").exists());
    let shard = std::fs::read_to_string(sub.join("slurm/shard.sh")).unwrap();
    assert!(shard.contains("'verify'") || shard.contains(" verify "), "{shard}");
    for k in 0..3 {
        let o = script(&sub, "shard.sh", Some(k));
        assert_eq!(o.status.code(), Some(0), "shard {k}: {}", err(&o));
    }
    // the merge exits as verify does: 1, a cell fails
    let o = script(&sub, "merge.sh", None);
    assert_eq!(o.status.code(), Some(1), "{}", err(&o));
    assert!(tree_of(&sub, &["slurm"]) == one, "the merged files equal one machine's");
    // re-runnable: a second merge replaces what the first wrote, the same bytes
    let o = script(&sub, "merge.sh", None);
    assert_eq!(o.status.code(), Some(1), "{}", err(&o));
    assert!(tree_of(&sub, &["slurm"]) == one, "the second merge");
    // a file rpfc did not write in cases/: the merge refuses (exit 2), the file is kept
    std::fs::write(sub.join("cases/notes.txt"), "mine").unwrap();
    let o = script(&sub, "merge.sh", None);
    assert_eq!(o.status.code(), Some(2), "{}", err(&o));
    assert!(err(&o).contains("cases/notes.txt") && err(&o).lines().count() == 1, "{}", err(&o));
    assert_eq!(std::fs::read_to_string(sub.join("cases/notes.txt")).unwrap(), "mine");
    std::fs::remove_file(sub.join("cases/notes.txt")).unwrap();
    // a plain verify merge of the same shards elsewhere: the same files
    let shards: Vec<_> = (0..3).map(|k| sub.join(format!("slurm/shard-{k}"))).collect();
    let o = rpfc().args(["verify", "merge"]).args(&shards).arg("--out").arg(dir.join("plain")).output().unwrap();
    assert_eq!(o.status.code(), Some(1), "{}", err(&o));
    assert!(tree_of(&dir.join("plain"), &[]) == one);
    // the merge job adds only to its own submission
    let o = rpfc()
        .args(["verify", "merge", "--slurm-merge"])
        .args(&shards)
        .arg("--out")
        .arg(dir.join("one"))
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2), "{}", err(&o));
    assert!(err(&o).contains("was not prepared by `rpfc verify --slurm`"), "{}", err(&o));
    // --force replaces the whole merged submission: cases/ and the shards are gone
    let o = verify(&["--force"], "sub");
    assert_eq!(o.status.code(), Some(1), "{}", err(&o));
    assert!(tree_of(&sub, &[]) == one && !sub.join("slurm/shard-0").exists());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn bad_shard_counts_are_one_line_exit_2_and_leave_nothing() {
    let dir = temp_dir("verify-slurm", "refusals");
    let reqs = dir.join("reqs.toml");
    std::fs::write(&reqs, REQS).unwrap();
    let out = dir.join("out");
    for (n, fragment) in [("0", "'--slurm <N>'"), ("1000", "--slurm = 1000: expected between 1 and ")] {
        let o = rpfc()
            .arg("verify")
            .arg(&reqs)
            .args(["-s", "fig2", "-c", "pfc", "--slurm", n, "--out"])
            .arg(&out)
            .output()
            .unwrap();
        assert_eq!(o.status.code(), Some(2), "{n}: {}", err(&o));
        assert!(err(&o).contains(fragment) && err(&o).lines().count() == 1, "{n}: {}", err(&o));
        assert!(!out.exists(), "{n}");
    }
    let o = rpfc()
        .arg("verify")
        .arg(&reqs)
        .args(["-s", "fig2", "-c", "pfc", "--slurm", "2", "--shard", "0/2", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2), "{}", err(&o));
    assert!(!out.exists());
    let _ = std::fs::remove_dir_all(&dir);
}
