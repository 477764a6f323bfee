//! Robustness campaigns: Monte Carlo over the uncertainty box and its corners, parallel,
//! reproducible, shardable.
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
//! threads and the sharding never change a byte of the output.
//!
//! # Files
//! `runs.csv` (one row per run and controller), `summary.json`, `summary.md`,
//! `figure.svg` / `figure.png` (empirical CDFs of IAE and |offset| per controller) and
//! `campaign.json` (what was run, for `merge`). Statistics (summary) are computed from the
//! rows exactly as written to `runs.csv`, so merged shards give the same files as one
//! machine.

use std::fmt::Write as _;
use std::sync::atomic::{AtomicUsize, Ordering};

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::closed_loop::simulate;
use crate::controllers::ControllerKind;
use crate::metrics;
use crate::plant::{Disturbance, Plant, Uncertainty};
use crate::scenario::Scenario;
use crate::sensor::NoiseStream;
use crate::timing::percentile_sorted;

/// The eight sampled parameters, in `runs.csv` order.
pub const PARAMS: [&str; 8] = ["f1", "b1", "f2", "b2", "tau", "d1", "d2", "d3"];

/// How the Monte Carlo parameters are drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Distribution {
    /// Uniform on `[-|b|, |b|]`.
    Uniform,
    /// Normal with `σ = |b| / 2`, truncated to `[-|b|, |b|]`.
    TruncatedNormal,
}

/// What a campaign runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", tag = "kind")]
pub enum Mode {
    /// `samples` random draws.
    MonteCarlo {
        /// Number of draws.
        samples: usize,
        /// Their distribution.
        distribution: Distribution,
    },
    /// The 256 corners and the centre.
    Corners,
}

impl Mode {
    /// Total number of runs (per controller).
    pub fn total(&self) -> usize {
        match self {
            Mode::MonteCarlo { samples, .. } => *samples,
            Mode::Corners => 257,
        }
    }
}

/// The manifest of a campaign (`campaign.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    /// Scenario name.
    pub scenario: String,
    /// The scenario as TOML (every field), so a shard can be checked against the others.
    pub scenario_toml: String,
    /// Campaign seed.
    pub seed: u64,
    /// What is run.
    pub mode: Mode,
    /// The controllers, in order.
    pub controllers: Vec<String>,
    /// The bounds `[Δf1, Δb1, Δf2, Δb2, Δτ, Δd1, Δd2, Δd3]` (absolute values).
    pub bounds: [f64; 8],
    /// `[first, end)` run indices in this directory.
    pub runs: [usize; 2],
    /// `[K, N]` for a shard, `null` for a whole campaign.
    pub shard: Option<[usize; 2]>,
}

/// One row of `runs.csv`.
#[derive(Debug, Clone, PartialEq)]
pub struct RunRecord {
    /// Run index.
    pub run: usize,
    /// Corner signs (`+-+...`, or `centre`) for corner campaigns; empty otherwise.
    pub signs: String,
    /// The controller.
    pub controller: ControllerKind,
    /// The sampled parameters (see [`PARAMS`]).
    pub params: [f64; 8],
    /// IAE (deg s).
    pub iae: f64,
    /// ISE (deg² s).
    pub ise: f64,
    /// RMS error (deg).
    pub rms_error: f64,
    /// Max |e| (deg).
    pub max_abs_error: f64,
    /// Max |steady offset| (deg).
    pub max_abs_offset: Option<f64>,
    /// Max |u| (deg).
    pub max_abs_u: f64,
    /// Total variation of u (deg).
    pub u_total_variation: f64,
    /// Fraction of samples at the limit.
    pub u_at_limit_fraction: f64,
    /// Recovery time (s).
    pub recovery_time: Option<f64>,
    /// Diverged.
    pub diverged: bool,
    /// When (s).
    pub diverged_at: Option<f64>,
}

/// The `runs.csv` header.
pub const RUNS_HEADER: &str = "run,signs,controller,f1,b1,f2,b2,tau,d1,d2,d3,iae,ise,rms_error,max_abs_error,max_abs_offset,max_abs_u,u_total_variation,u_at_limit_fraction,recovery_time,diverged,diverged_at";

