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
