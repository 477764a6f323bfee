//! `rpfc verify`: parse, call [`rpfc_sim::jobs::verify`], write, map the verdict to the
//! exit code (0 every cell passes, 1 a cell fails, 2 an error).

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, Result};
use rpfc_sim::batch::Exec;
use rpfc_sim::jobs::verify;
use rpfc_sim::output::{self, OutputKind, StagedDir};
use rpfc_sim::scenario::Scenario;

use crate::args::{Ctrl, ScenarioArg};

#[derive(clap::Args, Debug)]
pub(crate) struct VerifyArgs {
    /// The requirements file (TOML; see docs/requirements.md).
    pub(crate) requirements: PathBuf,
    /// A preset name or a scenario TOML file (its plant, its uncertainty box, its hardware).
    #[arg(long, short, value_parser = ScenarioArg)]
    pub(crate) scenario: String,
    /// The controller.
    #[arg(long, short, value_enum)]
    pub(crate) controller: Ctrl,
    /// Output directory.
    #[arg(long, short)]
    pub(crate) out: PathBuf,
    /// Worker threads (default: all cores). The output does not depend on it.
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..=1024))]
    pub(crate) threads: Option<u64>,
    /// Replace an earlier rpfc output in --out (never a directory rpfc did not write).
    #[arg(long)]
    pub(crate) force: bool,
}

pub(crate) fn cmd_verify(args: VerifyArgs) -> Result<ExitCode> {
    let shown = output::shown(&args.requirements);
    // a regular file of at most 1 MiB, opened without blocking (a FIFO is refused, not waited on)
    let text = rpfc_sim::de::read_text(&args.requirements, 1 << 20)
        .map_err(|e| anyhow::anyhow!("requirements file {shown}: {e}"))?;
    let reqs = rpfc_sim::requirements::parse(&text).with_context(|| format!("requirements file {shown}"))?;
    let scenario = Scenario::load(&args.scenario)?;
    let kind = args.controller.0;
    // every condition checked before anything is written
    let n = verify::plan_size(&reqs, &scenario).with_context(|| format!("requirements file {shown}"))?;
    let staged = StagedDir::new(&args.out, OutputKind::Verify, args.force)?;
    let start = std::time::Instant::now();
    let progress = std::sync::atomic::AtomicUsize::new(0);
    let exec = Exec::threads(args.threads.map(|t| t as usize));
    let v = verify::verify(&reqs, &scenario, kind, &exec, &progress)?;
    let files = verify::write_into(&v, &text, &staged)?;
    crate::commit(staged)?;
    for (ri, r) in v.requirements.iter().enumerate() {
        let rows: Vec<_> = v.rows.iter().filter(|row| row.requirement == ri).collect();
        let fails = rows.iter().filter(|row| !row.cell.pass).count();
        outln!(
            "{} {} ({} {}): {} of {} cells pass",
            if fails == 0 { "PASS" } else { "FAIL" },
            r.name,
            r.metric.name(),
            r.bound.text(),
            rows.len() - fails,
            rows.len()
        );
    }
    let cases = files.iter().filter(|f| f.starts_with("cases/")).count();
    let named: Vec<&str> = files.iter().filter(|f| !f.starts_with("cases/")).map(String::as_str).collect();
    outln!(
        "{} evaluations ({} cases) in {:.2} s; wrote {}/: {}{}",
        n,
        v.cases.len(),
        start.elapsed().as_secs_f64(),
        output::shown(&args.out),
        named.join(", "),
        if cases > 0 { format!(", cases/ ({cases} scenario files of failing cells)") } else { String::new() }
    );
    if v.pass() {
        Ok(ExitCode::SUCCESS)
    } else {
        eprintln!("a requirement failed");
        Ok(ExitCode::from(1))
    }
}
