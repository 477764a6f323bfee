//! The command line: clap's definitions of every subcommand and option, the value
//! parsers and enums (controllers and presets listed with a line each in `--help`).

use std::path::PathBuf;

use clap::{Parser, Subcommand};
use rpfc_sim::controllers::ControllerKind;
use rpfc_sim::scenario::{presets, Scenario};

use crate::unique;

#[derive(Parser, Debug)]
#[command(
    name = "rpfc",
    version,
    about = "Robust predictive functional control (PFC + NDO) pitch autopilots: simulate, compare, reproduce"
)]
pub(crate) struct Cli {
    #[command(subcommand)]
    pub(crate) command: Command,
}

#[derive(Subcommand, Debug)]
pub(crate) enum Command {
    /// Fly one controller on one scenario; write trace.csv and metrics.json to --out.
    Run {
        /// The controller.
        #[arg(long, short, value_enum)]
        controller: Ctrl,
        #[command(flatten)]
        opts: FlyOpts,
    },
    /// Fly several controllers on the same scenario and noise sequence, side by side.
    Compare {
        /// Comma-separated controllers.
        #[arg(long, value_enum, value_delimiter = ',', default_value = "pfc,pfc-ndo,sdre,iol-eso")]
        controllers: Vec<Ctrl>,
        #[command(flatten)]
        opts: FlyOpts,
    },
    /// Reproduce the paper's Section 4: fig2 ... fig7 with all four controllers, the
    /// figures, the tables, and the paper's claims checked (exit 1 when one fails).
    Reproduce {
        /// Report directory.
        #[arg(long, short, default_value = "report")]
        out: PathBuf,
        /// Noise seed for every preset (default: each preset's `seed`).
        #[arg(long)]
        seed: Option<u64>,
        /// The requirements file the four controllers are verified against on fig2 (default:
        /// the shipped examples/requirements/classical.toml, built in).
        #[arg(long)]
        requirements: Option<PathBuf>,
        /// Also replace an rpfc output of another command (run, compare, campaign) in --out;
        /// an earlier report is replaced without it, a directory rpfc did not write never.
        #[arg(long)]
        force: bool,
    },
    /// Time each controller's control step over a run: median, p99 and maximum, and the
    /// whole closed loop (run it in release).
    Timing {
        /// A preset name or a scenario TOML file.
        #[arg(long, short, default_value = "fig4", value_parser = ScenarioArg)]
        scenario: String,
        /// Comma-separated controllers.
        #[arg(long, value_enum, value_delimiter = ',', default_value = "pfc,pfc-ndo,sdre,iol-eso")]
        controllers: Vec<Ctrl>,
        /// Runs per controller (the statistics pool all of them).
        #[arg(long, default_value_t = 20, value_parser = clap::value_parser!(u64).range(1..=100000))]
        repeats: u64,
    },
    /// Robustness campaign: Monte Carlo over the scenario's uncertainty box, or its 256
    /// corners and centre; parallel, reproducible, shardable (`rpfc campaign merge`).
    #[command(args_conflicts_with_subcommands = true, subcommand_negates_reqs = true)]
    Campaign {
        #[command(subcommand)]
        action: Option<CampaignAction>,
        #[command(flatten)]
        args: CampaignArgs,
    },
    /// Flight envelope: a campaign (corners or Monte Carlo) at every point of a Mach x
    /// altitude grid; envelope.csv, heatmaps per metric, summary.md, envelope.json;
    /// shardable (`rpfc envelope merge`).
    #[command(args_conflicts_with_subcommands = true, subcommand_negates_reqs = true)]
    Envelope {
        #[command(subcommand)]
        action: Option<EnvelopeAction>,
        #[command(flatten)]
        args: EnvelopeArgs,
    },
    /// Draw the figure of an existing `run` or `compare` output again, from its CSV files
    /// (no simulation), optionally over a time window.
    Plot {
        /// The output directory of `rpfc run --out` or `rpfc compare --out`.
        dir: PathBuf,
        /// Only this time window, `t0:t1` (s), e.g. `1.5:4`.
        #[arg(long)]
        window: Option<String>,
        /// Write this one file (`.svg` or `.png`) instead of DIR/figure.svg and
        /// DIR/figure.png (which are added to DIR's list of files). An existing file is
        /// replaced only with --force and only when rpfc wrote it.
        #[arg(long, short)]
        out: Option<PathBuf>,
        /// Replace the --out file when it is a figure rpfc wrote (never another file).
        #[arg(long, requires = "out")]
        force: bool,
    },
    /// The airframe at a Mach number and altitude of the ICAO standard atmosphere: air
    /// data, speed, dynamic pressure, eq (2)'s coefficients, trim and open-loop poles.
    FlightCondition {
        /// Mach number, in [0.05, 20] (the model is given for 1.5 to 3).
        #[arg(long)]
        mach: f64,
        /// Geometric altitude above mean sea level (m), in [-2000, 32161].
        #[arg(long, allow_negative_numbers = true)]
        altitude: f64,
        /// Angle of attack of the trim and the coefficients (deg).
        #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
        alpha: f64,
        /// Print JSON instead of a table.
        #[arg(long)]
        json: bool,
    },
    /// Stability margins of the loop as it flies (the scenario's sensors, servo and
    /// latency in the model), broken at the plant input or at a sensor (--loop),
    /// linearized at the operating point of a constant command: gain, phase, delay and
    /// disk margins, for
    /// one operating point (margins.json, loop.json, freq.csv, Bode / Nichols / Nyquist
    /// figures) or a sweep over commands, controllers and the corners of the uncertainty
    /// box (margins.csv, margins.svg/png, summary.md).
    Margins(MarginsArgs),
    /// Verify a controller against a requirements file (docs/requirements.md): every
    /// requirement over its conditions (corners, Monte Carlo, command levels, envelope
    /// points, hardware variants); writes matrix.csv, summary.md, index.html,
    /// requirements.json. Exit 1 when a cell fails.
    Verify(crate::verify::VerifyArgs),
    /// Search the continuous uncertainty box (and --vary keys) for the worst value of one
    /// metric: every corner, then Nelder-Mead from the worst corner and random starts;
    /// writes worst.toml (the scenario of the worst point), history.csv, summary.md and
    /// line.svg/png. Ctrl-C stops the search and writes the best point so far.
    WorstCase(crate::worst_case::WorstCaseArgs),
    /// Tune controller keys (--params) to minimise a run metric subject to a requirements
    /// file: Nelder-Mead on an active set of conditions, each round's best verified on every
    /// condition; writes tuned.toml (rpfc run flies it), history.csv, pareto.csv/svg/png,
    /// verification/ and summary.md. Exit 1 when the tuned design fails its verification.
    Tune(crate::tune::TuneArgs),
    /// List the built-in scenario presets, or print one (`rpfc scenarios show fig4`).
    Scenarios {
        #[command(subcommand)]
        action: Option<ScenariosAction>,
    },
}

