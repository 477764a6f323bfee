//! [`StagedDir`]: an output directory written into a temporary directory and moved into
//! place by [`StagedDir::commit`] (atomically for a new directory; file by file, under a
//! marker that says so, into an existing one, which keeps its inode, mode, owner, group
//! and ACL).

use crate::text::escape_controls;
use std::collections::BTreeSet;
use std::fs::{self, File};
use std::io::{self, Write};
use std::path::{Path, PathBuf};
use std::sync::Arc;

use sha2::{Digest as _, Sha256};

use super::inspect::{permit_files, Own};
use super::marker::{self, identity, rename_exchange, rename_noreplace, Entry, Marker};
use super::staging::{self, Staging, LOCK};
use super::*;

/// What [`StagedDir::commit`] did.
#[derive(Debug, Clone, PartialEq)]
pub struct Committed {
    /// The output directory (absolute).
    pub path: PathBuf,
    /// What is left of an old output that could not be removed whole (a file changed or
    /// appeared while this run was writing): under this visible name next to the output
    /// (`<name>.rpfc-kept-<pid>`).
    pub kept: Option<PathBuf>,
}

/// An output directory being written: files go into a temporary directory (a sibling of
/// a new output; inside an existing directory), moved into place by
/// [`StagedDir::commit`]. Dropped without commit, it removes the temporary directory and
/// the parents it created.
#[derive(Debug)]
pub struct StagedDir {
    target: Target,
    staging: Arc<Staging>,
    created: Vec<PathBuf>,
    /// Adding to an existing output (`adding_to`): the slurm command, when a merge job.
    adding: Option<Option<String>>,
    slurm: std::sync::Mutex<Option<String>>,
    /// Directories declared for a later job ([`StagedDir::expect_dir`]).
    declared_dirs: std::sync::Mutex<Vec<String>>,
    committed: bool,
}

/// A file of a [`StagedDir`] being streamed (buffered, hashed as it goes): call
/// [`StagedFile::finish`] to close it.
pub struct StagedFile<'a> {
    out: io::BufWriter<File>,
    hash: Sha256,
    size: u64,
    rel: String,
    staged: &'a StagedDir,
}

impl Write for StagedFile<'_> {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        let n = self.out.write(buf)?;
        self.hash.update(&buf[..n]);
        self.size += n as u64;
        Ok(n)
    }
    fn flush(&mut self) -> io::Result<()> {
        self.out.flush()
    }
}

impl StagedFile<'_> {
    /// Flush and close the file, recording its size and SHA-256 in the marker.
    pub fn finish(self) -> io::Result<()> {
        let Self { out, hash, size, rel, staged } = self;
        out.into_inner().map_err(|e| e.into_error())?;
        staged
            .staging
            .record(Entry::proven(rel, size, crate::digest::hex(&hash.finalize())))
            .map_err(|e| io::Error::other(e.to_string()))
    }
}

impl StagedDir {
    /// Start writing the output `dir` of `kind`; `force`: an earlier rpfc output there
    /// may be replaced ([`permit`] decides).
    pub fn new(dir: &Path, kind: OutputKind, force: bool) -> Result<Self, OutputError> {
        Self::at(check_target(dir, kind, force)?)
    }

    /// Start writing a checked target.
    pub fn at(target: Target) -> Result<Self, OutputError> {
        Self::start(target, None)
    }

