//! `rpfc margins` as one job: one operating point (one controller, one command level,
//! no corners: with its loop files and figures) or a sweep (`margins.csv` and its
//! figure), the requirements' verdict, and the files written all or nothing into an
//! output directory. The CLI and Python's `Margins.save` call it; they only parse and
//! print.

use std::path::Path;
use std::sync::atomic::AtomicUsize;

use super::{point, single_point_files, summary_md, sweep_files, PointOptions, Requirements};
use crate::analysis::breaks::BreakPoint;
use crate::analysis::{Analysis, AnalysisError, Margins};
use crate::controllers::ControllerKind;
use crate::output::{Committed, OutputError, OutputKind, StagedDir};
use crate::plot::PlotError;
use crate::scenario::Scenario;
use crate::text::BadValue;

/// What to compute.
#[derive(Debug, Clone)]
pub struct Job<'a> {
    /// The scenario.
    pub scenario: &'a Scenario,
    /// The controllers, in order.
    pub controllers: Vec<ControllerKind>,
    /// The command levels (deg).
    pub alphas: Vec<f64>,
    /// Every corner of the uncertainty box (a sweep).
    pub corners: bool,
    /// Where the loop is broken.
    pub at: BreakPoint,
    /// Fly the nonlinear checks (one point; at the plant input or one measurement).
    pub verify: bool,
    /// Worker threads of a sweep (`None`: all cores).
    pub threads: Option<usize>,
    /// The `require_*` thresholds.
    pub requirements: Requirements,
}

/// What was computed.
#[derive(Debug, Clone)]
pub struct Outcome {
    /// One point: its analysis (the sweep: `None`).
    pub point: Option<Analysis>,
    /// The margins of every case, in order.
    pub rows: Vec<Margins>,
    /// `summary.md`.
    pub summary: String,
    /// Every requirement holds.
    pub pass: bool,
}

impl Outcome {
    /// The outcome of one point already computed ([`point`]), with the thresholds `req`
    /// (Python's `Margins.save`).
    pub fn of_point(scenario: &str, a: Analysis, m: Margins, req: &Requirements) -> Self {
        let rows = vec![m];
        let (summary, pass) = summary_md(scenario, &rows, req);
        Self { point: Some(a), rows, summary, pass }
    }

    /// One point whose loop has no margins to fly (unstable, or no trim) while the
    /// nonlinear checks were asked for: not verified. (A stable loop without a finite
    /// margin, a measurement the controller does not read, has nothing to fly and
    /// nothing to disagree with.)
    pub fn unverified(&self) -> bool {
        self.point.is_some()
            && self.rows.iter().any(|m| {
                m.verification.as_ref().is_some_and(Vec::is_empty) && !(m.trim_feasible && m.stable == Some(true))
            })
    }

    /// The nonlinear loop agrees with the linear margins wherever it was flown.
    pub fn verified(&self) -> bool {
        self.rows.iter().flat_map(|m| m.verification.iter().flatten()).all(|v| v.stable == v.predicted_stable)
    }

    /// The files of the outcome, in the order written, `summary.md` last.
    ///
    /// # Errors
    /// A figure that cannot be drawn.
    pub fn files(&self) -> Result<Vec<(&'static str, Vec<u8>)>, PlotError> {
        let mut out = match (&self.point, self.rows.first()) {
            (Some(a), Some(m)) => single_point_files(a, m)?,
            _ => sweep_files(self.rows.first().map_or("", |m| m.scenario.as_str()), &self.rows)?,
        };
        out.push(("summary.md", self.summary.clone().into_bytes()));
        Ok(out)
    }

    /// Write [`Outcome::files`] into `dir`, all or nothing (`force`: replace an earlier
    /// rpfc output there).
    ///
    /// # Errors
    /// The output directory's refusals, a figure that cannot be drawn.
    pub fn write(&self, dir: &Path, force: bool) -> Result<(Committed, Vec<&'static str>), MarginsError> {
        let staged = StagedDir::new(dir, OutputKind::Margins, force)?;
        let mut names = vec![];
        for (name, bytes) in self.files()? {
            staged.write(name, bytes)?;
            names.push(name);
        }
        Ok((staged.commit()?, names))
    }
}

/// Why the margins job failed.
#[derive(Debug, thiserror::Error)]
pub enum MarginsError {
    /// A bad setting (its field named).
    #[error(transparent)]
    Invalid(#[from] BadValue),
    /// The analysis.
    #[error(transparent)]
    Analysis(#[from] AnalysisError),
    /// The output directory.
    #[error(transparent)]
    Output(#[from] OutputError),
    /// A figure.
    #[error(transparent)]
    Plot(#[from] PlotError),
}

/// Compute the job: one point when it has one controller, one command level and no
/// corners, else a sweep (`progress` counts its cases).
///
/// # Errors
/// `verify` on a sweep (field `verify`), and the analysis' errors.
pub fn run(job: &Job, progress: &AtomicUsize) -> Result<Outcome, MarginsError> {
    let single = job.controllers.len() == 1 && job.alphas.len() == 1 && !job.corners;
    if job.verify && !single {
        return Err(BadValue::new(
            "verify",
            "true",
            "one controller and one alpha value, without corners (the nonlinear checks fly one point)",
        )
        .into());
    }
    let (point, rows) = if let (true, Some(&kind), Some(&alpha)) = (single, job.controllers.first(), job.alphas.first())
    {
        let (a, m) = point(job.scenario, kind, alpha, PointOptions { at: job.at, verify: job.verify })?;
        (Some(a), vec![m])
    } else {
        let cases = crate::jobs::sweep::cases_at(&job.controllers, &job.alphas, job.corners, job.at);
        (None, crate::jobs::sweep::run(job.scenario, &cases, job.threads, progress)?)
    };
    let (summary, pass) = summary_md(&job.scenario.name, &rows, &job.requirements);
    Ok(Outcome { point, rows, summary, pass })
}
