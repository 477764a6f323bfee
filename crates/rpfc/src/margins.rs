//! `rpfc margins`: parse, call [`rpfc_sim::jobs::margins::run`] (one point or a sweep),
//! write, print, map the verdict to the exit code (0 every requirement holds and the
//! nonlinear loop agrees, 1 otherwise, 2 an error).

use std::process::ExitCode;

use anyhow::Result;
use rpfc_sim::analysis;
use rpfc_sim::controllers::ControllerKind;
use rpfc_sim::jobs::margins::{self, Job, Requirements};
use rpfc_sim::output;
use rpfc_sim::scenario::Scenario;

use crate::args::MarginsArgs;
use crate::{kinds, note_commit};

pub(crate) fn cmd_margins(args: MarginsArgs) -> Result<ExitCode> {
    let scenario = Scenario::load(&args.scenario)?;
    let alphas = analysis::files::parse_alphas(&args.alpha)?;
    let requirements = Requirements::new(args.require_gm, args.require_pm, args.require_dm)?;
    if let Some(w) = analysis::condition::alpha_warning(&alphas) {
        eprintln!("{w}");
    }
    let controllers = match args.controller {
        Some(c) => vec![c.0],
        None if args.controllers.is_empty() => ControllerKind::ALL.to_vec(),
        None => kinds(&args.controllers),
    };
    let job = Job {
        scenario: &scenario,
        controllers,
        alphas,
        corners: args.corners,
        at: args.at,
        verify: args.verify,
        threads: args.threads.map(|t| t as usize),
        requirements,
    };
    // an output directory that may not be written is refused before the analysis
    if let Some(dir) = &args.out {
        output::check_target(dir, output::OutputKind::Margins, args.force)?;
    }
    let start = std::time::Instant::now();
    let outcome = margins::run(&job, &std::sync::atomic::AtomicUsize::new(0))?;
    let written = match &args.out {
        Some(dir) => {
            let (c, names) = outcome.write(dir, args.force)?;
            note_commit(&c);
            Some((dir, names))
        }
        None => None,
    };
    match &outcome.point {
        Some(_) => {
            out!("{}", analysis::files::text_summary(&outcome.rows[0]));
            if !job.requirements.is_empty() {
                let requirements = outcome.summary.split_once("## Requirements").map(|(_, r)| r);
                out!("{}", requirements.map(|r| format!("requirements{r}")).unwrap_or_default());
            }
        }
        None => {
            out!("{}", outcome.summary);
            outln!("\n{} cases in {:.2} s", outcome.rows.len(), start.elapsed().as_secs_f64());
        }
    }
    if let Some((dir, names)) = written {
        outln!("wrote {}/: {}", output::shown(dir), names.join(", "));
    }
    if !outcome.verified() {
        eprintln!("the nonlinear loop disagrees with the linear margins");
    }
    if outcome.unverified() {
        eprintln!("--verify: not verified: the linear loop at this point is unstable or cannot be trimmed, so it has no margins to fly");
        return Ok(ExitCode::from(1));
    }
    if outcome.pass && outcome.verified() {
        Ok(ExitCode::SUCCESS)
    } else {
        if !outcome.pass {
            eprintln!("a requirement failed");
        }
        Ok(ExitCode::from(1))
    }
}
