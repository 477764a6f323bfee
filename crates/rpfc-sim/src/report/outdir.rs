//! Output directories that never lose a user's data.
//!
//! # The rules
//! * **rpfc never deletes a file it did not write.** Every output directory holds a
//!   marker, [`MARKER`] (`.rpfc-output`, JSON: the rpfc version, the command line, the
//!   list of files written). An existing directory is replaced only when it holds that
//!   marker, every file in it is one the marker lists, and replacing was asked for
//!   (`--force`; `rpfc reproduce` always replaces its own report). A non-empty directory
//!   without the marker is refused, with or without `--force`. An empty directory is
//!   used (it is swapped with the new output, then removed with `rmdir`, which cannot
//!   remove anything but an empty directory).
//! * `.`, `..` (as the last component), `/`, the home directory, any ancestor of the
//!   current or the home directory, a mount point and a symbolic link are refused as
//!   output directories.
//! * Files are written into a hidden temporary sibling (`.rpfc-tmp-<pid>-<random>`, made
//!   with `tempfile`). [`StagedDir::commit`] checks the target again at that moment, under
//!   an exclusive `flock` of the parent directory, and moves the output into place with
//!   one atomic `renameat2`: `RENAME_NOREPLACE` for a new directory (of two concurrent
//!   writers exactly one succeeds, the other gets [`OutputError::Raced`]) or
//!   `RENAME_EXCHANGE` with the old rpfc output, which is then removed file by file (only
//!   the files its marker lists).
//! * A failure, a drop without commit, or a signal ([`remove_staged_dirs_and_exit`], the
//!   binary's SIGINT / SIGTERM handler) removes the temporary directory and the parent
//!   directories this run created. Temporary directories of dead rpfc processes of this
//!   machine (same host name; pid not alive or another boot) that hold an rpfc marker
//!   are removed by the next run into the same parent.

use std::collections::BTreeSet;
use std::fs::{self, File};
use std::io::{self, Write as _};
use std::path::{Component, Path, PathBuf};
use std::sync::{Mutex, MutexGuard};

use serde::{Deserialize, Serialize};

/// The marker file of every rpfc output directory.
pub const MARKER: &str = ".rpfc-output";

/// The name prefix of temporary output directories.
pub const TEMP_PREFIX: &str = ".rpfc-tmp-";

/// Why an output directory could not be written.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum OutputError {
    /// The directory holds an earlier rpfc output and replacing was not asked for.
    #[error("output directory {0} holds an earlier rpfc output (use --force to replace it)")]
    NotEmpty(String),
    /// The directory is not empty and is not an rpfc output directory.
    #[error(
        "output directory {path} is not an rpfc output directory (it holds '{example}'): choose a new or empty one"
    )]
    Foreign {
        /// The directory.
        path: String,
        /// One of the entries that rpfc did not write.
        example: String,
    },
    /// An rpfc output directory that also holds files rpfc did not write.
    #[error("output directory {path} holds '{example}', which rpfc did not write: move it, or choose a new or empty directory")]
    ForeignInOwn {
        /// The directory.
        path: String,
        /// The first such entry.
        example: String,
    },
    /// The path exists and is not a directory.
    #[error("output path {0} exists and is not a directory")]
    NotADirectory(String),
    /// A path that is never an output directory.
    #[error("refusing {path} as an output directory: {reason}")]
    Refused {
        /// The path as given.
        path: String,
        /// Why.
        reason: &'static str,
    },
    /// A single output file that exists already.
    #[error("{0} exists: rpfc does not replace a file it did not write (remove it, or choose another name)")]
    Exists(String),
    /// The target changed while this run was writing.
    #[error("output directory {0} was created or changed by another process while this run was writing; nothing was written")]
    Raced(String),
    /// A file-system operation failed.
    #[error("cannot write {path}: {source}")]
    Io {
        /// Where.
        path: String,
        /// Why.
        source: io::Error,
    },
}

/// A path for a message: control characters escaped.
pub fn shown(path: &Path) -> String {
    escape_controls(&path.to_string_lossy())
}