/// Why a campaign could not run or merge.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum CampaignError {
    /// A bad setting.
    #[error("{field} = {value}: expected {expected}")]
    Invalid {
        /// The option or field.
        field: String,
        /// The value given.
        value: String,
        /// What is accepted.
        expected: String,
    },
    /// A controller could not be built.
    #[error("controller parameters: {0}")]
    Param(rpfc_core::control::ParamError),
    /// Shards that do not fit together.
    #[error("cannot merge: {0}")]
    Merge(String),
}

fn invalid(field: &str, value: impl std::fmt::Display, expected: &str) -> CampaignError {
    CampaignError::Invalid { field: field.into(), value: value.to_string(), expected: expected.into() }
}

/// A campaign to run.
///
/// ```
/// use std::sync::atomic::AtomicUsize;
/// use rpfc_sim::campaign::{Campaign, Distribution, Mode, Requirement, check_requirements, summarize};
/// use rpfc_sim::{controllers::ControllerKind, scenario::Scenario};
/// let c = Campaign {
///     scenario: Scenario::load("fig2").unwrap(),
///     seed: 1,
///     mode: Mode::MonteCarlo { samples: 4, distribution: Distribution::Uniform },
///     controllers: vec![ControllerKind::PfcNdo],
///     shard: None,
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
    /// Controllers.
    pub controllers: Vec<ControllerKind>,
    /// `Some((K, N))`: only shard K of N (0-based K).
    pub shard: Option<(usize, usize)>,
}

/// The bounds of a scenario, absolute values, [`PARAMS`] order.
pub fn bounds(scenario: &Scenario) -> [f64; 8] {
    let u = &scenario.uncertainty;
    let d = &scenario.disturbance;
    [u.f1, u.b1, u.f2, u.b2, u.tau, d.d1, d.d2, d.d3].map(f64::abs)
}

/// The run indices `[first, end)` of shard `k` of `n` over `total` runs (contiguous blocks).
pub fn shard_range(total: usize, k: usize, n: usize) -> [usize; 2] {
    [k * total / n, (k + 1) * total / n]
}

