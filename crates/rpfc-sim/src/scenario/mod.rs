//! Scenarios: everything one simulation needs, read from TOML and validated once.
//!
//! A scenario is a TOML file (see `scenarios/*.toml` and the README for every key, its
//! unit and default) or the name of a built-in preset (`nominal`, `fig2` ... `fig7`:
//! the same files, compiled into the binary).
//!
//! ```
//! use rpfc_sim::scenario::Scenario;
//! let s = Scenario::from_toml("duration = 4.0\n[noise]\nalpha = 0.1", "my.toml", "mine").unwrap();
//! assert_eq!((s.name.as_str(), s.steps(), s.noise.alpha), ("mine", 400, 0.1));
//! let err = Scenario::from_toml("[noise]\nalpha = -1.0", "my.toml", "mine").unwrap_err();
//! assert_eq!(err.to_string(), "scenario my.toml: noise.alpha = -1: expected a finite number >= 0");
//! ```
//!
//! [`ScenarioFile`] mirrors the file; [`Scenario::validate`] checks every field (finite,
//! in range) and reports the first bad one with its name, the value given and what is
//! accepted.

mod file;
pub mod presets;

pub use file::ScenarioFile;

use std::path::Path;

use rpfc_core::control::{BaseFunctions, CoincidencePoints, PfcParams};
use rpfc_core::observer::NdoParams;
use rpfc_core::{Airframe, AirframeParams};
use serde::{Deserialize, Serialize};

use crate::plant::{Disturbance, Plant, ServoLimits, Uncertainty};
use crate::reference::ReferenceSignal;

/// Why a scenario could not be loaded.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ScenarioError {
    /// The TOML could not be parsed into a scenario (syntax error, unknown key, wrong type).
    #[error("scenario {origin}: {message}")]
    Parse {
        /// The file or preset.
        origin: String,
        /// The parser's message, with line and column.
        message: String,
    },
    /// A field has a value outside its accepted range.
    #[error("scenario {origin}: {field} = {value}: expected {expected}")]
    Invalid {
        /// The file or preset.
        origin: String,
        /// The field, as in the file (e.g. `noise.alpha`).
        field: String,
        /// The value given.
        value: String,
        /// What is accepted.
        expected: String,
    },
    /// Neither a preset nor a readable file.
    #[error("unknown scenario '{name}': not a preset (available: {available}) and no such file")]
    Unknown {
        /// What was asked for.
        name: String,
        /// The preset names.
        available: String,
    },
    /// The file exists but could not be read.
    #[error("cannot read scenario file {path}: {message}")]
    Io {
        /// The path.
        path: String,
        /// The OS error.
        message: String,
    },
}

/// Measurement noise: standard deviations of zero-mean Gaussian white noise, one sample
/// per control period.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Noise {
    /// On alpha (deg). The paper: 0.1.
    pub alpha: f64,
    /// On q (deg/s). The paper: 1.
    pub q: f64,
    /// On delta (deg). The paper: 0.1.
    pub delta: f64,
    /// The paper's exception: the alpha noise IOL + ESO gets instead of `alpha` (deg).
    /// The paper: 0.01. Absent: IOL + ESO gets the same noise as the others.
    pub iol_eso_alpha: Option<f64>,
}

impl Noise {
    /// `[alpha, q, delta]` standard deviations.
    pub fn std(&self) -> [f64; 3] {
        [self.alpha, self.q, self.delta]
    }
}

/// PFC settings (also used by PFC + NDO).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PfcSettings {
    /// Settling time of the reference trajectory T_r (s). The paper: 0.2.
    pub rise_time: f64,
    /// Coincidence points (control periods), strictly increasing, 1 to 8 of them, each
    /// in 1..=200. The paper: [7, 8].
    pub coincidence: Vec<u16>,
    /// Number of base functions N_b: 1 = step, 2 = step + ramp, 3 = + parabola. The
    /// paper: 1.
    pub base_functions: u32,
}

impl Default for PfcSettings {
    fn default() -> Self {
        Self { rise_time: 0.2, coincidence: vec![7, 8], base_functions: 1 }
    }
}

/// NDO settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct NdoSettings {
    /// Observer gains `[l_alpha, l_q, l_delta]` (1/s). The paper: [20, 30, 40].
    pub gains: [f64; 3],
}