/// `s` with its control characters escaped (`\n`, `\u{1b}`), so that no text rpfc prints
/// can drive a terminal.
pub fn escape_controls(s: &str) -> String {
    s.chars().map(|c| if c.is_control() { c.escape_default().to_string() } else { c.to_string() }).collect()
}

fn io_err(path: &Path) -> impl FnOnce(io::Error) -> OutputError + '_ {
    move |source| OutputError::Io { path: shown(path), source }
}

/// The contents of [`MARKER`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct Marker {
    /// The rpfc version that wrote the directory.
    rpfc: String,
    /// The command line.
    command: String,
    /// Host name and process id of the writer (for stale temporary directories).
    host: String,
    pid: u32,
    boot_id: String,
    /// Whether the directory is complete (false while it is being written).
    complete: bool,
    /// The files written, relative paths with `/`, sorted.
    files: Vec<String>,
}

impl Marker {
    fn new(files: Vec<String>, complete: bool) -> Self {
        Self {
            rpfc: env!("CARGO_PKG_VERSION").to_string(),
            command: escape_controls(&std::env::args().collect::<Vec<_>>().join(" ")),
            host: host_name(),
            pid: std::process::id(),
            boot_id: boot_id(),
            complete,
            files,
        }
    }
    fn json(&self) -> String {
        let mut s = serde_json::to_string_pretty(self).unwrap_or_else(|_| "{}".into());
        s.push('\n');
        s
    }
}

fn host_name() -> String {
    fs::read_to_string("/proc/sys/kernel/hostname")
        .or_else(|_| fs::read_to_string("/etc/hostname"))
        .map(|s| s.trim().to_string())
        .unwrap_or_default()
}

fn boot_id() -> String {
    fs::read_to_string("/proc/sys/kernel/random/boot_id").map(|s| s.trim().to_string()).unwrap_or_default()
}

/// What is at an output path now.
#[derive(Debug, Clone, PartialEq)]
enum State {
    Absent,
    Empty,
    /// An rpfc output: the files its marker lists (every file in it is one of them).
    Own(Vec<String>),
}

/// An output path, resolved: absolute, symbolic links of its ancestors resolved.
#[derive(Debug, Clone)]
pub struct Target {
    given: String,
    path: PathBuf,
    replace: bool,
}

impl Target {
    /// The resolved absolute path.
    pub fn path(&self) -> &Path {
        &self.path
    }
}

fn refused(dir: &Path, reason: &'static str) -> OutputError {
    OutputError::Refused { path: shown(dir), reason }
}

/// Resolve `dir` to an absolute path without following a symbolic link at its end, and
/// refuse the paths that are never output directories.
fn resolve(dir: &Path) -> Result<PathBuf, OutputError> {
    let text = dir.as_os_str().to_string_lossy();
    if text.is_empty() {
        return Err(refused(dir, "an empty path"));
    }
    let trimmed = text.trim_end_matches('/');
    if trimmed.is_empty() {
        return Err(refused(dir, "it is the root directory"));
    }
    let last = trimmed.rsplit('/').next().unwrap_or(trimmed);
    if last == "." || last == ".." {
        return Err(refused(dir, "it names the current directory or a parent directory"));
    }
    if fs::symlink_metadata(dir).is_ok_and(|m| m.file_type().is_symlink()) {
        return Err(refused(dir, "it is a symbolic link (give a real directory, or a new path)"));
    }
    let abs = std::path::absolute(dir).map_err(io_err(dir))?;
    // canonicalize the longest existing prefix, then append the rest
    let mut existing = abs.clone();
    let mut rest: Vec<std::ffi::OsString> = Vec::new();
    while fs::symlink_metadata(&existing).is_err() {
        match existing.components().next_back() {
            Some(Component::Normal(name)) => rest.push(name.to_os_string()),
            _ => return Err(refused(dir, "'..' after a directory that does not exist")),
        }
        if !existing.pop() {
            break;
        }
    }
    let mut path = fs::canonicalize(&existing).map_err(io_err(&existing))?;
    for c in rest.iter().rev() {
        path.push(c);
    }
    if path.parent().is_none() {
        return Err(refused(dir, "it is the root directory"));
    }
    if let Ok(cwd) = std::env::current_dir().and_then(fs::canonicalize) {
        if cwd.starts_with(&path) {
            return Err(refused(dir, "it is the current directory or one of its ancestors"));
        }
    }
    if let Some(home) = std::env::var_os("HOME").filter(|h| !h.is_empty()).and_then(|h| fs::canonicalize(h).ok()) {
        if home.starts_with(&path) {
            return Err(refused(dir, "it is the home directory or one of its ancestors"));
        }
    }
    Ok(path)
}

