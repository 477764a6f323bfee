//! The tuned parameters: which scenario keys, their ranges, and the map from the
//! optimizer's unbounded coordinates to a valid design.
//!
//! A key ([`Param`]) is a controller key of the scenario file (`pfc.*`, `ndo.*`,
//! `sdre.*`, `iol_eso.*`): a number, or an array whose every element is a dimension of its
//! own (`ndo.gains[0..3]`). Each dimension takes its key's range (the defaults of
//! [`DEFAULTS`], or `--range KEY=LO:HI`, which applies to every element of an array).
//!
//! The optimizer moves `w` in R^n; dimension `j`'s fraction of its range is
//! `s = (1 + sin w_j) / 2` in `[0, 1]`, so every point of R^n is a design inside the box
//! (the worst-case search's transform). Then:
//! - a real key: `lo + s (hi - lo)`, or `lo (hi / lo)^s` for a log-scaled key (positive
//!   keys spanning decades: gains, weights, bandwidths), so that the optimizer's steps
//!   are relative;
//! - an integer key (`pfc.base_functions`): the nearest whole number;
//! - `pfc.coincidence` (n strictly increasing whole periods in `[lo, hi]`): the first
//!   point in `[lo, hi - (n - 1)]` and `n - 1` gaps in `[1, hi - lo]`, each point
//!   `min(previous + gap, hi - (points after it))`: strictly increasing and within the
//!   range for every `w`.

use crate::batch::{invalid, BatchError};
use crate::jobs::campaign::vary::Vary;
use crate::scenario::replace::{replace, Change};
use crate::scenario::Scenario;

/// How a key's values are mapped.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Scale {
    /// Linear in its range.
    Linear,
    /// Logarithmic in its range (`lo > 0`).
    Log,
    /// Whole numbers.
    Integer,
    /// Strictly increasing whole numbers (`pfc.coincidence`).
    Increasing,
}

/// The default ranges and scales of the known keys: `(key, lo, hi, scale, unit)`.
pub const DEFAULTS: [(&str, f64, f64, Scale, &str); 9] = [
    ("pfc.rise_time", 0.05, 2.0, Scale::Log, "s"),
    ("pfc.coincidence", 1.0, 30.0, Scale::Increasing, "control periods"),
    ("pfc.base_functions", 1.0, 3.0, Scale::Integer, ""),
    ("ndo.gains", 2.0, 200.0, Scale::Log, "1/s"),
    ("sdre.q", 0.01, 1e4, Scale::Log, ""),
    ("sdre.r", 0.01, 1e3, Scale::Log, ""),
    ("iol_eso.control_bandwidth", 1.0, 50.0, Scale::Log, "rad/s"),
    ("iol_eso.observer_bandwidth", 10.0, 1000.0, Scale::Log, "rad/s"),
    ("iol_eso.prefilter_bandwidth", 1.0, 200.0, Scale::Log, "rad/s"),
];

/// The tables whose keys are controller keys.
const CONTROLLER_TABLES: [&str; 4] = ["pfc", "ndo", "sdre", "iol_eso"];

/// One tuned key.
#[derive(Debug, Clone, PartialEq)]
pub struct Param {
    /// The dotted scenario key.
    pub key: String,
    /// Its range (each element's, for an array).
    pub lo: f64,
    /// Its range.
    pub hi: f64,
    /// How values are mapped.
    pub scale: Scale,
    /// Elements: 1 for a number, the array's length for an array.
    pub len: usize,
    /// Whether the key is an array in the scenario file.
    pub array: bool,
    /// The scenario's own value of each element (the paper's tuning for the presets).
    pub initial: Vec<f64>,
}

impl Param {
    /// The names of its dimensions: `pfc.rise_time`, `ndo.gains[1]`.
    pub fn names(&self) -> Vec<String> {
        if self.array {
            (0..self.len).map(|i| format!("{}[{i}]", self.key)).collect()
        } else {
            vec![self.key.clone()]
        }
    }
}

