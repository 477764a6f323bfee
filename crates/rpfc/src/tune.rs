//! `rpfc tune`: parse, call [`rpfc_sim::jobs::tune`], write, map the verdict to the exit
//! code: 0 when the tuned design passes its full verification, 1 when not (everything is
//! written either way), 130 after writing the best design so far when stopped by Ctrl-C,
//! 2 on an error.

use std::io::IsTerminal as _;
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use anyhow::{Context, Result};
use rpfc_sim::batch::Exec;
use rpfc_sim::jobs::campaign::vary::Vary;
use rpfc_sim::jobs::tune::{self, params, Objective, Progress, Tune, BIG};
use rpfc_sim::jobs::worst_case::Ended;
use rpfc_sim::output::{self, OutputKind, StagedDir};
use rpfc_sim::requirements::{PlantSet, Value};
use rpfc_sim::scenario::Scenario;

use crate::args::{Ctrl, ScenarioArg};

#[derive(clap::Args, Debug)]
pub(crate) struct TuneArgs {
    /// The requirements file (TOML; docs/requirements.md): every requirement must hold at
    /// its worst condition.
    pub(crate) requirements: PathBuf,
    /// A preset name or a scenario TOML file (its keys are the initial design).
    #[arg(long, short, value_parser = ScenarioArg)]
    pub(crate) scenario: String,
    /// The controller.
    #[arg(long, short, value_enum)]
    pub(crate) controller: Ctrl,
    /// Comma-separated controller keys to tune (pfc.rise_time, pfc.coincidence,
    /// pfc.base_functions, ndo.gains, sdre.q, sdre.r, iol_eso.control_bandwidth, ...).
    #[arg(long, value_delimiter = ',', required = true)]
    pub(crate) params: Vec<String>,
    /// A key's range, KEY=LO:HI (repeatable; every element of an array key).
    #[arg(long, value_name = "KEY=LO:HI", value_parser = |s: &str| s.parse::<Vary>())]
    pub(crate) range: Vec<Vary>,
    /// The run metric to minimise (iae, ise, offset, tv_u, ...).
    #[arg(long)]
    pub(crate) minimize: String,
    /// The statistic over the objective's conditions: max, mean or pN (p95).
    #[arg(long, default_value = "max")]
    pub(crate) statistic: String,
    /// The objective's plants, comma-separated: scenario (its own, the default), nominal,
    /// corners, monte-carlo.
    #[arg(long, value_delimiter = ',', default_value = "scenario")]
    pub(crate) objective_plants: Vec<String>,
    /// Monte Carlo draws of the objective's monte-carlo plant set.
    #[arg(long, default_value_t = 100)]
    pub(crate) objective_samples: usize,
    /// Seed of the random starts.
    #[arg(long, default_value_t = 1)]
    pub(crate) seed: u64,
    /// Random starts per round beside the warm start.
    #[arg(long, default_value_t = 2)]
    pub(crate) starts: usize,
    /// The most design evaluations in all.
    #[arg(long, default_value_t = 300)]
    pub(crate) max_evaluations: usize,
    /// The most time (s) of the search (then the best design so far is verified and written).
    #[arg(long, allow_hyphen_values = true)]
    pub(crate) max_time: Option<f64>,
    /// The most rounds (optimise on the active conditions, verify on all, add the worst).
    #[arg(long, default_value_t = 4)]
    pub(crate) rounds: usize,
    /// Worst failing conditions added per failing requirement and round.
    #[arg(long, default_value_t = 2)]
    pub(crate) add_per_round: usize,
    /// Worker threads (default: all cores). The output does not depend on it.
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..=1024))]
    pub(crate) threads: Option<u64>,
    /// Tune a gain schedule: at every point of the grid --mach x --altitude (at most 8
    /// values per axis, 32 points), written as grids over Mach x altitude.
    #[arg(long)]
    pub(crate) envelope: bool,
    /// The schedule's Mach numbers (with --envelope): one value or lo:hi:step (2:4:0.5).
    #[arg(long, allow_hyphen_values = true)]
    pub(crate) mach: Option<String>,
    /// The schedule's altitudes (m, with --envelope): one value or lo:hi:step (0:20000:5000).
    #[arg(long, allow_hyphen_values = true)]
    pub(crate) altitude: Option<String>,
    /// Output directory.
    #[arg(long, short)]
    pub(crate) out: PathBuf,
    /// Replace an earlier rpfc output in --out (never a directory rpfc did not write).
    #[arg(long)]
    pub(crate) force: bool,
}