/// Whether `path` (an existing directory) is a mount point: another device than its
/// parent, or listed in `/proc/self/mountinfo` (bind mounts).
fn is_mount_point(path: &Path) -> bool {
    #[cfg(unix)]
    {
        use std::os::unix::fs::MetadataExt as _;
        if let (Ok(m), Some(Ok(p))) = (fs::metadata(path), path.parent().map(fs::metadata)) {
            if m.dev() != p.dev() {
                return true;
            }
        }
    }
    fs::read_to_string("/proc/self/mountinfo").is_ok_and(|info| {
        info.lines().any(|l| l.split(' ').nth(4).is_some_and(|mp| Path::new(&unescape_mountinfo(mp)) == path))
    })
}

fn unescape_mountinfo(s: &str) -> String {
    // mountinfo escapes space, tab, newline and backslash as \040 \011 \012 \134
    s.replace("\\040", " ").replace("\\011", "\t").replace("\\012", "\n").replace("\\134", "\\")
}

/// Every file under `dir` (relative, `/`-separated), and every directory.
fn walk(dir: &Path) -> io::Result<(Vec<String>, Vec<String>)> {
    let (mut files, mut dirs) = (Vec::new(), Vec::new());
    let mut stack = vec![(dir.to_path_buf(), String::new())];
    while let Some((abs, rel)) = stack.pop() {
        for entry in fs::read_dir(&abs)? {
            let entry = entry?;
            let name = entry.file_name().to_string_lossy().into_owned();
            let r = if rel.is_empty() { name } else { format!("{rel}/{name}") };
            if entry.file_type()?.is_dir() {
                dirs.push(r.clone());
                stack.push((entry.path(), r));
            } else {
                files.push(r);
            }
        }
    }
    Ok((files, dirs))
}

fn inspect(given: &str, path: &Path) -> Result<State, OutputError> {
    let meta = match fs::symlink_metadata(path) {
        Ok(m) => m,
        Err(e) if e.kind() == io::ErrorKind::NotFound => return Ok(State::Absent),
        Err(e) => return Err(OutputError::Io { path: given.into(), source: e }),
    };
    if meta.file_type().is_symlink() {
        return Err(OutputError::Refused { path: given.into(), reason: "it is a symbolic link" });
    }
    if !meta.is_dir() {
        return Err(OutputError::NotADirectory(given.into()));
    }
    if is_mount_point(path) {
        return Err(OutputError::Refused { path: given.into(), reason: "it is a mount point" });
    }
    let mut entries = fs::read_dir(path).map_err(io_err(path))?;
    let Some(first) = entries.next() else { return Ok(State::Empty) };
    let marker = fs::read_to_string(path.join(MARKER)).ok().and_then(|t| serde_json::from_str::<Marker>(&t).ok());
    let Some(marker) = marker.filter(|m| m.complete) else {
        let example = match first {
            Ok(e) if fs::symlink_metadata(path.join(MARKER)).is_err() => {
                escape_controls(&e.file_name().to_string_lossy())
            }
            _ => MARKER.to_string(),
        };
        return Err(OutputError::Foreign { path: given.into(), example });
    };
    let listed: BTreeSet<&str> = marker.files.iter().map(String::as_str).collect();
    let (files, dirs) = walk(path).map_err(io_err(path))?;
    let foreign = files.iter().find(|f| f.as_str() != MARKER && !listed.contains(f.as_str())).or_else(|| {
        dirs.iter().find(|d| {
            !listed.iter().any(|f| f.len() > d.len() && f.starts_with(d.as_str()) && f.as_bytes()[d.len()] == b'/')
        })
    });
    if let Some(f) = foreign {
        return Err(OutputError::ForeignInOwn { path: given.into(), example: escape_controls(f) });
    }
    Ok(State::Own(marker.files))
}

