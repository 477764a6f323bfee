//! `rpfc campaign`: Monte Carlo over the uncertainty box and its corners, parallel,
//! reproducible, shardable, streamed, on the one batch engine ([`crate::batch`]). This
//! folder holds everything of a campaign: what it samples ([`sampling`], [`vary`]), its
//! files (`runs.csv`: [`records`]; `campaign.json`: [`manifest`]; the directory:
//! [`dir`]), its statistics ([`stats`]) and acceptance checks ([`requirements`]), and the
//! verified merge of shards ([`merge`]). A job: it may import every layer below the jobs.
//!
//! # Sampling
//! The scenario's uncertainties and disturbances are the **bounds**: each of the eight
//! parameters `[Δf1, Δb1, Δf2, Δb2, Δτ, Δd1, Δd2, Δd3]` is drawn in `[-|b|, +|b|]`,
//! uniformly (default) or from a normal distribution with `σ = |b| / 2` truncated to the
//! bounds (rejection, at most 64 tries, then the uniform draw). A corner campaign runs the
//! 2^8 = 256 sign combinations (run `i`: bit `j` of `i` set = parameter `j` at `-|b|`)
//! and then the centre (all zero) as run 256.
//!
//! Run `i`'s randomness depends only on `(seed, i)`: its parameters come from ChaCha8
//! stream `2 i`, its measurement noise from stream `2 i + 1` (every controller of the run
//! sees the same noise draws). Results are collected in run order, so the number of
//! threads, the chunk size and the sharding never change a byte of the output.
//!
//! # Memory
//! A run keeps no trace: its samples go straight into the online metrics
//! ([`crate::metrics::Online`]). Runs are executed in chunks ([`Exec::chunk`]) and each chunk's
//! rows are appended to `runs.csv` at once; only the four numbers per run that the
//! percentiles and the figure need are kept.
//!
//! # Files
//! `runs.csv` (one row per run and controller), `summary.json`, `summary.md`,
//! `figure.svg` / `figure.png` (empirical CDFs of IAE and |offset| per controller) and
//! `campaign.json` (every setting that changes a result, the run range, and the SHA-256
//! of each other file, for `merge`). Statistics are computed from the numbers exactly as
//! written to `runs.csv`, so merged shards give the same files as one machine.

pub mod dir;
pub mod manifest;
pub mod merge;
pub mod records;
pub mod requirements;
pub mod sampling;
pub mod stats;
pub mod values;
pub mod vary;

use std::sync::atomic::{AtomicBool, AtomicUsize};

use crate::batch::cancel::{for_each_ordered_until, Completion};
use crate::batch::plan::shard_range;
use crate::batch::{self, for_each_ordered, invalid, BatchError, Exec};
use crate::controllers::ControllerKind;
use crate::output::StagedDir;
use crate::plant::{Disturbance, Plant, Uncertainty};
use crate::run::Run;
use crate::scenario::Scenario;
use dir::DirWriter;
use manifest::{is_plain_name, Manifest};
use records::RunRecord;
use sampling::{bounds, Mode, PARAMS};
use stats::Summary;
use vary::{Vary, VaryPlan};

