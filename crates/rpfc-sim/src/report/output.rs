//! Output files: `trace.csv`, `metrics.json`, and all-or-nothing output directories.
//!
//! `trace.csv` has one row per control instant and the header
//! `t,alpha_ref,alpha,q,delta,u,alpha_meas,q_meas,delta_meas,d1,d2,d3,d1_hat,d2_hat,d3_hat`
//! (s, deg, deg, deg/s, deg, deg, measured deg, deg/s, deg, then the true lumped
//! disturbance d_eff in deg/s, deg/s², deg/s and its NDO estimate; the `_hat` columns are
//! empty for a controller without an NDO). Numbers are written in Rust's shortest
//! round-trip form, so the same run gives byte-identical files.
//!
//! Directories are written through [`StagedDir`]: files go to a hidden temporary sibling
//! that is renamed into place at the end, so a failure leaves nothing half-written.

use std::fmt::Write as _;
use std::fs;
use std::path::{Path, PathBuf};

use crate::closed_loop::RunOutput;

/// The `trace.csv` header (a contract: users' scripts rely on it).
pub const TRACE_HEADER: &str = "t,alpha_ref,alpha,q,delta,u,alpha_meas,q_meas,delta_meas,d1,d2,d3,d1_hat,d2_hat,d3_hat";

/// The trace as CSV text.
pub fn trace_csv(run: &RunOutput) -> String {
    let mut out = String::with_capacity(160 * (run.samples.len() + 1));
    out.push_str(TRACE_HEADER);
    out.push('\n');
    for s in &run.samples {
        let _ = write!(
            out,
            "{},{},{},{},{},{},{},{},{},{},{},{}",
            s.t, s.alpha_ref, s.x[0], s.x[1], s.x[2], s.u, s.meas[0], s.meas[1], s.meas[2], s.d[0], s.d[1], s.d[2]
        );
        match s.d_hat {
            Some(h) => {
                let _ = writeln!(out, ",{},{},{}", h[0], h[1], h[2]);
            }
            None => out.push_str(",,,\n"),
        }
    }
    out
}

/// `metrics.json` text (pretty JSON, trailing newline).
pub fn metrics_json(m: &crate::metrics::Metrics) -> String {
    let mut s = serde_json::to_string_pretty(m).unwrap_or_else(|_| "{}".into());
    s.push('\n');
    s
}

/// Why an output directory could not be written.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum OutputError {
    /// The directory exists, is not empty, and `--force` was not given.
    #[error("output directory {0} exists and is not empty (use --force to replace it)")]
    NotEmpty(PathBuf),
    /// The path exists and is not a directory.
    #[error("output path {0} exists and is not a directory")]
    NotADirectory(PathBuf),
    /// A file-system operation failed.
    #[error("cannot write {path}: {source}")]
    Io {
        /// Where.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> OutputError + '_ {
    move |source| OutputError::Io { path: path.to_path_buf(), source }
}

/// Check that `dir` may be written: absent, empty, or `force`.
pub fn check_target(dir: &Path, force: bool) -> Result<(), OutputError> {
    if dir.exists() {
        if !dir.is_dir() {
            return Err(OutputError::NotADirectory(dir.to_path_buf()));
        }
        let non_empty = fs::read_dir(dir).map_err(io(dir))?.next().is_some();
        if non_empty && !force {
            return Err(OutputError::NotEmpty(dir.to_path_buf()));
        }
    }
    Ok(())
}

/// An output directory being written: files go into a temporary sibling, renamed into
/// place by [`StagedDir::commit`]. Dropped without commit, it removes the temporary.
#[derive(Debug)]
pub struct StagedDir {
    target: PathBuf,
    temp: PathBuf,
    committed: bool,
}

impl StagedDir {
    /// Start writing `target` (checked with [`check_target`]).
    pub fn new(target: &Path, force: bool) -> Result<Self, OutputError> {
        check_target(target, force)?;
        let parent = match target.parent() {
            Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
            _ => PathBuf::from("."),
        };
        fs::create_dir_all(&parent).map_err(io(&parent))?;
        let name = target.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_else(|| "out".into());
        let temp = parent.join(format!(".{name}.tmp-{}", std::process::id()));
        if temp.exists() {
            fs::remove_dir_all(&temp).map_err(io(&temp))?;
        }
        fs::create_dir_all(&temp).map_err(io(&temp))?;
        Ok(Self { target: target.to_path_buf(), temp, committed: false })
    }

    /// The temporary directory to write into.
    pub fn path(&self) -> &Path {
        &self.temp
    }

    /// Write `contents` to `relative` inside the staged directory (creating sub-directories).
    pub fn write(&self, relative: impl AsRef<Path>, contents: impl AsRef<[u8]>) -> Result<(), OutputError> {
        let path = self.temp.join(relative);
        if let Some(parent) = path.parent() {
            fs::create_dir_all(parent).map_err(io(parent))?;
        }
        fs::write(&path, contents).map_err(io(&path))
    }

    /// Move the finished directory into place (replacing an existing target).
    pub fn commit(mut self) -> Result<PathBuf, OutputError> {
        if self.target.exists() {
            fs::remove_dir_all(&self.target).map_err(io(&self.target))?;
        }
        fs::rename(&self.temp, &self.target).map_err(io(&self.target))?;
        self.committed = true;
        Ok(self.target.clone())
    }
}

impl Drop for StagedDir {
    fn drop(&mut self) {
        if !self.committed {
            let _ = fs::remove_dir_all(&self.temp);
        }
    }
}