impl Default for NdoSettings {
    fn default() -> Self {
        Self { gains: [20.0, 30.0, 40.0] }
    }
}

/// SDRE settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SdreSettings {
    /// State weights `Q = diag(q)`. The paper: [100, 4, 1].
    pub q: [f64; 3],
    /// Input weight `R`. The paper: 10.
    pub r: f64,
    /// Warm-start each period's Riccati solve from the previous solution. Default true.
    pub warm_start: bool,
}

impl Default for SdreSettings {
    fn default() -> Self {
        Self { q: [100.0, 4.0, 1.0], r: 10.0, warm_start: true }
    }
}

/// IOL + ESO settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct IolEsoSettings {
    /// Tracking-error bandwidth ω_c (rad/s). The paper: "10".
    pub control_bandwidth: f64,
    /// ESO bandwidth ω_o (rad/s). The paper: "100".
    pub observer_bandwidth: f64,
    /// Reference prefilter bandwidth ω_f (rad/s). Default 20.
    pub prefilter_bandwidth: f64,
    /// Anti-windup by reference re-initialization. Default true.
    pub anti_windup: bool,
}

impl Default for IolEsoSettings {
    fn default() -> Self {
        Self { control_bandwidth: 10.0, observer_bandwidth: 100.0, prefilter_bandwidth: 20.0, anti_windup: true }
    }
}

/// Metric settings.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MetricsSettings {
    /// Steady-offset windows `[[t0, t1], ...]` (s). Absent: the reference's default
    /// windows (PAPER-NOTES for eq 27 / 28).
    pub offset_windows: Option<Vec<[f64; 2]>>,
    /// Start of the recovery measurement (s): the instant the command comes back within
    /// reach after a saturation (eq 28: 2 s). Absent: no recovery time is computed.
    pub recovery_from: Option<f64>,
    /// End of the recovery segment (s). Absent: 0.1 s before the next command step after
    /// `recovery_from` (predictive controllers read the command ahead and start moving
    /// before the step), or the end of the run.
    pub recovery_until: Option<f64>,
    /// Recovery band (deg): recovered once |error| stays within it until
    /// `recovery_until`. Default 0.5.
    pub recovery_band: Option<f64>,
}

/// The recovery-time definition, resolved.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Recovery {
    /// From (s).
    pub from: f64,
    /// Until (s).
    pub until: f64,
    /// Band (deg).
    pub band: f64,
}

/// A validated scenario.
#[derive(Debug, Clone, PartialEq)]
pub struct Scenario {
    /// Name (preset name or file stem unless the file sets one).
    pub name: String,
    /// Description.
    pub description: String,
    /// Simulated time (s).
    pub duration: f64,
    /// Control period (s).
    pub control_period: f64,
    /// RK4 step (s).
    pub integration_step: f64,
    /// Noise seed.
    pub seed: u64,
    /// The command.
    pub reference: ReferenceSignal,
    /// Airframe parameters.
    pub airframe: AirframeParams,
    /// Uncertainties of the truth plant.
    pub uncertainty: Uncertainty,
    /// Disturbances of the truth plant.
    pub disturbance: Disturbance,
    /// Measurement noise.
    pub noise: Noise,
    /// Servo limits.
    pub servo: ServoLimits,
    /// PFC settings.
    pub pfc: PfcSettings,
    /// NDO settings.
    pub ndo: NdoSettings,
    /// SDRE settings.
    pub sdre: SdreSettings,
    /// IOL + ESO settings.
    pub iol_eso: IolEsoSettings,
    /// Steady-offset windows (s).
    pub offset_windows: Vec<[f64; 2]>,
    /// Recovery-time definition, if any.
    pub recovery: Option<Recovery>,
    /// The file as read (validated), for reproducibility.
    pub file: ScenarioFile,
}

/// How long before a command step the default recovery segment ends (s).
pub const RECOVERY_LOOKAHEAD: f64 = 0.1;

/// Largest number of RK4 steps per control period.
pub const MAX_SUBSTEPS: f64 = 10_000.0;

/// Largest number of control steps a scenario may ask for.
pub const MAX_STEPS: f64 = 10_000_000.0;

