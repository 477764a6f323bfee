//! `rpfc campaign` and `rpfc campaign merge`: parse, call [`rpfc_sim::jobs::campaign`],
//! print the summary, map the `--require` verdict to the exit code.

use std::process::ExitCode;

use anyhow::Result;
use rpfc_sim::batch::Exec;
use rpfc_sim::controllers::ControllerKind;
use rpfc_sim::jobs::campaign::merge::Shards;
use rpfc_sim::jobs::campaign::requirements::{check_controllers, check_requirements, Requirement};
use rpfc_sim::jobs::campaign::sampling::{Distribution, Mode, ModeChoice};
use rpfc_sim::jobs::campaign::stats::{summary_markdown, Summary};
use rpfc_sim::jobs::campaign::{self, Campaign};
use rpfc_sim::output::{OutputKind, StagedDir};

use crate::args::{CampaignArgs, DistributionArg, MergeArgs};
use crate::{commit, committed, envelope, kinds, load, progress};

fn report_requirements(summary: &Summary, reqs: &[Requirement]) -> ExitCode {
    let results = check_requirements(summary, reqs);
    for r in &results {
        let v = r.value.map(|v| format!("{v}")).unwrap_or_else(|| "not available".into());
        outln!("{} {} (value {v})", if r.pass { "PASS" } else { "FAIL" }, r.requirement.text);
    }
    if results.iter().all(|r| r.pass) {
        ExitCode::SUCCESS
    } else {
        eprintln!("a requirement failed");
        ExitCode::from(1)
    }
}

pub(crate) fn cmd_campaign(args: CampaignArgs) -> Result<ExitCode> {
    let spec =
        args.scenario.as_deref().ok_or_else(|| anyhow::anyhow!("--scenario is required (a preset or a TOML file)"))?;
    let out = args.out.as_ref().ok_or_else(|| anyhow::anyhow!("--out is required"))?;
    let scenario = load(spec, args.equal_noise)?;
    let distribution = match args.distribution {
        DistributionArg::Uniform => Distribution::Uniform,
        DistributionArg::Normal => Distribution::TruncatedNormal,
    };
    let mode = Mode::chosen(args.samples, args.corners, distribution).map_err(|e| match e {
        ModeChoice::Neither => anyhow::anyhow!(
            "--samples N or --corners is required: N Monte Carlo samples (e.g. --samples 1000) or the 257 corners and centre"
        ),
        ModeChoice::Both => anyhow::anyhow!("--samples {}: not with --corners (257 runs)", args.samples.unwrap_or(0)),
    })?;
    let kinds = kinds(&args.controllers);
    let c = Campaign {
        seed: args.seed.unwrap_or(scenario.seed),
        scenario,
        mode,
        controllers: kinds,
        shard: args.shard,
        equal_noise: args.equal_noise,
        vary: args.vary.clone(),
    };
    c.validate()?;
    check_controllers(&args.requirements, &c.controllers)?;
    if let Some(n) = args.slurm {
        return envelope::prepare_slurm(out, args.force, &envelope::campaign_jobs(&args, &c), n as usize);
    }
    let staged = StagedDir::new(out, OutputKind::Campaign, args.force)?;
    let [first, end] = c.range();
    let total = end - first;
    let start = std::time::Instant::now();
    let exec = Exec::threads(args.threads.map(|t| t as usize));
    // runs.csv is streamed into the staged directory, one chunk of runs at a time
    let summary = progress::with_progress("campaign", "runs", total, |p| {
        c.run_into_drawn(&staged, &exec, p, args.x_scale.scale())
    })?;
    commit(staged)?;
    let elapsed = start.elapsed().as_secs_f64();
    out!("{}", summary_markdown(&summary));
    outln!(
        "\n{} runs x {} controllers in {elapsed:.2} s; wrote {}/runs.csv, summary.json, summary.md, figure.svg, figure.png, campaign.json",
        total,
        c.controllers.len(),
        out.display()
    );
    Ok(report_requirements(&summary, &args.requirements))
}

pub(crate) fn cmd_merge(
    merge: &MergeArgs,
    reqs: &[Requirement],
    x_scale: rpfc_sim::plot::ecdf::XScale,
) -> Result<ExitCode> {
    let MergeArgs { dirs, out, force, slurm_merge } = merge;
    let force = *force;
    if *slurm_merge {
        // the merge job of --slurm: the shards are inside the output, which --slurm prepared
        let shards = Shards::open(dirs)?;
        let kinds: Vec<ControllerKind> = shards.manifest().controllers.iter().filter_map(|n| n.parse().ok()).collect();
        check_controllers(reqs, &kinds)?;
        let staged = StagedDir::adding_to(out, OutputKind::Campaign, Some("campaign"))?;
        let summary = shards.merge_checked(&staged, x_scale, Some(&campaign::refly))?;
        staged.commit_adding("campaign.json")?;
        committed();
        out!("{}", summary_markdown(&summary));
        outln!("\nmerged {} shards into {}", dirs.len(), out.display());
        return Ok(report_requirements(&summary, reqs));
    }
    rpfc_sim::batch::check_merge_target(dirs, out, OutputKind::Campaign, force)?;
    // every shard checked (manifest, digests, settings, ranges) before anything is written
    let shards = Shards::open(dirs)?;
    let staged = StagedDir::new(out, OutputKind::Campaign, force)?;
    // rows verified while they are streamed into the staged directory: nothing is
    // committed unless every shard passes
    let kinds: Vec<ControllerKind> = shards.manifest().controllers.iter().filter_map(|n| n.parse().ok()).collect();
    check_controllers(reqs, &kinds)?;
    let summary = shards.merge_checked(&staged, x_scale, Some(&campaign::refly))?;
    commit(staged)?;
    out!("{}", summary_markdown(&summary));
    outln!("\nmerged {} shards into {}", dirs.len(), out.display());
    Ok(report_requirements(&summary, reqs))
}
