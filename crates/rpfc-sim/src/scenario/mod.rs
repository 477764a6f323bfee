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

pub(crate) mod file;
pub mod presets;
pub mod replace;

pub use file::ScenarioFile;

use std::path::Path;

use rpfc_core::control::{BaseFunctions, CoincidencePoints, PfcParams};
use rpfc_core::observer::NdoParams;
use rpfc_core::{Airframe, AirframeParams};
use serde::{Deserialize, Serialize};

use crate::plant::{Disturbance, Plant, ServoLimits, Uncertainty};
use crate::reference::ReferenceSignal;

/// Why a scenario could not be loaded.
///
/// Every message is one line: control characters in it (from a file name, a key or a
/// value) are escaped (`\n`, `\u{1b}`), long values are shortened, and the input text is
/// never echoed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ScenarioError {
    /// The TOML could not be parsed into a scenario (syntax error, unknown key, wrong type).
    Parse {
        /// The file or preset.
        origin: String,
        /// Where (`line L, column C: `, when known) and the parser's message, one line.
        message: String,
    },
    /// A field has a value outside its accepted range.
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
    Unknown {
        /// What was asked for.
        name: String,
        /// The preset names.
        available: String,
    },
    /// The file exists but could not be read.
    Io {
        /// The path.
        path: String,
        /// The OS error.
        message: String,
    },
    /// The file is larger than [`MAX_FILE_BYTES`]; it was not read.
    TooLarge {
        /// The path.
        origin: String,
        /// Its size in bytes (from its metadata), or how much was read of it.
        bytes: u64,
        /// `bytes` is a lower bound: the file grew, or has no known size.
        at_least: bool,
    },
    /// The name given is both a preset and a file in the current directory.
    Ambiguous {
        /// What was asked for.
        name: String,
    },
}

impl std::fmt::Display for ScenarioError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let line = match self {
            Self::Parse { origin, message } => format!("scenario {origin}: {message}"),
            Self::Invalid { origin, field, value, expected } => {
                format!("scenario {origin}: {field} = {value}: expected {expected}")
            }
            Self::Unknown { name, available } => {
                format!("unknown scenario '{name}': not a preset (available: {available}) and no such file")
            }
            Self::Io { path, message } => format!("cannot read scenario file {path}: {message}"),
            Self::TooLarge { origin, bytes, at_least } => format!(
                "scenario {origin}: file is {}{bytes} bytes: expected at most {} MiB",
                if *at_least { "at least " } else { "" },
                MAX_FILE_BYTES >> 20
            ),
            Self::Ambiguous { name } => format!(
                "'{name}' is both a preset and a file in this directory: write ./{name} for the file, or rename it"
            ),
        };
        f.write_str(&escape_controls(&line))
    }
}

/// `s` with every control character escaped (`\n`, `\t`, `\u{1b}`): nothing in an error
/// message may move the cursor, change colours or start a new line on a terminal.
pub fn escape_controls(s: &str) -> std::borrow::Cow<'_, str> {
    if !s.chars().any(char::is_control) {
        return std::borrow::Cow::Borrowed(s);
    }
    let mut out = String::with_capacity(s.len() + 8);
    for c in s.chars() {
        if c.is_control() {
            out.extend(c.escape_default());
        } else {
            out.push(c);
        }
    }
    std::borrow::Cow::Owned(out)
}

/// At most `max` characters of `s`, with `...` when shortened.
fn clip(s: &str, max: usize) -> String {
    match s.char_indices().nth(max) {
        Some((i, _)) => format!("{}...", &s[..i]),
        None => s.to_string(),
    }
}

/// A number as written in messages: plain for magnitudes in [1e-4, 1e5), else in
/// exponent form (`1e308`, not 309 digits).
fn num(v: f64) -> String {
    let a = v.abs();
    if !v.is_finite() || a == 0.0 || (1e-4..1e5).contains(&a) {
        v.to_string()
    } else {
        format!("{v:e}")
    }
}

