//! What a campaign samples: its modes (Monte Carlo, corners), the bounds of the
//! uncertainty box, and the sampled parameters of run `i`.
//!
//! Run `i`'s randomness depends only on `(seed, i)`: its parameters come from ChaCha8
//! stream `2 i` ([`param_stream`]), its measurement noise from stream `2 i + 1`
//! ([`crate::batch::plan::noise_stream`]). So the parameters of any run can be recomputed
//! from the manifest alone (which is how `merge` checks a shard's `runs.csv`), and neither
//! the threads nor the shards change a result.

use serde::{Deserialize, Serialize};

use super::vary::VaryPlan;
use crate::batch::plan::param_stream;
use crate::scenario::Scenario;
use crate::sensor::NoiseStream;

/// The eight sampled parameters, in `runs.csv` order.
pub const PARAMS: [&str; 8] = ["f1", "b1", "f2", "b2", "tau", "d1", "d2", "d3"];

/// The most Monte Carlo samples a campaign accepts.
pub const MAX_SAMPLES: usize = 10_000_000;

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
#[serde(rename_all = "kebab-case", tag = "kind", try_from = "ModeFile")]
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

/// [`Mode`] as read: strict (serde ignores extra keys of a tagged unit variant).
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ModeFile {
    kind: ModeKind,
    samples: Option<usize>,
    distribution: Option<Distribution>,
}

#[derive(Deserialize)]
#[serde(rename_all = "kebab-case")]
enum ModeKind {
    MonteCarlo,
    Corners,
}

impl TryFrom<ModeFile> for Mode {
    type Error = &'static str;
    fn try_from(m: ModeFile) -> Result<Self, Self::Error> {
        match (m.kind, m.samples, m.distribution) {
            (ModeKind::MonteCarlo, Some(samples), Some(distribution)) => Ok(Mode::MonteCarlo { samples, distribution }),
            (ModeKind::MonteCarlo, ..) => Err("a monte-carlo mode needs samples and distribution"),
            (ModeKind::Corners, None, None) => Ok(Mode::Corners),
            (ModeKind::Corners, ..) => Err("a corners mode has no samples or distribution"),
        }
    }
}

/// Why [`Mode::chosen`] refused: a campaign names its runs, Monte Carlo samples or the
/// corners, exactly one (no silent default: 1000 runs of four controllers is not a
/// choice to make for the user).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ModeChoice {
    /// Neither samples nor corners.
    Neither,
    /// Both samples and corners.
    Both,
}

impl Mode {
    /// The mode a front end asked for (`--samples N` / `samples=N`, `--corners` /
    /// `corners=True`): the one rule of the CLI and Python, exactly one of the two.
    pub fn chosen(samples: Option<usize>, corners: bool, distribution: Distribution) -> Result<Mode, ModeChoice> {
        match (samples, corners) {
            (Some(samples), false) => Ok(Mode::MonteCarlo { samples, distribution }),
            (None, true) => Ok(Mode::Corners),
            (None, false) => Err(ModeChoice::Neither),
            (Some(_), true) => Err(ModeChoice::Both),
        }
    }

    /// Total number of runs (per controller).
    pub fn total(&self) -> usize {
        self.total_with(0)
    }

    /// Total number of runs with `extra` varied keys beside the eight: corners `2^(8 +
    /// extra) + 1`.
    pub fn total_with(&self, extra: usize) -> usize {
        match self {
            Mode::MonteCarlo { samples, .. } => *samples,
            Mode::Corners => (1usize << (8 + extra.min(super::vary::MAX_CORNER_KEYS))) + 1,
        }
    }
}

/// The bounds of a scenario, absolute values, [`PARAMS`] order. The disturbances as its
/// file writes them (a draw is written back into the file: with `[disturbance] scale =
/// "dynamic-pressure"` they are at the reference condition and each run's scenario scales
/// them to its flight condition; otherwise they are the scenario's).
pub fn bounds(scenario: &Scenario) -> [f64; 8] {
    let u = &scenario.uncertainty;
    let d = &scenario.file.disturbance.constants();
    [u.f1, u.b1, u.f2, u.b2, u.tau, d.d1, d.d2, d.d3].map(f64::abs)
}

/// The parameters and the signs label of run `i` (see [`crate::jobs::campaign`] for the rules).
pub fn sample(seed: u64, mode: Mode, b: &[f64; 8], i: usize) -> ([f64; 8], String) {
    let (p, _, signs) = sample_varied(seed, mode, b, &VaryPlan::new(&[]), i);
    (p, signs)
}