/// The value at `key` of the scenario file, as TOML; where the file leaves the key out
/// because it is at its default (`pfc.model_delay` = 0, the only such controller key),
/// that default.
fn lookup(scenario: &Scenario, key: &str) -> Option<toml::Value> {
    let written = || {
        let mut at = toml::Value::try_from(&scenario.file).ok()?;
        for part in key.split('.') {
            at = at.get(part)?.clone();
        }
        Some(at)
    };
    written().or_else(|| (key == "pfc.model_delay").then(|| toml::Value::Float(scenario.pfc_params().model_delay)))
}

/// The keys of `list` (comma-separated) with their ranges (`ranges` override the
/// defaults; a key without a default needs one), checked against `scenario`.
pub fn params(scenario: &Scenario, list: &[String], ranges: &[Vary]) -> Result<Vec<Param>, BatchError> {
    if list.is_empty() {
        return Err(invalid("params", "(none)", "at least one key (e.g. pfc.rise_time,ndo.gains)"));
    }
    if list.len() > 16 {
        return Err(invalid("params", format!("{} keys", list.len()), "at most 16 keys"));
    }
    for r in ranges {
        if !list.contains(&r.key) {
            return Err(invalid("range", &r.key, "one of the tuned keys (params)"));
        }
        if r.step.is_some() {
            return Err(invalid("range", r, "KEY=LO:HI (whole-number keys are rounded; no STEP)"));
        }
    }
    let mut out: Vec<Param> = Vec::new();
    for key in list {
        if out.iter().any(|p| &p.key == key) {
            return Err(invalid("params", key, "each key once"));
        }
        let table = key.split('.').next().unwrap_or("");
        if !CONTROLLER_TABLES.contains(&table) {
            return Err(invalid(
                "params",
                key,
                "a controller key of the scenario: pfc.*, ndo.*, sdre.*, iol_eso.* (e.g. pfc.rise_time, ndo.gains)",
            ));
        }
        let value = lookup(scenario, key).ok_or_else(|| invalid("params", key, "a key of the scenario file"))?;
        let known = DEFAULTS.iter().find(|d| d.0 == key);
        let elements: Vec<toml::Value> = match &value {
            toml::Value::Array(a) => a.clone(),
            v => vec![v.clone()],
        };
        let array = value.is_array();
        let initial: Vec<f64> = elements
            .iter()
            .map(|e| e.as_float().or_else(|| e.as_integer().map(|i| i as f64)))
            .collect::<Option<_>>()
            .unwrap_or_default();
        // a schedule (a table over Mach, a grid) is replaced by fixed values, starting
        // from the schedule's at the design condition
        let design = if initial.is_empty() || value.is_table() { design_values(scenario, key) } else { None };
        let array = match &design {
            Some(d) => d.len() > 1,
            None => array,
        };
        let initial = design.unwrap_or(initial);
        if initial.is_empty() {
            return Err(invalid("params", key, "a numeric key (a number or an array of numbers)"));
        }
        let whole = elements.iter().all(|e| e.is_integer());
        let range = ranges.iter().find(|r| &r.key == key);
        let (lo, hi, scale) = match (known, range) {
            (Some(d), Some(r)) => (r.lo, r.hi, d.3),
            // as many base functions as coincidence points at most
            (Some(d), None) if key == "pfc.base_functions" => {
                (d.1, d.2.min(scenario.pfc.coincidence.len() as f64), d.3)
            }
            (Some(d), None) => (d.1, d.2, d.3),
            (None, Some(r)) => (r.lo, r.hi, if whole { Scale::Integer } else { Scale::Linear }),
            (None, None) => {
                return Err(invalid("range", key, &format!("a range for {key} {key}=LO:HI: it has no default range")))
            }
        };
        let len = initial.len();
        let p = Param { key: key.clone(), lo, hi, scale, len, array, initial };
        check_range(scenario, &p)?;
        out.push(p);
    }
    Ok(out)
}