struct Checker<'a> {
    origin: &'a str,
}

impl Checker<'_> {
    fn fail(&self, field: &str, value: impl std::fmt::Display, expected: &str) -> ScenarioError {
        ScenarioError::Invalid {
            origin: self.origin.to_string(),
            field: field.to_string(),
            value: value.to_string(),
            expected: expected.to_string(),
        }
    }
    fn finite(&self, field: &str, v: f64) -> Result<f64, ScenarioError> {
        if v.is_finite() {
            Ok(v)
        } else {
            Err(self.fail(field, v, "a finite number"))
        }
    }
    fn positive(&self, field: &str, v: f64) -> Result<f64, ScenarioError> {
        if v.is_finite() && v > 0.0 {
            Ok(v)
        } else {
            Err(self.fail(field, v, "a finite number > 0"))
        }
    }
    fn non_negative(&self, field: &str, v: f64) -> Result<f64, ScenarioError> {
        if v.is_finite() && v >= 0.0 {
            Ok(v)
        } else {
            Err(self.fail(field, v, "a finite number >= 0"))
        }
    }
    fn above_minus_one(&self, field: &str, v: f64) -> Result<f64, ScenarioError> {
        if v.is_finite() && v > -1.0 {
            Ok(v)
        } else {
            Err(self.fail(field, v, "a finite fraction > -1 (e.g. 0.3 for +30 %)"))
        }
    }
}

impl Scenario {
    /// Load a preset by name, or a TOML file by path.
    pub fn load(spec: &str) -> Result<Self, ScenarioError> {
        if let Some(text) = presets::get(spec) {
            return Self::from_toml(text, spec, spec);
        }
        let path = Path::new(spec);
        if path.is_file() {
            let text = std::fs::read_to_string(path)
                .map_err(|e| ScenarioError::Io { path: spec.to_string(), message: e.to_string() })?;
            let stem = path.file_stem().and_then(|s| s.to_str()).unwrap_or("scenario");
            return Self::from_toml(&text, spec, stem);
        }
        Err(ScenarioError::Unknown { name: spec.to_string(), available: presets::names().join(", ") })
    }

    /// Parse and validate TOML text. `origin` names it in errors; `default_name` is used
    /// when the file has no `name`.
    pub fn from_toml(text: &str, origin: &str, default_name: &str) -> Result<Self, ScenarioError> {
        let file: ScenarioFile = toml::from_str(text).map_err(|e| ScenarioError::Parse {
            origin: origin.to_string(),
            message: e.to_string().trim_end().to_string(),
        })?;
        Self::validate(file, origin, default_name)
    }