impl Campaign {
    /// Check the settings.
    pub fn validate(&self) -> Result<(), CampaignError> {
        if let Mode::MonteCarlo { samples, .. } = self.mode {
            if samples == 0 || samples > 10_000_000 {
                return Err(invalid("--samples", samples, "between 1 and 10000000"));
            }
        }
        if self.controllers.is_empty() {
            return Err(invalid("--controllers", "(none)", "at least one controller"));
        }
        if let Some((k, n)) = self.shard {
            if n == 0 || k >= n {
                return Err(invalid("--shard", format!("{k}/{n}"), "K/N with 0 <= K < N"));
            }
            if n > self.mode.total() {
                return Err(invalid("--shard", format!("{k}/{n}"), "at most as many shards as runs"));
            }
        }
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

    /// The run indices this campaign (or shard) runs.
    pub fn range(&self) -> [usize; 2] {
        match self.shard {
            Some((k, n)) => shard_range(self.mode.total(), k, n),
            None => [0, self.mode.total()],
        }
    }

    /// The manifest of this campaign (or shard).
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
        }
    }

    /// The parameters and the signs label of run `i`.
    pub fn sample(&self, i: usize) -> ([f64; 8], String) {
        let b = bounds(&self.scenario);
        match self.mode {
            Mode::Corners => {
                if i >= 256 {
                    return ([0.0; 8], "centre".into());
                }
                let mut p = [0.0; 8];
                let mut signs = String::with_capacity(8);
                for j in 0..8 {
                    let neg = (i >> j) & 1 == 1;
                    p[j] = if neg { -b[j] } else { b[j] };
                    signs.push(if neg { '-' } else { '+' });
                }
                (p, signs)
            }
            Mode::MonteCarlo { distribution, .. } => {
                let mut rng = NoiseStream::new(self.seed, 2 * i as u64);
                let mut p = [0.0; 8];
                for j in 0..8 {
                    let u = 2.0 * rng.uniform() - 1.0; // (-1, 1]
                    p[j] = match distribution {
                        Distribution::Uniform => b[j] * u,
                        Distribution::TruncatedNormal => {
                            let mut v = None;
                            for _ in 0..64 {
                                let z = 0.5 * rng.standard_normal();
                                if z.abs() <= 1.0 {
                                    v = Some(z);
                                    break;
                                }
                            }
                            b[j] * v.unwrap_or(u)
                        }
                    };
                }
                (p, String::new())
            }
        }
    }

    /// Run run `i` with every controller.
    pub fn run_one(&self, i: usize) -> Result<Vec<RunRecord>, CampaignError> {
        let (p, signs) = self.sample(i);
        let sc = &self.scenario;
        let plant = Plant::new(
            sc.nominal_airframe(),
            Uncertainty { f1: p[0], b1: p[1], f2: p[2], b2: p[3], tau: p[4] },
            Disturbance { d1: p[5], d2: p[6], d3: p[7] },
            sc.servo,
        );
        self.controllers
            .iter()
            .map(|&kind| {
                let mut c = kind.build(sc).map_err(CampaignError::Param)?;
                let mut noise = NoiseStream::new(self.seed, 2 * i as u64 + 1);
                let run = simulate(sc, &plant, &mut c, kind.noise_std(sc), &mut noise);
                let m = metrics::compute(sc, kind.name(), self.seed, &run);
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
                })
            })
            .collect()
    }

    /// Run the campaign (or shard) on `threads` threads (`None`: all cores); `progress`
    /// is incremented after each run.
    pub fn run(&self, threads: Option<usize>, progress: &AtomicUsize) -> Result<Vec<RunRecord>, CampaignError> {
        self.validate()?;
        let [first, end] = self.range();
        let mut builder = rayon::ThreadPoolBuilder::new();
        if let Some(n) = threads {
            builder = builder.num_threads(n);
        }
        let pool = builder.build().map_err(|e| invalid("--threads", format!("{threads:?}"), &e.to_string()))?;
        let chunks: Vec<Result<Vec<RunRecord>, CampaignError>> = pool.install(|| {
            (first..end)
                .into_par_iter()
                .map(|i| {
                    let r = self.run_one(i);
                    progress.fetch_add(1, Ordering::Relaxed);
                    r
                })
                .collect()
        });
        let mut out = Vec::with_capacity((end - first) * self.controllers.len());
        for c in chunks {
            out.extend(c?);
        }
        Ok(out)
    }
}

fn opt(v: Option<f64>) -> String {
    v.map(|v| v.to_string()).unwrap_or_default()
}

/// `runs.csv` text.
pub fn runs_csv(records: &[RunRecord]) -> String {
    let mut out = String::with_capacity(200 * (records.len() + 1));
    out.push_str(RUNS_HEADER);
    out.push('\n');
    for r in records {
        let _ = write!(out, "{},{},{}", r.run, r.signs, r.controller.name());
        for v in r.params {
            let _ = write!(out, ",{v}");
        }
        let _ = writeln!(
            out,
            ",{},{},{},{},{},{},{},{},{},{},{}",
            r.iae,
            r.ise,
            r.rms_error,
            r.max_abs_error,
            opt(r.max_abs_offset),
            r.max_abs_u,
            r.u_total_variation,
            r.u_at_limit_fraction,
            opt(r.recovery_time),
            r.diverged,
            opt(r.diverged_at)
        );
    }
    out
}

