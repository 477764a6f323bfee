//! `rpfc margins`: parse, call [`rpfc_sim::jobs::margins`] (one point) or
//! [`rpfc_sim::jobs::sweep`] (many), write, print, map the verdict to the exit code (0 every
//! requirement holds and the nonlinear loop agrees, 1 otherwise, 2 an error).

use std::process::ExitCode;

use anyhow::Result;
use rpfc_sim::analysis;
use rpfc_sim::controllers::ControllerKind;
use rpfc_sim::output::{self, OutputKind, StagedDir};
use rpfc_sim::scenario::Scenario;

use crate::args::MarginsArgs;
use crate::{commit, kinds};

pub(crate) fn cmd_margins(args: MarginsArgs) -> Result<ExitCode> {
    use analysis::files;
    use rpfc_sim::jobs::margins::Requirements;
    let scenario = Scenario::load(&args.scenario)?;
    let alphas = files::parse_alphas(&args.alpha)?;
    let req = Requirements::new(args.require_gm, args.require_pm, args.require_dm)?;
    if let Some(w) = analysis::condition::alpha_warning(&alphas) {
        eprintln!("{w}");
    }
    let kinds = match args.controller {
        Some(c) => vec![c.0],
        None if args.controllers.is_empty() => ControllerKind::ALL.to_vec(),
        None => kinds(&args.controllers),
    };
    let single = kinds.len() == 1 && alphas.len() == 1 && !args.corners;
    if args.verify && !single {
        anyhow::bail!("--verify: expected one controller and one --alpha value, without --corners");
    }
    let staged = args.out.as_deref().map(|dir| StagedDir::new(dir, OutputKind::Margins, args.force)).transpose()?;
    let start = std::time::Instant::now();
    let mut written: Vec<&str> = vec![];
    let mut unverified = false;
    let (rows, text) = if single {
        let options = rpfc_sim::jobs::margins::PointOptions { at: args.at, verify: args.verify };
        let (a, m) = rpfc_sim::jobs::margins::point(&scenario, kinds[0], alphas[0], options)?;
        // nothing to verify on a loop without margins (unstable, or no trim): said, exit 1
        unverified = m.verification.as_ref().is_some_and(Vec::is_empty);
        if let Some(staged) = &staged {
            for (name, bytes) in rpfc_sim::jobs::margins::single_point_files(&a, &m)? {
                staged.write(name, bytes)?;
                written.push(name);
            }
        }
        let text = files::text_summary(&m);
        (vec![m], text)
    } else {
        let cases = rpfc_sim::jobs::sweep::cases_at(&kinds, &alphas, args.corners, args.at);
        let progress = std::sync::atomic::AtomicUsize::new(0);
        let rows = rpfc_sim::jobs::sweep::run(&scenario, &cases, args.threads.map(|t| t as usize), &progress)?;
        if let Some(staged) = &staged {
            for (name, bytes) in rpfc_sim::jobs::margins::sweep_files(&scenario.name, &rows)? {
                staged.write(name, bytes)?;
                written.push(name);
            }
        }
        (rows, String::new())
    };
    let (summary, pass) = rpfc_sim::jobs::margins::summary_md(&scenario.name, &rows, &req);
    if let Some(staged) = staged {
        staged.write("summary.md", summary.as_bytes())?;
        commit(staged)?;
    }
    out!("{text}");
    if !single {
        out!("{summary}");
        outln!("\n{} cases in {:.2} s", rows.len(), start.elapsed().as_secs_f64());
    } else if !req.is_empty() {
        out!("{}", summary.split_once("## Requirements").map(|(_, r)| format!("requirements{r}")).unwrap_or_default());
    }
    if let Some(dir) = &args.out {
        written.push("summary.md");
        outln!("wrote {}/: {}", output::shown(dir), written.join(", "));
    }
    let verified = rows.iter().flat_map(|m| m.verification.iter().flatten()).all(|v| v.stable == v.predicted_stable);
    if !verified {
        eprintln!("the nonlinear loop disagrees with the linear margins");
    }
    if unverified {
        eprintln!("--verify: not verified: the linear loop at this point is unstable or cannot be trimmed, so it has no margins to fly");
        return Ok(ExitCode::from(1));
    }
    if pass && verified {
        Ok(ExitCode::SUCCESS)
    } else {
        if !pass {
            eprintln!("a requirement failed");
        }
        Ok(ExitCode::from(1))
    }
}
