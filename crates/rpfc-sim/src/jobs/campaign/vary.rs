//! Campaigns over any numeric scenario key: `rpfc campaign --vary loop.input_delay=0:0.02
//! --vary uncertainty.f2=-0.3:0.3`.
//!
//! A varied key is drawn in `[lo, hi]` like the eight paper parameters (uniform, or the
//! truncated normal centred on the midpoint with `σ = (hi - lo) / 4`), from the same
//! per-run stream after them, so that run `i` still depends only on `(seed, i)`:
//!
//! - one of the eight (`uncertainty.f1 b1 f2 b2 tau`, `disturbance.d1 d2 d3`) replaces
//!   that parameter's default range `[-|b|, +|b|]`; it stays in its own `runs.csv` column;
//! - any other numeric (floating-point) key of the scenario file is written into run `i`'s
//!   scenario (checked like a file: both ends of the range must give a valid scenario) and
//!   gets a `runs.csv` column of its own, named by the key, after the standard ones.
//!
//! A key whose values must lie on a grid takes a step, `KEY=LO:HI:STEP`: draws are
//! rounded to the nearest `lo + k step` (`loop.input_delay` takes any value: a
//! continuous latency, `--vary loop.input_delay=0:0.02`).
//!
//! Corners: each other key adds a dimension (bit `8 + k` of the run index set: `lo`,
//! clear: `hi`), so a corner campaign has `2^(8 + n) + 1` runs, the last the centre (every
//! range at its midpoint, the eight paper parameters at 0 unless varied); at most 8 other
//! keys. `campaign show-run` writes every varied value back into the run's scenario.

use serde::{Deserialize, Serialize};

use crate::batch::{invalid, BatchError};
use crate::scenario::{Scenario, ScenarioFile};

/// The scenario keys of the eight sampled parameters, in [`super::sampling::PARAMS`] order.
pub const PAPER_KEYS: [&str; 8] = [
    "uncertainty.f1",
    "uncertainty.b1",
    "uncertainty.f2",
    "uncertainty.b2",
    "uncertainty.tau",
    "disturbance.d1",
    "disturbance.d2",
    "disturbance.d3",
];

/// Most varied keys beside the eight in a corner campaign.
pub const MAX_CORNER_KEYS: usize = 8;

/// Most varied keys.
pub const MAX_KEYS: usize = 32;

/// One `--vary KEY=LO:HI`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Vary {
    /// The dotted scenario key (`loop.input_delay`).
    pub key: String,
    /// Lower end.
    pub lo: f64,
    /// Upper end (`>= lo`).
    pub hi: f64,
    /// A grid step: values are `lo + k step` (a draw is rounded to the nearest), for keys
    /// such as `loop.input_delay` that must be whole multiples of something. Absent: any
    /// value in the range.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub step: Option<f64>,
}

impl Vary {
    /// `v` on this key's grid (the nearest grid point within the range), or `v` itself.
    pub fn on_grid(&self, v: f64) -> f64 {
        match self.step {
            Some(s) if s > 0.0 => {
                let k = ((v - self.lo) / s).round();
                (self.lo + k * s).clamp(self.lo, self.hi) + 0.0
            }
            _ => v,
        }
    }
}