/// 1-based line and column (in characters) of byte offset `at` of `text`.
fn line_column(text: &str, at: usize) -> (usize, usize) {
    let mut at = at.min(text.len());
    while !text.is_char_boundary(at) {
        at -= 1;
    }
    let before = &text[..at];
    let line_start = before.rfind('\n').map_or(0, |i| i + 1);
    (before.bytes().filter(|&b| b == b'\n').count() + 1, before[line_start..].chars().count() + 1)
}

/// The parser's error as one line: where, then toml's message without its excerpt of the
/// input (`toml::de::Error`'s `Display` quotes the whole offending line).
fn parse_error(text: &str, origin: &str, e: &toml::de::Error) -> ScenarioError {
    // toml's message is one line; a line break in it comes from the input (a key or a
    // string) and is escaped by `Display`
    let message = clip(&plain_types(e.message().trim()), MAX_MESSAGE_CHARS);
    let message = match e.span() {
        Some(span) => {
            let (line, column) = line_column(text, span.start);
            match field_at(text, span.start) {
                // a value of the wrong type: name the field (unless the message does)
                Some(field) if message.starts_with("invalid") && !message.contains(&field) => {
                    format!("line {line}, column {column}: {field}: {message}")
                }
                _ => format!("line {line}, column {column}: {message}"),
            }
        }
        None => message,
    };
    ScenarioError::Parse { origin: origin.to_string(), message }
}

/// serde's Rust type names in words (`expected f64` -> `expected a number`).
fn plain_types(message: &str) -> String {
    let mut m = message.to_string();
    for (rust, words) in [
        ("expected f64", "expected a number"),
        ("expected u64", "expected a whole number >= 0"),
        ("expected u32", "expected a whole number >= 0"),
        ("expected u16", "expected a whole number >= 0"),
        ("expected a boolean", "expected true or false"),
    ] {
        m = m.replace(rust, words);
    }
    // `expected struct Noise` and the like: a table
    if let Some(i) = m.find("expected struct ") {
        let end = m[i + 16..].find(|c: char| !c.is_alphanumeric()).map_or(m.len(), |j| i + 16 + j);
        m.replace_range(i..end, "expected a table");
    }
    m
}

/// The dotted key (`noise.alpha`) whose value holds byte `offset` of `text`: the key of
/// that line's `key = value`, under the last `[table]` header above it.
fn field_at(text: &str, offset: usize) -> Option<String> {
    let offset = offset.min(text.len());
    let start = text[..offset].rfind('\n').map_or(0, |i| i + 1);
    let line = text[start..].lines().next().unwrap_or("");
    let key = line.split_once('=').map(|(k, _)| k.trim().trim_matches('"').to_string())?;
    if key.is_empty() || key.starts_with('[') || key.starts_with('#') || offset < start + line.find('=')? {
        return None;
    }
    let table = text[..start]
        .lines()
        .rev()
        .map(str::trim)
        .find(|l| l.starts_with('[') && !l.starts_with("[["))
        .map(|l| l.trim_start_matches('[').split(']').next().unwrap_or("").trim().to_string());
    let dotted = match table {
        Some(t) if !t.is_empty() => format!("{t}.{key}"),
        _ => key,
    };
    Some(escape_controls(&dotted).into_owned())
}

/// Longest parser message kept in an error (characters).
const MAX_MESSAGE_CHARS: usize = 400;

/// Longest value kept in an error (characters).
const MAX_VALUE_CHARS: usize = 120;

/// Measurement noise: standard deviations of zero-mean Gaussian white noise, one sample
/// per control period.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Noise {
    /// On alpha (deg), in [0, 10]. The paper: 0.1.
    pub alpha: f64,
    /// On q (deg/s), in [0, 10]. The paper: 1.
    pub q: f64,
    /// On delta (deg), in [0, 10]. The paper: 0.1.
    pub delta: f64,
    /// The paper's exception: the alpha noise IOL + ESO gets instead of `alpha` (deg),
    /// in [0, 10]. The paper: 0.01. Absent: IOL + ESO gets the same noise as the others.
    pub iol_eso_alpha: Option<f64>,
    /// Which noise stream of the seed a run draws from (default 0). `rpfc campaign
    /// show-run` writes the campaign run's stream here, so that `rpfc run` flies exactly
    /// that run's noise. Not written when 0.
    #[serde(skip_serializing_if = "is_zero")]
    pub stream: u64,
}

