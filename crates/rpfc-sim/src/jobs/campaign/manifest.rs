//! `campaign.json`: every setting that changes a result, the run range, and the SHA-256
//! digests of the files written beside it; parsed strictly (unknown keys refused) and
//! checked whole ([`Manifest::check`]) before a shard is merged.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use super::sampling::{bounds, Mode, MAX_SAMPLES};
use crate::batch::plan::shard_range;
use crate::controllers::ControllerKind;
use crate::scenario::Scenario;

/// The version of rpfc that wrote a manifest (shards merge only with their own version).
pub const RPFC_VERSION: &str = env!("CARGO_PKG_VERSION");

/// The files of a campaign directory that `campaign.json` holds digests of, in the
/// order they are written (then `campaign.json` itself).
pub const DIGESTED: [&str; 5] = ["runs.csv", "summary.json", "summary.md", "figure.svg", "figure.png"];

/// The manifest of a campaign (`campaign.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Manifest {
    /// Scenario name (a plain name: no `/`, `\`, `..` or control characters).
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
    /// IOL + ESO got the same measurement noise as the others (`--equal-noise`: the
    /// scenario's `noise.iol_eso_alpha` was ignored).
    pub equal_noise: bool,
    /// The varied keys (`--vary`); absent when none.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub vary: Vec<super::vary::Vary>,
    /// The rpfc version that ran it.
    pub rpfc_version: String,
    /// SHA-256 (lowercase hex) of each file in [`DIGESTED`], by file name.
    pub digests: BTreeMap<String, String>,
}

/// Whether `name` is a plain scenario name: not empty, at most 200 bytes, no `/`, `\`,
/// `..` or control characters.
pub fn is_plain_name(name: &str) -> bool {
    !name.is_empty()
        && name.len() <= 200
        && !name.contains(['/', '\\'])
        && !name.contains("..")
        && crate::scenario::name_problem(name).is_none()
}

impl Manifest {
    /// Runs of the whole campaign (per controller): corners with varied keys have more.
    pub fn total(&self) -> usize {
        self.mode.total_with(super::vary::VaryPlan::new(&self.vary).extra.len())
    }

    /// `campaign.json` text.
    pub fn json(&self) -> String {
        crate::de::json_text(self, "{}")
    }

    /// Parse `campaign.json` strictly: every key known, none missing.
    pub fn from_json(text: &str) -> Result<Self, String> {
        serde_json::from_str(text).map_err(|e| format!("not a campaign manifest: {e}"))
    }

    /// The settings that change a result (the manifest without its run range, shard and
    /// digests): shards merge only when theirs are equal.
    pub fn settings(&self) -> Manifest {
        Manifest { runs: [0, 0], shard: None, digests: BTreeMap::new(), ..self.clone() }
    }

    /// Check everything a manifest says against itself: the scenario name is plain, the
    /// scenario TOML is valid and gives the recorded bounds (bit for bit) and name, the
    /// mode, controllers, run range and shard are consistent, the version is this one,
    /// and there is a well-formed digest for each file of [`DIGESTED`]. Returns the
    /// scenario and the controllers.
    pub fn check(&self) -> Result<(Scenario, Vec<ControllerKind>), String> {
        if !is_plain_name(&self.scenario) {
            return Err(format!(
                "scenario = {:?}: expected a plain name (no '/', '\\', '..' or control characters)",
                self.scenario.chars().take(60).collect::<String>()
            ));
        }
        let scenario = Scenario::from_toml(&self.scenario_toml, "scenario_toml", &self.scenario)
            .map_err(|e| format!("scenario_toml: {e}"))?;
        if scenario.name != self.scenario {
            return Err(format!("scenario_toml names scenario {:?}, not {:?}", scenario.name, self.scenario));
        }
        if scenario.to_toml() != self.scenario_toml {
            return Err("scenario_toml is not as rpfc writes it".into());
        }
        let b = bounds(&scenario);
        if b.iter().zip(&self.bounds).any(|(x, y)| x.to_bits() != y.to_bits()) {
            return Err(format!("bounds = {:?} differ from the scenario's {b:?}", self.bounds));
        }
        if let Mode::MonteCarlo { samples, .. } = self.mode
            && (samples == 0 || samples > MAX_SAMPLES)
        {
            return Err(format!("mode.samples = {samples}: expected between 1 and {MAX_SAMPLES}"));
        }
        let mut kinds = Vec::with_capacity(self.controllers.len());
        for name in &self.controllers {
            let k: ControllerKind = name.parse().map_err(|e| format!("controllers: {e}"))?;
            if kinds.contains(&k) {
                return Err(format!("controllers: {name} is given twice"));
            }
            kinds.push(k);
        }
        if kinds.is_empty() {
            return Err("controllers: empty".into());
        }
        super::vary::check(&scenario, &self.vary, self.mode == Mode::Corners).map_err(|e| format!("vary: {e}"))?;
        let total = self.total();
        let expected = match self.shard {
            None => [0, total],
            Some([k, n]) if n > 0 && k < n && n <= total => shard_range(total, k, n),
            Some([k, n]) => return Err(format!("shard = [{k}, {n}]: expected [K, N] with K < N <= {total}")),
        };
        if self.runs != expected {
            return Err(format!("runs = {:?}: expected {expected:?} for shard {:?}", self.runs, self.shard));
        }
        if self.rpfc_version != RPFC_VERSION {
            return Err(format!(
                "written by rpfc {:?}; this is rpfc {RPFC_VERSION} (merge shards with the version that ran them)",
                self.rpfc_version.chars().take(40).collect::<String>()
            ));
        }
        let names: Vec<&str> = self.digests.keys().map(String::as_str).collect();
        let mut wanted = DIGESTED.to_vec();
        wanted.sort_unstable();
        if names != wanted {
            return Err(format!("digests: expected exactly the files {wanted:?}"));
        }
        if let Some((f, _)) = self.digests.iter().find(|(_, d)| !is_sha256_hex(d)) {
            return Err(format!("digests.{f:?}: expected 64 lowercase hex digits"));
        }
        Ok((scenario, kinds))
    }
}

fn is_sha256_hex(s: &str) -> bool {
    s.len() == 64 && s.bytes().all(|b| b.is_ascii_digit() || (b'a'..=b'f').contains(&b))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn plain_names() {
        for ok in ["fig2", "my scenario", "a.b", "été"] {
            assert!(is_plain_name(ok), "{ok}");
        }
        for bad in ["", "../../evil", "a/b", "a\\b", "..", "a\nb", "\u{1b}[2J", &"x".repeat(201)] {
            assert!(!is_plain_name(bad), "{bad:?}");
        }
    }
}
