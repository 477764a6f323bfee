//! The marker (`.rpfc-output`), the proofs it records, and the system calls they need
//! (`statx` identities, `flock`, `renameat2`).

use crate::text::escape_controls;
use std::fs::{self, File};
use std::io::{self, Read as _};
use std::path::Path;

use serde::{Deserialize, Serialize};
use sha2::{Digest as _, Sha256};

use super::MARKER;

/// The largest marker read.
pub(super) const MARKER_LIMIT: u64 = 64 << 20;

/// Who a file or directory is, as the file system says: device, inode and birth time
/// (`statx`). A copy, a restore or an extraction makes a new inode with a new birth time,
/// which no one can set: an identity recorded when rpfc created something proves, later,
/// that it is still that very thing.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub(super) struct Identity {
    pub(super) dev: u64,
    pub(super) ino: u64,
    /// Birth time (s, ns); `None` where the file system does not keep one (then nothing
    /// can be proven by identity).
    pub(super) btime: Option<(i64, u32)>,
}

/// The identity of `path` (not following a final symbolic link).
pub(super) fn identity(path: &Path) -> io::Result<Identity> {
    #[cfg(target_os = "linux")]
    {
        use rustix::fs::{statx, AtFlags, StatxFlags, CWD};
        let s = statx(CWD, path, AtFlags::SYMLINK_NOFOLLOW, StatxFlags::INO | StatxFlags::BTIME)
            .map_err(io::Error::from)?;
        let btime = (s.stx_mask & StatxFlags::BTIME.bits() != 0).then_some((s.stx_btime.tv_sec, s.stx_btime.tv_nsec));
        Ok(Identity { dev: (u64::from(s.stx_dev_major) << 32) | u64::from(s.stx_dev_minor), ino: s.stx_ino, btime })
    }
    #[cfg(not(target_os = "linux"))]
    {
        let _ = fs::symlink_metadata(path)?;
        Ok(Identity { dev: 0, ino: 0, btime: None })
    }
}

/// One file of an output: its path and the proof that it is the file rpfc wrote.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub(super) struct Entry {
    /// Relative path, `/`-separated.
    pub(super) path: String,
    /// Size (bytes) and SHA-256 (hex) of the finished file.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub(super) size: Option<u64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub(super) sha256: Option<String>,
    /// A file being written (in a temporary directory's marker): its identity when rpfc
    /// created it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub(super) created: Option<Identity>,
    /// Declared for a later process (a job of `--slurm`): listed, with no proof yet.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub(super) declared: bool,
}

impl Entry {
    pub(super) fn proven(path: String, size: u64, sha256: String) -> Self {
        Self { path, size: Some(size), sha256: Some(sha256), created: None, declared: false }
    }
    pub(super) fn has_proof(&self) -> bool {
        self.size.is_some() && self.sha256.is_some()
    }
}

/// Whether `rel` is a plain relative path below a directory: not empty, not absolute, every
/// component a name (no `..`, no `.`, no root or prefix, no empty component).
pub(super) fn is_inside(rel: &str) -> bool {
    !rel.is_empty()
        && !rel.split('/').any(|c| c.is_empty() || c == "." || c == "..")
        && Path::new(rel).components().all(|c| matches!(c, std::path::Component::Normal(_)))
}

/// Whether the relative path `rel` lies inside one of the declared directories `dirs`.
pub(super) fn under(dirs: &[String], rel: &str) -> bool {
    dirs.iter().any(|d| rel.len() > d.len() && rel.starts_with(d.as_str()) && rel.as_bytes()[d.len()] == b'/')
}

/// The contents of [`MARKER`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub(super) struct Marker {
    /// The rpfc version that wrote the directory.
    pub(super) rpfc: String,
    /// The command line (escaped).
    pub(super) command: String,
    /// What wrote it ([`super::OutputKind::name`]).
    pub(super) kind: String,
    /// Whether the output is complete (false while it is staged, or while a commit into an
    /// existing directory moves its files).
    pub(super) complete: bool,
    /// Host name, boot id and process id of the writer.
    pub(super) host: String,
    pub(super) boot_id: String,
    pub(super) pid: u32,
    /// A temporary directory's own identity, recorded when it was made.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub(super) staging: Option<Identity>,
    /// The files, sorted by path.
    pub(super) files: Vec<Entry>,
    /// While a commit replaces an earlier output in place: the earlier output's files.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub(super) replacing: Vec<Entry>,
    /// A `--slurm` submission of this command: its merge job may add the declared files.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub(super) slurm: Option<String>,
    /// Directories of a `--slurm` submission that its merge job fills with files whose
    /// names only the merge knows (`cases/` of `verify`): the merge job may add any file
    /// under them, and a later merge removes those an earlier one wrote and it does not.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub(super) declared_dirs: Vec<String>,
}

