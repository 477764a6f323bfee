//! Verified merge of shard directories into the directory one machine would have written.
//!
//! Each shard is checked before anything of it is used: its `campaign.json` strictly
//! ([`Manifest::check`]: plain scenario name, valid scenario TOML, consistent range,
//! this rpfc version), the SHA-256 of each of its files against the manifest, its
//! `runs.csv` row by row (strict numbers; the run indices exactly the shard's range in
//! order; each run's controllers exactly the manifest's, in order; each run's sampled
//! parameters bit for bit those that the seed, mode and bounds give; `diverged`
//! consistent with `diverged_at`), and its `summary.json` and `summary.md` against the
//! statistics recomputed from its `runs.csv`. The shards must have identical settings
//! and tile the runs. Any mismatch is an error naming the shard directory and the file.

use std::path::{Path, PathBuf};

use super::dir::DirWriter;
use super::manifest::{Manifest, DIGESTED};
use super::records::RunRecord;
use super::records::RunsReader;
use super::sampling::sample_varied;
use super::stats::{summary_json, summary_markdown, Stats, Summary};
use crate::batch::shards::{open_checked, read_limited, tile, verify_digests, Part};
use crate::batch::BatchError;
use crate::controllers::ControllerKind;
use crate::digest::Hashing;
use crate::output::{shown, StagedDir};

/// The largest `campaign.json` read (its scenario TOML is at most 16 MiB).
const MAX_MANIFEST: u64 = 64 << 20;
/// The largest `summary.json` / `summary.md` read.
const MAX_SUMMARY: u64 = 16 << 20;
/// The largest figure accepted.
const MAX_FIGURE: u64 = 256 << 20;
/// The longest `runs.csv` row accepted (22 numbers of at most ~330 characters each, as
/// `Display` writes the extremes of `f64`).
const MAX_ROW: u64 = 8 << 10;

/// The most bytes `file` of a shard with manifest `m` may hold.
fn limit(m: &Manifest, file: &str) -> u64 {
    match file {
        "runs.csv" => ((m.runs[1] - m.runs[0]) as u64 * m.controllers.len() as u64 + 1).saturating_mul(MAX_ROW),
        "summary.json" | "summary.md" => MAX_SUMMARY,
        _ => MAX_FIGURE,
    }
}

/// One shard directory, its manifest checked and its files' digests verified.
#[derive(Debug)]
struct Shard {
    dir: PathBuf,
    shown: String,
    manifest: Manifest,
    controllers: Vec<ControllerKind>,
}

impl Part for Shard {
    type Settings = Manifest;
    fn shown(&self) -> &str {
        &self.shown
    }
    fn range(&self) -> [usize; 2] {
        self.manifest.runs
    }
    fn settings(&self) -> Manifest {
        self.manifest.settings()
    }
    fn total(settings: &Manifest) -> usize {
        settings.total()
    }
    fn difference(&self, reference: &Manifest) -> String {
        format!("another {}", first_difference(&self.manifest, reference))
    }
}

/// Shard directories ready to merge: every manifest checked, every digest verified, the
/// settings equal, the run ranges tiling the campaign.
#[derive(Debug)]
pub struct Shards {
    parts: Vec<Shard>,
    whole: Manifest,
    controllers: Vec<ControllerKind>,
}

impl Shard {
    fn err(&self, file: &str, reason: impl Into<String>) -> BatchError {
        BatchError::Shard { dir: self.shown.clone(), file: file.to_string(), reason: reason.into() }
    }

    fn open(dir: &Path) -> Result<Self, BatchError> {
        let shown = shown(dir);
        let err = |file: &str, reason: String| BatchError::Shard { dir: shown.clone(), file: file.into(), reason };
        let bytes = read_limited(&dir.join("campaign.json"), MAX_MANIFEST).map_err(|e| err("campaign.json", e))?;
        let text = std::str::from_utf8(&bytes).map_err(|_| err("campaign.json", "not UTF-8".into()))?;
        let manifest = Manifest::from_json(text).map_err(|e| err("campaign.json", e))?;
        let (_, controllers) = manifest.check().map_err(|e| err("campaign.json", e))?;
        verify_digests(dir, &shown, "campaign.json", &manifest.digests, &DIGESTED, |name| limit(&manifest, name))?;
        Ok(Self { dir: dir.to_path_buf(), shown, manifest, controllers })
    }

