//! What the command-line tests share: the binary, scratch directories, JSON files.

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