fn over(s: &str) -> Result<rpfc_sim::requirements::Over> {
    use rpfc_sim::requirements::Over;
    let p = s.strip_prefix('p').and_then(|p| p.parse::<f64>().ok()).filter(|p| *p > 0.0 && *p <= 100.0);
    match (s, p) {
        ("max", _) => Ok(Over::Max),
        ("mean", _) => Ok(Over::Mean),
        (_, Some(p)) => Ok(Over::Percentile(p)),
        _ => anyhow::bail!("--statistic = {s:?}: expected max, mean or pN with 0 < N <= 100 (p95)"),
    }
}

fn plants(list: &[String]) -> Result<Vec<PlantSet>> {
    let mut out = Vec::new();
    for s in list {
        let p =
            PlantSet::ALL.iter().find(|p| p.1 == s && p.0 != PlantSet::WorstCase).map(|p| p.0).with_context(|| {
                format!("--objective-plants = {s:?}: expected scenario, nominal, corners or monte-carlo")
            })?;
        if out.contains(&p) {
            anyhow::bail!("--objective-plants = {s:?}: expected each plant set once");
        }
        out.push(p);
    }
    Ok(out)
}

/// `--mach` and `--altitude`, checked against `--envelope` (`None`: no schedule).
fn axes(args: &TuneArgs) -> Result<Option<(Vec<f64>, Vec<f64>)>> {
    use rpfc_sim::rpfc_core::atmosphere::{MAX_ALTITUDE, MIN_ALTITUDE};
    if !args.envelope {
        for (flag, v) in [("--mach", &args.mach), ("--altitude", &args.altitude)] {
            if let Some(v) = v {
                anyhow::bail!(
                    "{flag} = {}: expected it only with --envelope (a schedule over Mach x altitude)",
                    rpfc_sim::text::escape_controls(v)
                );
            }
        }
        return Ok(None);
    }
    let (Some(m), Some(h)) = (&args.mach, &args.altitude) else {
        anyhow::bail!("--envelope: expected --mach and --altitude (the schedule's grid, e.g. --mach 2:4:0.5 --altitude 0:20000:5000)");
    };
    let mach = rpfc_sim::jobs::envelope::parse_axis("mach", m, MACH_RANGE[0], MACH_RANGE[1])?;
    let altitude = rpfc_sim::jobs::envelope::parse_axis("altitude", h, MIN_ALTITUDE, MAX_ALTITUDE)?;
    Ok(Some((mach, altitude)))
}

/// `--mach`'s accepted range (`rpfc envelope`'s).
const MACH_RANGE: [f64; 2] = [0.1, 20.0];

/// One progress line.
fn line(p: &Progress, max: usize, elapsed: f64) -> String {
    let best = match p.best() {
        None => "no design yet".to_string(),
        Some(c) if c < BIG => format!("best objective {c:.6}"),
        Some(c) if c < 1e8 => format!("no feasible design yet, smallest violation {:.4}", c - BIG),
        Some(_) => "no valid design yet".to_string(),
    };
    let verifying = if p.in_verification.load(Ordering::Relaxed) {
        format!("; verifying on every condition ({} evaluations)", p.verifying.load(Ordering::Relaxed))
    } else {
        String::new()
    };
    format!(
        "tune: round {}, {}/{max} designs, {best}{verifying} ({elapsed:.0} s)",
        p.round.load(Ordering::Relaxed),
        p.evaluations.load(Ordering::Relaxed)
    )
}

