//! One condition of a verification or a worst-case search as a scenario ([`Case`]), and
//! one evaluation of it ([`value_at`]): the linear analysis at a break point, or a
//! nonlinear run. A job: it may import every layer below the jobs and the campaign job
//! (its corners, Monte Carlo sampling and `--vary` keys); [`super::verify`] and
//! [`super::worst_case`] import it.
//!
//! The scenario of a case ([`Case::scenario`]) is the base scenario with the variant's
//! keys, the plant's uncertainties and disturbances, the flight condition (the controllers
//! scheduled there), the noise seed and, for a command level `alpha`, the reference
//! `step 0 -> alpha at t = 0.5 s` ([`STEP_TIME`]; its one offset window is the run's last
//! 0.5 s). Its file reproduces the case: `rpfc margins -s case.toml -c C --alpha A --loop
//! AT` gives its margins, `rpfc run -s case.toml -c C` its run metrics.

use crate::analysis::breaks::BreakPoint;
use crate::analysis::{self, Margins};
use crate::controllers::ControllerKind;
use crate::jobs::campaign::sampling::{self, Distribution, Mode};
use crate::jobs::campaign::vary::{self, Vary};
use crate::metrics::Metrics;
use crate::plant::{Disturbance, Uncertainty};
use crate::reference::ReferenceSignal;
use crate::requirements::{Metric, Value};
use crate::run::Run;
use crate::scenario::Scenario;

/// The plant of a case.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Plant {
    /// The scenario's own.
    Scenario,
    /// Every uncertainty and disturbance 0.
    Nominal,
    /// A corner of the box (0..=255, bit `j` set: parameter `j` at `-|b|`) or its centre (256).
    Corner(u16),
    /// A point of the box: `[Δf1, Δb1, Δf2, Δb2, Δτ, Δd1, Δd2, Δd3]`.
    Point([f64; 8]),
    /// The worst point a search found (as [`Plant::Point`]).
    Worst([f64; 8]),
    /// Monte Carlo draw `i` (uniform, the campaigns' stream `2 i` of the seed).
    Sample {
        /// The draw.
        i: usize,
        /// Of how many.
        of: usize,
        /// The seed.
        seed: u64,
    },
}

/// When a command level's step is taken (s): the run holds 0 deg before it.
pub const STEP_TIME: f64 = 0.5;

/// The shortest scenario a command level can be flown in (s): the step, and the offset
/// window of the last 0.5 s after it.
pub const MIN_LEVEL_DURATION: f64 = 1.0;

/// One condition: a scenario to analyse or fly.
#[derive(Debug, Clone, PartialEq)]
pub struct Case {
    /// The command level (deg; `None`: the scenario's own reference, runs only).
    pub alpha: Option<f64>,
    /// The flight condition (Mach, altitude m), for an envelope point.
    pub flight: Option<[f64; 2]>,
    /// The plant.
    pub plant: Plant,
    /// The hardware variant: the keys and their values.
    pub variant: Vec<(Vary, f64)>,
    /// The noise seed (`None`: the scenario's).
    pub seed: Option<u64>,
}

impl Case {
    /// Its label in the matrix: `alpha=5 plant=+-+-++--`, `alpha=0 mach=3 altitude=10000
    /// plant=nominal loop.input_delay=0.01 seed=2`.
    pub fn label(&self) -> String {
        use crate::requirements::fmt_number as n;
        let mut parts = vec![];
        if let Some(a) = self.alpha {
            parts.push(format!("alpha={}", n(a)));
        }
        if let Some([m, h]) = self.flight {
            parts.push(format!("mach={} altitude={}", n(m), n(h)));
        }
        parts.push(match self.plant {
            Plant::Scenario => "plant=scenario".into(),
            Plant::Nominal => "plant=nominal".into(),
            Plant::Corner(256) => "plant=centre".into(),
            Plant::Corner(i) => {
                format!("plant={}", (0..8).map(|j| if (i >> j) & 1 == 1 { '-' } else { '+' }).collect::<String>())
            }
            Plant::Sample { i, .. } => format!("plant=mc{i}"),
            Plant::Point(p) | Plant::Worst(p) => {
                let v: Vec<String> = p.iter().map(|x| n(*x)).collect();
                let what = if matches!(self.plant, Plant::Worst(_)) { "worst-case" } else { "" };
                format!("plant={what}[{}]", v.join(" "))
            }
        });
        for (v, x) in &self.variant {
            parts.push(format!("{}={}", v.key, n(*x)));
        }
        if let Some(s) = self.seed {
            parts.push(format!("seed={s}"));
        }
        parts.join(" ")
    }

    /// The scenario of this case (see the module docs).
    pub fn scenario(&self, base: &Scenario) -> Result<Scenario, String> {
        let keys: Vec<Vary> = self.variant.iter().map(|v| v.0.clone()).collect();
        let values: Vec<f64> = self.variant.iter().map(|v| v.1).collect();
        let mut file = vary::apply(&base.file, &keys, &values)?;
        let p = match self.plant {
            Plant::Scenario => None,
            Plant::Nominal => Some([0.0; 8]),
            Plant::Point(p) | Plant::Worst(p) => Some(p),
            Plant::Corner(i) => Some(sampling::sample(0, Mode::Corners, &sampling::bounds(base), i as usize).0),
            Plant::Sample { i, of, seed } => Some(
                sampling::sample(
                    seed,
                    Mode::MonteCarlo { samples: of, distribution: Distribution::Uniform },
                    &sampling::bounds(base),
                    i,
                )
                .0,
            ),
        };
        if let Some(p) = p {
            file.uncertainty = Uncertainty { f1: p[0], b1: p[1], f2: p[2], b2: p[3], tau: p[4] };
            file.disturbance = file.disturbance.with_constants(Disturbance { d1: p[5], d2: p[6], d3: p[7] });
        }
        if let Some(a) = self.alpha {
            file.reference.signal = ReferenceSignal::Step { initial: 0.0, final_value: a, time: STEP_TIME };
            file.metrics.offset_windows = Some(vec![[base.duration - 0.5, base.duration]]);
            file.metrics.recovery_from = None;
            file.metrics.recovery_until = None;
            file.metrics.recovery_band = None;
        }
        if let Some(s) = self.seed {
            file.seed = s;
        }
        let name = format!("{}-case", base.name);
        file.name = Some(name.clone());
        file.description = format!("{}: {}", base.name, self.label());
        let sc = Scenario::validate(file, "verify case", &name).map_err(|e| e.to_string())?;
        match self.flight {
            Some([m, h]) => sc.with_flight_condition(m, h).map_err(|e| e.to_string()),
            None => Ok(sc),
        }
    }
}

