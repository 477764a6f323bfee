//! The requirements file (TOML, `docs/requirements.md`): a `[conditions]` table of
//! defaults and one `[[requirement]]` table per requirement, each of which may override
//! any condition key in its own `conditions` table.
//!
//! ```
//! let text = r#"
//! [conditions]
//! plants = ["corners"]
//! alpha = [0.0, 5.0]
//!
//! [[requirement]]
//! name = "dm"
//! metric = "dm"
//! at = "plant-input"
//! bound = ">= 10 ms"
//!
//! [[requirement]]
//! name = "offset"
//! metric = "offset"
//! bound = "<= 0.1 deg"
//! conditions = { plants = ["nominal"] }
//! "#;
//! let reqs = rpfc_sim::requirements::file::parse(text).unwrap();
//! assert_eq!(reqs.len(), 2);
//! assert_eq!(reqs[0].bound.text(), ">= 10 ms");
//! assert_eq!(reqs[1].conditions.alpha, Some(vec![0.0, 5.0]));
//! let e = rpfc_sim::requirements::file::parse(&text.replace("10 ms", "10 parsecs")).unwrap_err();
//! assert!(e.to_string().starts_with("requirement[0].bound = \">= 10 parsecs\": expected"));
//! ```

use serde::Deserialize;

use super::metric::{MARGIN_METRICS, RUN_METRICS};
use super::{Bound, Conditions, Envelope, Metric, Op, Over, PlantSet, Requirement};
use crate::analysis::breaks::BreakPoint;

/// The most requirements in a file.
pub const MAX_REQUIREMENTS: usize = 1000;
/// The most values of one condition list (alpha, seeds, an envelope axis).
pub const MAX_LIST: usize = 1000;
/// The most Monte Carlo samples.
pub const MAX_SAMPLES: usize = 100_000;
/// The largest |alpha| (deg), as `rpfc margins --alpha`.
pub const MAX_ALPHA: f64 = crate::analysis::files::MAX_ALPHA;
/// Mach numbers an envelope accepts (`rpfc envelope --mach`'s range).
pub const MACH_RANGE: [f64; 2] = [0.1, 20.0];

/// A requirements file that cannot be read.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum RequirementsError {
    /// Not TOML of the expected shape (an unknown key, a wrong type).
    #[error("{0}")]
    Syntax(String),
    /// A value outside what is accepted.
    #[error("{field} = {value}: expected {expected}")]
    Invalid {
        /// The field (`requirement[2].bound`).
        field: String,
        /// The value given (quoted when text).
        value: String,
        /// What is accepted.
        expected: String,
    },
}

fn invalid(field: &str, value: impl std::fmt::Display, expected: impl Into<String>) -> RequirementsError {
    RequirementsError::Invalid { field: field.into(), value: value.to_string(), expected: expected.into() }
}

