//! `rpfc verify --shard K/N` and `rpfc verify merge`: a verification split over machines.
//!
//! A shard plans the whole verification (the plan is cheap, but for the `worst-case`
//! conditions, whose searches each shard runs: they decide the plan), evaluates the
//! contiguous block `K` of `N` of its evaluations ([`crate::batch::plan::shard_range`]),
//! and writes `shard.json` ([`Shard`]: the block's values, the worst points found, the
//! digests of its inputs) beside copies of its inputs (`requirements.toml`,
//! `scenario.toml`). The merge checks that the shards belong together and tile the
//! evaluations, re-plans from the inputs with the recorded worst points, and writes the
//! files one machine would have written ([`super::files`]), byte for byte: the values
//! are the same numbers (JSON with exact float round trips), the matrix is assembled by
//! the same function.

use std::sync::atomic::AtomicUsize;

use serde::{Deserialize, Serialize};

use super::{assemble, evaluate_range, plan, Verification};
use crate::batch::plan::shard_range;
use crate::batch::{BatchError, Exec};
use crate::controllers::ControllerKind;
use crate::digest::sha256_hex;
use crate::jobs::campaign::manifest::RPFC_VERSION;
use crate::requirements::{Requirement, Value};
use crate::scenario::Scenario;

/// The files of a shard directory.
pub const SHARD_FILES: [&str; 3] = ["shard.json", "requirements.toml", "scenario.toml"];

/// A value as a shard records it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
enum Recorded {
    Number(f64),
    Unbounded,
    Unavailable(String),
}

impl From<&Value> for Recorded {
    fn from(v: &Value) -> Self {
        match v {
            // a non-finite number fails as "not a finite number" either way
            Value::Number(x) if !x.is_finite() => Recorded::Unavailable("not a finite number".into()),
            Value::Number(x) => Recorded::Number(*x),
            Value::Unbounded => Recorded::Unbounded,
            Value::Unavailable(w) => Recorded::Unavailable(w.clone()),
        }
    }
}

impl From<Recorded> for Value {
    fn from(v: Recorded) -> Self {
        match v {
            Recorded::Number(x) => Value::Number(x),
            Recorded::Unbounded => Value::Unbounded,
            Recorded::Unavailable(w) => Value::Unavailable(w),
        }
    }
}

/// `shard.json`: one shard's part of a verification.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Shard {
    /// The rpfc version that wrote it (shards of different versions do not merge).
    pub rpfc_version: String,
    /// `[K, N]`.
    pub shard: [usize; 2],
    /// The controller.
    pub controller: String,
    /// The scenario's name.
    pub scenario: String,
    /// SHA-256 of `scenario.toml`.
    pub scenario_sha256: String,
    /// SHA-256 of `requirements.toml`.
    pub requirements_sha256: String,
    /// The verification's evaluations (all shards).
    pub evaluations: usize,
    /// This shard's evaluations `[first, end)`.
    pub range: [usize; 2],
    /// The worst points of the `worst-case` conditions, in plan order.
    pub worst_points: Vec<[f64; 8]>,
    /// Per evaluation of the range, the value of each metric it serves.
    values: Vec<Vec<Recorded>>,
}

/// Run shard `k` of `n` of the verification (`k < n`); the shard's files by name
/// ([`SHARD_FILES`]), to be written into a staged directory.
///
/// # Errors
/// `k >= n`, and the verification's own errors.
#[allow(clippy::too_many_arguments)]
pub fn shard(
    requirements: &[Requirement],
    requirements_text: &str,
    scenario: &Scenario,
    kind: ControllerKind,
    [k, n]: [usize; 2],
    exec: &Exec,
    progress: &AtomicUsize,
) -> Result<Vec<(&'static str, Vec<u8>)>, BatchError> {
    // the number of evaluations is known only from the plan: empty shards are allowed
    crate::batch::shards::check_spec(Some((k, n)), usize::MAX, "evaluations")?;
    let p = plan(requirements, scenario, &mut |r, c| super::resolve_worst(scenario, kind, r, c, exec))?;
    let range = shard_range(p.evals.len(), k, n);
    let values = evaluate_range(requirements, scenario, kind, &p, range, exec, progress)?;
    let scenario_toml = scenario.to_toml();
    let s = Shard {
        rpfc_version: RPFC_VERSION.into(),
        shard: [k, n],
        controller: kind.name().into(),
        scenario: scenario.name.clone(),
        scenario_sha256: sha256_hex(scenario_toml.as_bytes()),
        requirements_sha256: sha256_hex(requirements_text.as_bytes()),
        evaluations: p.evals.len(),
        range,
        worst_points: p.worst,
        values: values.iter().map(|v| v.iter().map(Recorded::from).collect()).collect(),
    };
    let json = serde_json::to_string(&s).map_err(|e| BatchError::Analysis(e.to_string()))? + "\n";
    Ok(vec![
        ("shard.json", json.into_bytes()),
        ("requirements.toml", requirements_text.as_bytes().to_vec()),
        ("scenario.toml", scenario_toml.into_bytes()),
    ])
}

/// One shard directory's files as read: `shard.json`, `requirements.toml`, `scenario.toml`.
#[derive(Debug, Clone)]
pub struct ShardFiles {
    /// The directory, as shown in errors.
    pub dir: String,
    /// `shard.json`'s text.
    pub shard_json: String,
    /// `requirements.toml`'s text.
    pub requirements: String,
    /// `scenario.toml`'s text.
    pub scenario: String,
}

