//! Linear analysis and stability margins: the first question of every design review.
//! Computation only: it may import the bottom helpers, the world, the scenario, the
//! controllers and the closed loop (to settle a trim and to verify on the nonlinear
//! loop); never the batch engine (a sweep of many cases in parallel is
//! [`crate::jobs::sweep`]), a figure or a job. (Stage 2
//! of the layout moves the rendering and figure assembly of [`files`] out of it.)
//!
//! For a scenario, a controller and a constant command `alpha` (deg):
//! 1. [`hardware`]: what of the scenario's hardware is linear (servo, input gain and
//!    delay, sensor filters, delays and biases) and what is not (named in
//!    `not_linearized`).
//! 2. [`trim`]: the **operating point**, the steady state of the noise-free closed loop
//!    under the command, with the scenario's truth plant and the hardware's static part
//!    (settled by simulation; no margins when it does not settle or a limit is active:
//!    `trim_feasible = false`).
//! 3. [`linearize`], [`sampled`]: the **loop** in discrete time at the control period:
//!    the truth plant with its hardware over one period (any delay split exactly) and the
//!    controller's real `update`, every internal state included, linearized by central
//!    differences. Negative feedback: the closed loop is `feedback(L, 1)`, its
//!    characteristic `1 + L(z)`.
//! 4. [`breaks`]: the loop broken at a **break point** (`--loop`): the plant input
//!    (default), one measurement (the others closed), or all measurements at once.
//! 5. [`statespace`]: the exact frequency response and the poles (a grid of frequencies
//!    solved four at a time, `lanes.rs`).
//! 6. [`margins`]: every gain and phase crossing, gain margins (nearest below and above
//!    1), phase margin (smallest), the delay estimate `PM / ω`, balanced disk margin;
//!    [`delay`]: the exact delay margin of the sampled-data loop; [`multiloop`]: the
//!    multi-loop disk margin; [`sensitivity`]: `S`, `T`, `KS`, `Ms`, `Mt`; [`noise`]: the
//!    command's and fin rate's RMS predicted from the sensor noise.
//!
//! [`crate::jobs::sweep`] runs many `(controller, alpha, corner)` cases in parallel, [`verify`]
//! checks the margins on the nonlinear loop (and bisects its own), [`empirical`]
//! measures the loop's frequency response on the nonlinear loop, and [`files`] writes
//! the outputs.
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

pub mod breaks;
pub mod condition;
pub mod delay;
pub mod empirical;
pub mod files;
pub mod hardware;
mod lanes;
pub mod linearize;
pub mod margins;
pub mod multiloop;
pub mod noise;
mod result;
pub mod roots;
pub mod sampled;
pub mod sensitivity;
pub mod statespace;
pub mod trim;
pub mod verify;

pub use result::{
    Bisected, Crossings, DelayMargin, DiskMarginReport, GainMargin, LoopAtATime, Margins, NonlinearMargins,
    PhaseMargin, TrimReport, Verification,
};

use crate::controllers::ControllerKind;
use crate::plant::Plant;
use crate::scenario::Scenario;
use breaks::{Assembled, BreakEval, BreakPoint};
use delay::{DelayAt, DelayLoop};
use hardware::LinearHardware;
use linearize::{LinearLoop, LoopState};
use margins::LoopMargins;
use sampled::{Continuous, Delays};
use sensitivity::{Peaks, Sensitivity};
use statespace::{Eval, Response, C64};
use trim::{OperatingPoint, StaticHardware, TrimFailure, TrimSettings};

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
    /// The scenario has something that cannot be linearized ([`hardware`]).
    #[error("the linear analysis cannot model {0}")]
    Unmodelled(String),
}

/// What to compute beyond the margins.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Options {
    /// Where the loop is broken.
    pub at: BreakPoint,
    /// One operating point's extras: the sensitivity curves and the noise prediction.
    pub extras: bool,
}

/// The linear model of a feasible operating point.
#[derive(Debug, Clone)]
pub struct Model {
    /// The continuous model of the plant with its hardware.
    pub cont: Continuous,
    /// The hardware's delays.
    pub delays: Delays,
    /// The loop in parts.
    pub asm: Assembled,
    /// The controller's states.
    pub controller_states: Vec<LoopState>,
}

impl Model {
    /// The loop's states, in order.
    pub fn states(&self) -> Vec<LoopState> {
        self.asm.states(&self.controller_states)
    }