fn quoted(s: &str) -> String {
    format!("{:?}", crate::text::clip(&crate::text::escape_controls(s), 80))
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawFile {
    #[serde(default)]
    conditions: RawConditions,
    #[serde(default)]
    requirement: Vec<RawRequirement>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawRequirement {
    name: String,
    metric: String,
    at: Option<String>,
    bound: String,
    over: Option<String>,
    #[serde(default)]
    conditions: RawConditions,
}

#[derive(Debug, Default, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawConditions {
    plants: Option<Vec<String>>,
    samples: Option<i64>,
    sample_seed: Option<i64>,
    search_evaluations: Option<i64>,
    alpha: Option<Vec<f64>>,
    envelope: Option<RawEnvelope>,
    vary: Option<Vec<String>>,
    noise_seeds: Option<Vec<i64>>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawEnvelope {
    mach: Vec<f64>,
    altitude: Vec<f64>,
    plants: Option<Vec<String>>,
}

impl RawConditions {
    /// `self` with every key `over` sets replaced.
    fn merged(&self, over: &RawConditions) -> RawConditions {
        RawConditions {
            plants: over.plants.clone().or_else(|| self.plants.clone()),
            samples: over.samples.or(self.samples),
            sample_seed: over.sample_seed.or(self.sample_seed),
            search_evaluations: over.search_evaluations.or(self.search_evaluations),
            alpha: over.alpha.clone().or_else(|| self.alpha.clone()),
            envelope: over.envelope.clone().or_else(|| self.envelope.clone()),
            vary: over.vary.clone().or_else(|| self.vary.clone()),
            noise_seeds: over.noise_seeds.clone().or_else(|| self.noise_seeds.clone()),
        }
    }
}

/// Read a requirements file's text.
pub fn parse(text: &str) -> Result<Vec<Requirement>, RequirementsError> {
    let raw: RawFile = toml::from_str(text).map_err(|e| {
        let line =
            e.span().map(|s| text.as_bytes()[..s.start.min(text.len())].iter().filter(|b| **b == b'\n').count() + 1);
        let msg = e.message().split_whitespace().collect::<Vec<_>>().join(" ");
        RequirementsError::Syntax(match line {
            Some(l) => format!("line {l}: {msg}"),
            None => msg,
        })
    })?;
    if raw.requirement.is_empty() {
        return Err(invalid("requirement", "none", "at least one [[requirement]] table"));
    }
    if raw.requirement.len() > MAX_REQUIREMENTS {
        return Err(invalid("requirement", raw.requirement.len(), format!("at most {MAX_REQUIREMENTS} requirements")));
    }
    conditions(&raw.conditions, "conditions")?;
    let mut out: Vec<Requirement> = Vec::with_capacity(raw.requirement.len());
    for (i, r) in raw.requirement.iter().enumerate() {
        let f = |k: &str| format!("requirement[{i}].{k}");
        let plain = |c: char| c.is_ascii_alphanumeric() || "-_.".contains(c);
        // starting with a letter or digit: a CSV cell `-A1` would be a spreadsheet formula
        let first_plain = r.name.starts_with(|c: char| c.is_ascii_alphanumeric());
        if r.name.is_empty() || r.name.len() > 64 || !r.name.chars().all(plain) || !first_plain {
            return Err(invalid(
                &f("name"),
                quoted(&r.name),
                "1 to 64 letters, digits, '-', '_' or '.', starting with a letter or digit",
            ));
        }
        if out.iter().any(|o| o.name == r.name) {
            return Err(invalid(&f("name"), quoted(&r.name), "a name no other requirement has"));
        }
        let metric = metric(&r.metric, r.at.as_deref(), &f)?;
        let bound = bound(&r.bound, metric, &f("bound"))?;
        let over = match r.over.as_deref() {
            None => Over::Each,
            Some(s) => over(s).ok_or_else(|| {
                invalid(
                    &f("over"),
                    quoted(s),
                    "each, max, min, mean or pN with 0 < N <= 100 (p95: the 95th percentile)",
                )
            })?,
        };
        let conditions = conditions(&raw.conditions.merged(&r.conditions), &f("conditions"))?;
        out.push(Requirement { name: r.name.clone(), metric, bound, over, conditions });
    }
    Ok(out)
}

/// The metric `name` at the break point `at` (margins only; default `plant-input`);
/// `f` names a field in errors (`metric`, `at`: `requirement[2].metric`, `--metric`).
///
/// ```
/// let m = rpfc_sim::requirements::file::metric("dm", Some("q-sensor"), &|k| format!("--{k}")).unwrap();
/// assert_eq!(m.name(), "dm@q-sensor");
/// let e = rpfc_sim::requirements::file::metric("iae", Some("q-sensor"), &|k| format!("--{k}")).unwrap_err();
/// assert!(e.to_string().starts_with("--at = \"q-sensor\": expected no break point"));
/// ```
pub fn metric(name: &str, at: Option<&str>, f: &dyn Fn(&str) -> String) -> Result<Metric, RequirementsError> {
    let names = || {
        let m: Vec<&str> = MARGIN_METRICS.iter().map(|e| e.1).chain(RUN_METRICS.iter().map(|e| e.1)).collect();
        m.join(", ")
    };
    if let Some(e) = RUN_METRICS.iter().find(|e| e.1 == name) {
        if let Some(at) = at {
            return Err(invalid(
                &f("at"),
                quoted(at),
                format!("no break point: {name} is a metric of a nonlinear run"),
            ));
        }
        return Ok(Metric::Run { metric: e.0 });
    }
    let Some(e) = MARGIN_METRICS.iter().find(|e| e.1 == name) else {
        return Err(invalid(&f("metric"), quoted(name), format!("one of {}", names())));
    };
    let at_text = at.unwrap_or("plant-input");
    let siso = "plant-input, alpha-sensor, q-sensor or delta-sensor";
    let point: BreakPoint = at_text
        .parse()
        .map_err(|_| invalid(&f("at"), quoted(at_text), format!("{siso} (or sensors, for the disk margin metrics)")))?;
    let disk = name.starts_with("disk_");
    if point == BreakPoint::Sensors && !disk {
        return Err(invalid(&f("at"), quoted(at_text), format!("{siso}: {name} is a single-loop margin")));
    }
    Ok(Metric::Margin { metric: e.0, at: point })
}

fn bound(text: &str, metric: Metric, field: &str) -> Result<Bound, RequirementsError> {
    let unit = metric.unit();
    let units: Vec<&str> = unit.written().iter().map(|w| w.0).collect();
    let expected = || {
        let u = if units.is_empty() { "no unit".to_string() } else { format!("a unit of {}", units.join(" or ")) };
        format!(
            "'OP NUMBER [UNIT]' with OP one of {}, a finite number and {u} ({} is in {})",
            Op::ACCEPTED,
            metric.name(),
            if unit.name().is_empty() { "no unit" } else { unit.name() }
        )
    };
    let bad = || invalid(field, quoted(text), expected());
    let t = text.trim();
    let (op, rest) = match Op::split(t) {
        Some(("", op, rest)) => (op, rest),
        _ => return Err(bad()),
    };
    let rest = rest.trim();
    let split = rest.find(|c: char| c.is_whitespace() || c.is_alphabetic() || c == '%').unwrap_or(rest.len());
    let (num, u) = rest.split_at(split);
    let value: f64 = num.trim().parse().ok().filter(|v: &f64| v.is_finite()).ok_or_else(bad)?;
    let u = u.split_whitespace().collect::<Vec<_>>().join(" ");
    let (unit_name, scale) =
        if u.is_empty() { (unit.name(), 1.0) } else { *unit.written().iter().find(|w| w.0 == u).ok_or_else(bad)? };
    Ok(Bound { op, value: value + 0.0, unit: unit_name, scale })
}

fn over(s: &str) -> Option<Over> {
    match s {
        "each" => Some(Over::Each),
        "max" => Some(Over::Max),
        "min" => Some(Over::Min),
        "mean" => Some(Over::Mean),
        _ => {
            let p: f64 = s.strip_prefix('p')?.parse().ok()?;
            (p > 0.0 && p <= 100.0).then_some(Over::Percentile(p))
        }
    }
}

fn plant_sets(list: &[String], field: &str) -> Result<Vec<PlantSet>, RequirementsError> {
    let names: Vec<&str> = PlantSet::ALL.iter().map(|p| p.1).collect();
    if list.is_empty() || list.len() > PlantSet::ALL.len() {
        return Err(invalid(
            field,
            format!("{list:?}"),
            format!("1 to {} of {}", PlantSet::ALL.len(), names.join(", ")),
        ));
    }
    let mut out = Vec::new();
    for (k, s) in list.iter().enumerate() {
        let p = PlantSet::ALL.iter().find(|p| p.1 == s).map(|p| p.0).ok_or_else(|| {
            invalid(&format!("{field}[{k}]"), quoted(s), format!("one of {} (each once)", names.join(", ")))
        })?;
        if out.contains(&p) {
            return Err(invalid(&format!("{field}[{k}]"), quoted(s), "each plant set once"));
        }
        out.push(p);
    }
    Ok(out)
}

fn list_len(field: &str, n: usize) -> Result<(), RequirementsError> {
    if n == 0 || n > MAX_LIST {
        return Err(invalid(field, format!("{n} values"), format!("1 to {MAX_LIST} values")));
    }
    Ok(())
}

fn numbers(field: &str, v: &[f64], lo: f64, hi: f64, unit: &str) -> Result<Vec<f64>, RequirementsError> {
    list_len(field, v.len())?;
    for (k, x) in v.iter().enumerate() {
        if !(x.is_finite() && (lo..=hi).contains(x)) {
            return Err(invalid(&format!("{field}[{k}]"), x, format!("a number in [{lo}, {hi}] {unit}")));
        }
        if v[..k].iter().any(|y| (y - x).abs() < 1e-12) {
            return Err(invalid(&format!("{field}[{k}]"), x, "each value once"));
        }
    }
    Ok(v.iter().map(|x| x + 0.0).collect())
}

fn seed(field: &str, v: i64) -> Result<u64, RequirementsError> {
    u64::try_from(v).map_err(|_| invalid(field, v, "a seed in [0, 2^63 - 1]"))
}

fn conditions(raw: &RawConditions, f: &str) -> Result<Conditions, RequirementsError> {
    let d = Conditions::default();
    let plants = match &raw.plants {
        Some(p) => plant_sets(p, &format!("{f}.plants"))?,
        None => d.plants,
    };
    let samples = match raw.samples {
        Some(n) if n >= 1 && n as u64 <= MAX_SAMPLES as u64 => n as usize,
        Some(n) => return Err(invalid(&format!("{f}.samples"), n, format!("1 to {MAX_SAMPLES} Monte Carlo draws"))),
        None => d.samples,
    };
    let search_evaluations = match raw.search_evaluations {
        Some(n) if (1..=100_000).contains(&n) => n as usize,
        Some(n) => {
            return Err(invalid(&format!("{f}.search_evaluations"), n, "1 to 100000 evaluations per worst-case search"))
        }
        None => d.search_evaluations,
    };
    let sample_seed =
        raw.sample_seed.map(|s| seed(&format!("{f}.sample_seed"), s)).transpose()?.unwrap_or(d.sample_seed);
    let alpha =
        raw.alpha.as_deref().map(|a| numbers(&format!("{f}.alpha"), a, -MAX_ALPHA, MAX_ALPHA, "deg")).transpose()?;
    let envelope = match &raw.envelope {
        None => None,
        Some(e) => {
            let (lo, hi) = (rpfc_core::atmosphere::MIN_ALTITUDE, rpfc_core::atmosphere::MAX_ALTITUDE);
            Some(Envelope {
                mach: numbers(&format!("{f}.envelope.mach"), &e.mach, MACH_RANGE[0], MACH_RANGE[1], "")?,
                altitude: numbers(&format!("{f}.envelope.altitude"), &e.altitude, lo, hi, "m")?,
                plants: match &e.plants {
                    Some(p) => plant_sets(p, &format!("{f}.envelope.plants"))?,
                    None => vec![PlantSet::Nominal],
                },
            })
        }
    };
    let vary = raw.vary.clone().unwrap_or_default();
    if vary.len() > 8 {
        return Err(invalid(&format!("{f}.vary"), format!("{} keys", vary.len()), "at most 8 varied keys"));
    }
    let noise_seeds = match &raw.noise_seeds {
        None => None,
        Some(s) => {
            list_len(&format!("{f}.noise_seeds"), s.len())?;
            Some(
                s.iter()
                    .enumerate()
                    .map(|(k, v)| seed(&format!("{f}.noise_seeds[{k}]"), *v))
                    .collect::<Result<_, _>>()?,
            )
        }
    };
    let uses_mc = plants.contains(&PlantSet::MonteCarlo)
        || envelope.as_ref().is_some_and(|e| e.plants.contains(&PlantSet::MonteCarlo));
    if raw.samples.is_some() && !uses_mc {
        return Err(invalid(&format!("{f}.samples"), samples, "no samples without the monte-carlo plant set"));
    }
    let uses_search = plants.contains(&PlantSet::WorstCase)
        || envelope.as_ref().is_some_and(|e| e.plants.contains(&PlantSet::WorstCase));
    if raw.search_evaluations.is_some() && !uses_search {
        return Err(invalid(
            &format!("{f}.search_evaluations"),
            search_evaluations,
            "no search_evaluations without the worst-case plant set",
        ));
    }
    Ok(Conditions { plants, samples, sample_seed, search_evaluations, alpha, envelope, vary, noise_seeds })
}

#[cfg(test)]
mod tests {
    use super::*;

    const BASE: &str = "[[requirement]]\nname = \"a\"\nmetric = \"pm\"\nbound = \">= 45 deg\"\n";

    fn err(text: &str) -> String {
        parse(text).unwrap_err().to_string()
    }

    #[test]
    fn bounds_and_units() {
        let r = parse(BASE).unwrap();
        assert_eq!(r[0].metric, Metric::Margin { metric: super::super::MarginMetric::Pm, at: BreakPoint::PlantInput });
        assert_eq!((r[0].bound.op, r[0].bound.value, r[0].bound.unit), (Op::AtLeast, 45.0, "deg"));
        let r = parse(&BASE.replace(">= 45 deg", ">=45")).unwrap();
        assert_eq!(r[0].bound.unit, "deg");
        let r = parse(&BASE.replace("\"pm\"", "\"dm\"").replace("45 deg", "9.5 ms")).unwrap();
        assert_eq!((r[0].bound.scale, r[0].bound.text()), (1e-3, ">= 9.5 ms".to_string()));
        let r = parse(&BASE.replace("\"pm\"", "\"limit_cycle\"").replace(">= 45 deg", "<= 0")).unwrap();
        assert_eq!(r[0].bound.text(), "<= 0");
        let r = parse(&BASE.replace("\"pm\"", "\"overshoot\"").replace(">= 45 deg", "<= 5 %")).unwrap();
        assert_eq!(r[0].bound.unit, "%");
        // the strict operators and == of `campaign --require`
        for (text, op) in [("> 45 deg", Op::Above), ("<45", Op::Below), ("== 45 deg", Op::Equal)] {
            let r = parse(&BASE.replace(">= 45 deg", text)).unwrap();
            assert_eq!((r[0].bound.op, r[0].bound.value), (op, 45.0), "{text}");
        }
    }

    #[test]
    fn bad_files_name_the_field_value_and_range() {
        assert_eq!(
            err(&BASE.replace("45 deg", "45 dB")),
            "requirement[0].bound = \">= 45 dB\": expected 'OP NUMBER [UNIT]' with OP one of >=, <=, >, < or ==, a finite number and a unit of deg (pm@plant-input is in deg)"
        );
        assert!(err(&BASE.replace(">= 45", "=> 45")).starts_with("requirement[0].bound = \"=> 45 deg\": expected"));
        assert!(err(&BASE.replace(">= 45", "= 45")).starts_with("requirement[0].bound = \"= 45 deg\": expected"));
        assert!(err(&BASE.replace(">= 45", ">= nan")).starts_with("requirement[0].bound"));
        assert!(
            err(&BASE.replace("\"pm\"", "\"pmm\"")).starts_with("requirement[0].metric = \"pmm\": expected one of gm,")
        );
        assert!(
            err(&format!("{BASE}at = \"tail\"\n")).starts_with("requirement[0].at = \"tail\": expected plant-input")
        );
        assert!(err(&format!("{BASE}at = \"sensors\"\n")).contains("single-loop margin"));
        assert!(err(&(BASE.replace("\"pm\"", "\"iae\"").replace("45 deg", "1 deg s") + "at = \"q-sensor\"\n"))
            .contains("a metric of a nonlinear run"));
        assert!(err(&format!("{BASE}over = \"p0\"\n")).starts_with("requirement[0].over = \"p0\": expected each"));
        assert!(err(&format!("{BASE}conditions = {{ alpha = [0.0, 91.0] }}\n"))
            .starts_with("requirement[0].conditions.alpha[1] = 91: expected a number in [-90, 90] deg"));
        assert!(err(&format!("{BASE}conditions = {{ plants = [\"corner\"] }}\n")).starts_with(
            "requirement[0].conditions.plants[0] = \"corner\": expected one of scenario, nominal, corners"
        ));
        assert!(err(&format!("[conditions]\nsamples = 10\n{BASE}"))
            .starts_with("conditions.samples = 10: expected no samples"));
        assert!(err(&format!("[conditions]\nplants = [\"monte-carlo\"]\nsamples = 0\n{BASE}"))
            .starts_with("conditions.samples = 0: expected 1 to 100000"));
        assert!(err(&format!("{BASE}conditions = {{ envelope = {{ mach = [3.0], altitude = [1e6] }} }}\n"))
            .starts_with("requirement[0].conditions.envelope.altitude[0] = 1000000: expected a number in"));
        assert!(err(&format!("{BASE}{BASE}")).starts_with("requirement[1].name = \"a\": expected a name no other"));
        assert!(err(&format!("{BASE}colour = 1\n")).starts_with("line 5: unknown field `colour`"));
        assert!(err("").starts_with("requirement = none: expected at least one"));
        for e in [err(&format!("{BASE}colour = 1\n")), err(&BASE.replace("45 deg", "45 dB"))] {
            assert!(!e.contains('\n'), "{e}");
        }
    }

    #[test]
    fn defaults_and_overrides() {
        let text = format!(
            "[conditions]\nplants = [\"corners\", \"monte-carlo\"]\nsamples = 5\nalpha = [0.0, 5.0]\n{BASE}conditions = {{ alpha = [10.0] }}\n"
        );
        let r = parse(&text).unwrap();
        let c = &r[0].conditions;
        assert_eq!(
            (c.plants.clone(), c.samples, c.alpha.clone()),
            (vec![PlantSet::Corners, PlantSet::MonteCarlo], 5, Some(vec![10.0]))
        );
        let r = parse(BASE).unwrap();
        assert_eq!(r[0].conditions, Conditions::default());
    }
}