/// What `run` and `compare` share.
#[derive(clap::Args, Debug)]
pub(crate) struct FlyOpts {
    /// A preset name or a scenario TOML file (a path; see `rpfc scenarios show <preset>`).
    #[arg(long, short, value_parser = ScenarioArg)]
    pub(crate) scenario: String,
    /// Noise seed (overrides the scenario's `seed`).
    #[arg(long)]
    pub(crate) seed: Option<u64>,
    /// Output directory (nothing is written without it).
    #[arg(long, short)]
    pub(crate) out: Option<PathBuf>,
    /// Replace an earlier rpfc output in --out (never a directory rpfc did not write).
    #[arg(long)]
    pub(crate) force: bool,
    /// Give IOL + ESO the same noise as the others (ignore `noise.iol_eso_alpha`).
    #[arg(long)]
    pub(crate) equal_noise: bool,
    /// Also write the figure (figure.svg, figure.png) to --out.
    #[arg(long, requires = "out")]
    pub(crate) plot: bool,
}

#[derive(clap::Args, Debug)]
pub(crate) struct CampaignArgs {
    /// A preset name or a scenario TOML file; its uncertainties and disturbances are the bounds.
    #[arg(long, short, required = true, value_parser = ScenarioArg)]
    pub(crate) scenario: Option<String>,
    /// Monte Carlo samples (runs per controller), e.g. 1000; this or --corners is required.
    #[arg(long)]
    pub(crate) samples: Option<usize>,
    /// Run the 2^8 = 256 corners of the uncertainty box and its centre instead of samples.
    #[arg(long)]
    pub(crate) corners: bool,
    /// Distribution of the Monte Carlo samples.
    #[arg(long, value_enum, default_value = "uniform", conflicts_with = "corners")]
    pub(crate) distribution: DistributionArg,
    /// Campaign seed (default: the scenario's `seed`).
    #[arg(long)]
    pub(crate) seed: Option<u64>,
    /// Comma-separated controllers.
    #[arg(long, value_enum, value_delimiter = ',', default_value = "pfc,pfc-ndo,sdre,iol-eso")]
    pub(crate) controllers: Vec<Ctrl>,
    /// Worker threads (default: all cores). The output does not depend on it.
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..=1024))]
    pub(crate) threads: Option<u64>,
    /// Run only shard K of N (0-based), e.g. 3/8: a contiguous block of the runs.
    #[arg(long, value_parser = parse_shard)]
    pub(crate) shard: Option<(usize, usize)>,
    /// Acceptance check, e.g. "pfc-ndo.divergence_rate <= 0" (repeatable): exit 1 when one fails.
    #[arg(long = "require", value_parser = parse_requirement)]
    pub(crate) requirements: Vec<rpfc_sim::jobs::campaign::requirements::Requirement>,
    /// Output directory.
    #[arg(long, short, required = true)]
    pub(crate) out: Option<PathBuf>,
    /// Replace an earlier rpfc output in --out (never a directory rpfc did not write).
    #[arg(long)]
    pub(crate) force: bool,
    /// Give IOL + ESO the same noise as the others (ignore `noise.iol_eso_alpha`).
    #[arg(long)]
    pub(crate) equal_noise: bool,
    /// Vary a numeric scenario key in [LO, HI] (repeatable), e.g. loop.input_delay=0:0.02 or
    /// uncertainty.f2=-0.3:0.3 (one of the eight replaces its range); each other key gets a
    /// runs.csv column and, with --corners, a dimension (2^(8+n) + 1 runs).
    #[arg(long, value_name = "KEY=LO:HI", value_parser = |s: &str| s.parse::<rpfc_sim::jobs::campaign::vary::Vary>())]
    pub(crate) vary: Vec<rpfc_sim::jobs::campaign::vary::Vary>,
    #[command(flatten)]
    pub(crate) x_scale: XScaleArgs,
    /// Do not run: write DIR/slurm/submit.sh, which submits N shards as a Slurm job array
    /// and a merge job into DIR (`bash DIR/slurm/submit.sh`).
    #[arg(long, value_name = "N", conflicts_with = "shard", value_parser = clap::value_parser!(u64).range(1..=100000))]
    pub(crate) slurm: Option<u64>,
}

