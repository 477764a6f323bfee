//! Scenarios: everything one simulation needs, read from TOML and validated once, and the
//! world's types built from them (the plant, the hardware, the controllers' parameters).
//! It may import the bottom helpers ([`crate::text`], [`crate::de`]) and the world
//! ([`crate::plant`], [`crate::sensor`], [`crate::reference`], [`crate::hardware`], which
//! own their settings types); nothing above it.
//!
//! A scenario is a TOML file (see `scenarios/*.toml` and `docs/scenario-format.md` for
//! every key, its unit and default) or the name of a built-in preset (`nominal`, `fig2`
//! ... `fig7`, `climb`: the same files, compiled into the binary).
//!
//! ```
//! use rpfc_sim::scenario::Scenario;
//! let s = Scenario::from_toml("duration = 4.0\n[noise]\nalpha = 0.1", "my.toml", "mine").unwrap();
//! assert_eq!((s.name.as_str(), s.steps(), s.noise.alpha), ("mine", 400, 0.1));
//! let err = Scenario::from_toml("[noise]\nalpha = -1.0", "my.toml", "mine").unwrap_err();
//! assert_eq!(err.to_string(), "scenario my.toml: noise.alpha = -1: expected a number in [0, 10] deg");
//! let err = Scenario::from_toml("duration = 4.0\n[ndo]\ngains = [1, 2, 3, 4]", "my.toml", "mine").unwrap_err();
//! assert_eq!(
//!     err.to_string(),
//!     "scenario my.toml: line 3, column 9: ndo.gains: expected exactly 3 numbers [l_alpha, l_q, l_delta], found 4 elements"
//! );
//! ```
//!
//! [`ScenarioFile`] mirrors the file; [`Scenario::validate`] checks every field (finite,
//! within its documented physical range) and reports the first bad one with its name,
//! the value given and what is accepted. Every input is bounded, so that no input can
//! put a number that is not finite into a run's output.
//!
//! Errors are one line ([`ScenarioError`]): parse errors give `line L, column C:` and
//! toml's message without its excerpt of the input, control characters are escaped, and
//! files larger than [`MAX_FILE_BYTES`] are refused unread.

mod checker;
mod error;
pub(crate) mod file;
pub mod flight;
pub mod grid;
pub mod presets;
pub mod replace;
mod settings;
mod validate_hardware;
mod world;

use checker::{Checker, B};
use error::{clip, line_column, num, parse_error, MAX_MESSAGE_CHARS, MAX_VALUE_CHARS};
pub use error::{escape_controls, ScenarioError};
pub use settings::{
    IolEsoSettings, LoopSettings, MetricsSettings, NdoSettings, Noise, PfcSettings, Recovery, SdreSettings,
};

pub use file::ScenarioFile;

use std::path::Path;

use rpfc_core::control::{BaseFunctions, CoincidencePoints, PfcParams};
use rpfc_core::observer::NdoParams;
use rpfc_core::{Airframe, AirframeParams};
use serde::{Deserialize, Serialize};

use crate::hardware::flight::FlightPlan;
use crate::hardware::settings::{DisturbanceSignal, Gust, SensorSettings};
use crate::plant::{Disturbance, Plant, ServoLimits, Uncertainty};
use crate::reference::ReferenceSignal;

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
    /// Whether the controllers may read the command ahead (`[reference] preview`,
    /// default true, the paper's setting; false: each sees the command only up to now).
    pub preview: bool,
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
    /// The plant-input perturbation (`[loop]`).
    pub loop_settings: LoopSettings,
    /// The sensors (`[sensor.*]`).
    pub sensor: SensorSettings,
    /// The time-varying parts of the disturbances, `[d1, d2, d3]` (added to the constants
    /// of [`disturbance`](Self::disturbance), which are 0 on those channels).
    pub disturbance_signals: [Option<DisturbanceSignal>; 3],
    /// A vertical gust.
    pub gust: Option<Gust>,
    /// The flight condition from the atmosphere and the air data (`[flight]`,
    /// `[sensor.mach]`, `[sensor.altitude]`), if any: then `airframe` is the condition at
    /// `t = 0` and the controllers are scheduled (see [`crate::hardware::flight`]).
    pub flight: Option<FlightPlan>,
    /// The file as read (validated), for reproducibility.
    pub file: ScenarioFile,
}

