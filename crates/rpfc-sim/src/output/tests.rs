//! Tests of the output-directory rules.

use super::*;
use std::fs;
use std::path::Path;

fn scratch(name: &str) -> tempfile::TempDir {
    tempfile::Builder::new().prefix(&format!("rpfc-outdir-{name}-")).tempdir().unwrap()
}

#[test]
fn new_directory_is_written_with_its_marker() {
    let d = scratch("new");
    let out = d.path().join("a/b/out");
    let s = StagedDir::new(&out, false).unwrap();
    s.write("x/y.txt", "1").unwrap();
    let c = s.commit().unwrap();
    assert_eq!(c.kept, None);
    assert_eq!(fs::read_to_string(out.join("x/y.txt")).unwrap(), "1");
    let m: Marker = serde_json::from_str(&fs::read_to_string(out.join(MARKER)).unwrap()).unwrap();
    assert!(m.complete);
    assert_eq!(m.files, vec!["x/y.txt".to_string()]);
    // only the output is left in its parent
    assert_eq!(fs::read_dir(d.path().join("a/b")).unwrap().count(), 1);
}

#[test]
fn foreign_directory_is_refused_and_own_is_replaced_only_when_asked() {
    let d = scratch("own");
    let foreign = d.path().join("foreign");
    fs::create_dir(&foreign).unwrap();
    fs::write(foreign.join("thesis.tex"), "mine").unwrap();
    for replace in [false, true] {
        let e = StagedDir::new(&foreign, replace).unwrap_err();
        assert!(matches!(e, OutputError::Foreign { .. }), "{e}");
    }
    let own = d.path().join("own");
    let s = StagedDir::new(&own, false).unwrap();
    s.write("f.txt", "old").unwrap();
    s.write("sub/g.txt", "old").unwrap();
    s.commit().unwrap();
    assert!(matches!(StagedDir::new(&own, false).unwrap_err(), OutputError::NotEmpty(_)));
    let s = StagedDir::new(&own, true).unwrap();
    s.write("f.txt", "new").unwrap();
    s.commit().unwrap();
    assert_eq!(fs::read_to_string(own.join("f.txt")).unwrap(), "new");
    assert!(!own.join("sub").exists());
    // a user's file inside an rpfc output: refused, kept
    fs::write(own.join("notes.txt"), "mine").unwrap();
    let e = StagedDir::new(&own, true).unwrap_err();
    assert!(matches!(e, OutputError::ForeignInOwn { .. }), "{e}");
    assert!(own.join("notes.txt").exists());
    assert_eq!(fs::read_dir(d.path()).unwrap().count(), 2, "no temporary left");
}

#[test]
fn empty_directory_is_used_and_drop_cleans_up() {
    let d = scratch("empty");
    let out = d.path().join("empty");
    fs::create_dir(&out).unwrap();
    let s = StagedDir::new(&out, false).unwrap();
    s.write("f", "1").unwrap();
    s.commit().unwrap();
    assert!(out.join("f").exists());
    let out2 = d.path().join("p/q/never");
    let s = StagedDir::new(&out2, false).unwrap();
    s.write("f", "1").unwrap();
    drop(s);
    assert!(!d.path().join("p").exists(), "created parents are removed");
    assert_eq!(fs::read_dir(d.path()).unwrap().count(), 1);
}

#[test]
fn second_writer_to_a_new_directory_loses() {
    let d = scratch("race");
    let out = d.path().join("out");
    let a = StagedDir::new(&out, false).unwrap();
    let b = StagedDir::new(&out, false).unwrap();
    a.write("f", "a").unwrap();
    b.write("f", "b").unwrap();
    a.commit().unwrap();
    assert!(matches!(b.commit().unwrap_err(), OutputError::Raced(_)));
    assert_eq!(fs::read_to_string(out.join("f")).unwrap(), "a");
    assert_eq!(fs::read_dir(d.path()).unwrap().count(), 1);
}

#[test]
fn dangerous_paths_are_refused() {
    let d = scratch("paths");
    for p in [".", "..", "/", "./", "sub/..", "a/.", "/.."] {
        assert!(matches!(check_target(Path::new(p), true), Err(OutputError::Refused { .. })), "{p}");
    }
    let link = d.path().join("link");
    #[cfg(unix)]
    {
        std::os::unix::fs::symlink(d.path(), &link).unwrap();
        assert!(matches!(check_target(&link, true), Err(OutputError::Refused { .. })));
    }
    assert!(matches!(check_target(Path::new("/proc"), true), Err(OutputError::Refused { .. })));
    let long = d.path().join("x".repeat(250));
    let s = StagedDir::new(&long, false).unwrap();
    s.write("f", "1").unwrap();
    s.commit().unwrap();
    assert!(long.join("f").exists());
}