#[derive(clap::Args, Debug)]
pub(crate) struct EnvelopeArgs {
    /// A preset name or a scenario TOML file; its uncertainties and disturbances are the
    /// bounds at every point.
    #[arg(long, short, required = true, value_parser = ScenarioArg)]
    pub(crate) scenario: Option<String>,
    /// Mach numbers: one value or lo:hi:step (e.g. 1.5:3.5:0.25).
    #[arg(long, required = true)]
    pub(crate) mach: Option<String>,
    /// Geometric altitudes (m): one value or lo:hi:step (e.g. 0:20000:2500).
    #[arg(long, required = true, allow_hyphen_values = true)]
    pub(crate) altitude: Option<String>,
    /// Comma-separated controllers.
    #[arg(long, value_enum, value_delimiter = ',', default_value = "pfc,pfc-ndo,sdre,iol-eso")]
    pub(crate) controllers: Vec<Ctrl>,
    /// The 256 corners of the uncertainty box and its centre at every point (the default).
    #[arg(long, conflicts_with = "samples")]
    pub(crate) corners: bool,
    /// N Monte Carlo samples at every point instead of the corners (the same N samples
    /// at every point).
    #[arg(long, value_name = "N")]
    pub(crate) samples: Option<usize>,
    /// Distribution of the Monte Carlo samples.
    #[arg(long, value_enum, default_value = "uniform", requires = "samples")]
    pub(crate) distribution: DistributionArg,
    /// Seed (default: the scenario's `seed`).
    #[arg(long)]
    pub(crate) seed: Option<u64>,
    /// Also the stability margins at every point (nominal plant, the worst over the
    /// reference's command levels): gm_lower_db, gm_upper_db, pm_deg, dm_s, disk_alpha.
    #[arg(long)]
    pub(crate) margins: bool,
    /// Where the loop of --margins is broken: plant-input (default), alpha-sensor,
    /// q-sensor, delta-sensor, or sensors (the multi-loop disk margin in disk_alpha, the
    /// worst loop-at-a-time gain, phase and delay margins).
    #[arg(long = "loop", value_name = "POINT", requires = "margins", value_parser = parse_break)]
    pub(crate) margins_loop: Option<rpfc_sim::analysis::breaks::BreakPoint>,
    /// Worker threads (default: all cores). The output does not depend on it.
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..=1024))]
    pub(crate) threads: Option<u64>,
    /// Fly only shard K of N (0-based) of the grid points, e.g. 1/3.
    #[arg(long, value_parser = parse_shard)]
    pub(crate) shard: Option<(usize, usize)>,
    /// Output directory.
    #[arg(long, short, required = true)]
    pub(crate) out: Option<PathBuf>,
    /// Replace an earlier rpfc output in --out (never a directory rpfc did not write).
    #[arg(long)]
    pub(crate) force: bool,
    /// Give IOL + ESO the same noise as the others (ignore `noise.iol_eso_alpha`).
    #[arg(long)]
    pub(crate) equal_noise: bool,
    /// Do not run: write DIR/slurm/submit.sh, which submits N shards as a Slurm job array
    /// and a merge job into DIR (`bash DIR/slurm/submit.sh`).
    #[arg(long, value_name = "N", conflicts_with = "shard", value_parser = clap::value_parser!(u64).range(1..=100000))]
    pub(crate) slurm: Option<u64>,
}