impl std::str::FromStr for Vary {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let bad = |why: &str| format!("vary {}: {why}", crate::text::escape_controls(s));
        let (key, range) = s.split_once('=').ok_or_else(|| bad("expected KEY=LO:HI (e.g. loop.input_delay=0:0.02)"))?;
        let key = key.trim();
        let plain = |part: &str| {
            !part.is_empty() && part.chars().all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '_')
        };
        if key.len() > 100 || !key.split('.').all(plain) {
            return Err(bad(
                "the key is a dotted scenario key of lowercase letters, digits and '_' (e.g. uncertainty.f2)",
            ));
        }
        let parts: Vec<&str> = range.split(':').collect();
        let num = |v: &str| v.trim().parse::<f64>().ok().filter(|v| v.is_finite());
        let (lo, hi, step) = match parts.as_slice() {
            [lo, hi] => (num(lo), num(hi), None),
            [lo, hi, step] => (
                num(lo),
                num(hi),
                Some(num(step).filter(|s| *s > 0.0).ok_or_else(|| bad("STEP must be a number > 0"))?),
            ),
            _ => return Err(bad("expected KEY=LO:HI or KEY=LO:HI:STEP")),
        };
        let (Some(lo), Some(hi)) = (lo, hi) else {
            return Err(bad("LO and HI must be finite numbers"));
        };
        if lo > hi {
            return Err(bad("expected LO <= HI"));
        }
        Ok(Self { key: key.to_string(), lo, hi, step })
    }
}

impl std::fmt::Display for Vary {
    fn fmt(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        write!(f, "{}={:?}:{:?}", self.key, self.lo, self.hi)?;
        match self.step {
            Some(s) => write!(f, ":{s:?}"),
            None => Ok(()),
        }
    }
}

/// Keys a campaign sets itself for every run: never varied.
const NOT_VARIABLE: [&str; 2] = ["seed", "noise.stream"];

/// Whether `key` holds a whole number in the scenario file (varied on a whole grid).
fn is_whole_key(scenario: &Scenario, key: &str) -> bool {
    let Ok(v) = toml::Value::try_from(&scenario.file) else { return false };
    let mut at = &v;
    for part in key.split('.') {
        match at.get(part) {
            Some(x) => at = x,
            None => return false,
        }
    }
    at.is_integer()
}

/// Which of the eight a key is.
pub fn paper_index(key: &str) -> Option<usize> {
    PAPER_KEYS.iter().position(|k| *k == key)
}

/// The varied keys resolved against the bounds: the eight parameters' ranges and the
/// other keys.
#[derive(Debug, Clone, PartialEq)]
pub struct VaryPlan {
    /// `Some([lo, hi])` for a varied paper parameter.
    pub ranges: [Option<[f64; 2]>; 8],
    /// Its `--vary` (for its grid), for a varied paper parameter.
    pub grid: [Option<Vary>; 8],
    /// The other keys, in the order given.
    pub extra: Vec<Vary>,
}

impl VaryPlan {
    /// Resolve `vary` (checked by [`check`]).
    pub fn new(vary: &[Vary]) -> Self {
        let mut ranges = [None; 8];
        let mut grid: [Option<Vary>; 8] = Default::default();
        let mut extra = Vec::new();
        for v in vary {
            match paper_index(&v.key) {
                Some(j) => {
                    ranges[j] = Some([v.lo, v.hi]);
                    grid[j] = v.step.is_some().then(|| v.clone());
                }
                None => extra.push(v.clone()),
            }
        }
        Self { ranges, grid, extra }
    }

    /// The names of the extra `runs.csv` columns.
    pub fn columns(&self) -> Vec<String> {
        self.extra.iter().map(|v| v.key.clone()).collect()
    }
}

/// Set the dotted `key` of a scenario file to `value`.
fn set_key(value: &mut toml::Value, key: &str, v: f64) -> Result<(), String> {
    let mut parts = key.split('.').peekable();
    let mut at = value;
    while let Some(part) = parts.next() {
        let table = at.as_table_mut().ok_or_else(|| format!("{key}: {part} is inside a value, not a table"))?;
        if parts.peek().is_none() {
            match table.get(part) {
                // a whole-number key stays whole (the value is rounded: give a STEP of 1)
                Some(toml::Value::Integer(_)) => {
                    if !(v.is_finite() && v.abs() < 9.0e15) {
                        return Err(format!("{key} = {v:?}: not a whole number the scenario can hold"));
                    }
                    table.insert(part.to_string(), toml::Value::Integer(v.round() as i64));
                    return Ok(());
                }
                // an absent key: a whole value is written whole (a float key reads it too)
                None if v.fract() == 0.0 && v.abs() < 9.0e15 => {
                    table.insert(part.to_string(), toml::Value::Integer(v as i64));
                    return Ok(());
                }
                None | Some(toml::Value::Float(_)) => {
                    table.insert(part.to_string(), toml::Value::Float(v));
                    return Ok(());
                }
                Some(_) => return Err(format!("{key} is not a number in the scenario")),
            }
        }
        at = table.entry(part.to_string()).or_insert_with(|| toml::Value::Table(Default::default()));
    }
    Err(format!("{key}: an empty key"))
}

