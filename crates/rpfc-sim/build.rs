//! Records the git commit rpfc is built from (`RPFC_GIT_COMMIT`, empty outside a
//! checkout), for the provenance of reports.

use std::path::Path;
use std::process::Command;

fn main() {
    let commit = Command::new("git")
        .args(["rev-parse", "--short=12", "HEAD"])
        .output()
        .ok()
        .filter(|o| o.status.success())
        .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
        .unwrap_or_default();
    println!("cargo:rustc-env=RPFC_GIT_COMMIT={commit}");
    println!("cargo:rerun-if-changed=build.rs");
    // rebuild when HEAD moves (a commit updates the branch's ref; a checkout, HEAD)
    let git = Path::new("../../.git");
    if git.is_dir() {
        println!("cargo:rerun-if-changed=../../.git/HEAD");
        if let Ok(head) = std::fs::read_to_string(git.join("HEAD")) {
            if let Some(r) = head.strip_prefix("ref: ") {
                let r = git.join(r.trim());
                if r.exists() {
                    println!("cargo:rerun-if-changed={}", r.display());
                }
            }
        }
        if git.join("packed-refs").exists() {
            println!("cargo:rerun-if-changed=../../.git/packed-refs");
        }
    }
}
