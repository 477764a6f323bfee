//! Margins over many cases: controllers x commands x plants (the scenario's own truth
//! plant, or the 2^8 = 256 corners of its uncertainty box and the centre), on the batch
//! engine: the parallel driver of the pure analysis of [`crate::analysis`], for `rpfc
//! margins`, the envelope's margins and verification.
//!
//! The box is the campaign's: the scenario's uncertainties and disturbances are the
//! bounds `b = |[Δf1, Δb1, Δf2, Δb2, Δτ, Δd1, Δd2, Δd3]|`; corner `i` (0..=255) has
//! parameter `j` at `-b_j` when bit `j` of `i` is set, else `+b_j` (signs `+-+...`, in
//! that parameter order); corner 256 is the centre (all zero: the nominal plant).
//!
//! [`run`] takes a plain list of [`Case`]s and returns one [`Margins`] per case, in the
//! list's order, on the one batch engine of rpfc ([`crate::batch::for_each_ordered`]:
//! parallel within chunks, results in index order, the same engine as campaigns):
//! nothing is random, and each case depends on its own inputs only, so the result does
//! not depend on the number of threads.

use std::sync::atomic::AtomicUsize;

use crate::analysis::breaks::BreakPoint;
use crate::analysis::{analyze_with, AnalysisError, Margins, Options};
use crate::controllers::ControllerKind;
use crate::plant::{Disturbance, Plant, Uncertainty};
use crate::scenario::Scenario;

/// Which truth plant a case flies.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Corner {
    /// The scenario's own plant.
    Scenario,
    /// Corner `0..=255` of the uncertainty box, or 256 for its centre.
    Box(u16),
}

/// The number of box cases: 256 corners and the centre.
pub const BOX_CASES: u16 = 257;

impl Corner {
    /// The label in `margins.csv`: `scenario`, `centre`, or the signs (`+-+-++--`).
    pub fn signs(&self) -> String {
        match *self {
            Self::Scenario => "scenario".into(),
            Self::Box(i) if i >= 256 => "centre".into(),
            Self::Box(i) => (0..8).map(|j| if (i >> j) & 1 == 1 { '-' } else { '+' }).collect(),
        }
    }

    /// The truth plant of this case.
    pub fn plant(&self, scenario: &Scenario) -> Plant {
        let i = match *self {
            Self::Scenario => return scenario.plant(),
            Self::Box(i) => i,
        };
        let u = &scenario.uncertainty;
        let d = &scenario.disturbance;
        let b = [u.f1, u.b1, u.f2, u.b2, u.tau, d.d1, d.d2, d.d3].map(f64::abs);
        let mut p = [0.0; 8];
        if i < 256 {
            for j in 0..8 {
                p[j] = if (i >> j) & 1 == 1 { -b[j] } else { b[j] };
            }
        }
        Plant::new(
            scenario.nominal_airframe(),
            Uncertainty { f1: p[0], b1: p[1], f2: p[2], b2: p[3], tau: p[4] },
            Disturbance { d1: p[5], d2: p[6], d3: p[7] },
            scenario.servo,
        )
    }
}

/// One case of a sweep.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Case {
    /// The controller.
    pub controller: ControllerKind,
    /// The command (deg).
    pub alpha: f64,
    /// The plant.
    pub corner: Corner,
    /// Where the loop is broken.
    pub at: BreakPoint,
}

/// The cases of a sweep, controller-major, then command, then corner.
pub fn cases(controllers: &[ControllerKind], alphas: &[f64], corners: bool) -> Vec<Case> {
    cases_at(controllers, alphas, corners, BreakPoint::PlantInput)
}

/// [`cases`] with the loop broken at `at`.
pub fn cases_at(controllers: &[ControllerKind], alphas: &[f64], corners: bool, at: BreakPoint) -> Vec<Case> {
    let plants: Vec<Corner> = if corners { (0..BOX_CASES).map(Corner::Box).collect() } else { vec![Corner::Scenario] };
    let mut out = Vec::with_capacity(controllers.len() * alphas.len() * plants.len());
    for &controller in controllers {
        for &alpha in alphas {
            for &corner in &plants {
                out.push(Case { controller, alpha, corner, at });
            }
        }
    }
    out
}

/// The margins of one case.
pub fn run_case(scenario: &Scenario, case: &Case) -> Result<Margins, AnalysisError> {
    let plant = case.corner.plant(scenario);
    let options = Options { at: case.at, extras: false };
    analyze_with(scenario, &plant, &case.corner.signs(), case.controller, case.alpha, &options).map(|a| a.margins)
}

/// The margins of every case, in order, on `threads` threads (`None`: rayon's default,
/// all cores); `progress` is incremented after each case.
pub fn run(
    scenario: &Scenario,
    cases: &[Case],
    threads: Option<usize>,
    progress: &AtomicUsize,
) -> Result<Vec<Margins>, AnalysisError> {
    let exec = crate::batch::Exec::threads(threads.map(|n| n.max(1)));
    let mut out = Vec::with_capacity(cases.len());
    crate::batch::for_each_ordered(
        &exec,
        [0, cases.len()],
        progress,
        |i| Ok(run_case(scenario, &cases[i])),
        |_, r| {
            out.push(r);
            Ok(())
        },
    )
    .map_err(|e| AnalysisError::Batch(e.to_string()))?;
    out.into_iter().collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn corners_and_labels() {
        assert_eq!(Corner::Box(0).signs(), "++++++++");
        assert_eq!(Corner::Box(5).signs(), "-+-+++++");
        assert_eq!(Corner::Box(256).signs(), "centre");
        let sc = Scenario::load("fig2").unwrap();
        // corner 0 of fig2's box is fig2's own plant, corner 255 is fig3's
        assert_eq!(Corner::Box(0).plant(&sc), sc.plant());
        assert_eq!(Corner::Box(255).plant(&sc), Scenario::load("fig3").unwrap().plant());
        assert_eq!(Corner::Box(256).plant(&sc), Scenario::load("nominal").unwrap().plant());
        assert_eq!(cases(&ControllerKind::ALL, &[0.0, 5.0], true).len(), 4 * 2 * 257);
    }

    /// The same cases on 1 and 2 threads give identical margins.
    #[test]
    fn independent_of_threads() {
        let sc = Scenario::load("fig2").unwrap();
        let cs: Vec<Case> = cases(&[ControllerKind::Pfc, ControllerKind::IolEso], &[-5.0, 5.0], false)
            .into_iter()
            .chain([0u16, 77, 256].map(|i| Case {
                controller: ControllerKind::PfcNdo,
                alpha: 2.0,
                corner: Corner::Box(i),
                at: BreakPoint::PlantInput,
            }))
            .collect();
        let one = run(&sc, &cs, Some(1), &AtomicUsize::new(0)).unwrap();
        let two = run(&sc, &cs, Some(2), &AtomicUsize::new(0)).unwrap();
        assert_eq!(one, two);
        assert_eq!(one.len(), cs.len());
        assert_eq!(one[4].signs, "++++++++");
        assert_eq!(one[0].controller, "pfc");
    }
}