/// A campaign to run.
///
/// ```
/// use std::sync::atomic::AtomicUsize;
/// use rpfc_sim::jobs::campaign::{requirements::{check_requirements, Requirement}, stats::summarize, Campaign};
/// use rpfc_sim::jobs::campaign::sampling::{Distribution, Mode};
/// use rpfc_sim::{controllers::ControllerKind, scenario::Scenario};
/// let c = Campaign {
///     scenario: Scenario::load("fig2").unwrap(),
///     seed: 1,
///     mode: Mode::MonteCarlo { samples: 4, distribution: Distribution::Uniform },
///     controllers: vec![ControllerKind::PfcNdo],
///     shard: None,
///     equal_noise: false,
///     vary: vec![],
/// };
/// let records = c.run(Some(1), &AtomicUsize::new(0)).unwrap();
/// assert_eq!(records.len(), 4);
/// let summary = summarize(&c.manifest(), &records);
/// let req: Requirement = "pfc-ndo.divergence_rate <= 0".parse().unwrap();
/// assert!(check_requirements(&summary, &[req])[0].pass);
/// ```
#[derive(Debug, Clone)]
pub struct Campaign {
    /// The scenario (timing, reference, noise, controller settings; its uncertainties and
    /// disturbances are the bounds).
    pub scenario: Scenario,
    /// Seed.
    pub seed: u64,
    /// What to run.
    pub mode: Mode,
    /// Controllers (each once).
    pub controllers: Vec<ControllerKind>,
    /// `Some((K, N))`: only shard K of N (0-based K).
    pub shard: Option<(usize, usize)>,
    /// Give IOL + ESO the same measurement noise as the others (ignore the scenario's
    /// `noise.iol_eso_alpha`); recorded in `campaign.json`.
    pub equal_noise: bool,
    /// Varied scenario keys (`--vary KEY=LO:HI`, [`vary`]); empty: the
    /// eight paper parameters only.
    pub vary: Vec<Vary>,
}

impl Campaign {
    /// Check the settings.
    pub fn validate(&self) -> Result<(), BatchError> {
        if let Mode::MonteCarlo { samples, .. } = self.mode
            && (samples == 0 || samples > sampling::MAX_SAMPLES)
        {
            return Err(invalid("samples", samples, "between 1 and 10000000"));
        }
        if self.controllers.is_empty() {
            return Err(invalid("controllers", "(none)", "at least one controller"));
        }
        // every run must be writable as a scenario file (`show-run`): TOML integers are
        // signed 64-bit
        if self.seed > i64::MAX as u64 {
            return Err(invalid(
                "seed",
                self.seed,
                "a seed from 0 to 9223372036854775807 (2^63 - 1: a scenario file holds it)",
            ));
        }
        vary::check(&self.scenario, &self.vary, self.mode == Mode::Corners)?;
        if let Some(k) =
            self.controllers.iter().enumerate().find_map(|(j, k)| self.controllers[..j].contains(k).then_some(k))
        {
            return Err(invalid("controllers", k, "each controller once"));
        }
        if !is_plain_name(&self.scenario.name) {
            return Err(invalid(
                "scenario name",
                crate::text::escape_controls(&self.scenario.name),
                "a plain name (no '/', '\\', '..' or control characters)",
            ));
        }
        crate::batch::shards::check_spec(self.shard, self.total(), "runs")?;
        let b = bounds(&self.scenario);
        for (name, v) in PARAMS.iter().zip(&b).take(5) {
            if *v >= 1.0 {
                return Err(invalid(
                    &format!("uncertainty.{name}"),
                    v,
                    "a bound below 1 in magnitude for a campaign (a sample of -1 or less is not a plant)",
                ));
            }
        }
        Ok(())
    }

    /// Runs of the whole campaign (per controller).
    pub fn total(&self) -> usize {
        self.mode.total_with(VaryPlan::new(&self.vary).extra.len())
    }

    /// The run indices this campaign (or shard) runs.
    pub fn range(&self) -> [usize; 2] {
        match self.shard {
            Some((k, n)) => shard_range(self.total(), k, n),
            None => [0, self.total()],
        }
    }

    /// The manifest of this campaign (or shard); its digests are filled in when the
    /// directory is written.
    pub fn manifest(&self) -> Manifest {
        Manifest {
            scenario: self.scenario.name.clone(),
            scenario_toml: self.scenario.to_toml(),
            seed: self.seed,
            mode: self.mode,
            controllers: self.controllers.iter().map(|k| k.name().to_string()).collect(),
            bounds: bounds(&self.scenario),
            runs: self.range(),
            shard: self.shard.map(|(k, n)| [k, n]),
            equal_noise: self.equal_noise,
            vary: self.vary.clone(),
            rpfc_version: manifest::RPFC_VERSION.to_string(),
            digests: Default::default(),
        }
    }

    /// The parameters and the signs label of run `i`.
    pub fn sample(&self, i: usize) -> ([f64; 8], String) {
        let (p, _, signs) = self.sample_varied(i);
        (p, signs)
    }

