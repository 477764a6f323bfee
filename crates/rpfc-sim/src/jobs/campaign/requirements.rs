//! Acceptance checks on a campaign's summary: `<controller>.<statistic> <op> <number>`,
//! e.g. `pfc-ndo.divergence_rate <= 0` or `sdre.iae_p95 < 30`; `rpfc campaign --require`
//! exits 1 when one fails.
//!
//! A shorthand of the one requirement type: the comparison is read by the requirements'
//! one parser ([`Op::split`]) into a [`Bound`] and checked by its one checker
//! ([`Bound::check`]), as `rpfc verify` checks every cell; a statistic that is not
//! available (the controller was not run, every run diverged) fails.

use super::stats::{ControllerSummary, Spread, Summary};
use crate::controllers::ControllerKind;
use crate::requirements::{Bound, Op, Value};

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
    /// The bound (`<=`, `<`, `>=`, `>` or `==` and the threshold; no unit).
    pub bound: Bound,
}

impl std::str::FromStr for Requirement {
    type Err = String;
    fn from_str(text: &str) -> Result<Self, String> {
        // the message users have seen since the flag existed (the same five operators)
        let usage = "expected '<controller>.<statistic> <op> <number>' with <op> one of <=, <, >=, >, ==";
        let (lhs, op, rhs) = Op::split(text).ok_or_else(|| format!("requirement '{text}': {usage}"))?;
        let (lhs, rhs) = (lhs.trim(), rhs.trim());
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
            iae: Spread::of(&mut []),
            abs_offset: Spread::of(&mut []),
            trim_infeasible: 0,
            diverged_trim_infeasible: 0,
            abs_offset_trim_feasible: Spread::of(&mut []),
            max_abs_u: Spread::of(&mut []),
            u_total_variation: Spread::of(&mut []),
            worst: None,
            worst_by: Default::default(),
            limit_cycles: 0,
            first_limit_cycle: None,
        };
        if statistic_value(&dummy, &statistic).is_none() {
            return Err(format!("requirement '{text}': unknown statistic '{statistic}' (valid: {STATISTICS})"));
        }
        let bound = Bound { op, value: value + 0.0, unit: "", scale: 1.0 };
        Ok(Self { text: text.trim().to_string(), controller, statistic, bound })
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

/// Every requirement is on a controller of the campaign (`kinds`): a requirement on a
/// controller that is not run is a typo, not a failed design, refused before any run.
///
/// # Errors
/// The first requirement on another controller (field `require`).
pub fn check_controllers(reqs: &[Requirement], kinds: &[ControllerKind]) -> Result<(), crate::text::BadValue> {
    match reqs.iter().find(|r| !kinds.contains(&r.controller)) {
        None => Ok(()),
        Some(r) => Err(crate::text::BadValue::new(
            "require",
            format!("'{}'", crate::text::quoted(&r.text)),
            format!(
                "a requirement on a controller of this campaign ({}; {} is not run)",
                kinds.iter().map(|k| k.name()).collect::<Vec<_>>().join(", "),
                r.controller.name()
            ),
        )),
    }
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
            let pass = r.bound.check(&value.map_or(Value::Unavailable("not available".into()), Value::Number)).pass;
            RequirementResult { requirement: r.clone(), value, pass }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn requirement_grammar() {
        let r: Requirement = "pfc-ndo.divergence_rate <= 0".parse().unwrap();
        assert_eq!(
            (r.controller, r.statistic.as_str(), r.bound.op, r.bound.value),
            (ControllerKind::PfcNdo, "divergence_rate", Op::AtMost, 0.0)
        );
        let r: Requirement = " sdre.iae_p95<30.5".parse().unwrap();
        assert_eq!((r.bound.op, r.bound.value), (Op::Below, 30.5));
        assert!("pfc.iae_p42 < 1".parse::<Requirement>().unwrap_err().contains("unknown statistic"));
        assert!("lqr.iae_max < 1".parse::<Requirement>().unwrap_err().contains("unknown controller"));
        assert!("pfc.iae_max ~ 1".parse::<Requirement>().is_err());
        assert!("pfc.iae_max < nan".parse::<Requirement>().is_err());
    }
}