    /// The delay-augmented loop for a delay at `at` (a SISO break).
    pub fn delay_loop(&self, at: BreakPoint) -> DelayLoop<'_> {
        let at = match at {
            BreakPoint::Sensor(c) => DelayAt::Sensor(c),
            _ => DelayAt::Input,
        };
        DelayLoop::new(&self.cont, &self.asm.ctrl, self.asm.dt, self.delays, at)
    }
}

/// Everything computed for one operating point.
#[derive(Debug, Clone)]
pub struct Analysis {
    /// The margins (the report).
    pub margins: Margins,
    /// The operating point.
    pub operating_point: OperatingPoint,
    /// The hardware as linearized.
    pub hardware: LinearHardware,
    /// The linear model (feasible trims only).
    pub model: Option<Model>,
    /// The SISO loop at the break point (feasible trims, not `sensors`).
    pub linear: Option<LinearLoop>,
    /// Its frequency response on the search grid (`sensors`: the grid of the first
    /// measurement's loop).
    pub response: Option<Response>,
    /// Its crossings and margins.
    pub loop_margins: Option<LoopMargins>,
    /// With [`Options::extras`]: the sensitivity curves at the break point.
    pub sensitivity: Option<Sensitivity>,
}

/// A finite value, else `None` (no NaN or infinity reaches a file).
pub fn finite(v: f64) -> Option<f64> {
    v.is_finite().then_some(v)
}

fn pole_pairs(poles: &[C64]) -> Vec<[f64; 2]> {
    poles.iter().filter(|p| p.re.is_finite() && p.im.is_finite()).map(|p| [p.re, p.im]).collect()
}

/// The static part of `hw` for the operating-point search.
pub fn static_hardware(scenario: &Scenario, hw: &LinearHardware) -> StaticHardware {
    let air_data = hw.air_data_bias.and_then(|[m, h]| {
        let c = scenario.flight.as_ref()?.condition(0.0);
        Some(rpfc_core::schedule::AirData { mach: c.mach + m, altitude: c.altitude + h })
    });
    StaticHardware { bias: hw.biases(), gain: hw.input_gain, air_data }
}

/// Analyze `kind` on `plant` (the scenario's own, or a corner's) under the command
/// `alpha` (deg), broken at the plant input; `signs` labels the plant in the report.
pub fn analyze_plant(
    scenario: &Scenario,
    plant: &Plant,
    signs: &str,
    kind: ControllerKind,
    alpha: f64,
) -> Result<Analysis, AnalysisError> {
    analyze_with(scenario, plant, signs, kind, alpha, &Options::default())
}

/// [`analyze_plant`] with `options` (the break point, the extras).
pub fn analyze_with(
    scenario: &Scenario,
    plant: &Plant,
    signs: &str,
    kind: ControllerKind,
    alpha: f64,
    options: &Options,
) -> Result<Analysis, AnalysisError> {
    let hw = LinearHardware::of(scenario, plant)?;
    let stat = static_hardware(scenario, &hw);
    let op = trim::settle_with(scenario, &hw.trim_plant(plant), kind, alpha, &TrimSettings::default(), &stat)?;
    analyze_op(scenario, plant, signs, kind, op, hw, options)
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
    analyze_at_with(scenario, plant, signs, kind, op, &Options::default())
}

/// [`analyze_at`] with `options`.
pub fn analyze_at_with(
    scenario: &Scenario,
    plant: &Plant,
    signs: &str,
    kind: ControllerKind,
    op: OperatingPoint,
    options: &Options,
) -> Result<Analysis, AnalysisError> {
    let hw = LinearHardware::of(scenario, plant)?;
    analyze_op(scenario, plant, signs, kind, op, hw, options)
}

/// The margins of one SISO break.
struct Siso {
    response: Response,
    lm: LoopMargins,
    report: LoopAtATime,
}

fn unstable_count(poles: &[C64]) -> usize {
    poles.iter().filter(|p| p.norm() > 1.0 + UNSTABLE_TOLERANCE).count()
}

fn disk_report(d: Option<margins::DiskMargin>) -> DiskMarginReport {
    d.map_or_else(DiskMarginReport::default, |d| DiskMarginReport {
        alpha: finite(d.alpha),
        gain_db: d.gain_db,
        phase_deg: finite(d.phase_deg),
        frequency_rad_s: d.frequency_rad_s,
    })
}

