//! A temporary directory of rpfc (`.rpfc-tmp-<pid>-<random>`), and how a later run tells
//! one left by a killed rpfc from anything else.
//!
//! A temporary is made in three steps: the directory, then its lock file [`LOCK`], held
//! with an exclusive `flock` for as long as the process lives, then its marker, which
//! records the directory's own [`Identity`] (device, inode, birth time) and, as files
//! are made inside, each file (its identity when created, then its size and SHA-256
//! when finished). A later rpfc ([`reap`]) removes a temporary only when
//! * its lock file can be locked: no live process holds it (a killed process's locks
//!   are gone with it; a lock is only trusted on the host that wrote the marker);
//! * its marker names this host and the directory's identity now: a copy of the
//!   directory (or a marker copied into another one) has another inode and birth time;
//! * and then only the files its marker proves (unchanged size and SHA-256, or, for a
//!   file being written when rpfc was killed, the same identity), its marker and lock;
//!   the directory goes when it is then empty. Anything else is kept, and said.

use crate::text::escape_controls;
use std::collections::BTreeMap;
use std::fs::{self, File};
use std::io;
use std::path::{Component, Path, PathBuf};
use std::sync::Mutex;

use super::marker::{self, identity, Entry, Identity, Marker};
use super::{io_err, note, shown, OutputError, MARKER, TEMP_PREFIX};

/// The lock file of a temporary directory.
pub(super) const LOCK: &str = ".rpfc-lock";
/// A marker being written (renamed over [`MARKER`]).
const MARKER_NEXT: &str = ".rpfc-output.next";

/// A temporary directory being written by this process.
#[derive(Debug)]
pub(super) struct Staging {
    pub(super) path: PathBuf,
    _lock: File,
    pub(super) identity: Identity,
    pub(super) kind: String,
    pub(super) entries: Mutex<BTreeMap<String, Entry>>,
}

/// The permissions of an ordinary new directory or file (`0777` / `0666` less the umask).
fn builder() -> tempfile::Builder<'static, 'static> {
    let mut b = tempfile::Builder::new();
    b.rand_bytes(12);
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt as _;
        b.permissions(fs::Permissions::from_mode(0o777));
    }
    b
}

impl Staging {
    /// Make a temporary directory in `parent`.
    pub(super) fn new_in(parent: &Path, kind: &str) -> Result<Self, OutputError> {
        let prefix = format!("{TEMP_PREFIX}{}-", std::process::id());
        let path = builder().prefix(&prefix).tempdir_in(parent).map_err(io_err(parent))?.keep();
        let made = (|| {
            let lock = fs::OpenOptions::new().read(true).write(true).create_new(true).open(path.join(LOCK))?;
            marker::lock(&lock, true)?;
            let identity = identity(&path)?;
            Ok::<_, io::Error>((lock, identity))
        })();
        let (lock, identity) = match made {
            Ok(x) => x,
            Err(e) => {
                let _ = fs::remove_file(path.join(LOCK));
                let _ = fs::remove_dir(&path);
                return Err(OutputError::Io { path: shown(parent), source: e });
            }
        };
        let s = Self { path, _lock: lock, identity, kind: kind.to_string(), entries: Mutex::new(BTreeMap::new()) };
        s.save_marker()?;
        Ok(s)
    }

    /// A relative path inside, checked: plain components only, not rpfc's own names.
    pub(super) fn checked(&self, relative: &Path) -> Result<(PathBuf, String), OutputError> {
        let ok = relative.components().all(|c| matches!(c, Component::Normal(_)))
            && relative.components().next().is_some()
            && !relative.components().any(|c| {
                let s = c.as_os_str().to_string_lossy();
                s == MARKER || s == LOCK || s == MARKER_NEXT || s.starts_with(TEMP_PREFIX)
            });
        if !ok {
            return Err(OutputError::Refused { path: shown(relative), reason: "not a plain relative file name" });
        }
        let rel = relative.components().map(|c| c.as_os_str().to_string_lossy()).collect::<Vec<_>>().join("/");
        Ok((self.path.join(relative), rel))
    }

    /// Record `entry` and rewrite the marker.
    pub(super) fn record(&self, entry: Entry) -> Result<(), OutputError> {
        let mut entries = self.entries.lock().unwrap_or_else(|e| e.into_inner());
        entries.insert(entry.path.clone(), entry);
        drop(entries);
        self.save_marker()
    }

    /// The entries, each finished file proven (a file without a proof is hashed now).
    pub(super) fn finished_entries(&self) -> Result<Vec<Entry>, OutputError> {
        let mut entries = self.entries.lock().unwrap_or_else(|e| e.into_inner());
        for e in entries.values_mut() {
            if !e.declared && !e.has_proof() {
                let p = self.path.join(&e.path);
                let (size, sha) = marker::file_digest(&p).map_err(io_err(&p))?;
                *e = Entry::proven(e.path.clone(), size, sha);
            }
        }
        Ok(entries.values().cloned().collect())
    }

    /// The temporary marker (incomplete, with the directory's identity).
    fn save_marker(&self) -> Result<(), OutputError> {
        let files: Vec<Entry> = self.entries.lock().unwrap_or_else(|e| e.into_inner()).values().cloned().collect();
        let mut m = Marker::new(&self.kind, files, false);
        m.staging = Some(self.identity);
        self.put_marker(&m, &self.path.join(MARKER))
    }

    /// Write `m` to `to` atomically (through [`MARKER_NEXT`] in this directory).
    pub(super) fn put_marker(&self, m: &Marker, to: &Path) -> Result<(), OutputError> {
        let next = self.path.join(MARKER_NEXT);
        fs::write(&next, m.json()).map_err(io_err(&next))?;
        fs::rename(&next, to).map_err(io_err(to))
    }

