//! Output: directories that never lose a user's data (this file), the `trace.csv` and
//! `metrics.json` writers ([`trace`]) and the trace's columns for in-memory users
//! ([`columns`]). It may import the bottom helpers, the world, the scenario, the closed
//! loop and the metrics (what a trace row holds); nothing of analysis, the batch engine,
//! figures or jobs.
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
use std::fs;
use std::io::{self, Write as _};
use std::path::{Component, Path, PathBuf};
use std::sync::{Mutex, MutexGuard};

pub mod columns;
mod files;
mod staged;
#[cfg(test)]
mod tests;
pub mod trace;

pub use files::{add_files, write_new_file};
pub use staged::{Committed, StagedDir};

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
    /// A directory whose rpfc marker is damaged or incomplete: not replaced.
    #[error("output directory {path} holds a damaged rpfc marker (.rpfc-output: {what}): rpfc does not replace it; remove the directory yourself if it is yours")]
    DamagedMarker {
        /// The directory.
        path: String,
        /// What is wrong with the marker.
        what: String,
    },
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
    #[error("cannot write {path}")]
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

pub(super) fn io_err(path: &Path) -> impl FnOnce(io::Error) -> OutputError + '_ {
    move |source| OutputError::Io { path: shown(path), source }
}

/// The contents of [`MARKER`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub(super) struct Marker {
    /// The rpfc version that wrote the directory.
    pub(super) rpfc: String,
    /// The command line.
    pub(super) command: String,
    /// Host name and process id of the writer (for stale temporary directories).
    pub(super) host: String,
    pub(super) pid: u32,
    pub(super) boot_id: String,
    /// Whether the directory is complete (false while it is being written).
    pub(super) complete: bool,
    /// The files written, relative paths with `/`, sorted.
    pub(super) files: Vec<String>,
    /// The command that wrote it (`run`, `compare`, `reproduce`, `campaign`, ...): a
    /// report is replaced by `reproduce` without `--force`, other outputs only with it.
    #[serde(default)]
    pub(super) kind: String,
}

/// The subcommand of this process's command line (its first argument that is not an
/// option), the `kind` of the outputs it writes.
pub fn command_kind() -> String {
    std::env::args().skip(1).find(|a| !a.starts_with('-')).map(|a| escape_controls(&a)).unwrap_or_default()
}

impl Marker {
    pub(super) fn new(files: Vec<String>, complete: bool) -> Self {
        Self {
            rpfc: env!("CARGO_PKG_VERSION").to_string(),
            command: escape_controls(&std::env::args().collect::<Vec<_>>().join(" ")),
            host: host_name(),
            pid: std::process::id(),
            boot_id: boot_id(),
            complete,
            files,
            kind: command_kind(),
        }
    }
    pub(super) fn json(&self) -> String {
        let mut s = serde_json::to_string_pretty(self).unwrap_or_else(|_| "{}".into());
        s.push('\n');
        s
    }
}

pub(super) fn host_name() -> String {
    fs::read_to_string("/proc/sys/kernel/hostname")
        .or_else(|_| fs::read_to_string("/etc/hostname"))
        .map(|s| s.trim().to_string())
        .unwrap_or_default()
}

pub(super) fn boot_id() -> String {
    fs::read_to_string("/proc/sys/kernel/random/boot_id").map(|s| s.trim().to_string()).unwrap_or_default()
}

/// What is at an output path now.
#[derive(Debug, Clone, PartialEq)]
pub(super) enum State {
    Absent,
    Empty,
    /// An rpfc output: the files its marker lists (every file in it is one of them,
    /// a regular file), and the command that wrote it.
    Own(Vec<String>, String),
}

/// An output path, resolved: absolute, symbolic links of its ancestors resolved.
#[derive(Debug, Clone)]
pub struct Target {
    pub(super) given: String,
    pub(super) path: PathBuf,
    /// Replace any earlier rpfc output (`--force`).
    pub(super) replace: bool,
    /// Replace an earlier output of this command even without `replace` (`reproduce`).
    pub(super) same_kind: Option<String>,
}

