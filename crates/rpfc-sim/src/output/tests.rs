//! Tests of the output-directory rules (the binary's tests in crates/rpfc/tests/commands/hostile*.rs
//! try them as a hostile user).

use super::*;
use std::fs;
use std::path::Path;

fn scratch(name: &str) -> tempfile::TempDir {
    tempfile::Builder::new().prefix(&format!("rpfc-outdir-{name}-")).tempdir().unwrap()
}

const RUN: OutputKind = OutputKind::Run;

#[test]
fn new_directory_is_written_with_its_proofs() {
    let d = scratch("new");
    let out = d.path().join("a/b/out");
    let s = StagedDir::new(&out, RUN, false).unwrap();
    s.write("x/y.txt", "1").unwrap();
    let c = s.commit().unwrap();
    assert_eq!(c.kept, None);
    assert_eq!(fs::read_to_string(out.join("x/y.txt")).unwrap(), "1");
    let m = marker::Marker::read(&out).unwrap();
    assert!(m.complete && m.staging.is_none());
    assert_eq!(m.files.len(), 1);
    assert_eq!(m.files[0].sha256.as_deref(), Some(crate::digest::sha256_hex(b"1").as_str()));
    assert_eq!(fs::read_dir(d.path().join("a/b")).unwrap().count(), 1);
}

#[test]
fn foreign_changed_and_own_outputs() {
    let d = scratch("own");
    let foreign = d.path().join("foreign");
    fs::create_dir(&foreign).unwrap();
    fs::write(foreign.join("thesis.tex"), "mine").unwrap();
    for force in [false, true] {
        let e = StagedDir::new(&foreign, RUN, force).unwrap_err();
        assert!(matches!(e, OutputError::Foreign { .. }), "{e}");
    }
    let own = d.path().join("own");
    let s = StagedDir::new(&own, RUN, false).unwrap();
    s.write("f.txt", "old").unwrap();
    s.write("sub/g.txt", "old").unwrap();
    s.commit().unwrap();
    assert!(matches!(StagedDir::new(&own, RUN, false).unwrap_err(), OutputError::NotEmpty(_)));
    let s = StagedDir::new(&own, RUN, true).unwrap();
    s.write("f.txt", "new").unwrap();
    s.commit().unwrap();
    assert_eq!(fs::read_to_string(own.join("f.txt")).unwrap(), "new");
    assert!(!own.join("sub").exists());
    // a changed file: not rpfc's any more
    fs::write(own.join("f.txt"), "edited").unwrap();
    let e = StagedDir::new(&own, RUN, true).unwrap_err();
    assert!(matches!(e, OutputError::Changed { .. }), "{e}");
    fs::write(own.join("f.txt"), "new").unwrap();
    fs::write(own.join("notes.txt"), "mine").unwrap();
    let e = StagedDir::new(&own, RUN, true).unwrap_err();
    assert!(matches!(e, OutputError::ForeignInOwn { .. }), "{e}");
    assert!(own.join("notes.txt").exists());
    assert_eq!(fs::read_dir(d.path()).unwrap().count(), 2, "no temporary left");
}

#[test]
fn an_existing_directory_is_kept() {
    use std::os::unix::fs::{MetadataExt as _, PermissionsExt as _};
    let d = scratch("keep");
    let out = d.path().join("empty");
    fs::create_dir(&out).unwrap();
    fs::set_permissions(&out, fs::Permissions::from_mode(0o2750)).unwrap();
    let ino = fs::metadata(&out).unwrap().ino();
    for force in [false, true] {
        let s = StagedDir::new(&out, RUN, force).unwrap();
        s.write("f", if force { "2" } else { "1" }).unwrap();
        s.commit().unwrap();
        let m = fs::metadata(&out).unwrap();
        assert_eq!((m.ino(), m.mode() & 0o7777), (ino, 0o2750));
    }
    assert_eq!(fs::read_to_string(out.join("f")).unwrap(), "2");
    assert_eq!(fs::read_dir(&out).unwrap().count(), 2, "f and the marker");
    let s = StagedDir::new(&d.path().join("p/q/never"), RUN, false).unwrap();
    s.write("f", "1").unwrap();
    drop(s);
    assert!(!d.path().join("p").exists(), "created parents are removed");
}