/// The margins of the SISO loop `eval` whose poles are `poles` (closed loop `stable`)
/// and whose response on the search grid is `response`, the exact delay margin on `dl`
/// (`cl`: the eigenvalues of `dl`'s closed loop without added delay, when known).
fn siso_margins(
    at: BreakPoint,
    eval: &impl Eval,
    response: Response,
    poles: &[C64],
    stable: bool,
    dl: &DelayLoop,
    cl: Option<&[C64]>,
) -> Siso {
    let lm = margins::loop_margins(eval, &response, stable);
    let pm_over_omega = lm.delay.and_then(|d| finite(d.0));
    let exact = match cl {
        // the spectral radius at no added delay: the closed loop already solved
        Some(cl) => cl.first().and_then(|p| dl.margin_from((p.norm(), *p), pm_over_omega)),
        None => dl.margin(pm_over_omega),
    };
    let report = LoopAtATime {
        loop_at: at.name(),
        open_loop_unstable_poles: Some(unstable_count(poles)),
        gain_margin: GainMargin {
            lower_db: lm.gain_lower.and_then(|c| finite(c.gain_margin_db)),
            lower_frequency_rad_s: lm.gain_lower.map(|c| c.frequency_rad_s),
            upper_db: lm.gain_upper.and_then(|c| finite(c.gain_margin_db)),
            upper_frequency_rad_s: lm.gain_upper.map(|c| c.frequency_rad_s),
        },
        phase_margin: PhaseMargin {
            deg: lm.phase.map(|c| c.phase_margin_deg),
            frequency_rad_s: lm.phase.map(|c| c.frequency_rad_s),
        },
        delay_margin: DelayMargin {
            s: exact.and_then(|e| finite(e.0)),
            frequency_rad_s: exact.and_then(|e| finite(e.1)),
            pm_over_omega_s: pm_over_omega,
        },
        disk_margin: disk_report(lm.disk),
        sensitivity: sensitivity::siso_peaks(eval, &response, stable),
        crossings: Crossings {
            gain: lm.gain_crossings.iter().copied().filter(|c| c.phase_margin_deg.is_finite()).collect(),
            phase: lm.phase_crossings.iter().copied().filter(|c| c.gain_margin_db.is_finite()).collect(),
        },
    };
    Siso { response, lm, report }
}

/// Copy a SISO break's margins into the report's top level.
fn fill(margins: &mut Margins, r: &LoopAtATime) {
    margins.open_loop_unstable_poles = r.open_loop_unstable_poles;
    margins.gain_margin = r.gain_margin;
    margins.phase_margin = r.phase_margin;
    margins.delay_margin = r.delay_margin;
    margins.disk_margin = r.disk_margin;
    margins.sensitivity = r.sensitivity;
    margins.crossings = r.crossings.clone();
}

/// The worst of the loop-at-a-time margins: the lower gain margin nearest 0 dB, the
/// smallest upper gain margin, the phase margin smallest in magnitude, the smallest
/// delay margin (each with its frequency).
fn worst_of(rows: &[LoopAtATime]) -> (GainMargin, PhaseMargin, DelayMargin) {
    let mut g = GainMargin::default();
    let mut p = PhaseMargin::default();
    let mut d = DelayMargin::default();
    for r in rows {
        let gm = r.gain_margin;
        if gm.lower_db.is_some_and(|v| g.lower_db.is_none_or(|w| v > w)) {
            (g.lower_db, g.lower_frequency_rad_s) = (gm.lower_db, gm.lower_frequency_rad_s);
        }
        if gm.upper_db.is_some_and(|v| g.upper_db.is_none_or(|w| v < w)) {
            (g.upper_db, g.upper_frequency_rad_s) = (gm.upper_db, gm.upper_frequency_rad_s);
        }
        if r.phase_margin.deg.is_some_and(|v| p.deg.is_none_or(|w| v.abs() < w.abs())) {
            p = r.phase_margin;
        }
        if r.delay_margin.s.is_some_and(|v| d.s.is_none_or(|w| v < w)) {
            (d.s, d.frequency_rad_s) = (r.delay_margin.s, r.delay_margin.frequency_rad_s);
        }
        if r.delay_margin.pm_over_omega_s.is_some_and(|v| d.pm_over_omega_s.is_none_or(|w| v < w)) {
            d.pm_over_omega_s = r.delay_margin.pm_over_omega_s;
        }
    }
    (g, p, d)
}

fn closed_loop_of(asm: &Assembled) -> Result<(Vec<C64>, bool), AnalysisError> {
    let cl = statespace::eigenvalues(&asm.closed_loop()).ok_or(AnalysisError::Eigenvalues)?;
    let stable = cl.iter().all(|p| p.norm() < 1.0);
    Ok((cl, stable))
}