/// Parse `runs.csv` text (as written by [`runs_csv`]).
pub fn parse_runs_csv(text: &str) -> Result<Vec<RunRecord>, CampaignError> {
    let bad = |line: usize, what: &str| CampaignError::Merge(format!("runs.csv line {line}: {what}"));
    let mut lines = text.lines();
    if lines.next() != Some(RUNS_HEADER) {
        return Err(CampaignError::Merge("runs.csv: unexpected header".into()));
    }
    let mut out = Vec::new();
    for (n, line) in lines.enumerate() {
        let ln = n + 2;
        let f: Vec<&str> = line.split(',').collect();
        if f.len() != 22 {
            return Err(bad(ln, "expected 22 fields"));
        }
        let num = |s: &str| s.parse::<f64>().map_err(|_| bad(ln, &format!("not a number: {s}")));
        let optn = |s: &str| if s.is_empty() { Ok(None) } else { num(s).map(Some) };
        let mut params = [0.0; 8];
        for (j, p) in params.iter_mut().enumerate() {
            *p = num(f[3 + j])?;
        }
        out.push(RunRecord {
            run: f[0].parse().map_err(|_| bad(ln, "bad run index"))?,
            signs: f[1].to_string(),
            controller: f[2].parse().map_err(|e: crate::controllers::UnknownController| bad(ln, &e.to_string()))?,
            params,
            iae: num(f[11])?,
            ise: num(f[12])?,
            rms_error: num(f[13])?,
            max_abs_error: num(f[14])?,
            max_abs_offset: optn(f[15])?,
            max_abs_u: num(f[16])?,
            u_total_variation: num(f[17])?,
            u_at_limit_fraction: num(f[18])?,
            recovery_time: optn(f[19])?,
            diverged: match f[20] {
                "true" => true,
                "false" => false,
                _ => return Err(bad(ln, "diverged must be true or false")),
            },
            diverged_at: optn(f[21])?,
        });
    }
    Ok(out)
}

/// p50 / p95 / p99 / max of a metric over the runs that did not diverge.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Spread {
    /// Median.
    pub p50: Option<f64>,
    /// 95th percentile.
    pub p95: Option<f64>,
    /// 99th percentile.
    pub p99: Option<f64>,
    /// Maximum.
    pub max: Option<f64>,
}

fn spread(mut v: Vec<f64>) -> Spread {
    v.sort_by(f64::total_cmp);
    Spread {
        p50: percentile_sorted(&v, 50.0),
        p95: percentile_sorted(&v, 95.0),
        p99: percentile_sorted(&v, 99.0),
        max: v.last().copied(),
    }
}

/// The worst run of a controller: the first diverged run if any diverged, else the run
/// with the largest IAE.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Worst {
    /// Run index.
    pub run: usize,
    /// Corner signs (corner campaigns) or "".
    pub signs: String,
    /// Its parameters, by name.
    pub params: std::collections::BTreeMap<String, f64>,
    /// Its IAE (deg s).
    pub iae: f64,
    /// Whether it diverged.
    pub diverged: bool,
}

/// The statistics of one controller.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ControllerSummary {
    /// Controller name.
    pub controller: String,
    /// Runs.
    pub runs: usize,
    /// Diverged runs.
    pub diverged: usize,
    /// Diverged / runs.
    pub divergence_rate: f64,
    /// 95 % Wilson score interval of the divergence rate.
    pub divergence_ci95: [f64; 2],
    /// IAE (deg s) over the runs that did not diverge.
    pub iae: Spread,
    /// Max |steady offset| (deg).
    pub abs_offset: Spread,
    /// Max |u| (deg).
    pub max_abs_u: Spread,
    /// Total variation of u (deg).
    pub u_total_variation: Spread,
    /// The worst run.
    pub worst: Option<Worst>,
}

/// `summary.json`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Summary {
    /// Scenario name.
    pub scenario: String,
    /// Seed.
    pub seed: u64,
    /// What was run.
    pub mode: Mode,
    /// Bounds.
    pub bounds: [f64; 8],
    /// Per controller.
    pub controllers: Vec<ControllerSummary>,
}