    /// Validate a parsed file.
    pub fn validate(file: ScenarioFile, origin: &str, default_name: &str) -> Result<Self, ScenarioError> {
        let c = Checker { origin };
        let duration = c.positive("duration", file.duration)?;
        let ts = c.positive("control_period", file.control_period)?;
        let h = c.positive("integration_step", file.integration_step)?;
        if h > ts {
            return Err(c.fail("integration_step", h, "at most control_period"));
        }
        let ratio = ts / h;
        if (ratio - ratio.round()).abs() > 1e-9 * ratio {
            return Err(c.fail(
                "integration_step",
                h,
                &format!("a whole fraction of control_period = {ts} (control_period / integration_step = {ratio} is not an integer)"),
            ));
        }
        if ratio > MAX_SUBSTEPS {
            return Err(c.fail(
                "integration_step",
                h,
                &format!(
                    "at most {MAX_SUBSTEPS} RK4 steps per control period (integration_step >= {})",
                    ts / MAX_SUBSTEPS
                ),
            ));
        }
        if duration / ts > MAX_STEPS {
            return Err(c.fail("duration", duration, &format!("at most {MAX_STEPS} control periods")));
        }
        validate_reference(&c, &file.reference)?;
        let a = &file.airframe;
        for (field, v) in [
            ("airframe.a_n", a.a_n),
            ("airframe.b_n", a.b_n),
            ("airframe.c_n", a.c_n),
            ("airframe.d_n", a.d_n),
            ("airframe.a_m", a.a_m),
            ("airframe.b_m", a.b_m),
            ("airframe.c_m", a.c_m),
            ("airframe.d_m", a.d_m),
            ("airframe.g", a.g),
        ] {
            c.finite(field, v)?;
        }
        for (field, v) in [
            ("airframe.s", a.s),
            ("airframe.d", a.d),
            ("airframe.mass", a.mass),
            ("airframe.iyy", a.iyy),
            ("airframe.tau", a.tau),
            ("airframe.v", a.v),
            ("airframe.rho", a.rho),
            ("airframe.mach", a.mach),
        ] {
            c.positive(field, v)?;
        }
        // the derived coefficients of eq (2) must be finite and non-zero too (e.g. a
        // subnormal tau or mass would make them infinite)
        let af = Airframe::new(file.airframe);
        for (what, v) in [
            ("K1 = 180 Q S / (pi m V)", af.k1()),
            ("K2 = 180 Q S d / (pi Iyy)", af.k2()),
            ("b2 = K2 d_m", af.b2()),
            ("1 / tau", 1.0 / af.tau()),
        ] {
            if !v.is_finite() || v == 0.0 {
                return Err(c.fail(
                    "airframe",
                    format!("{what} = {v}"),
                    "parameters whose derived coefficients are finite and non-zero",
                ));
            }
        }
        let u = &file.uncertainty;
        c.above_minus_one("uncertainty.f1", u.f1)?;
        c.above_minus_one("uncertainty.b1", u.b1)?;
        c.above_minus_one("uncertainty.f2", u.f2)?;
        c.above_minus_one("uncertainty.b2", u.b2)?;
        c.above_minus_one("uncertainty.tau", u.tau)?;
        let d = &file.disturbance;
        c.finite("disturbance.d1", d.d1)?;
        c.finite("disturbance.d2", d.d2)?;
        c.finite("disturbance.d3", d.d3)?;
        let n = &file.noise;
        c.non_negative("noise.alpha", n.alpha)?;
        c.non_negative("noise.q", n.q)?;
        c.non_negative("noise.delta", n.delta)?;
        if let Some(v) = n.iol_eso_alpha {
            c.non_negative("noise.iol_eso_alpha", v)?;
        }
        let s = &file.servo;
        c.positive("servo.position_limit", s.position_limit)?;
        c.positive("servo.rate_limit", s.rate_limit)?;
        c.positive("servo.command_limit", s.command_limit)?;
        let p = &file.pfc;
        c.positive("pfc.rise_time", p.rise_time)?;
        let cp = CoincidencePoints::new(&p.coincidence)
            .map_err(|e| c.fail("pfc.coincidence", format!("{:?}", p.coincidence), e.expected))?;
        let bf = BaseFunctions::from_count(p.base_functions)
            .map_err(|e| c.fail("pfc.base_functions", p.base_functions, e.expected))?;
        if bf.count() > cp.as_slice().len() {
            return Err(c.fail(
                "pfc.base_functions",
                p.base_functions,
                &format!("at most the number of coincidence points ({})", cp.as_slice().len()),
            ));
        }
        for (i, g) in file.ndo.gains.iter().enumerate() {
            c.positive(&format!("ndo.gains[{i}]"), *g)?;
        }
        for (i, v) in file.sdre.q.iter().enumerate() {
            c.positive(&format!("sdre.q[{i}]"), *v)?;
        }
        c.positive("sdre.r", file.sdre.r)?;
        let io = &file.iol_eso;
        c.positive("iol_eso.control_bandwidth", io.control_bandwidth)?;
        c.positive("iol_eso.observer_bandwidth", io.observer_bandwidth)?;
        c.positive("iol_eso.prefilter_bandwidth", io.prefilter_bandwidth)?;
        let m = &file.metrics;
        let offset_windows = match &m.offset_windows {
            Some(w) => {
                for (i, win) in w.iter().enumerate() {
                    let field = format!("metrics.offset_windows[{i}]");
                    if !(win[0].is_finite()
                        && win[1].is_finite()
                        && win[0] >= 0.0
                        && win[0] < win[1]
                        && win[1] <= duration)
                    {
                        return Err(c.fail(
                            &field,
                            format!("{win:?}"),
                            &format!("[t0, t1] with 0 <= t0 < t1 <= duration ({duration})"),
                        ));
                    }
                }
                w.clone()
            }
            // the reference's default windows that fit in the run
            None => file
                .reference
                .default_offset_windows(duration)
                .into_iter()
                .filter(|w| w[1] <= duration + 1e-9)
                .collect(),
        };
        let recovery = match m.recovery_from {
            None => {
                if m.recovery_until.is_some() || m.recovery_band.is_some() {
                    return Err(c.fail(
                        "metrics.recovery_from",
                        "(absent)",
                        "a time in [0, duration) when recovery_until or recovery_band is given",
                    ));
                }
                None
            }
            Some(from) => {
                if !(from.is_finite() && from >= 0.0 && from < duration) {
                    return Err(c.fail("metrics.recovery_from", from, &format!("a time in [0, {duration})")));
                }
                let until = match m.recovery_until {
                    Some(u) => u,
                    None => match file.reference.step_times().into_iter().find(|&t| t > from + RECOVERY_LOOKAHEAD) {
                        Some(t) => (t - RECOVERY_LOOKAHEAD).min(duration),
                        None => duration,
                    },
                };
                if !(until.is_finite() && until > from && until <= duration) {
                    return Err(c.fail("metrics.recovery_until", until, &format!("a time in ({from}, {duration}]")));
                }
                let band = c.positive("metrics.recovery_band", m.recovery_band.unwrap_or(0.5))?;
                Some(Recovery { from, until, band })
            }
        };
        Ok(Self {
            name: file.name.clone().unwrap_or_else(|| default_name.to_string()),
            description: file.description.clone(),
            duration,
            control_period: ts,
            integration_step: h,
            seed: file.seed,
            reference: file.reference.clone(),
            airframe: file.airframe,
            uncertainty: file.uncertainty,
            disturbance: file.disturbance,
            noise: file.noise,
            servo: file.servo,
            pfc: file.pfc.clone(),
            ndo: file.ndo,
            sdre: file.sdre,
            iol_eso: file.iol_eso,
            offset_windows,
            recovery,
            file,
        })
    }

