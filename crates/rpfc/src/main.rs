//! `rpfc`: the command-line front end. A thin layer over `rpfc-sim`: parse arguments,
//! load and validate the scenario, run, write the outputs all-or-nothing, print a summary.
//!
//! Exit codes: 0 success, 1 the run worked but a requested check failed, 2 an error
//! (bad arguments, bad scenario, I/O).

use std::process::ExitCode;

mod args;
mod flags;
mod progress;

use args::*;

/// `println!` that ignores a closed stdout (`rpfc ... | head -1`: the exit code stays the
/// run's, 0 / 1 / 2, never a panic) but remembers any other write error (a full disk
/// behind `> file`), which makes the command exit 2 ([`stdout_failed`]).
macro_rules! outln {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        let r = writeln!(std::io::stdout().lock(), $($arg)*);
        crate::note_stdout(r);
    }};
}

/// `print!`, as [`outln!`].
macro_rules! out {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        let r = write!(std::io::stdout().lock(), $($arg)*);
        crate::note_stdout(r);
    }};
}

mod campaign;
mod envelope;
mod margins;
mod tune;
mod verify;
mod worst_case;

static STDOUT_ERROR: std::sync::OnceLock<String> = std::sync::OnceLock::new();

fn note_stdout(r: std::io::Result<()>) {
    if let Err(e) = r {
        if e.kind() != std::io::ErrorKind::BrokenPipe {
            let _ = STDOUT_ERROR.set(e.to_string());
        }
    }
}

/// The first error writing to stdout other than a closed pipe, after a flush.
fn stdout_failed() -> Option<String> {
    use std::io::Write as _;
    note_stdout(std::io::stdout().lock().flush());
    STDOUT_ERROR.get().cloned()
}

use anyhow::{Context, Result};
use clap::Parser;
use rpfc_sim::compare;
use rpfc_sim::controllers::ControllerKind;
use rpfc_sim::jobs::campaign::manifest::Manifest;
use rpfc_sim::jobs::{fly, reproduce};
use rpfc_sim::metrics::Metrics;
use rpfc_sim::output::{self, OutputKind, StagedDir};
use rpfc_sim::scenario::{presets, Scenario};

fn main() -> ExitCode {
    // SIGINT / SIGTERM: remove this run's temporary output, then exit 130
    let _ = ctrlc::set_handler(|| {
        // a command that keeps its best result stops on the first Ctrl-C and writes it
        if SOFT_STOP.load(std::sync::atomic::Ordering::SeqCst) && !STOP.swap(true, std::sync::atomic::Ordering::SeqCst)
        {
            eprintln!("stopping: the best result so far will be written (Ctrl-C again to abort without writing)");
            return;
        }
        eprintln!("interrupted: temporary output removed, nothing written");
        output::remove_staged_dirs_and_exit(130)
    });
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) => {
            use clap::error::ErrorKind;
            if matches!(
                e.kind(),
                ErrorKind::DisplayHelp
                    | ErrorKind::DisplayVersion
                    | ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand
            ) {
                let _ = e.print();
                return if e.kind() == ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand {
                    ExitCode::from(2)
                } else {
                    ExitCode::SUCCESS
                };
            }
            // one line: the reason, and where to look
            let text = e.render().to_string();
            let reason: Vec<&str> = text
                .lines()
                .take_while(|l| !l.starts_with("Usage:") && !l.starts_with("For more information"))
                .map(str::trim)
                .filter(|l| !l.is_empty())
                .collect();
            let reason = if reason.is_empty() { "error: bad arguments".to_string() } else { reason.join(" ") };
            eprintln!("{} (see '{}')", rpfc_sim::text::bounded_message(&reason), help_pointer());
            return ExitCode::from(2);
        }
    };
    let result = dispatch(cli);
    for n in output::take_notes() {
        eprintln!("warning: {}", rpfc_sim::text::bounded_message(&n));
    }
    let code = match result {
        Ok(code) => code,
        Err(mut e) => {
            // one line, whatever the input it quotes; the library's fields named as flags
            flags::name_flags(&mut e);
            eprintln!("error: {}", rpfc_sim::text::bounded_message(&format!("{e:#}")));
            return ExitCode::from(2);
        }
    };
    match stdout_failed() {
        // the output directory is the command's product: it is in place, so the exit code
        // stays the run's (exit 2 always means that nothing was written)
        Some(e) if COMMITTED.get().is_some() => {
            eprintln!(
                "warning: writing to standard output: {e}; the output directory was written (its files hold what was not printed)"
            );
            code
        }
        Some(e) => {
            eprintln!("error: writing to standard output: {e}");
            ExitCode::from(2)
        }
        None => code,
    }
}

