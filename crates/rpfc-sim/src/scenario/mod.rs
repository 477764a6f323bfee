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
mod validate;
mod validate_hardware;
mod world;

use crate::text::escape_controls;
use checker::{Checker, B};
pub use error::ScenarioError;
use error::{clip, line_column, num, parse_error, MAX_MESSAGE_CHARS, MAX_VALUE_CHARS};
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
        if !is_explicit_path(spec)
            && let Some(text) = presets::get(spec)
        {
            if path.is_file() {
                return Err(ScenarioError::Ambiguous { name: spec.to_string() });
            }
            return Self::from_toml(text, spec, spec);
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

#[cfg(test)]
mod tests;