    /// The number of control periods simulated.
    pub fn steps(&self) -> usize {
        (self.duration / self.control_period).round() as usize
    }

    /// RK4 sub-steps per control period.
    pub fn substeps(&self) -> usize {
        (self.control_period / self.integration_step).round().max(1.0) as usize
    }

    /// The nominal airframe (what the controllers know).
    pub fn nominal_airframe(&self) -> Airframe {
        Airframe::new(self.airframe)
    }

    /// The truth plant.
    pub fn plant(&self) -> Plant {
        Plant::new(self.nominal_airframe(), self.uncertainty, self.disturbance, self.servo)
    }

    /// The core PFC parameters.
    pub fn pfc_params(&self) -> PfcParams {
        PfcParams {
            ts: self.control_period,
            rise_time: self.pfc.rise_time,
            coincidence: CoincidencePoints::new(&self.pfc.coincidence).unwrap_or_default(),
            base_functions: BaseFunctions::from_count(self.pfc.base_functions).unwrap_or_default(),
            u_limit: self.servo.command_limit,
        }
    }

    /// The core NDO parameters.
    pub fn ndo_params(&self) -> NdoParams {
        NdoParams { gains: self.ndo.gains, ts: self.control_period }
    }

    /// The core SDRE parameters.
    pub fn sdre_params(&self) -> rpfc_core::control::SdreParams {
        rpfc_core::control::SdreParams {
            q: self.sdre.q,
            r: self.sdre.r,
            u_limit: self.servo.command_limit,
            warm_start: self.sdre.warm_start,
        }
    }

    /// The core IOL + ESO parameters.
    pub fn iol_eso_params(&self) -> rpfc_core::control::IolEsoParams {
        rpfc_core::control::IolEsoParams {
            ts: self.control_period,
            control_bandwidth: self.iol_eso.control_bandwidth,
            observer_bandwidth: self.iol_eso.observer_bandwidth,
            prefilter_bandwidth: self.iol_eso.prefilter_bandwidth,
            anti_windup: self.iol_eso.anti_windup,
            u_limit: self.servo.command_limit,
        }
    }