impl Target {
    /// Whether an existing rpfc output written by `kind` may be replaced.
    pub(super) fn may_replace(&self, kind: &str) -> bool {
        self.replace || self.same_kind.as_deref().is_some_and(|k| !k.is_empty() && k == kind)
    }
}

impl Target {
    /// The resolved absolute path.
    pub fn path(&self) -> &Path {
        &self.path
    }
}

pub(super) fn refused(dir: &Path, reason: &'static str) -> OutputError {
    OutputError::Refused { path: shown(dir), reason }
}

/// Resolve `dir` to an absolute path without following a symbolic link at its end, and
/// refuse the paths that are never output directories.
pub(super) fn resolve(dir: &Path) -> Result<PathBuf, OutputError> {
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

pub(super) fn inspect(given: &str, path: &Path) -> Result<State, OutputError> {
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
    let marker_path = path.join(MARKER);
    let marker_meta = fs::symlink_metadata(&marker_path);
    let Ok(marker_meta) = marker_meta else {
        let example = match first {
            Ok(e) => escape_controls(&e.file_name().to_string_lossy()),
            Err(_) => "?".into(),
        };
        return Err(OutputError::Foreign { path: given.into(), example });
    };
    let damaged = |what: &str| OutputError::DamagedMarker { path: given.into(), what: what.into() };
    if !marker_meta.is_file() {
        return Err(damaged("it is not a regular file"));
    }
    let text = fs::read_to_string(&marker_path).map_err(|_| damaged("it cannot be read as text"))?;
    let marker: Marker = serde_json::from_str(&text).map_err(|_| damaged("it is not rpfc's JSON"))?;
    if !marker.complete {
        return Err(damaged("the output was never completed (an interrupted run of an older rpfc?)"));
    }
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
    // a listed name that is now a symbolic link (or a device, ...) is not what rpfc wrote
    if let Some(f) = files.iter().find(|f| fs::symlink_metadata(path.join(f)).is_ok_and(|m| !m.is_file())) {
        return Err(OutputError::ForeignInOwn {
            path: given.into(),
            example: format!("{} (not a regular file)", escape_controls(f)),
        });
    }
    Ok(State::Own(marker.files, marker.kind))
}

/// Check that `dir` may be written (absent, empty, or an rpfc output and `replace`),
/// before any work is done. [`StagedDir::commit`] checks again at the end.
pub fn check_target(dir: &Path, replace: bool) -> Result<Target, OutputError> {
    check_target_as(dir, replace, None)
}

/// [`check_target`] that also replaces, without `replace`, an earlier output written by
/// the command `same_kind` (`rpfc reproduce` re-runs into its own report; a campaign or a
/// run in that directory still needs `--force`).
pub fn check_target_as(dir: &Path, replace: bool, same_kind: Option<&str>) -> Result<Target, OutputError> {
    let path = resolve(dir)?;
    let given = shown(dir);
    let target = Target { given: given.clone(), path, replace, same_kind: same_kind.map(String::from) };
    match inspect(&given, &target.path)? {
        State::Own(_, kind) if !target.may_replace(&kind) => Err(OutputError::NotEmpty(given)),
        _ => Ok(target),
    }
}

/// The temporary directories of this process and the parents it created, for the signal
/// handler. Every file-system change of a [`StagedDir`] happens under this lock.
static LIVE: Mutex<Vec<(PathBuf, Vec<PathBuf>)>> = Mutex::new(Vec::new());

pub(super) fn live() -> MutexGuard<'static, Vec<(PathBuf, Vec<PathBuf>)>> {
    LIVE.lock().unwrap_or_else(|e| e.into_inner())
}

pub(super) fn remove_staged(temp: &Path, created: &[PathBuf]) {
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
pub(super) fn remove_stale(parent: &Path) {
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
