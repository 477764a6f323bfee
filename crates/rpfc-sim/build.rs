//! Records the git commit rpfc is built from (`RPFC_GIT_COMMIT`, empty outside a
//! checkout), for the provenance of reports.

use std::path::PathBuf;
use std::process::Command;

/// `git <args>`'s trimmed output, if git ran and succeeded.
fn git(args: &[&str]) -> Option<String> {
    Command::new("git")
        .args(args)
        .output()
        .ok()
        .filter(|o| o.status.success())
        .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
}

fn main() {
    let commit = git(&["rev-parse", "--short=12", "HEAD"]).unwrap_or_default();
    println!("cargo:rustc-env=RPFC_GIT_COMMIT={commit}");
    println!("cargo:rerun-if-changed=build.rs");
    // rebuild when HEAD moves (a commit updates the branch's ref; a checkout, HEAD): the
    // paths as git gives them, so that a worktree (whose `.git` is a file) and a
    // submodule are followed too
    let mut watch: Vec<String> = vec![];
    if let Some(head) = git(&["rev-parse", "--git-path", "HEAD"]) {
        watch.push(head);
        if let Some(r) = git(&["symbolic-ref", "-q", "HEAD"]) {
            watch.extend(git(&["rev-parse", "--git-path", &r]));
        }
        watch.extend(git(&["rev-parse", "--git-path", "packed-refs"]));
    }
    for p in watch {
        if PathBuf::from(&p).exists() {
            println!("cargo:rerun-if-changed={p}");
        }
    }
}