pub(crate) fn cmd_tune(args: TuneArgs) -> Result<ExitCode> {
    let shown = output::shown(&args.requirements);
    let text = rpfc_sim::de::read_text(&args.requirements, 1 << 20)
        .map_err(|e| anyhow::anyhow!("requirements file {shown}: {e}"))?;
    let reqs = rpfc_sim::requirements::file::parse(&text).with_context(|| format!("requirements file {shown}"))?;
    let grid = axes(&args)?;
    let scenario = Scenario::load(&args.scenario)?;
    let metric = rpfc_sim::requirements::file::metric(&args.minimize, None, &|k| {
        if k == "metric" {
            "--minimize".into()
        } else {
            format!("--{k}")
        }
    })?;
    let params = params::params(&scenario, &args.params, &args.range)?;
    let t = Tune {
        requirements: reqs,
        scenario,
        controller: args.controller.0,
        params,
        objective: Objective {
            metric,
            over: over(&args.statistic)?,
            plants: plants(&args.objective_plants)?,
            samples: args.objective_samples,
        },
        seed: args.seed,
        starts: args.starts,
        max_evaluations: args.max_evaluations,
        max_time: args.max_time,
        max_rounds: args.rounds,
        add_per_round: args.add_per_round,
    };
    // every setting and condition checked before anything is written
    // (a bad setting names its flag; a requirement that does not fit, its file)
    t.validate().map_err(|e| match e {
        rpfc_sim::batch::BatchError::Invalid { ref field, .. } if crate::flags::flag_of(field).is_some() => {
            anyhow::Error::from(e)
        }
        e => anyhow::Error::from(e).context(format!("requirements file {shown}")),
    })?;
    if let Some(axes) = grid {
        return cmd_tune_schedule(&args, t, text, axes);
    }
    let staged = StagedDir::new(&args.out, OutputKind::Tune, args.force)?;
    let start = Instant::now();
    crate::SOFT_STOP.store(true, Ordering::SeqCst);
    let progress = Progress::default();
    let exec = Exec::threads(args.threads.map(|t| t as usize));
    let done = AtomicBool::new(false);
    let every = if std::io::stderr().is_terminal() { Duration::from_secs(2) } else { crate::progress::LOG_EVERY };
    let tuned = std::thread::scope(|s| {
        s.spawn(|| {
            let mut next = every;
            while !done.load(Ordering::Relaxed) {
                std::thread::sleep(Duration::from_millis(100));
                if start.elapsed() >= next {
                    next += every;
                    eprintln!("{}", line(&progress, t.max_evaluations, start.elapsed().as_secs_f64()));
                }
            }
        });
        let r = tune::tune(&t, &exec, &progress, &crate::STOP);
        done.store(true, Ordering::Relaxed);
        r
    });
    crate::SOFT_STOP.store(false, Ordering::SeqCst);
    let tuned = tuned?;
    let files = tune::write_into(&tuned, &text, &staged)?;
    crate::commit(staged)?;
    let d = &tuned.history[tuned.best];
    let objective = match &d.objective {
        Value::Number(x) => format!("{x} {}", t.objective.metric.unit().name()),
        Value::Unbounded => "unbounded".into(),
        Value::Unavailable(w) => format!("cannot be evaluated ({w})"),
    };
    let values: Vec<String> = t
        .names()
        .iter()
        .zip(&d.values)
        .map(|(n, v)| format!("{n}={}", rpfc_sim::requirements::fmt_number(*v)))
        .collect();
    let pass = tuned.verification.pass();
    outln!("tuned: {}", values.join(" "));
    outln!(
        "{} {}: {objective}; full verification {} ({} of {} cells pass); {} designs in {} round(s), {:.1} s",
        t.objective.over.name(),
        t.objective.metric.name(),
        if pass { "PASS" } else { "FAIL" },
        tuned.verification.rows.iter().filter(|r| r.cell.pass).count(),
        tuned.verification.rows.len(),
        tuned.history.len(),
        tuned.rounds.len(),
        start.elapsed().as_secs_f64()
    );
    let top: Vec<&str> = files.iter().filter(|f| !f.starts_with("verification/")).map(String::as_str).collect();
    outln!("wrote {}/: {}, verification/", output::shown(&args.out), top.join(", "));
    match tuned.ended {
        Ended::Stopped => {
            eprintln!("stopped: the best design so far was verified and written");
            Ok(ExitCode::from(130))
        }
        Ended::Time => {
            eprintln!("the time limit ended the search: the best design so far was verified and written");
            Ok(if pass { ExitCode::SUCCESS } else { ExitCode::from(1) })
        }
        Ended::Budget if pass => Ok(ExitCode::SUCCESS),
        Ended::Budget => {
            eprintln!("the tuned design fails its full verification (summary.md names the binding requirements)");
            Ok(ExitCode::from(1))
        }
    }
}