    /// The parameters, the values of the other varied keys and the signs label of run `i`.
    pub fn sample_varied(&self, i: usize) -> ([f64; 8], Vec<f64>, String) {
        sampling::sample_varied(self.seed, self.mode, &bounds(&self.scenario), &VaryPlan::new(&self.vary), i)
    }

    /// Run run `i` with every controller (no trace is kept: the samples stream into the
    /// online metrics).
    pub fn run_one(&self, i: usize) -> Result<Vec<RunRecord>, BatchError> {
        let plan = VaryPlan::new(&self.vary);
        let (p, extra, signs) = sampling::sample_varied(self.seed, self.mode, &bounds(&self.scenario), &plan, i);
        let varied;
        let sc = if extra.is_empty() {
            &self.scenario
        } else {
            varied = vary::scenario_at(&self.scenario, &plan.extra, &extra).map_err(|e| {
                let values: Vec<String> =
                    plan.extra.iter().zip(&extra).map(|(k, v)| format!("{}={v:?}", k.key)).collect();
                invalid(
                    "vary",
                    format!("{} (run {i})", values.join(" ")),
                    &format!("a value the scenario accepts ({e})"),
                )
            })?;
            &varied
        };
        let plant = Plant::new(
            sc.nominal_airframe(),
            Uncertainty { f1: p[0], b1: p[1], f2: p[2], b2: p[3], tau: p[4] },
            Disturbance { d1: p[5], d2: p[6], d3: p[7] },
            sc.servo,
        );
        self.controllers
            .iter()
            .map(|&kind| {
                let m = Run::new(sc, kind, self.seed)
                    .map_err(BatchError::Param)?
                    .with_plant(plant)
                    .with_noise(batch::plan::noise_stream(self.seed, i))
                    .with_equal_noise(self.equal_noise)
                    .fly(&mut ())
                    .metrics;
                Ok(RunRecord {
                    run: i,
                    signs: signs.clone(),
                    controller: kind,
                    params: p,
                    iae: m.iae,
                    ise: m.ise,
                    rms_error: m.rms_error,
                    max_abs_error: m.max_abs_error,
                    max_abs_offset: m.max_abs_offset,
                    max_abs_u: m.max_abs_u,
                    u_total_variation: m.u_total_variation,
                    u_at_limit_fraction: m.u_at_limit_fraction,
                    recovery_time: m.recovery_time,
                    diverged: m.diverged,
                    diverged_at: m.diverged_at,
                    trim_feasible: m.trim_feasible,
                    limit_cycle: m.limit_cycle_summary(),
                    varied: extra.clone(),
                })
            })
            .collect()
    }

    /// Run the campaign (or shard) on `threads` threads (`None`: all cores), keeping every
    /// row in memory (see [`Campaign::run_into`] to stream them to a directory); `progress`
    /// is incremented after each run.
    pub fn run(&self, threads: Option<usize>, progress: &AtomicUsize) -> Result<Vec<RunRecord>, BatchError> {
        self.validate()?;
        let [first, end] = self.range();
        let mut out = Vec::with_capacity((end - first) * self.controllers.len());
        for_each_ordered(
            &Exec::threads(threads),
            [first, end],
            progress,
            |i| self.run_one(i),
            |_, rows| {
                out.extend(rows);
                Ok(())
            },
        )?;
        Ok(out)
    }

    /// Run the campaign (or shard) into `staged`: `runs.csv` streamed in run order, one
    /// chunk at a time, then the summaries, the figure and `campaign.json`. Returns the
    /// summary; commit `staged` afterwards.
    pub fn run_into(&self, staged: &StagedDir, exec: &Exec, progress: &AtomicUsize) -> Result<Summary, BatchError> {
        self.run_into_drawn(staged, exec, progress, crate::plot::ecdf::XScale::Auto)
    }