#[derive(Subcommand, Debug)]
pub(crate) enum EnvelopeAction {
    /// Merge envelope shard directories into the files one machine would have written.
    Merge(MergeArgs),
}

/// The arguments every `merge` (campaign, envelope, verify) takes.
#[derive(clap::Args, Debug)]
pub(crate) struct MergeArgs {
    /// The shard directories.
    #[arg(required = true)]
    pub(crate) dirs: Vec<PathBuf>,
    /// Output directory.
    #[arg(long, short)]
    pub(crate) out: PathBuf,
    /// Replace an earlier rpfc output in --out (never a directory rpfc did not write).
    #[arg(long)]
    pub(crate) force: bool,
    /// (The merge job of `--slurm`: add the merged files to the output directory that
    /// `--slurm` prepared, which holds the shards.)
    #[arg(long, hide = true, conflicts_with = "force")]
    pub(crate) slurm_merge: bool,
}

/// The x scale of a campaign figure's distributions.
#[derive(clap::Args, Debug, Clone, Copy)]
pub(crate) struct XScaleArgs {
    /// Log x axis in the figure (default: log when the values span more than two decades).
    #[arg(long, conflicts_with = "linear_x")]
    pub(crate) log_x: bool,
    /// Linear x axis in the figure.
    #[arg(long)]
    pub(crate) linear_x: bool,
}

impl XScaleArgs {
    pub(crate) fn scale(self) -> rpfc_sim::plot::ecdf::XScale {
        use rpfc_sim::plot::ecdf::XScale;
        match (self.log_x, self.linear_x) {
            (true, _) => XScale::Log,
            (_, true) => XScale::Linear,
            _ => XScale::Auto,
        }
    }
}

fn parse_break(s: &str) -> Result<rpfc_sim::analysis::breaks::BreakPoint, String> {
    s.parse::<rpfc_sim::analysis::breaks::BreakPoint>()
        .map_err(|e| e.trim_start_matches(&format!("--loop = {s}: ")).to_string())
}

#[derive(clap::Args, Debug)]
pub(crate) struct MarginsArgs {
    /// A preset name or a scenario TOML file (its truth plant; its bounds for --corners).
    #[arg(long, short, value_parser = ScenarioArg)]
    pub(crate) scenario: String,
    /// One controller.
    #[arg(long, short, value_enum, conflicts_with = "controllers")]
    pub(crate) controller: Option<Ctrl>,
    /// Comma-separated controllers (default: all four).
    #[arg(long, value_enum, value_delimiter = ',')]
    pub(crate) controllers: Vec<Ctrl>,
    /// The constant command (deg), or a range a:b:step (e.g. -15:15:5).
    #[arg(long, default_value = "0", allow_hyphen_values = true)]
    pub(crate) alpha: String,
    /// The 2^8 = 256 corners of the uncertainty box and its centre instead of the
    /// scenario's own plant.
    #[arg(long)]
    pub(crate) corners: bool,
    /// Where the loop is broken: plant-input (the command to the servo), alpha-sensor,
    /// q-sensor, delta-sensor (that measurement, the others closed), or sensors (every
    /// measurement at once: the multi-loop disk margin, and each alone).
    #[arg(long = "loop", value_name = "POINT", default_value = "plant-input", value_parser = parse_break)]
    pub(crate) at: rpfc_sim::analysis::breaks::BreakPoint,
    /// Check the margins on the nonlinear loop (one controller, one alpha): fly it at
    /// 0.8x and 1.25x of each gain margin and of the delay margin, perturbed at the
    /// --loop point (plant-input or one sensor; not sensors), and bisect its own margins.
    #[arg(long)]
    pub(crate) verify: bool,
    /// Require both gain margins at least DB from 0 dB (exit 1 when a case fails).
    #[arg(long, value_name = "DB", allow_hyphen_values = true)]
    pub(crate) require_gm: Option<f64>,
    /// Require a phase margin of at least DEG.
    #[arg(long, value_name = "DEG", allow_hyphen_values = true)]
    pub(crate) require_pm: Option<f64>,
    /// Require a delay margin of at least S seconds.
    #[arg(long, value_name = "S", allow_hyphen_values = true)]
    pub(crate) require_dm: Option<f64>,
    /// Worker threads for a sweep (default: all cores). The output does not depend on it.
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..=1024))]
    pub(crate) threads: Option<u64>,
    /// Output directory (nothing is written without it).
    #[arg(long, short)]
    pub(crate) out: Option<PathBuf>,
    /// Replace an earlier rpfc output in --out (never a directory rpfc did not write).
    #[arg(long)]
    pub(crate) force: bool,
}