    fn start(target: Target, adding: Option<Option<String>>) -> Result<Self, OutputError> {
        let parent = target.path.parent().map(Path::to_path_buf).unwrap_or_else(|| PathBuf::from("/"));
        let mut guard = live();
        let mut created = Vec::new();
        let home = if target.existing {
            target.path.clone()
        } else {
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
            for m in missing.into_iter().rev() {
                match fs::create_dir(&m) {
                    Ok(()) => created.push(m),
                    Err(e) if e.kind() == io::ErrorKind::AlreadyExists => {}
                    Err(e) => {
                        for c in created.iter().rev() {
                            let _ = fs::remove_dir(c);
                        }
                        return Err(OutputError::Io { path: shown(&m), source: e });
                    }
                }
            }
            // the temporaries of dead rpfc processes beside it
            let _ = staging::reap_in(&parent, None);
            parent.clone()
        };
        let staging = match Staging::new_in(&home, target.kind.name()) {
            Ok(s) => Arc::new(s),
            Err(e) => {
                for c in created.iter().rev() {
                    let _ = fs::remove_dir(c);
                }
                return Err(e);
            }
        };
        guard.push((Arc::downgrade(&staging), created.clone()));
        drop(guard);
        Ok(Self {
            target,
            staging,
            created,
            adding,
            slurm: std::sync::Mutex::new(None),
            declared_dirs: std::sync::Mutex::new(Vec::new()),
            committed: false,
        })
    }

    /// Start writing files to add to the existing rpfc output `dir` (see
    /// [`StagedDir::commit_adding`]); `slurm_merge`: the merge job of `rpfc <command>
    /// --slurm`, which adds only to the output its own submission prepared.
    pub fn adding_to(dir: &Path, kind: OutputKind, slurm_merge: Option<&str>) -> Result<Self, OutputError> {
        let path = resolve(dir)?;
        let given = shown(dir);
        let state = inspect(&given, &path, None)?;
        permit(&given, &state, Request::Add { slurm_merge })?;
        let target = Target { given, path, kind, force: false, existing: true };
        Self::start(target, Some(slurm_merge.map(String::from)))
    }

    /// Declare a file that a later process (a job of `--slurm`) writes into this output:
    /// the marker lists it (without a proof), so the output holding it stays rpfc's.
    pub fn expect(&self, relative: impl AsRef<Path>) -> Result<(), OutputError> {
        let rel = relative.as_ref();
        let ok = rel.file_name().is_some_and(|n| n == MARKER) && rel.components().count() > 1;
        let rel_s = if ok {
            rel.components().map(|c| c.as_os_str().to_string_lossy()).collect::<Vec<_>>().join("/")
        } else {
            self.staging.checked(rel)?.1
        };
        self.staging.record(Entry { path: rel_s, size: None, sha256: None, created: None, declared: true })
    }

    /// Declare a directory that a later process (the merge job of `--slurm`) fills with
    /// files whose names only it knows (`cases/` of `verify`): the marker lists the
    /// directory; that job may add any file under it ([`StagedDir::commit_adding`]),
    /// each proven once written, and replaces there only the files an earlier merge
    /// wrote (any other file in it makes the output not rpfc's: refused).
    pub fn expect_dir(&self, relative: impl AsRef<Path>) -> Result<(), OutputError> {
        let (_, rel) = self.staging.checked(relative.as_ref())?;
        let mut dirs = self.declared_dirs.lock().unwrap_or_else(|e| e.into_inner());
        if !dirs.contains(&rel) {
            dirs.push(rel);
            dirs.sort();
        }
        Ok(())
    }

    /// Record that this output is a `--slurm` submission of `command`: its merge job
    /// (`--slurm-merge`) may add the declared files to it, and to no other directory.
    pub fn slurm_submission(&self, command: &str) {
        *self.slurm.lock().unwrap_or_else(|e| e.into_inner()) = Some(command.to_string());
    }

    /// The temporary directory being written.
    pub fn path(&self) -> &Path {
        &self.staging.path
    }

    /// The files written or declared so far (relative paths, `/`-separated, sorted).
    pub fn files(&self) -> Vec<String> {
        self.staging.entries.lock().unwrap_or_else(|e| e.into_inner()).keys().cloned().collect()
    }

    /// The output directory as given (for messages).
    pub fn shown(&self) -> &str {
        &self.target.given
    }