    /// The scenario as TOML (the validated file, all defaults filled in).
    pub fn to_toml(&self) -> String {
        toml::to_string(&self.file).unwrap_or_default()
    }
}

fn validate_reference(c: &Checker, r: &ReferenceSignal) -> Result<(), ScenarioError> {
    match r {
        ReferenceSignal::Eq27 | ReferenceSignal::Eq28 => Ok(()),
        ReferenceSignal::Constant { value } => c.finite("reference.value", *value).map(|_| ()),
        ReferenceSignal::Step { initial, final_value, time } => {
            c.finite("reference.initial", *initial)?;
            c.finite("reference.final", *final_value)?;
            c.non_negative("reference.time", *time).map(|_| ())
        }
        ReferenceSignal::Sine { amplitude, frequency, phase, offset, start } => {
            c.finite("reference.amplitude", *amplitude)?;
            c.non_negative("reference.frequency", *frequency)?;
            c.finite("reference.phase", *phase)?;
            c.finite("reference.offset", *offset)?;
            c.non_negative("reference.start", *start).map(|_| ())
        }
        ReferenceSignal::Table { points, .. } => {
            if points.is_empty() {
                return Err(c.fail("reference.points", "[]", "at least one [t, value] point"));
            }
            let mut last = f64::NEG_INFINITY;
            for (i, p) in points.iter().enumerate() {
                let field = format!("reference.points[{i}]");
                if !(p[0].is_finite() && p[1].is_finite()) {
                    return Err(c.fail(&field, format!("{p:?}"), "finite [t, value]"));
                }
                if p[0] <= last {
                    return Err(c.fail(&field, format!("{p:?}"), "times strictly increasing"));
                }
                last = p[0];
            }
            Ok(())
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn presets_load() {
        for name in presets::names() {
            let s = Scenario::load(name).unwrap();
            assert_eq!(s.name, name);
            assert_eq!(s.steps(), 1000);
            assert_eq!(s.substeps(), 10);
        }
        let fig4 = Scenario::load("fig4").unwrap();
        assert_eq!(fig4.noise.alpha, 0.1);
        assert_eq!(fig4.uncertainty.tau, 0.1);
        let fig7 = Scenario::load("fig7").unwrap();
        assert_eq!(fig7.disturbance.d2, -232.0);
        assert_eq!(fig7.recovery, Some(Recovery { from: 2.0, until: 3.9, band: 0.5 }));
    }

    #[test]
    fn rejects_unknown_keys_and_bad_values() {
        let e = Scenario::from_toml("durations = 3", "t", "t").unwrap_err();
        assert!(e.to_string().contains("unknown field `durations`"), "{e}");
        let e = Scenario::from_toml("[noise]\nalpha = -1", "t", "t").unwrap_err();
        assert!(e.to_string().contains("noise.alpha = -1"), "{e}");
        let e = Scenario::from_toml("integration_step = 0.003", "t", "t").unwrap_err();
        assert!(e.to_string().contains("integration_step"), "{e}");
        let e = Scenario::from_toml("[reference]\nkind = \"sine\"\namplitude = 1\nfrequency = 1\nfoo = 2", "t", "t")
            .unwrap_err();
        assert!(e.to_string().contains("foo"), "{e}");
        assert!(matches!(Scenario::load("fig9"), Err(ScenarioError::Unknown { .. })));
    }

    #[test]
    fn default_offset_windows_fit_the_run() {
        let s = Scenario::from_toml("duration = 4.0", "t", "t").unwrap();
        assert_eq!(s.offset_windows, vec![[1.5, 1.9], [3.5, 3.9]]);
        let s = Scenario::from_toml("duration = 1.0", "t", "t").unwrap();
        assert!(s.offset_windows.is_empty());
        let s = Scenario::from_toml("[reference]\nkind = \"step\"\nfinal = 5.0\ntime = 1.0", "t", "t").unwrap();
        assert_eq!(s.offset_windows, vec![[0.5, 0.9], [9.5, 10.0]]);
    }

    #[test]
    fn round_trip_toml() {
        let s = Scenario::load("fig6").unwrap();
        let again = Scenario::from_toml(&s.to_toml(), "rt", "fig6").unwrap();
        assert_eq!(again.file, s.file);
    }
}
