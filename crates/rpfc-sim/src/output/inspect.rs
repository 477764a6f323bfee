//! What is at an output path: nothing, an empty directory, or an rpfc output whose every
//! file is proven ([`inspect`]); and the one policy of what may replace what ([`permit`]).

use crate::text::escape_controls;
use std::collections::BTreeMap;
use std::fs;
use std::io;
use std::path::Path;

use super::marker::{self, Entry, Marker};
use super::staging::{self, Temp};
use super::{io_err, OutputError, OutputKind, MARKER, TEMP_PREFIX};

/// An rpfc output, checked (what [`permit`] decides on).
#[derive(Debug, Clone, PartialEq)]
pub struct Own {
    pub(super) marker: Marker,
    /// Listed files that exist with no proof (declared for Slurm and written by it, the
    /// job logs): never removed, kept when the output is replaced.
    pub(super) unproven: Vec<String>,
    /// The files of nested rpfc outputs declared in it (the shards of `--slurm`), proven
    /// by their own markers, with their paths from this output; and those markers.
    pub(super) nested: Vec<Entry>,
    pub(super) nested_markers: Vec<String>,
}

/// What is at an output path now.
#[derive(Debug, Clone, PartialEq)]
pub enum State {
    /// Nothing.
    Absent,
    /// An empty directory.
    Empty,
    /// An rpfc output (boxed: a marker can be large).
    Own(Box<Own>),
}

pub(super) fn is_mount_point(path: &Path) -> bool {
    #[cfg(unix)]
    {
        use std::os::unix::fs::MetadataExt as _;
        if let (Ok(m), Some(Ok(p))) = (fs::metadata(path), path.parent().map(fs::metadata))
            && m.dev() != p.dev()
        {
            return true;
        }
    }
    fs::read_to_string("/proc/self/mountinfo").is_ok_and(|info| {
        info.lines().any(|l| l.split(' ').nth(4).is_some_and(|mp| Path::new(&unescape_mountinfo(mp)) == path))
    })
}

fn unescape_mountinfo(s: &str) -> String {
    s.replace("\\040", " ").replace("\\011", "\t").replace("\\012", "\n").replace("\\134", "\\")
}

/// Inspect `path`: temporaries of dead rpfc processes inside it are removed first (not
/// `skip`, this run's own); every file must be one its marker lists, and every listed
/// file with a proof must match it.
pub(crate) fn inspect(given: &str, path: &Path, skip: Option<&Path>) -> Result<State, OutputError> {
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
    let mut walk = Walk {
        given,
        root: path,
        skip,
        listed: BTreeMap::new(),
        unproven: Vec::new(),
        nested: Vec::new(),
        markers: Vec::new(),
        declared_dirs: Vec::new(),
    };
    walk.temporaries(path)?;
    let mut entries =
        fs::read_dir(path).map_err(io_err(path))?.flatten().filter(|e| skip.is_none_or(|s| s != e.path()));
    let Some(first) = entries.next() else { return Ok(State::Empty) };
    let damaged = |what: String| OutputError::DamagedMarker { path: given.into(), what };
    let marker = match fs::symlink_metadata(path.join(MARKER)) {
        Err(_) => {
            return Err(OutputError::Foreign {
                path: given.into(),
                example: escape_controls(&first.file_name().to_string_lossy()).into_owned(),
            })
        }
        Ok(_) => Marker::read(path).map_err(damaged)?,
    };
    if marker.staging.is_some() {
        return Err(damaged("it is the marker of a temporary directory".into()));
    }
    walk.add_listed("", &marker);
    walk.declared_dirs.clone_from(&marker.declared_dirs);
    walk.dir(path, "")?;
    // every listed, proven file present is the file rpfc wrote
    for (rel, entries) in &walk.listed {
        let p = path.join(rel);
        if fs::symlink_metadata(&p).is_err() {
            continue;
        }
        if entries.iter().all(|e| e.declared) {
            walk.unproven.push(rel.clone());
        } else if !entries.iter().any(|e| !e.declared && marker::matches(&p, e)) {
            return Err(OutputError::Changed { path: given.into(), file: escape_controls(rel).into_owned() });
        }
    }
    Ok(State::Own(Box::new(Own { marker, unproven: walk.unproven, nested: walk.nested, nested_markers: walk.markers })))
}