    /// Write `contents` to `relative` inside the staged directory (creating sub-directories).
    pub fn write(&self, relative: impl AsRef<Path>, contents: impl AsRef<[u8]>) -> Result<(), OutputError> {
        let (path, rel) = self.staging.checked(relative.as_ref())?;
        let bytes = contents.as_ref();
        let _guard = live();
        if let Some(parent) = path.parent() {
            fs::create_dir_all(parent).map_err(io_err(parent))?;
        }
        let mut f = File::create_new(&path).or_else(|_| File::create(&path)).map_err(io_err(&path))?;
        let id = identity(&path).ok();
        self.staging.record(Entry { path: rel.clone(), size: None, sha256: None, created: id, declared: false })?;
        f.write_all(bytes).map_err(io_err(&path))?;
        self.staging.record(Entry::proven(rel, bytes.len() as u64, crate::digest::sha256_hex(bytes)))
    }

    /// Create `relative` for streaming writes (buffered, hashed as it goes).
    pub fn create(&self, relative: impl AsRef<Path>) -> Result<StagedFile<'_>, OutputError> {
        let (path, rel) = self.staging.checked(relative.as_ref())?;
        let _guard = live();
        if let Some(parent) = path.parent() {
            fs::create_dir_all(parent).map_err(io_err(parent))?;
        }
        let f = File::create(&path).map_err(io_err(&path))?;
        let id = identity(&path).ok();
        self.staging.record(Entry { path: rel.clone(), size: None, sha256: None, created: id, declared: false })?;
        Ok(StagedFile {
            out: io::BufWriter::with_capacity(1 << 16, f),
            hash: Sha256::new(),
            size: 0,
            rel,
            staged: self,
        })
    }

    /// The final marker of this output: complete, every file proven.
    fn final_marker(&self) -> Result<Marker, OutputError> {
        let mut m = Marker::new(self.target.kind.name(), self.staging.finished_entries()?, true);
        m.slurm = self.slurm.lock().unwrap_or_else(|e| e.into_inner()).clone();
        m.declared_dirs = self.declared_dirs.lock().unwrap_or_else(|e| e.into_inner()).clone();
        Ok(m)
    }

    /// Move the finished directory into place, checking the target again under a lock
    /// (and [`permit`] again).
    pub fn commit(mut self) -> Result<Committed, OutputError> {
        let new = self.final_marker()?;
        let given = self.target.given.clone();
        let mut guard = live();
        let kept = if !self.target.existing {
            let parent = self.staging.path.parent().map(Path::to_path_buf).unwrap_or_else(|| PathBuf::from("/"));
            let lock = File::open(&parent).map_err(io_err(&parent))?;
            marker::lock(&lock, true).map_err(io_err(&parent))?;
            if !matches!(inspect(&given, &self.target.path, None)?, State::Absent) {
                return Err(OutputError::Raced(given));
            }
            self.staging.put_marker(&new, &self.staging.path.join(MARKER))?;
            let _ = fs::remove_file(self.staging.path.join(LOCK));
            rename_noreplace(&self.staging.path, &self.target.path).map_err(|e| {
                if e.kind() == io::ErrorKind::AlreadyExists {
                    OutputError::Raced(given.clone())
                } else {
                    OutputError::Io { path: given.clone(), source: e }
                }
            })?;
            None
        } else {
            let lock = File::open(&self.target.path).map_err(io_err(&self.target.path))?;
            marker::lock(&lock, true).map_err(io_err(&self.target.path))?;
            let state = inspect(&given, &self.target.path, Some(&self.staging.path))?;
            permit(&given, &state, Request::Write { kind: self.target.kind, force: self.target.force })
                .map_err(|_| OutputError::Raced(given.clone()))?;
            let old = match state {
                State::Own(o) => Some(*o),
                _ => None,
            };
            self.move_in(old.as_ref(), new, false, None, &[])?
        };
        guard.retain(|(t, _)| t.upgrade().is_some_and(|t| !Arc::ptr_eq(&t, &self.staging)));
        self.committed = true;
        Ok(Committed { path: self.target.path.clone(), kept })
    }

    /// Add the staged files to the existing output at the target (a
    /// [`StagedDir::adding_to`]) instead of replacing it: under an exclusive `flock` of the
    /// output, it must still be a complete rpfc output whose files are all proven, and
    /// [`permit`] must allow every staged file (the merge job of `--slurm`: only declared
    /// files, or any file under a declared directory). Each file is moved into place
    /// (atomically, replacing the same file of an earlier write), `last` last; then the
    /// marker is rewritten (the command appended). A Slurm merge also removes the files
    /// of its declared directories that an earlier merge wrote and this one does not
    /// (proven: they are rpfc's).
    pub fn commit_adding(mut self, last: &str) -> Result<Committed, OutputError> {
        let given = self.target.given.clone();
        let slurm = self.adding.clone().flatten();
        let root = self.target.path.clone();
        let mut guard = live();
        let lock = File::open(&root).map_err(io_err(&root))?;
        marker::lock(&lock, true).map_err(io_err(&root))?;
        let state = inspect(&given, &root, Some(&self.staging.path))?;
        permit(&given, &state, Request::Add { slurm_merge: slurm.as_deref() })?;
        let State::Own(old) = state else { return Err(OutputError::Raced(given)) };
        let added = self.staging.finished_entries()?;
        let names: Vec<String> = added.iter().map(|e| e.path.clone()).collect();
        permit_files(&given, &old, &names, slurm.is_some())?;
        let mut m = Marker::new(&old.marker.kind, Vec::new(), true);
        m.command = format!("{}; then {}", old.marker.command, m.command);
        m.slurm = old.marker.slurm.clone();
        m.declared_dirs = old.marker.declared_dirs.clone();
        let stale = |e: &Entry| slurm.is_some() && !e.declared && marker::under(&old.marker.declared_dirs, &e.path);
        let mut files: Vec<Entry> =
            old.marker.files.iter().filter(|e| !names.contains(&e.path) && !stale(e)).cloned().collect();
        let gone: Vec<Entry> =
            old.marker.files.iter().filter(|e| !names.contains(&e.path) && stale(e)).cloned().collect();
        files.extend(added);
        files.sort_by(|a, b| a.path.cmp(&b.path));
        m.files = files;
        let kept = self.move_in(Some(&old), m, true, Some(last), &gone)?;
        guard.retain(|(t, _)| t.upgrade().is_some_and(|t| !Arc::ptr_eq(&t, &self.staging)));
        self.committed = true;
        Ok(Committed { path: root, kept })
    }

    /// Move the staged files into the existing directory (the target), under its lock:
    /// the marker first says the output is incomplete (listing the old files as being
    /// replaced), then each file is renamed into place (exchanged with an old file of
    /// the same name, which is then removed if proven), the old files that are not in
    /// the new output are removed (`adding`: kept, but for `gone`, the files of declared
    /// directories an earlier merge wrote), then the final marker. Returns what had to be
    /// kept.
    fn move_in(
        &self,
        old: Option<&Own>,
        new: Marker,
        adding: bool,
        last: Option<&str>,
        gone: &[Entry],
    ) -> Result<Option<PathBuf>, OutputError> {
        let root = &self.target.path;
        let temp = &self.staging.path;
        let mut old_entries: Vec<Entry> = old.map(|o| o.marker.files.clone()).unwrap_or_default();
        if !adding {
            old_entries.extend(old.map(|o| o.nested.clone()).unwrap_or_default());
        }
        let mut interim = new.clone();
        interim.complete = false;
        interim.replacing = old_entries.iter().filter(|e| !e.declared).cloned().collect();
        self.staging.put_marker(&interim, &root.join(MARKER))?;
        let mut order: Vec<&Entry> =
            new.files.iter().filter(|e| !e.declared && fs::symlink_metadata(temp.join(&e.path)).is_ok()).collect();
        order.sort_by_key(|e| Some(e.path.as_str()) == last);
        for e in order {
            let (from, to) = (temp.join(&e.path), root.join(&e.path));
            if let Some(parent) = to.parent() {
                fs::create_dir_all(parent).map_err(io_err(parent))?;
            }
            match fs::symlink_metadata(&to) {
                Ok(m) if m.is_file() => rename_exchange(&from, &to).map_err(io_err(&to))?,
                Ok(_) => return Err(OutputError::Raced(self.target.given.clone())),
                Err(_) => rename_noreplace(&from, &to).map_err(io_err(&to))?,
            }
        }
        // an earlier merge's files of a declared directory that this one did not write
        for e in gone {
            let (from, to) = (root.join(&e.path), temp.join(&e.path));
            if fs::symlink_metadata(&from).is_ok_and(|m| m.is_file()) {
                if let Some(parent) = to.parent() {
                    fs::create_dir_all(parent).map_err(io_err(parent))?;
                }
                rename_noreplace(&from, &to).map_err(io_err(&from))?;
            }
        }
        // the old files the new output does not have: out of the way, into the temporary
        if !adding {
            // only what the new output holds now: a file it merely declares (a later Slurm
            // job writes it) is not there yet, so the old file of that name goes
            let new_paths: BTreeSet<&str> = new.files.iter().filter(|e| !e.declared).map(|e| e.path.as_str()).collect();
            for e in old_entries.iter().filter(|e| !e.declared && !new_paths.contains(e.path.as_str())) {
                let (from, to) = (root.join(&e.path), temp.join(&e.path));
                if fs::symlink_metadata(&from).is_ok_and(|m| m.is_file()) {
                    if let Some(parent) = to.parent() {
                        fs::create_dir_all(parent).map_err(io_err(parent))?;
                    }
                    rename_noreplace(&from, &to).map_err(io_err(&from))?;
                }
            }
            // the markers of nested outputs whose files are gone; what Slurm wrote is kept
            for m in old.map(|o| o.nested_markers.clone()).unwrap_or_default() {
                let p = root.join(&m);
                if p.parent().and_then(|d| fs::read_dir(d).ok()).is_some_and(|rd| rd.count() == 1) {
                    let _ = fs::remove_file(p);
                }
            }
            for u in old.map(|o| o.unproven.clone()).unwrap_or_default() {
                if !new_paths.contains(u.as_str()) {
                    note(format!(
                        "kept {} in {}: written by a Slurm job, not by rpfc (no proof of its content)",
                        escape_controls(&u),
                        self.target.given
                    ));
                }
            }
            // the directories of the old output now empty (never the root)
            let mut dirs: Vec<PathBuf> = old_entries
                .iter()
                .flat_map(|e| Path::new(&e.path).ancestors().skip(1).map(Path::to_path_buf).collect::<Vec<_>>())
                .filter(|d| !d.as_os_str().is_empty())
                .collect();
            dirs.sort_by_key(|d| std::cmp::Reverse(d.components().count()));
            dirs.dedup();
            for d in dirs {
                let _ = fs::remove_dir(root.join(d));
            }
        }
        self.staging.put_marker(&new, &root.join(MARKER))?;
        // what is in the temporary now: the old files (removed when proven), rpfc's own
        if staging::remove_proven(temp, &old_entries, false) {
            return Ok(None);
        }
        let name = root.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
        let kept = root.parent().unwrap_or(root).join(format!("{name}.rpfc-kept-{}", std::process::id()));
        Ok(Some(if rename_noreplace(temp, &kept).is_ok() { kept } else { temp.clone() }))
    }
}

impl Drop for StagedDir {
    fn drop(&mut self) {
        if !self.committed {
            let mut guard = live();
            remove_staged(&self.staging, &self.created);
            guard.retain(|(t, _)| t.upgrade().is_some_and(|t| !Arc::ptr_eq(&t, &self.staging)));
        }
    }
}