fn is_zero(v: &u64) -> bool {
    *v == 0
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
    /// Settling time of the reference trajectory T_r (s), in (0, 100]. The paper: 0.2.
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
    /// Observer gains `[l_alpha, l_q, l_delta]` (1/s): exactly 3, each in (0, 1e4]. The
    /// paper: [20, 30, 40].
    #[serde(deserialize_with = "file::ndo_gains")]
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
    /// State weights `Q = diag(q)`: exactly 3, each in (0, 1e12]. The paper: [100, 4, 1].
    #[serde(deserialize_with = "file::sdre_q")]
    pub q: [f64; 3],
    /// Input weight `R`, in (0, 1e12]. The paper: 10.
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
    /// Tracking-error bandwidth ω_c (rad/s), in (0, 1e4]. The paper: "10".
    pub control_bandwidth: f64,
    /// ESO bandwidth ω_o (rad/s), in (0, 1e4]. The paper: "100".
    pub observer_bandwidth: f64,
    /// Reference prefilter bandwidth ω_f (rad/s), in (0, 1e4]. Default 20.
    pub prefilter_bandwidth: f64,
    /// Anti-windup by reference re-initialization. Default true.
    pub anti_windup: bool,
}

impl Default for IolEsoSettings {
    fn default() -> Self {
        Self { control_bandwidth: 10.0, observer_bandwidth: 100.0, prefilter_bandwidth: 20.0, anti_windup: true }
    }
}

/// A perturbation of the loop at the plant input, for checking stability margins on the
/// nonlinear loop: the truth plant receives `input_gain * u(t - input_delay)` instead of
/// the controller's command `u(t)` (before `t = 0` the command is the one the run starts
/// from: 0 from rest). The controllers do not know: an NDO still uses its own `u`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LoopSettings {
    /// Gain on the plant input (-), in (0, 100]. Default 1.
    pub input_gain: f64,
    /// Delay of the plant input (s), in [0, 1], a whole multiple of `integration_step`.
    /// Default 0.
    pub input_delay: f64,
}

impl Default for LoopSettings {
    fn default() -> Self {
        Self { input_gain: 1.0, input_delay: 0.0 }
    }
}

impl LoopSettings {
    /// Gain 1 and no delay: the plant receives the command itself.
    pub fn is_default(&self) -> bool {
        *self == Self::default()
    }

    /// The delay in RK4 steps of length `h` (s).
    pub fn delay_steps(&self, h: f64) -> usize {
        (self.input_delay / h).round().max(0.0) as usize
    }
}

/// Metric settings.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MetricsSettings {
    /// Steady-offset windows `[[t0, t1], ...]` (s), each exactly two times with
    /// `0 <= t0 < t1 <= duration`. Absent: the reference's default windows (PAPER-NOTES
    /// for eq 27 / 28).
    #[serde(deserialize_with = "file::offset_windows")]
    pub offset_windows: Option<Vec<[f64; 2]>>,
    /// Start of the recovery measurement (s), in [0, duration): the instant the command
    /// comes back within reach after a saturation (eq 28: 2 s). Absent: no recovery time
    /// is computed.
    pub recovery_from: Option<f64>,
    /// End of the recovery segment (s), in (recovery_from, duration]. Absent: 0.1 s before the next command step after
    /// `recovery_from` (predictive controllers read the command ahead and start moving
    /// before the step), or the end of the run.
    pub recovery_until: Option<f64>,
    /// Recovery band (deg), in (0, 180]: recovered once |error| stays within it until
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
    /// The plant-input perturbation (`[loop]`).
    pub loop_settings: LoopSettings,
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

/// Largest |angle| of any reference value (deg).
const MAX_ANGLE: f64 = 90.0;
/// Largest reference time (s).
const MAX_REFERENCE_TIME: f64 = 1e6;

/// A bound of an accepted interval.
#[derive(Clone, Copy)]
enum B {
    /// Included.
    In(f64),
    /// Excluded.
    Ex(f64),
}