#[test]
fn second_writer_to_a_new_directory_loses() {
    let d = scratch("race");
    let out = d.path().join("out");
    let a = StagedDir::new(&out, RUN, false).unwrap();
    let b = StagedDir::new(&out, RUN, false).unwrap();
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
        assert!(matches!(check_target(Path::new(p), RUN, true), Err(OutputError::Refused { .. })), "{p}");
    }
    let link = d.path().join("link");
    std::os::unix::fs::symlink(d.path(), &link).unwrap();
    for l in [link.clone(), d.path().join("link/"), d.path().join("link//")] {
        assert!(matches!(check_target(&l, RUN, true), Err(OutputError::Refused { .. })), "{}", l.display());
    }
    assert!(matches!(check_target(Path::new("/proc"), RUN, true), Err(OutputError::Refused { .. })));
}

#[test]
fn figures_and_files_added_to_an_own_output() {
    let d = scratch("add");
    let out = d.path().join("out");
    let s = StagedDir::new(&out, RUN, false).unwrap();
    s.write("trace.csv", "t\n").unwrap();
    s.commit().unwrap();
    add_files(&out, &[("figure.svg", b"<svg/>")]).unwrap();
    add_files(&out, &[("figure.svg", b"<svg></svg>")]).unwrap();
    assert_eq!(fs::read_to_string(out.join("figure.svg")).unwrap(), "<svg></svg>");
    let s = StagedDir::new(&out, RUN, true).unwrap();
    s.write("trace.csv", "t\n").unwrap();
    s.commit().unwrap();
    assert!(!out.join("figure.svg").exists());
    assert!(add_files(&out, &[("../escape.svg", b"x")]).is_err());
    // a sealed figure outside any output: replaced by the next one; anything else refused
    let f = d.path().join("fig.svg");
    write_new_file(&f, b"<svg>1</svg>", false).unwrap();
    assert!(files::is_sealed(&fs::read(&f).unwrap()));
    // rpfc's own figure: refused without force (naming --force), replaced with it
    let e = write_new_file(&f, b"<svg>2</svg>", false).unwrap_err();
    assert!(matches!(e, OutputError::Replace(_)) && e.to_string().contains("--force"), "{e}");
    assert!(fs::read_to_string(&f).unwrap().starts_with("<svg>1</svg>"));
    write_new_file(&f, b"<svg>2</svg>", true).unwrap();
    assert!(fs::read_to_string(&f).unwrap().starts_with("<svg>2</svg>"));
    fs::write(&f, "<svg>mine</svg>").unwrap();
    for force in [false, true] {
        assert!(matches!(write_new_file(&f, b"<svg>3</svg>", force), Err(OutputError::Exists(_))));
    }
    assert_eq!(fs::read_to_string(&f).unwrap(), "<svg>mine</svg>");
    let mut png = Vec::new();
    {
        let mut enc = png::Encoder::new(&mut png, 2, 2);
        enc.set_color(png::ColorType::Rgb);
        enc.write_header().unwrap().write_image_data(&[255u8; 3 * 4]).unwrap();
    }
    let sealed = files::seal(&png, true);
    assert!(files::is_sealed(&sealed) && !files::is_sealed(&png));
    png::Decoder::new(std::io::Cursor::new(&sealed)).read_info().unwrap();
    // a file inside an output is added to its marker
    write_new_file(&out.join("new.svg"), b"<svg/>", false).unwrap();
    assert!(marker::Marker::read(&out).unwrap().files.iter().any(|e| e.path == "new.svg"));
    // ... and replaced there only with force
    assert!(matches!(write_new_file(&out.join("new.svg"), b"<svg>2</svg>", false), Err(OutputError::Replace(_))));
    assert_eq!(fs::read_to_string(out.join("new.svg")).unwrap(), "<svg/>");
    write_new_file(&out.join("new.svg"), b"<svg>2</svg>", true).unwrap();
    assert_eq!(fs::read_to_string(out.join("new.svg")).unwrap(), "<svg>2</svg>");
    // a file the output does not list is refused, with or without force
    fs::write(out.join("stray.svg"), "x").unwrap();
    for force in [false, true] {
        assert!(matches!(
            write_new_file(&out.join("stray.svg"), b"<svg/>", force),
            Err(OutputError::ForeignInOwn { .. })
        ));
    }
    fs::remove_file(out.join("stray.svg")).unwrap();
}