/// Set by a command that writes its best result so far when stopped (`worst-case`).
static SOFT_STOP: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);
/// Set by the first Ctrl-C when [`SOFT_STOP`] is.
static STOP: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

/// Set once an output directory is in place.
static COMMITTED: std::sync::OnceLock<()> = std::sync::OnceLock::new();

fn committed() {
    let _ = COMMITTED.set(());
}

/// Where a user with bad arguments should look: the subcommand's help when one was
/// named (`rpfc run --help`, `rpfc campaign merge --help`), else `rpfc --help`.
fn help_pointer() -> String {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let subs = [
        "run",
        "compare",
        "reproduce",
        "timing",
        "campaign",
        "envelope",
        "scenarios",
        "plot",
        "flight-condition",
        "margins",
        "verify",
        "worst-case",
        "tune",
    ];
    match args.iter().find(|a| !a.starts_with('-')) {
        Some(sub) if subs.contains(&sub.as_str()) => {
            let nested = args.iter().skip_while(|a| *a != sub).nth(1);
            match (sub.as_str(), nested.map(String::as_str)) {
                ("campaign", Some("merge")) => "rpfc campaign merge --help".into(),
                ("envelope", Some("merge")) => "rpfc envelope merge --help".into(),
                ("verify", Some("merge")) => "rpfc verify merge --help".into(),
                ("campaign", Some("show-run")) => "rpfc campaign show-run --help".into(),
                ("scenarios", Some(n @ ("list" | "show"))) => format!("rpfc scenarios {n} --help"),
                _ => format!("rpfc {sub} --help"),
            }
        }
        _ => "rpfc --help".into(),
    }
}

fn dispatch(cli: Cli) -> Result<ExitCode> {
    match cli.command {
        Command::Run { controller, opts } => cmd_run(controller.0, opts),
        Command::Compare { controllers, opts } => cmd_compare(&kinds(&controllers), opts),
        Command::Reproduce { out, seed, requirements, force } => {
            cmd_reproduce(&out, seed, requirements.as_deref(), force)
        }
        Command::Campaign { action: Some(CampaignAction::Merge { merge, requirements, x_scale }), .. } => {
            campaign::cmd_merge(&merge, &requirements, x_scale.scale())
        }
        Command::Campaign { action: Some(CampaignAction::ShowRun { dir, run }), .. } => cmd_show_run(&dir, run),
        Command::Campaign { action: None, args } => campaign::cmd_campaign(args),
        Command::Envelope { action: Some(EnvelopeAction::Merge(merge)), .. } => envelope::cmd_merge(&merge),
        Command::Envelope { action: None, args } => envelope::cmd_envelope(args),
        Command::Timing { scenario, controllers, repeats } => {
            cmd_timing(&scenario, &kinds(&controllers), repeats as usize)
        }
        Command::Plot { dir, window, out, force } => cmd_plot(&dir, window.as_deref(), out.as_deref(), force),
        Command::FlightCondition { mach, altitude, alpha, json } => cmd_flight_condition(mach, altitude, alpha, json),
        Command::Margins(args) => margins::cmd_margins(args),
        Command::Verify(args) => verify::cmd_verify(args),
        Command::WorstCase(args) => worst_case::cmd_worst_case(args),
        Command::Tune(args) => tune::cmd_tune(args),
        Command::Scenarios { action } => cmd_scenarios(action.unwrap_or(ScenariosAction::List)),
    }
}

/// The controllers in the order given, each once.
fn unique(kinds: &[ControllerKind]) -> Vec<ControllerKind> {
    let mut out: Vec<ControllerKind> = Vec::with_capacity(kinds.len());
    for k in kinds {
        if !out.contains(k) {
            out.push(*k);
        }
    }
    out
}

fn load(spec: &str, equal_noise: bool) -> Result<Scenario> {
    let mut scenario = Scenario::load(spec)?;
    if equal_noise {
        scenario.noise.iol_eso_alpha = None;
    }
    Ok(scenario)
}

