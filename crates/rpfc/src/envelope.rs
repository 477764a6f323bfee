//! `rpfc envelope` and `rpfc envelope merge`, and `--slurm N` of `campaign` and
//! `envelope` (the job scripts are written by `rpfc_sim::batch::slurm`).

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::Result;
use rpfc_sim::batch::slurm::{JobArg, Submission};
use rpfc_sim::batch::Exec;
use rpfc_sim::jobs::campaign;
use rpfc_sim::jobs::campaign::sampling::{Distribution, Mode};
use rpfc_sim::jobs::envelope::{self, Envelope, EnvelopeShards};
use rpfc_sim::output::{self, OutputKind, StagedDir};
use rpfc_sim::scenario::presets;

use crate::args::{CampaignArgs, DistributionArg, EnvelopeArgs, MergeArgs};
use crate::{commit, kinds, load, progress};

fn mode_args(mode: Mode) -> Vec<String> {
    match mode {
        Mode::Corners => vec!["--corners".into()],
        Mode::MonteCarlo { samples, distribution } => vec![
            "--samples".into(),
            samples.to_string(),
            "--distribution".into(),
            match distribution {
                Distribution::Uniform => "uniform".into(),
                Distribution::TruncatedNormal => "normal".into(),
            },
        ],
    }
}

fn common_args(seed: u64, controllers: &[rpfc_sim::controllers::ControllerKind], equal_noise: bool) -> Vec<String> {
    let mut v = vec![
        "--seed".into(),
        seed.to_string(),
        "--controllers".into(),
        controllers.iter().map(|k| k.name()).collect::<Vec<_>>().join(","),
    ];
    if equal_noise {
        v.push("--equal-noise".into());
    }
    v
}

/// `--scenario S` for the jobs: a preset by name, a file copied into the output.
pub(crate) fn scenario_args(spec: &str) -> [JobArg; 2] {
    let is_preset = presets::get(spec).is_some() && !spec.contains('/') && !spec.ends_with(".toml");
    let scenario = if is_preset {
        JobArg::Text(spec.to_string())
    } else {
        JobArg::File { field: "scenario", dir: "scenario", path: PathBuf::from(spec) }
    };
    [JobArg::Text("--scenario".into()), scenario]
}

/// The Slurm jobs of `rpfc campaign ... --slurm N`.
pub(crate) fn campaign_jobs(args: &CampaignArgs, c: &campaign::Campaign) -> Submission {
    let mut shard: Vec<JobArg> = scenario_args(args.scenario.as_deref().unwrap_or_default()).into();
    let mut text = mode_args(c.mode);
    text.extend(common_args(c.seed, &c.controllers, c.equal_noise));
    if let Some(t) = args.threads {
        text.extend(["--threads".into(), t.to_string()]);
    }
    for v in &c.vary {
        text.extend(["--vary".into(), v.to_string()]);
    }
    shard.extend(text.into_iter().map(JobArg::Text));
    let mut merge: Vec<String> = args.requirements.iter().flat_map(|r| ["--require".into(), r.text.clone()]).collect();
    if args.x_scale.log_x {
        merge.push("--log-x".into());
    }
    if args.x_scale.linear_x {
        merge.push("--linear-x".into());
    }
    let mut files: Vec<String> = rpfc_sim::jobs::campaign::manifest::DIGESTED.iter().map(|f| f.to_string()).collect();
    files.push("campaign.json".into());
    Submission {
        command: "campaign",
        kind: OutputKind::Campaign,
        shard_args: shard,
        merge_args: merge,
        shard_files: files.clone(),
        merged_files: files,
        merged_dirs: vec![],
        units: c.total(),
    }
}

/// Write `DIR/slurm/` for `n` shards of `jobs` instead of running them.
pub(crate) fn prepare_slurm(out: &Path, force: bool, jobs: &Submission, n: usize) -> Result<ExitCode> {
    let staged = jobs.prepare(out, force, n, &std::env::current_exe()?)?;
    let c = staged.commit()?;
    crate::note_commit(&c);
    let dir = output::shown(&c.path);
    outln!("wrote {dir}/slurm/: submit.sh, shard.sh, merge.sh ({n} shards, then the merge into {dir})");
    outln!("submit with: bash {dir}/slurm/submit.sh");
    Ok(ExitCode::SUCCESS)
}

/// `--mach`'s accepted range (the flight-condition model accepts [0.05, 20]).
const MACH_RANGE: [f64; 2] = [0.1, 20.0];

