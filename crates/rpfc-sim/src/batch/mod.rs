//! The one engine for many runs: run indexing, per-run seeds, shard ranges, the thread
//! pool, chunked ordered execution, stopping, Slurm job scripts. It computes nothing of
//! its own: campaigns ([`crate::jobs::campaign`]), envelopes ([`crate::jobs::envelope`]),
//! the report's robustness runs and the margins sweep ([`crate::jobs::sweep`]) hand it
//! their jobs. It may import the bottom helpers, the world's noise streams
//! ([`crate::sensor`]) and output directories ([`crate::output`]); nothing of analysis,
//! figures or jobs.
//!
//! # Execution
//! [`for_each_ordered`] runs the indices `[first, end)` in chunks of [`Exec::chunk`]
//! runs, each chunk in parallel on a rayon pool, and hands the results to a sink in index
//! order. Memory holds one chunk of results, whatever the number of runs; the order (and
//! so every output byte) depends neither on the threads nor on the chunk size.
//!
//! # Modules
//! [`plan`]: shard ranges and the per-run random streams; `shards`: the checks every
//! sharded job's shards and merges share; [`cancel`]: batches that stop when asked;
//! [`slurm`]: a batch prepared as Slurm jobs (`--slurm N`).

pub mod cancel;
pub mod plan;
pub(crate) mod shards;
pub use shards::check_merge_target;
pub mod slurm;

use std::sync::atomic::{AtomicUsize, Ordering};

use rayon::prelude::*;

/// Why a batch could not run or merge.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum BatchError {
    /// A bad setting.
    #[error("{field} = {value}: expected {expected}")]
    Invalid {
        /// The option or field.
        field: String,
        /// The value given.
        value: String,
        /// What is accepted.
        expected: String,
    },
    /// A controller could not be built.
    #[error("controller parameters: {0}")]
    Param(rpfc_core::control::ParamError),
    /// Shards that do not fit together.
    #[error("cannot merge: {0}")]
    Merge(String),
    /// A campaign manifest that does not check out.
    #[error("campaign.json: {0}")]
    Manifest(String),
    /// A shard that cannot be merged: which directory, which file, why.
    #[error("cannot merge shard {dir}: {file}: {reason}")]
    Shard {
        /// The shard directory (as given, controls escaped).
        dir: String,
        /// The file in it.
        file: String,
        /// Why.
        reason: String,
    },
    /// Writing an output file failed.
    #[error("writing {file}")]
    Io {
        /// The file.
        file: String,
        /// Why.
        source: std::io::Error,
    },
    /// The output directory.
    #[error(transparent)]
    Output(#[from] crate::output::OutputError),
    /// A figure could not be drawn.
    #[error("figure: {0}")]
    Plot(String),
    /// A linear analysis (margins) could not be made.
    #[error("margins: {0}")]
    Analysis(String),
}

impl From<crate::text::BadValue> for BatchError {
    fn from(e: crate::text::BadValue) -> Self {
        BatchError::Invalid { field: e.field, value: e.value, expected: e.expected }
    }
}

impl BatchError {
    /// Name the field of a bad setting as a front end calls it: the library names its
    /// fields (`samples`, `max_evaluations`, `vary`: the Python package's argument names);
    /// the CLI renames them to its flags (`--samples`) before it prints the error. `name`
    /// returns the front end's name of a field, or `None` to keep it.
    pub fn rename_field(&mut self, name: &dyn Fn(&str) -> Option<String>) {
        if let BatchError::Invalid { field, .. } = self
            && let Some(n) = name(field)
        {
            *field = n;
        }
    }
}

/// A bad setting: `field` is the library's name of it (a job's field, as the Python
/// package's argument), never a front end's flag.
pub(crate) fn invalid(field: &str, value: impl std::fmt::Display, expected: &str) -> BatchError {
    BatchError::Invalid { field: field.into(), value: value.to_string(), expected: expected.into() }
}

/// Runs per chunk by default: 4096 runs' results are held at a time.
pub const DEFAULT_CHUNK: usize = 4096;

/// How a batch is executed (never what it computes).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Exec {
    /// Worker threads (`None`: all cores).
    pub threads: Option<usize>,
    /// Runs per chunk (at least 1; default [`DEFAULT_CHUNK`]).
    pub chunk: usize,
}

impl Default for Exec {
    fn default() -> Self {
        Self { threads: None, chunk: DEFAULT_CHUNK }
    }
}

impl Exec {
    /// On `threads` threads (`None`: all cores), default chunks.
    pub fn threads(threads: Option<usize>) -> Self {
        Self { threads, ..Self::default() }
    }

    fn pool(&self) -> Result<rayon::ThreadPool, BatchError> {
        let mut builder = rayon::ThreadPoolBuilder::new();
        if let Some(n) = self.threads {
            builder = builder.num_threads(n);
        }
        builder.build().map_err(|e| invalid("threads", format!("{:?}", self.threads), &e.to_string()))
    }
}

/// Run `job(i)` for every `i` in `range`, in parallel within chunks of `exec.chunk` runs,
/// and hand each result to `sink(i, result)` in increasing `i`; `progress` is incremented
/// after each run. Stops at the first error (of a job, in index order, or of the sink).
///
/// ```
/// use std::sync::atomic::AtomicUsize;
/// use rpfc_sim::batch::{for_each_ordered, Exec};
/// let mut seen = Vec::new();
/// let exec = Exec { threads: Some(2), chunk: 3 };
/// for_each_ordered(&exec, [2, 10], &AtomicUsize::new(0), |i| Ok(i * i), |i, sq| {
///     seen.push((i, sq));
///     Ok(())
/// })
/// .unwrap();
/// assert_eq!(seen, (2..10).map(|i| (i, i * i)).collect::<Vec<_>>());
/// ```
pub fn for_each_ordered<T: Send>(
    exec: &Exec,
    range: [usize; 2],
    progress: &AtomicUsize,
    job: impl Fn(usize) -> Result<T, BatchError> + Sync,
    mut sink: impl FnMut(usize, T) -> Result<(), BatchError>,
) -> Result<(), BatchError> {
    let pool = exec.pool()?;
    let chunk = exec.chunk.max(1);
    let [mut start, end] = range;
    while start < end {
        let stop = end.min(start.saturating_add(chunk));
        let results: Vec<Result<T, BatchError>> = pool.install(|| {
            (start..stop)
                .into_par_iter()
                .map(|i| {
                    let r = job(i);
                    progress.fetch_add(1, Ordering::Relaxed);
                    r
                })
                .collect()
        });
        for (i, r) in (start..stop).zip(results) {
            sink(i, r?)?;
        }
        start = stop;
    }
    Ok(())
}