impl ShardFiles {
    /// Read the shard directory `dir`: each of [`SHARD_FILES`] a file rpfc wrote there,
    /// unchanged (its marker proves it).
    pub fn read(dir: &std::path::Path) -> Result<Self, BatchError> {
        let shown = crate::output::shown(dir);
        let read = |file: &str| -> Result<String, BatchError> {
            crate::output::verify_written(dir, file)?;
            crate::de::read_text(&dir.join(file), 1 << 30).map_err(|e| BatchError::Shard {
                dir: shown.clone(),
                file: file.into(),
                reason: e.to_string(),
            })
        };
        let [shard_json, requirements, scenario] = SHARD_FILES;
        Ok(Self {
            dir: shown.clone(),
            shard_json: read(shard_json)?,
            requirements: read(requirements)?,
            scenario: read(scenario)?,
        })
    }
}

/// Merge shards into the verification one machine would have made; also returns the
/// requirements file's text (for [`super::write_into`]).
///
/// # Errors
/// [`BatchError::Shard`] naming the directory and the file for a shard that does not
/// read or does not belong with the first; [`BatchError::Merge`] for shards that do not
/// tile the evaluations.
pub fn merge(shards: &[ShardFiles]) -> Result<(Verification, String), BatchError> {
    let bad = |s: &ShardFiles, file: &str, reason: String| BatchError::Shard {
        dir: s.dir.clone(),
        file: file.into(),
        reason,
    };
    let mut read: Vec<Shard> = Vec::with_capacity(shards.len());
    for s in shards {
        let sh: Shard = serde_json::from_str(&s.shard_json)
            .map_err(|e| bad(s, "shard.json", format!("not a verify shard ({e})")))?;
        if sh.rpfc_version != RPFC_VERSION {
            return Err(bad(s, "shard.json", format!("written by rpfc {}, this is {RPFC_VERSION}", sh.rpfc_version)));
        }
        if sha256_hex(s.requirements.as_bytes()) != sh.requirements_sha256 {
            return Err(bad(s, "requirements.toml", "its digest differs from shard.json's".into()));
        }
        if sha256_hex(s.scenario.as_bytes()) != sh.scenario_sha256 {
            return Err(bad(s, "scenario.toml", "its digest differs from shard.json's".into()));
        }
        if let Some(first) = read.first() {
            let same = first.shard[1] == sh.shard[1]
                && first.controller == sh.controller
                && first.scenario_sha256 == sh.scenario_sha256
                && first.requirements_sha256 == sh.requirements_sha256
                && first.evaluations == sh.evaluations
                && first.worst_points == sh.worst_points;
            if !same {
                return Err(bad(s, "shard.json", format!("not a shard of the same verification as {}", shards[0].dir)));
            }
        }
        if sh.range != shard_range(sh.evaluations, sh.shard[0], sh.shard[1])
            || sh.values.len() != sh.range[1] - sh.range[0]
        {
            return Err(bad(s, "shard.json", "its range or values do not match its shard".into()));
        }
        read.push(sh);
    }
    let Some(first) = read.first() else {
        return Err(BatchError::Merge("no shard directory given".into()));
    };
    let n = first.shard[1];
    let mut order: Vec<usize> = (0..read.len()).collect();
    order.sort_by_key(|&i| read[i].shard[0]);
    let ks: Vec<usize> = order.iter().map(|&i| read[i].shard[0]).collect();
    if ks != (0..n).collect::<Vec<_>>() {
        return Err(BatchError::Merge(format!(
            "expected each of the {n} shards 0..{} once, got shards {ks:?}",
            n.saturating_sub(1)
        )));
    }
    let s0 = &shards[0];
    let requirements =
        crate::requirements::file::parse(&s0.requirements).map_err(|e| bad(s0, "requirements.toml", e.to_string()))?;
    let scenario = Scenario::from_toml(&s0.scenario, "scenario.toml", &first.scenario)
        .map_err(|e| bad(s0, "scenario.toml", e.to_string()))?;
    let kind: ControllerKind = first
        .controller
        .parse()
        .map_err(|e: crate::controllers::UnknownController| bad(s0, "shard.json", e.to_string()))?;
    let mut points = first.worst_points.iter();
    let p = plan(&requirements, &scenario, &mut |_, c| {
        points
            .next()
            .copied()
            .ok_or_else(|| bad(s0, "shard.json", format!("no worst point recorded for {}", c.label())))
    })?;
    if points.next().is_some() || p.evals.len() != first.evaluations {
        return Err(bad(s0, "shard.json", "its plan differs from the one its inputs give".into()));
    }
    let mut values: Vec<Vec<Value>> = Vec::with_capacity(p.evals.len());
    for i in order {
        values.extend(read[i].values.drain(..).map(|v| v.into_iter().map(Value::from).collect()));
    }
    for (e, v) in values.iter().enumerate() {
        if v.len() != super::metrics_of(&requirements, p.evals[e].1).len() {
            return Err(bad(s0, "shard.json", format!("evaluation {e} records {} values", v.len())));
        }
    }
    let text = s0.requirements.clone();
    Ok((assemble(&requirements, &scenario, kind, p, &values), text))
}