/// Check that `dir` may be written (absent, empty, or an rpfc output and `replace`),
/// before any work is done. [`StagedDir::commit`] checks again at the end.
pub fn check_target(dir: &Path, replace: bool) -> Result<Target, OutputError> {
    let path = resolve(dir)?;
    let given = shown(dir);
    match inspect(&given, &path)? {
        State::Own(_) if !replace => Err(OutputError::NotEmpty(given)),
        _ => Ok(Target { given, path, replace }),
    }
}

/// The temporary directories of this process and the parents it created, for the signal
/// handler. Every file-system change of a [`StagedDir`] happens under this lock.
static LIVE: Mutex<Vec<(PathBuf, Vec<PathBuf>)>> = Mutex::new(Vec::new());

fn live() -> MutexGuard<'static, Vec<(PathBuf, Vec<PathBuf>)>> {
    LIVE.lock().unwrap_or_else(|e| e.into_inner())
}

fn remove_staged(temp: &Path, created: &[PathBuf]) {
    if fs::remove_dir_all(temp).is_err() {
        let _ = fs::remove_file(temp);
    }
    for p in created.iter().rev() {
        let _ = fs::remove_dir(p); // only when empty
    }
}

/// Remove every temporary output directory of this process (and the parents it created),
/// then exit with `code`. For the binary's SIGINT / SIGTERM handler: the lock it takes is
/// never released, so no writer goes on after the removal.
pub fn remove_staged_dirs_and_exit(code: i32) -> ! {
    let guard = live();
    for (temp, created) in guard.iter() {
        remove_staged(temp, created);
    }
    let _ = io::stdout().flush();
    std::process::exit(code)
}

fn pid_alive(pid: u32) -> bool {
    Path::new("/proc").join(pid.to_string()).exists()
}

/// Remove temporary directories of dead rpfc processes of this machine in `parent`.
fn remove_stale(parent: &Path) {
    if !Path::new("/proc/self").exists() {
        return; // no way to tell a dead process from a live one
    }
    let Ok(entries) = fs::read_dir(parent) else { return };
    let (host, boot) = (host_name(), boot_id());
    for e in entries.flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        let Some(pid) = name.strip_prefix(TEMP_PREFIX).and_then(|r| r.split('-').next()).and_then(|p| p.parse().ok())
        else {
            continue;
        };
        if pid == std::process::id() || !e.file_type().is_ok_and(|t| t.is_dir()) {
            continue;
        }
        let Some(m) =
            fs::read_to_string(e.path().join(MARKER)).ok().and_then(|t| serde_json::from_str::<Marker>(&t).ok())
        else {
            continue;
        };
        if m.pid == pid && !host.is_empty() && m.host == host && (m.boot_id != boot || !pid_alive(pid)) {
            let _ = fs::remove_dir_all(e.path());
        }
    }
}

/// What [`StagedDir::commit`] did.
#[derive(Debug, Clone, PartialEq)]
pub struct Committed {
    /// The output directory (absolute).
    pub path: PathBuf,
    /// An old output that could not be removed whole because a file appeared in it while
    /// this run was writing: it was kept, under this name, without its marker.
    pub kept: Option<PathBuf>,
}

/// An output directory being written: files go into a temporary sibling, moved into
/// place by [`StagedDir::commit`]. Dropped without commit, it removes the temporary
/// directory and the parents it created.
#[derive(Debug)]
pub struct StagedDir {
    target: Target,
    temp: PathBuf,
    created: Vec<PathBuf>,
    files: Mutex<BTreeSet<String>>,
    committed: bool,
}

