//! `rpfc`: the command-line front end. A thin layer over `rpfc-sim`: parse arguments,
//! load and validate the scenario, run, write the outputs all-or-nothing, print a summary.
//!
//! Exit codes: 0 success, 1 the run worked but a requested check failed, 2 an error
//! (bad arguments, bad scenario, I/O).

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};
use rpfc_sim::controllers::ControllerKind;
use rpfc_sim::metrics::{self, Metrics};
use rpfc_sim::output::{self, StagedDir};
use rpfc_sim::scenario::{presets, Scenario};
use rpfc_sim::{closed_loop, compare};

#[derive(Parser, Debug)]
#[command(
    name = "rpfc",
    version,
    about = "Robust predictive functional control (PFC + NDO) pitch autopilots: simulate, compare, reproduce"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Fly one controller on one scenario; write trace.csv and metrics.json to --out.
    Run {
        /// A preset name (see `rpfc scenarios`) or a scenario TOML file.
        #[arg(long, short)]
        scenario: String,
        /// The controller.
        #[arg(long, short, value_parser = parse_controller)]
        controller: ControllerKind,
        /// Noise seed (overrides the scenario's `seed`).
        #[arg(long)]
        seed: Option<u64>,
        /// Output directory for trace.csv and metrics.json (nothing is written without it).
        #[arg(long, short)]
        out: Option<PathBuf>,
        /// Replace a non-empty output directory.
        #[arg(long)]
        force: bool,
        /// Give IOL + ESO the same noise as the others (ignore `noise.iol_eso_alpha`).
        #[arg(long)]
        equal_noise: bool,
    },
    /// Fly several controllers on the same scenario and noise sequence, side by side.
    Compare {
        /// A preset name (see `rpfc scenarios`) or a scenario TOML file.
        #[arg(long, short)]
        scenario: String,
        /// Comma-separated controllers.
        #[arg(long, value_delimiter = ',', value_parser = parse_controller, default_value = "pfc,pfc-ndo,sdre,iol-eso")]
        controllers: Vec<ControllerKind>,
        /// Noise seed (overrides the scenario's `seed`).
        #[arg(long)]
        seed: Option<u64>,
        /// Output directory: <controller>/trace.csv, <controller>/metrics.json,
        /// summary.csv, summary.json.
        #[arg(long, short)]
        out: Option<PathBuf>,
        /// Replace a non-empty output directory.
        #[arg(long)]
        force: bool,
        /// Give IOL + ESO the same noise as the others (ignore `noise.iol_eso_alpha`).
        #[arg(long)]
        equal_noise: bool,
    },
    /// List the built-in scenario presets, or print one (`rpfc scenarios show fig4`).
    Scenarios {
        #[command(subcommand)]
        action: Option<ScenariosAction>,
    },
}

#[derive(Subcommand, Debug)]
enum ScenariosAction {
    /// List the presets (the default).
    List,
    /// Print a preset's TOML (copy it to start a scenario of your own).
    Show {
        /// The preset name.
        name: String,
    },
}

fn parse_controller(s: &str) -> Result<ControllerKind, String> {
    s.parse::<ControllerKind>().map_err(|e| e.to_string())
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match dispatch(cli) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::from(2)
        }
    }
}

fn dispatch(cli: Cli) -> Result<ExitCode> {
    match cli.command {
        Command::Run { scenario, controller, seed, out, force, equal_noise } => {
            cmd_run(&load(&scenario, equal_noise)?, controller, seed, out, force)
        }
        Command::Compare { scenario, controllers, seed, out, force, equal_noise } => {
            cmd_compare(&load(&scenario, equal_noise)?, &controllers, seed, out, force)
        }
        Command::Scenarios { action } => cmd_scenarios(action.unwrap_or(ScenariosAction::List)),
    }
}

fn load(spec: &str, equal_noise: bool) -> Result<Scenario> {
    let mut scenario = Scenario::load(spec)?;
    if equal_noise {
        scenario.noise.iol_eso_alpha = None;
    }
    Ok(scenario)
}

