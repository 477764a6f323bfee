//! `rpfc margins --require-gm / --require-pm / --require-dm` (and Python's
//! `require_gm`...): shorthands of the one requirement type
//! ([`crate::requirements::Requirement`]), checked by its one checker
//! ([`crate::requirements::Bound::check`]) on each case, as `rpfc verify` checks a
//! requirements file's `gm_lower >= G dB`, `gm_upper >= G dB`, `pm >= P deg` and
//! `dm >= D s` over the same cases.

use crate::analysis::breaks::BreakPoint;
use crate::analysis::Margins;
use crate::requirements::{MarginMetric, Metric, Op, Requirement};
use crate::text::BadValue;

/// Acceptance thresholds (`--require-gm`, `--require-pm`, `--require-dm`).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Requirements {
    /// Both gain margins at least this far from 0 dB (dB).
    pub gm_db: Option<f64>,
    /// Phase margin at least this (deg).
    pub pm_deg: Option<f64>,
    /// Delay margin at least this (s).
    pub dm_s: Option<f64>,
}

impl Requirements {
    /// Validated thresholds; the error is one line naming the option, the value and the
    /// accepted range.
    pub fn new(gm_db: Option<f64>, pm_deg: Option<f64>, dm_s: Option<f64>) -> Result<Self, BadValue> {
        for (name, v, max, unit) in
            [("require_gm", gm_db, 100.0, "dB"), ("require_pm", pm_deg, 180.0, "deg"), ("require_dm", dm_s, 10.0, "s")]
        {
            if let Some(v) = v {
                if v.is_infinite() {
                    // `1e400` parses as infinity: say so rather than print `inf`
                    return Err(BadValue::new(
                        name,
                        format!(
                            "a number beyond the range of a double (it reads as {}infinity)",
                            if v < 0.0 { "minus " } else { "" }
                        ),
                        format!("a number in (0, {max}] {unit}"),
                    ));
                }
                if !(v > 0.0 && v <= max) {
                    return Err(BadValue::new(name, v, format!("a number in (0, {max}] {unit}")));
                }
            }
        }
        Ok(Self { gm_db, pm_deg, dm_s })
    }

    /// `true` when no threshold is set.
    pub fn is_empty(&self) -> bool {
        self.gm_db.is_none() && self.pm_deg.is_none() && self.dm_s.is_none()
    }

    /// The thresholds as requirements with the loop broken at `at`, in this order:
    /// `require-gm-lower` (`gm_lower >= G dB`) and `require-gm-upper` (`gm_upper >= G dB`)
    /// for `--require-gm G`, `require-pm` (`pm >= P deg`), `require-dm` (`dm >= D s`).
    ///
    /// ```
    /// use rpfc_sim::jobs::margins::Requirements;
    /// let r = Requirements::new(Some(6.0), None, Some(0.01)).unwrap();
    /// let text: Vec<String> =
    ///     r.requirements(Default::default()).iter().map(|r| format!("{} {}", r.metric.name(), r.bound.text())).collect();
    /// assert_eq!(text, ["gm_lower@plant-input >= 6 dB", "gm_upper@plant-input >= 6 dB", "dm@plant-input >= 0.01 s"]);
    /// ```
    pub fn requirements(&self, at: BreakPoint) -> Vec<Requirement> {
        let margin = |metric| Metric::Margin { metric, at };
        let mut out = vec![];
        if let Some(g) = self.gm_db {
            out.push(Requirement::shorthand("require-gm-lower", margin(MarginMetric::GmLower), Op::AtLeast, g));
            out.push(Requirement::shorthand("require-gm-upper", margin(MarginMetric::GmUpper), Op::AtLeast, g));
        }
        if let Some(p) = self.pm_deg {
            out.push(Requirement::shorthand("require-pm", margin(MarginMetric::Pm), Op::AtLeast, p));
        }
        if let Some(d) = self.dm_s {
            out.push(Requirement::shorthand("require-dm", margin(MarginMetric::Dm), Op::AtLeast, d));
        }
        out
    }

