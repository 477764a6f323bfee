//! Linear analysis and stability margins: the first question of every design review.
//! Computation only: it may import the bottom helpers, the world, the scenario, the
//! controllers, the closed loop (to settle a trim and to verify on the nonlinear loop)
//! and the batch engine (to run a sweep in parallel); never a figure or a job. (Stage 2
//! of the layout moves the rendering and figure assembly of [`files`] out of it.)
//!
//! For a scenario, a controller and a constant command `alpha` (deg):
//! 1. [`trim`]: the **operating point**, the steady state of the noise-free closed loop
//!    under the command, with the scenario's truth plant (settled by simulation; no
//!    margins when it does not settle or a limit is active: `trim_feasible = false`).
//! 2. [`linearize`]: the **loop** broken at the plant input (the command from the
//!    controller to the servo), in discrete time at the control period: the truth plant
//!    over one period and the controller's real `update`, every internal state included,
//!    linearized by central differences. Negative feedback: the closed loop is
//!    `feedback(L, 1)`, its characteristic `1 + L(z)`.
//! 3. [`statespace`]: the exact frequency response of `L(z) = C (zI - A)^-1 B + D` and
//!    the poles.
//! 4. [`margins`]: every gain and phase crossing, gain margins (nearest below and above
//!    1), phase margin (smallest), delay margin (min PM / ω), balanced disk margin.
//!
//! [`sweep`] runs many `(controller, alpha, corner)` cases in parallel, [`verify`]
//! checks the margins on the nonlinear loop, [`empirical`] measures the loop's
//! frequency response on the nonlinear loop, and [`files`] writes the outputs.
//!
//! ```
//! use rpfc_sim::analysis;
//! use rpfc_sim::{controllers::ControllerKind, scenario::Scenario};
//! let sc = Scenario::load("nominal").unwrap();
//! let m = analysis::margins_at(&sc, ControllerKind::Sdre, 0.0).unwrap();
//! assert!(m.trim_feasible && m.stable == Some(true));
//! assert_eq!(m.open_loop_unstable_poles, Some(1)); // the statically unstable airframe
//! assert!(m.phase_margin.deg.unwrap() > 30.0);
//! ```

pub mod condition;
pub mod empirical;
pub mod files;
pub mod linearize;
pub mod margins;
pub mod statespace;
pub mod sweep;
pub mod trim;
pub mod verify;

use serde::Serialize;

use crate::controllers::ControllerKind;
use crate::plant::Plant;
use crate::scenario::Scenario;
use linearize::LinearLoop;
use margins::{GainCrossing, LoopMargins, PhaseCrossing};
use statespace::{Response, C64};
use trim::{OperatingPoint, TrimFailure, TrimSettings};

/// Poles farther than this outside the unit circle count as unstable (the central
/// differences place an integrator within about 1e-9 of `z = 1`).
pub const UNSTABLE_TOLERANCE: f64 = 1e-6;

/// Why an analysis could not be made (a trim that fails is a result, not an error).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum AnalysisError {
    /// A controller parameter is invalid.
    #[error("{0}")]
    Param(#[from] rpfc_core::control::ParamError),
    /// The loop could not be linearized.
    #[error("linearization: {0}")]
    Linearize(#[from] linearize::LinearizeError),
    /// The eigenvalue iteration did not converge.
    #[error("the eigenvalues of the linearized loop did not converge")]
    Eigenvalues,
    /// The batch engine could not run the sweep (e.g. its thread pool).
    #[error("{0}")]
    Batch(String),
    /// The scenario has hardware the linear model does not have ([`unmodelled`]).
    #[error("the linear analysis models the paper's loop (ideal sensors, the first-order servo, no transport delay, constant disturbances, still air, a fixed flight condition); this scenario has {0}: remove these for the margins, or fly the scenario with rpfc run")]
    Unmodelled(String),
}

/// The scenario keys that the linearization does not model (`[sensor.*]` tables, a
/// second-order servo, `[loop]`, time-varying disturbances, a gust, a `[flight]` profile),
/// or `None`: margins of such a scenario would silently be the ideal loop's.
pub fn unmodelled(scenario: &Scenario) -> Option<String> {
    let mut found = Vec::new();
    let s = &scenario.sensor;
    for (name, ch) in [("alpha", &s.alpha), ("q", &s.q), ("delta", &s.delta)] {
        if ch.as_ref().is_some_and(|c| !c.is_ideal()) {
            found.push(format!("[sensor.{name}]"));
        }
    }
    if !scenario.servo.model.is_first_order() {
        found.push("[servo] model = \"second-order\"".into());
    }
    if !scenario.loop_settings.is_default() {
        found.push("[loop] input_gain / input_delay".into());
    }
    for (i, d) in scenario.disturbance_signals.iter().enumerate() {
        if d.is_some() {
            found.push(format!("a time-varying [disturbance] d{}", i + 1));
        }
    }
    if scenario.gust.is_some() {
        found.push("[gust]".into());
    }
    if scenario.flight.as_ref().is_some_and(|f| f.is_profile()) {
        found.push("a [flight] profile".into());
    }
    (!found.is_empty()).then(|| found.join(", "))
}

/// The operating point as reported.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TrimReport {
    /// The loop settled.
    pub settled: bool,
    /// Why there are no margins (absent when feasible).
    pub failure: Option<String>,
    /// The plant state `[alpha (deg), q (deg/s), delta (deg)]` at the end of the search.
    pub x: [Option<f64>; 3],
    /// The command (deg).
    pub u: Option<f64>,
    /// The simulated time (s).
    pub time_s: f64,
}