fn cmd_compare(kinds: &[ControllerKind], opts: FlyOpts) -> Result<ExitCode> {
    let FlyOpts { scenario, seed, out, force, equal_noise, plot } = opts;
    let scenario = &load(&scenario, equal_noise)?;
    let kinds = unique(kinds);
    if kinds.is_empty() {
        anyhow::bail!("--controllers: give at least one of {}", ControllerKind::valid_names());
    }
    let staged = out.as_deref().map(|dir| StagedDir::new(dir, OutputKind::Compare, force)).transpose()?;
    let seed = seed.unwrap_or(scenario.seed);
    let rows = fly::compare_into(staged.as_ref(), scenario, &kinds, seed, plot)?;
    if let Some(staged) = staged {
        commit(staged)?;
    }
    if scenario.description.is_empty() {
        outln!("{} (seed {seed})", rpfc_sim::text::escape_controls(&scenario.name));
    } else {
        outln!(
            "{} (seed {seed}): {}",
            rpfc_sim::text::escape_controls(&scenario.name),
            rpfc_sim::text::escape_controls(&scenario.description)
        );
    }
    out!("{}", compare::table(&rows));
    if let Some(dir) = &out {
        outln!(
            "wrote {}/: summary.csv, summary.json, <controller>/trace.csv, <controller>/metrics.json{}",
            output::shown(dir),
            if plot { ", figure.svg, figure.png" } else { "" }
        );
    }
    Ok(ExitCode::SUCCESS)
}

fn cmd_run(kind: ControllerKind, opts: FlyOpts) -> Result<ExitCode> {
    let FlyOpts { scenario, seed, out, force, equal_noise, plot } = opts;
    let scenario = &load(&scenario, equal_noise)?;
    let staged = out.as_deref().map(|dir| StagedDir::new(dir, OutputKind::Run, force)).transpose()?;
    let seed = seed.unwrap_or(scenario.seed);
    let m = fly::run_into(staged.as_ref(), scenario, kind, seed, plot)?;
    if let Some(staged) = staged {
        commit(staged)?;
    }
    print_summary(&m);
    if let Some(dir) = &out {
        outln!(
            "wrote {}/: trace.csv, metrics.json{}",
            output::shown(dir),
            if plot { ", figure.svg, figure.png" } else { "" }
        );
    }
    Ok(ExitCode::SUCCESS)
}

/// Move a finished output into place; say so when an old output had to be kept.
fn commit(staged: StagedDir) -> Result<()> {
    note_commit(&staged.commit()?);
    Ok(())
}

/// Note that the output is committed, and warn when the previous output it replaced
/// could not be removed whole.
fn note_commit(c: &output::Committed) {
    committed();
    if let Some(kept) = &c.kept {
        eprintln!(
            "warning: the previous output could not be removed whole (a file appeared in it or cannot be deleted); what is left of it is in {}",
            output::shown(kept)
        );
    }
}

fn cmd_timing(spec: &str, kinds: &[ControllerKind], repeats: usize) -> Result<ExitCode> {
    let scenario = Scenario::load(spec)?;
    let max = rpfc_sim::timing::max_repeats(&scenario);
    if repeats > max {
        anyhow::bail!(
            "--repeats = {repeats}: expected at most {max} for this scenario ({} steps; at most {} control steps are timed per controller)",
            scenario.steps(),
            rpfc_sim::timing::MAX_TIMED_STEPS
        );
    }
    let rows = rpfc_sim::timing::time_controllers(&scenario, kinds, repeats).context("building a controller")?;
    if cfg!(debug_assertions) {
        eprintln!("note: a debug build; time a release build (cargo run --release -p rpfc -- timing)");
    }
    outln!(
        "{}: control-step time over {} runs of {} steps ({} logical CPUs)",
        scenario.name,
        repeats,
        scenario.steps(),
        std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1)
    );
    outln!("| controller | median (us) | p99 (us) | max (us) | closed loop, whole run (ms) |");
    outln!("|---|---:|---:|---:|---:|");
    for r in rows {
        outln!(
            "| {} | {:.3} | {:.3} | {:.3} | {:.3} |",
            r.kind,
            r.median_ns as f64 / 1e3,
            r.p99_ns as f64 / 1e3,
            r.max_ns as f64 / 1e3,
            r.loop_ns as f64 / 1e6
        );
    }
    Ok(ExitCode::SUCCESS)
}