/// The scenario file with the extra keys set to `values`.
pub fn apply(file: &ScenarioFile, extra: &[Vary], values: &[f64]) -> Result<ScenarioFile, String> {
    let mut v = toml::Value::try_from(file).map_err(|e| e.to_string())?;
    for (k, x) in extra.iter().zip(values) {
        set_key(&mut v, &k.key, *x)?;
    }
    v.try_into().map_err(|e: toml::de::Error| one_line(e.message()))
}

/// A message on one line (toml's may span several).
fn one_line(s: &str) -> String {
    s.split_whitespace().collect::<Vec<_>>().join(" ")
}

/// The scenario of a run: `scenario` with the extra keys at `values`, validated.
pub fn scenario_at(scenario: &Scenario, extra: &[Vary], values: &[f64]) -> Result<Scenario, String> {
    let file = apply(&scenario.file, extra, values)?;
    Scenario::validate(file, "vary", &scenario.name).map_err(|e| one_line(&e.to_string()))
}

/// Check `vary` for a campaign on `scenario`: known, numeric keys, each once; paper
/// uncertainties within (-1, 1); every other key valid at both ends of its range.
pub fn check(scenario: &Scenario, vary: &[Vary], corners: bool) -> Result<(), BatchError> {
    if vary.len() > MAX_KEYS {
        return Err(invalid("vary", format!("{} keys", vary.len()), &format!("at most {MAX_KEYS} keys")));
    }
    for (i, v) in vary.iter().enumerate() {
        if vary[..i].iter().any(|w| w.key == v.key) {
            return Err(invalid("vary", &v.key, "each key once"));
        }
        if !(v.lo.is_finite() && v.hi.is_finite() && v.lo <= v.hi) {
            return Err(invalid("vary", v, "LO <= HI, both finite"));
        }
        // keys the campaign itself sets per run (a varied value would be overwritten), and
        // keys that are not numbers of the scenario
        if NOT_VARIABLE.contains(&v.key.as_str()) {
            return Err(invalid(
                "vary",
                &v.key,
                "a key a campaign can vary (the campaign sets seed and noise.stream per run)",
            ));
        }
        if is_whole_key(scenario, &v.key) {
            let whole = |x: f64| x.fract() == 0.0 && x.abs() < 9.0e15;
            if !(whole(v.lo) && whole(v.hi) && v.step.is_some_and(whole)) {
                return Err(invalid("vary", v, "whole numbers LO:HI:STEP for this whole-number key"));
            }
        }
        if paper_index(&v.key).is_some_and(|j| j < 5) && !(v.lo > -1.0 && v.hi < 1.0) {
            return Err(invalid(
                "vary",
                v,
                "an uncertainty range inside (-1, 1) (a sample of -1 or less is not a plant)",
            ));
        }
        // both ends and a point inside, written into the scenario file, must give a valid
        // scenario (a key on a grid, such as loop.input_delay, needs a STEP)
        // (corners fly only the ends and the midpoint)
        let fraction = if corners { 0.5 } else { 0.3819660112501051 };
        let inside = v.on_grid(v.lo + fraction * (v.hi - v.lo));
        // every grid value it can fly (up to 4096 of them), else both ends and a point inside
        let grid: Vec<f64> = match v.step {
            Some(step) if step > 0.0 && (v.hi - v.lo) / step <= 4096.0 => {
                let n = ((v.hi - v.lo) / step).round() as usize;
                (0..=n).map(|k| v.on_grid(v.lo + k as f64 * step)).collect()
            }
            _ => vec![v.lo, v.hi, inside],
        };
        for x in grid {
            scenario_at(scenario, std::slice::from_ref(v), &[x]).map_err(|e| {
                let hint = if x == inside && v.step.is_none() { "; a key on a grid needs KEY=LO:HI:STEP" } else { "" };
                invalid("vary", v, &format!("a range the scenario accepts ({e}{hint})"))
            })?;
        }
    }
    // all the other keys together at their extremes (what the corners, and the tails of a
    // Monte Carlo, fly at once)
    let plan = VaryPlan::new(vary);
    for end in [0, 1] {
        let values: Vec<f64> = plan.extra.iter().map(|v| if end == 0 { v.lo } else { v.hi }).collect();
        scenario_at(scenario, &plan.extra, &values).map_err(|e| {
            invalid(
                "vary",
                if end == 0 { "every key at LO" } else { "every key at HI" },
                &format!("ranges the scenario accepts together ({e})"),
            )
        })?;
    }
    let extra = plan.extra.len();
    if corners && extra > MAX_CORNER_KEYS {
        return Err(invalid(
            "vary",
            format!("{extra} keys beside the eight"),
            &format!("at most {MAX_CORNER_KEYS} with corners (2^(8 + n) + 1 runs)"),
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parse_and_apply() {
        let v: Vary = "loop.input_delay=0:0.02".parse().unwrap();
        assert_eq!((v.key.as_str(), v.lo, v.hi), ("loop.input_delay", 0.0, 0.02));
        assert!("loop.input_delay=0.02:0".parse::<Vary>().unwrap_err().contains("LO <= HI"));
        let g: Vary = "loop.input_delay=0:0.02:0.001".parse().unwrap();
        assert_eq!(
            (g.on_grid(0.01749), g.on_grid(0.0171), g.to_string()),
            (0.017, 0.017, "loop.input_delay=0.0:0.02:0.001".into())
        );
        assert_eq!("k.x=1:1e308".parse::<Vary>().unwrap().to_string(), "k.x=1.0:1e308", "no 309-digit echo");
        assert!("x".parse::<Vary>().is_err());
        assert!("Loop.x=0:1".parse::<Vary>().is_err());
        let sc = Scenario::load("fig2").unwrap();
        let at = scenario_at(&sc, std::slice::from_ref(&v), &[0.01]).unwrap();
        assert_eq!(at.loop_settings.input_delay, 0.01);
        assert_eq!(at.uncertainty, sc.uncertainty);
        // a continuous latency: Monte Carlo without a grid step
        check(&sc, std::slice::from_ref(&v), false).unwrap();
        check(&sc, std::slice::from_ref(&v), true).unwrap();
        check(&sc, &[g], false).unwrap();
        // a whole-number key takes whole values; errors stay on one line
        let d: Vary = "sensor.alpha.delay=0:10:1".parse().unwrap();
        assert_eq!(scenario_at(&sc, &[d], &[3.0]).unwrap().sensor.alpha.unwrap().delay, 3);
        let e = check(&sc, &["reference.preview=0:1".parse().unwrap()], false).unwrap_err().to_string();
        assert!(!e.contains('\n'), "{e}");
        // a key that is not a number, an unknown key, a value the scenario refuses
        let bad = |s: &str| check(&sc, &[s.parse().unwrap()], false).unwrap_err().to_string();
        assert!(bad("reference.kind=0:1").contains("not a number"), "{}", bad("reference.kind=0:1"));
        assert!(bad("loop.nothing=0:1").contains("unknown field"), "{}", bad("loop.nothing=0:1"));
        assert!(bad("loop.input_delay=0:5").contains("loop.input_delay = 5"), "{}", bad("loop.input_delay=0:5"));
        assert!(bad("uncertainty.f2=-1:0.3").contains("inside (-1, 1)"));
    }
}