impl StagedDir {
    /// Start writing `dir`; `replace`: an earlier rpfc output there may be replaced.
    pub fn new(dir: &Path, replace: bool) -> Result<Self, OutputError> {
        Self::at(check_target(dir, replace)?)
    }

    /// Start writing a checked target.
    pub fn at(target: Target) -> Result<Self, OutputError> {
        let parent = target.path.parent().map(Path::to_path_buf).unwrap_or_else(|| PathBuf::from("/"));
        let mut guard = live();
        // create the missing ancestors, outermost first, remembering them
        let mut missing = Vec::new();
        let mut p = parent.as_path();
        while fs::symlink_metadata(p).is_err() {
            missing.push(p.to_path_buf());
            match p.parent() {
                Some(q) => p = q,
                None => break,
            }
        }
        let mut created = Vec::new();
        for m in missing.into_iter().rev() {
            match fs::create_dir(&m) {
                Ok(()) => created.push(m),
                Err(e) if e.kind() == io::ErrorKind::AlreadyExists => {}
                Err(e) => {
                    remove_staged(Path::new(""), &created);
                    return Err(OutputError::Io { path: shown(&m), source: e });
                }
            }
        }
        remove_stale(&parent);
        let made = tempfile::Builder::new()
            .prefix(&format!("{TEMP_PREFIX}{}-", std::process::id()))
            .rand_bytes(8)
            .tempdir_in(&parent);
        let temp = match made {
            Ok(t) => t.keep(),
            Err(e) => {
                remove_staged(Path::new(""), &created);
                return Err(OutputError::Io { path: target.given.clone(), source: e });
            }
        };
        guard.push((temp.clone(), created.clone()));
        drop(guard);
        let staged = Self { target, temp, created, files: Mutex::new(BTreeSet::new()), committed: false };
        // the marker first (incomplete): it tells a later run that this directory is rpfc's
        staged.write_marker(false)?;
        Ok(staged)
    }

    /// The temporary directory being written.
    pub fn path(&self) -> &Path {
        &self.temp
    }

    /// The files written so far (relative paths, `/`-separated, sorted).
    pub fn files(&self) -> Vec<String> {
        self.files.lock().unwrap_or_else(|e| e.into_inner()).iter().cloned().collect()
    }

    /// The output directory as given (for messages).
    pub fn shown(&self) -> &str {
        &self.target.given
    }

    fn checked_relative(&self, relative: &Path) -> Result<PathBuf, OutputError> {
        let ok = relative.components().all(|c| matches!(c, Component::Normal(_)))
            && relative.components().next().is_some()
            && relative != Path::new(MARKER);
        if ok {
            Ok(self.temp.join(relative))
        } else {
            Err(OutputError::Refused { path: shown(relative), reason: "not a plain relative file name" })
        }
    }

    fn record(&self, relative: &Path) {
        let rel = relative.components().map(|c| c.as_os_str().to_string_lossy()).collect::<Vec<_>>().join("/");
        self.files.lock().unwrap_or_else(|e| e.into_inner()).insert(rel);
    }

    /// Write `contents` to `relative` inside the staged directory (creating sub-directories).
    pub fn write(&self, relative: impl AsRef<Path>, contents: impl AsRef<[u8]>) -> Result<(), OutputError> {
        let path = self.checked_relative(relative.as_ref())?;
        let _guard = live();
        if let Some(parent) = path.parent() {
            fs::create_dir_all(parent).map_err(io_err(parent))?;
        }
        fs::write(&path, contents).map_err(io_err(&path))?;
        self.record(relative.as_ref());
        Ok(())
    }

    /// Create `relative` for streaming writes (buffered).
    pub fn create(&self, relative: impl AsRef<Path>) -> Result<io::BufWriter<File>, OutputError> {
        let path = self.checked_relative(relative.as_ref())?;
        let _guard = live();
        if let Some(parent) = path.parent() {
            fs::create_dir_all(parent).map_err(io_err(parent))?;
        }
        let f = File::create(&path).map_err(io_err(&path))?;
        self.record(relative.as_ref());
        Ok(io::BufWriter::with_capacity(1 << 16, f))
    }