#[test]
fn files_are_added_to_an_own_output_only() {
    let d = scratch("add");
    let out = d.path().join("out");
    let s = StagedDir::new(&out, false).unwrap();
    s.write("trace.csv", "t\n").unwrap();
    s.commit().unwrap();
    add_files(&out, &[("figure.svg", b"<svg/>")]).unwrap();
    add_files(&out, &[("figure.svg", b"<svg></svg>")]).unwrap();
    assert_eq!(fs::read_to_string(out.join("figure.svg")).unwrap(), "<svg></svg>");
    // still replaceable as a whole: the marker lists the new file
    let s = StagedDir::new(&out, true).unwrap();
    s.write("trace.csv", "t\n").unwrap();
    s.commit().unwrap();
    assert!(!out.join("figure.svg").exists());
    // a directory that is not rpfc's: refused
    let foreign = d.path().join("foreign");
    fs::create_dir(&foreign).unwrap();
    fs::write(foreign.join("mine.txt"), "x").unwrap();
    assert!(add_files(&foreign, &[("figure.svg", b"x")]).is_err());
    assert_eq!(fs::read_dir(&foreign).unwrap().count(), 1);
    assert!(add_files(&out, &[("../escape.svg", b"x")]).is_err());
}

#[test]
fn stale_temporaries_of_dead_processes_are_removed() {
    let d = scratch("stale");
    // a temporary of a process that cannot exist (pid beyond pid_max), with our marker
    let dead = d.path().join(format!("{TEMP_PREFIX}4194305-abc"));
    fs::create_dir(&dead).unwrap();
    let mut m = Marker::new(vec![], false);
    m.pid = 4194305;
    fs::write(dead.join(MARKER), m.json()).unwrap();
    fs::write(dead.join("trace.csv"), "x").unwrap();
    // and one that is not ours (no marker): kept
    let other = d.path().join(format!("{TEMP_PREFIX}4194306-abc"));
    fs::create_dir(&other).unwrap();
    let s = StagedDir::new(&d.path().join("out"), false).unwrap();
    assert!(!dead.exists());
    assert!(other.exists());
    drop(s);
}

/// `--slurm`'s rules: declared files keep the output rpfc's, the merge adds only declared
/// files to an rpfc output, and never touches anything else.
#[test]
fn declared_files_and_adding_to_an_output() {
    let d = scratch("adding");
    let out = d.path().join("out");
    let s = StagedDir::new(&out, false).unwrap();
    s.write("slurm/submit.sh", "x").unwrap();
    s.expect("slurm/shard-0/runs.csv").unwrap();
    s.expect("runs.csv").unwrap();
    assert!(s.expect("../evil").is_err() && s.expect(MARKER).is_err());
    s.commit().unwrap();
    // a later job writes a declared file: the output is still rpfc's
    fs::create_dir_all(out.join("slurm/shard-0")).unwrap();
    fs::write(out.join("slurm/shard-0/runs.csv"), "shard").unwrap();
    let a = StagedDir::adding_to(&out).unwrap();
    a.write("runs.csv", "merged").unwrap();
    a.commit_adding("runs.csv").unwrap();
    assert_eq!(fs::read_to_string(out.join("runs.csv")).unwrap(), "merged");
    assert_eq!(fs::read_to_string(out.join("slurm/shard-0/runs.csv")).unwrap(), "shard");
    assert_eq!(fs::read_to_string(out.join("slurm/submit.sh")).unwrap(), "x");
    // nothing but the output is left in its parent (the staging directory is gone)
    assert_eq!(fs::read_dir(d.path()).unwrap().count(), 1);
    // a file that was not declared is refused, and nothing is added
    let a = StagedDir::adding_to(&out).unwrap();
    a.write("other.csv", "no").unwrap();
    let e = a.commit_adding("other.csv").unwrap_err();
    assert!(matches!(e, OutputError::ForeignInOwn { .. }), "{e}");
    assert!(!out.join("other.csv").exists());
    // a file nobody declared appearing in the output makes it foreign to the merge
    fs::write(out.join("slurm/notes.txt"), "mine").unwrap();
    let e = StagedDir::adding_to(&out).unwrap_err();
    assert!(matches!(e, OutputError::ForeignInOwn { .. }), "{e}");
    // not an output at all
    let plain = d.path().join("plain");
    fs::create_dir(&plain).unwrap();
    fs::write(plain.join("thesis.tex"), "mine").unwrap();
    assert!(matches!(StagedDir::adding_to(&plain).unwrap_err(), OutputError::Foreign { .. }));
    assert!(StagedDir::adding_to(&d.path().join("absent")).is_err());
}