/// `{lower_db, lower_frequency_rad_s, upper_db, upper_frequency_rad_s}`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct GainMargin {
    /// The nearest gain margin below 0 dB (dB).
    pub lower_db: Option<f64>,
    /// Its frequency (rad/s).
    pub lower_frequency_rad_s: Option<f64>,
    /// The nearest gain margin above 0 dB (dB).
    pub upper_db: Option<f64>,
    /// Its frequency (rad/s).
    pub upper_frequency_rad_s: Option<f64>,
}

/// `{deg, frequency_rad_s}`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct PhaseMargin {
    /// The phase margin smallest in magnitude (deg).
    pub deg: Option<f64>,
    /// Its gain-crossing frequency (rad/s).
    pub frequency_rad_s: Option<f64>,
}

/// `{s, frequency_rad_s}`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct DelayMargin {
    /// The smallest delay margin (s).
    pub s: Option<f64>,
    /// Its gain-crossing frequency (rad/s).
    pub frequency_rad_s: Option<f64>,
}

/// `{alpha, gain_db: [lo, hi], phase_deg, frequency_rad_s}`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct DiskMarginReport {
    /// The disk size α.
    pub alpha: Option<f64>,
    /// The disk gain margin `[lower, upper]` (dB); null when unbounded.
    pub gain_db: [Option<f64>; 2],
    /// The disk phase margin (deg).
    pub phase_deg: Option<f64>,
    /// The frequency of the smallest disk (rad/s).
    pub frequency_rad_s: Option<f64>,
}

/// Every crossing.
#[derive(Debug, Clone, PartialEq, Default, Serialize)]
pub struct Crossings {
    /// Gain crossings.
    pub gain: Vec<GainCrossing>,
    /// Phase crossings.
    pub phase: Vec<PhaseCrossing>,
}

/// One nonlinear verification run (see [`verify`]).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Verification {
    /// `gain-lower`, `gain-upper` or `delay`.
    pub perturbation: String,
    /// The factor on the margin (0.8 or 1.25; for a delay, the applied delay over the
    /// margin after rounding to the integration step).
    pub factor: f64,
    /// The applied value: the input gain (-) or the input delay (s).
    pub value: f64,
    /// The nonlinear loop was stable (see [`verify`]).
    pub stable: bool,
    /// The linear prediction: stable inside the margin.
    pub predicted_stable: bool,
}

/// The margins of one operating point: the content of `margins.json`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Margins {
    /// The scenario's name.
    pub scenario: String,
    /// The controller's name.
    pub controller: String,
    /// The corner of the uncertainty box (`+-+-++--`, `centre`), or `scenario` for the
    /// scenario's own plant.
    pub signs: String,
    /// The command (deg).
    pub alpha: f64,
    /// Where the loop is broken.
    #[serde(rename = "loop")]
    pub loop_at: &'static str,
    /// The sample time of `L` (s).
    pub dt: f64,
    /// An operating point with margins exists.
    pub trim_feasible: bool,
    /// The operating point.
    pub trim: TrimReport,
    /// The closed loop of the linearization is stable (null without a linearization).
    pub stable: Option<bool>,
    /// Closed-loop poles `[re, im]` (z-plane), by decreasing modulus.
    pub closed_loop_poles: Vec<[f64; 2]>,
    /// Open-loop poles outside the unit circle.
    pub open_loop_unstable_poles: Option<usize>,
    /// Gain margins.
    pub gain_margin: GainMargin,
    /// Phase margin.
    pub phase_margin: PhaseMargin,
    /// Delay margin.
    pub delay_margin: DelayMargin,
    /// Balanced disk margin.
    pub disk_margin: DiskMarginReport,
    /// Every crossing.
    pub crossings: Crossings,
    /// With `--verify`: the nonlinear checks.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub verification: Option<Vec<Verification>>,
}