/// What is computed for a case.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Evaluation {
    /// The linear analysis with the loop broken at a break point.
    Margins(BreakKey),
    /// A nonlinear run.
    Run,
}

/// A break point as an ordered key.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub struct BreakKey(pub u8);

impl BreakKey {
    /// The key of `at`.
    pub fn of(at: BreakPoint) -> Self {
        Self(BreakPoint::ALL.iter().position(|b| *b == at).unwrap_or(0) as u8)
    }
    /// Its break point.
    pub fn point(self) -> BreakPoint {
        BreakPoint::ALL[self.0 as usize]
    }
}

/// What an evaluation produced.
#[derive(Debug, Clone)]
pub enum Outcome {
    /// The margins.
    Margins(Box<Margins>),
    /// The run's metrics.
    Run(Box<Metrics>),
    /// Why it could not be made.
    Failed(String),
}

/// Evaluate `case` for `kind`: its margins at a break point, or its run.
pub fn evaluate(base: &Scenario, kind: ControllerKind, case: &Case, what: Evaluation) -> Outcome {
    let sc = match case.scenario(base) {
        Ok(sc) => sc,
        Err(e) => return Outcome::Failed(format!("the case's scenario is invalid: {e}")),
    };
    match what {
        Evaluation::Margins(at) => {
            let alpha = case.alpha.unwrap_or(0.0);
            let options = analysis::Options { at: at.point(), extras: false };
            match analysis::analyze_with(&sc, &sc.plant(), "scenario", kind, alpha, &options) {
                Ok(a) => Outcome::Margins(Box::new(a.margins)),
                Err(e) => Outcome::Failed(format!("the linear analysis refused the loop: {e}")),
            }
        }
        Evaluation::Run => match Run::new(&sc, kind, sc.seed) {
            Ok(run) => Outcome::Run(Box::new(run.fly(&mut ()).metrics)),
            Err(e) => Outcome::Failed(format!("the controller cannot be built: {e}")),
        },
    }
}

/// The value of `metric` for `kind` at `case` (one evaluation).
pub fn value_at(base: &Scenario, kind: ControllerKind, metric: &Metric, case: &Case) -> Value {
    value_of(metric, &evaluate(base, kind, case, evaluation_of(metric)))
}

/// The value of `metric` in an evaluation's outcome.
pub fn value_of(metric: &Metric, out: &Outcome) -> Value {
    match (metric, out) {
        (Metric::Margin { metric, .. }, Outcome::Margins(m)) => metric.value(m),
        (Metric::Run { metric }, Outcome::Run(m)) => metric.value(m),
        (_, Outcome::Failed(why)) => Value::Unavailable(why.clone()),
        _ => Value::Unavailable("internal: mismatched evaluation".into()),
    }
}

/// What `m` needs computed.
pub fn evaluation_of(m: &Metric) -> Evaluation {
    match m {
        Metric::Margin { at, .. } => Evaluation::Margins(BreakKey::of(*at)),
        Metric::Run { .. } => Evaluation::Run,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// With `[disturbance] scale = "dynamic-pressure"` a case's box is scaled once, at the
    /// case's flight condition: a corner of a scenario at Mach 2 / 20 km holds that
    /// scenario's (scaled) bounds, the same plant `rpfc margins --corners` builds, and an
    /// envelope point's corner the bounds scaled at that point.
    #[test]
    fn a_scaled_box_is_scaled_once() {
        let text = "[disturbance]\nd1 = 0.0686\nd2 = 232.0\nd3 = 1.0\nscale = \"dynamic-pressure\"\n\
            [uncertainty]\nf1 = 0.3\n";
        let at = |m: f64, h: f64| {
            Scenario::from_toml(&format!("{text}[flight]\nmach = {m:?}\naltitude = {h:?}\n"), "t", "t").unwrap()
        };
        let low_q = at(2.0, 20_000.0);
        assert!(low_q.disturbance.d2 < 0.06 * 232.0, "{:?}", low_q.disturbance);
        let case = Case { alpha: Some(5.0), flight: None, plant: Plant::Corner(0), variant: vec![], seed: None };
        let sc = case.scenario(&low_q).unwrap();
        assert_eq!(sc.disturbance, low_q.disturbance);
        let sweep = crate::jobs::sweep::Corner::Box(0).plant(&low_q);
        assert_eq!(*sweep.disturbance(), low_q.disturbance);
        // from Table 1's condition to Mach 4 / 0 m
        let table1 = Scenario::from_toml(text, "t", "t").unwrap();
        let case = Case { flight: Some([4.0, 0.0]), ..case };
        assert_eq!(case.scenario(&table1).unwrap().disturbance, at(4.0, 0.0).disturbance);
    }
}