#[test]
fn slurm_merge_adds_only_to_its_own_submission() {
    let d = scratch("adding");
    let out = d.path().join("out");
    let s = StagedDir::new(&out, OutputKind::Campaign, false).unwrap();
    s.write("slurm/submit.sh", "x").unwrap();
    s.expect("slurm/shard-0/runs.csv").unwrap();
    s.expect("slurm/shard-0/.rpfc-output").unwrap();
    s.expect("runs.csv").unwrap();
    s.slurm_submission("campaign");
    assert!(s.expect("../evil").is_err() && s.expect(MARKER).is_err());
    s.commit().unwrap();
    // a shard, as its job writes it (its own output inside)
    let shard = StagedDir::new(&out.join("slurm/shard-0"), OutputKind::Campaign, true).unwrap();
    shard.write("runs.csv", "shard").unwrap();
    shard.commit().unwrap();
    assert!(StagedDir::adding_to(&out, OutputKind::Campaign, Some("envelope")).is_err());
    let a = StagedDir::adding_to(&out, OutputKind::Campaign, Some("campaign")).unwrap();
    a.write("runs.csv", "merged").unwrap();
    a.commit_adding("runs.csv").unwrap();
    assert_eq!(fs::read_to_string(out.join("runs.csv")).unwrap(), "merged");
    assert_eq!(fs::read_to_string(out.join("slurm/shard-0/runs.csv")).unwrap(), "shard");
    assert_eq!(fs::read_dir(d.path()).unwrap().count(), 1);
    let a = StagedDir::adding_to(&out, OutputKind::Campaign, Some("campaign")).unwrap();
    a.write("other.csv", "no").unwrap();
    assert!(matches!(a.commit_adding("other.csv").unwrap_err(), OutputError::ForeignInOwn { .. }));
    assert!(!out.join("other.csv").exists());
    // a plain rpfc output is not a submission: the merge job refuses it
    let plain = d.path().join("plain");
    let s = StagedDir::new(&plain, OutputKind::Campaign, false).unwrap();
    s.write("runs.csv", "mine").unwrap();
    s.commit().unwrap();
    let e = StagedDir::adding_to(&plain, OutputKind::Campaign, Some("campaign")).unwrap_err();
    assert!(matches!(e, OutputError::NotSlurm { .. }), "{e}");
    // a new submission with force replaces the merged one: the merged file and the
    // shard it only declares again are gone (a later job writes them), not left unproven
    let s = StagedDir::new(&out, OutputKind::Campaign, true).unwrap();
    s.write("slurm/submit.sh", "y").unwrap();
    s.expect("slurm/shard-0/runs.csv").unwrap();
    s.expect("slurm/shard-0/.rpfc-output").unwrap();
    s.expect("runs.csv").unwrap();
    s.slurm_submission("campaign");
    s.commit().unwrap();
    assert!(!out.join("runs.csv").exists() && !out.join("slurm/shard-0").exists());
    assert_eq!(fs::read_to_string(out.join("slurm/submit.sh")).unwrap(), "y");
    assert_eq!(fs::read_dir(d.path()).unwrap().count(), 2, "nothing kept beside the outputs");
    // the whole submission is replaceable with force (the shard proven by its own marker)
    let s = StagedDir::new(&out, OutputKind::Run, true).unwrap();
    s.write("f", "1").unwrap();
    s.commit().unwrap();
    assert!(!out.join("slurm").exists());
}

#[test]
fn temporaries_are_reaped_only_with_proof() {
    let d = scratch("stale");
    // a real temporary of a "killed" process: its lock released (dropped), marker kept
    let st = staging::Staging::new_in(d.path(), "run").unwrap();
    let path = st.path.clone();
    fs::write(path.join("done.csv"), "x").unwrap();
    st.record(marker::Entry::proven("done.csv".into(), 1, crate::digest::sha256_hex(b"x"))).unwrap();
    fs::write(path.join("user.txt"), "mine").unwrap(); // not listed: kept
                                                       // while it lives, it is left alone
    assert!(matches!(staging::reap(&path), staging::Temp::Live));
    drop(st);
    let copy = d.path().join(format!("{TEMP_PREFIX}1-copy"));
    fs::create_dir(&copy).unwrap();
    for f in [MARKER, staging::LOCK, "done.csv"] {
        fs::copy(path.join(f), copy.join(f)).unwrap();
    }
    let s = StagedDir::new(&d.path().join("out"), RUN, false).unwrap();
    drop(s);
    assert!(!path.join("done.csv").exists() && path.join("user.txt").exists(), "proven file removed, user's kept");
    assert!(copy.join("done.csv").exists(), "a copy proves nothing");
    assert!(take_notes().iter().any(|n| n.contains("user.txt")));
}