/// Everything computed for one operating point.
#[derive(Debug, Clone)]
pub struct Analysis {
    /// The margins (the report).
    pub margins: Margins,
    /// The operating point.
    pub operating_point: OperatingPoint,
    /// The linearized loop (feasible trims only).
    pub linear: Option<LinearLoop>,
    /// The frequency response on the search grid (feasible trims only).
    pub response: Option<Response>,
    /// The crossings and margins (feasible trims only).
    pub loop_margins: Option<LoopMargins>,
}

/// A finite value, else `None` (no NaN or infinity reaches a file).
pub fn finite(v: f64) -> Option<f64> {
    v.is_finite().then_some(v)
}

fn pole_pairs(poles: &[C64]) -> Vec<[f64; 2]> {
    poles.iter().filter(|p| p.re.is_finite() && p.im.is_finite()).map(|p| [p.re, p.im]).collect()
}

/// Analyze `kind` on `plant` (the scenario's own, or a corner's) under the command
/// `alpha` (deg); `signs` labels the plant in the report.
pub fn analyze_plant(
    scenario: &Scenario,
    plant: &Plant,
    signs: &str,
    kind: ControllerKind,
    alpha: f64,
) -> Result<Analysis, AnalysisError> {
    if let Some(what) = unmodelled(scenario) {
        return Err(AnalysisError::Unmodelled(what));
    }
    let op = trim::settle(scenario, plant, kind, alpha, &TrimSettings::default())?;
    analyze_at(scenario, plant, signs, kind, op)
}

/// [`analyze_plant`] from an operating point already found (linearization, frequency
/// response, margins: no settling simulation).
pub fn analyze_at(
    scenario: &Scenario,
    plant: &Plant,
    signs: &str,
    kind: ControllerKind,
    op: OperatingPoint,
) -> Result<Analysis, AnalysisError> {
    if let Some(what) = unmodelled(scenario) {
        return Err(AnalysisError::Unmodelled(what));
    }
    let alpha = op.alpha_c;
    let trim = TrimReport {
        settled: op.settled,
        failure: op.failure.as_ref().map(TrimFailure::describe),
        x: [finite(op.x.x), finite(op.x.y), finite(op.x.z)],
        u: finite(op.u),
        time_s: op.t,
    };
    let mut margins = Margins {
        scenario: scenario.name.clone(),
        controller: kind.name().to_string(),
        signs: signs.to_string(),
        alpha,
        loop_at: "plant-input",
        dt: scenario.control_period,
        trim_feasible: op.feasible(),
        trim,
        stable: None,
        closed_loop_poles: vec![],
        open_loop_unstable_poles: None,
        gain_margin: GainMargin::default(),
        phase_margin: PhaseMargin::default(),
        delay_margin: DelayMargin::default(),
        disk_margin: DiskMarginReport::default(),
        crossings: Crossings::default(),
        verification: None,
    };
    if !op.feasible() {
        return Ok(Analysis { margins, operating_point: op, linear: None, response: None, loop_margins: None });
    }
    let linear = linearize::linearize(scenario, plant, &op)?;
    let (response, lm) = margins_of_loop(&linear, &mut margins)?;
    Ok(Analysis {
        margins,
        operating_point: op,
        linear: Some(linear),
        response: Some(response),
        loop_margins: Some(lm),
    })
}