impl Marker {
    pub(super) fn new(kind: &str, files: Vec<Entry>, complete: bool) -> Self {
        Self {
            rpfc: env!("CARGO_PKG_VERSION").to_string(),
            command: escape_controls(&std::env::args().collect::<Vec<_>>().join(" ")).into_owned(),
            kind: kind.to_string(),
            complete,
            host: host_name(),
            boot_id: boot_id(),
            pid: std::process::id(),
            staging: None,
            files,
            replacing: Vec::new(),
            slurm: None,
            declared_dirs: Vec::new(),
        }
    }
    pub(super) fn json(&self) -> String {
        crate::de::json_text(self, "{}")
    }
    /// Read the marker of `dir` (a regular file of at most [`MARKER_LIMIT`] bytes).
    /// A marker that names any path outside its directory (absolute, `..`, `.`, empty) is
    /// refused as damaged: rpfc writes only plain relative paths, and a forged `../file`
    /// with that file's size and SHA-256 would otherwise make a user's file outside the
    /// output look like one rpfc wrote, to be replaced or removed.
    pub(super) fn read(dir: &Path) -> Result<Self, String> {
        let text = crate::de::read_text(&dir.join(MARKER), MARKER_LIMIT).map_err(|e| e.to_string())?;
        let m: Self = serde_json::from_str(&text).map_err(|_| {
            "it is not rpfc's JSON (or it was written by an older rpfc, which recorded no file digests)".to_string()
        })?;
        let paths = m
            .files
            .iter()
            .chain(&m.replacing)
            .map(|e| e.path.as_str())
            .chain(m.declared_dirs.iter().map(String::as_str));
        for p in paths {
            if !is_inside(p) {
                return Err(format!(
                    "it names the path '{}', which is not a plain path inside its directory",
                    crate::text::quoted(p)
                ));
            }
        }
        Ok(m)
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

/// What rpfc checked a file against last: its identity and mtime, and the digest.
type Seen = ((u64, u64), (u64, i64, i64), (u64, String));

/// Files hashed by this process, so that the check at commit time (and the removal after
/// it) does not read a large file again when its inode, size and mtime have not changed.
static HASHED: std::sync::Mutex<Vec<Seen>> = std::sync::Mutex::new(Vec::new());

/// Size and SHA-256 of the regular file at `path` (not following a symbolic link).
pub(super) fn file_digest(path: &Path) -> io::Result<(u64, String)> {
    #[cfg(unix)]
    use std::os::unix::fs::{MetadataExt as _, OpenOptionsExt as _};
    let mut options = fs::OpenOptions::new();
    options.read(true);
    #[cfg(unix)]
    options.custom_flags((rustix::fs::OFlags::NOFOLLOW | rustix::fs::OFlags::NONBLOCK).bits() as i32);
    let mut f: File = options.open(path)?;
    let m = f.metadata()?;
    if !m.is_file() {
        return Err(io::Error::other("not a regular file"));
    }
    #[cfg(unix)]
    let key = ((m.dev(), m.ino()), (m.size(), m.mtime(), m.mtime_nsec()));
    #[cfg(not(unix))]
    let key = ((0, 0), (m.len(), 0, 0));
    let cache = HASHED.lock().unwrap_or_else(|e| e.into_inner());
    if let Some((_, _, d)) = cache.iter().find(|(id, st, _)| *id == key.0 && *st == key.1 && key.0 != (0, 0)) {
        return Ok(d.clone());
    }
    drop(cache);
    let mut h = Sha256::new();
    let mut buf = vec![0u8; 1 << 16];
    let mut size = 0u64;
    loop {
        let n = f.read(&mut buf)?;
        if n == 0 {
            break;
        }
        size += n as u64;
        h.update(&buf[..n]);
    }
    let d = (size, crate::digest::hex(&h.finalize()));
    let mut cache = HASHED.lock().unwrap_or_else(|e| e.into_inner());
    if cache.len() > 4096 {
        cache.clear();
    }
    cache.push((key.0, key.1, d.clone()));
    Ok(d)
}

/// Whether the file at `path` is the one `entry` proves (size and SHA-256).
pub(super) fn matches(path: &Path, entry: &Entry) -> bool {
    match (&entry.size, &entry.sha256) {
        (Some(size), Some(sha)) => {
            fs::symlink_metadata(path).is_ok_and(|m| m.is_file() && m.len() == *size)
                && file_digest(path).is_ok_and(|(s, d)| s == *size && d == *sha)
        }
        _ => entry.created.is_some_and(|id| id.btime.is_some() && identity(path).is_ok_and(|now| now == id)),
    }
}

/// An exclusive `flock` of `file`; `wait: false` returns `Ok(false)` when another holds it.
pub(super) fn lock(file: &File, wait: bool) -> io::Result<bool> {
    #[cfg(unix)]
    {
        use rustix::fs::{flock, FlockOperation};
        let op = if wait { FlockOperation::LockExclusive } else { FlockOperation::NonBlockingLockExclusive };
        match flock(file, op) {
            Ok(()) => Ok(true),
            Err(e) if e == rustix::io::Errno::WOULDBLOCK => Ok(false),
            Err(e) => Err(e.into()),
        }
    }
    #[cfg(not(unix))]
    {
        let _ = (file, wait);
        Ok(true)
    }
}

#[cfg(any(target_os = "linux", target_os = "android"))]
pub(super) fn rename_noreplace(from: &Path, to: &Path) -> io::Result<()> {
    use rustix::fs::{renameat_with, RenameFlags, CWD};
    renameat_with(CWD, from, CWD, to, RenameFlags::NOREPLACE).map_err(io::Error::from)
}

#[cfg(any(target_os = "linux", target_os = "android"))]
pub(super) fn rename_exchange(from: &Path, to: &Path) -> io::Result<()> {
    use rustix::fs::{renameat_with, RenameFlags, CWD};
    renameat_with(CWD, from, CWD, to, RenameFlags::EXCHANGE).map_err(io::Error::from)
}

// Elsewhere: the same checks, with a short window between the check and the rename.
#[cfg(not(any(target_os = "linux", target_os = "android")))]
pub(super) fn rename_noreplace(from: &Path, to: &Path) -> io::Result<()> {
    if fs::symlink_metadata(to).is_ok() {
        return Err(io::ErrorKind::AlreadyExists.into());
    }
    fs::rename(from, to)
}

#[cfg(not(any(target_os = "linux", target_os = "android")))]
pub(super) fn rename_exchange(from: &Path, to: &Path) -> io::Result<()> {
    let aside = from.with_extension("old");
    fs::rename(to, &aside)?;
    fs::rename(from, to)?;
    fs::rename(&aside, from)
}