/// One draw in (-1, 1]: uniform, or the normal of σ = 1/2 truncated to [-1, 1] (rejection,
/// at most 64 tries, then the uniform draw).
fn unit_draw(rng: &mut NoiseStream, distribution: Distribution) -> f64 {
    let u = 2.0 * rng.uniform() - 1.0; // (-1, 1]
    match distribution {
        Distribution::Uniform => u,
        Distribution::TruncatedNormal => {
            for _ in 0..64 {
                let z = 0.5 * rng.standard_normal();
                if z.abs() <= 1.0 {
                    return z;
                }
            }
            u
        }
    }
}

/// [`sample`] with varied keys ([`super::vary`]): the eight parameters (a varied one in
/// its own range), the values of the other varied keys, and the signs label (one sign per
/// dimension in corner mode).
pub fn sample_varied(seed: u64, mode: Mode, b: &[f64; 8], plan: &VaryPlan, i: usize) -> ([f64; 8], Vec<f64>, String) {
    let n = plan.extra.len();
    let mid = |r: [f64; 2]| 0.5 * (r[0] + r[1]);
    match mode {
        Mode::Corners => {
            let dims = 8 + n;
            if i >= 1 << dims {
                let p = std::array::from_fn(|j| match (&plan.grid[j], plan.ranges[j]) {
                    (Some(g), Some(r)) => g.on_grid(mid(r)),
                    (None, r) => r.map_or(0.0, mid) + 0.0,
                    (Some(_), None) => 0.0,
                });
                return (p, plan.extra.iter().map(|v| v.on_grid(mid([v.lo, v.hi])) + 0.0).collect(), "centre".into());
            }
            let mut p = [0.0; 8];
            let mut signs = String::with_capacity(dims);
            for j in 0..8 {
                let neg = (i >> j) & 1 == 1;
                p[j] = match plan.ranges[j] {
                    None if neg => -b[j],
                    None => b[j],
                    Some(r) => r[usize::from(!neg)],
                };
                signs.push(if neg { '-' } else { '+' });
            }
            let extra = plan
                .extra
                .iter()
                .enumerate()
                .map(|(k, v)| {
                    let neg = (i >> (8 + k)) & 1 == 1;
                    signs.push(if neg { '-' } else { '+' });
                    (if neg { v.lo } else { v.hi }) + 0.0
                })
                .collect();
            // a zero bound gives 0, never -0 (runs.csv would print "-0")
            (p.map(|v| v + 0.0), extra, signs)
        }
        Mode::MonteCarlo { distribution, .. } => {
            let mut rng = param_stream(seed, i);
            let mut p = [0.0; 8];
            for j in 0..8 {
                let v = unit_draw(&mut rng, distribution);
                p[j] = match plan.ranges[j] {
                    None => b[j] * v,
                    Some(r) => plan.grid[j]
                        .as_ref()
                        .map_or(mid(r) + 0.5 * (r[1] - r[0]) * v, |g| g.on_grid(mid(r) + 0.5 * (r[1] - r[0]) * v)),
                };
            }
            let extra = plan
                .extra
                .iter()
                .map(|k| k.on_grid(mid([k.lo, k.hi]) + 0.5 * (k.hi - k.lo) * unit_draw(&mut rng, distribution)) + 0.0)
                .collect();
            (p.map(|v| v + 0.0), extra, String::new())
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_mode_is_chosen_explicitly() {
        let u = Distribution::Uniform;
        assert_eq!(Mode::chosen(Some(7), false, u), Ok(Mode::MonteCarlo { samples: 7, distribution: u }));
        assert_eq!(Mode::chosen(None, true, u), Ok(Mode::Corners));
        assert_eq!(Mode::chosen(None, false, u), Err(ModeChoice::Neither));
        assert_eq!(Mode::chosen(Some(7), true, u), Err(ModeChoice::Both));
    }

    #[test]
    fn mode_json_is_strict() {
        let m: Mode = serde_json::from_str(r#"{"kind":"corners"}"#).unwrap();
        assert_eq!(m, Mode::Corners);
        let m = Mode::MonteCarlo { samples: 3, distribution: Distribution::TruncatedNormal };
        assert_eq!(serde_json::from_str::<Mode>(&serde_json::to_string(&m).unwrap()).unwrap(), m);
        assert!(serde_json::from_str::<Mode>(r#"{"kind":"monte-carlo","samples":3}"#).is_err());
        assert!(serde_json::from_str::<Mode>(r#"{"kind":"corners","samples":3}"#).is_err());
        assert!(serde_json::from_str::<Mode>(r#"{"kind":"monte-carlo","samples":3,"distribution":"uniform","x":1}"#)
            .is_err());
    }
}