    /// Why `m` fails the requirements (empty: it passes), each requirement checked by
    /// [`Requirement::check_margins`]. A case without an operating point or with an
    /// unstable linear loop fails every requirement (its margins cannot be evaluated);
    /// an absent margin (no crossing of that kind) is unbounded and passes.
    pub fn failures(&self, m: &Margins) -> Vec<String> {
        let at = m.loop_at.parse().unwrap_or_default();
        let mut out = vec![];
        for r in self.requirements(at) {
            let Some(cell) = r.check_margins(m).filter(|c| !c.pass) else { continue };
            if cell.value.is_none() {
                // unavailable: no operating point, or an unstable linearized loop
                let why = if m.trim_feasible { "the linearized closed loop is unstable" } else { "no operating point" };
                return vec![why.into()];
            }
            let (gm, req) = (&m.gain_margin, r.bound.value);
            let f = |v: Option<f64>| v.unwrap_or_default();
            out.push(match r.name.as_str() {
                "require-gm-lower" => format!("lower gain margin {:.2} dB > -{req} dB", f(gm.lower_db)),
                "require-gm-upper" => format!("upper gain margin {:.2} dB < {req} dB", f(gm.upper_db)),
                "require-pm" => format!("phase margin {:.2} deg < {req} deg", f(m.phase_margin.deg)),
                _ => format!("delay margin {:.2} ms < {} ms", f(m.delay_margin.s) * 1e3, req * 1e3),
            });
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn thresholds_are_validated() {
        assert!(Requirements::new(Some(6.0), Some(45.0), Some(0.01)).is_ok());
        assert_eq!(
            Requirements::new(Some(-1.0), None, None).unwrap_err().to_string(),
            "require_gm = -1: expected a number in (0, 100] dB"
        );
        let e = Requirements::new(Some("1e400".parse().unwrap()), None, None).unwrap_err().to_string();
        assert!(e.starts_with("require_gm = a number beyond the range of a double") && !e.contains("inf "), "{e}");
        let e = Requirements::new(None, Some(f64::NAN), None).unwrap_err();
        assert!(e.to_string().starts_with("require_pm = NaN"));
        // the CLI names its flag
        let mut e = e;
        e.rename_field(&|f| Some(format!("--{}", f.replace('_', "-"))));
        assert!(e.to_string().starts_with("--require-pm = NaN"), "{e}");
    }

    #[test]
    fn the_shorthand_and_the_requirement_type_agree() {
        let sc = crate::scenario::Scenario::load("fig2").unwrap();
        let kind = crate::controllers::ControllerKind::PfcNdo;
        let a = crate::analysis::analyze_loop(&sc, kind, 5.0, &Default::default()).unwrap();
        let m = &a.margins;
        let (lo, pm, dm) = (-m.gain_margin.lower_db.unwrap(), m.phase_margin.deg.unwrap(), m.delay_margin.s.unwrap());
        // just inside every margin: passes; just outside each one: fails with its message
        let inside =
            Requirements::new(Some(lo.min(m.gain_margin.upper_db.unwrap()) * 0.99), Some(pm * 0.99), Some(dm * 0.99));
        assert!(inside.unwrap().failures(m).is_empty());
        let f = Requirements::new(None, Some(pm * 1.01), Some(dm * 1.01)).unwrap().failures(m);
        assert_eq!(f.len(), 2, "{f:?}");
        assert!(f[0].starts_with("phase margin ") && f[1].starts_with("delay margin "), "{f:?}");
        // the same verdicts from a requirements file's text
        let text = format!(
            "[[requirement]]\nname = \"pm\"\nmetric = \"pm\"\nbound = \">= {} deg\"\n[[requirement]]\nname = \"dm\"\nmetric = \"dm\"\nbound = \">= {} s\"\n",
            pm * 1.01,
            dm * 0.99
        );
        let file: Vec<bool> =
            crate::requirements::file::parse(&text).unwrap().iter().map(|r| r.check_margins(m).unwrap().pass).collect();
        let short = Requirements::new(None, Some(pm * 1.01), Some(dm * 0.99)).unwrap();
        let cells: Vec<bool> =
            short.requirements(Default::default()).iter().map(|r| r.check_margins(m).unwrap().pass).collect();
        assert_eq!((file, cells), (vec![false, true], vec![false, true]));
    }
}
