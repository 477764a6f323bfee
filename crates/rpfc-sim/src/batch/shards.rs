//! What every sharded job (campaign, envelope, verification) shares: the `K/N` check of
//! a shard, the bounded reading and digest checks of a shard's files, and the check that
//! the shards given to a merge belong to one job ([`Part`]: the same settings) and tile
//! its items (runs, grid points) exactly once.

use std::fs::File;
use std::io::Read;
use std::path::Path;

use super::{invalid, BatchError};
use crate::digest::Hashing;

/// Check shard `K/N` of a job of `total` items (`items`: what they are called, for the
/// error): `0 <= K < N <= total`.
pub(crate) fn check_spec(shard: Option<(usize, usize)>, total: usize, items: &str) -> Result<(), BatchError> {
    if let Some((k, n)) = shard {
        if n == 0 || k >= n {
            return Err(invalid("shard", format!("{k}/{n}"), "K/N with 0 <= K < N"));
        }
        if n > total {
            return Err(invalid("shard", format!("{k}/{n}"), &format!("at most as many shards as {items}")));
        }
    }
    Ok(())
}

/// One shard of a job, opened and checked on its own, as a merge sees it.
pub(crate) trait Part {
    /// The settings every shard of one job shares.
    type Settings: PartialEq;
    /// The shard directory, as errors show it.
    fn shown(&self) -> &str;
    /// Its items `[first, end)`.
    fn range(&self) -> [usize; 2];
    /// Its settings.
    fn settings(&self) -> Self::Settings;
    /// The job's number of items.
    fn total(settings: &Self::Settings) -> usize;
    /// How its settings differ from `reference`, for the error (`other settings`,
    /// `another seed`).
    fn difference(&self, reference: &Self::Settings) -> String;
}

/// The shards of one job in the order of their items, with the settings they share:
/// every shard's settings those of the first, the ranges tiling `[0, total)` exactly once.
/// `file` is the manifest errors name, `items` what the items are called.
pub(crate) fn tile<P: Part>(mut parts: Vec<P>, file: &str, items: &str) -> Result<(Vec<P>, P::Settings), BatchError> {
    let Some(first) = parts.first() else {
        return Err(BatchError::Merge("no shard directories given".into()));
    };
    let reference = first.settings();
    for p in &parts[1..] {
        if p.settings() != reference {
            let reason = format!("run with {} than shard {}", p.difference(&reference), parts[0].shown());
            return Err(BatchError::Shard { dir: p.shown().to_string(), file: file.into(), reason });
        }
    }
    parts.sort_by_key(|p| p.range());
    let ranges: Vec<([usize; 2], &str)> = parts.iter().map(|p| (p.range(), p.shown())).collect();
    check_tiling(&ranges, P::total(&reference), file, items)?;
    Ok((parts, reference))
}

/// A regular file of at most `limit` bytes, opened for reading (at most `limit + 1`
/// bytes are ever read from it: a file that grows changes its digest).
pub(crate) fn open_checked(path: &Path, limit: u64) -> Result<std::io::Take<File>, String> {
    // without blocking (a FIFO is refused at once), checked on the descriptor
    crate::de::open_regular(path, limit).map(|(f, _)| f).map_err(|e| e.to_string())
}

pub(crate) fn digest_of(path: &Path, limit: u64) -> Result<String, String> {
    let mut h = Hashing::new(open_checked(path, limit)?);
    std::io::copy(&mut h, &mut std::io::sink()).map_err(|e| format!("cannot read: {e}"))?;
    Ok(h.finish().1)
}

/// Check the SHA-256 of each of `files` in the shard directory `dir` against `digests`
/// (from its manifest `manifest_file`), reading at most `limit(file)` bytes of each.
pub(crate) fn verify_digests(
    dir: &Path,
    shown: &str,
    manifest_file: &str,
    digests: &std::collections::BTreeMap<String, String>,
    files: &[&str],
    limit: impl Fn(&str) -> u64,
) -> Result<(), BatchError> {
    let err = |file: &str, reason: String| BatchError::Shard { dir: shown.to_string(), file: file.into(), reason };
    for name in files {
        let actual = digest_of(&dir.join(name), limit(name)).map_err(|e| err(name, e))?;
        if digests.get(*name) != Some(&actual) {
            return Err(err(
                name,
                format!(
                    "its SHA-256 differs from the digest in {manifest_file} (changed since the {} wrote it)",
                    manifest_file.trim_end_matches(".json")
                ),
            ));
        }
    }
    Ok(())
}

pub(crate) fn read_limited(path: &Path, limit: u64) -> Result<Vec<u8>, String> {
    let mut bytes = Vec::new();
    open_checked(path, limit)?.read_to_end(&mut bytes).map_err(|e| format!("cannot read: {e}"))?;
    if bytes.len() as u64 > limit {
        return Err(format!("larger than {} MiB", limit >> 20));
    }
    Ok(bytes)
}

fn check_tiling(ranges: &[([usize; 2], &str)], total: usize, file: &str, what: &str) -> Result<(), BatchError> {
    let err = |dir: &str, reason: String| BatchError::Shard { dir: dir.to_string(), file: file.into(), reason };
    let mut next = 0;
    for (j, &([a, b], shown)) in ranges.iter().enumerate() {
        if a < next {
            return Err(err(
                shown,
                format!("{what} {a}..{} are in more than one shard (also in {})", next.min(b), ranges[j - 1].1),
            ));
        }
        if a > next {
            return Err(err(shown, format!("{what} {next}..{a} are missing (no shard before this one has them)")));
        }
        next = b;
    }
    if next != total {
        let last = ranges.last().map(|r| r.1).unwrap_or_default();
        return Err(err(last, format!("{what} {next}..{total} are missing (no shard after this one)")));
    }
    Ok(())
}

/// Check the output directory `out` of a merge before anything is read: it may be written
/// (as [`crate::output::check_target`] for `kind`), and it is not, does not hold and is
/// not inside one of the shard directories `dirs` (a merge into a shard would replace
/// what it reads). Every front end's merge calls this.
///
/// # Errors
/// [`BatchError::Output`] for an output that may not be written; [`BatchError::Invalid`]
/// (field `out`) for an output that is, holds or is inside a shard.
pub fn check_merge_target(
    dirs: &[std::path::PathBuf],
    out: &Path,
    kind: crate::output::OutputKind,
    force: bool,
) -> Result<crate::output::Target, BatchError> {
    use crate::output;
    let target = output::check_target(out, kind, force)?;
    for d in dirs {
        if let Ok(shard) = std::fs::canonicalize(d)
            && (shard.starts_with(target.path()) || target.path().starts_with(&shard))
        {
            return Err(BatchError::Invalid {
                    field: "out".into(),
                    value: output::shown(out),
                    expected: format!(
                        "a directory that is not, does not hold and is not inside the shard directory {}; merge into a new directory",
                        output::shown(d)
                    ),
                });
        }
    }
    Ok(target)
}