    /// Verify `runs.csv` row by row, streaming each row into `out`; then check the shard's
    /// summaries against its rows.
    fn verify_into(&self, out: &mut DirWriter, refly: Option<&Refly>) -> Result<(), BatchError> {
        let m = &self.manifest;
        let bad = |reason: String| self.err("runs.csv", reason);
        let file = open_checked(&self.dir.join("runs.csv"), limit(m, "runs.csv")).map_err(bad)?;
        let plan = super::vary::VaryPlan::new(&m.vary);
        let mut rows = RunsReader::with_columns(Hashing::new(file), &plan.columns());
        let mut stats = Stats::new(&self.controllers);
        let [first, end] = m.runs;
        for i in first..end {
            let (params, varied, signs) = sample_varied(m.seed, m.mode, &m.bounds, &plan, i);
            // the shard's first run is flown again from campaign.json's settings: an edited
            // scenario, seed or setting, or a forged metric of that run, shows
            let flown = match (i == first, refly) {
                (true, Some(f)) => Some(
                    f(m, i).map_err(|e| self.err("campaign.json", format!("run {i} cannot be flown again: {e}")))?,
                ),
                _ => None,
            };
            for &kind in &self.controllers {
                let Some(r) = rows.next_record().map_err(bad)? else {
                    return Err(bad(format!("ends before run {i} of {kind}: rows are missing")));
                };
                let line = rows.line();
                if r.run != i || r.controller != kind {
                    return Err(bad(format!(
                        "line {line}: run {} of {}, expected run {i} of {kind} (rows reordered, duplicated, missing or relabelled)",
                        r.run, r.controller
                    )));
                }
                if r.signs != signs {
                    return Err(bad(format!("line {line}: signs {:?}, but run {i} is {signs:?}", r.signs)));
                }
                for (k, (got, want)) in r.varied.iter().zip(&varied).enumerate() {
                    if got.to_bits() != want.to_bits() {
                        return Err(bad(format!(
                            "line {line}: {} = {got}, but seed {} samples {want} for run {i}",
                            plan.extra[k].key, m.seed
                        )));
                    }
                }
                for (j, (got, want)) in r.params.iter().zip(&params).enumerate() {
                    if got.to_bits() != want.to_bits() {
                        return Err(bad(format!(
                            "line {line}: {} = {got}, but seed {} samples {want} for run {i}",
                            super::sampling::PARAMS[j],
                            m.seed
                        )));
                    }
                }
                if let Some(again) = flown.as_ref().and_then(|rows| rows.iter().find(|a| a.controller == kind))
                    && !same_bits(again, &r)
                {
                    return Err(bad(format!(
                            "line {line}: run {i} of {kind} flown again from campaign.json gives other numbers (IAE {} vs {}): the rows or the settings were changed",
                            again.iae, r.iae
                        )));
                }
                stats.push(&r);
                out.push(&r)?;
            }
        }
        if rows.next_record().map_err(bad)?.is_some() {
            return Err(bad(format!("line {}: a row beyond the shard's runs {first}..{end}", rows.line())));
        }
        // the bytes checked are the bytes whose digest was verified
        if Some(&rows.into_inner().finish().1) != m.digests.get("runs.csv") {
            return Err(bad("changed while it was being merged".into()));
        }
        let (summary, _) = stats.finish(m).map_err(super::values::spill_err)?;
        for (name, expected) in [("summary.json", summary_json(&summary)), ("summary.md", summary_markdown(&summary))] {
            let bytes = read_limited(&self.dir.join(name), MAX_SUMMARY).map_err(|e| self.err(name, e))?;
            if bytes != expected.as_bytes() {
                return Err(self.err(name, "does not hold the statistics of the shard's runs.csv"));
            }
        }
        Ok(())
    }
}