struct Walk<'a> {
    given: &'a str,
    root: &'a Path,
    skip: Option<&'a Path>,
    /// Every listed path (an output's, a nested output's with its prefix), its entries.
    listed: BTreeMap<String, Vec<Entry>>,
    unproven: Vec<String>,
    nested: Vec<Entry>,
    markers: Vec<String>,
    /// The output's declared directories (its own files are still listed one by one).
    declared_dirs: Vec<String>,
}

impl Walk<'_> {
    fn add_listed(&mut self, prefix: &str, m: &Marker) {
        for e in m.files.iter().chain(&m.replacing) {
            let rel = if prefix.is_empty() { e.path.clone() } else { format!("{prefix}/{}", e.path) };
            self.listed.entry(rel.clone()).or_default().push(Entry { path: rel, ..e.clone() });
        }
    }

    fn foreign(&self, rel: &str) -> OutputError {
        OutputError::ForeignInOwn { path: self.given.into(), example: escape_controls(rel).into_owned() }
    }

    /// Remove the dead temporaries in `dir`; a live one means another rpfc is writing.
    fn temporaries(&self, dir: &Path) -> Result<(), OutputError> {
        if let Some((name, t)) = staging::reap_in(dir, self.skip).into_iter().next() {
            let rel = dir.strip_prefix(self.root).unwrap_or(dir).join(&name);
            let rel = rel.to_string_lossy().into_owned();
            return Err(match t {
                Temp::Live => OutputError::Busy(self.given.into()),
                Temp::Unproven(why) => OutputError::ForeignInOwn {
                    path: self.given.into(),
                    example: format!("{} (named like an rpfc temporary, but {why})", escape_controls(&rel)),
                },
                Temp::Reaped(_) => self.foreign(&rel),
            });
        }
        Ok(())
    }

    fn dir(&mut self, abs: &Path, rel: &str) -> Result<(), OutputError> {
        if !rel.is_empty() {
            self.temporaries(abs)?;
        }
        for e in fs::read_dir(abs).map_err(io_err(abs))?.flatten() {
            if self.skip.is_some_and(|s| s == e.path()) {
                continue;
            }
            let name = e.file_name().to_string_lossy().into_owned();
            let r = if rel.is_empty() { name.clone() } else { format!("{rel}/{name}") };
            let ft = e.file_type().map_err(io_err(&e.path()))?;
            if rel.is_empty() && name == MARKER {
                continue;
            }
            if name.starts_with(TEMP_PREFIX) {
                return Err(self.foreign(&r));
            }
            if ft.is_dir() {
                // a declared directory (and one inside it) may be empty: its merge adds the files
                let holds_listed = self.declared_dirs.contains(&r)
                    || marker::under(&self.declared_dirs, &r)
                    || self
                        .listed
                        .keys()
                        .any(|f| f.len() > r.len() && f.starts_with(&r) && f.as_bytes()[r.len()] == b'/');
                if !holds_listed {
                    return Err(self.foreign(&r));
                }
                // a nested rpfc output declared here (a shard of --slurm): its own marker proves its files
                if self.listed.get(&format!("{r}/{MARKER}")).is_some_and(|v| v.iter().all(|e| e.declared))
                    && let Ok(m) = Marker::read(&e.path())
                    && m.complete
                    && m.staging.is_none()
                {
                    self.listed.remove(&format!("{r}/{MARKER}"));
                    self.add_listed(&r, &m);
                    self.markers.push(format!("{r}/{MARKER}"));
                    self.nested.extend(m.files.iter().map(|e| Entry { path: format!("{r}/{}", e.path), ..e.clone() }));
                }
                self.dir(&e.path(), &r)?;
            } else if ft.is_file() {
                if !(self.listed.contains_key(&r) || name == MARKER && self.nested_marker(&r)) {
                    return Err(self.foreign(&r));
                }
            } else {
                return Err(OutputError::ForeignInOwn {
                    path: self.given.into(),
                    example: format!("{} (not a regular file)", escape_controls(&r)),
                });
            }
        }
        Ok(())
    }

    /// Whether `rel` (a marker below the root) is a nested output's, read above.
    fn nested_marker(&self, rel: &str) -> bool {
        let dir = rel.trim_end_matches(MARKER).trim_end_matches('/');
        self.listed.keys().any(|f| f.starts_with(dir) && f.len() > dir.len())
            && self.root.join(rel).is_file()
            && Marker::read(&self.root.join(dir)).is_ok()
    }
}