fn cmd_compare(
    scenario: &Scenario,
    kinds: &[ControllerKind],
    seed: Option<u64>,
    out: Option<PathBuf>,
    force: bool,
) -> Result<ExitCode> {
    let mut kinds = kinds.to_vec();
    kinds.dedup();
    if kinds.is_empty() {
        anyhow::bail!("--controllers: give at least one of {}", ControllerKind::valid_names());
    }
    if let Some(dir) = &out {
        output::check_target(dir, force)?;
    }
    let seed = seed.unwrap_or(scenario.seed);
    let entries = compare::compare(scenario, &kinds, seed).context("building a controller")?;
    let rows: Vec<Metrics> = entries.iter().map(|e| e.metrics.clone()).collect();
    if let Some(dir) = &out {
        let staged = StagedDir::new(dir, force)?;
        for e in &entries {
            staged.write(format!("{}/trace.csv", e.kind.name()), output::trace_csv(&e.run))?;
            staged.write(format!("{}/metrics.json", e.kind.name()), metrics_json(&e.metrics)?)?;
        }
        staged.write("summary.csv", compare::summary_csv(&rows))?;
        staged.write("summary.json", compare::summary_json(&rows))?;
        staged.commit()?;
    }
    println!("{} (seed {seed}): {}", scenario.name, scenario.description);
    print!("{}", compare::table(&rows));
    if let Some(dir) = &out {
        println!("wrote {}/summary.csv, summary.json and <controller>/trace.csv, metrics.json", dir.display());
    }
    Ok(ExitCode::SUCCESS)
}

fn cmd_run(
    scenario: &Scenario,
    kind: ControllerKind,
    seed: Option<u64>,
    out: Option<PathBuf>,
    force: bool,
) -> Result<ExitCode> {
    if let Some(dir) = &out {
        output::check_target(dir, force)?;
    }
    let seed = seed.unwrap_or(scenario.seed);
    let run = closed_loop::run(scenario, kind, seed).context("building the controller")?;
    let m = metrics::compute(scenario, kind.name(), seed, &run);
    if let Some(dir) = &out {
        let staged = StagedDir::new(dir, force)?;
        staged.write("trace.csv", output::trace_csv(&run))?;
        staged.write("metrics.json", metrics_json(&m)?)?;
        staged.commit()?;
    }
    print_summary(&m);
    if let Some(dir) = &out {
        println!("wrote {}/trace.csv and {}/metrics.json", dir.display(), dir.display());
    }
    Ok(ExitCode::SUCCESS)
}

fn metrics_json(m: &Metrics) -> Result<String> {
    let mut s = serde_json::to_string_pretty(m)?;
    s.push('\n');
    Ok(s)
}

fn fmt_opt(v: Option<f64>, unit: &str) -> String {
    match v {
        Some(v) => format!("{v:.4} {unit}"),
        None => "-".into(),
    }
}

fn print_summary(m: &Metrics) {
    println!("{} / {}: {}", m.scenario, m.controller, m.termination);
    println!("  IAE {:.4} deg s   RMS error {:.4} deg   max |e| {:.3} deg", m.iae, m.rms_error, m.max_abs_error);
    let offs: Vec<String> =
        m.offsets.iter().map(|o| format!("[{}, {}] {}", o.t0, o.t1, fmt_opt(o.mean_error, "deg"))).collect();
    if !offs.is_empty() {
        println!("  steady offsets: {}", offs.join("; "));
    }
    println!(
        "  max |u| {:.3} deg   total variation of u {:.2} deg   at limit {:.1} %",
        m.max_abs_u,
        m.u_total_variation,
        100.0 * m.u_at_limit_fraction
    );
    if let Some(r) = m.recovery_time {
        println!("  recovery time {r:.3} s");
    }
    if let Some(e) = m.ndo_rms_error {
        println!("  NDO RMS error d1 {:.4} deg/s, d2 {:.3} deg/s^2, d3 {:.4} deg/s", e[0], e[1], e[2]);
    }
    println!("  diverged: {}", if m.diverged { "yes" } else { "no" });
}

fn cmd_scenarios(action: ScenariosAction) -> Result<ExitCode> {
    match action {
        ScenariosAction::List => {
            for name in presets::names() {
                let s = Scenario::load(name)?;
                println!("{name:<8} {}", s.description);
            }
        }
        ScenariosAction::Show { name } => {
            let text = presets::get(&name).ok_or_else(|| {
                anyhow::anyhow!("unknown preset '{name}' (available: {})", presets::names().join(", "))
            })?;
            print!("{text}");
        }
    }
    Ok(ExitCode::SUCCESS)
}
