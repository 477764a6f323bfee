//! Single files: added to an existing rpfc output ([`add_files`]) or written new
//! ([`write_new_file`]), each through a temporary file and a rename.

use std::fs::{self, File};
use std::io::{self, Write as _};
use std::path::{Component, Path, PathBuf};

use super::*;

/// A temporary file next to its final name, with the permissions of an ordinary new file
/// (`0666` less the umask; tempfile's default, `0600`, would stay after the rename).
fn temp_file_builder() -> tempfile::Builder<'static, 'static> {
    static PREFIX: std::sync::OnceLock<String> = std::sync::OnceLock::new();
    let prefix = PREFIX.get_or_init(|| format!("{TEMP_PREFIX}{}-", std::process::id()));
    let mut b = tempfile::Builder::new();
    b.prefix(prefix);
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt as _;
        b.permissions(fs::Permissions::from_mode(0o666));
    }
    b
}

/// Add (or replace) files in an existing rpfc output directory, e.g. a figure drawn again
/// by `rpfc plot`. `dir` is the output itself or a directory inside one (a preset's
/// directory of a `reproduce` report, say; the nearest ancestor holding a marker, at most
/// three levels up, is the output): it must be a complete rpfc output holding nothing but
/// the files its marker lists, and a file given here must be absent or one of them. Each
/// file is written to a temporary name and renamed into place, then the marker is
/// rewritten the same way (keeping the command that wrote the output).
pub fn add_files(dir: &Path, files: &[(&str, &[u8])]) -> Result<(), OutputError> {
    let path = resolve(dir)?;
    let given = shown(dir);
    // the output that holds `dir`: itself or the nearest of three ancestors with a marker
    let root = path.ancestors().take(4).find(|a| fs::symlink_metadata(a.join(MARKER)).is_ok()).unwrap_or(&path);
    let prefix = path
        .strip_prefix(root)
        .map(|p| p.components().map(|c| c.as_os_str().to_string_lossy().into_owned()).collect::<Vec<_>>().join("/"))
        .unwrap_or_default();
    let root = root.to_path_buf();
    let root_given = shown(&root);
    let (mut listed, kind) = match inspect(&root_given, &root)? {
        State::Own(list, kind) => (list, kind),
        State::Absent => {
            return Err(OutputError::Io { path: given, source: io::ErrorKind::NotFound.into() });
        }
        State::Empty => return Err(OutputError::Foreign { path: given, example: "(nothing: it is empty)".into() }),
    };
    let lock = File::open(&root).map_err(io_err(&root))?;
    #[cfg(unix)]
    rustix::fs::flock(&lock, rustix::fs::FlockOperation::LockExclusive)
        .map_err(|e| OutputError::Io { path: root_given.clone(), source: e.into() })?;
    let write_atomic = |dir: &Path, name: &str, bytes: &[u8]| -> Result<(), OutputError> {
        let target = dir.join(name);
        write_through_temp(dir, bytes, |tmp| tmp.persist(&target).map(drop).map_err(|e| e.error))
            .map_err(|source| OutputError::Io { path: shown(&target), source })
    };
    for (name, bytes) in files {
        let ok = Path::new(name).components().count() == 1
            && matches!(Path::new(name).components().next(), Some(Component::Normal(_)))
            && *name != MARKER;
        if !ok {
            return Err(OutputError::Refused { path: escape_controls(name), reason: "not a plain file name" });
        }
        write_atomic(&path, name, bytes)?;
        let rel = if prefix.is_empty() { (*name).to_string() } else { format!("{prefix}/{name}") };
        if !listed.contains(&rel) {
            listed.push(rel);
        }
    }
    listed.sort();
    let old: Option<Marker> = fs::read_to_string(root.join(MARKER)).ok().and_then(|t| serde_json::from_str(&t).ok());
    let mut marker = Marker::new(listed, true);
    marker.kind = kind;
    if let Some(old) = old {
        marker.command = format!("{}; then {}", old.command, marker.command);
    }
    write_atomic(&root, MARKER, marker.json().as_bytes())?;
    drop(lock);
    Ok(())
}

/// Write a new single file atomically (temporary sibling, then a rename that never
/// replaces: an existing file, whoever wrote it, is refused).
pub fn write_new_file(file: &Path, bytes: &[u8]) -> Result<(), OutputError> {
    let given = shown(file);
    if fs::symlink_metadata(file).is_ok() {
        return Err(OutputError::Exists(given));
    }
    let parent = match file.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    write_through_temp(&parent, bytes, |tmp| tmp.persist_noclobber(file).map(drop).map_err(|e| e.error)).map_err(
        |source| {
            if source.kind() == io::ErrorKind::AlreadyExists {
                OutputError::Exists(given.clone())
            } else {
                OutputError::Io { path: given.clone(), source }
            }
        },
    )
}

/// Write `bytes` to a temporary file in `dir` (registered for the signal handler), sync
/// it, then `place` it (a rename); the temporary is gone whatever happens.
pub(super) fn write_through_temp(
    dir: &Path,
    bytes: &[u8],
    place: impl FnOnce(tempfile::NamedTempFile) -> io::Result<()>,
) -> io::Result<()> {
    let mut guard = live();
    let tmp = temp_file_builder().tempfile_in(dir)?;
    let tmp_path = tmp.path().to_path_buf();
    guard.push((tmp_path.clone(), Vec::new()));
    drop(guard);
    let result = (|| {
        let mut f = tmp.as_file();
        f.write_all(bytes)?;
        f.sync_all()?;
        place(tmp)
    })();
    live().retain(|(t, _)| t != &tmp_path);
    result
}