/// The 95 % Wilson score interval for `k` successes in `n` trials.
///
/// ```
/// // no divergence in 10 000 runs still allows a rate up to about 3.8e-4
/// let [lo, hi] = rpfc_sim::campaign::wilson95(0, 10_000);
/// assert_eq!(lo, 0.0);
/// assert!((hi - 3.84e-4).abs() < 1e-6);
/// ```
pub fn wilson95(k: usize, n: usize) -> [f64; 2] {
    if n == 0 {
        return [0.0, 1.0];
    }
    let z = 1.959_963_984_540_054_f64;
    let (k, n) = (k as f64, n as f64);
    let p = k / n;
    let denom = 1.0 + z * z / n;
    let centre = (p + z * z / (2.0 * n)) / denom;
    let half = z * (p * (1.0 - p) / n + z * z / (4.0 * n * n)).sqrt() / denom;
    [(centre - half).max(0.0), (centre + half).min(1.0)]
}

/// Summarize records (in the manifest's controller order).
pub fn summarize(manifest: &Manifest, records: &[RunRecord]) -> Summary {
    let controllers = manifest
        .controllers
        .iter()
        .map(|name| {
            let rs: Vec<&RunRecord> = records.iter().filter(|r| r.controller.name() == name).collect();
            let ok: Vec<&&RunRecord> = rs.iter().filter(|r| !r.diverged).collect();
            let diverged = rs.len() - ok.len();
            let worst = rs
                .iter()
                .find(|r| r.diverged)
                .or_else(|| rs.iter().max_by(|a, b| a.iae.total_cmp(&b.iae).then(b.run.cmp(&a.run))));
            ControllerSummary {
                controller: name.clone(),
                runs: rs.len(),
                diverged,
                divergence_rate: if rs.is_empty() { 0.0 } else { diverged as f64 / rs.len() as f64 },
                divergence_ci95: wilson95(diverged, rs.len()),
                iae: spread(ok.iter().map(|r| r.iae).collect()),
                abs_offset: spread(ok.iter().filter_map(|r| r.max_abs_offset).collect()),
                max_abs_u: spread(ok.iter().map(|r| r.max_abs_u).collect()),
                u_total_variation: spread(ok.iter().map(|r| r.u_total_variation).collect()),
                worst: worst.map(|w| Worst {
                    run: w.run,
                    signs: w.signs.clone(),
                    params: PARAMS.iter().zip(w.params).map(|(n, v)| (n.to_string(), v)).collect(),
                    iae: w.iae,
                    diverged: w.diverged,
                }),
            }
        })
        .collect();
    Summary {
        scenario: manifest.scenario.clone(),
        seed: manifest.seed,
        mode: manifest.mode,
        bounds: manifest.bounds,
        controllers,
    }
}

fn f(v: Option<f64>) -> String {
    v.map(|v| format!("{v:.3}")).unwrap_or_else(|| "-".into())
}

/// `summary.md`.
pub fn summary_markdown(s: &Summary) -> String {
    let mode = match s.mode {
        Mode::MonteCarlo { samples, distribution } => {
            format!("Monte Carlo, {samples} samples, {distribution:?} distribution")
        }
        Mode::Corners => "256 corners of the uncertainty box and its centre".into(),
    };
    let mut out = format!("# Campaign on {}: {mode}, seed {}\n\n", s.scenario, s.seed);
    let _ = writeln!(
        out,
        "Bounds: Δf1 ±{}, Δb1 ±{}, Δf2 ±{}, Δb2 ±{}, Δτ ±{}, Δd1 ±{} deg/s, Δd2 ±{} deg/s², Δd3 ±{} deg/s.\n",
        s.bounds[0], s.bounds[1], s.bounds[2], s.bounds[3], s.bounds[4], s.bounds[5], s.bounds[6], s.bounds[7]
    );
    out.push_str("| controller | runs | diverged | divergence rate (95 % CI) | IAE p50 / p95 / p99 / max (deg s) | abs offset p50 / p95 / p99 / max (deg) | max abs u p50 / p95 / p99 / max (deg) | TV u p50 / p95 / p99 / max (deg) |\n");
    out.push_str("|---|---:|---:|---|---|---|---|---|\n");
    let sp = |x: &Spread| format!("{} / {} / {} / {}", f(x.p50), f(x.p95), f(x.p99), f(x.max));
    for c in &s.controllers {
        let _ = writeln!(
            out,
            "| {} | {} | {} | {:.4} ({:.4} - {:.4}) | {} | {} | {} | {} |",
            c.controller,
            c.runs,
            c.diverged,
            c.divergence_rate,
            c.divergence_ci95[0],
            c.divergence_ci95[1],
            sp(&c.iae),
            sp(&c.abs_offset),
            sp(&c.max_abs_u),
            sp(&c.u_total_variation)
        );
    }
    out.push_str("\nWorst run per controller (the first diverged run, else the largest IAE):\n\n");
    out.push_str("| controller | run | corner signs (f1 b1 f2 b2 tau d1 d2 d3) | IAE (deg s) | diverged |\n|---|---:|---|---:|---|\n");
    for c in &s.controllers {
        if let Some(w) = &c.worst {
            let _ = writeln!(
                out,
                "| {} | {} | {} | {:.3} | {} |",
                c.controller,
                w.run,
                if w.signs.is_empty() { "-" } else { &w.signs },
                w.iae,
                if w.diverged { "yes" } else { "no" }
            );
        }
    }
    out
}

