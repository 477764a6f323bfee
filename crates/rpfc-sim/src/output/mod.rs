//! Output: directories that never lose a user's data (this file), the `trace.csv` and
//! `metrics.json` writers ([`trace`]) and the trace's columns for in-memory users
//! ([`columns`]). It may import the bottom helpers, the world, the scenario, the closed
//! loop and the metrics (what a trace row holds); nothing of analysis, the batch engine,
//! figures or jobs.
//!
//! # The rules
//! * **rpfc deletes or overwrites only what it can prove it wrote.** Every output
//!   directory holds a marker, [`MARKER`] (`.rpfc-output`, JSON: the rpfc version, the
//!   command line, the kind of output, and every file with its size and SHA-256). One
//!   policy, [`permit`], decides for every front end: an absent path or an empty
//!   directory is written; an rpfc output (every file listed, every listed file unchanged)
//!   is replaced only with `force` (`reproduce` re-runs into its own report without it);
//!   anything else is refused, with or without `force`. Files are added
//!   ([`add_files`], [`StagedDir::commit_adding`]) only to a complete rpfc output, and the
//!   Slurm merge job only to the output its own `--slurm` submission prepared.
//! * `.`, `..` (as the last component), `/`, the home directory, any ancestor of the
//!   current or the home directory, a mount point and a symbolic link are refused as
//!   output directories; the path is normalised first (`link/` is the link).
//! * A new output is staged in a temporary sibling and appears with one atomic
//!   `renameat2(RENAME_NOREPLACE)` (of two concurrent writers exactly one succeeds, the
//!   other gets [`OutputError::Raced`]). An existing directory (empty, or an output
//!   replaced with `force`) is kept (inode, mode, owner, group, ACL): the files are staged
//!   inside it and moved in one by one under its `flock`, the marker saying "incomplete"
//!   until the last one is in place; an old file is exchanged out and removed only while
//!   still proven.
//! * Temporaries (`.rpfc-tmp-<pid>-<random>`, see `staging.rs`) hold a lock file the live
//!   process keeps `flock`ed, and a marker recording the directory's own identity (device,
//!   inode, birth time) and each file made inside. A later run removes a temporary only
//!   when its lock is free, its marker names this host and this very directory, and then
//!   only the files the marker proves; what it keeps it says ([`take_notes`]). A failure,
//!   a drop without commit or a signal ([`remove_staged_dirs_and_exit`]) removes this
//!   run's own temporary and the parent directories it created.

use crate::text::escape_controls;
use std::fs;
use std::io::{self, Write as _};
use std::path::{Component, Path, PathBuf};
use std::sync::{Mutex, MutexGuard};

pub mod columns;
mod files;
mod inspect;
mod marker;
mod staged;
mod staging;
#[cfg(test)]
mod tests;
pub mod trace;

pub use files::{add_files, write_new_file};
pub use inspect::{permit, Request};
pub use staged::{Committed, StagedDir, StagedFile};

use inspect::inspect;
pub use inspect::{Own, State};

/// The marker file of every rpfc output directory.
pub const MARKER: &str = ".rpfc-output";

/// The name prefix of temporary output directories.
pub const TEMP_PREFIX: &str = ".rpfc-tmp-";

/// What writes an output (recorded in its marker as `kind`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum OutputKind {
    /// `rpfc run`, `Run.save`.
    Run,
    /// `rpfc compare`.
    Compare,
    /// `rpfc reproduce`, `rpfc.reproduce`.
    Reproduce,
    /// `rpfc campaign` (and its merge, its `--slurm` submission, its shards).
    Campaign,
    /// `rpfc envelope` (and its merge, ...).
    Envelope,
    /// `rpfc margins`, `Margins.save`.
    Margins,
    /// `rpfc plot --out FILE`.
    Figure,
    /// `rpfc verify`.
    Verify,
    /// `rpfc worst-case`.
    WorstCase,
    /// `rpfc tune`.
    Tune,
}

impl OutputKind {
    /// The name recorded in the marker.
    pub fn name(self) -> &'static str {
        match self {
            OutputKind::Run => "run",
            OutputKind::Compare => "compare",
            OutputKind::Reproduce => "reproduce",
            OutputKind::Campaign => "campaign",
            OutputKind::Envelope => "envelope",
            OutputKind::Margins => "margins",
            OutputKind::Figure => "figure",
            OutputKind::Verify => "verify",
            OutputKind::WorstCase => "worst-case",
            OutputKind::Tune => "tune",
        }
    }
}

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
    /// A file of an rpfc output that is not what rpfc wrote any more.
    #[error("output directory {path}: '{file}' was changed since rpfc wrote it (its size or SHA-256 differs from the marker's): rpfc does not replace it; move it, or choose a new or empty directory")]
    Changed {
        /// The directory.
        path: String,
        /// The file.
        file: String,
    },
    /// Another rpfc process is writing there.
    #[error("output directory {0} is being written by another rpfc process (its temporary directory is locked); try again when it has finished")]
    Busy(String),
    /// `--slurm-merge` into a directory that is not its own submission.
    #[error("output directory {path} was not prepared by `rpfc {command} --slurm`: the Slurm merge job adds only to the directory its own submission prepared")]
    NotSlurm {
        /// The directory.
        path: String,
        /// The command.
        command: String,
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
    #[error("{0} exists and is not a figure rpfc wrote (or was changed since): rpfc does not replace it (remove it, or choose another name)")]
    Exists(String),
    /// A single output file that rpfc wrote earlier, and replacing was not asked for.
    #[error("{0} is a figure rpfc wrote earlier: use --force to replace it")]
    Replace(String),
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

/// What the last output operations kept and why (files rpfc could not prove it wrote):
/// the front ends print them as warnings ([`take_notes`]).
static NOTES: Mutex<Vec<String>> = Mutex::new(Vec::new());

pub(super) fn note(s: String) {
    NOTES.lock().unwrap_or_else(|e| e.into_inner()).push(s);
}

/// The notes of the output operations since the last call (what was kept, and why).
pub fn take_notes() -> Vec<String> {
    std::mem::take(&mut *NOTES.lock().unwrap_or_else(|e| e.into_inner()))
}

/// A path for a message: control and bidirectional characters escaped, at most
/// [`crate::text::MAX_QUOTED`] characters (the end kept: it names the file).
pub fn shown(path: &Path) -> String {
    let s = escape_controls(&path.to_string_lossy()).into_owned();
    let n = s.chars().count();
    let max = crate::text::MAX_QUOTED;
    if n <= max {
        return s;
    }
    let tail: String = s.chars().skip(n - max).collect();
    format!("...{tail}")
}

pub(super) fn io_err(path: &Path) -> impl FnOnce(io::Error) -> OutputError + '_ {
    move |source| OutputError::Io { path: shown(path), source }
}