pub(crate) fn cmd_envelope(args: EnvelopeArgs) -> Result<ExitCode> {
    let spec =
        args.scenario.as_deref().ok_or_else(|| anyhow::anyhow!("--scenario is required (a preset or a TOML file)"))?;
    let out = args.out.as_ref().ok_or_else(|| anyhow::anyhow!("--out is required"))?;
    let mach = envelope::parse_axis("mach", args.mach.as_deref().unwrap_or_default(), MACH_RANGE[0], MACH_RANGE[1])?;
    let altitude = envelope::parse_axis(
        "altitude",
        args.altitude.as_deref().unwrap_or_default(),
        rpfc_sim::rpfc_core::atmosphere::MIN_ALTITUDE,
        rpfc_sim::rpfc_core::atmosphere::MAX_ALTITUDE,
    )?;
    let scenario = load(spec, args.equal_noise)?;
    let mode = match args.samples {
        Some(samples) => Mode::MonteCarlo {
            samples,
            distribution: match args.distribution {
                DistributionArg::Uniform => Distribution::Uniform,
                DistributionArg::Normal => Distribution::TruncatedNormal,
            },
        },
        None => Mode::Corners,
    };
    let e = Envelope {
        seed: args.seed.unwrap_or(scenario.seed),
        scenario,
        mode,
        controllers: kinds(&args.controllers),
        mach,
        altitude,
        shard: args.shard,
        equal_noise: args.equal_noise,
        margins: args.margins,
        margins_loop: args.margins_loop.unwrap_or_default(),
    };
    e.validate()?;
    if let Some(n) = args.slurm {
        let mut shard = vec![
            "--mach".to_string(),
            args.mach.clone().unwrap_or_default(),
            "--altitude".into(),
            args.altitude.clone().unwrap_or_default(),
        ];
        shard.extend(mode_args(e.mode));
        shard.extend(common_args(e.seed, &e.controllers, e.equal_noise));
        if let Some(t) = args.threads {
            shard.extend(["--threads".into(), t.to_string()]);
        }
        if e.margins {
            shard.push("--margins".into());
            shard.extend(["--loop".into(), e.margins_loop.name().to_string()]);
        }
        let mut files: Vec<String> = envelope::files_of(e.margins);
        files.push("envelope.json".into());
        let mut shard_args: Vec<JobArg> = scenario_args(spec).into();
        shard_args.extend(shard.into_iter().map(JobArg::Text));
        let jobs = Submission {
            command: "envelope",
            kind: OutputKind::Envelope,
            shard_args,
            merge_args: vec![],
            shard_files: files.clone(),
            merged_files: files,
            merged_dirs: vec![],
            units: e.points(),
        };
        return prepare_slurm(out, args.force, &jobs, n as usize);
    }
    let staged = StagedDir::new(out, OutputKind::Envelope, args.force)?;
    let [first, end] = e.point_range();
    let total = (end - first) * e.mode.total();
    let start = std::time::Instant::now();
    let exec = Exec::threads(args.threads.map(|t| t as usize));
    let rows = progress::with_progress("envelope", "runs", total, |p| e.run_into(&staged, &exec, p))?;
    commit(staged)?;
    let elapsed = start.elapsed().as_secs_f64();
    out!("{}", envelope::summary_markdown(&e.manifest(), &e.controllers, &rows));
    outln!(
        "\n{} points x {} runs x {} controllers in {elapsed:.2} s; wrote {}/envelope.csv, the heatmaps (<metric>.svg/png), summary.md, envelope.json",
        end - first,
        e.mode.total(),
        e.controllers.len(),
        output::shown(out)
    );
    Ok(ExitCode::SUCCESS)
}

pub(crate) fn cmd_merge(args: &MergeArgs) -> Result<ExitCode> {
    let MergeArgs { dirs, out, force, slurm_merge } = args;
    let (force, slurm_merge) = (*force, *slurm_merge);
    if !slurm_merge {
        rpfc_sim::batch::check_merge_target(dirs, out, OutputKind::Envelope, force)?;
    }
    // every shard checked (manifest, digests, settings, tiling) before anything is written
    let shards = EnvelopeShards::open(dirs)?;
    let staged = if slurm_merge {
        StagedDir::adding_to(out, OutputKind::Envelope, Some("envelope"))?
    } else {
        StagedDir::new(out, OutputKind::Envelope, force)?
    };
    let rows = shards.merge_into(&staged, true)?;
    if slurm_merge {
        staged.commit_adding("envelope.json")?;
        crate::committed();
    } else {
        commit(staged)?;
    }
    let m = shards.manifest();
    let kinds: Vec<_> = m.controllers.iter().filter_map(|n| n.parse().ok()).collect();
    out!("{}", envelope::summary_markdown(m, &kinds, &rows));
    outln!("\nmerged {} shards into {}", dirs.len(), output::shown(out));
    Ok(ExitCode::SUCCESS)
}