/// A declared directory (`cases/` of `verify --slurm`): the merge job adds any file under
/// it, a second merge replaces only what the first wrote (and removes what it no longer
/// writes), a file rpfc did not write there is refused, nothing outside is added.
#[test]
fn slurm_merge_fills_a_declared_directory_and_replaces_only_its_own_files() {
    let d = scratch("declared-dir");
    let out = d.path().join("out");
    let s = StagedDir::new(&out, OutputKind::Verify, false).unwrap();
    s.write("slurm/submit.sh", "x").unwrap();
    s.expect("matrix.csv").unwrap();
    s.expect_dir("cases").unwrap();
    assert!(s.expect_dir("../up").is_err() && s.expect_dir(MARKER).is_err());
    s.slurm_submission("verify");
    s.commit().unwrap();
    assert!(!out.join("cases").exists(), "declared, not made");
    let merge = |files: &[(&str, &str)]| {
        let a = StagedDir::adding_to(&out, OutputKind::Verify, Some("verify"))?;
        for (f, t) in files {
            a.write(f, t)?;
        }
        a.commit_adding("matrix.csv")
    };
    merge(&[("matrix.csv", "m1"), ("cases/case1.toml", "c1"), ("cases/case4.toml", "c4")]).unwrap();
    assert_eq!(fs::read_to_string(out.join("cases/case4.toml")).unwrap(), "c4");
    // re-run: the same files replaced; one the first merge wrote and this one does not: gone
    merge(&[("matrix.csv", "m2"), ("cases/case1.toml", "c1'")]).unwrap();
    assert_eq!(fs::read_to_string(out.join("cases/case1.toml")).unwrap(), "c1'");
    assert_eq!(fs::read_to_string(out.join("matrix.csv")).unwrap(), "m2");
    assert!(!out.join("cases/case4.toml").exists());
    let m = marker::Marker::read(&out).unwrap();
    assert!(m.files.iter().any(|e| e.path == "cases/case1.toml" && e.has_proof()));
    assert!(!m.files.iter().any(|e| e.path == "cases/case4.toml"));
    assert_eq!(m.declared_dirs, ["cases"]);
    // outside the declared names and directories: refused, nothing moved
    let e = merge(&[("matrix.csv", "m3"), ("other/case.toml", "no")]).unwrap_err();
    assert!(matches!(e, OutputError::ForeignInOwn { .. }), "{e}");
    assert!(!out.join("other").exists() && fs::read_to_string(out.join("matrix.csv")).unwrap() == "m2");
    // a file in the declared directory that rpfc did not write: the output is not rpfc's
    fs::write(out.join("cases/mine.toml"), "user").unwrap();
    let e = merge(&[("matrix.csv", "m4"), ("cases/mine.toml", "over")]).unwrap_err();
    assert!(matches!(e, OutputError::ForeignInOwn { .. }), "{e}");
    assert_eq!(fs::read_to_string(out.join("cases/mine.toml")).unwrap(), "user");
    fs::remove_file(out.join("cases/mine.toml")).unwrap();
    // an edited case file: changed, refused
    fs::write(out.join("cases/case1.toml"), "edited").unwrap();
    assert!(matches!(merge(&[("matrix.csv", "m5")]).unwrap_err(), OutputError::Changed { .. }));
    fs::write(out.join("cases/case1.toml"), "c1'").unwrap();
    // a plain `--force` write replaces the whole merged submission, cases included
    let s = StagedDir::new(&out, RUN, true).unwrap();
    s.write("f", "1").unwrap();
    s.commit().unwrap();
    assert!(!out.join("cases").exists() && !out.join("slurm").exists());
    assert_eq!(fs::read_dir(d.path()).unwrap().count(), 1, "nothing kept beside");
}