/// What a front end asks of an output path.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Request<'a> {
    /// Write a new output of this kind (`force`: `--force` / `force=True`).
    Write {
        /// The command writing.
        kind: OutputKind,
        /// Replace an earlier rpfc output.
        force: bool,
    },
    /// Add or replace files in an existing rpfc output (`rpfc plot DIR`), or, with
    /// `slurm_merge`, the merge job of a `--slurm` submission of that command.
    Add {
        /// `Some(command)`: the merge job of `rpfc <command> --slurm`.
        slurm_merge: Option<&'a str>,
    },
}

/// THE policy of every front end (CLI and Python): may `request` write at a path whose
/// state is `state`?
///
/// * Nothing there, or an empty directory: any write.
/// * An rpfc output (every file proven, see `inspect`): replaced only with `force`,
///   except that `reproduce` re-runs into its own earlier report without it; an
///   interrupted output (its marker not complete) only with `force`.
/// * Adding files (`rpfc plot DIR`): to a complete rpfc output only; the merge job of
///   `--slurm` only to the output its own submission of the same command prepared
///   (recorded in that output's marker), and only the files it declared.
pub fn permit(given: &str, state: &State, request: Request<'_>) -> Result<(), OutputError> {
    match (request, state) {
        (Request::Write { .. }, State::Absent | State::Empty) => Ok(()),
        (Request::Write { force: true, .. }, State::Own(_)) => Ok(()),
        (Request::Write { kind: OutputKind::Reproduce, .. }, State::Own(o))
            if o.marker.complete && o.marker.kind == OutputKind::Reproduce.name() =>
        {
            Ok(())
        }
        (Request::Write { .. }, State::Own(o)) if !o.marker.complete => {
            Err(OutputError::NotEmpty(format!("{given} (an interrupted one)")))
        }
        (Request::Write { .. }, State::Own(_)) => Err(OutputError::NotEmpty(given.into())),
        (Request::Add { .. }, State::Absent) => {
            Err(OutputError::Io { path: given.into(), source: io::ErrorKind::NotFound.into() })
        }
        (Request::Add { .. }, State::Empty) => {
            Err(OutputError::Foreign { path: given.into(), example: "(nothing: it is empty)".into() })
        }
        (Request::Add { .. }, State::Own(o)) if !o.marker.complete => {
            Err(OutputError::DamagedMarker { path: given.into(), what: "the output was never completed".into() })
        }
        (Request::Add { slurm_merge: Some(cmd) }, State::Own(o)) if o.marker.slurm.as_deref() != Some(cmd) => {
            Err(OutputError::NotSlurm { path: given.into(), command: cmd.to_string() })
        }
        (Request::Add { .. }, State::Own(_)) => Ok(()),
    }
}

/// The files a [`Request::Add`] may add: absent and unlisted (a new figure) or listed
/// and proven, and for a Slurm merge only declared or proven listed files, or files under
/// a declared directory (`inspect` has refused an output holding any file it does not
/// list, there as anywhere).
pub(super) fn permit_files(given: &str, own: &Own, files: &[String], slurm: bool) -> Result<(), OutputError> {
    for f in files {
        let listed: Vec<&Entry> = own.marker.files.iter().filter(|e| &e.path == f).collect();
        let ok = if slurm {
            !listed.is_empty() || marker::under(&own.marker.declared_dirs, f)
        } else {
            listed.iter().all(|e| !e.declared)
        };
        if !ok {
            return Err(OutputError::ForeignInOwn {
                path: given.into(),
                example: format!(
                    "{} (a file this output was not prepared for: only the files its marker lists are added)",
                    escape_controls(f)
                ),
            });
        }
    }
    Ok(())
}
