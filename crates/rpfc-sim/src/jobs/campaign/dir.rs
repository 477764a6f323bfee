//! A campaign directory being written: `runs.csv` streamed row by row into a
//! [`StagedDir`] (hashed as it goes), the statistics accumulated beside it, then
//! `summary.json`, `summary.md`, `figure.svg`, `figure.png` and last `campaign.json`
//! with the SHA-256 of each of the others.

use super::manifest::{Manifest, DIGESTED};
use super::records::{RunRecord, RunsWriter};
use super::stats::{figure_title, summary_json, summary_markdown, Stats, Summary};
use crate::batch::BatchError;
use crate::controllers::ControllerKind;
use crate::digest::{sha256_hex, Hashing};
use crate::output::{StagedDir, StagedFile};
use crate::plot::ecdf as plot;

/// Writes one campaign directory (a whole campaign, a shard, or a merge).
pub struct DirWriter<'a> {
    staged: &'a StagedDir,
    manifest: Manifest,
    runs: RunsWriter<Hashing<StagedFile<'a>>>,
    stats: Stats,
    rows: usize,
    x_scale: plot::XScale,
}

fn io(file: &str) -> impl FnOnce(std::io::Error) -> BatchError + '_ {
    move |source| BatchError::Io { file: file.to_string(), source }
}

impl<'a> DirWriter<'a> {
    /// Start writing the directory of `manifest` (its digests are filled in at the end).
    pub fn new(staged: &'a StagedDir, manifest: Manifest, controllers: &[ControllerKind]) -> Result<Self, BatchError> {
        let file = staged.create("runs.csv")?;
        let columns = super::vary::VaryPlan::new(&manifest.vary).columns();
        let runs = RunsWriter::with_columns(Hashing::new(file), &columns).map_err(|e| io("runs.csv")(e.into()))?;
        Ok(Self { staged, manifest, runs, stats: Stats::new(controllers), rows: 0, x_scale: plot::XScale::Auto })
    }

    /// The x scale of the figure's ECDFs (default [`plot::XScale::Auto`]).
    pub fn x_scale(mut self, scale: plot::XScale) -> Self {
        self.x_scale = scale;
        self
    }

    /// Append one row (rows in run order, each run's controllers in the manifest's order).
    pub fn push(&mut self, r: &RunRecord) -> Result<(), BatchError> {
        self.runs.write(r).map_err(|e| io("runs.csv")(e.into()))?;
        self.stats.push(r);
        self.rows += 1;
        Ok(())
    }

    /// Rows written so far.
    pub fn rows(&self) -> usize {
        self.rows
    }

    /// Write the other files and `campaign.json`; returns the summary. The staged
    /// directory is then ready to commit.
    pub fn finish(self) -> Result<Summary, BatchError> {
        let Self { staged, mut manifest, runs, stats, x_scale, .. } = self;
        let (file, digest) = runs.finish().map_err(io("runs.csv"))?.finish();
        file.finish().map_err(io("runs.csv"))?;
        manifest.digests.clear();
        manifest.digests.insert(DIGESTED[0].into(), digest);
        let (summary, panels) = stats.finish(&manifest).map_err(super::values::spill_err)?;
        let title = figure_title(&manifest);
        let svg = plot::ecdf_svg_scaled(&title, &panels, x_scale).map_err(|e| BatchError::Plot(e.to_string()))?;
        let png = plot::ecdf_png_scaled(&title, &panels, x_scale).map_err(|e| BatchError::Plot(e.to_string()))?;
        drop(panels);
        let files: [(&str, Vec<u8>); 4] = [
            ("summary.json", summary_json(&summary).into_bytes()),
            ("summary.md", summary_markdown(&summary).into_bytes()),
            ("figure.svg", svg.into_bytes()),
            ("figure.png", png),
        ];
        for (name, bytes) in files {
            manifest.digests.insert(name.into(), sha256_hex(&bytes));
            staged.write(name, bytes)?;
        }
        staged.write("campaign.json", manifest.json())?;
        Ok(summary)
    }
}