/// The values at the scenario's design condition of a schedulable key (`None` for
/// another key).
fn design_values(scenario: &Scenario, key: &str) -> Option<Vec<f64>> {
    Some(match key {
        "pfc.rise_time" => vec![scenario.pfc_params().rise_time],
        "ndo.gains" => scenario.ndo_params().gains.to_vec(),
        "sdre.q" => scenario.sdre_params().q.to_vec(),
        "sdre.r" => vec![scenario.sdre_params().r],
        "iol_eso.control_bandwidth" => vec![scenario.iol_eso_params().control_bandwidth],
        "iol_eso.observer_bandwidth" => vec![scenario.iol_eso_params().observer_bandwidth],
        "iol_eso.prefilter_bandwidth" => vec![scenario.iol_eso_params().prefilter_bandwidth],
        _ => return None,
    })
}

/// The range of `p` must be a range of designs: `lo < hi`, positive for a log key, whole
/// ends and room for every point of an increasing key, and both ends valid scenarios.
fn check_range(scenario: &Scenario, p: &Param) -> Result<(), BatchError> {
    let shown = format!("{}={}:{}", p.key, p.lo, p.hi);
    if !(p.lo.is_finite() && p.hi.is_finite() && p.lo < p.hi) {
        return Err(invalid("range", &shown, "LO < HI, both finite"));
    }
    match p.scale {
        Scale::Log if p.lo <= 0.0 => {
            return Err(invalid("range", &shown, "LO > 0 (a positive key, tuned in log scale)"))
        }
        Scale::Integer | Scale::Increasing if p.lo.fract() != 0.0 || p.hi.fract() != 0.0 => {
            return Err(invalid("range", &shown, "whole numbers LO:HI for this whole-number key"))
        }
        Scale::Increasing if p.hi - p.lo + 1.0 < p.len as f64 => {
            return Err(invalid(
                "range",
                &shown,
                &format!("room for {} strictly increasing points (HI - LO >= {})", p.len, p.len - 1),
            ))
        }
        _ => {}
    }
    for end in [p.lo, p.hi] {
        let values: Vec<f64> = match p.scale {
            Scale::Increasing if end == p.lo => (0..p.len).map(|i| p.lo + i as f64).collect(),
            Scale::Increasing => (0..p.len).map(|i| p.hi - (p.len - 1 - i) as f64).collect(),
            _ => vec![end; p.len],
        };
        replace(scenario, &[change(p, &values)])
            .map_err(|e| invalid("range", &shown, &format!("a range the scenario accepts ({e})")))?;
    }
    Ok(())
}

/// The scenario change that sets `p` to `values`.
pub fn change(p: &Param, values: &[f64]) -> Change {
    let whole = matches!(p.scale, Scale::Integer | Scale::Increasing);
    let one = |v: f64| if whole { toml::Value::Integer(v.round() as i64) } else { toml::Value::Float(v) };
    let value = if p.array { toml::Value::Array(values.iter().map(|v| one(*v)).collect()) } else { one(values[0]) };
    (p.key.clone(), Some(value))
}

/// The dimensions of `params` (one per element).
pub fn dimensions(params: &[Param]) -> usize {
    params.iter().map(|p| p.len).sum()
}

/// The fraction of the range of `w`.
fn fraction(w: f64) -> f64 {
    (0.5 * (1.0 + w.sin())).clamp(0.0, 1.0)
}

/// The `w` of a fraction (the inverse of [`fraction`] on `[-π/2, π/2]`).
fn unfraction(s: f64) -> f64 {
    (2.0 * s.clamp(0.0, 1.0) - 1.0).asin()
}

fn real(p: &Param, s: f64) -> f64 {
    match p.scale {
        Scale::Log => (p.lo * (p.hi / p.lo).powf(s)).clamp(p.lo, p.hi),
        Scale::Integer => (p.lo + s * (p.hi - p.lo)).round().clamp(p.lo, p.hi),
        _ => (p.lo + s * (p.hi - p.lo)).clamp(p.lo, p.hi),
    }
}

fn unreal(p: &Param, v: f64) -> f64 {
    let v = v.clamp(p.lo, p.hi);
    match p.scale {
        Scale::Log => (v / p.lo).ln() / (p.hi / p.lo).ln(),
        _ => (v - p.lo) / (p.hi - p.lo),
    }
}

