//! [`StagedDir`]: an output directory written into a temporary sibling and moved into
//! place atomically by [`StagedDir::commit`].

use std::collections::BTreeSet;
use std::fs::{self, File};
use std::io;
use std::path::{Component, Path, PathBuf};
use std::sync::Mutex;

use super::*;

/// What [`StagedDir::commit`] did.
#[derive(Debug, Clone, PartialEq)]
pub struct Committed {
    /// The output directory (absolute).
    pub path: PathBuf,
    /// An old output that could not be removed whole (a file appeared in it while this
    /// run was writing, or one cannot be deleted): what is left of it, without its marker,
    /// under this visible name next to the output (`<name>.rpfc-kept-<pid>`).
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

    /// Start writing `dir`, replacing an earlier output of the command `same_kind` even
    /// without `replace` (see [`super::check_target_as`]).
    pub fn new_as(dir: &Path, replace: bool, same_kind: &str) -> Result<Self, OutputError> {
        Self::at(check_target_as(dir, replace, Some(same_kind))?)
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

    /// Start writing files to add to the existing rpfc output `dir` (see
    /// [`StagedDir::commit_adding`]): `dir` must be a complete rpfc output holding only the
    /// files its marker lists. The files are staged in a temporary sibling, as always.
    pub fn adding_to(dir: &Path) -> Result<Self, OutputError> {
        let target = check_target(dir, true)?;
        match inspect(&target.given, &target.path)? {
            State::Own(..) => Self::at(target),
            State::Absent => {
                Err(OutputError::Io { path: target.given.clone(), source: io::ErrorKind::NotFound.into() })
            }
            State::Empty => {
                Err(OutputError::Foreign { path: target.given.clone(), example: "(nothing: it is empty)".into() })
            }
        }
    }

    /// Declare a file that a later process (a job of `--slurm`) writes into this output:
    /// the marker lists it, so that the output holding it stays rpfc's (nothing is written).
    pub fn expect(&self, relative: impl AsRef<Path>) -> Result<(), OutputError> {
        self.checked_relative(relative.as_ref())?;
        self.record(relative.as_ref());
        Ok(())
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
            State::Own(_, kind) if !self.target.may_replace(&kind) => return Err(OutputError::Raced(given)),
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
            State::Empty | State::Own(..) => {
                rename_exchange(&self.temp, &self.target.path)
                    .map_err(|e| OutputError::Io { path: given.clone(), source: e })?;
                // the old directory is now at the temporary name
                // what could not be removed (a file that appeared meanwhile, or one that cannot
                // be deleted) is kept under a visible name next to the output
                discard_old(&self.temp, &state).map(|old| {
                    let name =
                        self.target.path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
                    let kept = parent.join(format!("{name}.rpfc-kept-{}", std::process::id()));
                    if rename_noreplace(&old, &kept).is_ok() {
                        kept
                    } else {
                        old
                    }
                })
            }
        };
        drop(lock);
        guard.retain(|(t, _)| t != &self.temp);
        self.committed = true;
        Ok(Committed { path: self.target.path.clone(), kept })
    }
}

impl StagedDir {
    /// Add the staged files to the existing output at the target (a [`StagedDir::adding_to`]),
    /// instead of replacing it: under an exclusive `flock` of the output, it must still be a
    /// complete rpfc output holding only the files its marker lists, and every staged file
    /// must be one its marker lists (declared by [`StagedDir::expect`] when the output was
    /// written: the merge job of `--slurm` writes only the files that command declared).
    /// Each file is renamed into place (atomically, replacing the same file of an earlier
    /// merge), `last` last; then the marker is rewritten (the command appended). Nothing
    /// else in the output is touched.
    pub fn commit_adding(mut self, last: &str) -> Result<Committed, OutputError> {
        let root = self.target.path.clone();
        let given = self.target.given.clone();
        let lock = File::open(&root).map_err(io_err(&root))?;
        #[cfg(unix)]
        rustix::fs::flock(&lock, rustix::fs::FlockOperation::LockExclusive)
            .map_err(|e| OutputError::Io { path: given.clone(), source: e.into() })?;
        let (listed, kind) = match inspect(&given, &root)? {
            State::Own(listed, kind) => (listed, kind),
            _ => return Err(OutputError::Raced(given)),
        };
        let mut files = self.files();
        if let Some(f) = files.iter().find(|f| !listed.contains(f)) {
            return Err(OutputError::ForeignInOwn {
                path: given,
                example: format!(
                    "{} (a file this output was not prepared for: only the files its marker lists are added)",
                    escape_controls(f)
                ),
            });
        }
        files.sort_by_key(|f| f == last);
        let guard = live();
        for f in &files {
            let to = root.join(f);
            if let Some(parent) = to.parent() {
                fs::create_dir_all(parent).map_err(io_err(parent))?;
            }
            fs::rename(self.temp.join(f), &to).map_err(io_err(&to))?;
        }
        drop(guard);
        let old: Option<Marker> =
            fs::read_to_string(root.join(MARKER)).ok().and_then(|t| serde_json::from_str(&t).ok());
        let mut marker = Marker::new(listed, true);
        marker.kind = kind;
        if let Some(old) = old {
            marker.command = format!("{}; then {}", old.command, marker.command);
        }
        let marker_path = root.join(MARKER);
        super::files::write_through_temp(&root, marker.json().as_bytes(), |tmp| {
            tmp.persist(&marker_path).map(drop).map_err(|e| e.error)
        })
        .map_err(|source| OutputError::Io { path: shown(&marker_path), source })?;
        drop(lock);
        let mut guard = live();
        remove_staged(&self.temp, &self.created);
        guard.retain(|(t, _)| t != &self.temp);
        self.committed = true;
        Ok(Committed { path: root, kept: None })
    }
}

/// Remove an old output swapped out of the target: only the files its marker lists, then
/// the directories that are empty. Returns its path when something else was found in it.
fn discard_old(old: &Path, state: &State) -> Option<PathBuf> {
    if let State::Own(files, _) = state {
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