fn cmd_reproduce(
    out: &std::path::Path,
    seed: Option<u64>,
    requirements: Option<&std::path::Path>,
    force: bool,
) -> Result<ExitCode> {
    use rpfc_sim::jobs::reproduce::verification;
    let start = std::time::Instant::now();
    // the requirements read and checked against fig2 before anything is written
    let reqs = match requirements {
        None => verification::Requirements::classical()?,
        Some(path) => verification::Requirements::read(path)?,
    };
    let evaluations = reqs.plan_size()?;
    // the tuned-design section: the shipped design against the shipped headline file
    let design = reproduce::tuned::Design::shipped()?;
    let headline = verification::Requirements::headline()?;
    let tuned_evaluations = reproduce::tuned::plan_size(&design, &headline)?;
    // the main job is re-runnable: it replaces its own earlier report (never anything else)
    let staged = StagedDir::new(out, OutputKind::Reproduce, force)?;
    let results = progress::with_progress("reproduce", "runs", reproduce::paper_runs(), |p| {
        reproduce::run_paper_counted(seed, p)
    })?;
    let verified = progress::with_progress("verify", "evaluations", evaluations, |p| {
        verification::run(reqs, &rpfc_sim::batch::Exec::threads(None), p)
    })?;
    let tuned = progress::with_progress("tuned design", "runs and evaluations", tuned_evaluations, |p| {
        reproduce::tuned::run(&results, design, headline, &rpfc_sim::batch::Exec::threads(None), p)
    })?;
    let provenance = rpfc_sim::jobs::reproduce::html::Provenance::capture(seed);
    let claims = reproduce::write_report_with(&staged, &results, &verified, &tuned, &provenance)?;
    commit(staged)?;
    for r in &results {
        outln!("{}: {}", r.scenario.name, r.scenario.description);
        let rows: Vec<Metrics> = r.entries.iter().map(|e| e.metrics.clone()).collect();
        outln!("{}", compare::table(&rows));
    }
    outln!("| claim | verdict |\n|---|---|");
    for c in &claims {
        outln!("| {}. {} | {} |", c.id, c.statement, if c.pass() { "PASS" } else { "FAIL" });
    }
    if let Some(f) = verified.finding() {
        outln!("\n{}: {}", f.title, f.text);
    }
    for f in tuned.findings() {
        outln!("\n{}: {}", f.title, f.text);
    }
    outln!(
        "\nwrote {0}/: index.html, claims.md, summary.md, summary.csv, <preset>/, verification/, tuned/ in {1:.2} s",
        output::shown(out),
        start.elapsed().as_secs_f64()
    );
    if claims.iter().all(|c| c.pass()) {
        Ok(ExitCode::SUCCESS)
    } else {
        eprintln!("a claim failed: see {}/claims.md", out.display());
        Ok(ExitCode::from(1))
    }
}

fn fmt_opt(v: Option<f64>, unit: &str) -> String {
    match v {
        Some(v) => format!("{v:.4} {unit}"),
        None => "-".into(),
    }
}

fn print_summary(m: &Metrics) {
    outln!("{} / {}: {}", rpfc_sim::text::escape_controls(&m.scenario), m.controller, m.termination);
    outln!("  IAE {:.4} deg s   RMS error {:.4} deg   max |e| {:.3} deg", m.iae, m.rms_error, m.max_abs_error);
    const SHOWN: usize = 8;
    let offs: Vec<String> = m
        .offsets
        .iter()
        .take(SHOWN)
        .map(|o| format!("[{}, {}] {}", o.t0, o.t1, fmt_opt(o.mean_error, "deg")))
        .collect();
    if !offs.is_empty() {
        let more = m.offsets.len().saturating_sub(SHOWN);
        let tail = if more > 0 { format!("; ... {more} more (metrics.json)") } else { String::new() };
        outln!("  steady offsets: {}{tail}", offs.join("; "));
    }
    outln!(
        "  max |u| {:.3} deg   total variation of u {:.2} deg   at limit {:.1} %",
        m.max_abs_u,
        m.u_total_variation,
        100.0 * m.u_at_limit_fraction
    );
    if let Some(r) = m.recovery_time {
        outln!("  recovery time {r:.3} s");
    }
    if let Some(e) = m.ndo_rms_error {
        outln!("  NDO RMS error d1 {:.4} deg/s, d2 {:.3} deg/s^2, d3 {:.4} deg/s", e[0], e[1], e[2]);
    }
    outln!("  diverged: {}", if m.diverged { "yes" } else { "no" });
    outln!("  limit cycle: {}", rpfc_sim::compare::limit_cycle_cell(m));
}