    fn write_marker(&self, complete: bool) -> Result<(), OutputError> {
        let files: Vec<String> = self.files.lock().unwrap_or_else(|e| e.into_inner()).iter().cloned().collect();
        let path = self.temp.join(MARKER);
        let _guard = live();
        fs::write(&path, Marker::new(files, complete).json()).map_err(io_err(&path))
    }

    /// Move the finished directory into place, checking the target again under a lock of
    /// the parent directory.
    pub fn commit(mut self) -> Result<Committed, OutputError> {
        self.write_marker(true)?;
        let mut guard = live();
        let parent = self.temp.parent().map(Path::to_path_buf).unwrap_or_else(|| PathBuf::from("/"));
        let lock = File::open(&parent).map_err(io_err(&parent))?;
        #[cfg(unix)]
        rustix::fs::flock(&lock, rustix::fs::FlockOperation::LockExclusive)
            .map_err(|e| OutputError::Io { path: shown(&parent), source: e.into() })?;
        let given = self.target.given.clone();
        let state = match inspect(&given, &self.target.path)? {
            State::Own(_) if !self.target.replace => return Err(OutputError::Raced(given)),
            s => s,
        };
        let kept = match state {
            State::Absent => {
                rename_noreplace(&self.temp, &self.target.path).map_err(|e| {
                    if e.kind() == io::ErrorKind::AlreadyExists {
                        OutputError::Raced(given.clone())
                    } else {
                        OutputError::Io { path: given.clone(), source: e }
                    }
                })?;
                None
            }
            State::Empty | State::Own(_) => {
                rename_exchange(&self.temp, &self.target.path)
                    .map_err(|e| OutputError::Io { path: given.clone(), source: e })?;
                // the old directory is now at the temporary name
                discard_old(&self.temp, &state)
            }
        };
        drop(lock);
        guard.retain(|(t, _)| t != &self.temp);
        self.committed = true;
        Ok(Committed { path: self.target.path.clone(), kept })
    }
}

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
/// by `rpfc plot`: `dir` must be a complete rpfc output holding nothing but the files its
/// marker lists; a file given here must be absent or one of them. Each file is written to
/// a temporary name and renamed into place, then the marker is rewritten the same way.
pub fn add_files(dir: &Path, files: &[(&str, &[u8])]) -> Result<(), OutputError> {
    let path = resolve(dir)?;
    let given = shown(dir);
    let mut listed = match inspect(&given, &path)? {
        State::Own(list) => list,
        State::Absent => {
            return Err(OutputError::Io { path: given, source: io::ErrorKind::NotFound.into() });
        }
        State::Empty => return Err(OutputError::Foreign { path: given, example: "(nothing: it is empty)".into() }),
    };
    let lock = File::open(&path).map_err(io_err(&path))?;
    #[cfg(unix)]
    rustix::fs::flock(&lock, rustix::fs::FlockOperation::LockExclusive)
        .map_err(|e| OutputError::Io { path: given.clone(), source: e.into() })?;
    let write_atomic = |name: &str, bytes: &[u8]| -> Result<(), OutputError> {
        let mut guard = live();
        let tmp = temp_file_builder().tempfile_in(&path).map_err(io_err(&path))?;
        guard.push((tmp.path().to_path_buf(), Vec::new()));
        drop(guard);
        let tmp_path = tmp.path().to_path_buf();
        let result = (|| {
            let mut f = tmp.as_file();
            f.write_all(bytes)?;
            f.sync_all()?;
            tmp.persist(path.join(name)).map(drop).map_err(|e| e.error)
        })();
        live().retain(|(t, _)| t != &tmp_path);
        result.map_err(|source| OutputError::Io { path: shown(&path.join(name)), source })
    };
    for (name, bytes) in files {
        let ok = Path::new(name).components().count() == 1
            && matches!(Path::new(name).components().next(), Some(Component::Normal(_)))
            && *name != MARKER;
        if !ok {
            return Err(OutputError::Refused { path: escape_controls(name), reason: "not a plain file name" });
        }
        write_atomic(name, bytes)?;
        if !listed.iter().any(|f| f == name) {
            listed.push((*name).to_string());
        }
    }
    listed.sort();
    let old: Option<Marker> = fs::read_to_string(path.join(MARKER)).ok().and_then(|t| serde_json::from_str(&t).ok());
    let mut marker = Marker::new(listed, true);
    if let Some(old) = old {
        marker.command = format!("{}; then {}", old.command, marker.command);
    }
    write_atomic(MARKER, marker.json().as_bytes())?;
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
    let mut guard = live();
    let tmp = temp_file_builder().tempfile_in(&parent).map_err(io_err(&parent))?;
    guard.push((tmp.path().to_path_buf(), Vec::new()));
    drop(guard);
    let tmp_path = tmp.path().to_path_buf();
    let result = (|| {
        let mut f = tmp.as_file();
        f.write_all(bytes)?;
        f.sync_all()?;
        tmp.persist_noclobber(file).map(drop).map_err(|e| e.error)
    })();
    live().retain(|(t, _)| t != &tmp_path);
    result.map_err(|source| {
        if source.kind() == io::ErrorKind::AlreadyExists {
            OutputError::Exists(given.clone())
        } else {
            OutputError::Io { path: given.clone(), source }
        }
    })
}