    /// [`Campaign::run_into`] with the figure's x scale chosen.
    pub fn run_into_drawn(
        &self,
        staged: &StagedDir,
        exec: &Exec,
        progress: &AtomicUsize,
        x_scale: crate::plot::ecdf::XScale,
    ) -> Result<Summary, BatchError> {
        self.validate()?;
        let mut out = DirWriter::new(staged, self.manifest(), &self.controllers)?.x_scale(x_scale);
        for_each_ordered(
            exec,
            self.range(),
            progress,
            |i| self.run_one(i),
            |_, rows| rows.iter().try_for_each(|r| out.push(r)),
        )?;
        out.finish()
    }
}

/// The complete scenario of run `i` of the campaign a manifest describes, as TOML: the
/// campaign's scenario with run `i`'s sampled parameters written in as its uncertainties
/// and disturbances, the campaign seed, run `i`'s noise stream (`noise.stream = 2 i + 1`),
/// and the IOL + ESO noise exception removed when the campaign ran with `--equal-noise`.
/// `rpfc run --scenario` on it reproduces the run's row of `runs.csv` exactly.
pub fn run_scenario_toml(manifest: &Manifest, i: usize) -> Result<String, BatchError> {
    let (scenario, _) = manifest.check().map_err(BatchError::Manifest)?;
    if manifest.seed > i64::MAX as u64 {
        return Err(invalid(
            "seed",
            manifest.seed,
            "a seed of at most 2^63 - 1 (a scenario file cannot hold a larger one)",
        ));
    }
    let total = manifest.total();
    if i >= total {
        return Err(invalid("run", i, &format!("a run index in 0..{total} (this campaign has {total} runs)")));
    }
    let plan = VaryPlan::new(&manifest.vary);
    let (p, extra, signs) = sampling::sample_varied(manifest.seed, manifest.mode, &manifest.bounds, &plan, i);
    let mut file = vary::apply(&scenario.file, &plan.extra, &extra).map_err(|e| invalid("run", i, &e))?;
    file.uncertainty = Uncertainty { f1: p[0], b1: p[1], f2: p[2], b2: p[3], tau: p[4] };
    file.disturbance = file.disturbance.with_constants(Disturbance { d1: p[5], d2: p[6], d3: p[7] });
    file.seed = manifest.seed;
    file.noise.stream = 2 * i as u64 + 1;
    if manifest.equal_noise {
        file.noise.iol_eso_alpha = None;
    }
    let name = format!("{}-run{i}", scenario.name);
    file.name = Some(name.clone());
    let what = match manifest.mode {
        Mode::Corners if signs == "centre" => "the centre of the uncertainty box".to_string(),
        Mode::Corners => format!(
            "corner {signs} (f1 b1 f2 b2 tau d1 d2 d3{})",
            plan.columns().iter().map(|c| format!(" {c}")).collect::<String>()
        ),
        Mode::MonteCarlo { samples, distribution } => format!("Monte Carlo sample of {samples} ({distribution:?})"),
    };
    file.description = format!("run {i} of the campaign on {}: {what}, seed {}", scenario.name, manifest.seed);
    let checked = Scenario::validate(file, "campaign run", &name).map_err(|e| invalid("run", i, &e.to_string()))?;
    Ok(format!(
        "# Run {i} of an rpfc campaign on '{}', written by `rpfc campaign show-run`.\n# `rpfc run --scenario <this file> --controller <c>` reproduces its row of runs.csv.\n{}",
        scenario.name,
        checked.to_toml()
    ))
}

/// The campaign a manifest describes (its scenario, seed, mode, controllers and noise
/// setting; the whole campaign, not the shard).
pub fn from_manifest(manifest: &Manifest) -> Result<Campaign, BatchError> {
    let (scenario, controllers) = manifest.check().map_err(BatchError::Manifest)?;
    Ok(Campaign {
        scenario,
        seed: manifest.seed,
        mode: manifest.mode,
        controllers,
        shard: None,
        equal_noise: manifest.equal_noise,
        vary: manifest.vary.clone(),
    })
}

/// Fly run `i` of a manifest's campaign again (for [`merge::Shards::merge_checked`]).
pub fn refly(manifest: &Manifest, i: usize) -> Result<Vec<RunRecord>, BatchError> {
    from_manifest(manifest)?.run_one(i)
}