fn analyze_op(
    scenario: &Scenario,
    plant: &Plant,
    signs: &str,
    kind: ControllerKind,
    op: OperatingPoint,
    hw: LinearHardware,
    options: &Options,
) -> Result<Analysis, AnalysisError> {
    let alpha = op.alpha_c;
    let trim = TrimReport {
        settled: op.settled,
        failure: op.failure.as_ref().map(TrimFailure::describe),
        x: [finite(op.x.x), finite(op.x.y), finite(op.x.z)],
        u: finite(op.u),
        time_s: op.t,
        measured: [finite(op.meas.x), finite(op.meas.y), finite(op.meas.z)],
    };
    let at = options.at;
    let mut margins = Margins {
        scenario: scenario.name.clone(),
        controller: kind.name().to_string(),
        signs: signs.to_string(),
        alpha,
        loop_at: at.name(),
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
        linearized: hw.linearized.clone(),
        not_linearized: hw.not_linearized.clone(),
        sensitivity: Peaks::default(),
        loop_at_a_time: vec![],
        noise: None,
        verification: None,
        nonlinear_margins: None,
    };
    if !op.feasible() {
        return Ok(Analysis {
            margins,
            operating_point: op,
            hardware: hw,
            model: None,
            linear: None,
            response: None,
            loop_margins: None,
            sensitivity: None,
        });
    }
    let cont = linearize::continuous(scenario, plant, &op, &hw)?;
    let delays = hw.delays();
    let ctrl = linearize::controller_jacobian(&op)?;
    let controller_states = linearize::controller_states(&op, &ctrl);
    let asm = Assembled { hw: cont.sample(scenario.control_period, &delays), ctrl, dt: scenario.control_period };
    let model = Model { cont, delays, asm, controller_states };
    let (mut linear, mut loop_margins, mut sens) = (None, None, None);
    let response;
    match at {
        BreakPoint::PlantInput | BreakPoint::Sensor(_) => {
            let (l, cl, stable, poles) = match at {
                // the paper's loop keeps the realization (and the bytes) of earlier releases
                BreakPoint::PlantInput => {
                    let l = match &model.cont.full {
                        // the same Jacobians as `linearize::linearize` (computed once)
                        Some((ap, bp)) if hw.is_ideal() => {
                            linearize::paper_loop(ap, bp, model.asm.ctrl.clone(), &op, scenario.control_period)?
                        }
                        _ => LinearLoop {
                            ss: model.asm.siso(at),
                            states: model.states(),
                            controller: model.asm.ctrl.clone(),
                        },
                    };
                    let cl = l.ss.closed_loop_poles().ok_or(AnalysisError::Eigenvalues)?;
                    let stable = cl.iter().all(|p| p.norm() < 1.0);
                    let poles = l.ss.poles().ok_or(AnalysisError::Eigenvalues)?;
                    (l, cl, stable, poles)
                }
                _ => {
                    let (cl, stable) = closed_loop_of(&model.asm)?;
                    let ss = model.asm.siso(at);
                    let poles = ss.poles().ok_or(AnalysisError::Eigenvalues)?;
                    (LinearLoop { ss, states: model.states(), controller: model.asm.ctrl.clone() }, cl, stable, poles)
                }
            };
            let s = match at {
                BreakPoint::Sensor(c) => {
                    let eval = BreakEval::new(model.asm.factors(), c, &l.ss);
                    let response = Response::compute(&eval, &poles);
                    let s = siso_margins(at, &eval, response, &poles, stable, &model.delay_loop(at), Some(&cl));
                    if options.extras {
                        sens = Some(sensitivity::sensitivity(at, &eval, &model.asm.factors(), &s.response, stable));
                    }
                    s
                }
                _ => {
                    let eval = l.ss.response();
                    let response = Response::compute(&eval, &poles);
                    let s = siso_margins(at, &eval, response, &poles, stable, &model.delay_loop(at), None);
                    if options.extras {
                        sens = Some(sensitivity::sensitivity(at, &eval, &model.asm.factors(), &s.response, stable));
                    }
                    s
                }
            };
            margins.stable = Some(stable);
            margins.closed_loop_poles = pole_pairs(&cl);
            fill(&mut margins, &s.report);
            (linear, response, loop_margins) = (Some(l), Some(s.response), Some(s.lm));
        }
        BreakPoint::Sensors => {
            let (cl, stable) = closed_loop_of(&model.asm)?;
            let factors = model.asm.factors();
            // one evaluation of the factors on the grid serves every channel
            let omega = Response::grid(model.asm.dt);
            let zs = statespace::unit_points(&omega, model.asm.dt);
            let pk = factors.at_each_z(&zs);
            let mut rows = Vec::with_capacity(3);
            let mut grid = None;
            for b in BreakPoint::SENSORS {
                let BreakPoint::Sensor(c) = b else { continue };
                let ss = model.asm.siso(b);
                let poles = ss.poles().ok_or(AnalysisError::Eigenvalues)?;
                let eval = BreakEval::new(factors.clone(), c, &ss);
                let response = Response::from_values(omega.clone(), eval.at_each_from(&zs, &pk), &poles);
                let s = siso_margins(b, &eval, response, &poles, stable, &model.delay_loop(b), Some(&cl));
                rows.push(s.report);
                grid.get_or_insert(s.response);
            }
            let grid = grid.ok_or(AnalysisError::Eigenvalues)?;
            let (alpha_mm, w) = multiloop::multiloop_disk_margin(&factors, &grid, &pk, stable);
            let (g, p, d) = worst_of(&rows);
            let mut open = 0;
            for m in [&model.asm.hw.a, &model.asm.ctrl.fs] {
                open += unstable_count(&statespace::eigenvalues(m).ok_or(AnalysisError::Eigenvalues)?);
            }
            margins.stable = Some(stable);
            margins.closed_loop_poles = pole_pairs(&cl);
            margins.open_loop_unstable_poles = Some(open);
            margins.gain_margin = g;
            margins.phase_margin = p;
            margins.delay_margin = d;
            margins.disk_margin = disk_report(Some(margins::DiskMargin::from_alpha(alpha_mm, w)));
            if alpha_mm >= multiloop::UNBOUNDED {
                margins.disk_margin.gain_db = [None, None];
            }
            if options.extras {
                let first = model.asm.siso(BreakPoint::Sensor(0));
                let s = sensitivity::sensitivity(at, &first.response(), &factors, &grid, stable);
                margins.sensitivity = s.peaks;
                sens = Some(s);
            } else {
                margins.sensitivity = sensitivity::sensors_peaks(&factors, &grid, &pk, stable);
            }
            margins.loop_at_a_time = rows;
            response = Some(grid);
        }
    }
    if options.extras {
        let std = kind.noise_std(scenario);
        margins.noise = Some(noise::predict(&model.asm, &model.cont, &model.delays, std));
    }
    Ok(Analysis {
        margins,
        operating_point: op,
        hardware: hw,
        model: Some(model),
        linear,
        response,
        loop_margins,
        sensitivity: sens,
    })
}