/// `rpfc tune --envelope`: the schedule over `axes` ([`rpfc_sim::jobs::tune::schedule`]).
fn cmd_tune_schedule(args: &TuneArgs, t: Tune, text: String, axes: (Vec<f64>, Vec<f64>)) -> Result<ExitCode> {
    use rpfc_sim::jobs::tune::schedule::{tune_schedule, PointTuned, ScheduleProgress, ScheduleTune};
    let shown = output::shown(&args.requirements);
    let s = ScheduleTune { tune: t, requirements_text: text, mach: axes.0, altitude: axes.1 };
    s.validate().map_err(|e| match e {
        rpfc_sim::batch::BatchError::Invalid { ref field, .. }
            if crate::flags::flag_of(field).is_some() || field == "grid points" =>
        {
            anyhow::Error::from(e)
        }
        e => anyhow::Error::from(e).context(format!("requirements file {shown}")),
    })?;
    let staged = StagedDir::new(&args.out, OutputKind::Tune, args.force)?;
    let start = Instant::now();
    crate::SOFT_STOP.store(true, Ordering::SeqCst);
    let progress = ScheduleProgress::default();
    let exec = Exec::threads(args.threads.map(|t| t as usize));
    let done = AtomicBool::new(false);
    let every = if std::io::stderr().is_terminal() { Duration::from_secs(2) } else { crate::progress::LOG_EVERY };
    let total = s.points();
    let on_point = |p: &PointTuned, total: usize| {
        let d = &p.tuned.history[p.tuned.best];
        let objective = match &d.objective {
            Value::Number(x) => format!("{} {x:.6}", s.tune.objective.metric.name()),
            _ => format!("{} not available", s.tune.objective.metric.name()),
        };
        eprintln!(
            "tune: point {}/{total} (Mach {}, {} m): {}, {objective}, {} designs; the scenario's design {} ({:.0} s)",
            p.order + 1,
            rpfc_sim::requirements::fmt_number(p.mach),
            rpfc_sim::requirements::fmt_number(p.altitude),
            if p.pass() { "PASS" } else { "FAIL" },
            p.tuned.history.len(),
            if p.tuned.paper.pass() { "passes" } else { "fails" },
            start.elapsed().as_secs_f64()
        );
    };
    let scheduled = std::thread::scope(|sc| {
        sc.spawn(|| {
            let mut next = every;
            while !done.load(Ordering::Relaxed) {
                std::thread::sleep(Duration::from_millis(100));
                if start.elapsed() >= next {
                    next += every;
                    let elapsed = start.elapsed().as_secs_f64();
                    if progress.verifying_schedule.load(Ordering::Relaxed) {
                        eprintln!(
                            "tune: verifying the schedule over the envelope ({} evaluations) ({elapsed:.0} s)",
                            progress.tune.verifying.load(Ordering::Relaxed)
                        );
                    } else {
                        let point = progress.point.load(Ordering::Relaxed);
                        eprintln!(
                            "{}",
                            line(&progress.tune, s.tune.max_evaluations, elapsed).replacen(
                                "tune: ",
                                &format!("tune: point {point}/{total}, "),
                                1
                            )
                        );
                    }
                }
            }
        });
        let r = tune_schedule(&s, &exec, &progress, &crate::STOP, &on_point);
        done.store(true, Ordering::Relaxed);
        r
    });
    crate::SOFT_STOP.store(false, Ordering::SeqCst);
    let scheduled = scheduled?;
    let files = tune::write_schedule_into(&scheduled, &staged)?;
    crate::commit(staged)?;
    let passing = scheduled.points.iter().filter(|p| p.pass()).count();
    let paper = scheduled.points.iter().filter(|p| p.tuned.paper.pass()).count();
    let designs: usize = scheduled.points.iter().map(|p| p.tuned.history.len()).sum();
    outln!(
        "schedule: {} of {total} points tuned, {passing} pass (the scenario's own design: {paper}); {designs} designs, {:.1} s",
        scheduled.points.len(),
        start.elapsed().as_secs_f64()
    );
    match &scheduled.verification {
        Some(v) => outln!(
            "the schedule's verification over the grid and its midpoints: {} ({} of {} cells pass, {} conditions)",
            if v.pass() { "PASS" } else { "FAIL" },
            v.rows.iter().filter(|r| r.cell.pass).count(),
            v.rows.len(),
            v.cases.len()
        ),
        None => outln!("the schedule was not verified (stopped)"),
    }
    let top: Vec<&str> = files
        .iter()
        .filter(|f| !f.starts_with("verification/") && !f.starts_with("points/"))
        .map(String::as_str)
        .collect();
    outln!("wrote {}/: {}, points/, verification/", output::shown(&args.out), top.join(", "));
    let pass = scheduled.pass();
    match scheduled.ended {
        Ended::Stopped => {
            eprintln!("stopped: the points tuned so far (the last one's best design so far) were written");
            Ok(ExitCode::from(130))
        }
        _ if pass => Ok(ExitCode::SUCCESS),
        _ => {
            eprintln!("the schedule does not pass every check (summary.md names the failing requirements)");
            Ok(ExitCode::from(1))
        }
    }
}