impl Campaign {
    /// [`Campaign::run`] on `exec` that stops soon after `stop` is set: `Ok(None)` when
    /// stopped (the partial rows are dropped), else every row in run order, the same rows
    /// as [`Campaign::run`].
    pub fn run_until(
        &self,
        exec: &Exec,
        progress: &AtomicUsize,
        stop: &AtomicBool,
    ) -> Result<Option<Vec<RunRecord>>, BatchError> {
        self.validate()?;
        let [first, end] = self.range();
        let mut out = Vec::with_capacity((end - first) * self.controllers.len());
        let completion = for_each_ordered_until(
            exec,
            [first, end],
            progress,
            stop,
            |i| self.run_one(i),
            |_, rows| {
                out.extend(rows);
                Ok(())
            },
        )?;
        Ok(match completion {
            Completion::Finished => Some(out),
            Completion::Stopped { .. } => None,
        })
    }
}

#[cfg(test)]
mod tests {
    use std::sync::atomic::{AtomicBool, Ordering};

    use super::*;
    use crate::controllers::ControllerKind;
    use crate::scenario::Scenario;
    use sampling::Distribution;

    fn campaign(samples: usize) -> Campaign {
        Campaign {
            scenario: Scenario::load("fig4").unwrap(),
            seed: 3,
            mode: Mode::MonteCarlo { samples, distribution: Distribution::Uniform },
            controllers: vec![ControllerKind::Pfc, ControllerKind::PfcNdo],
            shard: None,
            equal_noise: false,
            vary: Vec::new(),
        }
    }

    #[test]
    fn unstopped_runs_equal_run() {
        let c = campaign(6);
        let stop = AtomicBool::new(false);
        let exec = Exec { threads: Some(2), chunk: 4 };
        let rows = c.run_until(&exec, &AtomicUsize::new(0), &stop).unwrap().unwrap();
        assert_eq!(rows, c.run(Some(1), &AtomicUsize::new(0)).unwrap());
    }

    #[test]
    fn a_stop_ends_the_batch_within_a_run() {
        let c = campaign(10_000);
        let stop = AtomicBool::new(false);
        let progress = AtomicUsize::new(0);
        let exec = Exec { threads: Some(2), chunk: 4096 };
        let result = std::thread::scope(|s| {
            let h = s.spawn(|| c.run_until(&exec, &progress, &stop));
            while progress.load(Ordering::Relaxed) < 4 {
                std::thread::yield_now();
            }
            stop.store(true, Ordering::Relaxed);
            h.join().unwrap()
        });
        assert_eq!(result.unwrap(), None);
        // the stop came after 4 runs: the rest of the chunk is skipped (each counted as it
        // is passed over) and no new chunk starts (a count, not a wall-clock time)
        let done = progress.load(Ordering::Relaxed);
        assert!(done <= exec.chunk, "{done} of 10 000 runs passed after the stop");
        // a bad setting is still an error, not a stop
        let mut bad = campaign(0);
        bad.controllers.clear();
        assert!(bad.run_until(&exec, &progress, &AtomicBool::new(true)).is_err());
    }

    #[test]
    fn statistics_spilled_to_disk_equal_those_in_memory() {
        let c = campaign(40);
        let rows = c.run(Some(2), &AtomicUsize::new(0)).unwrap();
        let manifest = c.manifest();
        let (mut memory, mut disk) = (stats::Stats::new(&c.controllers), stats::Stats::with_memory(&c.controllers, 3));
        for r in &rows {
            memory.push(r);
            disk.push(r);
        }
        let (a, pa) = memory.finish(&manifest).unwrap();
        let (b, pb) = disk.finish(&manifest).unwrap();
        assert_eq!(a, b);
        assert_eq!(stats::summary_json(&a), stats::summary_json(&b));
        for (x, y) in pa.iter().zip(&pb) {
            assert_eq!(x.series, y.series);
            assert_eq!(x.runs, y.runs);
        }
    }
}