/// The design at `w`: every element's value, in [`Param::names`] order.
pub fn design(params: &[Param], w: &[f64]) -> Vec<f64> {
    let mut out = Vec::with_capacity(w.len());
    let mut k = 0;
    for p in params {
        let w = &w[k..k + p.len];
        k += p.len;
        if p.scale == Scale::Increasing {
            let n = p.len;
            let first = (p.lo + fraction(w[0]) * (p.hi - p.lo - (n - 1) as f64)).round();
            let mut prev = first;
            out.push(first);
            for (i, wi) in w.iter().enumerate().skip(1) {
                let gap = (1.0 + fraction(*wi) * (p.hi - p.lo - 1.0)).round();
                let v = (prev + gap).min(p.hi - (n - 1 - i) as f64);
                out.push(v);
                prev = v;
            }
        } else {
            out.extend(w.iter().map(|wi| real(p, fraction(*wi))));
        }
    }
    out
}

/// A `w` whose design is `values` (the values clamped into their ranges).
pub fn coordinates(params: &[Param], values: &[f64]) -> Vec<f64> {
    let mut out = Vec::with_capacity(values.len());
    let mut k = 0;
    for p in params {
        let v = &values[k..k + p.len];
        k += p.len;
        if p.scale == Scale::Increasing {
            let n = p.len as f64;
            let span = (p.hi - p.lo - (n - 1.0)).max(1e-9);
            out.push(unfraction((v[0] - p.lo) / span));
            for i in 1..v.len() {
                out.push(unfraction((v[i] - v[i - 1] - 1.0) / (p.hi - p.lo - 1.0).max(1e-9)));
            }
        } else {
            out.extend(v.iter().map(|x| unfraction(unreal(p, *x))));
        }
    }
    out
}