/// Fill `margins` with the poles and margins of `linear`.
fn margins_of_loop(linear: &LinearLoop, margins: &mut Margins) -> Result<(Response, LoopMargins), AnalysisError> {
    let poles = linear.ss.poles().ok_or(AnalysisError::Eigenvalues)?;
    let cl = linear.ss.closed_loop_poles().ok_or(AnalysisError::Eigenvalues)?;
    let stable = cl.iter().all(|p| p.norm() < 1.0);
    let eval = linear.ss.response();
    let response = Response::compute(&eval, &poles);
    let lm = margins::loop_margins(&eval, &response, stable);
    margins.stable = Some(stable);
    margins.closed_loop_poles = pole_pairs(&cl);
    margins.open_loop_unstable_poles = Some(poles.iter().filter(|p| p.norm() > 1.0 + UNSTABLE_TOLERANCE).count());
    margins.gain_margin = GainMargin {
        lower_db: lm.gain_lower.and_then(|c| finite(c.gain_margin_db)),
        lower_frequency_rad_s: lm.gain_lower.map(|c| c.frequency_rad_s),
        upper_db: lm.gain_upper.and_then(|c| finite(c.gain_margin_db)),
        upper_frequency_rad_s: lm.gain_upper.map(|c| c.frequency_rad_s),
    };
    margins.phase_margin =
        PhaseMargin { deg: lm.phase.map(|c| c.phase_margin_deg), frequency_rad_s: lm.phase.map(|c| c.frequency_rad_s) };
    margins.delay_margin =
        DelayMargin { s: lm.delay.and_then(|d| finite(d.0)), frequency_rad_s: lm.delay.map(|d| d.1) };
    if let Some(d) = lm.disk {
        margins.disk_margin = DiskMarginReport {
            alpha: finite(d.alpha),
            gain_db: d.gain_db,
            phase_deg: finite(d.phase_deg),
            frequency_rad_s: d.frequency_rad_s,
        };
    }
    margins.crossings = Crossings {
        gain: lm.gain_crossings.iter().copied().filter(|c| c.phase_margin_deg.is_finite()).collect(),
        phase: lm.phase_crossings.iter().copied().filter(|c| c.gain_margin_db.is_finite()).collect(),
    };
    Ok((response, lm))
}

/// [`analyze_plant`] with the scenario's own truth plant.
pub fn analyze(scenario: &Scenario, kind: ControllerKind, alpha: f64) -> Result<Analysis, AnalysisError> {
    analyze_plant(scenario, &scenario.plant(), "scenario", kind, alpha)
}

/// The margins of `kind` on the scenario's truth plant under the command `alpha` (deg).
pub fn margins_at(scenario: &Scenario, kind: ControllerKind, alpha: f64) -> Result<Margins, AnalysisError> {
    analyze(scenario, kind, alpha).map(|a| a.margins)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Margins refuse a scenario whose hardware the linear model does not have (they would
    /// silently be the ideal loop's), and name what it has.
    #[test]
    fn unmodelled_hardware_is_refused() {
        let base = crate::scenario::presets::get("fig2").unwrap();
        assert_eq!(unmodelled(&Scenario::load("fig2").unwrap()), None);
        for (extra, name) in [
            ("[loop]\ninput_delay = 0.005\n", "[loop]"),
            ("[sensor.alpha]\ndelay = 2\n", "[sensor.alpha]"),
            ("[gust]\nkind = \"dryden\"\nsigma = 3.0\nlength = 533.4\n", "[gust]"),
        ] {
            let sc = Scenario::from_toml(&format!("{base}\n{extra}"), "t.toml", "t").unwrap();
            match margins_at(&sc, ControllerKind::PfcNdo, 0.0) {
                Err(AnalysisError::Unmodelled(what)) => assert!(what.contains(name), "{what}"),
                other => panic!("{extra}: {other:?}"),
            }
        }
        // an ideal sensor table is the ideal loop
        let sc = Scenario::from_toml(&format!("{base}\n[sensor.q]\nbias = 0.0\n"), "t.toml", "t").unwrap();
        assert_eq!(unmodelled(&sc), None);
    }

    /// The linearization of each controller equals the nonlinear loop's frequency
    /// response measured with a small sine at the plant input: magnitude within 2 %,
    /// phase within 2 deg at 5 frequencies from 1 to 100 rad/s (fig2 at alpha = 0, and
    /// nominal at alpha = 8).
    #[test]
    fn linearization_matches_the_empirical_frequency_response() {
        let inj = empirical::Injection::default();
        for (name, alpha) in [("fig2", 0.0), ("nominal", 8.0)] {
            let sc = Scenario::load(name).unwrap();
            let plant = sc.plant();
            for kind in ControllerKind::ALL {
                let a = analyze(&sc, kind, alpha).unwrap();
                let lin = a.linear.as_ref().unwrap();
                let eval = lin.ss.response();
                let mut work = Vec::new();
                for cycles in [4usize, 10, 32, 100, 318] {
                    let w = inj.frequency(cycles, sc.control_period);
                    let emp = empirical::measure(&sc, &plant, &a.operating_point, cycles, &inj);
                    let l = eval.at(w, &mut work).unwrap();
                    let ratio = emp / l;
                    let (mag, ph) = (ratio.norm() - 1.0, ratio.arg().to_degrees());
                    eprintln!(
                        "{name} {kind} w {w:.3}: |L| {:.5} emp {:.5} mag err {mag:+.2e} phase err {ph:+.2e} deg",
                        l.norm(),
                        emp.norm()
                    );
                    assert!(mag.abs() < 0.02 && ph.abs() < 2.0, "{name} {kind} at {w} rad/s: {emp} vs {l}");
                }
            }
        }
    }
}