/// Check that the ranges `[a, b)` of the shards (sorted, each with its directory as
/// shown) tile `[0, total)`: no gap, no overlap. `file` names the manifest, `what` the
/// unit (`runs`, `points`) in the messages.
/// Flies run `i` of a manifest's campaign again (the campaign front end provides it).
pub type Refly = dyn Fn(&Manifest, usize) -> Result<Vec<RunRecord>, BatchError> + Sync;

/// Two rows with the same numbers, bit for bit.
fn same_bits(a: &RunRecord, b: &RunRecord) -> bool {
    let f = |x: f64, y: f64| x.to_bits() == y.to_bits();
    let o = |x: Option<f64>, y: Option<f64>| match (x, y) {
        (Some(x), Some(y)) => f(x, y),
        (None, None) => true,
        _ => false,
    };
    f(a.iae, b.iae)
        && f(a.ise, b.ise)
        && f(a.rms_error, b.rms_error)
        && f(a.max_abs_error, b.max_abs_error)
        && o(a.max_abs_offset, b.max_abs_offset)
        && f(a.max_abs_u, b.max_abs_u)
        && f(a.u_total_variation, b.u_total_variation)
        && f(a.u_at_limit_fraction, b.u_at_limit_fraction)
        && o(a.recovery_time, b.recovery_time)
        && a.diverged == b.diverged
        && o(a.diverged_at, b.diverged_at)
}

/// The first setting in which two manifests differ.
fn first_difference(a: &Manifest, b: &Manifest) -> &'static str {
    if a.scenario != b.scenario {
        "scenario"
    } else if a.scenario_toml != b.scenario_toml {
        "scenario_toml"
    } else if a.seed != b.seed {
        "seed"
    } else if a.mode != b.mode {
        "mode"
    } else if a.controllers != b.controllers {
        "controllers"
    } else if a.equal_noise != b.equal_noise {
        "equal_noise"
    } else if a.rpfc_version != b.rpfc_version {
        "rpfc_version"
    } else {
        "bounds"
    }
}

impl Shards {
    /// Open and check the shard directories (nothing is written).
    pub fn open(dirs: &[PathBuf]) -> Result<Self, BatchError> {
        if dirs.is_empty() {
            return Err(BatchError::Merge("no shard directories given".into()));
        }
        let parts = dirs.iter().map(|d| Shard::open(d)).collect::<Result<Vec<_>, _>>()?;
        let (parts, reference) = tile(parts, "campaign.json", "runs")?;
        let total = reference.total();
        let whole = Manifest { runs: [0, total], shard: None, ..reference };
        let controllers = parts[0].controllers.clone();
        Ok(Self { parts, whole, controllers })
    }

    /// The merged campaign's manifest (digests empty until written).
    pub fn manifest(&self) -> &Manifest {
        &self.whole
    }

    /// Verify every shard's rows while writing the merged directory into `staged`; returns
    /// the merged summary. On an error, the staged directory must not be committed.
    pub fn merge_into(&self, staged: &StagedDir) -> Result<Summary, BatchError> {
        self.merge_into_drawn(staged, crate::plot::ecdf::XScale::Auto)
    }

    /// [`Shards::merge_into`] with the figure's x scale chosen.
    pub fn merge_into_drawn(
        &self,
        staged: &StagedDir,
        x_scale: crate::plot::ecdf::XScale,
    ) -> Result<Summary, BatchError> {
        self.merge_checked(staged, x_scale, None)
    }

    /// [`Shards::merge_into_drawn`] that also flies the first run of every shard again
    /// with `refly` and requires its rows bit for bit (`rpfc campaign merge` does).
    pub fn merge_checked(
        &self,
        staged: &StagedDir,
        x_scale: crate::plot::ecdf::XScale,
        refly: Option<&Refly>,
    ) -> Result<Summary, BatchError> {
        let mut out = DirWriter::new(staged, self.whole.clone(), &self.controllers)?.x_scale(x_scale);
        for p in &self.parts {
            p.verify_into(&mut out, refly)?;
        }
        out.finish()
    }
}