struct Checker<'a> {
    origin: &'a str,
}

impl Checker<'_> {
    fn fail(&self, field: &str, value: impl std::fmt::Display, expected: &str) -> ScenarioError {
        ScenarioError::Invalid {
            origin: self.origin.to_string(),
            field: field.to_string(),
            value: clip(&value.to_string(), MAX_VALUE_CHARS),
            expected: expected.to_string(),
        }
    }
    /// `v` finite and within `[lo, hi]` (each bound included or not); `unit` ends the
    /// message.
    fn range(&self, field: &str, v: f64, lo: B, hi: B, unit: &str) -> Result<f64, ScenarioError> {
        let above = match lo {
            B::In(l) => v >= l,
            B::Ex(l) => v > l,
        };
        let below = match hi {
            B::In(h) => v <= h,
            B::Ex(h) => v < h,
        };
        if v.is_finite() && above && below {
            return Ok(v);
        }
        let (open, l) = match lo {
            B::In(l) => ('[', l),
            B::Ex(l) => ('(', l),
        };
        let (close, h) = match hi {
            B::In(h) => (']', h),
            B::Ex(h) => (')', h),
        };
        let unit = if unit.is_empty() { String::new() } else { format!(" {unit}") };
        Err(self.fail(field, num(v), &format!("a number in {open}{}, {}{close}{unit}", num(l), num(h))))
    }
    /// `v` finite with `|v| <= max`.
    fn within(&self, field: &str, v: f64, max: f64, unit: &str) -> Result<f64, ScenarioError> {
        if v.is_finite() && v.abs() <= max {
            Ok(v)
        } else {
            let unit = if unit.is_empty() { String::new() } else { format!(" {unit}") };
            Err(self.fail(field, num(v), &format!("a number within ±{}{unit}", num(max))))
        }
    }
    /// `v` in (0, max].
    fn positive(&self, field: &str, v: f64, max: f64, unit: &str) -> Result<f64, ScenarioError> {
        self.range(field, v, B::Ex(0.0), B::In(max), unit)
    }
    /// A relative uncertainty: in (-1, 10].
    fn fraction(&self, field: &str, v: f64) -> Result<f64, ScenarioError> {
        if v.is_finite() && v > -1.0 && v <= 10.0 {
            Ok(v)
        } else {
            Err(self.fail(field, num(v), "a fraction in (-1, 10] (e.g. 0.3 for +30 %)"))
        }
    }
    /// A label: no control characters, at most `max` characters.
    fn label(&self, field: &str, s: &str, max: usize) -> Result<(), ScenarioError> {
        let n = s.chars().count();
        if n > max {
            return Err(self.fail(
                field,
                format!("{:?} ({n} characters)", clip(s, 40)),
                &format!("at most {max} characters"),
            ));
        }
        if s.chars().any(char::is_control) {
            return Err(self.fail(field, format!("{:?}", clip(s, 60)), "text without control characters (one line)"));
        }
        Ok(())
    }
}

/// What `spec` names, for [`Scenario::load`].
fn is_explicit_path(spec: &str) -> bool {
    spec.chars().any(std::path::is_separator) || spec.ends_with(".toml")
}

