//! What the command-line tests share: the binary, scratch directories, JSON files, an
//! output directory's files.

use std::path::{Path, PathBuf};
use std::process::Command;

/// The `rpfc` binary under test.
pub fn rpfc() -> Command {
    Command::new(env!("CARGO_BIN_EXE_rpfc"))
}

/// An empty scratch directory `rpfc-<module>-<pid>-<name>` under the system's temporary
/// directory (the module keeps the names of different test modules apart).
pub fn temp_dir(module: &str, name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("rpfc-{module}-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// A JSON file, parsed.
pub fn json(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

/// The files of an output directory, sorted by name, without its `.rpfc-output` marker
/// (the marker names the command line and process that wrote the directory).
pub fn files_of(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut v: Vec<(String, Vec<u8>)> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap())
        .filter(|e| e.file_name() != ".rpfc-output")
        .map(|e| (e.file_name().to_string_lossy().into_owned(), std::fs::read(e.path()).unwrap()))
        .collect();
    v.sort();
    v
}

/// Every file below `dir` by relative path (`cases/case3.toml`), but the markers
/// (`.rpfc-output`, which record the command line) and the top-level entries `skip`
/// (`slurm`: the scripts, shards and logs of a `--slurm` submission).
pub fn tree_of(dir: &Path, skip: &[&str]) -> std::collections::BTreeMap<String, Vec<u8>> {
    let mut out = std::collections::BTreeMap::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            let rel = p.strip_prefix(dir).unwrap().to_string_lossy().into_owned();
            if skip.contains(&rel.as_str()) || p.file_name().is_some_and(|n| n == ".rpfc-output") {
                continue;
            }
            if p.is_dir() {
                stack.push(p);
            } else {
                out.insert(rel, std::fs::read(&p).unwrap());
            }
        }
    }
    out
}