#[derive(clap::ValueEnum, Clone, Copy, Debug)]
pub(crate) enum DistributionArg {
    /// Uniform within the bounds.
    Uniform,
    /// Normal with sigma = bound / 2, truncated to the bounds.
    Normal,
}

#[derive(Subcommand, Debug)]
pub(crate) enum CampaignAction {
    /// Merge shard directories into the files one machine would have written.
    Merge {
        #[command(flatten)]
        merge: MergeArgs,
        /// Acceptance checks, as for `rpfc campaign`.
        #[arg(long = "require", value_parser = parse_requirement)]
        requirements: Vec<rpfc_sim::jobs::campaign::requirements::Requirement>,
        #[command(flatten)]
        x_scale: XScaleArgs,
    },
    /// Print one run's complete scenario as TOML (its sampled parameters and noise stream
    /// written in): `rpfc campaign show-run camp 106 > worst.toml && rpfc run -s worst.toml -c pfc-ndo`
    /// reproduces its row of runs.csv.
    ShowRun {
        /// A campaign (or shard) directory.
        dir: PathBuf,
        /// The run index (the `run` column of runs.csv).
        run: usize,
    },
}

pub(crate) fn parse_shard(s: &str) -> Result<(usize, usize), String> {
    let err = || format!("'{s}': expected K/N with 0 <= K < N, e.g. 3/8");
    let (k, n) = s.split_once('/').ok_or_else(err)?;
    let (k, n): (usize, usize) = (k.trim().parse().map_err(|_| err())?, n.trim().parse().map_err(|_| err())?);
    if n == 0 || k >= n {
        return Err(err());
    }
    Ok((k, n))
}

pub(crate) fn parse_requirement(s: &str) -> Result<rpfc_sim::jobs::campaign::requirements::Requirement, String> {
    s.parse()
}

#[derive(Subcommand, Debug)]
pub(crate) enum ScenariosAction {
    /// List the presets (the default).
    List,
    /// Print a preset's TOML (copy it to start a scenario of your own).
    Show {
        /// The preset name.
        name: String,
    },
}

/// A controller on the command line: clap lists the names with their descriptions in
/// `--help`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Ctrl(pub(crate) ControllerKind);

impl clap::ValueEnum for Ctrl {
    fn value_variants<'a>() -> &'a [Self] {
        &[
            Ctrl(ControllerKind::Pfc),
            Ctrl(ControllerKind::PfcNdo),
            Ctrl(ControllerKind::Sdre),
            Ctrl(ControllerKind::IolEso),
        ]
    }
    fn to_possible_value(&self) -> Option<clap::builder::PossibleValue> {
        Some(clap::builder::PossibleValue::new(self.0.name()).help(self.0.description()))
    }
}

/// `--scenario`: a preset name (listed, with its description, in `--help`) or a file.
#[derive(Clone)]
pub(crate) struct ScenarioArg;

impl clap::builder::TypedValueParser for ScenarioArg {
    type Value = String;
    fn parse_ref(
        &self,
        cmd: &clap::Command,
        arg: Option<&clap::Arg>,
        value: &std::ffi::OsStr,
    ) -> Result<String, clap::Error> {
        clap::builder::StringValueParser::new().parse_ref(cmd, arg, value)
    }
    fn possible_values(&self) -> Option<Box<dyn Iterator<Item = clap::builder::PossibleValue> + '_>> {
        Some(Box::new(presets::names().into_iter().map(|name| {
            let description = Scenario::load(name).map(|s| s.description).unwrap_or_default();
            clap::builder::PossibleValue::new(name).help(description)
        })))
    }
}

pub(crate) fn kinds(v: &[Ctrl]) -> Vec<ControllerKind> {
    unique(&v.iter().map(|c| c.0).collect::<Vec<_>>())
}
