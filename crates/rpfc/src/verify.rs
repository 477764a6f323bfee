//! `rpfc verify`: parse, call [`rpfc_sim::jobs::verify`], write, map the verdict to the
//! exit code (0 every cell passes, 1 a cell fails, 2 an error).

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, Result};
use rpfc_sim::batch::slurm::{JobArg, Submission};
use rpfc_sim::batch::Exec;
use rpfc_sim::jobs::verify;
use rpfc_sim::output::{self, OutputKind, StagedDir};
use rpfc_sim::scenario::Scenario;

use crate::args::{Ctrl, MergeArgs, ScenarioArg};

#[derive(clap::Args, Debug)]
#[command(args_conflicts_with_subcommands = true, subcommand_negates_reqs = true)]
pub(crate) struct VerifyArgs {
    #[command(subcommand)]
    pub(crate) action: Option<VerifyAction>,
    /// The requirements file (TOML; see docs/requirements.md).
    #[arg(required = true)]
    pub(crate) requirements: Option<PathBuf>,
    /// A preset name or a scenario TOML file (its plant, its uncertainty box, its hardware).
    #[arg(long, short, required = true, value_parser = ScenarioArg)]
    pub(crate) scenario: Option<String>,
    /// The controller.
    #[arg(long, short, required = true, value_enum)]
    pub(crate) controller: Option<Ctrl>,
    /// Output directory.
    #[arg(long, short, required = true)]
    pub(crate) out: Option<PathBuf>,
    /// Worker threads (default: all cores). The output does not depend on it.
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..=1024))]
    pub(crate) threads: Option<u64>,
    /// Replace an earlier rpfc output in --out (never a directory rpfc did not write).
    #[arg(long)]
    pub(crate) force: bool,
    /// Evaluate only shard K of N (0-based), e.g. 1/3: a contiguous block of the
    /// evaluations, written as shard.json; `rpfc verify merge` joins the shards into the
    /// files one machine would have written.
    #[arg(long, value_parser = crate::args::parse_shard)]
    pub(crate) shard: Option<(usize, usize)>,
    /// Do not run: write DIR/slurm/submit.sh, which submits N shards as a Slurm job array
    /// and a merge job into DIR (`bash DIR/slurm/submit.sh`).
    #[arg(long, value_name = "N", conflicts_with = "shard", value_parser = clap::value_parser!(u64).range(1..=100000))]
    pub(crate) slurm: Option<u64>,
}

#[derive(clap::Subcommand, Debug)]
pub(crate) enum VerifyAction {
    /// Merge `rpfc verify --shard` directories into the files one machine would have written.
    Merge(MergeArgs),
}

pub(crate) fn cmd_verify(args: VerifyArgs) -> Result<ExitCode> {
    if let Some(VerifyAction::Merge(m)) = &args.action {
        return cmd_merge(m);
    }
    let (Some(path), Some(spec), Some(ctrl), Some(out)) =
        (&args.requirements, &args.scenario, args.controller, &args.out)
    else {
        anyhow::bail!("expected a requirements file, --scenario, --controller and --out");
    };
    let shown = output::shown(path);
    // a regular file of at most 1 MiB, opened without blocking (a FIFO is refused, not waited on)
    let text = rpfc_sim::de::read_text(path, 1 << 20).map_err(|e| anyhow::anyhow!("requirements file {shown}: {e}"))?;
    let reqs = rpfc_sim::requirements::file::parse(&text).with_context(|| format!("requirements file {shown}"))?;
    let scenario = Scenario::load(spec)?;
    let kind = ctrl.0;
    // every condition checked before anything is written
    let n = verify::plan_size(&reqs, &scenario).with_context(|| format!("requirements file {shown}"))?;
    if let Some(shards) = args.slurm {
        let mut shard_args = vec![JobArg::File { field: "requirements", dir: "requirements", path: path.clone() }];
        shard_args.extend(crate::envelope::scenario_args(spec));
        shard_args.extend(["--controller".to_string(), kind.name().to_string()].map(JobArg::Text));
        if let Some(t) = args.threads {
            shard_args.extend(["--threads".to_string(), t.to_string()].map(JobArg::Text));
        }
        let jobs = Submission {
            command: "verify",
            kind: OutputKind::Verify,
            shard_args,
            merge_args: vec![],
            shard_files: verify::SHARD_FILES.map(String::from).to_vec(),
            merged_files: verify::FILES.map(String::from).to_vec(),
            merged_dirs: vec![verify::CASES_DIR.to_string()],
            units: n,
        };
        return crate::envelope::prepare_slurm(out, args.force, &jobs, shards as usize);
    }
    let staged = StagedDir::new(out, OutputKind::Verify, args.force)?;
    let start = std::time::Instant::now();
    let progress = std::sync::atomic::AtomicUsize::new(0);
    let exec = Exec::threads(args.threads.map(|t| t as usize));
    if let Some((k, of)) = args.shard {
        let files = verify::shard(&reqs, &text, &scenario, kind, [k, of], &exec, &progress)?;
        for (name, bytes) in &files {
            staged.write(name, bytes)?;
        }
        crate::commit(staged)?;
        let [a, b] = rpfc_sim::batch::plan::shard_range(n, k, of);
        outln!(
            "shard {k}/{of}: evaluations {a}..{b} of {n} in {:.2} s; wrote {}/: {} (merge with `rpfc verify merge`)",
            start.elapsed().as_secs_f64(),
            output::shown(out),
            verify::SHARD_FILES.join(", ")
        );
        return Ok(ExitCode::SUCCESS);
    }
    let v = verify::verify(&reqs, &scenario, kind, &exec, &progress)?;
    let files = verify::write_into(&v, &text, &staged)?;
    crate::commit(staged)?;
    report(&v, &files, n, start, out)
}

/// `rpfc verify merge`: every shard read and checked before anything is written; the
/// merge job of `--slurm` (`--slurm-merge`) adds the files to the output its submission
/// prepared (the declared names, and `cases/`).
fn cmd_merge(m: &MergeArgs) -> Result<ExitCode> {
    let MergeArgs { dirs, out, force, slurm_merge } = m;
    if !slurm_merge {
        rpfc_sim::batch::check_merge_target(dirs, out, OutputKind::Verify, *force)?;
    }
    let start = std::time::Instant::now();
    let shards = dirs.iter().map(|d| verify::ShardFiles::read(d)).collect::<Result<Vec<_>, _>>()?;
    let (v, text) = verify::merge(&shards)?;
    let files = if *slurm_merge {
        let staged = StagedDir::adding_to(out, OutputKind::Verify, Some("verify"))?;
        let files = verify::write_into(&v, &text, &staged)?;
        staged.commit_adding("requirements.json")?;
        crate::committed();
        files
    } else {
        let staged = StagedDir::new(out, OutputKind::Verify, *force)?;
        let files = verify::write_into(&v, &text, &staged)?;
        crate::commit(staged)?;
        files
    };
    outln!("merged {} shards", dirs.len());
    report(&v, &files, v.evaluations, start, out)
}

/// The verdict per requirement and the files written; the exit code.
fn report(
    v: &verify::Verification,
    files: &[String],
    n: usize,
    start: std::time::Instant,
    out: &std::path::Path,
) -> Result<ExitCode> {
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
        output::shown(out),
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