/// `summary.json` text.
pub fn summary_json(s: &Summary) -> String {
    let mut t = serde_json::to_string_pretty(s).unwrap_or_else(|_| "{}".into());
    t.push('\n');
    t
}

/// Merge shards: check that their manifests agree and that their run ranges tile
/// `[0, total)`, then concatenate their records in run order. Returns the whole
/// campaign's manifest and records.
pub fn merge(parts: Vec<(Manifest, Vec<RunRecord>)>) -> Result<(Manifest, Vec<RunRecord>), CampaignError> {
    let Some((first, _)) = parts.first() else {
        return Err(CampaignError::Merge("no shard directories given".into()));
    };
    let mut whole = first.clone();
    whole.shard = None;
    let total = whole.mode.total();
    whole.runs = [0, total];
    let mut parts = parts;
    parts.sort_by_key(|(m, _)| m.runs[0]);
    let mut next = 0;
    let mut records = Vec::new();
    for (m, recs) in parts {
        let mut norm = m.clone();
        norm.shard = None;
        norm.runs = [0, total];
        if norm != whole {
            return Err(CampaignError::Merge(format!(
                "shard with runs {:?} was run with different settings (scenario, seed, mode, bounds or controllers)",
                m.runs
            )));
        }
        if m.runs[0] != next {
            return Err(CampaignError::Merge(if m.runs[0] < next {
                format!("runs {}..{} are in more than one shard", m.runs[0], next)
            } else {
                format!("runs {}..{} are missing", next, m.runs[0])
            }));
        }
        let expected = (m.runs[1] - m.runs[0]) * m.controllers.len();
        if recs.len() != expected || recs.iter().any(|r| r.run < m.runs[0] || r.run >= m.runs[1]) {
            return Err(CampaignError::Merge(format!(
                "shard with runs {:?} has {} rows, expected {expected}",
                m.runs,
                recs.len()
            )));
        }
        next = m.runs[1];
        records.extend(recs);
    }
    if next != total {
        return Err(CampaignError::Merge(format!("runs {next}..{total} are missing")));
    }
    Ok((whole, records))
}

/// The campaign figure: empirical CDFs of IAE and of |offset| per controller (runs that
/// did not diverge).
pub fn figure_panels(manifest: &Manifest, records: &[RunRecord]) -> Vec<crate::report::plot::EcdfPanel> {
    let kinds: Vec<ControllerKind> = manifest.controllers.iter().filter_map(|n| n.parse().ok()).collect();
    let series = |f: &dyn Fn(&RunRecord) -> Option<f64>| -> Vec<(ControllerKind, Vec<f64>)> {
        kinds
            .iter()
            .map(|&k| (k, records.iter().filter(|r| r.controller == k && !r.diverged).filter_map(f).collect()))
            .collect()
    };
    vec![
        crate::report::plot::EcdfPanel {
            title: "IAE: empirical distribution".into(),
            x_label: "IAE (deg s)".into(),
            series: series(&|r| Some(r.iae)),
        },
        crate::report::plot::EcdfPanel {
            title: "Max |steady offset|: empirical distribution".into(),
            x_label: "max |offset| (deg)".into(),
            series: series(&|r| r.max_abs_offset),
        },
    ]
}