/// The scenario of the design `values` (in [`Param::names`] order), named `name`.
pub fn scenario_of(base: &Scenario, params: &[Param], values: &[f64], name: &str) -> Result<Scenario, String> {
    let mut changes = Vec::with_capacity(params.len() + 1);
    let mut k = 0;
    for p in params {
        changes.push(change(p, &values[k..k + p.len]));
        k += p.len;
    }
    changes.push(("name".into(), Some(toml::Value::String(name.into()))));
    replace(base, &changes).map_err(|e| e.to_string())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fig2() -> Scenario {
        Scenario::load("fig2").unwrap()
    }

    fn keys(s: &str) -> Vec<String> {
        s.split(',').map(String::from).collect()
    }

    #[test]
    fn defaults_initial_values_and_names() {
        let ps = params(&fig2(), &keys("pfc.rise_time,pfc.coincidence,ndo.gains"), &[]).unwrap();
        assert_eq!(ps[0].initial, vec![0.2]);
        assert_eq!(ps[1].initial, vec![7.0, 8.0]);
        assert_eq!(ps[2].initial, vec![20.0, 30.0, 40.0]);
        assert_eq!(dimensions(&ps), 6);
        assert_eq!(ps[2].names(), vec!["ndo.gains[0]", "ndo.gains[1]", "ndo.gains[2]"]);
        // the paper's design survives the round trip through the coordinates
        let init: Vec<f64> = ps.iter().flat_map(|p| p.initial.clone()).collect();
        let back = design(&ps, &coordinates(&ps, &init));
        for (a, b) in back.iter().zip(&init) {
            assert!((a - b).abs() < 1e-9 * b.abs().max(1.0), "{back:?} vs {init:?}");
        }
    }

    #[test]
    fn every_coordinate_is_a_valid_design_within_bounds() {
        let sc = fig2();
        let r: Vec<Vary> = vec!["ndo.gains=5:60".parse().unwrap(), "pfc.coincidence=2:12".parse().unwrap()];
        let ps = params(&sc, &keys("pfc.rise_time,pfc.coincidence,ndo.gains,pfc.base_functions"), &r).unwrap();
        assert_eq!((ps[2].lo, ps[2].hi), (5.0, 60.0));
        let n = dimensions(&ps);
        // a deterministic spread of points over R^n, far beyond [-pi/2, pi/2]
        for i in 0..400 {
            let w: Vec<f64> = (0..n).map(|j| ((i * 7 + j * 13) as f64 * 0.731).sin() * 9.0).collect();
            let d = design(&ps, &w);
            assert!((0.05..=2.0).contains(&d[0]));
            let c = &d[1..3];
            assert!(c[0] >= 2.0 && c[1] <= 12.0 && c[1] > c[0], "{c:?}");
            assert!(c.iter().all(|v| v.fract() == 0.0));
            assert!(d[3..6].iter().all(|g| (5.0..=60.0).contains(g)));
            assert!([1.0, 2.0].contains(&d[6]));
            scenario_of(&sc, &ps, &d, "t").unwrap();
        }
        // the ends are reached
        let lo = design(&ps, &vec![-std::f64::consts::FRAC_PI_2; n]);
        let hi = design(&ps, &vec![std::f64::consts::FRAC_PI_2; n]);
        assert_eq!((lo[0], lo[1], lo[2], lo[3], lo[6]), (0.05, 2.0, 3.0, 5.0, 1.0));
        // two coincidence points: at most two base functions
        assert_eq!((hi[1], hi[2], hi[3], hi[6]), (11.0, 12.0, 60.0, 2.0));
    }

    #[test]
    fn three_increasing_points_stay_increasing() {
        let sc = Scenario::load("fig2").unwrap();
        let sc =
            replace(&sc, &[("pfc.coincidence".into(), Some(toml::Value::try_from(vec![3, 5, 9]).unwrap()))]).unwrap();
        let ps = params(&sc, &keys("pfc.coincidence"), &["pfc.coincidence=1:6".parse().unwrap()]).unwrap();
        for i in 0..200 {
            let w: Vec<f64> = (0..3).map(|j| ((i * 3 + j * 5) as f64).cos() * 4.0).collect();
            let d = design(&ps, &w);
            assert!(d[0] >= 1.0 && d[0] < d[1] && d[1] < d[2] && d[2] <= 6.0, "{d:?}");
        }
    }

    /// The latency-aware PFC's `model_delay`, absent from fig2's file (its default, 0),
    /// is tunable: it starts from 0, within its range, and a written value is kept.
    #[test]
    fn the_model_delay_is_tunable_where_the_file_leaves_it_out() {
        let r: Vec<Vary> = vec!["pfc.model_delay=0:0.02".parse().unwrap()];
        let ps = params(&fig2(), &keys("pfc.model_delay"), &r).unwrap();
        assert_eq!((ps[0].initial.clone(), ps[0].lo, ps[0].hi, ps[0].array), (vec![0.0], 0.0, 0.02, false));
        let sc = replace(&fig2(), &[("pfc.model_delay".into(), Some(0.01.into()))]).unwrap();
        assert_eq!(params(&sc, &keys("pfc.model_delay"), &r).unwrap()[0].initial, vec![0.01]);
        // its range is checked against the scenario's (8 control periods)
        let e = params(&fig2(), &keys("pfc.model_delay"), &["pfc.model_delay=0:1".parse().unwrap()]);
        assert!(e.unwrap_err().to_string().contains("a range the scenario accepts"));
    }

    #[test]
    fn bad_keys_and_ranges_name_the_field() {
        let sc = fig2();
        let e = |list: &str, r: &[&str]| {
            let r: Vec<Vary> = r.iter().map(|s| s.parse().unwrap()).collect();
            params(&sc, &keys(list), &r).unwrap_err().to_string()
        };
        assert!(e("servo.rate_limit", &[]).starts_with("params = servo.rate_limit: expected a controller key"));
        assert!(e("pfc.nope", &[]).starts_with("params = pfc.nope: expected a key of the scenario"));
        assert!(e("ndo.gains", &["ndo.gains=-1:5"]).contains("LO > 0"));
        assert!(e("ndo.gains", &["pfc.rise_time=0.1:1"])
            .starts_with("range = pfc.rise_time: expected one of the tuned keys (params)"));
        assert!(e("pfc.coincidence", &["pfc.coincidence=1.5:9"]).contains("whole numbers"));
        assert!(e("pfc.coincidence", &["pfc.coincidence=3:3.0"]).contains("LO < HI"));
        assert!(e("ndo.gains", &["ndo.gains=1:1e9"]).contains("a range the scenario accepts"));
        assert!(e("ndo.gains,ndo.gains", &[]).contains("each key once"));
    }
}