/// How long before a command step the default recovery segment ends (s).
pub const RECOVERY_LOOKAHEAD: f64 = 0.1;

/// Largest number of RK4 steps per control period.
pub const MAX_SUBSTEPS: f64 = 10_000.0;

/// Largest number of control steps a scenario may ask for (implied by
/// [`MAX_RK4_STEPS`], as `integration_step <= control_period`).
pub const MAX_STEPS: f64 = 10_000_000.0;

/// Largest number of RK4 steps of a whole run (`duration / integration_step`).
pub const MAX_RK4_STEPS: f64 = 10_000_000.0;

/// Longest run (s).
pub const MAX_DURATION: f64 = 3600.0;

/// Shortest and longest control period (s). Times are recorded rounded to 1 ns, so a
/// much shorter period would repeat them.
pub const CONTROL_PERIOD_RANGE: [f64; 2] = [1e-4, 1.0];

/// Largest scenario file read (bytes): 16 MiB.
pub const MAX_FILE_BYTES: u64 = 16 << 20;

/// Longest scenario name (characters).
pub const MAX_NAME_CHARS: usize = 200;

/// THE name rule (every scenario name, however it comes in; a campaign's manifest too):
/// 1 to [`MAX_NAME_CHARS`] characters, none of them a control, bidirectional or invisible
/// format character ([`crate::text::is_hazard`]: a name is printed to terminals), and not
/// starting with `=`, `+`, `-` or `@` (a spreadsheet opening a CSV rpfc wrote would run
/// such a cell as a formula; tab and CR are control characters). Returns what is
/// expected when `name` breaks it.
pub fn name_problem(name: &str) -> Option<&'static str> {
    let n = name.chars().count();
    if n == 0 || n > MAX_NAME_CHARS {
        Some("a name of 1 to 200 characters")
    } else if name.chars().any(crate::text::is_hazard) {
        Some("a name without control, bidirectional or invisible characters (one line)")
    } else if name.starts_with(['=', '+', '-', '@']) {
        Some("a name that does not start with =, +, - or @ (a spreadsheet would run such a CSV cell as a formula)")
    } else {
        None
    }
}

/// Largest |angle| of any reference value (deg).
const MAX_ANGLE: f64 = 90.0;
/// Largest reference time (s).
const MAX_REFERENCE_TIME: f64 = 1e6;

/// What `spec` names, for [`Scenario::load`].
fn is_explicit_path(spec: &str) -> bool {
    spec.chars().any(std::path::is_separator) || spec.ends_with(".toml")
}

/// Read at most [`MAX_FILE_BYTES`] of a file as UTF-8 text; `origin` names it in errors.
fn read_limited(path: &Path, origin: &str) -> Result<String, ScenarioError> {
    use std::io::Read;
    let io = |e: std::io::Error| ScenarioError::Io { path: origin.to_string(), message: e.to_string() };
    // without blocking: a FIFO or a device is refused at once, checked on the descriptor
    let (file, len) = match crate::de::open_regular(path, MAX_FILE_BYTES) {
        Ok(x) => x,
        Err(crate::de::InputError::TooLarge { size, .. }) => {
            return Err(ScenarioError::TooLarge { origin: origin.to_string(), bytes: size, at_least: false })
        }
        Err(crate::de::InputError::Io(e)) => return Err(io(e)),
        Err(e) => return Err(ScenarioError::Io { path: origin.to_string(), message: e.to_string() }),
    };
    let mut bytes = Vec::with_capacity(len as usize);
    let mut file = file;
    file.read_to_end(&mut bytes).map_err(io)?;
    if bytes.len() as u64 > MAX_FILE_BYTES {
        return Err(ScenarioError::TooLarge { origin: origin.to_string(), bytes: bytes.len() as u64, at_least: true });
    }
    String::from_utf8(bytes).map_err(|e| {
        let at = e.utf8_error().valid_up_to();
        let valid = std::str::from_utf8(&e.as_bytes()[..at]).unwrap_or_default();
        let (line, column) = line_column(valid, at);
        ScenarioError::Parse {
            origin: origin.to_string(),
            message: format!("line {line}, column {column}: not UTF-8 text (invalid byte at offset {at})"),
        }
    })
}