/// The files of a campaign directory, as `(name, bytes)`: `runs.csv`, `summary.json`,
/// `summary.md`, `figure.svg`, `figure.png`, `campaign.json`.
pub fn files(
    manifest: &Manifest,
    records: &[RunRecord],
) -> Result<Vec<(&'static str, Vec<u8>)>, crate::report::plot::PlotError> {
    let summary = summarize(manifest, records);
    let title = match manifest.mode {
        Mode::MonteCarlo { samples, .. } => {
            format!("{}: Monte Carlo campaign, {samples} samples, seed {}", manifest.scenario, manifest.seed)
        }
        Mode::Corners => format!("{}: corner campaign (256 corners + centre)", manifest.scenario),
    };
    let panels = figure_panels(manifest, records);
    let mut m = serde_json::to_string_pretty(manifest).unwrap_or_else(|_| "{}".into());
    m.push('\n');
    Ok(vec![
        ("runs.csv", runs_csv(records).into_bytes()),
        ("summary.json", summary_json(&summary).into_bytes()),
        ("summary.md", summary_markdown(&summary).into_bytes()),
        ("figure.svg", crate::report::plot::ecdf_svg(&title, &panels)?.into_bytes()),
        ("figure.png", crate::report::plot::ecdf_png(&title, &panels)?),
        ("campaign.json", m.into_bytes()),
    ])
}

/// A statistic named in a requirement.
fn statistic_value(c: &ControllerSummary, stat: &str) -> Option<Option<f64>> {
    let spread_stat = |s: &Spread, q: &str| match q {
        "p50" => Some(s.p50),
        "p95" => Some(s.p95),
        "p99" => Some(s.p99),
        "max" => Some(s.max),
        _ => None,
    };
    match stat {
        "divergence_rate" => Some(Some(c.divergence_rate)),
        "divergence_ci95_high" => Some(Some(c.divergence_ci95[1])),
        "diverged" => Some(Some(c.diverged as f64)),
        "runs" => Some(Some(c.runs as f64)),
        _ => {
            let (name, q) = stat.rsplit_once('_')?;
            match name {
                "iae" => spread_stat(&c.iae, q),
                "abs_offset" => spread_stat(&c.abs_offset, q),
                "max_abs_u" => spread_stat(&c.max_abs_u, q),
                "u_total_variation" => spread_stat(&c.u_total_variation, q),
                _ => None,
            }
        }
    }
}

/// The statistics a requirement can name.
pub const STATISTICS: &str = "divergence_rate, divergence_ci95_high, diverged, runs, and {iae, abs_offset, max_abs_u, u_total_variation}_{p50, p95, p99, max}";

/// An acceptance check: `<controller>.<statistic> <op> <number>`, e.g.
/// `pfc-ndo.divergence_rate <= 0` or `sdre.iae_p95 < 30`.
#[derive(Debug, Clone, PartialEq)]
pub struct Requirement {
    /// The text as given.
    pub text: String,
    /// Controller name.
    pub controller: ControllerKind,
    /// Statistic name.
    pub statistic: String,
    /// `<=`, `<`, `>=`, `>` or `==`.
    pub op: &'static str,
    /// The threshold.
    pub value: f64,
}

