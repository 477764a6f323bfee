//! The serde mirror of a scenario TOML file. Every table and key is optional and
//! defaults to the paper's value; unknown keys are rejected. Validation happens once, in
//! [`Scenario::validate`](super::Scenario::validate).
//!
//! Fixed-size arrays (`[ndo] gains`, `[sdre] q`, `[t0, t1]` windows, `[t, value]` points)
//! are read by the exact readers of [`crate::de`], which require exactly the right
//! number of elements: serde's own array visitor ignores extra elements.

use serde::de::Deserializer;
use serde::{Deserialize, Serialize};

use super::flight::{AirframeTable, FlightSettings};
use super::{IolEsoSettings, LoopSettings, MetricsSettings, NdoSettings, Noise, PfcSettings, SdreSettings};
use crate::de::number_pairs;
use crate::hardware::settings::{DisturbanceFile, GustFile, SensorSettings};
use crate::plant::{ServoLimits, Uncertainty};
use crate::reference::{ReferenceSignal, ReferenceSpec};

/// A scenario file, as written.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScenarioFile {
    /// Short name (defaults to the file stem or preset name): at most 200 characters, no
    /// control characters.
    #[serde(default)]
    pub name: Option<String>,
    /// One line on what the scenario is: no control characters (no line breaks).
    #[serde(default)]
    pub description: String,
    /// Simulated time (s), in [control_period, 3600], and at most 10^7 RK4 steps
    /// (`duration / integration_step <= 1e7`). Default 10.
    #[serde(default = "default_duration")]
    pub duration: f64,
    /// Control period Ts (s), in [1e-4, 1]. Default 0.01.
    #[serde(default = "default_control_period")]
    pub control_period: f64,
    /// RK4 integration step (s), in (0, control_period]; the control period must be a
    /// whole multiple of it, at most 10 000 steps per period. Absent: the default
    /// `DEFAULT_INTEGRATION_STEP` (0.001), which validation writes into the stored file.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub integration_step: Option<f64>,
    /// Seed of the measurement-noise stream. Default 1.
    #[serde(default = "default_seed")]
    pub seed: u64,
    /// The command alpha_c(t). Default: eq 27.
    #[serde(default = "default_reference")]
    pub reference: ReferenceSpec,
    /// Airframe parameters (Table 1 by default): the `[airframe]` table, keys as the
    /// fields of [`rpfc_core::AirframeParams`] (SI units, aerodynamic coefficients per degree).
    /// Accepted: the coefficients `a_n b_n c_n d_n a_m b_m c_m d_m` and `g` finite within
    /// ±1e6; `s d mass iyy tau` in (0, 1e9]; `v` in (0, 1e4] m/s; `rho` in (0, 10]
    /// kg/m^3; `mach` in (0, 20]; and the derived coefficients K1, K2, b2, 1/tau finite
    /// and non-zero.
    /// With `[flight]`, `v`, `rho` and `mach` come from the flight condition and may not
    /// be given (see [`super::flight`]).
    #[serde(default)]
    pub airframe: AirframeTable,
    /// Parameter uncertainties of the truth plant (fractions).
    #[serde(default)]
    pub uncertainty: Uncertainty,
    /// External disturbances of the truth plant: each channel a constant (the paper) or
    /// a time-varying signal ([`DisturbanceSignal`](crate::hardware::settings::DisturbanceSignal)).
    #[serde(default)]
    pub disturbance: DisturbanceFile,
    /// Measurement noise.
    #[serde(default)]
    pub noise: Noise,
    /// Servo limits.
    #[serde(default)]
    pub servo: ServoLimits,
    /// PFC (and PFC + NDO) parameters.
    #[serde(default)]
    pub pfc: PfcSettings,
    /// NDO parameters.
    #[serde(default)]
    pub ndo: NdoSettings,
    /// SDRE parameters.
    #[serde(default)]
    pub sdre: SdreSettings,
    /// IOL + ESO parameters.
    #[serde(default)]
    pub iol_eso: IolEsoSettings,
    /// Metric settings.
    #[serde(default)]
    pub metrics: MetricsSettings,
    /// A perturbation of the loop at the plant input (the `[loop]` table): the truth plant
    /// receives `input_gain * u(t - input_delay)`. Absent: none (gain 1, no delay); not
    /// written back when absent.
    #[serde(default, rename = "loop", skip_serializing_if = "LoopSettings::is_default")]
    pub loop_settings: LoopSettings,
    /// The sensors between the state and the controller (`[sensor.alpha]`, `[sensor.q]`,
    /// `[sensor.delta]`) and the air data of scheduled controllers (`[sensor.mach]`,
    /// `[sensor.altitude]`, with `[flight]`). Absent: ideal (state plus `[noise]`, exact air
    /// data); not written back when absent.
    #[serde(default, skip_serializing_if = "SensorSettings::is_empty")]
    pub sensor: SensorSettings,
    /// A vertical gust (`[gust]`). Absent: still air.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub gust: Option<GustFile>,
    /// The flight condition from the standard atmosphere (`[flight]`: `mach`, `altitude`
    /// or `profile`; see [`super::flight`]). Absent: `[airframe]`'s condition, not written
    /// back.
    #[serde(default, skip_serializing_if = "FlightSettings::is_empty")]
    pub flight: FlightSettings,
}

fn default_duration() -> f64 {
    10.0
}
fn default_control_period() -> f64 {
    0.01
}
/// The RK4 step used when the file has no `integration_step` (s).
pub const DEFAULT_INTEGRATION_STEP: f64 = 0.001;

fn default_seed() -> u64 {
    1
}
fn default_reference() -> ReferenceSpec {
    ReferenceSignal::Eq27.into()
}

pub(crate) fn offset_windows<'de, D: Deserializer<'de>>(d: D) -> Result<Option<Vec<[f64; 2]>>, D::Error> {
    number_pairs(d, "metrics.offset_windows", "[t0, t1]").map(Some)
}