impl Scenario {
    /// Load a preset by name, or a TOML file by path.
    ///
    /// A `spec` with a path separator or ending in `.toml` is always a file. A preset
    /// name that is also a file in the current directory is refused
    /// ([`ScenarioError::Ambiguous`]): write `./fig4` for the file. Files larger than
    /// [`MAX_FILE_BYTES`] are refused without being read.
    pub fn load(spec: &str) -> Result<Self, ScenarioError> {
        Self::load_in(spec, None)
    }

    /// [`Scenario::load`] with relative paths resolved in `dir` (`None`: the current
    /// directory); messages name `spec` as given.
    fn load_in(spec: &str, dir: Option<&Path>) -> Result<Self, ScenarioError> {
        let path = match dir {
            Some(d) => d.join(spec),
            None => Path::new(spec).to_path_buf(),
        };
        if !is_explicit_path(spec) {
            if let Some(text) = presets::get(spec) {
                if path.is_file() {
                    return Err(ScenarioError::Ambiguous { name: spec.to_string() });
                }
                return Self::from_toml(text, spec, spec);
            }
        }
        if path.is_file() {
            let text = read_limited(&path, spec)?;
            if text.trim().is_empty() {
                // an empty file is most likely a failed write (`show-run ... > x.toml` on a
                // full disk), not a wish for every default: say so
                return Err(ScenarioError::Io {
                    path: escape_controls(spec).into_owned(),
                    message: "the file is empty (write at least one key, e.g. `duration = 10`, or give a preset)"
                        .into(),
                });
            }
            let stem = path.file_stem().map(|s| s.to_string_lossy()).unwrap_or_else(|| "scenario".into());
            let stem = clip(&escape_controls(&stem), MAX_NAME_CHARS);
            return Self::from_toml(&text, spec, &stem);
        }
        if std::fs::metadata(&path).is_ok() {
            return Err(ScenarioError::Io {
                path: escape_controls(spec).into_owned(),
                message: "it exists but is not a regular file (a directory, device or pipe)".into(),
            });
        }
        Err(ScenarioError::Unknown { name: spec.to_string(), available: presets::names().join(", ") })
    }

    /// Parse and validate TOML text. `origin` names it in errors; `default_name` is used
    /// when the file has no `name`.
    pub fn from_toml(text: &str, origin: &str, default_name: &str) -> Result<Self, ScenarioError> {
        let file: ScenarioFile = toml::from_str(text).map_err(|e| parse_error(text, origin, &e))?;
        Self::validate(file, origin, default_name)
    }