/// Read at most [`MAX_FILE_BYTES`] of a file as UTF-8 text; `origin` names it in errors.
fn read_limited(path: &Path, origin: &str) -> Result<String, ScenarioError> {
    use std::io::Read;
    let io = |e: std::io::Error| ScenarioError::Io { path: origin.to_string(), message: e.to_string() };
    let file = std::fs::File::open(path).map_err(io)?;
    let len = file.metadata().map_err(io)?.len();
    if len > MAX_FILE_BYTES {
        return Err(ScenarioError::TooLarge { origin: origin.to_string(), bytes: len, at_least: false });
    }
    let mut bytes = Vec::with_capacity(len as usize);
    file.take(MAX_FILE_BYTES + 1).read_to_end(&mut bytes).map_err(io)?;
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
    /// (see [`ScenarioFile`] and the README for every range); the stored file gets the
    /// defaults filled in (`integration_step`).
    pub fn validate(mut file: ScenarioFile, origin: &str, default_name: &str) -> Result<Self, ScenarioError> {
        let c = Checker { origin };
        if let Some(name) = &file.name {
            c.label("name", name, MAX_NAME_CHARS)?;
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
                    format!("{what} = {}", num(v)),
                    "parameters whose derived coefficients are finite and non-zero",
                ));
            }
        }
        let u = &file.uncertainty;
        c.fraction("uncertainty.f1", u.f1)?;
        c.fraction("uncertainty.b1", u.b1)?;
        c.fraction("uncertainty.f2", u.f2)?;
        c.fraction("uncertainty.b2", u.b2)?;
        c.fraction("uncertainty.tau", u.tau)?;
        let d = &file.disturbance;
        c.within("disturbance.d1", d.d1, 1000.0, "deg/s")?;
        c.within("disturbance.d2", d.d2, 10_000.0, "deg/s²")?;
        c.within("disturbance.d3", d.d3, 1000.0, "deg/s")?;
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
        let p = &file.pfc;
        c.positive("pfc.rise_time", p.rise_time, 100.0, "s")?;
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
            c.positive(&format!("ndo.gains[{i}]"), *g, 1e4, "1/s")?;
        }
        for (i, v) in file.sdre.q.iter().enumerate() {
            c.positive(&format!("sdre.q[{i}]"), *v, 1e12, "")?;
        }
        c.positive("sdre.r", file.sdre.r, 1e12, "")?;
        let io = &file.iol_eso;
        c.positive("iol_eso.control_bandwidth", io.control_bandwidth, 1e4, "rad/s")?;
        c.positive("iol_eso.observer_bandwidth", io.observer_bandwidth, 1e4, "rad/s")?;
        c.positive("iol_eso.prefilter_bandwidth", io.prefilter_bandwidth, 1e4, "rad/s")?;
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
                    None => match file.reference.step_times().into_iter().find(|&t| t > from + RECOVERY_LOOKAHEAD) {
                        Some(t) => (t - RECOVERY_LOOKAHEAD).min(duration),
                        None => duration,
                    },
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
        let steps = lp.input_delay / h;
        if (steps - steps.round()).abs() > 1e-9 * steps.max(1.0) {
            return Err(c.fail(
                "loop.input_delay",
                num(lp.input_delay),
                &format!("a whole multiple of integration_step ({} s)", num(h)),
            ));
        }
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
            loop_settings: lp,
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
    fn loop_table() {
        let s = Scenario::from_toml("[loop]\ninput_gain = 2.5\ninput_delay = 0.007", "t", "t").unwrap();
        assert_eq!((s.loop_settings.input_gain, s.loop_settings.delay_steps(s.integration_step)), (2.5, 7));
        assert!(s.to_toml().contains("[loop]"));
        assert!(!Scenario::load("fig2").unwrap().to_toml().contains("[loop]"), "absent: not written");
        let err = |t: &str| Scenario::from_toml(t, "t", "t").unwrap_err().to_string();
        assert_eq!(
            err("[loop]\ninput_delay = 0.0015"),
            "scenario t: loop.input_delay = 0.0015: expected a whole multiple of integration_step (0.001 s)"
        );
        assert_eq!(err("[loop]\ninput_gain = 0"), "scenario t: loop.input_gain = 0: expected a number in (0, 100]");
        assert_eq!(err("[loop]\ninput_delay = 2"), "scenario t: loop.input_delay = 2: expected a number in [0, 1] s");
        assert!(err("[loop]\ngain = 2").contains("unknown field `gain`"));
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
        // the default integration step is written out, so the file says what was flown
        let s = Scenario::from_toml("duration = 2.0", "rt", "rt").unwrap();
        assert_eq!(s.file.integration_step, Some(file::DEFAULT_INTEGRATION_STEP));
        assert!(s.to_toml().contains("integration_step = 0.001"), "{}", s.to_toml());
        let again = Scenario::from_toml(&s.to_toml(), "rt", "rt").unwrap();
        assert_eq!(again, s);
    }

    /// A unique, empty temporary directory for one test.
    fn temp_dir(test: &str) -> std::path::PathBuf {
        let dir = std::env::temp_dir().join(format!("rpfc-sim-{}-{test}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        dir
    }

    #[test]
    fn parse_errors_are_one_line_with_line_and_column() {
        let e = Scenario::from_toml("duration = 10.0\n\ncontrol_period = \n", "my.toml", "t").unwrap_err();
        assert_eq!(
            e.to_string(),
            "scenario my.toml: line 3, column 18: string values must be quoted, expected literal string"
        );
        // columns count characters, not bytes
        let e = Scenario::from_toml("description = \"é\" durée = 1", "my.toml", "t").unwrap_err();
        assert!(e.to_string().starts_with("scenario my.toml: line 1, column 19: "), "{e}");
        // a huge line is neither echoed nor repeated: the message stays short
        let long = "x".repeat(1 << 20);
        for text in [format!("duration = {long}"), format!("duration = \"{long}\""), format!("{long} = 1")] {
            let msg = Scenario::from_toml(&text, "my.toml", "t").unwrap_err().to_string();
            assert!(msg.len() < 1000 && !msg.contains('\n'), "{} chars: {}", msg.len(), &msg[..200.min(msg.len())]);
            assert!(msg.starts_with("scenario my.toml: line 1, column "), "{msg}");
        }
        // wrong types deep in a table
        let e = Scenario::from_toml("[servo]\nrate_limit = \"fast\"", "my.toml", "t").unwrap_err();
        assert_eq!(
            e.to_string(),
            "scenario my.toml: line 2, column 14: servo.rate_limit: invalid type: string \"fast\", expected a number"
        );
        // top-level keys and tables, and Rust's type names in words
        let e = Scenario::from_toml("duration = \"2\"", "my.toml", "t").unwrap_err();
        assert!(e.to_string().ends_with("duration: invalid type: string \"2\", expected a number"), "{e}");
        let e = Scenario::from_toml("noise = 3", "my.toml", "t").unwrap_err();
        assert!(e.to_string().ends_with("noise: invalid type: integer `3`, expected a table"), "{e}");
    }

    #[test]
    fn fixed_size_arrays_need_exactly_their_length() {
        for (text, expect) in [
            ("[ndo]\ngains = [1, 2, 3, 4]", "line 2, column 9: ndo.gains: expected exactly 3 numbers"),
            ("[sdre]\nq = [1, 2, 3, \"four\"]", "sdre.q: expected exactly 3 numbers [q_alpha, q_q, q_delta], found 4"),
            ("[sdre]\nq = [1, 2]", "sdre.q: expected exactly 3 numbers [q_alpha, q_q, q_delta], found 2"),
            ("[ndo]\ngains = 5", "exactly 3 numbers"),
            (
                "[metrics]\noffset_windows = [[1, 2, 3]]",
                "metrics.offset_windows[0]: expected exactly 2 numbers [t0, t1], found 3",
            ),
            (
                "[metrics]\noffset_windows = [[1]]",
                "metrics.offset_windows[0]: expected exactly 2 numbers [t0, t1], found 1 element",
            ),
            ("[reference]\nkind = \"table\"\npoints = [[0, 1, 2]]", "reference.points[0]: expected exactly 2"),
        ] {
            let e = Scenario::from_toml(text, "t", "t").unwrap_err().to_string();
            assert!(e.contains(expect), "{text}: {e}");
        }
        let s =
            Scenario::from_toml("[ndo]\ngains = [1, 2, 3]\n[metrics]\noffset_windows = [[1, 2]]", "t", "t").unwrap();
        assert_eq!((s.ndo.gains, s.offset_windows), ([1.0, 2.0, 3.0], vec![[1.0, 2.0]]));
    }

    #[test]
    fn paper_references_take_no_other_key() {
        for kind in ["eq27", "eq28"] {
            let e = Scenario::from_toml(&format!("[reference]\nkind = \"{kind}\"\nvalue = 3"), "t", "t").unwrap_err();
            assert!(e.to_string().contains("unknown field `value`"), "{e}");
            assert!(Scenario::from_toml(&format!("[reference]\nkind = \"{kind}\""), "t", "t").is_ok());
        }
    }

    #[test]
    fn timing_is_checked_in_order_and_names_defaults() {
        let err = |text: &str| Scenario::from_toml(text, "t", "t").unwrap_err().to_string();
        assert_eq!(
            err("duration = 0.005"),
            "scenario t: duration = 0.005: expected a number in [control_period = 0.01, 3600] s"
        );
        assert_eq!(
            err("control_period = 1e-10"),
            "scenario t: control_period = 1e-10: expected a number in [0.0001, 1] s"
        );
        // a huge period is reported as itself, not as a problem of the default step
        assert_eq!(err("control_period = 1e6"), "scenario t: control_period = 1e6: expected a number in [0.0001, 1] s");
        assert_eq!(
            err("control_period = 0.0005"),
            "scenario t: integration_step (default 0.001) = 0.001: expected at most control_period (0.0005 s)"
        );
        assert!(err("control_period = 0.0005\nintegration_step = 0.001").contains(": integration_step = 0.001: "));
        let s = Scenario::from_toml("duration = 0.01", "t", "t").unwrap();
        assert_eq!(s.steps(), 1);
    }

    #[test]
    fn files_over_16_mib_are_refused_unread() {
        let dir = temp_dir("big");
        let path = dir.join("big.toml");
        let f = std::fs::File::create(&path).unwrap();
        f.set_len(4 << 30).unwrap(); // sparse: nothing is written
        drop(f);
        let spec = path.to_str().unwrap();
        let e = Scenario::load(spec).unwrap_err();
        assert_eq!(e, ScenarioError::TooLarge { origin: spec.to_string(), bytes: 4 << 30, at_least: false });
        assert_eq!(e.to_string(), format!("scenario {spec}: file is 4294967296 bytes: expected at most 16 MiB"));
        // just at the limit is read (and then rejected by the parser, being all zeros)
        std::fs::File::create(&path).unwrap().set_len(MAX_FILE_BYTES).unwrap();
        assert!(matches!(Scenario::load(spec), Err(ScenarioError::Parse { .. })));
        std::fs::File::create(&path).unwrap().set_len(MAX_FILE_BYTES + 1).unwrap();
        assert!(
            matches!(Scenario::load(spec), Err(ScenarioError::TooLarge { bytes, .. }) if bytes == MAX_FILE_BYTES + 1)
        );
        // not UTF-8: where, without the bytes
        std::fs::write(&path, b"duration = 1.0\nname = \"\xff\"").unwrap();
        let e = Scenario::load(spec).unwrap_err().to_string();
        assert!(e.ends_with(": line 2, column 9: not UTF-8 text (invalid byte at offset 23)"), "{e}");
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn a_preset_name_that_is_also_a_file_is_refused() {
        let dir = temp_dir("shadow");
        let load = |spec: &str| Scenario::load_in(spec, Some(&dir));
        // no such file: the preset
        assert_eq!(load("fig4").unwrap(), Scenario::load("fig4").unwrap());
        std::fs::write(dir.join("fig4"), "duration = 2.0").unwrap();
        let e = load("fig4").unwrap_err();
        assert_eq!(e, ScenarioError::Ambiguous { name: "fig4".into() });
        assert_eq!(
            e.to_string(),
            "'fig4' is both a preset and a file in this directory: write ./fig4 for the file, or rename it"
        );
        let s = load("./fig4").unwrap();
        assert_eq!((s.name.as_str(), s.duration), ("fig4", 2.0));
        // a spec ending in .toml or with a separator is always a file
        assert!(matches!(load("fig4.toml"), Err(ScenarioError::Unknown { .. })));
        std::fs::write(dir.join("fig4.toml"), "duration = 3.0").unwrap();
        assert_eq!(load("fig4.toml").unwrap().duration, 3.0);
        // a directory of that name is not a file
        std::fs::create_dir(dir.join("fig2")).unwrap();
        assert_eq!(load("fig2").unwrap().name, "fig2");
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn control_characters_never_reach_the_terminal() {
        let check = |e: ScenarioError, expect: &str| {
            let msg = e.to_string();
            assert!(!msg.chars().any(char::is_control), "{msg:?}");
            assert!(msg.contains(expect), "{msg}");
        };
        // in the origin, in a key, in a value
        check(
            Scenario::from_toml("durations = 1", "my\u{1b}[2J.toml", "t").unwrap_err(),
            "scenario my\\u{1b}[2J.toml: ",
        );
        check(
            Scenario::from_toml("\"\\u001b]0;x\\u0007\" = 1", "t", "t").unwrap_err(),
            "unknown field `\\u{1b}]0;x\\u{7}`",
        );
        check(
            Scenario::from_toml("[reference]\nkind = \"sq\\nuare\"", "t", "t").unwrap_err(),
            "unknown variant `sq\\nuare`",
        );
        check(ScenarioError::Unknown { name: "a\rb".into(), available: String::new() }, "unknown scenario 'a\\rb'");
        assert_eq!(escape_controls("tab\there\u{7f}"), "tab\\there\\u{7f}");
        assert_eq!(escape_controls("plain ±90 °"), "plain ±90 °");
        // names and descriptions with control characters are refused, long names too
        check(
            Scenario::from_toml("name = \"a\\u001bb\"", "t", "t").unwrap_err(),
            "name = \"a\\u{1b}b\": expected text without control characters",
        );
        check(Scenario::from_toml("description = \"a\\tb\"", "t", "t").unwrap_err(), "description = \"a\\tb\"");
        let long = format!("name = \"{}\"", "é".repeat(201));
        check(Scenario::from_toml(&long, "t", "t").unwrap_err(), "(201 characters): expected at most 200 characters");
        assert!(Scenario::from_toml(&format!("name = \"{}\"", "é".repeat(200)), "t", "t").is_ok());
        // the default name from a file stem is escaped
        let dir = temp_dir("ctl");
        let path = dir.join("odd\u{1b}name.toml");
        std::fs::write(&path, "duration = 1.0").unwrap();
        assert_eq!(Scenario::load(path.to_str().unwrap()).unwrap().name, "odd\\u{1b}name");
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn every_input_is_bounded() {
        let err = |text: &str| Scenario::from_toml(text, "my.toml", "t").unwrap_err().to_string();
        assert_eq!(
            err("[disturbance]\nd2 = 1e308"),
            "scenario my.toml: disturbance.d2 = 1e308: expected a number within ±10000 deg/s²"
        );
        assert!(err("[reference]\nkind = \"sine\"\namplitude = 60\noffset = 40\nfrequency = 1")
            .contains("reference.amplitude = 60: expected |offset| + |amplitude| <= 90 deg (offset = 40)"));
        // the bounds themselves are accepted
        let edge = "duration = 1000.0\ncontrol_period = 1.0\nintegration_step = 0.0001\n\
            [reference]\nkind = \"sine\"\namplitude = 45\noffset = -45\nfrequency = 1000\nphase = -1e6\nstart = 1e6\n\
            [disturbance]\nd1 = 1000\nd2 = -10000\nd3 = -1000\n[uncertainty]\nf1 = 10\ntau = -0.999\n\
            [noise]\nalpha = 10\nq = 10\ndelta = 0\niol_eso_alpha = 10\n\
            [servo]\nposition_limit = 90\ncommand_limit = 90\nrate_limit = 1e5\n\
            [pfc]\nrise_time = 100\n[ndo]\ngains = [1e4, 1e4, 1e4]\n[sdre]\nq = [1e12, 1e12, 1e12]\nr = 1e12\n\
            [iol_eso]\ncontrol_bandwidth = 1e4\nobserver_bandwidth = 1e4\nprefilter_bandwidth = 1e4\n\
            [metrics]\nrecovery_from = 0\nrecovery_band = 180";
        let s = Scenario::from_toml(edge, "t", "t").unwrap();
        assert_eq!(s.substeps() * s.steps(), 10_000_000);
        assert_eq!(Scenario::from_toml("duration = 3600", "t", "t").unwrap().steps(), 360_000);
    }
}