/// Remove an old output swapped out of the target: only the files its marker lists, then
/// the directories that are empty. Returns its path when something else was found in it.
fn discard_old(old: &Path, state: &State) -> Option<PathBuf> {
    if let State::Own(files) = state {
        for f in files {
            if !f.is_empty() && Path::new(f).components().all(|c| matches!(c, Component::Normal(_))) {
                let _ = fs::remove_file(old.join(f));
            }
        }
        let _ = fs::remove_file(old.join(MARKER));
        let mut dirs: Vec<PathBuf> = files
            .iter()
            .flat_map(|f| Path::new(f).ancestors().skip(1).map(Path::to_path_buf).collect::<Vec<_>>())
            .collect();
        dirs.sort_by_key(|d| std::cmp::Reverse(d.components().count()));
        dirs.dedup();
        for d in dirs.iter().filter(|d| !d.as_os_str().is_empty()) {
            let _ = fs::remove_dir(old.join(d));
        }
    }
    match fs::remove_dir(old) {
        Ok(()) => None,
        Err(_) => {
            let _ = fs::remove_file(old.join(MARKER));
            Some(old.to_path_buf())
        }
    }
}

#[cfg(any(target_os = "linux", target_os = "android"))]
fn rename_noreplace(from: &Path, to: &Path) -> io::Result<()> {
    use rustix::fs::{renameat_with, RenameFlags, CWD};
    renameat_with(CWD, from, CWD, to, RenameFlags::NOREPLACE).map_err(io::Error::from)
}

#[cfg(any(target_os = "linux", target_os = "android"))]
fn rename_exchange(from: &Path, to: &Path) -> io::Result<()> {
    use rustix::fs::{renameat_with, RenameFlags, CWD};
    renameat_with(CWD, from, CWD, to, RenameFlags::EXCHANGE).map_err(io::Error::from)
}

// Elsewhere: the same checks, with a short window between the check and the rename (the
// parent's flock still serializes rpfc processes).
#[cfg(not(any(target_os = "linux", target_os = "android")))]
fn rename_noreplace(from: &Path, to: &Path) -> io::Result<()> {
    if fs::symlink_metadata(to).is_ok() {
        return Err(io::ErrorKind::AlreadyExists.into());
    }
    fs::rename(from, to)
}

#[cfg(not(any(target_os = "linux", target_os = "android")))]
fn rename_exchange(from: &Path, to: &Path) -> io::Result<()> {
    let aside = from.with_extension("old");
    fs::rename(to, &aside)?;
    fs::rename(from, to)?;
    fs::rename(&aside, from)
}

impl Drop for StagedDir {
    fn drop(&mut self) {
        if !self.committed {
            let mut guard = live();
            remove_staged(&self.temp, &self.created);
            guard.retain(|(t, _)| t != &self.temp);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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
}