/// An output path, resolved and checked against [`permit`].
#[derive(Debug, Clone)]
pub struct Target {
    pub(super) given: String,
    pub(super) path: PathBuf,
    pub(super) kind: OutputKind,
    pub(super) force: bool,
    /// Whether a directory was there (the output is then written inside it, keeping it).
    pub(super) existing: bool,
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
/// refuse the paths that are never output directories. The path is normalised first
/// (trailing slashes removed: `link/` is the link itself, not the directory it points to).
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
    // the path without its trailing slashes (byte-exact, whatever its encoding)
    let bytes = dir.as_os_str().as_encoded_bytes();
    let end = bytes.len() - bytes.iter().rev().take_while(|b| **b == b'/').count();
    #[cfg(unix)]
    let norm = PathBuf::from(<std::ffi::OsStr as std::os::unix::ffi::OsStrExt>::from_bytes(&bytes[..end]));
    #[cfg(not(unix))]
    let norm = PathBuf::from(trimmed);
    let dir = norm.as_path();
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
    let mut path = if existing == abs {
        // the path itself exists (not a link, checked above): resolve its parent only
        let parent = abs.parent().map(Path::to_path_buf).unwrap_or_else(|| PathBuf::from("/"));
        let mut p = fs::canonicalize(&parent).map_err(io_err(&parent))?;
        if let Some(name) = abs.file_name() {
            p.push(name);
        }
        p
    } else {
        fs::canonicalize(&existing).map_err(io_err(&existing))?
    };
    for c in rest.iter().rev() {
        path.push(c);
    }
    if path.parent().is_none() {
        return Err(refused(dir, "it is the root directory"));
    }
    if let Ok(cwd) = std::env::current_dir().and_then(fs::canonicalize)
        && cwd.starts_with(&path)
    {
        return Err(refused(dir, "it is the current directory or one of its ancestors"));
    }
    if let Some(home) = std::env::var_os("HOME").filter(|h| !h.is_empty()).and_then(|h| fs::canonicalize(h).ok())
        && home.starts_with(&path)
    {
        return Err(refused(dir, "it is the home directory or one of its ancestors"));
    }
    Ok(path)
}

/// Check that `kind` may write `dir` ([`permit`]: absent, empty, or an rpfc output whose
/// files are all proven and `force`), before any work is done. [`StagedDir::commit`]
/// checks again at the end.
pub fn check_target(dir: &Path, kind: OutputKind, force: bool) -> Result<Target, OutputError> {
    let path = resolve(dir)?;
    let given = shown(dir);
    let state = inspect(&given, &path, None)?;
    permit(&given, &state, Request::Write { kind, force })?;
    Ok(Target { given, path, kind, force, existing: !matches!(state, State::Absent) })
}

/// Check that `file` in the rpfc output `dir` is the file rpfc wrote: its marker lists it
/// and its size and SHA-256 still match (`campaign show-run` refuses an edited
/// `campaign.json`).
pub fn verify_written(dir: &Path, file: &str) -> Result<(), OutputError> {
    let given = shown(dir);
    let m = marker::Marker::read(dir).map_err(|what| OutputError::DamagedMarker { path: given.clone(), what })?;
    let entry = m.files.iter().find(|e| e.path == file && e.has_proof());
    match entry {
        Some(e) if marker::matches(&dir.join(file), e) => Ok(()),
        _ => Err(OutputError::Changed { path: given, file: escape_controls(file).into_owned() }),
    }
}

/// The temporary directories of this process and the parents it created, for the signal
/// handler. Every file-system change of a [`StagedDir`] happens under this lock.
#[allow(clippy::type_complexity)]
static LIVE: Mutex<Vec<(std::sync::Weak<staging::Staging>, Vec<PathBuf>)>> = Mutex::new(Vec::new());

#[allow(clippy::type_complexity)]
fn live() -> MutexGuard<'static, Vec<(std::sync::Weak<staging::Staging>, Vec<PathBuf>)>> {
    LIVE.lock().unwrap_or_else(|e| e.into_inner())
}

/// Remove a temporary of this process (what it wrote there) and the parents it created.
fn remove_staged(temp: &staging::Staging, created: &[PathBuf]) {
    temp.remove_own();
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
        if let Some(t) = temp.upgrade() {
            remove_staged(&t, created);
        }
    }
    let _ = io::stdout().flush();
    std::process::exit(code)
}
