//! `rpfc worst-case`: parse, call [`rpfc_sim::jobs::worst_case`], write. Exit 0, or 130
//! after writing the best point so far when stopped by Ctrl-C; 2 on an error.

use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::atomic::Ordering;

use anyhow::Result;
use rpfc_sim::batch::Exec;
use rpfc_sim::jobs::campaign::vary::Vary;
use rpfc_sim::jobs::worst_case::{self, Ended, Search};
use rpfc_sim::output::{self, OutputKind, StagedDir};
use rpfc_sim::requirements::Value;
use rpfc_sim::scenario::Scenario;

use crate::args::{Ctrl, ScenarioArg};

#[derive(clap::Args, Debug)]
pub(crate) struct WorstCaseArgs {
    /// A preset name or a scenario TOML file (its eight uncertainty and disturbance bounds
    /// are the box).
    #[arg(long, short, value_parser = ScenarioArg)]
    pub(crate) scenario: String,
    /// The controller.
    #[arg(long, short, value_enum)]
    pub(crate) controller: Ctrl,
    /// The metric: a margin (gm, gm_lower, gm_upper, pm, dm, disk_alpha, disk_gm, disk_pm,
    /// ms, mt) or a run metric (iae, offset, tv_u, ...: docs/requirements.md).
    #[arg(long)]
    pub(crate) metric: String,
    /// The break point of a margin (plant-input, alpha-sensor, q-sensor, delta-sensor).
    #[arg(long = "at")]
    pub(crate) at: Option<String>,
    /// The command level (deg): a margin's operating point (default 0), a run's step
    /// (default: the scenario's reference); or LO:HI, the command level searched as a
    /// dimension of the box (key `alpha`).
    #[arg(long, allow_hyphen_values = true, value_name = "A|LO:HI")]
    pub(crate) alpha: Option<String>,
    /// Another key of the box, KEY=LO:HI (repeatable; one of the eight paper parameters
    /// replaces its range).
    #[arg(long, value_name = "KEY=LO:HI", value_parser = |s: &str| s.parse::<Vary>())]
    pub(crate) vary: Vec<Vary>,
    /// Seed of the random starts.
    #[arg(long, default_value_t = 1)]
    pub(crate) seed: u64,
    /// Random starts beside the worst corner.
    #[arg(long, default_value_t = 3)]
    pub(crate) starts: usize,
    /// The most evaluations in all (corners, searches and the line).
    #[arg(long, default_value_t = 800)]
    pub(crate) evaluations: usize,
    /// The most time (s) for the search (then the best point so far is kept).
    #[arg(long, allow_hyphen_values = true)]
    pub(crate) time: Option<f64>,
    /// Points on the line through the worst point (the figure).
    #[arg(long, default_value_t = 41)]
    pub(crate) line_points: usize,
    /// Worker threads (default: all cores). The output does not depend on it.
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..=1024))]
    pub(crate) threads: Option<u64>,
    /// Output directory.
    #[arg(long, short)]
    pub(crate) out: PathBuf,
    /// Replace an earlier rpfc output in --out (never a directory rpfc did not write).
    #[arg(long)]
    pub(crate) force: bool,
}

pub(crate) fn cmd_worst_case(args: WorstCaseArgs) -> Result<ExitCode> {
    let scenario = Scenario::load(&args.scenario)?;
    let metric = rpfc_sim::requirements::file::metric(&args.metric, args.at.as_deref(), &|k| format!("--{k}"))?;
    let (alpha, alpha_range) = args.alpha.as_deref().map(worst_case::parse_alpha).transpose()?.unwrap_or_default();
    let search = Search {
        scenario,
        controller: args.controller.0,
        metric,
        alpha,
        alpha_range,
        vary: args.vary,
        seed: args.seed,
        starts: args.starts,
        max_evaluations: args.evaluations,
        max_time: args.time,
        line_points: args.line_points,
    };
    search.validate()?;
    search.dims()?;
    let staged = StagedDir::new(&args.out, OutputKind::WorstCase, args.force)?;
    let start = std::time::Instant::now();
    crate::SOFT_STOP.store(true, Ordering::SeqCst);
    let progress = std::sync::atomic::AtomicUsize::new(0);
    let exec = Exec::threads(args.threads.map(|t| t as usize));
    let found = worst_case::search(&search, &exec, &progress, &crate::STOP);
    crate::SOFT_STOP.store(false, Ordering::SeqCst);
    let found = found?;
    let files = worst_case::write_into(&found, &staged)?;
    crate::commit(staged)?;
    let unit = search.metric.unit().name();
    let show = |v: &Value| match v {
        Value::Number(x) => format!("{x} {unit}"),
        Value::Unbounded => "unbounded".into(),
        Value::Unavailable(w) => format!("cannot be evaluated ({w})"),
    };
    outln!(
        "worst {}: {} (worst corner: {}); {} evaluations in {:.2} s",
        search.metric.name(),
        show(&found.history[found.worst].value),
        show(&found.history[found.worst_corner].value),
        found.history.len(),
        start.elapsed().as_secs_f64()
    );
    outln!("wrote {}/: {}", output::shown(&args.out), files.join(", "));
    match found.ended {
        Ended::Stopped => {
            eprintln!("stopped: the best point so far was written");
            Ok(ExitCode::from(130))
        }
        Ended::Time => {
            eprintln!("the time limit ended the search: the best point so far was written");
            Ok(ExitCode::SUCCESS)
        }
        Ended::Budget => Ok(ExitCode::SUCCESS),
    }
}