/// [`analyze_plant`] with the scenario's own truth plant.
pub fn analyze(scenario: &Scenario, kind: ControllerKind, alpha: f64) -> Result<Analysis, AnalysisError> {
    analyze_plant(scenario, &scenario.plant(), "scenario", kind, alpha)
}

/// [`analyze_with`] with the scenario's own truth plant.
pub fn analyze_loop(
    scenario: &Scenario,
    kind: ControllerKind,
    alpha: f64,
    options: &Options,
) -> Result<Analysis, AnalysisError> {
    analyze_with(scenario, &scenario.plant(), "scenario", kind, alpha, options)
}

/// The margins of `kind` on the scenario's truth plant under the command `alpha` (deg).
pub fn margins_at(scenario: &Scenario, kind: ControllerKind, alpha: f64) -> Result<Margins, AnalysisError> {
    analyze(scenario, kind, alpha).map(|a| a.margins)
}

/// `preset` with the TOML `extra`: keys of a table the preset has are put into that
/// table, other tables appended (tests).
#[cfg(test)]
pub(crate) fn scenario_with(preset: &str, extra: &str) -> Scenario {
    let mut base = crate::scenario::presets::get(preset).unwrap().to_string();
    let mut rest = String::new();
    let mut table: Option<String> = None;
    let mut lines: Vec<&str> = Vec::new();
    let flush = |table: &Option<String>, lines: &mut Vec<&str>, base: &mut String, rest: &mut String| {
        if let Some(t) = table {
            let head = format!("\n{t}\n");
            match base.find(&head) {
                Some(i) => base.insert_str(i + head.len(), &format!("{}\n", lines.join("\n"))),
                None => rest.push_str(&format!("{t}\n{}\n", lines.join("\n"))),
            }
        }
        lines.clear();
    };
    for line in extra.lines() {
        if line.starts_with('[') {
            flush(&table, &mut lines, &mut base, &mut rest);
            table = Some(line.to_string());
        } else if !line.trim().is_empty() {
            lines.push(line);
        }
    }
    flush(&table, &mut lines, &mut base, &mut rest);
    Scenario::from_toml(&format!("{base}\n{rest}"), "t.toml", "t").unwrap()
}

#[cfg(test)]
mod tests;
