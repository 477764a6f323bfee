//! `rpfc envelope` and `rpfc envelope merge`, and `--slurm N` of `campaign` and
//! `envelope` (the job scripts are written by `rpfc_sim::batch::slurm`).

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::Result;
use rpfc_sim::batch::{slurm::SlurmBatch, Exec};
use rpfc_sim::jobs::campaign;
use rpfc_sim::jobs::campaign::sampling::{Distribution, Mode};
use rpfc_sim::jobs::envelope::{self, Envelope, EnvelopeShards};
use rpfc_sim::output::{self, OutputKind, StagedDir};
use rpfc_sim::scenario::presets;

use crate::args::{CampaignArgs, DistributionArg, EnvelopeArgs};
use crate::{commit, kinds, load, progress};

/// The jobs of a batch prepared for Slurm: its command and arguments.
pub(crate) struct Jobs {
    command: &'static str,
    /// The scenario as given (a preset name, or a file that is copied into the output).
    scenario: String,
    /// The shard arguments after `--scenario S`.
    args: Vec<String>,
    /// The merge arguments.
    merge_args: Vec<String>,
    /// The files of a shard and of the merged output.
    files: Vec<String>,
}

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

/// The Slurm jobs of `rpfc campaign ... --slurm N`.
pub(crate) fn campaign_jobs(args: &CampaignArgs, c: &campaign::Campaign) -> Jobs {
    let mut shard = mode_args(c.mode);
    shard.extend(common_args(c.seed, &c.controllers, c.equal_noise));
    if let Some(t) = args.threads {
        shard.extend(["--threads".into(), t.to_string()]);
    }
    for v in &c.vary {
        shard.extend(["--vary".into(), v.to_string()]);
    }
    let mut merge: Vec<String> = args.requirements.iter().flat_map(|r| ["--require".into(), r.text.clone()]).collect();
    if args.x_scale.log_x {
        merge.push("--log-x".into());
    }
    if args.x_scale.linear_x {
        merge.push("--linear-x".into());
    }
    let mut files: Vec<String> = rpfc_sim::jobs::campaign::manifest::DIGESTED.iter().map(|f| f.to_string()).collect();
    files.push("campaign.json".into());
    Jobs {
        command: "campaign",
        scenario: args.scenario.clone().unwrap_or_default(),
        args: shard,
        merge_args: merge,
        files,
    }
}

/// Write `DIR/slurm/` for `n` shards of a batch of `max` units (runs or points) instead of
/// running it.
pub(crate) fn prepare_slurm(out: &Path, force: bool, jobs: &Jobs, n: usize, max: usize) -> Result<ExitCode> {
    if n > max {
        anyhow::bail!("--slurm = {n}: expected between 1 and {max} (at most one shard per unit of the batch)");
    }
    let kind = if jobs.command == "envelope" { OutputKind::Envelope } else { OutputKind::Campaign };
    let target = output::check_target(out, kind, force)?;
    let dir = target.path().to_path_buf();
    let staged = StagedDir::at(target)?;
    let spec = &jobs.scenario;
    let is_preset = presets::get(spec).is_some() && !spec.contains('/') && !spec.ends_with(".toml");
    let scenario = if is_preset {
        spec.clone()
    } else {
        // the jobs read a copy of the file given (the same name: the same scenario name)
        let name = Path::new(spec)
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .filter(|n| !n.is_empty() && !n.starts_with('.'))
            .ok_or_else(|| anyhow::anyhow!("--scenario {}: not a file name", rpfc_sim::text::escape_controls(spec)))?;
        let bytes = rpfc_sim::de::read_regular(Path::new(spec), rpfc_sim::scenario::MAX_FILE_BYTES)
            .map_err(|e| anyhow::anyhow!("--scenario {}: {e}", rpfc_sim::text::quoted(spec)))?;
        staged.write(format!("slurm/scenario/{name}"), bytes)?;
        dir.join("slurm/scenario").join(name).to_string_lossy().into_owned()
    };
    let mut shard_args = vec!["--scenario".to_string(), scenario];
    shard_args.extend(jobs.args.iter().cloned());
    let binary = std::env::current_exe()?;
    let files: Vec<&str> = jobs.files.iter().map(String::as_str).collect();
    let batch = SlurmBatch {
        command: jobs.command,
        binary: &binary,
        dir: &dir,
        shards: n,
        shard_args,
        merge_args: jobs.merge_args.clone(),
        shard_files: &files,
        merged_files: &files,
    };
    batch.write(&staged)?;
    commit(staged)?;
    let shown = output::shown(&dir);
    outln!("wrote {shown}/slurm/: submit.sh, shard.sh, merge.sh ({n} shards, then the merge into {shown})");
    outln!("submit with: bash {shown}/slurm/submit.sh");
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
        let jobs = Jobs { command: "envelope", scenario: spec.to_string(), args: shard, merge_args: vec![], files };
        return prepare_slurm(out, args.force, &jobs, n as usize, e.points());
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

pub(crate) fn cmd_merge(dirs: &[PathBuf], out: &Path, force: bool, slurm_merge: bool) -> Result<ExitCode> {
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