fn cmd_flight_condition(mach: f64, altitude: f64, alpha: f64, json: bool) -> Result<ExitCode> {
    use rpfc_sim::analysis::condition;
    let servo = rpfc_sim::plant::ServoLimits::default();
    let fc =
        condition::flight_condition(rpfc_core::AirframeParams::default(), mach, altitude, alpha, servo.position_limit)?;
    if json {
        outln!("{}", serde_json::to_string_pretty(&fc)?);
        return Ok(ExitCode::SUCCESS);
    }
    outln!(
        "Mach {} at {} m (ICAO standard atmosphere), alpha {} deg; Table 1 airframe",
        fc.mach,
        fc.altitude,
        fc.alpha
    );
    outln!(
        "  temperature {:.2} K   pressure {:.1} Pa   density {:.5} kg/m^3   speed of sound {:.2} m/s",
        fc.temperature,
        fc.pressure,
        fc.density,
        fc.speed_of_sound
    );
    outln!("  speed {:.1} m/s   dynamic pressure {:.0} Pa", fc.speed, fc.dynamic_pressure);
    outln!(
        "  f1/alpha {:.4} 1/s   b1 {:.4} 1/s   f2/alpha {:.2} 1/s^2   b2 {:.2} 1/s^2",
        fc.f1_over_alpha,
        fc.b1,
        fc.f2_over_alpha,
        fc.b2
    );
    outln!(
        "  trim: fin {:.3} deg, pitch rate {:.3} deg/s{}",
        fc.trim_delta,
        fc.trim_q,
        if fc.trim_feasible {
            String::new()
        } else {
            format!(" (beyond the {} deg position limit)", servo.position_limit)
        }
    );
    let poles: Vec<String> = fc
        .open_loop_poles
        .iter()
        .map(|p| if p[1] == 0.0 { format!("{:.3}", p[0]) } else { format!("{:.3} {:+.3}j", p[0], p[1]) })
        .collect();
    outln!("  open-loop poles (airframe + servo at the trim): {} 1/s", poles.join(", "));
    if !fc.in_validity_range {
        eprintln!(
            "warning: outside the model's validity (Mach {} to {}, |alpha| <= {} deg): the numbers are an extrapolation",
            condition::MACH_RANGE[0],
            condition::MACH_RANGE[1],
            condition::ALPHA_LIMIT
        );
    }
    Ok(ExitCode::SUCCESS)
}

fn cmd_show_run(dir: &std::path::Path, run: usize) -> Result<ExitCode> {
    let path = dir.join("campaign.json");
    // the campaign.json rpfc wrote, unchanged (its marker proves it), like merge
    output::verify_written(dir, "campaign.json")?;
    let text = rpfc_sim::de::read_text(&path, 64 << 20).map_err(|e| {
        anyhow::anyhow!("{}: {e} (expected the campaign.json of a campaign output)", output::shown(&path))
    })?;
    let manifest = Manifest::from_json(&text).map_err(|e| anyhow::anyhow!("{}: {e}", output::shown(&path)))?;
    out!("{}", rpfc_sim::jobs::campaign::run_scenario_toml(&manifest, run)?);
    Ok(ExitCode::SUCCESS)
}

fn cmd_plot(
    dir: &std::path::Path,
    window: Option<&str>,
    out: Option<&std::path::Path>,
    force: bool,
) -> Result<ExitCode> {
    use rpfc_sim::{jobs::replot, plot};
    let window = window.map(replot::parse_window).transpose()?;
    let traces = replot::load(dir, window)?;
    let input = traces.figure_input();
    match out {
        None => {
            let svg = plot::figure_svg(&input)?;
            let png = plot::figure_png(&input)?;
            output::add_files(dir, &[("figure.svg", svg.as_bytes()), ("figure.png", &png)])?;
            committed();
            outln!("wrote {}/: figure.svg, figure.png", output::shown(dir));
        }
        Some(file) => {
            let bytes = match file.extension().and_then(|e| e.to_str()) {
                Some("svg") => plot::figure_svg(&input)?.into_bytes(),
                Some("png") => plot::figure_png(&input)?,
                _ => anyhow::bail!("--out {}: expected a file name ending in .svg or .png", output::shown(file)),
            };
            output::write_new_file(file, &bytes, force)?;
            committed();
            outln!("wrote {}", output::shown(file));
        }
    }
    Ok(ExitCode::SUCCESS)
}

fn cmd_scenarios(action: ScenariosAction) -> Result<ExitCode> {
    match action {
        ScenariosAction::List => {
            for name in presets::names() {
                let s = Scenario::load(name)?;
                outln!("{name:<8} {}", s.description);
            }
        }
        ScenariosAction::Show { name } => {
            let text = presets::copy_text(&name).ok_or_else(|| {
                anyhow::anyhow!("unknown preset '{name}' (available: {})", presets::names().join(", "))
            })?;
            out!("{text}");
        }
    }
    Ok(ExitCode::SUCCESS)
}