    /// Remove what this process wrote here (its files, marker and lock), then the
    /// directory when empty; anything else is kept and noted.
    pub(super) fn remove_own(&self) {
        let entries: Vec<Entry> = self.entries.lock().unwrap_or_else(|e| e.into_inner()).values().cloned().collect();
        remove_proven(&self.path, &entries, true);
    }
}

/// Remove from `dir` the files `entries` prove (and rpfc's marker and lock), then the
/// directories left empty, `dir` too; note what is kept. `ours`: files this process
/// recorded but has not finished count as proven by their creation identity.
pub(super) fn remove_proven(dir: &Path, entries: &[Entry], ours: bool) -> bool {
    for e in entries {
        if e.declared || !Path::new(&e.path).components().all(|c| matches!(c, Component::Normal(_))) {
            continue;
        }
        let p = dir.join(&e.path);
        let proven = marker::matches(&p, e) || (ours && !e.has_proof() && e.created.is_some());
        if proven {
            let _ = fs::remove_file(&p);
        }
    }
    for f in [MARKER_NEXT, LOCK, MARKER] {
        let _ = fs::remove_file(dir.join(f));
    }
    remove_empty_dirs(dir);
    if fs::remove_dir(dir).is_ok() {
        return true;
    }
    if fs::symlink_metadata(dir).is_ok() {
        let left = list_files(dir);
        let shown_left: Vec<String> = left.iter().take(5).map(|s| escape_controls(s).into_owned()).collect();
        note(format!(
            "kept {} ({} file(s) rpfc cannot prove it wrote: {}{})",
            shown(dir),
            left.len(),
            shown_left.join(", "),
            if left.len() > 5 { ", ..." } else { "" }
        ));
    }
    false
}

/// Remove every empty directory below `dir` (bottom up; never follows a link).
fn remove_empty_dirs(dir: &Path) {
    let Ok(entries) = fs::read_dir(dir) else { return };
    for e in entries.flatten() {
        if e.file_type().is_ok_and(|t| t.is_dir()) {
            remove_empty_dirs(&e.path());
            let _ = fs::remove_dir(e.path());
        }
    }
}

/// Every file below `dir` (relative).
pub(super) fn list_files(dir: &Path) -> Vec<String> {
    let mut out = Vec::new();
    let mut stack = vec![(dir.to_path_buf(), String::new())];
    while let Some((abs, rel)) = stack.pop() {
        let Ok(rd) = fs::read_dir(&abs) else { continue };
        for e in rd.flatten() {
            let name = e.file_name().to_string_lossy().into_owned();
            let r = if rel.is_empty() { name } else { format!("{rel}/{name}") };
            if e.file_type().is_ok_and(|t| t.is_dir()) {
                stack.push((e.path(), r));
            } else {
                out.push(r);
            }
        }
    }
    out.sort();
    out
}

/// What a `.rpfc-tmp-*` entry is.
#[derive(Debug)]
pub(super) enum Temp {
    /// A live rpfc process holds its lock.
    Live,
    /// Left by a dead rpfc of this host, proven by its identity: removed (`true`: whole).
    Reaped(bool),
    /// Nothing proves that rpfc made it: kept.
    Unproven(&'static str),
}

/// Look at the temporary `path` and remove it when it is a dead rpfc's (see the module).
pub(super) fn reap(path: &Path) -> Temp {
    let Ok(meta) = fs::symlink_metadata(path) else { return Temp::Reaped(true) };
    if !meta.is_dir() {
        return Temp::Unproven("not a directory");
    }
    let mut options = fs::OpenOptions::new();
    options.read(true).write(true);
    #[cfg(unix)]
    {
        use std::os::unix::fs::OpenOptionsExt as _;
        options.custom_flags((rustix::fs::OFlags::NOFOLLOW | rustix::fs::OFlags::NONBLOCK).bits() as i32);
    }
    let Ok(lock) = options.open(path.join(LOCK)) else { return Temp::Unproven("no lock file") };
    if !lock.metadata().is_ok_and(|m| m.is_file()) {
        return Temp::Unproven("its lock is not a regular file");
    }
    match marker::lock(&lock, false) {
        Ok(true) => {}
        Ok(false) => return Temp::Live,
        Err(_) => return Temp::Unproven("its lock cannot be tested"),
    }
    let Ok(m) = Marker::read(path) else { return Temp::Unproven("no readable marker") };
    if m.host.is_empty() || m.host != marker::host_name() {
        return Temp::Unproven("written on another host");
    }
    let proven = m.staging.is_some_and(|id| id.btime.is_some() && identity(path).is_ok_and(|now| now == id));
    if !proven {
        return Temp::Unproven("its marker does not record this very directory (a copy?)");
    }
    let whole = remove_proven(path, &m.files, false);
    drop(lock);
    Temp::Reaped(whole)
}

/// Remove the temporaries of dead rpfc processes in `dir` (not `skip`); returns the
/// temporaries left (live ones and unproven ones), by name.
pub(super) fn reap_in(dir: &Path, skip: Option<&Path>) -> Vec<(String, Temp)> {
    let mut left = Vec::new();
    let Ok(rd) = fs::read_dir(dir) else { return left };
    for e in rd.flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        if !name.starts_with(TEMP_PREFIX) || skip.is_some_and(|s| s == e.path()) {
            continue;
        }
        match reap(&e.path()) {
            Temp::Reaped(true) => {}
            t => left.push((name, t)),
        }
    }
    left
}