    /// Validate a parsed file. The first field outside its documented range is reported
    /// (see [`ScenarioFile`] and `docs/scenario-format.md` for every range); the stored file gets the
    /// defaults filled in (`integration_step`).
    pub fn validate(mut file: ScenarioFile, origin: &str, default_name: &str) -> Result<Self, ScenarioError> {
        let c = Checker { origin };
        // the one name rule, for every way a name comes in (the file's `name`, a file's
        // stem, a preset, Python's `from_toml(name=...)`)
        let name = file.name.clone().unwrap_or_else(|| default_name.to_string());
        if let Some(expected) = name_problem(&name) {
            let chars = name.chars().count();
            let from_file = if file.name.is_none() { ", from the file's name: set a `name` key" } else { "" };
            // its first 40 characters, escaped, and how many it has
            let head: String = name.chars().take(40).collect();
            let more = if chars > 40 { "..." } else { "" };
            let value = format!("\"{}{more}\" ({chars} characters{from_file})", crate::text::escape_controls(&head));
            return Err(c.fail("name", value, expected));
        }
        c.label("description", &file.description, usize::MAX)?;
        let [ts_min, ts_max] = CONTROL_PERIOD_RANGE;
        let ts = c.range("control_period", file.control_period, B::In(ts_min), B::In(ts_max), "s")?;
        let duration = file.duration;
        if !(duration.is_finite() && duration >= ts && duration <= MAX_DURATION) {
            return Err(c.fail(
                "duration",
                num(duration),
                &format!("a number in [control_period = {}, {}] s", num(ts), num(MAX_DURATION)),
            ));
        }
        // an error about a value the user never wrote says it is the default
        let (h, h_field) = match file.integration_step {
            Some(h) => (h, "integration_step".to_string()),
            None => (
                file::DEFAULT_INTEGRATION_STEP,
                format!("integration_step (default {})", num(file::DEFAULT_INTEGRATION_STEP)),
            ),
        };
        if !(h.is_finite() && h > 0.0) {
            return Err(c.fail(&h_field, num(h), "a number > 0 s"));
        }
        if h > ts {
            return Err(c.fail(&h_field, num(h), &format!("at most control_period ({} s)", num(ts))));
        }
        let ratio = ts / h;
        if (ratio - ratio.round()).abs() > 1e-9 * ratio {
            return Err(c.fail(
                &h_field,
                num(h),
                &format!("a whole fraction of control_period = {} (control_period / integration_step = {ratio} is not an integer)", num(ts)),
            ));
        }
        if ratio > MAX_SUBSTEPS {
            return Err(c.fail(
                &h_field,
                num(h),
                &format!(
                    "at most {MAX_SUBSTEPS} RK4 steps per control period (integration_step >= {})",
                    num(ts / MAX_SUBSTEPS)
                ),
            ));
        }
        if duration / h > MAX_RK4_STEPS {
            return Err(c.fail(
                "duration",
                num(duration),
                &format!(
                    "at most {} RK4 steps of {h_field} = {} s: duration <= {} s",
                    num(MAX_RK4_STEPS),
                    num(h),
                    num(MAX_RK4_STEPS * h)
                ),
            ));
        }
        file.integration_step = Some(h);
        validate_reference(&c, &file.reference.signal)?;
        let a = &file.airframe.params;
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
            c.within(field, v, 1e6, "")?;
        }
        for (field, v, max, unit) in [
            ("airframe.s", a.s, 1e9, "m^2"),
            ("airframe.d", a.d, 1e9, "m"),
            ("airframe.mass", a.mass, 1e9, "kg"),
            ("airframe.iyy", a.iyy, 1e9, "kg m^2"),
            ("airframe.tau", a.tau, 1e9, "s"),
            ("airframe.v", a.v, 1e4, "m/s"),
            ("airframe.rho", a.rho, 10.0, "kg/m^3"),
            ("airframe.mach", a.mach, 20.0, ""),
        ] {
            c.positive(field, v, max, unit)?;
        }
        // the derived coefficients of eq (2) must be finite and non-zero too (e.g. a
        // subnormal tau or mass would make them infinite)
        let af = Airframe::new(file.airframe.params);
        for (what, v) in [
            ("K1 = 180 Q S / (pi m V)", af.k1()),
            ("K2 = 180 Q S d / (pi Iyy)", af.k2()),
            ("b2 = K2 d_m", af.b2()),
            ("1 / tau", 1.0 / af.tau()),
        ] {
            if !v.is_finite() || v == 0.0 {
                return Err(c.fail(
                    "airframe",
                    format!("{what} = {}", num(v)),
                    "parameters whose derived coefficients are finite and non-zero",
                ));
            }
        }
        let (airframe, flight) = match flight::validate_flight(&c, &mut file)? {
            Some((design, plan)) => {
                flight::check_plan_coefficients(&c, &file.airframe.params, &plan)?;
                (design, Some(plan))
            }
            None => (file.airframe.params, None),
        };
        let u = &file.uncertainty;
        c.fraction("uncertainty.f1", u.f1)?;
        c.fraction("uncertainty.b1", u.b1)?;
        c.fraction("uncertainty.f2", u.f2)?;
        c.fraction("uncertainty.b2", u.b2)?;
        c.fraction("uncertainty.tau", u.tau)?;
        validate_hardware::disturbances(&c, &file.disturbance, duration)?;
        let n = &file.noise;
        c.range("noise.alpha", n.alpha, B::In(0.0), B::In(10.0), "deg")?;
        c.range("noise.q", n.q, B::In(0.0), B::In(10.0), "deg/s")?;
        c.range("noise.delta", n.delta, B::In(0.0), B::In(10.0), "deg")?;
        if let Some(v) = n.iol_eso_alpha {
            c.range("noise.iol_eso_alpha", v, B::In(0.0), B::In(10.0), "deg")?;
        }
        let s = &file.servo;
        c.positive("servo.position_limit", s.position_limit, 90.0, "deg")?;
        c.positive("servo.rate_limit", s.rate_limit, 1e5, "deg/s")?;
        c.positive("servo.command_limit", s.command_limit, 90.0, "deg")?;
        validate_hardware::servo(&c, s, h, file.uncertainty.tau)?;
        validate_hardware::sensors(&c, &file.sensor, duration)?;
        let gust = match &file.gust {
            Some(g) => {
                let altitude = flight.as_ref().and_then(|p| p.points().first()).map(|p| p[2]);
                let g = g.resolve(altitude).map_err(|(field, value, expected)| c.fail(field, value, expected))?;
                validate_hardware::gust(&c, &g)?;
                Some(g)
            }
            None => None,
        };
        let p = &file.pfc;
        let fl = flight.is_some();
        flight::check_scheduled(&c, "pfc.rise_time", &p.rise_time, 100.0, "s", fl)?;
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
        let max_delay = rpfc_core::control::MAX_DELAY_PERIODS as f64 * ts;
        c.range("pfc.model_delay", p.model_delay, B::In(0.0), B::In(max_delay), "s (8 control periods)")?;
        let vector = |field: &str, v: &grid::ScheduledVec, max: f64, unit: &str| match v {
            grid::ScheduledVec::Value(v) => {
                for (i, g) in v.iter().enumerate() {
                    c.positive(&format!("{field}[{i}]"), *g, max, unit)?;
                }
                Ok(())
            }
            grid::ScheduledVec::Grid(g) => grid::check_grid(&c, field, g, 3, max, unit, fl),
        };
        vector("ndo.gains", &file.ndo.gains, 1e4, "1/s")?;
        vector("sdre.q", &file.sdre.q, 1e12, "")?;
        flight::check_scheduled(&c, "sdre.r", &file.sdre.r, 1e12, "", fl)?;
        let io = &file.iol_eso;
        flight::check_scheduled(&c, "iol_eso.control_bandwidth", &io.control_bandwidth, 1e4, "rad/s", fl)?;
        flight::check_scheduled(&c, "iol_eso.observer_bandwidth", &io.observer_bandwidth, 1e4, "rad/s", fl)?;
        flight::check_scheduled(&c, "iol_eso.prefilter_bandwidth", &io.prefilter_bandwidth, 1e4, "rad/s", fl)?;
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
                            &format!("[t0, t1] with 0 <= t0 < t1 <= duration ({})", num(duration)),
                        ));
                    }
                }
                w.clone()
            }
            // the reference's default windows that fit in the run
            None => file
                .reference
                .signal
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
                    return Err(c.fail(
                        "metrics.recovery_from",
                        num(from),
                        &format!("a time in [0, {})", num(duration)),
                    ));
                }
                let until = match m.recovery_until {
                    Some(u) => u,
                    None => {
                        match file.reference.signal.step_times().into_iter().find(|&t| t > from + RECOVERY_LOOKAHEAD) {
                            Some(t) => (t - RECOVERY_LOOKAHEAD).min(duration),
                            None => duration,
                        }
                    }
                };
                if !(until.is_finite() && until > from && until <= duration) {
                    return Err(c.fail(
                        "metrics.recovery_until",
                        num(until),
                        &format!("a time in ({}, {}]", num(from), num(duration)),
                    ));
                }
                let band = c.positive("metrics.recovery_band", m.recovery_band.unwrap_or(0.5), 180.0, "deg")?;
                Some(Recovery { from, until, band })
            }
        };
        let lp = file.loop_settings;
        c.positive("loop.input_gain", lp.input_gain, 100.0, "")?;
        c.range("loop.input_delay", lp.input_delay, B::In(0.0), B::In(1.0), "s")?;
        Ok(Self {
            name,
            description: file.description.clone(),
            duration,
            control_period: ts,
            integration_step: h,
            seed: file.seed,
            reference: file.reference.signal.clone(),
            preview: file.reference.preview(),
            airframe,
            uncertainty: file.uncertainty,
            disturbance: file.disturbance.constants(),
            disturbance_signals: file.disturbance.signals(),
            sensor: file.sensor.clone(),
            gust,
            noise: file.noise,
            servo: file.servo,
            pfc: file.pfc.clone(),
            ndo: file.ndo.clone(),
            sdre: file.sdre.clone(),
            iol_eso: file.iol_eso.clone(),
            offset_windows,
            recovery,
            loop_settings: lp,
            flight,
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
            rise_time: {
                let (m, h) = self.design_condition();
                self.pfc.rise_time.at(m, h)
            },
            coincidence: CoincidencePoints::new(&self.pfc.coincidence).unwrap_or_default(),
            base_functions: BaseFunctions::from_count(self.pfc.base_functions).unwrap_or_default(),
            u_limit: self.servo.command_limit,
            model_delay: self.pfc.model_delay,
        }
    }

    /// The core NDO parameters.
    pub fn ndo_params(&self) -> NdoParams {
        let (m, h) = self.design_condition();
        NdoParams { gains: self.ndo.gains.at(m, h), ts: self.control_period }
    }

    /// The core SDRE parameters.
    pub fn sdre_params(&self) -> rpfc_core::control::SdreParams {
        let (m, h) = self.design_condition();
        rpfc_core::control::SdreParams {
            q: self.sdre.q.at(m, h),
            r: self.sdre.r.at(m, h),
            u_limit: self.servo.command_limit,
            warm_start: self.sdre.warm_start,
        }
    }

    /// The core IOL + ESO parameters.
    pub fn iol_eso_params(&self) -> rpfc_core::control::IolEsoParams {
        let (m, h) = self.design_condition();
        rpfc_core::control::IolEsoParams {
            ts: self.control_period,
            control_bandwidth: self.iol_eso.control_bandwidth.at(m, h),
            observer_bandwidth: self.iol_eso.observer_bandwidth.at(m, h),
            prefilter_bandwidth: self.iol_eso.prefilter_bandwidth.at(m, h),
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
    let time = |field: &str, v: f64| c.range(field, v, B::In(0.0), B::In(MAX_REFERENCE_TIME), "s").map(|_| ());
    match r {
        ReferenceSignal::Eq27 | ReferenceSignal::Eq28 => Ok(()),
        ReferenceSignal::Constant { value } => c.within("reference.value", *value, MAX_ANGLE, "deg").map(|_| ()),
        ReferenceSignal::Step { initial, final_value, time: t } => {
            c.within("reference.initial", *initial, MAX_ANGLE, "deg")?;
            c.within("reference.final", *final_value, MAX_ANGLE, "deg")?;
            time("reference.time", *t)
        }
        ReferenceSignal::Sine { amplitude, frequency, phase, offset, start } => {
            c.within("reference.amplitude", *amplitude, MAX_ANGLE, "deg")?;
            c.within("reference.offset", *offset, MAX_ANGLE, "deg")?;
            if amplitude.abs() + offset.abs() > MAX_ANGLE {
                return Err(c.fail(
                    "reference.amplitude",
                    num(*amplitude),
                    &format!("|offset| + |amplitude| <= {} deg (offset = {})", num(MAX_ANGLE), num(*offset)),
                ));
            }
            c.range("reference.frequency", *frequency, B::In(0.0), B::In(1000.0), "Hz")?;
            c.within("reference.phase", *phase, 1e6, "rad")?;
            time("reference.start", *start)
        }
        ReferenceSignal::Table { points, .. } => {
            if points.is_empty() {
                return Err(c.fail("reference.points", "[]", "at least one [t, value] point"));
            }
            let mut last = f64::NEG_INFINITY;
            for (i, p) in points.iter().enumerate() {
                let field = format!("reference.points[{i}]");
                if !(p[0].is_finite() && p[0] >= 0.0 && p[0] <= MAX_REFERENCE_TIME) {
                    return Err(c.fail(
                        &field,
                        format!("{p:?}"),
                        &format!("[t, value] with t in [0, {}] s", num(MAX_REFERENCE_TIME)),
                    ));
                }
                if !(p[1].is_finite() && p[1].abs() <= MAX_ANGLE) {
                    return Err(c.fail(
                        &field,
                        format!("{p:?}"),
                        &format!("[t, value] with value within ±{} deg", num(MAX_ANGLE)),
                    ));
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
mod tests;