impl std::str::FromStr for Requirement {
    type Err = String;
    fn from_str(text: &str) -> Result<Self, String> {
        let usage = "expected '<controller>.<statistic> <op> <number>' with <op> one of <=, <, >=, >, ==";
        let (op, pos) = ["<=", ">=", "==", "<", ">"]
            .iter()
            .find_map(|op| text.find(op).map(|p| (*op, p)))
            .ok_or_else(|| format!("requirement '{text}': {usage}"))?;
        let lhs = text[..pos].trim();
        let rhs = text[pos + op.len()..].trim();
        let (ctrl, stat) = lhs.split_once('.').ok_or_else(|| format!("requirement '{text}': {usage}"))?;
        let controller: ControllerKind = ctrl
            .trim()
            .parse()
            .map_err(|e: crate::controllers::UnknownController| format!("requirement '{text}': {e}"))?;
        let value: f64 = rhs
            .parse()
            .ok()
            .filter(|v: &f64| v.is_finite())
            .ok_or_else(|| format!("requirement '{text}': '{rhs}' is not a finite number"))?;
        let statistic = stat.trim().to_string();
        // check the statistic name against a dummy summary
        let dummy = ControllerSummary {
            controller: String::new(),
            runs: 0,
            diverged: 0,
            divergence_rate: 0.0,
            divergence_ci95: [0.0, 1.0],
            iae: spread(vec![]),
            abs_offset: spread(vec![]),
            max_abs_u: spread(vec![]),
            u_total_variation: spread(vec![]),
            worst: None,
        };
        if statistic_value(&dummy, &statistic).is_none() {
            return Err(format!("requirement '{text}': unknown statistic '{statistic}' (valid: {STATISTICS})"));
        }
        Ok(Self { text: text.trim().to_string(), controller, statistic, op, value })
    }
}

/// The outcome of one requirement.
#[derive(Debug, Clone, PartialEq)]
pub struct RequirementResult {
    /// The requirement.
    pub requirement: Requirement,
    /// The statistic's value (`None`: not available, e.g. the controller was not run or
    /// every run diverged).
    pub value: Option<f64>,
    /// Whether it holds.
    pub pass: bool,
}

/// Evaluate requirements on a summary.
pub fn check_requirements(summary: &Summary, reqs: &[Requirement]) -> Vec<RequirementResult> {
    reqs.iter()
        .map(|r| {
            let value = summary
                .controllers
                .iter()
                .find(|c| c.controller == r.controller.name())
                .and_then(|c| statistic_value(c, &r.statistic).flatten());
            let pass = value.is_some_and(|v| match r.op {
                "<=" => v <= r.value,
                "<" => v < r.value,
                ">=" => v >= r.value,
                ">" => v > r.value,
                "==" => (v - r.value).abs() <= 1e-12 * (1.0 + r.value.abs()),
                _ => false,
            });
            RequirementResult { requirement: r.clone(), value, pass }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wilson_interval_known_values() {
        let [lo, hi] = wilson95(0, 10000);
        assert_eq!(lo, 0.0);
        assert!((hi - 3.8400e-4).abs() < 1e-6, "{hi}");
        let [lo, hi] = wilson95(50, 100);
        assert!((lo - 0.4038).abs() < 1e-4 && (hi - 0.5962).abs() < 1e-4, "{lo} {hi}");
    }

    #[test]
    fn requirement_grammar() {
        let r: Requirement = "pfc-ndo.divergence_rate <= 0".parse().unwrap();
        assert_eq!(
            (r.controller, r.statistic.as_str(), r.op, r.value),
            (ControllerKind::PfcNdo, "divergence_rate", "<=", 0.0)
        );
        let r: Requirement = " sdre.iae_p95<30.5".parse().unwrap();
        assert_eq!((r.op, r.value), ("<", 30.5));
        assert!("pfc.iae_p42 < 1".parse::<Requirement>().unwrap_err().contains("unknown statistic"));
        assert!("lqr.iae_max < 1".parse::<Requirement>().unwrap_err().contains("unknown controller"));
        assert!("pfc.iae_max ~ 1".parse::<Requirement>().is_err());
        assert!("pfc.iae_max < nan".parse::<Requirement>().is_err());
    }

    #[test]
    fn shard_ranges_tile() {
        for total in [1, 7, 257, 10000] {
            for n in 1..=8.min(total) {
                let mut next = 0;
                for k in 0..n {
                    let [a, b] = shard_range(total, k, n);
                    assert_eq!(a, next);
                    next = b;
                }
                assert_eq!(next, total);
            }
        }
    }
}
